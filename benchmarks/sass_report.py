"""Registers and hot-loop length of the escape kernel's CUDA code, without a GPU.

Warp compiles the kernel ahead of time for an architecture (NVRTC ships inside warp-lang and
needs no driver); ``cuobjdump`` (CUDA toolkit, or the ``nvidia-cuda-cuobjdump`` wheel) then
prints the registers per thread and the SASS. The hot loop is the innermost backward branch
whose body holds the Philox multiplies; its *hot path* skips forward branches over rare
blocks (escape recording, ``n >= 4`` pulses: blocks with atomics, calls or float64 math).
That rule fits the 'count' scheme; for 'exact' (whose common no-pulse step also does float64
work) only the registers and the loop size are meaningful.

    python benchmarks/sass_report.py [--arch 90] [--case count,float32,0,0[,LAW]] [--sass]

It needs ``cuobjdump`` and ``nvdisasm`` on the PATH (``pip install --target DIR
nvidia-cuda-cuobjdump nvidia-cuda-nvdisasm``; the binaries are in ``DIR/nvidia/cu*/bin``).

``LAW`` (``poisson``, the default, ``bipoisson``, ``exponential``, ``binomial``) picks the
shot-noise law's kernel; for the laws the hot path takes every block that holds no call, atomic
or float64 math, so it counts the pulse paths as if every warp took them.

Prints one line per case: registers, spill stack, static loop size, hot-path instructions per
pair of steps (one loop iteration = two steps), and the ``sass`` digest of the module's code (both
float types; the SHA-256 of the SASS without addresses and without the hashes Warp puts in the
names): a refactor that should leave the CUDA code alone leaves it unchanged.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import tempfile


def sass_digest(sass: str) -> str:
    """The first 16 hex digits of the SHA-256 of ``sass`` (every function, in name order) without
    instruction addresses and without the module hashes in the names."""
    text = re.sub(r"_[0-9a-f]{8}_", "_", re.sub(r"/\*[0-9a-f]{4,}\*/", "", sass))
    funcs = ["\n".join(ln.strip() for ln in f.splitlines() if ln.strip())
             for f in text.split("Function : ")[1:]]
    return hashlib.sha256("\n".join(sorted(funcs)).encode()).hexdigest()[:16]


def hot_path(sass: str) -> tuple[int, int, list[str]]:
    """(static loop size, hot-path length, hot-path listing) of the first kernel in ``sass``."""
    f = sass.split("Function : ")[1]
    ins = [(int(a, 16), b.strip()) for a, b in re.findall(r"/\*([0-9a-f]{4,})\*/\s+([^;]*);", f)]
    idx = {a: i for i, (a, _) in enumerate(ins)}
    best = None
    for i, (a, b) in enumerate(ins):
        m = re.search(r"BRA.*?0x([0-9a-f]+)", b)
        if m and int(m.group(1), 16) <= a:
            s = idx[int(m.group(1), 16)]
            wide = sum("IMAD.WIDE.U32" in x for _, x in ins[s:i])
            if 15 <= wide <= 30 and (best is None or i - s < best[1] - best[0]):
                best = (s, i)
    if best is None:
        raise RuntimeError("no loop with one Philox call found")
    s, e = best
    i, path = s, []
    while i <= e:
        a, b = ins[i]
        path.append(f"{a:05x} {b}")
        m = re.search(r"^@!?P\d BRA.*?0x([0-9a-f]+)|^BRA.*?0x([0-9a-f]+)", b)
        if m and i < e:
            tgt = idx[int(m.group(1) or m.group(2), 16)]
            if i < tgt <= e + 1:
                body = [x for _, x in ins[i + 1:tgt]]
                rare = any(k in x for x in body for k in ("CALL", "ATOM", "DFMA", "DMUL", "MUFU.RCP64"))
                if rare or b.startswith("BRA"):
                    i = tgt
                    continue
        i += 1
    return e - s + 1, len(path), path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arch", type=int, default=90)
    ap.add_argument("--case", action="append", default=None,
                    help="scheme,precision,kind,ptrs[,law] (default: count, float32 and float64, cubic, "
                         "poisson)")
    ap.add_argument("--sass", action="store_true", help="print the hot path")
    a = ap.parse_args(argv)
    if shutil.which("cuobjdump") is None:
        raise SystemExit("cuobjdump not found (CUDA toolkit or: pip install nvidia-cuda-cuobjdump)")
    import warp as wp

    wp.config.quiet = True
    from escape.kernels import escape_kernel as ek
    from escape.kernels.params import LAWS, SCHEMES

    cases = a.case or ["count,float32,0,0", "count,float64,0,0"]
    for case in cases:
        fields = case.split(",")
        if len(fields) not in (4, 5) or fields[0] not in SCHEMES or fields[1] not in ("float32", "float64") \
                or (len(fields) == 5 and fields[4] not in LAWS):
            raise SystemExit(f"--case {case!r}: expected scheme,precision,kind,ptrs[,law] with a scheme of "
                             f"{sorted(SCHEMES)}, float32 or float64, a law of {sorted(LAWS)}")
        scheme, prec, kind, ptrs = fields[:4]
        law = fields[4] if len(fields) == 5 else "poisson"
        T = {"float32": wp.float32, "float64": wp.float64}[prec]
        kern = ek.escape_kernel(T, SCHEMES[scheme], int(kind), int(ptrs), law=LAWS[law])
        with tempfile.TemporaryDirectory() as d:
            wp.compile_aot_module(kern.module, arch=a.arch, module_dir=d, use_ptx=False)
            cubin = next(os.path.join(d, f) for f in os.listdir(d) if f.endswith(".cubin"))
            res = subprocess.run(["cuobjdump", "-res-usage", cubin], capture_output=True, text=True).stdout
            sass = subprocess.run(["cuobjdump", "-sass", cubin], capture_output=True, text=True).stdout
        # the module holds both float types: pick the function of this one by its argument types
        funcs = ["Function : " + c for c in sass.split("Function : ")[1:]]
        usage = dict(re.findall(r"Function (\S+):\n\s+(REG:\d+ STACK:\d+)", res))
        # of the two overloads in the module, the float64 one has more float64 FMAs
        ranked = sorted(funcs, key=lambda fsrc: fsrc.count(" DFMA "))
        fsrc = ranked[-1] if prec == "float64" else ranked[0]
        chosen = (fsrc.split("Function : ")[1].split()[0], *hot_path(fsrc))
        name, static, hot, path = chosen
        print(f"{law} {scheme:5s} {prec} kind {kind} ptrs {ptrs} max_registers {ek.MAX_REGISTERS or 'auto'}: "
              f"{usage.get(name, '?')}  loop {static} instr, hot path {hot} instr per pair of steps, "
              f"sass {sass_digest(sass)}")
        if a.sass:
            print("\n".join(path))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
