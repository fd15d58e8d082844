"""``escape figures``: every file from a small real archive; theory-only when a scan is absent."""

import os
import struct
from pathlib import Path

import numpy as np
import pytest

from escape.analysis import analyze, theory_curves
from escape.analysis import poisson_data as _poisson_data
from escape.analysis import ratio_data as _ratio_data
from escape.sweep import parse_spec, run_sweep

NAMES = ("fig1b", "fig1c", "fig2", "fig3", "fig4", "fig5", "fig6")

# Tiny barriers (DeltaU/theta ~ 1-1.4) and few escapes: each point is ~1e6-1e7 particle-steps.
SPEC = """format = 1
[sweep]
name = "figs"
seed = 5
[defaults]
particles = 8
events = 60
[groups."ratio-r0.300"]
scan = "ratio"
theta_ref = 0.0012
meta = {{lam_over_theta = 20.0}}
[groups."poisson-invI8"]
scan = "poisson"
theta_ref = 0.0012
{points}
"""


def _points():
    out = []
    for gid, ratio, current in (("ratio-r0.300", 0.3, 0.015), ("poisson-invI8", 1.0, 0.125)):
        for sign in "+-":
            for k, th in enumerate((0.0017, 0.0012)):
                out.append(f'[[points]]\nid = "{gid}-{"p" if sign == "+" else "m"}{k}"\ngroup = "{gid}"\n'
                           f'sign = "{sign}"\ntheta = {th}\nratio = {ratio}\ncurrent = {current}\n')
    return "\n".join(out)


@pytest.fixture(scope="module")
def small_archive(tmp_path_factory):
    os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-sweep")
    d = tmp_path_factory.mktemp("figs")
    path = d / "small.h5"
    run_sweep(parse_spec(SPEC.format(points=_points())), path, device="cpu", progress=False)
    return path


def _png_size(p: Path) -> tuple[int, int]:
    head = p.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def _shown(ax) -> int:
    """Data artists of an axes inside its frame: lines in data coordinates (not the
    axhline/axvline references, whose transform is blended with axes coordinates) with a finite
    point within the view limits. 0 for an empty panel."""
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    n = 0
    for ln in ax.get_lines():
        if ln.get_transform() is not ax.transData or not ln.get_visible():
            continue
        xy = np.asarray(ln.get_xydata(), float).reshape(-1, 2)
        n += bool(np.any((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)))
    return n


def _panels_show_data(fig, name):
    """Every visible axes of a figure shows data (``_shown``; ``get_xlim`` applies the pending
    autoscaling, as saving would): no empty panel."""
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes, name
    for ax in axes:
        assert _shown(ax) > 0, f"{name}: panel {ax.get_title() or ax.get_title(loc='left')!r} is empty"


def test_empty_panel_detector_sees_an_empty_panel():
    """``_shown`` counts only data in the frame: a reference line (axhline) or a point outside
    the view limits is an empty panel, as in the slopes figures of the quick run before."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(1, 3)
    a.axhline(1.0)
    b.plot([5.0], [5.0], "o")
    b.set_xlim(0, 1)
    c.errorbar([0.5], [0.5], yerr=[0.1], marker="o")
    assert (_shown(a), _shown(b), _shown(c)) == (0, 0, 1)
    with pytest.raises(AssertionError, match="empty"):
        _panels_show_data(fig, "test")
    plt.close(fig)


@pytest.mark.slow  # 13 s: every figure drawn
def test_figures_command_writes_every_file(small_archive, tmp_path, monkeypatch, capsys):
    """``escape figures`` on a small archive: every file named, each figure with data in every
    panel; a figure with nothing to draw is not written and said so on stderr."""
    import escape.figures as F  # noqa: N812
    from escape.cli import main

    real = F._save

    def checked(fig, out, name, formats):
        _panels_show_data(fig, name)
        return real(fig, out, name, formats)

    monkeypatch.setattr(F, "_save", checked)
    out = tmp_path / "figs"
    assert main(["figures", str(small_archive), "--out", str(out)]) == 0
    r = capsys.readouterr()
    for name in (*NAMES, "slopes_ratio", "slopes_poisson"):
        png, pdf = out / f"{name}.png", out / f"{name}.pdf"
        w, h = _png_size(png)
        assert w > 300 and h > 200
        assert pdf.read_bytes()[:5] == b"%PDF-"
        assert f"{name}: " in r.out
    # The archive has a ratio group at r = 0.3, I = 0.015: Fig. 2 uses it; Figs. 3-6 have data.
    assert "fig2: group ratio-r0.300" in r.out
    assert "fig3: 1 group(s) of the ratio scan" in r.out
    assert "fig5: 1 group(s) of the Poisson scan" in r.out
    # two points a sign: one local slope each, no finite-barrier fit
    assert "slopes_ratio: 1 groups (0 with a finite-barrier fit)" in r.out
    # no Fig. 2 group: no slopes_fig2 file, one line on stderr, nothing on stdout
    assert not (out / "slopes_fig2.png").exists() and "slopes_fig2" not in r.out
    assert [ln for ln in r.err.splitlines() if "slopes_fig2" in ln] == [
        "escape figures: slopes_fig2: skipped: no group of scan 'fig2' in the archive"]


def _quick_like_analysis(theory_actions: bool = True):
    """The analysis of the quick spec (``scripts/paper_quick.toml``: a Gaussian group, three
    ratio and three Poisson groups, 4-5 points a sign at DeltaU/theta 2-5) on synthetic times
    ``T = 5 exp(S/theta) (1 + 0.01 z)``, ``z`` standard normal, errors 1%, ``S`` the spec's WKB
    action (``meta.S_grid_*``); the WKB actions of the groups from the same meta (no solve)."""
    import dataclasses
    import types

    from escape.analysis import TheoryAction, analyze_runs
    from escape.sweep import load_spec

    sw = load_spec(Path(__file__).resolve().parents[2] / "scripts" / "paper_quick.toml")
    rng = np.random.default_rng(3)

    def action(gid, sign):
        m = sw.groups[gid].meta
        return m["S_grid_plus" if sign > 0 or "S_grid_minus" not in m else "S_grid_minus"]

    runs = {}
    for p in sw.points:
        z = rng.standard_normal()
        T = 5.0 * np.exp(action(p.group, p.problem.sign) / p.problem.theta) * (1 + 0.01 * z)  # noqa: N806
        runs[p.id] = types.SimpleNamespace(mean_time=T, stderr=0.01 * T, naive_mean=T, events=p.events,
                                           censored=0, particle_steps=1000, wall_s=0.1)
    res = analyze_runs(sw, runs, theory=False)
    if not theory_actions:
        return res
    groups = {}
    for gid, g in res.groups.items():
        blocks = {}
        for s, b in g.signs():
            S = action(gid, s)  # noqa: N806
            th = TheoryAction(S=S, S_over_dU=S / g.delta_U, exists=True, status="spec meta")
            blocks["plus" if s > 0 else "minus"] = dataclasses.replace(b, theory={"all": th, "3": th})
        groups[gid] = dataclasses.replace(g, **blocks)
    return dataclasses.replace(res, groups=groups)


def _markers(ax, marker):
    return np.concatenate([ln.get_xydata() for ln in ax.get_lines() if ln.get_marker() == marker]
                          or [np.empty((0, 2))])


def test_quick_figures_show_what_the_data_support(captured, tmp_path, monkeypatch):
    """The quick run's layout (no finite-barrier fit but the Gaussian group's): every panel of
    every figure shows data; the slopes show the local slopes and the fits that exist; Fig. 2(b)
    zooms; Fig. 5(a) and 6(a) span the data, the theory inside the frame; Fig. 3's Gaussian
    point is one star from the more precise fit."""
    from escape import wkb
    from escape.figures import draw_result

    def boom(self, params):
        raise AssertionError("solved although the curves are in docs/data/theory_curves.json")

    monkeypatch.setattr(wkb.ActionChain, "action", boom)
    res = _quick_like_analysis()
    rep = draw_result(res, tmp_path, workers=1)  # here: the captured figures are this process's
    drawn = {k for k, v in rep.items() if not v.startswith("skipped")}
    assert drawn == set(captured) == {*NAMES, "slopes_ratio", "slopes_poisson"}, rep
    assert rep["slopes_fig2"].startswith("skipped")
    for name, fig in captured.items():
        _panels_show_data(fig, name)
    # slopes: the Gaussian group (with its finite-barrier fit: the diamond at theta = 0) and the
    # three ratio groups (2-4 local slopes of each sign, the straight lines dashed)
    sl = [ax for ax in captured["slopes_ratio"].axes if ax.get_visible()]
    assert [ax.get_title() for ax in sl] == ["gauss", "ratio-r0.300", "ratio-r0.600", "ratio-r1.000"]
    c = res.groups["gauss"].plus.corrected
    np.testing.assert_allclose(_markers(sl[0], "D"), [[0.0, c.S / res.groups["gauss"].plus.theory["all"].S]])
    for ax in sl[1:]:
        assert len(_markers(ax, "o")) >= 2 and len(_markers(ax, "s")) >= 2 and not len(_markers(ax, "D"))
        assert sum(ln.get_linestyle() == "--" for ln in ax.get_lines()) == 2
    # Fig. 2(b): the large-theta end only, at least two points of each sign
    a, b = captured["fig2"].axes[:2]
    (a0, a1), b1 = a.get_xlim(), b.get_xlim()[1]
    assert b1 < a1 - 0.25 * (a1 - a0)
    assert len(_markers(b, "o")) >= 2 and len(_markers(b, "s")) >= 2
    # Fig. 5(a), 6(a): 1/I to 1.04 x 32, the largest of the data; the theory lines in the frame
    for fig in (captured["fig5"], captured["fig6"]):
        ax = fig.axes[0]
        assert ax.get_xlim() == pytest.approx((0.0, 1.04 * 32.0))
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        theory = [ln for ln in ax.get_lines() if "theory" in ln.get_label()]
        assert len(theory) == (4 if fig is captured["fig5"] else 2)
        for ln in theory:
            xy = np.asarray(ln.get_xydata(), float)
            xy = xy[np.isfinite(xy).all(axis=1)]
            assert xy[:, 0].max() == pytest.approx(x1)  # to the frame's edge
            inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
            assert inside.all(), ln.get_label()
    # Fig. 3: the Gaussian limit once, a black star at r = 0 from the straight line (error ~0.4%,
    # the finite-barrier fit's ~10 times larger); no S_+ or S_- marker there
    g = res.groups["gauss"].plus
    S, S_err = g.line_S_over_dU()  # noqa: N806
    assert S_err < g.corrected.S_over_dU_err
    f3 = captured["fig3"].axes[0]
    np.testing.assert_allclose(_markers(f3, "*"), [[0.0, S]])
    assert [ln.get_color() for ln in f3.get_lines() if ln.get_marker() == "*"] == ["k"]
    assert not np.any(_markers(f3, "o")[:, 0] == 0.0) and not np.any(_markers(f3, "s")[:, 0] == 0.0)
    assert rep["fig3"].startswith("3 group(s) of the ratio scan and 1 of the Gaussian limit")


def test_plotted_data_are_the_analysis_values(small_archive):
    res = analyze(small_archive, write=False, theory=False)
    rd, pd = _ratio_data(res), _poisson_data(res)
    g = res.groups["ratio-r0.300"]
    assert len(rd) == 1 and rd.x[0] == pytest.approx(0.3)
    assert rd.S_plus[0] == g.plus.line.S / g.delta_U and rd.S_minus[0] == g.minus.line.S / g.delta_U
    assert rd.gamma_T_n[0] == g.gamma.gamma_T_n
    np.testing.assert_equal([rd.p_plus[0], rd.p_minus[0]], [g.plus.line.p_value, g.minus.line.p_value])
    # the corrected (finite-barrier) fits, NaN where the analysis has none
    for s, b in g.signs():
        Sc, Sc_err, pc = rd.actions(s)[3:]  # noqa: N806
        if b.corrected is not None:
            assert Sc[0] == b.corrected.S_over_dU and Sc_err[0] == b.corrected.S_over_dU_err
        else:
            assert np.isnan(Sc[0]) and np.isnan(pc[0])
    assert len(pd) == 1 and pd.x[0] == pytest.approx(8.0)
    # Two-point fits at DeltaU/theta = 1 and 1.42 with ~3000 escapes each (8 particles run for
    # the transient rule): S/DeltaU within a few tenths of 1.
    assert 0.5 < rd.S_plus[0] < 1.5 and 0.5 < pd.S_minus[0] < 1.5


def test_rejected_fits_are_drawn_as_crosses_not_as_actions():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from escape.figures import REJECT_P, ScanData, _S_points

    # two groups: good fits, then an s = -1 fit far from an exponential (as at 1/I = 120)
    # (no corrected fit: Sc_* NaN, so the straight-line actions are the markers)
    data = ScanData.from_rows([[100.0, 0.70, 0.01, 3.86, 0.01] + [np.nan] * 5 + [0.05, 0.75] + [np.nan] * 6,
                               [120.0, 0.66, 0.01, 6.02, 0.02] + [np.nan] * 5 + [0.45, 2e-72] + [np.nan] * 6])
    fig, ax = plt.subplots()
    _S_points(ax, data)
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1
    np.testing.assert_array_equal(crosses[0].get_xydata(), [[120.0, 6.02]])
    assert "not exponential" in crosses[0].get_label() and f"{REJECT_P:g}" in crosses[0].get_label()
    plt.close(fig)


@pytest.mark.slow  # 12 s: the theory-only figures
def test_theory_only_when_scans_are_absent(tmp_path, monkeypatch):
    """An archive with only a Fig. 2 group: Figs. 3-6 are theory only, and say so."""
    from escape.figures import draw_all

    os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-sweep")
    pts = "\n".join(f'[[points]]\nid = "f{k}"\ngroup = "fig2"\nsign = "+"\ntheta = {th}\nratio = 0.3\n'
                    f'current = 0.015\n' for k, th in enumerate((0.0017, 0.0012)))
    spec = f'format = 1\n[sweep]\nname = "f"\nseed = 1\n[defaults]\nparticles = 8\nevents = 40\n' \
           f'[groups.fig2]\nscan = "fig2"\n{pts}'
    path = tmp_path / "f.h5"
    run_sweep(parse_spec(spec), path, device="cpu", progress=False)
    from escape import wkb

    def boom(self, params):
        raise AssertionError("solved although the curves are in docs/data/theory_curves.json")

    monkeypatch.setattr(wkb.ActionChain, "action", boom)  # the default grids are the committed ones
    rep = draw_all(path, tmp_path / "o")
    assert rep["fig2"].startswith("group fig2")
    for name in ("fig3", "fig4", "fig5", "fig6"):
        assert rep[name].startswith("theory only"), rep[name]
        assert (tmp_path / "o" / f"{name}.png").is_file()
    rep = draw_all(path, tmp_path / "o2", theory=False)
    assert rep["fig3"].startswith("skipped")


@pytest.mark.slow  # 3.4 s: WKB continuations
def test_theory_curves_gaussian_end_and_cache(tmp_path, monkeypatch):
    from escape import wkb

    calls = []
    real = wkb.ActionChain.action

    def counting(self, params):
        calls.append(params)
        return real(self, params)

    monkeypatch.setattr(wkb.ActionChain, "action", counting)
    cache = tmp_path / "c.json"
    stats = {}
    c = theory_curves("ratio", [0.0, 0.5], theta=0.00042, cache=cache, stats=stats)
    assert stats["solved"] == 4 and len(calls) >= 8  # 4 curves, 2 base points each (+ refinement)
    # r = 0 is the Gaussian limit S = 2 alpha DeltaU for both signs and both truncations
    # (WKB solver accuracy ~1e-6 relative).
    for k in ("plus_all", "minus_all", "plus_3", "minus_3"):
        assert c[k]["x"][0] == 0.0 and c[k]["S"][0] == pytest.approx(1.0, abs=1e-5)
        assert c[k]["end"] is None
    # Pulses towards the barrier lower the action: S_+ < S_-.
    assert c["plus_all"]["S"][-1] < 1.0 < c["minus_all"]["S"][-1]
    # The second call reads the cache: no WKB solve at all.
    n = len(calls)
    stats2 = {}
    again = theory_curves("ratio", [0.0, 0.5], theta=0.00042, cache=cache, stats=stats2)
    assert len(calls) == n and stats2["solved"] == 0
    np.testing.assert_array_equal(again["minus_3"]["S"], c["minus_3"]["S"])
    # theta drops out of S: another theta reads the same entry; another alpha is solved again.
    theory_curves("ratio", [0.0, 0.5], theta=0.0012, cache=cache, stats=stats2)
    assert stats2["solved"] == 0 and len(calls) == n
    theory_curves("ratio", [0.0, 0.5], theta=0.00042, alpha=0.4, cache=cache, stats=stats2)
    assert stats2["solved"] == 4 and len(calls) > n


class _FakeResult:
    def __init__(self, x, S):  # noqa: N803
        self.x, self.S_over_dU, self.exists = x, S, True


def _fake_chain(monkeypatch, end, solved):
    """wkb.ActionChain on S(x) = 1/sqrt(end - x) (steep near its end), no connection past end."""
    from escape import wkb

    class Chain:
        def __init__(self, mode, **kw):
            self.last = {}

        def action(self, p):
            solved.append(p)
            if p >= end:
                return type("R", (), {"exists": False, "S_over_dU": float("nan")})(), False
            return _FakeResult(p, 1.0 / np.sqrt(end - p)), False

    monkeypatch.setattr(wkb, "ActionChain", Chain)


def test_theory_branch_locates_the_end_and_refines(monkeypatch):
    from escape.analysis import END_TOL, theory_branch

    solved = []
    _fake_chain(monkeypatch, 40.2813, solved)
    b = theory_branch(lambda x, s: x, [10.0, 16.1, 22.2, 28.3, 34.4, 40.5, 46.6, 52.7], -1, "3", tol=2e-3)
    x, S = np.asarray(b["x"]), np.asarray(b["S"])  # noqa: N806
    last = x[np.isfinite(S)].max()
    assert 40.2813 - END_TOL <= last < 40.2813 and b["end"][1] - b["end"][0] <= END_TOL + 1e-9
    assert b["end"][1] >= 40.2813
    # past the end: NaN, and the grid points beyond the first failure are not solved
    assert np.all(np.isnan(S[x > 40.2813])) and 46.6 not in solved and 52.7 not in solved
    # the failures are few (a failing continuation costs minutes): the base point and one per level
    assert sum(p >= 40.2813 for p in solved) <= 3
    # no kink: between neighbours the chord is within tol of the curve (checked at midpoints)
    ok = np.isfinite(S)
    xm = 0.5 * (x[ok][1:] + x[ok][:-1])
    chord = 0.5 * (S[ok][1:] + S[ok][:-1])
    dense = np.diff(x[ok]) > END_TOL
    assert np.all(np.abs(1.0 / np.sqrt(40.2813 - xm[dense]) - chord[dense]) <= 2e-3 * 1.01)


@pytest.mark.data
def test_committed_theory_file_reaches_the_third_cumulant_end(monkeypatch):
    """docs/data/theory_curves.json: the s = -1 third-cumulant curve to 1/I = 40.28 (+- 0.01),
    the all-cumulant one past 100; read without any WKB solve."""
    import json

    from escape import wkb
    from escape.analysis import THEORY_FILE

    doc = json.loads(THEORY_FILE.read_text())
    entry = next(v for v in doc.values() if v["args"][0] == "poisson")

    def boom(self, params):
        raise AssertionError("solved although the curve is in THEORY_FILE")

    monkeypatch.setattr(wkb.ActionChain, "action", boom)
    kind, xs, alpha, pot, lot, tol, end_tol = entry["args"]
    from escape.potential import potential_from_dict

    c = theory_curves(kind, xs, theta=0.00042, alpha=alpha, potential=potential_from_dict(pot),
                      lam_over_theta=lot or 20.0, tol=tol, end_tol=end_tol)
    m3 = c["minus_3"]
    last = m3["x"][np.isfinite(m3["S"])].max()
    assert last == pytest.approx(40.28, abs=0.01) and m3["end"][1] - m3["end"][0] <= 0.01 + 1e-9
    ma = c["minus_all"]
    assert ma["x"][np.isfinite(ma["S"])].max() > 100.0
    # the all-cumulant S_- climbs steeply before its end: refined to steps <= 1 in 1/I there
    ok = np.isfinite(ma["S"]) & (ma["x"] >= 90)
    assert np.diff(ma["x"][ok]).max() <= 1.0
    for k in ("plus_all", "plus_3"):
        assert c[k]["end"] is None and np.isfinite(c[k]["S"]).all()


def _line(S, S_err, p, logZ=0.0):  # noqa: N803
    from escape.fit import ScalingFit

    return ScalingFit(S=S, S_err=S_err, logZ=logZ, logZ_err=0.0, cov=np.diag([S_err**2, 0.0]), chi2=1.0,
                      dof=1, p_value=p, n=3, theta_min=1e-4, theta_max=1e-3)


def _group(scan, x, sp, sm, p_minus=0.5, corrected=True):
    """A synthetic ``GroupAnalysis`` with ``DeltaU = 1`` (so that ``S/DeltaU = S``)."""
    from escape.analysis import Asymmetry, CorrectedFit, GroupAnalysis, SignAnalysis

    def block(s, S, p):  # noqa: N803
        c = None
        if corrected:
            c = CorrectedFit(model="theta", S=S + 0.01, S_err=0.02, S_err_stat=0.02, S_err_sys=0.0, chi2=1.0,
                             dof=1, p_value=p, selection="test", acceptable=True, s_min=3.0, S_ref=S, n=4,
                             theta_min=1e-4, theta_max=1e-3, weights={"theta": 1.0}, models={},
                             escapes_min=100, status="ok", delta_U=1.0)
        return SignAnalysis(sign=s, delta_U=1.0, line=_line(S, 0.01, p), corrected=c)

    return GroupAnalysis(
        id=f"{scan}-{x}", scan=scan, theta_ref=0.00042, description="", ratio=x if scan == "ratio" else 1.0,
        current=1 / x, lam_over_theta=20.0, gauss_share=0.0, alpha=0.5, delta_U=1.0, points_total=4,
        points_done=4, plus=block(1, sp, 0.5), minus=block(-1, sm, p_minus),
        gamma=Asymmetry(gamma_S_n=-0.5, gamma_S_n_err=0.01, gamma_T_n=-0.4, gamma_T_n_err=0.01,
                        theta_ref=0.00042))


def _result(groups: dict):
    from escape.analysis import SweepAnalysis

    return SweepAnalysis(archive="", sweep="test", delta_U=0.0017, missing=(), groups=groups)


def _synthetic_curves(xs):
    xs = np.asarray(xs, float)
    out = {"key": "test"}
    for k, f in (("plus_all", 1 - 0.1 * xs / xs.max()), ("plus_3", 1 - 0.09 * xs / xs.max()),
                 ("minus_all", 1 + 0.5 * xs / xs.max()), ("minus_3", 1 + 0.4 * xs / xs.max())):
        out[k] = {"x": xs, "S": f, "end": None}
    return out


@pytest.fixture
def captured(monkeypatch):
    import escape.figures as F  # noqa: N812

    figs = {}

    def save(fig, out, name, formats):
        figs[name] = fig
        return [name]

    monkeypatch.setattr(F, "_save", save)
    return figs


def test_one_line_convention_log_gamma_and_rejected_crosses(captured, tmp_path):
    """All cumulants solid and third cumulant dashed in Figs. 3-6; Fig. 6(a) on a log axis;
    a rejected fit (p < REJECT_P) is a cross in every figure of the scans; corrected actions as
    the markers of Figs. 3 and 5."""
    from escape.figures import REJECT_P, fig3_4, fig5_6

    res = _result({
        "r1": _group("ratio", 0.5, 0.95, 1.05), "r2": _group("ratio", 1.0, 0.9, 1.1, p_minus=1e-9),
        "p1": _group("poisson", 50.0, 0.8, 1.4), "p2": _group("poisson", 120.0, 0.66, 6.0, p_minus=1e-72)})
    fig3_4(res, tmp_path, _synthetic_curves(np.linspace(0, 1, 5)), 0.00042)
    fig5_6(res, tmp_path, _synthetic_curves(np.linspace(1, 130, 9)), 0.00042)
    assert set(captured) == {"fig3", "fig4", "fig5", "fig6"}
    for name, fig in captured.items():
        theory = [ln for ax in fig.axes for ln in ax.get_lines() if "theory" in ln.get_label()]
        assert theory, name
        for ln in theory:
            lab = ln.get_label()
            if "all cumulants" in lab:
                assert ln.get_linestyle() == "-" and "solid" in lab, (name, lab)
            else:
                assert "third cumulant" in lab and ln.get_linestyle() == "--" and "dashed" in lab, (name, lab)
        crosses = [ln for ax in fig.axes for ln in ax.get_lines()
                   if ln.get_marker() == "x" and f"{REJECT_P:g}" in ln.get_label()]
        assert crosses, name
    # Fig. 3: the cross sits at the corrected s = -1 action of r = 1 (1.11), the faint markers
    # are the straight-line actions
    f3 = captured["fig3"].axes[0]
    cross = next(ln for ln in f3.get_lines() if ln.get_marker() == "x" and "rejected" in ln.get_label())
    np.testing.assert_allclose(cross.get_xydata(), [[1.0, 1.11]])
    labels = [t.get_text() for t in f3.get_legend().get_texts()]
    assert any("finite-barrier" in t for t in labels)
    assert any("straight-line fit (faint)" in t for t in labels)
    # Fig. 6: (a) 1 + Gamma on a log axis, Gamma_T^n and Gamma_S^n defined in the legend;
    # (b) Z+/Z- = (1 + Gamma_T^n)/(1 + Gamma_S^n) = 0.6/0.5
    a, b = captured["fig6"].axes[:2]
    assert a.get_yscale() == "log" and a.get_ylabel() == r"$1 + \Gamma$"
    labels = " ".join(t.get_text() for t in a.get_legend().get_texts())
    assert "T_+/T_- - 1" in labels and "(S_+ - S_-)/\\theta_{\\rm ref}" in labels
    z = next(ln for ln in b.get_lines() if ln.get_marker() == "D")
    np.testing.assert_allclose(z.get_xydata(), [[50.0, 1.2]])


def test_fig2_zoom_shows_fitted_points_and_faded_legend(captured, tmp_path):
    import dataclasses

    from escape.analysis import Points, SignAnalysis
    from escape.figures import fig2

    inv = np.arange(1.0, 17.0) * 580.0
    fitmask = np.arange(16) >= 7
    T = np.exp(inv * 0.0017 - 2.0)  # noqa: N806
    n = np.ones(16, np.int64)
    pts = Points(id=tuple(f"p{i}" for i in range(16)), theta=1.0 / inv, T=T, T_err=T * 0.01, naive_mean=T,
                 events=n, censored=0 * n, particle_steps=n, wall_s=0.0 * T, fit=fitmask, residual=None,
                 delta_U=0.0017)
    f = _line(0.0017, 0.0017e-3, 1e-6, logZ=-2.0)
    g = dataclasses.replace(_group("fig2", 1.0, 1.0, 1.0), delta_U=0.0017, ratio=0.3, current=0.015,
                            plus=SignAnalysis(sign=1, delta_U=0.0017, points=pts, line=f),
                            minus=SignAnalysis(sign=-1, delta_U=0.0017, points=pts,
                                               line=dataclasses.replace(f, p_value=0.5)))
    fig2(_result({"fig2": g}), tmp_path)
    a, b = captured["fig2"].axes[:2]
    lo, hi = b.get_xlim()
    shown = ((inv >= lo) & (inv <= hi) & fitmask).sum()
    assert shown >= 4  # at least half of the 9 fitted points, not 2
    labels = [t.get_text() for t in b.get_legend().get_texts()]
    assert any("not fitted (faded)" in t for t in labels)
    assert any("fit rejected" in t for t in labels)  # s = +1 has p = 1e-6: crosses
    assert any(ln.get_marker() == "x" for ln in b.get_lines())


def test_action_chain_ends_a_branch_at_its_first_failure(monkeypatch):
    """wkb.ActionChain(end_at_failure=True), the rule of the analysis and the theory curves:
    after a point where the solve and the continuation both fail, that sign solves nothing."""
    from types import SimpleNamespace

    from escape import wkb

    solved = []

    def fake_action(p, cumulants="all", **kw):
        solved.append((p.sign, round(1 / p.current)))
        return SimpleNamespace(exists=1 / p.current < 45 or p.sign > 0, params=p, S_over_dU=1.0)

    monkeypatch.setattr(wkb._continuation, "action", fake_action)  # the solve ActionChain calls
    for end in (True, False):
        solved.clear()
        ch = wkb.ActionChain("3", end_at_failure=end)
        got = {}
        for inv in (10, 40, 50, 65, 80):
            for s in (1, -1):
                got[(s, inv)] = ch.action(wkb.WKBParams.pure_poisson(1 / inv, sign=s))[0]
        assert got[(1, 80)].exists and not got[(-1, 50)].exists and not got[(-1, 80)].exists
        assert ((-1, 65) in solved) is not end and ((-1, 50) in solved)
        if end:
            assert got[(-1, 65)].method == "skipped" and "past the end" in got[(-1, 65)].message
