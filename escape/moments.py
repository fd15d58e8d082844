"""Stationary moments of the linear test oscillator through the kernels' own step functions.

``stationary_moments`` drives ``kernels.escape_kernel.moments_kernel``: every particle runs
the harmonic test potential (``KIND_HARMONIC``, no exit) with the same ``advance`` as the
escape kernels, and accumulates power sums of ``x`` and ``y`` on a time grid. The Campbell-
theorem tests of the integrator (tests/kernels/test_integrator.py, ``escape.campbell``) and the dt
study (benchmarks/dt_study.py) compare them with closed forms. Not used by ``simulate``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .kernels.params import LAW_POISSON, POISSON_TABLE
from .kernels.potentials import KIND_HARMONIC
from .laws import uses_ptrs
from .simulate import _default_chunks, _float_type, make_step_params, resolve_device

__all__ = ["stationary_moments"]


def stationary_moments(*, omega2: float, alpha: float, D: float, lam: float, rate: float,  # noqa: N803
                       sign: int = 1, dt: float, scheme: str = "count", precision: str = "float64",
                       particles: int, t_burn: float, t_sample: float, stride: int = 10,
                       seed: int = 0, device: str = "cpu", chunks: int | None = None, law: str = "poisson",
                       rate_back: float = 0.0, transmission: float = 0.0) -> np.ndarray:
    """Linear oscillator ``x'' + alpha x' + omega2 x = sqrt(alpha D) xi + s(zeta - I)``.

    Every particle starts at ``(0, 0)``, runs ``t_burn`` (discarded), then ``t_sample``,
    adding ``x, x^2, x^3, x^4, y, y^2, y^3, y^4, x y`` every ``stride`` steps. Uses the same
    step functions as the escape kernel (harmonic test potential).

    Parameters
    ----------
    omega2 : float
        Squared angular frequency of the oscillator.
    alpha, D, lam, rate, sign, dt, scheme, precision
        As in ``Problem``.
    particles : int
        Independent particles.
    t_burn, t_sample : float
        Discarded and sampled time per particle (time units; rounded to steps, the sample to
        a multiple of ``stride`` steps).
    stride : int
        Steps between samples.
    seed, device, chunks
        As in ``simulate``.
    law, rate_back, transmission
        The shot-noise law and its shape parameters, as in ``make_step_params``.

    Returns
    -------
    ndarray, shape (particles, 10)
        Per-particle time averages of the nine power sums (columns 0-8) and, in column 9,
        the number of samples per particle. Particles are independent, so the spread of the
        rows gives honest error bars.
    """
    import warp as wp

    from .kernels import escape_kernel as ek

    dev = resolve_device(device)
    T = _float_type(precision)
    kern = ek.OVERLOADS[T]
    # restart point 0 is where every particle starts (init_kernel); there is no exit
    prm = make_step_params(precision, scheme=scheme, kind=KIND_HARMONIC, p0=omega2, p1=0.0, alpha=alpha, D=D,
                           lam=lam, rate=rate, sign=sign, dt=dt, x_exit=float("inf"), x_min=0.0, law=law,
                           rate_back=rate_back, transmission=transmission)
    if prm.law == LAW_POISSON and prm.ptrs == POISSON_TABLE:
        # the moments kernel's struct (every law's fields, the regime at run time) has no wide
        # table: its counts come from the regimes of before the table (PTRS from
        # POISSON_PTRS_MIN, the thresholds below), the same law on other draws
        prm.ptrs = uses_ptrs(float(prm.mu))
    n_burn = int(round(t_burn / dt))
    n_sample = int(round(t_sample / dt)) // stride * stride
    nchunks = (_default_chunks(dev) if chunks is None else int(chunks)) if dev == "cpu" else 1
    nchunks = max(1, min(nchunks, particles))
    bounds = np.linspace(0, particles, nchunks + 1).astype(np.int64)

    def run(c: int) -> np.ndarray:
        n = int(bounds[c + 1] - bounds[c])
        pid0 = int(bounds[c])
        with wp.ScopedDevice(dev):
            x = wp.empty(n, dtype=T)
            y = wp.empty(n, dtype=T)
            st = wp.zeros(n, dtype=wp.int64)
            tau = wp.empty(n, dtype=wp.float64)
            sums = wp.zeros((n, ek.N_SUMS), dtype=wp.float64)
            wp.launch(kern["init"], dim=n, inputs=[x, y, st, tau, prm, pid0, wp.uint32(seed)])
            wp.launch(kern["moments"], dim=n, inputs=[
                x, y, st, tau, wp.int64(n_burn), wp.int64(n_sample), wp.int64(stride), pid0, wp.uint32(seed),
                prm, sums])
            return sums.numpy().copy()

    with wp.ScopedDevice(dev):
        # load the module once before threads use it
        wp.load_module(ek, device=dev)
    if nchunks > 1:
        with ThreadPoolExecutor(max_workers=nchunks) as pool:
            parts = list(pool.map(run, range(nchunks)))
    else:
        parts = [run(0)]
    sums = np.concatenate(parts)
    ns = n_sample // stride
    out = np.empty((particles, ek.N_SUMS + 1))
    out[:, : ek.N_SUMS] = sums / ns
    out[:, ek.N_SUMS] = ns
    return out
