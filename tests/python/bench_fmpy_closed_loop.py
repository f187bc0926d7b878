"""Benchmark (not a test): the FMPy closed loop of the whole experiment, a Python
RK4 plant driving target/fmu/PendubotADRC.fmu. Prints the cost per step and the
part spent in FMPy's three FMU calls per step (setReal, getReal, doStep).

    .venv/bin/python tests/python/bench_fmpy_closed_loop.py [repeats]
"""

import sys

from fmu_support import closed_loop, fmu_path

repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
best = None
for _ in range(repeats):
    rows, (total, in_fmu) = closed_loop(fmu_path("PendubotADRC"))
    if best is None or total < best[0]:
        best = (total, in_fmu)
total, in_fmu = best
n = len(rows)
print(f"steps: {n}")
print(f"whole loop: {total:.3f} s, {total / n * 1e6:.2f} us/step (best of {repeats})")
print(f"FMU calls through FMPy: {in_fmu / n * 1e6:.2f} us/step ({100 * in_fmu / total:.0f} % of the loop)")
print(f"Python plant and bookkeeping: {(total - in_fmu) / n * 1e6:.2f} us/step")
