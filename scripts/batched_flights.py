"""Flights per second: diffrax's batched flights (jax.vmap over the initial states) against the
compiled DOP853 one flight at a time, serially and in a process pool (what a sweep or the robustness
study runs). Prints one line per way; the batch's compilation is timed apart.

    .venv/bin/python scripts/batched_flights.py [SCENARIO] [--flights N] [--rtol R]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from statetime.models import model_of
from statetime.reference.diffrax_ref import batched_final_states
from statetime.scenario.load import load_scenario, with_settings
from statetime.solvers import run_solver


def flight(task):
    name, rates, rtol = task
    sc = with_settings(load_scenario(name), {"initial.angular_velocity": list(rates)})
    run = run_solver("dop853", sc, rtol=rtol)
    return np.concatenate([run.x[-1], run.v[-1], run.dcm[-1].ravel(), run.omega[-1]])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario", nargs="?", default="type200-reduced-spin")
    parser.add_argument("--flights", type=int, default=64)
    parser.add_argument("--rtol", type=float, default=1e-8)
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    rng = np.random.default_rng(3)
    rates = rng.normal(0.0, 0.2, (args.flights, 3))
    batch = np.repeat(model_of(sc).initial_state()[None], args.flights, axis=0)
    batch[:, 15:18] = rates
    started = time.perf_counter()
    batched_final_states(sc, batch[:2], args.rtol)  # compiles the vmapped segment
    compile_s = time.perf_counter() - started
    started = time.perf_counter()
    finals = batched_final_states(sc, batch, args.rtol)
    batched_s = time.perf_counter() - started
    tasks = [(args.scenario, tuple(r), args.rtol) for r in rates]
    flight(tasks[0])  # the compiled kernels, loaded
    started = time.perf_counter()
    serial = np.array([flight(t) for t in tasks])
    serial_s = time.perf_counter() - started
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(flight, tasks[:2]))  # every worker warm
        started = time.perf_counter()
        pooled = np.array(list(pool.map(flight, tasks)))
        pooled_s = time.perf_counter() - started
    agree = np.max(np.abs(finals - serial)) / np.max(np.abs(serial))
    print(f"{args.flights} flights of {args.scenario} at rtol {args.rtol:g}; batched and single agree to {agree:.2g}")
    print(
        f"diffrax Dopri8, jax.vmap batch: {args.flights / batched_s:8.1f} flights/s ({batched_s:.2f} s; "
        f"compilation {compile_s:.1f} s apart)"
    )
    print(f"compiled DOP853, one process:   {args.flights / serial_s:8.1f} flights/s ({serial_s:.2f} s)")
    print(
        f"compiled DOP853, 2 processes:   {args.flights / pooled_s:8.1f} flights/s ({pooled_s:.2f} s; "
        f"{np.max(np.abs(pooled - serial)):.1g} from the serial ones)"
    )


if __name__ == "__main__":
    main()
