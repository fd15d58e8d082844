"""One warm-up and one profiled launch of the escape kernel (for Nsight Compute).

    ncu --kernel-name regex:escape_kernel --launch-skip 1 --launch-count 1 \
        python benchmarks/profile_launch.py --scheme count --precision float32
"""

import argparse

from throughput import fig2_problem

from escape.simulate import EscapeSimulation

ap = argparse.ArgumentParser()
ap.add_argument("--scheme", default="count")
ap.add_argument("--precision", default="float32")
ap.add_argument("--particles", type=int, default=1 << 20)
ap.add_argument("--steps", type=int, default=500)
a = ap.parse_args()
sim = EscapeSimulation(fig2_problem(a.scheme, a.precision), particles=a.particles, device="cuda:0",
                       steps_per_launch=a.steps)
sim.step()
sim.step()
sim.close()
