"""``escape figures``: every file from a small real archive; theory-only when a scan is absent."""

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from escape.analysis import analyze
from escape.figures import _poisson_data, _ratio_data, theory_curves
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


def test_figures_command_writes_every_file(small_archive, tmp_path):
    out = tmp_path / "figs"
    cmd = [sys.executable, "-c", "import sys; from escape.cli import main; sys.exit(main())",
           "figures", str(small_archive), "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    for name in NAMES:
        png, pdf = out / f"{name}.png", out / f"{name}.pdf"
        w, h = _png_size(png)
        assert w > 300 and h > 200
        assert pdf.read_bytes()[:5] == b"%PDF-"
    # The archive has a ratio group at r = 0.3, I = 0.015: Fig. 2 uses it; Figs. 3-6 have data.
    assert "fig2: group ratio-r0.300" in r.stdout
    assert "fig3: 1 group(s) of the ratio scan" in r.stdout
    assert "fig5: 1 group(s) of the Poisson scan" in r.stdout


def test_plotted_data_are_the_analysis_values(small_archive):
    res = analyze(small_archive, write=False, theory=False)
    rd, pd = _ratio_data(res), _poisson_data(res)
    g = res["groups"]["ratio-r0.300"]
    assert rd.shape == (1, 12) and rd[0, 0] == pytest.approx(0.3)
    assert rd[0, 1] == g["plus"]["fit"]["S_over_dU"] and rd[0, 3] == g["minus"]["fit"]["S_over_dU"]
    assert rd[0, 7] == g["gamma"]["gamma_T_n"]
    np.testing.assert_equal(rd[0, 10:], [g["plus"]["fit"]["p_value"], g["minus"]["fit"]["p_value"]])
    assert pd.shape == (1, 12) and pd[0, 0] == pytest.approx(8.0)
    # Two-point fits at DeltaU/theta = 1 and 1.42 with ~3000 escapes each (8 particles run for
    # the transient rule): S/DeltaU within a few tenths of 1.
    assert 0.5 < rd[0, 1] < 1.5 and 0.5 < pd[0, 3] < 1.5


def test_rejected_fits_are_drawn_as_crosses_not_as_actions():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from escape.figures import REJECT_P, _S_points

    # two groups: good fits, then an s = -1 fit far from an exponential (as at 1/I = 120)
    data = np.array([[100.0, 0.70, 0.01, 3.86, 0.01] + [np.nan] * 5 + [0.05, 0.75],
                     [120.0, 0.66, 0.01, 6.02, 0.02] + [np.nan] * 5 + [0.45, 2e-72]])
    fig, ax = plt.subplots()
    _S_points(ax, data)
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1
    np.testing.assert_array_equal(crosses[0].get_xydata(), [[120.0, 6.02]])
    assert "not exponential" in crosses[0].get_label() and f"{REJECT_P:g}" in crosses[0].get_label()
    plt.close(fig)


def test_theory_only_when_scans_are_absent(tmp_path):
    """An archive with only a Fig. 2 group: Figs. 3-6 are theory only, and say so."""
    from escape.figures import draw_all

    os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-sweep")
    pts = "\n".join(f'[[points]]\nid = "f{k}"\ngroup = "fig2"\nsign = "+"\ntheta = {th}\nratio = 0.3\n'
                    f'current = 0.015\n' for k, th in enumerate((0.0017, 0.0012)))
    spec = f'format = 1\n[sweep]\nname = "f"\nseed = 1\n[defaults]\nparticles = 8\nevents = 40\n' \
           f'[groups.fig2]\nscan = "fig2"\n{pts}'
    path = tmp_path / "f.h5"
    run_sweep(parse_spec(spec), path, device="cpu", progress=False)
    rep = draw_all(path, tmp_path / "o", curve_points=5)
    assert rep["fig2"].startswith("group fig2")
    for name in ("fig3", "fig4", "fig5", "fig6"):
        assert rep[name].startswith("theory only"), rep[name]
        assert (tmp_path / "o" / f"{name}.png").is_file()
    rep = draw_all(path, tmp_path / "o2", theory=False)
    assert rep["fig3"].startswith("skipped")


def test_theory_curves_gaussian_end_and_cache(tmp_path):
    cache = tmp_path / "c.json"
    c = theory_curves("ratio", [0.0, 0.5], theta=0.00042, cache=cache)
    # r = 0 is the Gaussian limit S = 2 alpha DeltaU for both signs and both truncations
    # (WKB solver accuracy ~1e-6 relative).
    for k in ("plus_all", "minus_all", "plus_3", "minus_3"):
        assert c[k][0] == pytest.approx(1.0, abs=1e-5)
    # Pulses towards the barrier lower the action: S_+ < S_-.
    assert c["plus_all"][1] < 1.0 < c["minus_all"][1]
    again = theory_curves("ratio", [0.0, 0.5], theta=0.00042, cache=cache)
    np.testing.assert_array_equal(again["minus_3"], c["minus_3"])
