"""scripts/compare_precision.py: two precision analyses agree within their errors, or not."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "docs" / "data" / "precision_analysis.json"


def _compare():
    path = ROOT / "scripts" / "compare_precision.py"
    spec = importlib.util.spec_from_file_location("compare_precision", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


def _shifted(tmp_path, key: str, sigmas: float, groups: int | None = None) -> str:
    d = json.loads(COMMITTED.read_text())
    for g in d["groups"][:groups]:
        g[key] += sigmas * g[f"{key}_err"]
    out = tmp_path / "new.json"
    out.write_text(json.dumps(d))
    return str(out)


def test_agreement_within_errors_passes_and_a_shift_fails(tmp_path, capsys):
    main = _compare()
    assert main([str(COMMITTED), str(COMMITTED)]) == 0
    # one group's straight line 5 sigma off (z = 5 / sqrt 2 = 3.5 > 3)
    assert main([str(COMMITTED), _shifted(tmp_path, "S_over_dU_line", 5.0, groups=1)]) == 1
    # every fitted action 4 sigma off: each z = 2.8 < 3, but sum z^2 = 96 over 24 (p ~ 1e-10)
    assert main([str(COMMITTED), _shifted(tmp_path, "S_over_dU", 4.0)]) == 1
    assert "p = 1.43e-10" in capsys.readouterr().out
    # 1 sigma everywhere is agreement (sum z^2 = 6 over 24)
    assert main([str(COMMITTED), _shifted(tmp_path, "S_over_dU", 1.0)]) == 0


def test_the_precision_spec_through_the_batch_engine_agrees(capsys):
    """The precision spec re-run through the batch engine (one H200, 2026-12-24: its summaries
    analysed into docs/data/precision_analysis_batched_h200_2026-12-24.json) reproduces the committed
    analysis within its errors (issue 30), every slope within 0.5 sigma (the same seeds' noise)."""
    batched = ROOT / "docs" / "data" / "precision_analysis_batched_h200_2026-12-24.json"
    assert _compare()([str(COMMITTED), str(batched)]) == 0
    out = capsys.readouterr().out
    assert "largest |z| 0.33" in out and len(json.loads(batched.read_text())["groups"]) == 12
