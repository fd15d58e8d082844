"""escape.infer: the forward model against the WKB theory, coverage and efficiency of the
profile-likelihood intervals on data drawn from the forward model (issue 32)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from escape import wkb
from escape.infer import Inference, Point, Setup, TableCache, asymmetry, build_tables, draw, infer, law_f3
from escape.potential import Cubic

ROOT = Path(__file__).resolve().parents[2]
#: The committed tables of the example's setups (ratio 0.6, current 0.05, cubic, alpha 0.5):
#: the default tests need no WKB solve for them.
TABLES = ROOT / "docs" / "data" / "infer_tables.json"
DU = Cubic().delta_U
R, I = 0.6, 0.05


def _tables(law):
    st = Setup(Cubic(), 0.5, R, I, law)
    return build_tables([st], cache=TableCache(TABLES)), st


def _points(law, escapes, x=(4.0, 5.0, 6.0)):
    return [Point(s, DU / k, R, I, escapes, 1.0, law=law, label=f"{k}{s:+d}") for k in x for s in (1, -1)]


@pytest.fixture(scope="module")
def poisson_tables():
    return _tables("poisson")


@pytest.fixture(scope="module")
def binomial_tables():
    return _tables("binomial")


def test_tables_match_direct_wkb_between_nodes(poisson_tables, binomial_tables):
    """The splines against escape.wkb.action half-way between nodes: the interpolation error
    (measured 1e-7 for F3, 1e-11 for tau) must be far below the statistical error of S at 1e6
    escapes (sqrt(2/N) theta ~ 3e-4 of S at S/theta = 5): 1e-6 relative."""
    tb, st = poisson_tables
    for kind, x in (("third", 0.75), ("all", -1.25)):
        p, c = st.params(kind, 0, x)
        assert tb[(st, kind, 0)](x) == pytest.approx(wkb.action(p, cumulants=c).S, rel=1e-6)
    tb, st = binomial_tables
    p, c = st.params("all", -1, 0.66)
    assert tb[(st, "all", -1)](0.66) == pytest.approx(wkb.action(p, cumulants=c).S, rel=1e-6)


def test_tables_first_order_slope(poisson_tables):
    """dS/d(s F3) at F3 = 0 is the first-order perturbation -(4 alpha^3/3)(r^2/I) J (docs/wkb.md).
    The spline's slope at the middle node comes from nodes 0.5 apart: its error is the curvature
    term, measured 1.3e-3 relative (the second order in F3); 5e-3 allows for it."""
    tb, st = poisson_tables
    J = wkb.perturbation_J(Cubic(), 0.5)
    slope = -(4 * 0.5**3 / 3) * (R**2 / I) * J
    for kind in ("third", "all"):
        assert float(tb[(st, kind, 0)].derivative(0.0)) == pytest.approx(slope, rel=5e-3)


def test_law_f3_values():
    """F3 = kappa_1 kappa_3/kappa_2^2 from the laws' cumulants (docs/laws.md): exact forms."""
    assert law_f3("poisson") == 1.0
    assert law_f3("exponential") == pytest.approx(1.5)
    assert law_f3("binomial", 0.3) == pytest.approx(0.4 / 0.7)
    assert law_f3("bipoisson", 0.5) == pytest.approx((0.5 / 1.5) ** 2)


def _coverage(law, tables, truth, name, seeds=100, escapes=10000):
    tb, st = tables
    inf0 = Inference(_points(law, escapes), theta_known=True, tables=tb, models=("all",))
    rng = np.random.default_rng(20261223)
    hits, values = 0, []
    for _ in range(seeds):
        pts = draw(inf0, "all", [truth], [3.6], rng)
        inf = Inference(pts, theta_known=True, tables=tb, models=("all",))
        f = inf.fit("all")
        lo, hi, *_ = inf.interval(f, name)
        hits += lo <= truth <= hi
        values.append(f.value(name))
    return hits, np.array(values)


def test_coverage_poisson_f3(poisson_tables):
    """Nominal 95% intervals of F3 hold the truth in 90-99 of 100 seeds (the binomial 90%
    interval of a 95% coverage at n = 100 is 91-99; the issue asks 90-99)."""
    hits, _ = _coverage("poisson", poisson_tables, 1.0, "F3")
    assert 90 <= hits <= 99, hits


def test_coverage_binomial_tau(binomial_tables):
    """The same for the binomial transmission tau = 0.3."""
    hits, _ = _coverage("binomial", binomial_tables, 0.3, "tau")
    assert 90 <= hits <= 99, hits


def test_efficiency_reaches_the_sqrt_2_over_n_floor(poisson_tables):
    """One theta, N escapes per sign, theta known: the fitted asymmetry log(T-/T+) spreads by
    sqrt(2/N) (its floor: the variance of log of a Gamma(N) time is psi'(N) ~ 1/N per sign), and
    F3's spread is that floor over d log(T-/T+)/dF3. Within 25% (the issue's tolerance; the
    standard error of a spread from 200 seeds is 5%)."""
    tb, st = poisson_tables
    n = 10000
    pts = _points("poisson", n, x=(5.0,))
    inf0 = Inference(pts, theta_known=True, tables=tb, models=("all",))
    rng = np.random.default_rng(7)
    asym, f3 = [], []
    for _ in range(200):
        inf = Inference(draw(inf0, "all", [1.0], [3.6], rng), theta_known=True, tables=tb, models=("all",))
        f = inf.fit("all")
        f3.append(f.value("F3"))
        asym.append(float(asymmetry(inf, "all", f.x)[st][0]))
    floor = math.sqrt(2.0 / n)
    assert np.std(asym) == pytest.approx(floor, rel=0.25)
    h = 1e-3
    slope = (asymmetry(inf0, "all", [1 + h])[st][0] - asymmetry(inf0, "all", [1 - h])[st][0]) / (2 * h)
    assert np.std(f3) == pytest.approx(floor / slope, rel=0.25)


def test_infer_recovers_and_compares_models(poisson_tables):
    """Synthetic Poisson data (F3 = 1, theta_scale = 1.01, 10^4 escapes per point at DeltaU/theta
    = 4, 5, 6): the intervals hold the truth, the Gaussian model is rejected (its deviance is
    the asymmetry's ~40 sigma squared), the all-cumulant fit is good."""
    tb, _ = poisson_tables
    inf0 = Inference(_points("poisson", 10000), tables=tb)
    pts = draw(inf0, "all", [math.log(1.01), 1.0], [3.6], np.random.default_rng(11))
    res = infer(pts, tables=tb)
    e = res["estimates"]
    assert e["F3"]["lo"] <= 1.0 <= e["F3"]["hi"]
    assert e["theta_scale"]["lo"] <= 1.01 <= e["theta_scale"]["hi"]
    assert 0.03 < e["F3"]["hi"] - e["F3"]["lo"] < 0.2  # ~ 2 x 1.96 x sqrt(2/N)/slope / sqrt(3 theta)
    lr = res["model_comparison"]["likelihood_ratio"]["all_vs_gaussian"]
    assert lr["statistic"] > 500 and lr["p_value"] < 1e-50
    assert res["model_comparison"]["preferred"] != "gaussian"
    assert res["goodness_of_fit"]["dof"] == 3 and res["goodness_of_fit"]["p_value"] > 1e-3


@pytest.mark.slow  # 4.6 s: 40 synthetic seeds
def test_barrier_term_per_sign_removes_the_bias_of_sign_dependent_prefactors(poisson_tables):
    """Data whose log Z carries c_s theta/DeltaU with c_+ = 0.6, c_- = 0.3 (a sign-dependent
    finite-barrier prefactor: 0.04-0.15 in log Z at DeltaU/theta = 4-7), 10^6 escapes per point.
    Without the term F3 comes out ~12% low, far outside its interval (the bias this systematic
    put into the GPU end-to-end run, docs/inference.md); with a free c per sign the intervals
    hold the truth. 40 seeds: at a true 95% coverage, >= 34 hits has probability 0.998
    (binomial), and the mean F3 is within 3 standard errors of 1."""
    tb, _ = poisson_tables
    pts = _points("poisson", 10**6, x=(4.0, 5.0, 6.0, 7.0))
    truth = Inference(pts, tables=tb, models=("all",), barrier="per-sign")
    assert truth.nu_names == ("log_Z", "c_barrier+", "c_barrier-")
    rng = np.random.default_rng(1)
    hits, hits_none, vals = 0, 0, []
    for _ in range(40):
        d = draw(truth, "all", [0.0, 1.0], [3.6, 0.6, 0.3], rng)
        for barrier in ("none", "per-sign"):
            inf = Inference(d, tables=tb, models=("all",), barrier=barrier)
            f = inf.fit("all")
            lo, hi, *_ = inf.interval(f, "F3")
            if barrier == "none":
                hits_none += lo <= 1.0 <= hi
                assert f.value("F3") < 0.95
            else:
                hits += lo <= 1.0 <= hi
                vals.append(f.value("F3"))
    assert hits_none == 0
    assert hits >= 34, hits
    assert abs(np.mean(vals) - 1.0) < 3 * np.std(vals) / math.sqrt(len(vals))


def test_barrier_term_needs_three_theta_a_sign(poisson_tables):
    """Two theta a sign give four rates for log Z, two c_s and the two slopes: the rank check
    says so instead of returning a number; a common c with three theta is identified."""
    tb, _ = poisson_tables
    with pytest.raises(ValueError, match="not identifiable: the finite-barrier term"):
        Inference(_points("poisson", 10**4, x=(4.0, 5.0)), tables=tb, barrier="per-sign")
    with pytest.raises(ValueError, match="not identifiable: the finite-barrier term"):
        Inference(_points("poisson", 10**4, x=(4.0, 5.0)), tables=tb, barrier="common")
    inf = Inference(_points("poisson", 10**4), tables=tb, barrier="per-sign")
    assert inf.nu_names == ("log_Z", "c_barrier+", "c_barrier-")
    with pytest.raises(ValueError, match="barrier must be one of"):
        Inference(_points("poisson", 10**4), tables=tb, barrier="yes")


#: A junction's bias scan (escape.junction, SI units): Ic = 1 uA, C = 1 pF, Q0 = 5, T = 20 mK, a
#: tunnel-junction source of I_N = 50 nA (charge e), biases s = 0.96, 0.965, 0.97 (Gaussian
#: S/theta = 7.8, 6.4, 5.1 at one theta: only the barrier changes). Its WKB tables are in TABLES.
JUNCTION = {"Ic": 1e-6, "C": 1e-12, "T": 0.02, "Q": 5, "noise_current": 5e-8, "charge": 1.0}
BIASES = (0.96, 0.965, 0.97)


@pytest.mark.slow  # 2.4 s: 40 seeds
def test_junction_bias_scan_in_si_units_recovers_f3(tmp_path):
    """Counts in seconds at three biases and both signs, drawn from the forward model (F3 = 1,
    theta_scale = 1; log Z of each bias from the turnover prefactor plus one offset), written
    as a junction CSV and read back: 40 seeds of 10^5 escapes per point, the F3 intervals hold
    the truth in >= 34 (probability 0.998 at a true 95%), and the nominal theta the junction
    gives is what theta_scale multiplies."""
    from escape.infer import read_csv
    from escape.junction import Junction

    rows = [(s, b) for b in BIASES for s in (1, -1)]
    head = "sign,Ic,C,T,bias,Q,noise_current,charge,escapes,total_time_s\n"
    p = tmp_path / "junction.csv"

    def write(times):
        body = [f"{s:+d},1e-6,1e-12,0.02,{b},5,5e-8,1,100000,{float(t)!r}\n"
                for (s, b), t in zip(rows, times, strict=True)]
        p.write_text(head + "".join(body))
    write([1.0] * len(rows))
    pts = read_csv(p)
    cache = TableCache(TABLES)
    inf0 = Inference(pts, cache=cache)
    assert not cache.dirty  # the committed tables hold this setup: no WKB solve here
    assert len({q.theta for q in pts}) == 1 and len(inf0.setups) == 3
    w = Junction(**JUNCTION, bias=0.96).omega_p0
    T = inf0.expected_T("all", [0.0, 1.0], [2.0])  # model time
    rng = np.random.default_rng(4)
    hits, vals = 0, []
    for _ in range(40):
        write([rng.gamma(100000, t) / w for t in T])
        inf = Inference(read_csv(p), tables=inf0.tables, models=("all",))
        f = inf.fit("all")
        lo, hi, *_ = inf.interval(f, "F3")
        hits += lo <= 1.0 <= hi
        vals.append(f.value("F3"))
    assert hits >= 34, hits
    assert abs(np.mean(vals) - 1.0) < 3 * np.std(vals) / math.sqrt(40)


#: The end-to-end GPU run's points (one H200, 2026-12-23; scripts/infer_e2e.py, docs/inference.md):
#: Poisson and binomial tau = 0.3 at ratio 0.6, current 0.05, DeltaU/theta = 4 .. 7 in steps of
#: 0.5, both signs, 6e5-1.7e7 escapes a point. The shape is not in the files.
E2E_GPU = ROOT / "docs" / "data" / "infer_e2e_gpu"


@pytest.mark.parametrize("law, name, truth", [("poisson", "F3", 1.0), ("binomial", "tau", 0.3)])
@pytest.mark.slow  # 6 s: WKB tables of 28 points
def test_gpu_end_to_end_needs_and_passes_with_the_barrier_term(law, name, truth):
    """At 10^6-10^7 escapes a point the constant prefactor fails the data (deviance ~110-125 on
    10 dof) and its interval misses the truth (F3 1.8% high, tau 1.5% low: 2-4 half-widths);
    with a free finite-barrier term per sign (and the 0.03 prior on log(Z+/Z-)) the fit is good
    and the 95% intervals hold the truth for both laws."""
    from escape.infer import read_csv

    pts = read_csv(E2E_GPU / f"infer_e2e_{law}.csv")
    assert len(pts) == 14 and min(p.escapes for p in pts) > 5 * 10**5
    res = {b: infer(pts, z_asym_err=0.03, barrier=b, models=("all",), cache=TableCache(TABLES))
           for b in ("none", "per-sign")}
    e = res["none"]["estimates"][name]
    assert not e["lo"] <= truth <= e["hi"]
    assert res["none"]["goodness_of_fit"]["p_value"] < 1e-10
    e = res["per-sign"]["estimates"][name]
    assert e["lo"] <= truth <= e["hi"]
    assert res["per-sign"]["goodness_of_fit"]["p_value"] > 0.05
    c2 = res["per-sign"]["estimates"]["theta_scale"]
    assert c2["lo"] <= 1.0 <= c2["hi"]


def test_one_theta_with_free_prefactor_is_not_identifiable(poisson_tables):
    tb, _ = poisson_tables
    with pytest.raises(ValueError, match="not identifiable"):
        Inference(_points("poisson", 1000, x=(5.0,)), tables=tb)


def test_prefactor_asymmetry_widens_f3(poisson_tables):
    """A prior width e of log(Z+/Z-) adds (e / slope)^2 to F3's variance: at e = 0.03 and slope
    ~0.34 per unit of F3 (DeltaU/theta = 5), the interval grows from ~0.03 to ~0.1 half-width."""
    tb, st = poisson_tables
    inf0 = Inference(_points("poisson", 10000), tables=tb)
    pts = draw(inf0, "all", [0.0, 1.0], [3.6], np.random.default_rng(5))
    w = {}
    for e in (0.0, 0.03):
        inf = Inference(pts, tables=tb, z_asym_err=e)
        f = inf.fit("all")
        lo, hi, *_ = inf.interval(f, "F3")
        w[e] = (hi - lo) / 2
    slope = np.mean(np.concatenate(list(asymmetry(inf0, "all", [0.0, 1.0 + 1e-3]).values()))
                    - np.concatenate(list(asymmetry(inf0, "all", [0.0, 1.0 - 1e-3]).values()))) / 2e-3
    expect = math.hypot(w[0.0], 1.96 * 0.03 / slope)
    assert w[0.03] == pytest.approx(expect, rel=0.2)  # the linearised sum; the fit is not exactly linear


def test_asymmetry_linear_in_the_noise_current():
    """At fixed charge lam/theta = l and theta every cumulant of the shot noise is proportional to
    the noise current I, so the asymmetry S_- - S_+ of the all-cumulant Poisson model (the forward
    model's groups, Setup.params) is linear in I at small I: its first order is the perturbation
    by the whole non-Gaussian K along the Gaussian path, -integral [K_-(p_y) - K_+(p_y)] dt with
    K_s(p) = (I/l)(e^(-s l p) - 1 + s l p) - I l p^2/2 (docs/wkb.md; the third cumulant alone,
    2 (4 alpha^3/3) I l^2 J, is 0.16% short of it at l = 12: the fifth cumulant). The deviation
    is second order: measured -1.5e-4 and -2.9e-4 at I l = 0.01 and 0.02, so it doubles with I
    (tolerance 10% on the doubling, 1e-3 on the size)."""
    from scipy.integrate import trapezoid

    t, z = wkb.gaussian_orbit(Cubic(), 0.5)
    py = z[3]
    J = wkb.perturbation_J(Cubic(), 0.5)
    l = 12.0  # noqa: E741 - the package's symbol
    rel = []
    for ratio in (0.01, 0.02):
        cur = ratio / l
        st = Setup(Cubic(), 0.5, ratio, cur, "poisson")
        dS = -np.subtract(*[wkb.action(st.params("all", 0, s * 1.0)[0]).S for s in (1, -1)])

        def k_ng(s, cur=cur):
            return (cur / l) * (np.expm1(-s * l * py) + s * l * py) - cur * l * py**2 / 2

        first = -trapezoid(k_ng(-1) - k_ng(1), t)
        rel.append(dS / first - 1)
        assert dS == pytest.approx(2 * (4 * 0.5**3 / 3) * cur * l**2 * J, rel=3e-3)
    assert abs(rel[0]) < 1e-3 and abs(rel[1]) < 2e-3
    assert rel[1] / rel[0] == pytest.approx(2.0, rel=0.1)


def test_third_cumulant_correction_fades_with_the_barrier():
    """At fixed kappa_3/theta^2 the relative correction (S_- - S_+)/(2 S_G) of the third-cumulant
    model tends to zero with the cubic's a (the barrier DeltaU ~ a^(3/2)): in the overdamped limit
    J -> (16/15) a^(5/2) b^(-1/2)/alpha^2, so (S_- - S_+)/(2 S_G) -> (8/15)(kappa_3/theta^2) a.
    At a/16 and a/64 (omega_0/alpha = 0.37, 0.18) J/(a DeltaU) is 0.3% and 0.07% below its
    limit 0.8/alpha^2; the tolerance 1% also covers the second order in kappa_3 (0.1%)."""
    a0, b = Cubic().a, Cubic().b
    k3 = R**2 / I
    for f in (16.0, 64.0):
        pot = Cubic(a=a0 / f, b=b)
        st = Setup(pot, 0.5, R, I, "poisson")
        S = {s: wkb.action(st.params("third", 0, float(s))[0], cumulants="3").S for s in (1, -1)}
        rel = (S[-1] - S[1]) / (2 * st.S_gauss)
        assert rel == pytest.approx((8 / 15) * k3 * pot.a, rel=0.01)


def test_gaussian_control_and_per_sign_and_first_order(poisson_tables):
    """Gaussian controls (ratio 0) share the common prefactor and pin it; per-sign prefactors and
    the first-order third model run on the same data and hold the truth (F3 = 1, theta_scale = 1;
    the first-order model is within its own ~1e-3 accuracy of the WKB truncation at F3 = 1)."""
    tb, _ = poisson_tables
    pts = _points("poisson", 20000) + [Point(1, DU / k, 0.0, None, 20000, 1.0, label=f"g{k}") for k in X6]
    inf0 = Inference(pts, tables=tb)
    data = draw(inf0, "all", [0.0, 1.0], [3.6], np.random.default_rng(3))
    r = infer(data, tables=tb)
    assert r["estimates"]["F3"]["lo"] <= 1.0 <= r["estimates"]["F3"]["hi"]
    assert r["models"]["all"]["nuisance"]["log_Z"] == pytest.approx(3.6, abs=0.02)
    shot = [p for p in data if p.ratio > 0]
    rp = infer(shot, tables=tb, prefactor="per-sign", models=("gaussian", "all"))
    assert rp["estimates"]["F3"]["lo"] <= 1.0 <= rp["estimates"]["F3"]["hi"]
    assert set(rp["models"]["all"]["nuisance"]) == {"log_Z+", "log_Z-"}
    inf1 = Inference(shot, models=("third",), first_order=True)
    f = inf1.fit("third")
    lo, hi, *_ = inf1.interval(f, "F3")
    assert lo <= 1.0 <= hi


X6 = (4.0, 5.0, 6.0)
