"""Write the pulse table of a long Type 200 flight: scenarios/scale/type200-<D>s-pulses.csv.

25 Hz from t = 0.02 s to the last pulse before D s (375 pulses for 15 s, 750 for 30 s). Thrust
impulse 0.03 N s along d1 at every pulse (type200-3s); side impulse 1.5e-3 N s along d2 and
pitching impulse 3e-5 N m s about d3 (type200-3s), with signs alternating pulse to pulse: the
beam pushes a craft that drifted off its axis back towards it, which a constant side impulse
does not model (with constant signs the craft drifts 66 m sideways and flips by 13 s:
docs/performance.md, section 3). Run: python scripts/type200_pulses.py [DURATION] (default 15).
"""

import sys
from pathlib import Path

START, RATE = 0.02, 25.0
THRUST, SIDE, PITCH = 0.03, 1.5e-3, 3.0e-5

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 15.0
path = Path(__file__).resolve().parents[1] / "scenarios" / "scale" / f"type200-{duration:g}s-pulses.csv"
rows = ["t,G1,G2,G3,H1,H2,H3"]
i = 0
while START + i / RATE < duration - 1e-9:
    sign = 1.0 if i % 2 == 0 else -1.0
    rows.append(f"{START + i / RATE!r},{THRUST!r},{sign * SIDE!r},0.0,0.0,0.0,{sign * PITCH!r}")
    i += 1
path.write_text("\n".join(rows) + "\n")
print(f"wrote {path}: {i} pulses")
