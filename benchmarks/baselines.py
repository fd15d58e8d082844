"""The escape scheme written as a user would without this package: NumPy and PyTorch.

Same physics as the Warp kernel's ``count`` scheme: stochastic Heun for additive noise, the
noise increment ``dW = sqrt(alpha D dt) N + s (lam n - I dt)``, ``n ~ Poisson(Lambda dt)``,
entering predictor and corrector; escape at ``x > x_exit`` counted, then renewal at
``(x_min, 0)``. Used by ``benchmarks/throughput.py`` only (these are reference points for
speed, not part of the package).
"""

from __future__ import annotations

import math
import time


def _coeffs(problem):
    a, b = problem.potential.params
    return {
        "kind": problem.potential.kind,
        "a": a,
        "b": b,
        "alpha": problem.alpha,
        "sg": math.sqrt(problem.alpha * problem.D * problem.dt),
        "lam": problem.sign * problem.lam,
        "drift": problem.sign * problem.current * problem.dt,
        "mu": problem.rate * problem.dt,
        "dt": problem.dt,
        "x_min": problem.x_min,
        "x_exit": problem.x_exit,
    }


def numpy_run(problem, particles: int, steps: int, seed: int = 0) -> dict:
    """Vectorised NumPy: one array operation per term and step. Returns timing and counts."""
    import numpy as np

    c = _coeffs(problem)
    dtype = np.float32 if problem.precision == "float32" else np.float64
    rng = np.random.default_rng(seed)
    x = np.full(particles, c["x_min"], dtype=dtype)
    y = np.zeros(particles, dtype=dtype)
    dt = dtype(c["dt"])
    alpha = dtype(c["alpha"])

    def du(x):
        if c["kind"] == 0:
            return dtype(c["a"]) - dtype(c["b"]) * x * x
        return np.cos(x) - dtype(c["a"])

    escapes = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        dw = rng.standard_normal(particles, dtype=dtype) * dtype(c["sg"])
        if c["mu"] > 0:
            dw += dtype(c["lam"]) * rng.poisson(c["mu"], particles).astype(dtype) - dtype(c["drift"])
        f0 = -alpha * y - du(x)
        xp = x + y * dt
        yp = y + f0 * dt + dw
        f1 = -alpha * yp - du(xp)
        x = x + dtype(0.5) * (y + yp) * dt
        y = y + dtype(0.5) * (f0 + f1) * dt + dw
        esc = x > c["x_exit"]
        n = int(np.count_nonzero(esc))
        if n:
            escapes += n
            x[esc] = c["x_min"]
            y[esc] = 0
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "particle_steps": particles * steps, "escapes": escapes}


def torch_run(problem, particles: int, steps: int, seed: int = 0, *, compile: bool = False,
              device: str = "cuda") -> dict:
    """Elementwise PyTorch (optionally ``torch.compile`` of the step), on ``device``."""
    import torch

    c = _coeffs(problem)
    dtype = torch.float32 if problem.precision == "float32" else torch.float64
    gen = torch.Generator(device=device)
    gen.manual_seed(seed)
    x = torch.full((particles,), c["x_min"], dtype=dtype, device=device)
    y = torch.zeros(particles, dtype=dtype, device=device)
    rate = torch.full((particles,), c["mu"], dtype=dtype, device=device)
    count = torch.zeros((), dtype=torch.int64, device=device)

    def du(x):
        if c["kind"] == 0:
            return c["a"] - c["b"] * x * x
        return torch.cos(x) - c["a"]

    def step(x, y, g, n, count):
        dw = g * c["sg"] + c["lam"] * n - c["drift"]
        f0 = -c["alpha"] * y - du(x)
        xp = x + y * c["dt"]
        yp = y + f0 * c["dt"] + dw
        f1 = -c["alpha"] * yp - du(xp)
        x = x + 0.5 * (y + yp) * c["dt"]
        y = y + 0.5 * (f0 + f1) * c["dt"] + dw
        esc = x > c["x_exit"]
        count = count + esc.sum()
        x = torch.where(esc, torch.full_like(x, c["x_min"]), x)
        y = torch.where(esc, torch.zeros_like(y), y)
        return x, y, count

    fn = torch.compile(step) if compile else step

    def one(x, y, count):
        g = torch.randn(particles, dtype=dtype, device=device, generator=gen)
        n = torch.poisson(rate, generator=gen) if c["mu"] > 0 else torch.zeros_like(x)
        return fn(x, y, g, n, count)

    for _ in range(3):  # warm-up (and compilation)
        x, y, count = one(x, y, count)
    torch.cuda.synchronize() if device.startswith("cuda") else None
    count.zero_()
    t0 = time.perf_counter()
    for _ in range(steps):
        x, y, count = one(x, y, count)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "particle_steps": particles * steps, "escapes": int(count.item())}
