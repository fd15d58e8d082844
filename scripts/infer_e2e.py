"""End to end: the noise's law recovered from simulated escapes (issue 32, validation item 3).

For each law (Poisson, binomial tau = 0.3) this writes a small sweep spec (both signs, a few
theta at ratio 0.6, current 0.05), runs it with the simulator into an archive, reads the archive
back with ``escape.infer.read_archive`` (which drops the law's shape: the truth stays out of the
estimator's input) and runs ``escape.infer.infer``; it prints one JSON object with, per law,
the truth, the estimates with their 95% intervals and whether each interval holds the truth.

GPU (the committed run; ~9e11 particle-steps, a few seconds of stepping and the kernels' compile
on one H100), then the same archives with a free prefactor per sign::

    python scripts/infer_e2e.py --device cuda --events 200000 --dU-over-theta 4,5,6,7 \\
        --out-dir /tmp/infer_e2e > docs/data/infer_e2e_gpu.json
    python scripts/infer_e2e.py --reuse --prefactor per-sign --dU-over-theta 4,5,6,7 \\
        --out-dir /tmp/infer_e2e > docs/data/infer_e2e_gpu_per_sign.json

CPU (the slow test, tests/infer/test_infer_e2e.py; ~2-4 minutes on 2 cores)::

    python scripts/infer_e2e.py --device cpu --events 3000 --dU-over-theta 4,5 --particles 128 \\
        --out-dir /tmp/infer_e2e_cpu
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

#: The laws and their truths: (law, shape option, shape, name of the inferred parameter, truth).
LAWS = (("poisson", None, None, "F3", 1.0), ("binomial", "transmission", 0.3, "tau", 0.3))
RATIO, CURRENT = 0.6, 0.05


def spec_for(law, option, shape, *, events, dU_over_theta, particles, seed=20261223):  # noqa: N803
    """A sweep spec (as the mapping ``escape.sweep.spec_from_dict`` takes) of both signs at the
    given ``DeltaU/theta``."""
    from escape.potential import Cubic

    dU = Cubic().delta_U
    meta = {"ratio": RATIO, "current": CURRENT, **({"law": law, option: shape} if option else {})}
    name = f"infer_e2e_{law}"
    d = {"format": 1, "sweep": {"name": name, "seed": seed,
                                "description": f"escape infer end to end: {law} (issue 32)"},
         "defaults": {"alpha": 0.5, "dt": 0.05, "scheme": "count", "precision": "float32", "events": events},
         "groups": {name: {"scan": "infer", "meta": meta}}, "points": []}
    for k, x in enumerate(dU_over_theta):
        for s in ("+", "-"):
            pt = {"id": f"{name}-p{k:02d}{'p' if s == '+' else 'm'}", "group": name, "sign": s,
                  "theta": dU / x, "ratio": RATIO, "current": CURRENT}
            if option:
                pt.update(noise=law, **{option: shape})
            if particles:
                pt["particles"] = particles
            d["points"].append(pt)
    return d


def run(*, device, events, dU_over_theta, particles, out_dir, prefactor, z_asym_err, progress=False,  # noqa: N803
        reuse=False, barrier="none", batch=None):
    """Simulate and infer each law; the JSON-ready report (``reuse``: infer from the archives an
    earlier run left in ``out_dir``, without simulating)."""
    from escape.infer import infer, read_archive, write_csv
    from escape.sweep import run_sweep, spec_from_dict, to_toml

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    report = {"device": device, "events": events, "dU_over_theta": list(dU_over_theta), "ratio": RATIO,
              "current": CURRENT, "prefactor": prefactor, "z_asym_err": z_asym_err, "barrier": barrier,
              "laws": {}}
    for law, option, shape, pname, truth in LAWS:
        d = spec_for(law, option, shape, events=events, dU_over_theta=dU_over_theta, particles=particles)
        text = to_toml(d)
        spec_path = out_dir / f"infer_e2e_{law}.toml"
        spec_path.write_text(text)
        arch = out_dir / f"infer_e2e_{law}.h5"
        if not reuse:
            if arch.exists():
                arch.unlink()
            run_sweep(spec_from_dict(d, text=text, source=str(spec_path)), arch, device=device,
                      progress=progress, batch=batch)
        elif not arch.exists():
            raise ValueError(f"--reuse: no archive {arch}")
        points = read_archive(arch)
        # the points as a CSV of escape infer (no shape: the truth stays out), to refit later
        write_csv(out_dir / f"infer_e2e_{law}.csv", points)
        res = infer(points, prefactor=prefactor, z_asym_err=z_asym_err, barrier=barrier)
        est = res["estimates"]
        truths = {pname: truth, "theta_scale": 1.0}
        if pname != "F3":
            from escape.infer import law_f3

            truths["F3"] = law_f3(law, shape)
        third = res["models"]["third"]["params"]["F3"]
        report["laws"][law] = {
            "truth": truths, "estimates": est, "third_F3": third,
            "covered": {k: bool(est[k]["lo"] <= v <= est[k]["hi"]) for k, v in truths.items() if k in est},
            "model_comparison": res["model_comparison"], "goodness_of_fit": res["goodness_of_fit"],
            "systematics": res["systematics"],
            "escapes": {p.label: p.escapes for p in points},
        }
    return report


def pairs(*, device, events, dU_over_theta, particles, out_dir, count, law="binomial", batch=None):  # noqa: N803
    """``count`` independent (+, -) pairs of one setup at ``DeltaU/theta``: each pair's
    ``log(T_-/T_+)`` and its counting error ``sqrt(1/n_+ + 1/n_-)``, and the dispersion of the
    pairs about their weighted mean (chi^2 with ``count - 1`` dof): extra variance of small runs
    shows as a chi^2 far above its dof (docs/inference.md, the CPU binomial pairs)."""
    from scipy import stats

    from escape import archive
    from escape.sweep import run_sweep, spec_from_dict, to_toml

    (option, shape), = [(o, v) for lw, o, v, _, _ in LAWS if lw == law]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    d = spec_for(law, option, shape, events=events, dU_over_theta=[dU_over_theta], particles=particles)
    base = d["points"]
    d["points"] = [dict(pt, id=f"{pt['id']}-k{k:03d}") for k in range(count) for pt in base]
    arch = out_dir / f"infer_pairs_{law}.h5"
    if arch.exists():
        arch.unlink()
    text = to_toml(d)
    run_sweep(spec_from_dict(d, text=text), arch, device=device, progress=False, batch=batch)
    runs = archive.read_runs(arch, times=False)
    rows = []
    for k in range(count):
        r = {s: runs[f"{base[j]['id']}-k{k:03d}"] for j, s in ((0, 1), (1, -1))}
        a = math.log((r[-1].total_time / r[-1].events) / (r[1].total_time / r[1].events))
        rows.append({"pair": k, "log_Tm_over_Tp": a, "err": math.sqrt(1 / r[1].events + 1 / r[-1].events),
                     "escapes": [int(r[1].events), int(r[-1].events)]})
    a = [q["log_Tm_over_Tp"] for q in rows]
    w = [1 / q["err"] ** 2 for q in rows]
    mean = sum(x * wi for x, wi in zip(a, w, strict=True)) / sum(w)
    chi2 = sum((x - mean) ** 2 * wi for x, wi in zip(a, w, strict=True))
    return {"device": device, "law": law, "dU_over_theta": dU_over_theta, "particles": particles,
            "events": events, "pairs": rows, "weighted_mean": mean, "mean_err": sum(w) ** -0.5,
            "chi2": chi2, "dof": count - 1, "p_value": float(stats.chi2.sf(chi2, count - 1))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--events", type=int, default=200000)
    ap.add_argument("--dU-over-theta", default="4,5,6,7", help="comma-separated DeltaU/theta")
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--out-dir", default="infer_e2e")
    ap.add_argument("--prefactor", default="common", choices=("common", "per-sign"))
    ap.add_argument("--barrier", default="none", choices=("none", "common", "per-sign"),
                    help="finite-barrier term of log Z (escape infer --barrier)")
    ap.add_argument("--batch", action="store_true", help="the batch engine (escape sweep --batch)")
    ap.add_argument("--pairs", type=int, default=0, metavar="K",
                    help="instead: K independent binomial (+, -) pairs at the first DeltaU/theta, and their "
                         "dispersion against the counting errors")
    ap.add_argument("--reuse", action="store_true",
                    help="infer from the archives in --out-dir (no simulation)")
    ap.add_argument("--z-asym-err", type=float, default=0.03,
                    help="prior width of log(Z+/Z-) (docs/results.md: Z+/Z- = 1.00-1.03 at r <= 0.6)")
    a = ap.parse_args(argv)
    x = [float(v) for v in a.dU_over_theta.split(",")]
    if not all(math.isfinite(v) and v > 0 for v in x) or len(x) < (1 if a.pairs else 2):
        print("infer_e2e: error: --dU-over-theta needs two or more positive values", file=sys.stderr)
        return 2
    import contextlib

    from escape.cli.common import quiet_warp

    quiet_warp()
    with contextlib.redirect_stdout(sys.stderr):  # stdout: the JSON only (Warp's lines to stderr)
        if a.pairs:
            rep = pairs(device=a.device, events=a.events, dU_over_theta=x[0], particles=a.particles,
                        out_dir=a.out_dir, count=a.pairs, batch=True if a.batch else None)
        else:
                rep = run(device=a.device, events=a.events, dU_over_theta=x, particles=a.particles,
                      out_dir=a.out_dir, prefactor=a.prefactor, z_asym_err=a.z_asym_err, progress=True,
                      reuse=a.reuse, barrier=a.barrier, batch=True if a.batch else None)
    from escape._json import jsonable

    print(json.dumps(jsonable(rep, nonfinite_as_null=True), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
