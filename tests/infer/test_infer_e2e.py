"""escape.infer end to end on the simulator (issue 32, validation item 3): CPU archives of two laws,
the truth kept out of the estimator's input (read_archive drops the shape), recovered within the
95% intervals. Slow: ~5 minutes on 2 cores (scripts/infer_e2e.py; the GPU run of the same
script is docs/data/infer_e2e_gpu.json)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_simulated_laws_recovered(tmp_path):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import infer_e2e
    finally:
        sys.path.pop(0)
    rep = infer_e2e.run(device="cpu", events=3000, dU_over_theta=[4.0, 5.0], particles=128, out_dir=tmp_path,
                        prefactor="common", z_asym_err=0.03)
    for law in ("poisson", "binomial"):
        r = rep["laws"][law]
        assert all(r["covered"].values()), (law, r["truth"], r["estimates"])
        # the shot noise is seen: the Gaussian model is far behind (measured dAIC 65 and 19)
        assert r["model_comparison"]["delta_aic"]["gaussian"] > 10
    # the laws are told apart: Poisson's F3 = 1 outside the binomial's F3 interval, the binomial's
    # F3 = 0.4/0.7 outside Poisson's (measured [0.69, 1.13] and [0.29, 0.72])
    e_p, e_b = rep["laws"]["poisson"]["estimates"], rep["laws"]["binomial"]["estimates"]
    assert not e_b["F3"]["lo"] <= 1.0 <= e_b["F3"]["hi"]
    assert not e_p["F3"]["lo"] <= 0.4 / 0.7 <= e_p["F3"]["hi"]
