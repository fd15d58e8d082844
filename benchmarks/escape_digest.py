"""Fixed-seed escape-time digests of ``simulate``, to compare two builds on one device.

Prints, for the cubic and the washboard, both schemes and both precisions, the escape count,
the buffer overflows (0: the run is deterministic on CUDA too) and the first 16 hex digits of
the SHA-256 of the escape times. Two builds that do the same arithmetic print the same lines.

    python benchmarks/escape_digest.py --device cuda > digest.txt

(On the CPU, tests/kernels/test_kernel_digest.py pins such digests for the kernels themselves.)
"""

from __future__ import annotations

import argparse
import hashlib

from escape.cli.common import quiet_warp
from escape.potential import Cubic, Washboard
from escape.problem import Problem
from escape.simulate import simulate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--events", type=int, default=20000)
    ap.add_argument("--particles", type=int, default=4096)
    a = ap.parse_args(argv)
    quiet_warp()  # stdout: the digest lines alone
    for pot in (Cubic(), Washboard()):
        for scheme in ("count", "exact"):
            for precision in ("float32", "float64"):
                prob = Problem.from_groups(pot.delta_U / 2.5, 0.6, 0.12, scheme=scheme, precision=precision,
                                           potential=pot)
                # 1000 steps per launch: a few escapes per particle and launch, far below the buffer
                r = simulate(prob, events=a.events, particles=a.particles, device=a.device, seed=5,
                             progress=False, min_time=0, steps_per_launch=1000)
                digest = hashlib.sha256(r.escape_times.tobytes()).hexdigest()[:16]
                print(type(pot).__name__, scheme, precision, r.events, r.info["buffer_overflows"], digest)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
