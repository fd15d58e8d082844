"""escape.noise's laws: cumulants, generating functions, the map from the groups, Problem's law
fields and their archive dicts."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from escape.noise import (
    LAWS,
    Binomial,
    BiPoisson,
    Exponential,
    Groups,
    Poisson,
    noise_from_options,
)
from escape.problem import Problem

#: One law of each kind with moderate numbers (about 5 pulses per unit time).
LAW_CASES = [Poisson(0.0, 0.7, 5.0), BiPoisson(0.0, 0.7, 5.0, 2.0), Exponential(0.0, 0.7, 5.0),
             Binomial(0.0, 0.7, 8.0, 0.3)]
IDS = [n.name for n in LAW_CASES]
SHAPES = {"poisson": None, "bipoisson": 0.4, "exponential": None, "binomial": 0.3}
ROOT = Path(__file__).resolve().parents[2]
#: the two committed GPU exports of scripts/laws_gpu.toml (docs/laws.md, "GPU simulations")
GPU_EXPORTS = [ROOT / "docs" / "data" / n for n in ("laws_gpu_summaries.json",
                                                    "laws_gpu_rest_summaries_h100_2026-12-22.json")]
#: the exponential points rerun with kernel version 14 (the core's 40, then the 8 of S/theta 12, 13)
V14_EXPORTS = [ROOT / "docs" / "data" / f"laws_gpu_{n}_v14_summaries_h100_2026-12-22.json"
               for n in ("core_exponential", "exponential_tail")]


def _run_ids(paths) -> set:
    """The run ids of the summary exports ``paths`` (``scripts/analyze_summaries.py --export``)."""
    return set().union(*(json.loads(Path(p).read_text())["runs"] for p in paths))


def _script(name: str):
    """The module scripts/NAME.py (the scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("law", LAW_CASES, ids=IDS)
def test_cumulants_are_the_derivatives_of_K(law):
    # kappa_1, kappa_2 from K', K'' at 0 (closed forms of the law's unit function); kappa_3,
    # kappa_4 by central differences of K'' (step h: error h^2 kappa_5/6 ~ 1e-8 relative)
    assert law.cgf(0.0) == 0.0
    assert law.cgf(0.0, 1) == pytest.approx(law.kappa(1), rel=1e-14)
    assert law.cgf(0.0, 2) == pytest.approx(law.kappa(2), rel=1e-14)
    h = 1e-4 / law.lam
    k3 = (law.cgf(h, 2) - law.cgf(-h, 2)) / (2 * h)
    k4 = (law.cgf(h, 2) - 2 * law.cgf(0.0, 2) + law.cgf(-h, 2)) / h**2
    assert k3 == pytest.approx(law.kappa(3), rel=1e-7)
    assert k4 == pytest.approx(law.kappa(4), rel=1e-5)  # second difference: rounding eps/h^2
    # K' and K'' against differences of K at points well inside the domain (and near 0, where
    # the unit functions switch to their series)
    p = np.array([-1.3, -0.2, -3e-4, 2e-5, 0.37, 0.8]) / law.lam
    e = 1e-6 / law.lam
    np.testing.assert_allclose(law.cgf(p, 1), (law.cgf(p + e) - law.cgf(p - e)) / (2 * e), rtol=1e-7)
    np.testing.assert_allclose(law.cgf(p, 2), (law.cgf(p + e, 1) - law.cgf(p - e, 1)) / (2 * e), rtol=1e-7)


def test_cumulant_tables():
    q, tau = 0.4, 0.3
    lam, r = 0.7, 5.0
    b = BiPoisson(0.0, lam, r, q * r)
    x = Binomial(0.0, lam, r, tau)
    e = Exponential(0.0, lam, r)
    for n in range(1, 7):
        assert b.kappa(n) == pytest.approx(lam**n * (r + (-1) ** n * q * r), rel=1e-14)
        assert e.kappa(n) == pytest.approx(math.factorial(n) * lam**n * r, rel=1e-14)
    c = [tau, tau * (1 - tau), tau * (1 - tau) * (1 - 2 * tau), tau * (1 - tau) * (1 - 6 * tau + 6 * tau**2)]
    for n, cn in enumerate(c, start=1):
        assert x.kappa(n) == pytest.approx(r * lam**n * cn, rel=1e-13)
    assert Binomial(0.0, 1.0, 1.0, 0.5).kappa(3) == 0.0  # the sign change of kappa_3 at 1/2


def _sample(law, n, rng):
    """``n`` draws of ``Z_1 = integral_0^1 zeta dt`` (binomial: an integer number of attempts)."""
    if isinstance(law, Binomial):
        return law.lam * rng.binomial(int(round(law.rate)), law.transmission, n)
    k = rng.poisson(law.rate, n)
    if isinstance(law, BiPoisson):
        return law.lam * (k - rng.poisson(law.rate_back, n))
    if isinstance(law, Exponential):
        out = np.zeros(n)
        pos = k > 0
        out[pos] = rng.gamma(k[pos], law.lam)
        return out
    return law.lam * k


@pytest.mark.parametrize("law", LAW_CASES, ids=IDS)
def test_cumulants_against_sampled_moments(law):
    """Sample cumulants k_1..k_4 of ``Z_1`` within 5 standard errors (influence functions) of
    ``kappa_n`` (per unit time, so ``kappa_n`` of ``Z_1``)."""
    rng = np.random.default_rng(20240514 + len(law.name))
    x = _sample(law, 2_000_000, rng)
    d = x - x.mean()
    m2, m3, m4 = (np.mean(d**k) for k in (2, 3, 4))
    est = [x.mean(), m2, m3, m4 - 3 * m2**2]
    infl = [d, d**2 - m2, d**3 - m3 - 3 * m2 * d, d**4 - m4 - 4 * m3 * d - 6 * m2 * (d**2 - m2)]
    for n, (k, f) in enumerate(zip(est, infl, strict=True), start=1):
        se = np.std(f) / math.sqrt(x.size)
        assert abs(k - law.kappa(n)) < 5 * se, (law.name, n, k, law.kappa(n), se)
        assert se < 0.05 * abs(law.kappa(n))  # the check has teeth


@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("ratio, current", [(0.3, 0.015), (1.0, 1 / 32), (0.6, 0.12)])
def test_groups_round_trip_every_law(name, ratio, current):
    cls = LAWS[name]
    grp = Groups(0.00042, ratio, current)
    n = cls.from_groups(grp, alpha=0.5, shape=SHAPES[name])
    g = n.to_groups(0.5)
    assert (g.theta, g.ratio, g.current) == pytest.approx((0.00042, ratio, current), rel=1e-14)
    if SHAPES[name] is not None:
        assert n.shape == pytest.approx(SHAPES[name], rel=1e-14)
    assert n.theta(0.5) == pytest.approx(0.5 * n.D + n.kappa(2), rel=1e-14)
    a = cls.wkb_groups_from(grp, SHAPES[name])
    b = n.wkb_groups(0.5)
    assert a.keys() == b.keys()
    for k in a:
        assert b[k] == (a[k] if k == "law" else pytest.approx(a[k], rel=1e-14)), k
    # the shot share from the WKB groups, and the current of a ratio scan at fixed lam/theta
    assert cls.shot_share(a["lam_over_theta"], a["current"], n.shape) == pytest.approx(ratio, rel=1e-14)
    assert cls.current_from(ratio, a["lam_over_theta"], SHAPES[name]) == pytest.approx(current, rel=1e-14)
    # the Problem: raw fields round trip through its dict, groups and cumulants
    p = Problem.from_groups(0.00042, ratio, current, law=name, sign=-1,
                            **({cls.shape_option: SHAPES[name]} if cls.shape_option else {}))
    assert Problem.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    assert p.noise == n and p.law == name
    assert (p.theta, p.ratio, p.current) == pytest.approx((0.00042, ratio, current), rel=1e-14)
    assert p.cumulant(3) == -n.kappa(3) and p.cumulant(4) == n.kappa(4) and p.cumulant(1) == 0.0
    assert p.wkb_groups == {"alpha": 0.5, **b, "sign": -1}


def test_law_map_closed_forms():
    # DESIGN table: bipoisson lam = r theta (1-q)/((1+q) I), Lf = I/(lam (1-q)); exponential
    # lam = r theta/(2 I); binomial lam = r theta/(I (1-tau)), f = I/(lam tau)
    th, r, cur, q, tau = 0.002, 0.7, 0.05, 0.25, 0.35
    b = BiPoisson.from_groups(Groups(th, r, cur), alpha=0.5, shape=q)
    assert b.lam == pytest.approx(r * th * (1 - q) / ((1 + q) * cur), rel=1e-15)
    assert b.rate == pytest.approx(cur / (b.lam * (1 - q)), rel=1e-15)
    assert b.rate_back == pytest.approx(q * b.rate, rel=1e-15)
    e = Exponential.from_groups(Groups(th, r, cur), alpha=0.5)
    assert e.lam == pytest.approx(r * th / (2 * cur), rel=1e-15)
    assert e.rate == pytest.approx(cur / e.lam, rel=1e-15)
    x = Binomial.from_groups(Groups(th, r, cur), alpha=0.5, shape=tau)
    assert x.lam == pytest.approx(r * th / (cur * (1 - tau)), rel=1e-15)
    assert x.rate == pytest.approx(cur / (x.lam * tau), rel=1e-15)
    for n in (b, e, x):
        assert n.D == pytest.approx((1 - r) * th / 0.5, rel=1e-15)


#: Poisson Problem dicts recorded on main before the laws (json.dumps of to_dict()).
POISSON_DICTS = [
    (((0.00042, 0.6, 0.03), {"sign": -1, "alpha": 0.3}),
     '{"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965}, "alpha": 0.3, '
     '"D": 0.0005600000000000001, '
     '"lam": 0.0084, "rate": 3.571428571428571, "sign": -1, "dt": 0.05, "x_exit": 0.41080791374309933, '
     '"scheme": "count", "precision": "float32"}'),
    (((0.0012, 1.0, 1 / 32), {"scheme": "exact", "precision": "float64"}),
     '{"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965}, "alpha": 0.5, "D": 0.0, "lam": 0.0384, '
     '"rate": 0.8138020833333334, "sign": 1, "dt": 0.05, "x_exit": 0.41080791374309933, "scheme": "exact", '
     '"precision": "float64"}'),
    (((0.001, 0.0, None), {}),
     '{"potential": {"name": "cubic", "a": 0.0093101, "b": 0.4965}, "alpha": 0.5, "D": 0.002, "lam": 0.0, '
     '"rate": 0.0, "sign": 1, "dt": 0.05, "x_exit": 0.41080791374309933, "scheme": "count", '
     '"precision": "float32"}'),
]


@pytest.mark.parametrize("args, text", POISSON_DICTS)
def test_poisson_dicts_bit_identical(args, text):
    p = Problem.from_groups(*args[0], **args[1])
    assert json.dumps(p.to_dict()) == text
    assert Problem.from_dict(json.loads(text)) == p and p.law == "poisson"
    assert Problem.from_groups(*args[0], law="poisson", **args[1]) == p


def test_law_dicts_record_the_law():
    p = Problem.from_groups(0.00042, 0.6, 0.03, law="binomial", transmission=0.3)
    d = p.to_dict()
    assert (d["law"], d["rate_back"], d["transmission"]) == ("binomial", 0.0, 0.3)
    assert list(d)[-3:] == ["law", "rate_back", "transmission"]
    old = {k: v for k, v in d.items() if k not in ("law", "rate_back", "transmission")}
    assert Problem.from_dict(old).law == "poisson"  # a dict without a law reads as Poisson


@pytest.mark.parametrize("make, text", [
    (lambda: BiPoisson(0.0, 0.1, 2.0, 2.0), "^rate_back must be < rate"),
    (lambda: BiPoisson(0.0, 0.1, 2.0, -1.0), "^rate_back must be finite"),
    (lambda: Binomial(0.0, 0.1, 2.0, 1.0), r"^transmission must be finite and in \(0, 1\)"),
    (lambda: Binomial(0.0, 0.1, 2.0), "^transmission must be given"),
    (lambda: BiPoisson.from_groups(Groups(0.1, 0.5, 0.1), alpha=0.5, shape=1.0),
     r"^back_ratio must be finite and in \[0, 1\)"),
    (lambda: BiPoisson.from_groups(Groups(0.1, 0.5, 0.1), alpha=0.5), "^back_ratio must be given"),
    (lambda: Exponential.from_groups(Groups(0.1, 0.5, 0.1), alpha=0.5, shape=0.3), "has no shape"),
    (lambda: Problem(lam=0.1, rate=1.0, rate_back=0.5),
     r"^rate_back belongs to law bipoisson \(got law poisson\)$"),
    (lambda: Problem(lam=0.1, rate=1.0, transmission=0.5, law="bipoisson"),
     r"^transmission belongs to law binomial \(got law bipoisson\)$"),
    (lambda: Problem(lam=0.1, rate=1.0, law="gamma"),
     "^law must be one of poisson, bipoisson, exponential, binomial"),
    (lambda: Problem(lam=0.1, rate=1.0, law="binomial"), r"^transmission must be finite and in \(0, 1\)"),
    (lambda: Problem.from_groups(0.1, 0.5, 0.1, transmission=0.3),
     r"^transmission belongs to law binomial \(got law poisson\)"),
])
def test_law_validation_names_the_field(make, text):
    with pytest.raises(ValueError, match=text):
        make()


def test_options_pick_the_law():
    grp = {"theta": 0.00042, "ratio": 0.3, "current": 0.015}
    assert noise_from_options({**grp, "noise": "bipoisson", "back_ratio": 0.5}, alpha=0.5) == \
        BiPoisson.from_groups(Groups(**grp), alpha=0.5, shape=0.5)
    assert noise_from_options({**grp, "noise": "binomial", "transmission": 0.3}, alpha=0.5) == \
        Binomial.from_groups(Groups(**grp), alpha=0.5, shape=0.3)
    assert noise_from_options({**grp, "noise": "exponential"}, alpha=0.5) == \
        Exponential.from_groups(Groups(**grp), alpha=0.5)
    assert noise_from_options({"lam": 0.1, "rate": 3.0, "noise": "bipoisson", "rate_back": 1.0},
                              alpha=0.5) == BiPoisson(0.0, 0.1, 3.0, 1.0)
    assert noise_from_options({"lam": 0.1, "rate": 3.0, "noise": "bipoisson", "back_ratio": 0.5},
                              alpha=0.5) == BiPoisson(0.0, 0.1, 3.0, 1.5)
    assert noise_from_options({"lam": 0.1, "rate": 3.0, "noise": "binomial", "transmission": 0.2},
                              alpha=0.5) == Binomial(0.0, 0.1, 3.0, 0.2)


def test_laws_check_script_compares_each_law_with_poisson(tmp_path):
    """scripts/laws_check.py: rel = (S_fit/S_all) / (S_fit/S_all)_Poisson at the same ratio and sign,
    rel_3 the value the third-cumulant truncation would give, errors in quadrature."""
    mod = _script("laws_check")

    def row(group, sign, fit, err, s_all, s_3):
        return {"group": group, "sign": sign, "ratio": 1.0, "status": "ok", "model": "line", "S_over_dU": fit,
                "S_over_dU_err": err, "S_over_dU_all": s_all, "S_over_dU_3": s_3}

    rows = [row("lawscpu-poisson-r1.0", "+", 0.99 * 0.9, 0.003, 0.9, 0.909),
            row("lawscpu-exponential-r1.0", "+", 0.99 * 1.01 * 0.8, 0.004, 0.8, 0.84),
            row("lawscpu-binomial-tau0.7-r1.0", "-", 0.95, 0.002, 0.96, 0.94)]  # no Poisson "-": skipped
    # without a corrected fit in both rows, the straight lines of both (here they differ)
    rows += [dict(row("lawscpu-poisson-r1.0", "-", math.nan, math.nan, 1.1, 1.12), status="4 points",
                  model="none", S_over_dU_line=0.98 * 1.1, S_over_dU_line_err=0.002),
             dict(row("lawscpu-exponential-r1.0", "-", 1.2, 0.01, 1.17, 1.22),
                  S_over_dU_line=0.98 * 1.17 * 1.005, S_over_dU_line_err=0.003)]
    path = tmp_path / "a.json"
    path.write_text(json.dumps({"groups": rows}))
    res = mod.check(ROOT / "scripts" / "laws_cpu.toml", path)
    minus = {r["group"]: r for r in res if r["sign"] == "-"}
    assert set(minus) == {"lawscpu-poisson-r1.0", "lawscpu-exponential-r1.0"}
    m = minus["lawscpu-exponential-r1.0"]
    assert m["model"] == "line" and m["S_over_dU"] == pytest.approx(0.98 * 1.17 * 1.005, rel=1e-12)
    assert m["rel"] == pytest.approx(1.005, rel=1e-12)
    err_minus = 1.005 * math.hypot(0.003 / (0.98 * 1.17 * 1.005), 0.002 / (0.98 * 1.1))
    assert m["rel_err"] == pytest.approx(err_minus, rel=1e-12)
    out = {r["group"]: r for r in res if r["sign"] == "+"}
    assert set(out) == {"lawscpu-poisson-r1.0", "lawscpu-exponential-r1.0"}
    e = out["lawscpu-exponential-r1.0"]
    assert e["law"] == "exponential" and e["dev"] == pytest.approx(0.99 * 1.01 - 1, rel=1e-12)
    assert e["rel"] == pytest.approx(1.01, rel=1e-12)
    assert e["rel_3"] == pytest.approx((0.84 / 0.8) / (0.909 / 0.9), rel=1e-12)
    err = 1.01 * math.hypot(0.004 / 0.8 / (0.99 * 1.01), 0.003 / 0.9 / 0.99)
    assert e["rel_err"] == pytest.approx(err, rel=1e-12)
    assert e["z_all"] == pytest.approx(0.01 / err, rel=1e-12)
    assert out["lawscpu-poisson-r1.0"]["rel"] == 1.0 and "z_all" not in out["lawscpu-poisson-r1.0"]


def test_laws_check_markdown_tables_weigh_each_law_by_its_errors(tmp_path):
    """scripts/laws_check.py --markdown: one line per finite-barrier fit, and per law the
    inverse-variance mean of corrected/all - 1 and the chi2 about each theory (rows without a
    fit left out)."""
    mod = _script("laws_check")

    def row(group, sign, fit, err, s_all, s_3, status="ok"):
        return {"group": group, "sign": sign, "ratio": 1.0, "status": status, "model": "theta",
                "S_over_dU": fit, "S_over_dU_err": err, "S_over_dU_all": s_all, "S_over_dU_3": s_3,
                "chi2": 4.0, "dof": 5}

    # exponential: +1% (2 errors of 0.5%) and -1% (1 error of 1%) about all cumulants
    rows = [row("lawscpu-exponential-r1.0", "+", 1.01 * 0.8, 0.004, 0.8, 0.8 * 1.03),
            row("lawscpu-exponential-r1.0", "-", 0.99 * 1.2, 0.012, 1.2, 1.2 * 0.97),
            row("lawscpu-poisson-r1.0", "+", 0.9, 0.003, 0.9, 0.903),
            row("lawscpu-poisson-r1.0", "-", math.nan, math.nan, 1.1, 1.12, status="4 points")]
    path = tmp_path / "a.json"
    path.write_text(json.dumps({"groups": rows}))
    text = mod.markdown(ROOT / "scripts" / "laws_cpu.toml", path)
    lines = text.splitlines()
    assert len([ln for ln in lines if ln.startswith("| exponential | 1 |")]) == 2
    assert ("| exponential | 1 | + | 0.8080 +- 0.0040 | 0.495% | 0.8000 | +1.00% (+2.0 err.) | 0.8240 |"
            in text)
    # weights 1/0.005^2 and 1/0.01^2: mean (4 * 1% - 1%) / 5 = +0.60%, error 1/sqrt(5e4) = 0.45%
    # chi2 about all: 2^2 + 1^2; about the third cumulant ((1.01 - 1.03)/0.005)^2 + ((0.99 - 0.97)/0.01)^2
    assert "| exponential | 2 | +0.60 +- 0.45% | 5.0/2 | 20.0/2 |" in text
    assert "| poisson | 1 | +0.00 +- 0.33% | 0.0/1 | 1.0/1 |" in text


@pytest.mark.data
@pytest.mark.slow  # 8 s: fits of the committed GPU summaries
def test_committed_gpu_summaries_fit_every_law_on_one_window(tmp_path, capsys):
    """scripts/analyze_summaries.py on the two committed GPU exports of scripts/laws_gpu.toml (every
    run is a point of the spec: same problem and seed), with ``--exclude`` of the S/theta = 12, 13
    indices: all 20 rows (5 laws and shapes x r = 0.6, 1 x two signs) have a finite-barrier fit
    whose window ends below S/theta = 11.5; a pattern that matches no run exits 2."""
    mod = _script("analyze_summaries")
    data = [str(p) for p in GPU_EXPORTS]
    out = tmp_path / "rows.json"
    assert mod.main([str(ROOT / "scripts" / "laws_gpu.toml"), *data, "--exclude", "*-[pm]09,*-[pm]10",
                     "--precision-json", str(out)]) == 0
    rows = json.loads(out.read_text())["groups"]
    assert len(rows) == 20 and all(r["status"] == "ok" for r in rows)
    assert max(r["S_over_theta_max"] for r in rows) < 11.5 < min(r["S_over_theta_max"] for r in rows) + 1
    capsys.readouterr()
    assert mod.main([str(ROOT / "scripts" / "laws_gpu.toml"), data[0], "--exclude", "*-x99"]) == 2
    assert "matches no run" in capsys.readouterr().err


@pytest.mark.data
def test_version_14_exponential_reruns_replace_the_earlier_runs_and_agree_with_the_theory(tmp_path, capsys):
    """The exponential law's 48 points of scripts/laws_gpu.toml rerun with kernel version 14: read
    after the two earlier exports they are refused (a run read twice) unless ``--replace``; with it
    the four exponential rows use only them (48 runs, 3 of them new) and, on every point, each is
    within 2 errors of its all-cumulant action and more than 5 from the third-cumulant one."""
    mod = _script("analyze_summaries")
    spec = str(ROOT / "scripts" / "laws_gpu.toml")
    data = [str(p) for p in GPU_EXPORTS + V14_EXPORTS]
    v14, old = _run_ids(V14_EXPORTS), _run_ids(GPU_EXPORTS)
    assert len(v14) == 48 and all(r.startswith("laws-exponential-") for r in v14) and len(v14 - old) == 3
    with pytest.raises(SystemExit, match="already read from an earlier file"):
        mod.main([spec, *data])
    out = tmp_path / "rows.json"
    assert mod.main([spec, *data, "--replace", "--precision-json", str(out)]) == 0
    assert "40 run(s) replace" in capsys.readouterr().err
    rows = [r for r in json.loads(out.read_text())["groups"] if r["group"].startswith("laws-exponential-")]
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        assert abs(r["S_over_dU"] - r["S_over_dU_all"]) < 2 * r["S_over_dU_err"]
        assert abs(r["S_over_dU"] - r["S_over_dU_3"]) > 5 * r["S_over_dU_err"]


@pytest.mark.data
def test_laws_rest2_spec_is_what_the_committed_gpu_runs_left():
    """scripts/laws_gpu_rest2.toml holds exactly the points of scripts/laws_gpu.toml that no
    committed GPU export has (the two runs of 2026-12-22 and the version-14 exponential reruns),
    with the full spec's problems and seeds (so its summaries analyse together with the others)."""
    from escape.sweep import load_spec

    full = {p.id: p for p in load_spec(ROOT / "scripts" / "laws_gpu.toml").points}
    rest = load_spec(ROOT / "scripts" / "laws_gpu_rest2.toml").points
    done = _run_ids(GPU_EXPORTS + V14_EXPORTS)
    assert done <= set(full) and len(done) == 216 and len(rest) == 24
    assert sorted(p.id for p in rest) == sorted(set(full) - done)
    for p in rest:
        assert p.problem == full[p.id].problem and p.seed == full[p.id].seed
        assert p.events == full[p.id].events and p.group == full[p.id].group


@pytest.mark.parametrize(("mf", "mb"), [(0.53, 0.265), (1.84, 0.92), (0.05, 0.0), (4.0, 3.9)])
def test_bipoisson_count_table_is_the_skellam_inversion(mf, mb):
    """``escape.simulate.skellam_table``: the count kernel's integer thresholds of the net count
    (order 0, +1, -1, ..., +6, -6). Each threshold is the largest word whose uniform ``(w + 1/2)
    2^-32`` lies at or below the CDF summed in that order (the kernel's float64 series continues
    from the returned CDF), and the probabilities are scipy's Skellam law."""
    from escape.kernels.laws import SKELLAM_TABLE
    from scipy import stats

    from escape.simulate import skellam_pmf, skellam_table

    thr, cdf_end = skellam_table(mf, mb)
    assert len(thr) == SKELLAM_TABLE == 13
    order = [0] + [s * j for j in range(1, 7) for s in (1, -1)]
    emt = math.exp(-mf) * math.exp(-mb)
    cdf = 0.0
    for i, m in enumerate(order):
        p = skellam_pmf(m, mf, mb, emt)
        ref = stats.skellam.pmf(m, mf, mb) if mb > 0 else stats.poisson.pmf(m, mf)
        assert p == pytest.approx(ref, rel=1e-12, abs=1e-300)
        cdf += p
        w = thr[i]
        if w < 2**32 - 1:  # the word w is inside, w + 1 outside
            assert (w + 0.5) * 2.0**-32 <= cdf < (w + 1.5) * 2.0**-32
    assert cdf_end == cdf
    assert list(thr) == sorted(thr)
