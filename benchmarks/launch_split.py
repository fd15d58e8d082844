"""Split one escape-kernel launch's wall time into kernel time (CUDA events) and host work.

    python benchmarks/launch_split.py [--particles N] [--steps S] [--reps R]

Runs the throughput benchmark's problem (Fig. 2 point, count float32) through
``EscapeSimulation`` and times, per ``step()``, the wall time and the escape kernel's own time
between two CUDA events recorded around its launch. The difference is the driver's host work
(reading the event counter, copying events, zeroing the counter).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from throughput import fig2_problem  # noqa: E402


class _TimedWarp:
    """The warp module, with CUDA events recorded around every ``launch``."""

    def __init__(self, wp):
        self._wp = wp
        self.times = []

    def __getattr__(self, name):
        return getattr(self._wp, name)

    def launch(self, *a, **k):
        wp = self._wp
        e0, e1 = wp.Event(enable_timing=True), wp.Event(enable_timing=True)
        wp.record_event(e0)
        wp.launch(*a, **k)
        wp.record_event(e1)
        self.times.append((e0, e1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1 << 23)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=10)
    args = ap.parse_args(argv)
    import warp as wp

    from escape.simulate import EscapeSimulation

    sim = EscapeSimulation(fig2_problem(), particles=args.particles, device="cuda", seed=1,
                           steps_per_launch=args.steps)
    sim.step()
    sim.drain()
    tw = _TimedWarp(wp)
    sim.wp = tw
    walls, kern = [], []
    for _ in range(args.reps):
        tw.times.clear()
        wp.synchronize_device("cuda")
        t0 = time.perf_counter()
        sim.step()
        wp.synchronize_device("cuda")
        walls.append(time.perf_counter() - t0)
        kern.append(sum(wp.get_event_elapsed_time(a, b) for a, b in tw.times) / 1e3)
        sim.drain()
    n = args.particles * args.steps
    print(f"particles {args.particles} steps {args.steps}: wall {statistics.median(walls) * 1e3:.2f} ms "
          f"({n / statistics.median(walls):.3e} steps/s), kernel {statistics.median(kern) * 1e3:.2f} ms "
          f"({n / statistics.median(kern):.3e} steps/s), min/max kernel "
          f"{min(kern) * 1e3:.2f}/{max(kern) * 1e3:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
