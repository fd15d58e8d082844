"""Linearisation of Hamilton's equations at the fixed points (stable and unstable subspaces)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hamiltonian import Hamiltonian


@dataclass(frozen=True)
class _Saddle:
    """Linearisation of Hamilton's equations at a fixed point."""

    z0: np.ndarray          # (4,)
    eigvals: np.ndarray     # (4,) eigenvalues, real parts ascending
    V: np.ndarray           # (4, 4) real basis: columns [stable..., unstable...]
    C: np.ndarray           # (4, 4) inverse of V: coordinates a = C (z - z0)
    complex_pair: bool

    def coords(self, z):
        return self.C @ (np.asarray(z, dtype=float).reshape(4, -1) - self.z0[:, None])


def _linearise(ham: Hamiltonian, which: str) -> _Saddle:
    z0 = ham.fixed_point(which)
    A = ham.jac(z0)
    eigvals, vec = np.linalg.eig(A)
    order = np.argsort(eigvals.real)
    eigvals, vec = eigvals[order], vec[:, order]
    cols = []
    complex_pair = False
    for k in (0, 2):  # stable pair, unstable pair
        if abs(eigvals[k].imag) > 1e-12 * abs(eigvals[k]):
            v = vec[:, k]
            v = v / np.linalg.norm(v)
            cols += [v.real, v.imag]
            complex_pair = True
        else:
            cols += [vec[:, k].real, vec[:, k + 1].real]
    V = np.array(cols).T
    V = V / np.linalg.norm(V, axis=0)
    if which == "max":
        # Orient the slow stable direction (column 1) so that it points into the well (dx < 0).
        if V[0, 1] > 0:
            V[:, 1] = -V[:, 1]
    return _Saddle(z0, eigvals, V, np.linalg.inv(V), complex_pair)


def _tails(z_start, z_end, smin: _Saddle, smax: _Saddle) -> float:
    """``integral p.dq`` from the well bottom to ``z_start`` plus from ``z_end`` to the top."""
    dq0 = z_start[:2] - smin.z0[:2]
    dq1 = z_end[:2] - smax.z0[:2]
    return 0.5 * float(z_start[2:4] @ dq0) - 0.5 * float(z_end[2:4] @ dq1)
