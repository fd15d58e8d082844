"""Pieces the kernel benchmarks share: the launch options and their per-device defaults (their JSON
report: ``escape._json.write_json``).

The scripts run as ``python benchmarks/NAME.py``, so this folder is on ``sys.path`` and they
import this module as ``_common``.
"""

from __future__ import annotations

#: Particles and steps per launch of a kernel benchmark where none are given: enough to fill an
#: H100 (2^23 particles, 2000 steps a launch), or a few seconds a launch on a 2-core CPU.
CUDA_SHAPE = (1 << 23, 2000)
CPU_SHAPE = (1 << 14, 400)


def add_launch_args(ap) -> None:
    """The options ``--device``, ``--particles``, ``--steps`` and ``--reps`` of a kernel benchmark."""
    ap.add_argument("--device", default="auto")
    ap.add_argument("--particles", type=int, default=None, help="default: 2^23 CUDA, 2^14 CPU")
    ap.add_argument("--steps", type=int, default=None, help="steps per launch (default 2000 CUDA, 400 CPU)")
    ap.add_argument("--reps", type=int, default=5)


def launch_shape(args) -> tuple[str, int, int]:
    """``(device, particles, steps per launch)`` of the options ``add_launch_args`` adds: the
    device resolved (``auto``: CUDA where a GPU is present), the counts defaulted per device."""
    from escape.simulate import resolve_device

    dev = resolve_device(args.device)
    particles, steps = CUDA_SHAPE if dev != "cpu" else CPU_SHAPE
    return dev, args.particles or particles, args.steps or steps


