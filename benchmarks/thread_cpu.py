"""Which threads of a command burn CPU, in user or kernel mode, and in which system calls.

    python benchmarks/thread_cpu.py --out F.json [--interval S] [--limit S] -- COMMAND ...

Runs COMMAND and, every ``--interval`` seconds (default 0.2), reads ``/proc/PID/task/*/stat``
(each thread's name and user/system clock ticks) and ``/proc/PID/task/*/syscall`` (the system call
each thread is in, by number, or ``running``). Linux only; no tracer is attached, so the command
runs at its own speed. Past ``--limit`` seconds (default 600) the command gets SIGINT, then
SIGKILL 20 s later. JSON: the command, its exit status and wall seconds, and per thread (by id):
name, user and system seconds, the samples by system call (names for the x86-64 numbers below),
sorted by system seconds. Used on the GPU machine to find where ``escape sweep`` spends its
system time (docs/performance.md).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

#: x86-64 system call numbers of the calls a CUDA process waits or works in
SYSCALLS = {0: "read", 1: "write", 7: "poll", 9: "mmap", 10: "mprotect", 11: "munmap", 16: "ioctl",
            23: "select", 24: "sched_yield", 28: "madvise", 35: "nanosleep", 202: "futex",
            228: "clock_gettime", 230: "clock_nanosleep", 232: "epoll_wait", 271: "ppoll",
            281: "epoll_pwait", 61: "wait4", 3: "close", 257: "openat", 5: "fstat", 262: "newfstatat",
            74: "fsync", 75: "fdatasync", 17: "pread64", 18: "pwrite64", 12: "brk", 25: "mremap"}
TICK = os.sysconf("SC_CLK_TCK")


def _sample(pid: int, threads: dict) -> None:
    base = Path(f"/proc/{pid}/task")
    try:
        tids = os.listdir(base)
    except OSError:
        return
    for tid in tids:
        try:
            stat = (base / tid / "stat").read_text()
            sc = (base / tid / "syscall").read_text().split()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        t = threads.setdefault(tid, {"name": name, "calls": collections.Counter()})
        t["name"] = name
        t["user_s"], t["sys_s"] = int(fields[11]) / TICK, int(fields[12]) / TICK
        call = sc[0] if sc else "?"
        if call.lstrip("-").isdigit() and int(call) >= 0:
            call = SYSCALLS.get(int(call), f"syscall {call}")
        t["calls"][call] += 1


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--" not in argv:
        print("thread_cpu: usage: thread_cpu.py --out F.json [--interval S] [--limit S] -- COMMAND ...",
              file=sys.stderr)
        return 2
    k = argv.index("--")
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--interval", type=float, default=0.2)
    ap.add_argument("--limit", type=float, default=600.0)
    a = ap.parse_args(argv[:k])
    cmd = argv[k + 1:]
    if not cmd or not a.interval > 0 or not a.limit > 0:
        print("thread_cpu: needs a command, --interval > 0 and --limit > 0", file=sys.stderr)
        return 2
    if not Path("/proc/self/task").is_dir():
        print("thread_cpu: needs Linux /proc", file=sys.stderr)
        return 2
    threads: dict = {}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    signalled = None
    try:
        while proc.poll() is None:
            _sample(proc.pid, threads)
            el = time.perf_counter() - t0
            if signalled is None and el > a.limit:
                proc.send_signal(signal.SIGINT)
                signalled = el
            elif signalled is not None and el > signalled + 20:
                proc.kill()
            time.sleep(a.interval)
    except KeyboardInterrupt:
        proc.kill()
    proc.wait()
    rows = sorted(({"tid": tid, **t, "calls": dict(t["calls"].most_common(8))} for tid, t in threads.items()),
                  key=lambda r: -r.get("sys_s", 0.0))
    out = {"command": cmd, "exit_status": proc.returncode, "wall_s": time.perf_counter() - t0,
           "interval_s": a.interval, "limited": signalled is not None,
           "user_s": sum(r.get("user_s", 0.0) for r in rows), "sys_s": sum(r.get("sys_s", 0.0) for r in rows),
           "threads": rows}
    Path(a.out).write_text(json.dumps(out, indent=1))
    print(f"thread_cpu: {out['wall_s']:.1f} s, user {out['user_s']:.1f} s, sys {out['sys_s']:.1f} s "
          f"(threads still alive at their last sample), exit {proc.returncode}")
    for r in rows[:6]:
        print(f"  {r['tid']:>8} {r['name']:16s} user {r.get('user_s', 0):7.1f} sys {r.get('sys_s', 0):7.1f}  "
              + ", ".join(f"{c} {n}" for c, n in r["calls"].items()))
    return 0 if proc.returncode == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
