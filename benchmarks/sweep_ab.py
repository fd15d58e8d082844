"""Why ``escape sweep`` and ``benchmarks/sweep_rate.py`` time the same sweep differently.

    python benchmarks/sweep_ab.py SPEC --device cuda --out DIR
        [--only GROUPS] [--variants plain,rounds,warm,rate] [--limit S] [--sample S]

On one H200 on 2026-12-24 (tree fab43a1), ``sweep_rate.py scripts/paper.toml`` timed the sweep
(``run_sweep``, batch engine) at 42.5 s, while ``escape sweep scripts/paper.toml`` on the same warm
machine, minutes later, reported 172.5 s for the same ``run_sweep`` (user 71 s, sys 179 s), and a
bare ``run_sweep`` call was still running when ``timeout 95`` stopped its process. This runs the
same sweep once per variant, each in a fresh process on this machine, one after the other:

- ``plain``: ``escape sweep SPEC --out A.h5 --device D --no-progress`` as a user types it;
- ``rounds``: the same, with ``escape.batch.ROUNDS`` set (each launch round recorded, its GPU
  time from CUDA events, as ``sweep_rate.py`` does);
- ``warm``: the same, after ``sweep_rate.py``'s standard benchmark in that process (CUDA context,
  memory pool and the count float32 kernel warmed);
- ``pool``: the same, with the CUDA memory pool's release threshold at half the card's memory
  (CUDA's default, 0, returns freed pool memory to the driver at every synchronisation);
- ``rate``: ``sweep_rate.py SPEC --skip-analysis`` itself.

Each child writes the CLI's own ``run_sweep`` seconds (from its report line; the CLI's seconds
before and after ``run_sweep`` from a wrapper of it), its wall time (``process_s`` in the parent:
interpreter start and exit included), its user and system CPU seconds, page faults and context
switches (``resource.getrusage``), the round timeline where rounds were recorded, and, every
``--sample`` seconds, the frames all its threads are in (``_Sampler``), of
which the most frequent per thread are kept, and every Warp module load over 2 ms. A child past
``--limit`` seconds gets SIGINT (the sweep stops, its report is still written). JSON:
``DIR/sweep_ab.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # sweep_rate.py, as it finds its own neighbours
VARIANTS = ("plain", "rounds", "warm", "pool", "rate")


class _Sampler:
    """Every ``interval`` seconds, the frames all other threads are in (``sys._current_frames``,
    from a daemon thread of this process, under the GIL): per thread name, the innermost frame and
    the innermost frame in the package, the kernels or the benchmarks, counted."""

    def __init__(self, interval: float):
        import threading

        self.interval, self.samples = interval, 0
        self.inner: dict = collections.defaultdict(collections.Counter)
        self.ours: dict = collections.defaultdict(collections.Counter)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sweep-ab-sampler", daemon=True)
        if interval > 0:
            self._thread.start()

    def _run(self) -> None:
        import threading

        me = threading.get_ident()
        while not self._stop.wait(self.interval):
            names = {t.ident: t.name for t in threading.enumerate()}
            self.samples += 1
            for ident, frame in sys._current_frames().items():
                if ident == me:
                    continue
                name = re.sub(r"_\d+$", "", names.get(ident, "?"))
                f0 = frame
                self.inner[name][f"{Path(f0.f_code.co_filename).name}:{f0.f_lineno} {f0.f_code.co_name}"] += 1
                f = frame
                while f is not None and not any(d in f.f_code.co_filename
                                                for d in ("/escape/", "/kernels/", "/benchmarks/")):
                    f = f.f_back
                if f is not None:
                    self.ours[name][f"{Path(f.f_code.co_filename).name}:{f.f_lineno} {f.f_code.co_name}"] += 1

    def summary(self, top: int = 12) -> dict:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        return {"samples": self.samples, "interval_s": self.interval,
                "threads": {k: {"inner": self.inner[k].most_common(top),
                                "escape": self.ours[k].most_common(top)} for k in sorted(self.inner)}}


def _watch_module_loads() -> list:
    """Record each Warp ``Module.load`` call that takes over 2 ms (a build, or a load from the
    kernel cache: a module loaded once per process is expected, one reloaded per point is not):
    ``[(module name, milliseconds), ...]``, appended as they happen."""
    import warp

    ctx = getattr(getattr(warp, "_src", None), "context", None) or warp.context
    loads: list = []
    orig = ctx.Module.load

    def load(self, *args, **kw):
        t0 = time.perf_counter()
        try:
            return orig(self, *args, **kw)
        finally:
            ms = (time.perf_counter() - t0) * 1e3
            if ms > 2.0:
                loads.append((str(getattr(self, "name", "?")), round(ms, 1)))

    ctx.Module.load = load
    return loads


def child(a) -> int:
    """One variant in this process: the sweep as ``escape sweep`` runs it (or ``sweep_rate.py``)."""
    out: dict = {}
    loads = _watch_module_loads()
    sampler = _Sampler(a.sample)
    t0 = time.perf_counter()
    archive = os.path.join(a.tmp, f"{a.child}.h5")
    rounds = None
    if a.child == "rate":
        import sweep_rate

        rc = sweep_rate.main([a.spec, "--device", a.device, "--skip-analysis", "--archive", archive,
                              "--out", a.child_out + ".rate.json", *(["--only", a.only] if a.only else [])])
        rep = json.loads(Path(a.child_out + ".rate.json").read_text())
        out.update(run_sweep_s=rep.get("wall_s"), rounds_timeline=rep.get("rounds_timeline"))
    else:
        if a.child == "warm":
            from sweep_rate import standard_rate

            out["standard"] = standard_rate(a.device)
        if a.child == "pool":
            import warp as wp

            from escape.simulate import resolve_device

            dev = resolve_device(a.device)
            if dev != "cpu":
                wp.set_mempool_release_threshold(dev, 0.5)
                out["mempool_release_threshold"] = wp.get_mempool_release_threshold(dev)
        if a.child == "rounds":
            from escape import batch

            rounds = batch.ROUNDS = []
        import contextlib
        import io

        import escape.sweep as sweep_pkg
        from escape.cli import main as cli

        span: dict = {}
        inner = sweep_pkg.run_sweep

        def timed_run_sweep(*args, **kw):  # the CLI imports run_sweep from escape.sweep when it runs
            span["start"] = time.perf_counter()
            try:
                return inner(*args, **kw)
            finally:
                span["end"] = time.perf_counter()

        sweep_pkg.run_sweep = timed_run_sweep
        err = io.StringIO()
        t1 = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(err):
            rc = cli(["sweep", a.spec, "--out", archive, "--device", a.device, "--no-progress",
                      *(["--only", a.only] if a.only else [])])
        out["cli_s"] = time.perf_counter() - t1
        m = re.search(r"point\(s\) run, \d+ already complete, ([0-9.]+) s", err.getvalue())
        out.update(run_sweep_s=float(m.group(1)) if m else None, output_tail=err.getvalue()[-600:])
        if "start" in span and "end" in span:  # the CLI's time before and after run_sweep
            out.update(before_run_sweep_s=span["start"] - t1,
                       after_run_sweep_s=t1 + out["cli_s"] - span["end"])
        print(err.getvalue()[-600:], end="", flush=True)
        if rounds and "start" in span:
            from sweep_rate import _rounds_timeline

            out["rounds_timeline"] = _rounds_timeline(rounds, span["start"], span["end"] - span["start"])
            out["rounds"] = len(rounds)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    out.update(variant=a.child, rc=rc, wall_s=time.perf_counter() - t0, user_s=ru.ru_utime, sys_s=ru.ru_stime,
               minor_faults=ru.ru_minflt, major_faults=ru.ru_majflt, voluntary_switches=ru.ru_nvcsw,
               involuntary_switches=ru.ru_nivcsw, stacks=sampler.summary(), module_loads=len(loads),
               module_load_s=sum(ms for _, ms in loads) / 1e3,
               module_loads_by_name=collections.Counter(n for n, _ in loads).most_common(10))
    Path(a.child_out).write_text(json.dumps(out, indent=1))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("spec")
    p.add_argument("--device", default="cuda")
    p.add_argument("--out", required=True, help="folder for sweep_ab.json and the stack dumps")
    p.add_argument("--only", default=None)
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--limit", type=float, default=150.0, help="seconds a variant may run (then SIGINT)")
    p.add_argument("--sample", type=float, default=0.5, help="seconds between stack dumps (0: none)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--child-out", default=None, help=argparse.SUPPRESS)
    p.add_argument("--tmp", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        return child(a)
    variants = [v for v in a.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        print(f"sweep_ab: unknown variant(s) {bad}; known: {', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="sweep_ab_") as tmp:
        for v in variants:
            co = os.path.join(a.out, f"sweep_ab_{v}.json")
            Path(co).unlink(missing_ok=True)
            cmd = [sys.executable, __file__, a.spec, "--device", a.device, "--out", a.out, "--child", v,
                   "--child-out", co, "--tmp", tmp, "--sample", str(a.sample),
                   *(["--only", a.only] if a.only else [])]
            t0 = time.perf_counter()
            proc = subprocess.Popen(cmd)
            try:
                proc.wait(timeout=a.limit)
            except subprocess.TimeoutExpired:
                proc.send_signal(2)
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            r = json.loads(Path(co).read_text()) if os.path.exists(co) else {"variant": v}
            r.update(process_s=time.perf_counter() - t0, exit_status=proc.returncode,
                     limited=(time.perf_counter() - t0) >= a.limit)
            results[v] = r
            rs = r.get("run_sweep_s")
            print(f"{v:7s} run_sweep {rs if rs is None else round(rs, 1)} s, process {r['process_s']:.1f} s, "
                  f"user {r.get('user_s', float('nan')):.1f} s, sys {r.get('sys_s', float('nan')):.1f} s, "
                  f"{r.get('module_loads')} module loads ({r.get('module_load_s', float('nan')):.1f} s), "
                  f"faults {r.get('minor_faults')}, switches {r.get('voluntary_switches')}/"
                  f"{r.get('involuntary_switches')}, exit {proc.returncode}"
                  + (" (limit)" if r["limited"] else ""), flush=True)
            for p2 in Path(tmp).glob("*.h5"):
                p2.unlink()
    Path(a.out, "sweep_ab.json").write_text(json.dumps({"spec": a.spec, "device": a.device, "only": a.only,
                                                        "variants": results}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
