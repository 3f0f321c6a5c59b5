#!/usr/bin/env bash
# The big-machine check of issue 27 (at most 8 minutes; its CSVs under $OUT):
#   1. the parallel study on real cores: the distributed whole-flight Newton (pipeline, root
#      recurrence, parallel prefix) and Parareal on 1, 2, 4, 8 and 16 ranks (as many as the
#      machine has cores), type200-3s-dg (the formulation whose slab maps compose safely);
#   2. the element scan backend against the block sweep on the same flight: scan_engine = "numpy"
#      (the machine's NumPy) and, where JAX is installed (the extra .[accel]; jax[cuda] for a GPU),
#      "jax" (jax.lax.associative_scan on JAX's default device, the GPU if it has one);
#   3. the machine: cores, memory, GPU (nvidia-smi), package versions.
# Run from a checkout with its .venv (scripts/setup.sh), e.g. OUT=/tmp/out scripts/device_check.sh.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${OUT:?set OUT to the folder the CSVs go to}"
py="$root/.venv/bin/python"
mkdir -p "$out"
deadline=$((SECONDS + 470))  # 8 minutes less the last step's margin
{
  echo "date: $(date -u +%FT%TZ)"
  echo "cores: $(nproc)"
  grep MemTotal /proc/meminfo || true
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo "gpu: none"
  "$py" -c "import numpy, scipy, statetime; print('numpy', numpy.__version__, 'scipy', scipy.__version__, 'statetime', statetime.__version__)"
} > "$out/machine.txt"
cores=$(nproc)
ranks=(1)
for p in 2 4 8 16; do
  if (( p <= cores )); then ranks+=("$p"); fi
done
timeout $((deadline - SECONDS - 150)) "$root/.venv/bin/statetime" bench "$root/scenarios/type200-3s-dg.toml" \
  --study parallel --ranks "${ranks[@]}" --out "$out/parallel" > "$out/parallel.log" 2>&1 \
  || echo "parallel study: exit $? (see parallel.log)" >> "$out/machine.txt"
timeout $((deadline - SECONDS)) "$py" - "$out/scan.csv" <<'PY' > "$out/scan.log" 2>&1 || echo "scan: exit $?" >> "$out/machine.txt"
import sys
import time

import numpy as np
import pandas as pd

import statetime
from statetime.solvers import get_solver

rows = []
flight = statetime.load_scenario("type200-3s-dg")
solver = get_solver("statetime")
solver.prepare()
from statetime.fem.scan import jax_available

runs = {}
engines = {"block": {}, "scan": {"linear_solver": "scan"}}
if jax_available():
    import jax

    print("jax devices:", jax.devices())
    engines["scan, jax"] = {"linear_solver": "scan", "scan_engine": "jax"}
for name in [*engines, *engines]:  # interleaved: the second of each is kept
    started = time.perf_counter()
    runs[name] = solver.solve(flight, throw=True, **engines[name])
    wall = time.perf_counter() - started
    linear = runs[name].info["linear"]
    rows.append({"backend": name, "wall_s": wall, "newton": str(runs[name].info["newton_iterations"]),
                 "seconds": str(linear["seconds"]), "scan_levels": linear.get("scan_levels"),
                 "scan_amplification": linear.get("scan_amplification")})
a = runs["block"]
frame = pd.DataFrame(rows)
frame["agreement"] = [max(float(np.max(np.abs(getattr(a, f) - getattr(runs[name], f)))) / float(np.max(np.abs(getattr(a, f))))
                          for f in ("x", "v", "omega", "dcm")) for name in frame["backend"]]
frame.to_csv(sys.argv[1], index=False)
print(frame.to_string())
PY
ls -l "$out" "$out/parallel" 2>/dev/null || true
