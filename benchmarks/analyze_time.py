"""Wall time of ``escape analyze`` and ``escape figures`` of a sweep archive, as a user runs them.

    python benchmarks/analyze_time.py ARCHIVE.h5 --out F.json [--repeat 2] [--cold] [--no-figures]
    python benchmarks/analyze_time.py --synthetic scripts/paper.toml --escapes 400000 \\
        --make /tmp/paper_synth.h5 --out F.json

Each command runs as a subprocess of this machine's CPU (``escape`` of this tree, on a copy of the
archive so that the stored ``/analysis`` of one run is no input of the next), ``--repeat`` times:

- ``analyze_s``: ``escape analyze COPY`` (it stores ``/analysis/sweep`` in the copy);
- ``figures_s``: ``escape figures COPY --out DIR`` after that analyze (it draws from the stored
  analysis, as after a sweep and ``escape analyze``);
- ``figures_fresh_s``: ``escape figures`` of a second copy with no stored analysis (it analyses in
  memory first).

The theory cache (``escape._cache``): by default the user's, as found; with ``--cold`` an empty one
per repeat (``ESCAPE_CACHE_DIR`` a new temporary folder), as on a fresh machine; the package's
shipped theory (``escape/data``) is read either way.

``--synthetic SPEC --make PATH`` first writes an archive of the spec's points with the real layout
(``escape.archive.append_run`` of every point, the spec in ``/parameters`` as ``escape sweep``
stores it) and ``--escapes`` escape times per run (exponential, seeded), so that a paper-size
archive (478 points x 4e5 escapes, about 1.5 GB of float64 before compression) can be timed on a
machine that cannot simulate it. Its times: ``T = 30 exp(S/theta)`` with the spec's grid actions
(``S_grid_plus``/``S_grid_minus`` of its groups, else ``2 alpha DeltaU``), the error
``T/sqrt(events)`` and a seeded Gaussian scatter of that size, so that every fit of the analysis
runs on realistic points.

JSON keys: ``archive``, ``archive_bytes``, ``runs``, ``escapes``, ``cpu``, ``cores``,
``cold_cache``, ``analyze_s``, ``figures_s``, ``figures_fresh_s`` (lists, one per repeat),
``analyze_rc``/``figures_rc`` (exit statuses), ``make_s`` (with ``--synthetic``), ``command``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def make_synthetic(spec_path: str, out: str, escapes: int, seed: int = 1) -> dict:
    """Write an archive of every point of ``spec_path`` with ``escapes`` synthetic escape times."""
    import numpy as np

    from escape import archive
    from escape.result import SimulationResult
    from escape.sweep import load_spec

    sweep = load_spec(spec_path)
    if os.path.exists(out):
        raise SystemExit(f"analyze_time: {out} exists; give a new --make path")
    text = sweep.text
    archive.set_parameters(out, {"sweep_spec": text, "sweep_spec_format": 1, "sweep_name": sweep.name,
                                 "sweep_seed": sweep.seed, "sweep_digest": sweep.digest(),
                                 "sweep_source": str(sweep.source)})
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for p in sweep.points:
        pr = p.problem
        meta = sweep.groups[p.group].meta if p.group in sweep.groups else {}
        S = meta.get("S_grid_plus" if pr.sign > 0 else "S_grid_minus") or 2 * pr.alpha * pr.delta_U  # noqa: N806
        n = int(escapes)
        T = 30.0 * float(np.exp(float(S) / pr.theta))  # noqa: N806
        err = T / np.sqrt(n)
        T_obs = T + err * float(rng.standard_normal())  # noqa: N806
        times = rng.exponential(T_obs, n)
        steps = int(round(T_obs * n / pr.dt))
        res = SimulationResult(problem=pr, escape_times=times, mean_time=T_obs, stderr=T_obs / np.sqrt(n),
                               naive_mean=float(times.mean()), events=n, censored=p.particles,
                               particle_steps=steps, wall_s=1.0, device="synthetic", seed=p.seed,
                               particles=p.particles, info={"synthetic": True})
        archive.append_run(out, res, run_id=p.id, extra_attrs=p.archive_attrs(sweep))
    return {"make_s": time.perf_counter() - t0, "escapes_per_run": int(escapes)}


def _run(cmd: list[str], env: dict) -> tuple[float, int, str]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    return time.perf_counter() - t0, r.returncode, r.stderr[-2000:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive", nargs="?", help="sweep archive (or, with --synthetic, what --make writes)")
    ap.add_argument("--out", required=True, help="write the JSON report here")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cold", action="store_true", help="an empty theory cache each repeat (a fresh machine)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--synthetic", metavar="SPEC", help="first write a synthetic archive of SPEC to --make")
    ap.add_argument("--make", metavar="PATH", help="where --synthetic writes (kept)")
    ap.add_argument("--escapes", type=int, default=400_000, help="escape times per run of --synthetic")
    a = ap.parse_args(argv)
    report: dict = {"command": " ".join(["benchmarks/analyze_time.py", *(argv if argv is not None
                                                                           else sys.argv[1:])])}
    if a.synthetic:
        if not a.make:
            ap.error("--synthetic needs --make PATH")
        report.update(make_synthetic(a.synthetic, a.make, a.escapes))
        a.archive = a.make
    if not a.archive:
        ap.error("give an ARCHIVE (or --synthetic SPEC --make PATH)")
    from escape import archive as ar

    ids = ar.list_runs(a.archive)
    report.update(archive=a.archive, archive_bytes=os.path.getsize(a.archive), runs=len(ids),
                  escapes=sum(r.events for r in ar.read_runs(a.archive, ids, times=False).values()),
                  cpu=platform.processor() or platform.machine(), cores=os.cpu_count(), cold_cache=a.cold,
                  analyze_s=[], figures_s=[], figures_fresh_s=[], analyze_rc=[], figures_rc=[])
    escape = [sys.executable, "-m", "escape"]
    tmp = tempfile.mkdtemp(prefix="analyze_time_")
    try:
        for i in range(a.repeat):
            env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
            if a.cold:
                env["ESCAPE_CACHE_DIR"] = tempfile.mkdtemp(dir=tmp, prefix="cache-")
            copy = os.path.join(tmp, f"a{i}.h5")
            shutil.copyfile(a.archive, copy)
            t, rc, err = _run(escape + ["analyze", copy], env)
            report["analyze_s"].append(t)
            report["analyze_rc"].append(rc)
            line = f"repeat {i}: analyze {t:.2f} s (exit {rc})"
            if not a.no_figures:
                t2, rc2, err2 = _run(escape + ["figures", copy, "--out", os.path.join(tmp, f"f{i}")], env)
                fresh = os.path.join(tmp, f"b{i}.h5")
                shutil.copyfile(a.archive, fresh)
                t3, rc3, err3 = _run(escape + ["figures", fresh, "--out", os.path.join(tmp, f"g{i}")], env)
                os.remove(fresh)
                report["figures_s"].append(t2)
                report["figures_fresh_s"].append(t3)
                report["figures_rc"] += [rc2, rc3]
                err += err2 + err3
                line += f", figures {t2:.2f} s (stored analysis), {t3:.2f} s (none stored)"
            if any(report["analyze_rc"] + report["figures_rc"]):
                report["stderr"] = err[-2000:]
            os.remove(copy)
            print(line, flush=True)
    finally:
        Path(a.out).write_text(json.dumps(report, indent=1) + "\n")
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if any(report["analyze_rc"] + report["figures_rc"]) else 0


if __name__ == "__main__":
    raise SystemExit(main())
