"""The likelihood of measured escape counts and its profile: :class:`Inference`.

Point ``i`` saw ``n_i`` escapes in the observed time ``t_i``; the escapes are a Poisson process of
rate ``1/T_i`` (renewal, exponential escape times), so up to a constant

    -log L = sum_i [ n_i log T_i + t_i / T_i ],    log T_i = log Z_i + S_i / (c_2 theta_i)

with ``theta_i`` the point's nominal ``theta``, ``c_2`` (``theta_scale``) the common factor of
the effective temperature, ``S_i`` the model's WKB action at the point's sign and the model's
parameter (:mod:`escape.infer._tables`). ``c_2`` scales every amplitude with ``theta`` (as a
constrained scan does), so ``S`` does not depend on it.

The prefactors ``log Z_i = b_i + A_i nu`` are nuisance parameters ``nu`` profiled out exactly
(the negative log likelihood is convex in them: Newton's method):

``common``
    one ``log Z`` for every point (the Gaussian control measured alongside, ``ratio = 0``,
    shares it), and with ``z_asym_err > 0`` a log ratio ``eps = log(Z_+/Z_-)`` (``log Z_s = z +
    s eps/2``) of that Gaussian prior width;
``per-sign``
    a free ``log Z`` per sign (and one for the Gaussian controls): the asymmetry then comes from
    the slopes in ``1/theta`` only;
``given``
    ``b_i`` the points' ``log_Z`` (a simulation fit) and one offset per sign with the Gaussian
    prior width of their ``log_Z_err`` (0: fixed).

The finite-barrier term (``barrier``) adds ``c theta_i / DeltaU_i`` to ``log Z_i``: the first
order of the prefactor's expansion in ``theta/DeltaU`` (``escape.fit``'s finite-barrier models
have the same ``theta`` term). ``common``: one free ``c`` for every point; ``per-sign``: a free
``c`` per sign (and one for the Gaussian controls), which the non-Gaussian noise makes differ
(``docs/inference.md``). Both are linear nuisances like the prefactors and are profiled out the
same way; they need three or more ``theta`` per sign to be identified (a rank check says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from ._data import check_points
from ._tables import F3_MAX, F3_NODES, SHAPE_GRIDS, Setup, TableCache, build_tables, law_f3, shape_name

__all__ = ["Inference", "Fit", "MODELS", "PREFACTORS", "BARRIERS", "CHI2_95"]

MODELS = ("gaussian", "third", "all")
PREFACTORS = ("common", "per-sign", "given")
BARRIERS = ("none", "common", "per-sign")
#: ``2 Delta(-log L)`` at the ends of a 95% profile-likelihood interval (chi^2_1 quantile).
CHI2_95 = float(stats.chi2.ppf(0.95, 1))
#: Range of ``log c_2`` searched.
LOG_C2_RANGE = (math.log(0.2), math.log(5.0))


@dataclass
class Fit:
    """The maximum of one model's likelihood."""

    model: str
    names: tuple
    x: np.ndarray
    nll: float
    k: int
    nu: np.ndarray

    def value(self, name):
        return float(self.x[self.names.index(name)])


class Inference:
    """The likelihood of ``points`` (:class:`escape.infer.Point`) under the three models.

    Parameters
    ----------
    points : list of Point
    prefactor : {"common", "per-sign", "given"}
    theta_known : bool
        ``c_2 = 1`` fixed (the nominal ``theta`` is the effective temperature).
    z_asym_err : float
        ``common`` only: prior width of ``log(Z_+/Z_-)`` (0: ``Z_+ = Z_-``).
    models : tuple of str
    cache : TableCache, optional
    first_order : bool
        The ``third`` model from first-order perturbation theory instead of the WKB truncation.
    f3_max, f3_nodes : float, int
        The tabulated range of ``s F3``.
    barrier : {"none", "common", "per-sign"}
        The finite-barrier term ``c theta/DeltaU`` of ``log Z``: none, one ``c``, a ``c`` per sign.
    """

    def __init__(self, points, *, prefactor="common", theta_known=False, z_asym_err=0.0,
                 models=MODELS, cache: TableCache | None = None, first_order=False, f3_max=F3_MAX,
                 f3_nodes=F3_NODES, progress=None, tables=None, barrier="none"):
        if prefactor not in PREFACTORS:
            raise ValueError(f"prefactor must be one of {', '.join(PREFACTORS)}, got {prefactor!r}")
        if barrier not in BARRIERS:
            raise ValueError(f"barrier must be one of {', '.join(BARRIERS)}, got {barrier!r}")
        self.barrier = barrier
        if not z_asym_err >= 0:
            raise ValueError(f"the prior width of log(Z+/Z-) must be >= 0, got {z_asym_err!r}")
        self.points = list(points)
        check_points(self.points)
        self.prefactor, self.theta_known, self.z_asym_err = prefactor, bool(theta_known), float(z_asym_err)
        self.models = tuple(models)
        p = self.points
        self.n = np.array([q.escapes for q in p], float)
        self.t = np.array([q.total_time for q in p], float)
        self.theta = np.array([q.theta for q in p], float)
        self.shot = np.array([q.ratio > 0 for q in p])
        self.sign = np.array([q.sign if q.ratio > 0 else 0 for q in p], int)
        self.law = next(q.law for q in p if q.ratio > 0)
        self.setups = []
        cell_of = {}
        self.cell = np.empty(len(p), int)
        for i, q in enumerate(p):
            # 12 significant digits: the groups of a raw problem (an archive's) and the nominal ones
            # of a CSV give one setup and one cached table
            st = Setup(q.potential, q.alpha, float(f"{q.ratio:.12g}"),
                       float(f"{q.current:.12g}") if q.ratio > 0 else 0.0, q.law)
            key = (st, int(self.sign[i]))
            if key not in cell_of:
                cell_of[key] = len(cell_of)
                if st not in self.setups and st.ratio > 0:
                    self.setups.append(st)
            self.cell[i] = cell_of[key]
        self.cells = list(cell_of)
        kinds = tuple(m for m in self.models if m != "gaussian")
        self.tables = tables if tables is not None else build_tables(
            self.setups, kinds, cache=cache, f3_max=f3_max, f3_nodes=f3_nodes, first_order=first_order,
            progress=progress)
        self._nuisance()
        self._check_identifiable()

    # ------------------------------------------------------------------ structure
    def _nuisance(self):
        """``b``, ``A``, prior means and widths of the prefactor nuisances."""
        p, m = self.points, len(self.points)
        groups = [g for g in (1, -1, 0) if np.any(self.sign == g)]
        self.b = self._prefactor_shape()
        cols, sig, names = [], [], []
        if self.prefactor == "common":
            cols.append(np.ones(m))
            sig.append(math.inf)
            names.append("log_Z")
            if self.z_asym_err > 0:
                cols.append(self.sign / 2.0)
                sig.append(self.z_asym_err)
                names.append("log_Z+/Z-")
        elif self.prefactor == "per-sign":
            for g in groups:
                cols.append((self.sign == g).astype(float))
                sig.append(math.inf)
                names.append({1: "log_Z+", -1: "log_Z-", 0: "log_Z0"}[g])
        else:
            missing = [q.label for q in p if q.log_Z is None]
            if missing:
                raise ValueError(f"prefactor given needs log_Z in every point (missing in {missing[0]})")
            self.b = np.array([q.log_Z for q in p], float)
            for g in groups:
                errs = [q.log_Z_err or 0.0 for q, s in zip(p, self.sign, strict=True) if s == g]
                e = math.sqrt(np.mean(np.square(errs)))
                if e > 0:
                    cols.append((self.sign == g).astype(float))
                    sig.append(e)
                    names.append({1: "dlog_Z+", -1: "dlog_Z-", 0: "dlog_Z0"}[g])
        # the finite-barrier term c theta/DeltaU of log Z: free nuisances, one or one per sign
        x = np.array([q.theta / q.potential.delta_U for q in p], float)
        if self.barrier == "common":
            cols.append(x)
            sig.append(math.inf)
            names.append("c_barrier")
        elif self.barrier == "per-sign":
            for g in groups:
                cols.append(x * (self.sign == g))
                sig.append(math.inf)
                names.append({1: "c_barrier+", -1: "c_barrier-", 0: "c_barrier0"}[g])
        self.A = np.array(cols).T if cols else np.zeros((m, 0))
        self.prior_w = np.array([0.0 if math.isinf(s) else 1.0 / s**2 for s in sig])
        self.nu_names = tuple(names)
        # free prefactors of disjoint groups: the closed form min_z
        disjoint = self.A.size == 0 or np.all((self.A != 0).sum(axis=1) <= 1)
        if np.all(self.prior_w == 0) and disjoint:
            self._groups = [(self.A[:, j] != 0, float(self.n[self.A[:, j] != 0].sum()))
                            for j in range(self.A.shape[1])]
            rest = ~np.any(self.A != 0, axis=1) if self.A.size else np.ones(m, bool)
            if rest.any():
                self._groups.append((rest, -1.0))
        else:
            self._groups = None

    def _prefactor_shape(self):
        """``log Z_i - log Z_0`` where the points' potentials or damping differ (a junction's bias
        scan): Mel'nikov-Meshkov's turnover prefactor of each point's potential, damping and
        ``kT = theta/(2 alpha)`` (:func:`escape.rates.turnover_prefactor`), so that the free
        ``log Z`` is one number; zeros where every point shares potential and damping."""
        p = self.points
        if len({(q.potential, q.alpha) for q in p}) == 1:
            return np.zeros(len(p))
        from ..rates import turnover_prefactor

        z = np.array([math.log(turnover_prefactor(q.potential, q.alpha, q.theta / (2.0 * q.alpha)))
                      for q in p])
        return z - z[0]

    def _check_identifiable(self):
        """``ValueError`` naming what the data cannot tell apart."""
        # distinct Gaussian S/theta (a bias scan at one theta varies S)
        x = self.actions("gaussian", 0.0) / self.theta
        thetas = {round(float(v), 12) for v in x[self.n > 0]}
        if not self.theta_known and self.prefactor != "given" and len(thetas) < 2:
            raise ValueError("not identifiable: with one theta the effective temperature (theta_scale) "
                             "and a free prefactor log Z give the same rates; measure at two or more "
                             "theta, give log_Z (prefactor given) or fix theta (theta known)")
        if self.prefactor == "per-sign":
            for g in (1, -1):
                th = {round(float(v), 12) for v in x[(self.sign == g) & (self.n > 0)]}
                if len(th) < 2:
                    raise ValueError("not identifiable: a free prefactor per sign needs escapes at two or "
                                     f"more theta of each sign (sign {g:+d} has {len(th)})")
        for j, name in enumerate(self.nu_names):
            if self.prior_w[j] == 0 and self.n[self.A[:, j] != 0].sum() == 0:
                raise ValueError(f"not identifiable: no escapes in the points of the prefactor {name}")
        if self.barrier != "none":
            self._check_rank()

    def _check_rank(self):
        """``ValueError`` where the linearised model's free directions are not independent: the
        columns ``d log T / d(log c_2, shape, free nuisances)`` at the middle of the shape's range,
        weighted by the escapes, must have full rank."""
        pos = self.n > 0
        free = [j for j in range(self.A.shape[1]) if self.prior_w[j] == 0]
        for model in self.models:
            lo, hi = self.shape_domain(model) if model != "gaussian" else (0.0, 0.0)
            mid, h = 0.5 * (lo + hi), 1e-3 * (hi - lo)
            cols = [] if self.theta_known else [self.actions(model, mid) / self.theta]
            if model != "gaussian":
                dS = self.actions(model, mid + h) - self.actions(model, mid - h)
                cols.append(dS / (2 * h * self.theta))
            cols += [self.A[:, j] for j in free]
            M = np.column_stack(cols)[pos] * np.sqrt(self.n[pos])[:, None]
            M = M / np.linalg.norm(M, axis=0)
            sv = np.linalg.svd(M, compute_uv=False)
            if M.shape[0] < M.shape[1] or sv[-1] < 1e-6 * sv[0]:
                raise ValueError(f"not identifiable: the finite-barrier term (barrier {self.barrier}) "
                                 f"with the prefactor {self.prefactor} leaves the {model} model's parameters "
                                 "undetermined: measure at three or more theta of each sign")

    def shape_domain(self, model):
        """The range of the model's parameter that every point's table covers."""
        lo, hi = -math.inf, math.inf
        for (st, s) in self.cells:
            if st.ratio == 0:
                continue
            if model == "all" and self.law in SHAPE_GRIDS:
                tb = self.tables[(st, "all", s)]
                lo, hi = max(lo, tb.lo), min(hi, tb.hi)
            else:
                tb = self.tables[(st, model, 0)]
                a, b = sorted((s * tb.lo, s * tb.hi))
                lo, hi = max(lo, a), min(hi, b)
        return lo, hi

    def param_names(self, model):
        names = () if self.theta_known else ("theta_scale",)
        if model == "third":
            names += ("F3",)
        elif model == "all":
            names += (shape_name(self.law),)
        return names

    # ------------------------------------------------------------------ likelihood
    def actions(self, model, phi):
        """``S`` of every point (``nan`` outside the model's domain)."""
        out = np.empty(len(self.cells))
        for c, (st, s) in enumerate(self.cells):
            if st.ratio == 0 or model == "gaussian":
                out[c] = st.S_gauss
            elif model == "all" and self.law in SHAPE_GRIDS:
                out[c] = self.tables[(st, "all", s)](float(phi))
            else:
                out[c] = self.tables[(st, model, 0)](float(s * phi))
        return out[self.cell]

    def _split(self, model, x):
        x = np.atleast_1d(np.asarray(x, float))
        u = 0.0 if self.theta_known else x[0]
        phi = x[-1] if model != "gaussian" else 0.0
        return u, phi

    def log_T_base(self, model, x):
        """``S_i / (c_2 theta_i)`` (the part of ``log T`` without the prefactor)."""
        u, phi = self._split(model, x)
        return self.actions(model, phi) / (math.exp(u) * self.theta)

    def _profile_nu(self, c, nu0=None):
        """``min_nu`` of ``-log L`` at ``log T = b + c + A nu``: Newton (convex); returns
        ``(nll, nu)``."""
        n, t, A, w = self.n, self.t, self.A, self.prior_w
        base = self.b + c
        k = A.shape[1]
        if nu0 is None:
            nu = np.zeros(k)
            for j in range(k):
                sel = A[:, j] != 0
                if w[j] == 0 and n[sel].sum() > 0:
                    nu[j] = math.log(np.sum(t[sel] * np.exp(-base[sel])) / n[sel].sum())
        else:
            nu = np.array(nu0, float)
        def f(nu):
            L = base + A @ nu
            return float(np.sum(n * L + t * np.exp(-L)) + 0.5 * np.sum(w * nu**2))
        val = f(nu)
        for _ in range(50):
            if k == 0:
                break
            L = base + A @ nu
            e = t * np.exp(-L)
            g = A.T @ (n - e) + w * nu
            H = (A.T * e) @ A + np.diag(w)
            step = np.linalg.solve(H + 1e-300 * np.eye(k), g)
            lam = 1.0
            while True:
                new = nu - lam * step
                fv = f(new)
                if fv <= val + 1e-12 * abs(val) or lam < 1e-8:
                    break
                lam *= 0.5
            done = abs(val - fv) < 1e-11 * max(1.0, abs(val))
            nu, val = new, fv
            if done:
                break
        return val, nu

    def _nll_c(self, c):
        """``min_nu -log L`` at ``log T = b + c + A nu`` (closed form for free, disjoint
        prefactor groups; else Newton)."""
        if self._groups is None:
            return self._profile_nu(c)[0]
        L = self.b + c
        val = float(np.sum(self.n * L))
        for sel, ng in self._groups:
            if ng > 0:
                val += ng * math.log(np.sum(self.t[sel] * np.exp(-L[sel])) / ng) + ng
            else:  # a group without escapes and a fixed prefactor: Z enters through t / T only
                val += float(np.sum(self.t[sel] * np.exp(-L[sel])))
        return val

    def _prof_u(self, S):
        """``(min_u nll, u)`` at the actions ``S`` of the points."""
        inv = 1.0 / self.theta
        if self.theta_known:
            return self._nll_c(S * inv), 0.0
        if self._groups is not None and all(ng > 0 for _, ng in self._groups):
            return self._newton_w(S * inv)
        if self.A.shape[1] > 0:
            return self._newton_joint(S * inv)
        r = optimize.minimize_scalar(lambda u: self._nll_c(S * inv * math.exp(-u)), bounds=LOG_C2_RANGE,
                                     method="bounded", options={"xatol": 1e-9})
        return float(r.fun), float(r.x)

    def _newton_w(self, a):
        """``min over w = 1/c_2`` of ``sum_i n_i (b_i + a_i w) + sum_g N_g log(sum_g t e^-(b + a w)
        / N_g)``: convex in ``w`` (each group's term is ``N_g`` times a log-sum-exp), so Newton's
        method (safeguarded to the range of ``c_2``) converges in a few steps."""
        n, t, b = self.n, self.t, self.b
        na = float(np.dot(n, a))
        w_lo, w_hi = math.exp(-LOG_C2_RANGE[1]), math.exp(-LOG_C2_RANGE[0])
        w = 1.0
        for _ in range(60):
            g, h = na, 0.0
            for sel, ng in self._groups:
                aa = a[sel]
                lw = -(b[sel] + aa * w)
                e = t[sel] * np.exp(lw - lw.max())
                se = e.sum()
                m1 = float(np.dot(e, aa)) / se
                m2 = float(np.dot(e, aa * aa)) / se
                g -= ng * m1
                h += ng * (m2 - m1 * m1)
            step = g / h if h > 0 else math.copysign(w, -g)
            w_new = min(max(w - step, w_lo), w_hi)
            if abs(w_new - w) <= 1e-13 * w:
                w = w_new
                break
            w = w_new
        return self._nll_c(a * w), -math.log(w)

    def _newton_joint(self, a):
        """``min over (w = 1/c_2, nu)`` of ``-log L`` at ``log T = b + a w + A nu`` with the
        nuisances' Gaussian priors: convex (``log T`` is linear in ``(w, nu)``), Newton's method with
        backtracking, ``w`` kept in the range of ``c_2``."""
        n, t, A, wp = self.n, self.t, self.A, self.prior_w
        w_lo, w_hi = math.exp(-LOG_C2_RANGE[1]), math.exp(-LOG_C2_RANGE[0])
        _, nu = self._profile_nu(a)
        v = np.r_[1.0, nu]
        M = np.column_stack([a, A])
        W = np.r_[0.0, wp]

        def f(v):
            L = self.b + M @ v
            return float(np.sum(n * L + t * np.exp(-L)) + 0.5 * np.sum(W * v * v))
        val = f(v)
        for _ in range(100):
            L = self.b + M @ v
            e = t * np.exp(-L)
            g = M.T @ (n - e) + W * v
            H = (M.T * e) @ M + np.diag(W)
            step = np.linalg.solve(H, g)
            lam = 1.0
            while True:
                new = v - lam * step
                new[0] = min(max(new[0], w_lo), w_hi)
                fv = f(new)
                if fv <= val or lam < 1e-10:
                    break
                lam *= 0.5
            done = val - fv < 1e-12 * max(1.0, abs(val))
            v, val = new, min(fv, val)
            if done:
                break
        return val, -math.log(v[0])

    def nll(self, model, x):
        """``-log L`` (constant dropped) with the prefactors profiled out; ``inf`` outside the
        model's domain."""
        c = self.log_T_base(model, x)
        if not np.all(np.isfinite(c)):
            return math.inf
        return self._nll_c(c)

    def nll_saturated(self):
        """``-log L`` of the saturated model ``T_i = t_i/n_i``."""
        n, t = self.n, self.t
        pos = n > 0
        return float(np.sum(n[pos] * np.log(t[pos] / n[pos]) + n[pos]))

    # ------------------------------------------------------------------ maximum and profiles
    def bounds(self, model):
        b = [] if self.theta_known else [LOG_C2_RANGE]
        if model != "gaussian":
            b.append(self.shape_domain(model))
        return b

    def _prof_phi(self, model, phi):
        S = self.actions(model, phi)
        if not np.all(np.isfinite(S)):
            return math.inf, 0.0
        return self._prof_u(S)

    def fit(self, model) -> Fit:
        """The maximum likelihood of ``model``: the shape on a grid and Brent's method, ``c_2`` by
        Brent's method inside."""
        names = self.param_names(model)
        if model == "gaussian":
            val, u = self._prof_u(self.actions(model, 0.0))
            x = np.zeros(0) if self.theta_known else np.array([u])
            return Fit(model, names, x, val, len(names) + len(self.nu_names), self._nu(model, x))
        lo, hi = self.shape_domain(model)
        grid = np.linspace(lo, hi, 15)
        vals = [self._prof_phi(model, g)[0] for g in grid]
        j = int(np.argmin(vals))
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        r = optimize.minimize_scalar(lambda v: self._prof_phi(model, v)[0], bounds=(a, b), method="bounded",
                                     options={"xatol": 1e-10 * max(1.0, abs(hi - lo))})
        phi = float(r.x) if r.fun <= vals[j] else float(grid[j])
        val, u = self._prof_phi(model, phi)
        x = np.array([phi] if self.theta_known else [u, phi])
        return Fit(model, names, x, val, len(names) + len(self.nu_names), self._nu(model, x))

    def _nu(self, model, x):
        return self._profile_nu(self.log_T_base(model, x))[1]

    def profile(self, fit: Fit, name: str, value: float) -> float:
        """``min -log L`` with parameter ``name`` held at ``value``."""
        if name != "theta_scale":
            return self._prof_phi(fit.model, value)[0]
        if fit.model == "gaussian":
            return self.nll("gaussian", [value])
        lo, hi = self.shape_domain(fit.model)
        r = optimize.minimize_scalar(lambda v: self.nll(fit.model, [value, v]), bounds=(lo, hi),
                                     method="bounded", options={"xatol": 1e-10 * max(1.0, hi - lo)})
        return float(r.fun)

    def interval(self, fit: Fit, name: str, level: float = CHI2_95):
        """The profile-likelihood interval ``2 (min_rest -log L - nll_max) <= level``: ``(lo, hi,
        closed_lo, closed_hi)`` (an end not closed is the edge of the parameter's range)."""
        j = fit.names.index(name)
        lo_b, hi_b = self.bounds(fit.model)[j]
        v0 = float(fit.x[j])

        def g(v):
            return 2.0 * (self.profile(fit, name, v) - fit.nll) - level
        ends = []
        for edge in (lo_b, hi_b):
            if g(edge) < 0 or not math.isfinite(g(edge)) and g(v0 + 0.999 * (edge - v0)) < 0:
                ends.append((edge, False))
                continue
            # the profile may be inf at the edge (outside a table): bracket from inside
            a, e = v0, edge
            while not math.isfinite(g(e)):
                e = a + 0.5 * (e - a)
            ends.append((optimize.brentq(g, a, e, xtol=1e-10 * max(1.0, abs(v0)), rtol=1e-10), True))
        return ends[0][0], ends[1][0], ends[0][1], ends[1][1]

    # ------------------------------------------------------------------ simulation of data
    def expected_T(self, model, x, nu):
        """``T_i`` of the model at parameters ``x`` and prefactor nuisances ``nu``."""
        return np.exp(self.b + self.log_T_base(model, x) + self.A @ np.asarray(nu, float))

    def f3_of(self, value):
        """``F3`` of the all-cumulant model's parameter."""
        return float(value) if self.law not in SHAPE_GRIDS else law_f3(self.law, float(value))
