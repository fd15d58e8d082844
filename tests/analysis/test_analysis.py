"""The typed analysis result: HDF5 round trip, staleness of a stored analysis, and figures drawn
from the stored analysis equal to those of a fresh one (the plotted data, not the pixels)."""

import dataclasses
import math
import os

import numpy as np
import pytest
from test_figures import SPEC, _points  # two groups, both signs, two points each
from test_fit_model import curved_gauss_scan

from escape import archive
from escape.analysis import (
    ANALYSIS_NAME,
    CorrectedFit,
    SweepAnalysis,
    TheoryAction,
    analyze,
    analyze_runs,
    format_table,
    stored_analysis,
)
from escape.sweep import parse_spec, run_sweep


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    """A small archive, analysed with theory and stored: ``(path, SweepAnalysis)``."""
    os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-sweep")
    path = tmp_path_factory.mktemp("ana") / "a.h5"
    run_sweep(parse_spec(SPEC.format(points=_points())), path, device="cpu", progress=False)
    return path, analyze(path, theory=True)


def test_stored_analysis_reads_back_equal(analysed):
    path, res = analysed
    back = SweepAnalysis.from_dict(archive.read_analysis(path, ANALYSIS_NAME))
    assert back == res and stored_analysis(path, theory=True) == res
    g = back.groups["ratio-r0.300"]
    # every number as computed: the line's fit, the points, the theory, the asymmetry factors
    assert g.plus.line.S == res.groups["ratio-r0.300"].plus.line.S and g.plus.points.T.dtype == np.float64
    assert g.plus.points.events.dtype == np.int64 and g.plus.points.fit.dtype == bool
    assert g.minus.theory["all"].exists and g.minus.theory["all"].S_over_dU == pytest.approx(1.028, abs=2e-3)
    assert g.gamma.gamma_T_n_source == "points" and math.isfinite(g.gamma.gamma_S_all)
    # the straight line's covariance survives (Gamma_T from the fits depends on it)
    np.testing.assert_array_equal(g.plus.line.cov[0], res.groups["ratio-r0.300"].plus.line.cov[0])
    assert format_table(back) == format_table(res)
    # the layout is the mapping read_analysis gives (old readers index it as before)
    d = archive.read_analysis(path, ANALYSIS_NAME)
    assert d["groups"]["ratio-r0.300"]["gamma"]["gamma_T_n"] == res.groups["ratio-r0.300"].gamma.gamma_T_n
    assert d["groups"]["ratio-r0.300"]["plus"]["fit"]["S_over_dU"] == g.plus.line.S / g.delta_U


def test_a_stale_or_other_stored_analysis_is_not_used(analysed, tmp_path):
    import shutil

    path, res = analysed
    copy = tmp_path / "b.h5"
    shutil.copy(path, copy)
    assert stored_analysis(copy, theory=True) == res
    assert stored_analysis(copy, theory=False) is None  # stored with theory, asked without
    # a run rewritten (new uuid): the stored analysis is stale
    rid = archive.list_runs(copy)[0]
    archive.merge_shard(copy, archive.write_shard(tmp_path / "s.h5", archive.read_run(copy, rid), rid),
                        replace=True)
    assert stored_analysis(copy, theory=True) is None
    # an analysis written by older code (no digest) is stale too
    d = {k: v for k, v in archive.read_analysis(path, ANALYSIS_NAME).items() if k != "inputs"}
    archive.write_analysis(copy, ANALYSIS_NAME, d)
    assert stored_analysis(copy, theory=True) is None


def test_corrected_fit_round_trip(tmp_path):
    """A Gaussian scan with finite-barrier curvature (as tests/analysis/test_fit_model.py): the corrected
    fits, their models and weights read back equal."""
    sweep, runs = curved_gauss_scan(wall_s=0.5)
    res = analyze_runs(sweep, runs, theory=False)
    c = res.groups["gauss"].plus.corrected
    assert isinstance(c, CorrectedFit) and c.model != "line" and c.S_over_dU == pytest.approx(1.0, abs=0.01)
    path = tmp_path / "c.h5"
    from escape.analysis._store import _storable

    archive.write_analysis(path, ANALYSIS_NAME, _storable(res.to_dict()))
    back = SweepAnalysis.from_dict(archive.read_analysis(path, ANALYSIS_NAME))
    assert back == res and back.groups["gauss"].plus.corrected.models == c.models
    assert back.groups["gauss"].wall_s == 10 * 0.5 * 2
    # equality is on every field: another action is another result
    other = dataclasses.replace(res.groups["gauss"].plus, theory={"all": TheoryAction(1.0, 1.0, True, "0")})
    assert other != res.groups["gauss"].plus


def _figure_data(monkeypatch, path, out):
    """Every line and marker drawn by ``draw_all(path)``: ``{figure: [xy arrays]}``."""
    import escape.figures as F  # noqa: N812

    got = {}

    def save(fig, out, name, formats):
        got[name] = [np.asarray(ln.get_xydata(), float) for ax in fig.axes for ln in ax.get_lines()]
        got[name] += [np.asarray(c.get_offsets(), float) for ax in fig.axes for c in ax.collections]
        import matplotlib.pyplot as plt

        plt.close(fig)
        return [name]

    monkeypatch.setattr(F, "_save", save)
    F.draw_all(path, out)
    return got


@pytest.mark.slow  # 3.5 s; the stored-analysis round trip stays in the default run
def test_figures_from_the_stored_analysis_equal_a_fresh_one(analysed, tmp_path, monkeypatch):
    import escape.figures as F  # noqa: N812
    from escape import wkb

    path, _ = analysed

    def boom(*a, **k):
        raise AssertionError("re-analysed or solved although the stored analysis is current")

    with monkeypatch.context() as m:
        m.setattr(F, "analyze", boom)
        m.setattr(wkb.ActionChain, "action", boom)  # the curves come from docs/data/theory_curves.json
        stored = _figure_data(m, path, tmp_path / "s")
    with monkeypatch.context() as m:
        m.setattr(F, "stored_analysis", lambda *a, **k: None)
        fresh = _figure_data(m, path, tmp_path / "f")
    assert stored.keys() == fresh.keys() and {"fig2", "fig3", "fig4", "fig5", "fig6"} <= set(stored)
    for name in stored:
        assert len(stored[name]) == len(fresh[name]), name
        for a, b in zip(stored[name], fresh[name], strict=True):
            np.testing.assert_array_equal(a, b, err_msg=name)
