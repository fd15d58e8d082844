"""Many runs in flight at once: one launch advances the particles of many runs (sweep points)
of the same kernel variant, and each run's escape times are bit-identical to its run alone.

``run_batched(requests, device)`` takes runs as ``simulate`` does (problem, events, particles,
max_steps, seed; the default ``steps_per_launch``, ``min_time`` and ``chunks``) and returns
their ``SimulationResult``s, calling ``on_done(index, result)`` as each run finishes (a sweep
writes it to the archive then).

How a run stays what it is alone:

- its particles are the chunks of ``EscapeSimulation`` (the same bounds, ids and event-buffer
  capacities), laid out in one set of state arrays (``kernels.batch_kernel``), initialised by the
  same init kernel with the same ids and seed;
- each thread runs the escape kernel's own per-particle body (``run_particle``) with its run's
  step parameters, seed, ids and steps for the launch;
- each run's launch schedule is its own: a ``_stopping.StopRule`` (the rule of
  ``simulate._run_to_target``) gives the steps of its next launch from its own step counts and
  escapes, or ends it; a launch of the batch advances each unfinished run by its own steps, and
  a finished run leaves the launch (its particles cost nothing more);
- a chunk whose buffer overflowed is grown and its run relaunched with zero steps, as
  ``EscapeSimulation.step`` does, before the next decision.

On the CPU every run's chunk is launched whole by one host thread (the chunks of the batch split
over ``_default_chunks`` threads, as a run alone splits its chunks), so even the order in which
a chunk's particles claim buffer slots is that of the run alone. On CUDA that order is not fixed
alone either (``simulate``'s ``seed``).

Batches: runs are grouped by kernel variant (float type, scheme, potential kind, Poisson
regime, lanes mode, law; ``variant``), one batch per variant. The batch is a pool of ``fill``
particle slots (on CUDA four times the device's resident threads at the kernels' register cap,
on the CPU ``CPU_FILL``) that admits the variant's runs longest first (estimated work,
``sweep._cost.run_cost``), each as soon as slots are free, so that the device stays full until
the last runs and the runs finish one after the other.
"""

from __future__ import annotations

import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ._stopping import StopRule
from .problem import Problem

__all__ = ["RunRequest", "run_batched", "variant"]

#: Threads per SM resident at the escape kernels' register cap (64 registers: 4 blocks of 256).
_RESIDENT_PER_SM = 1024
#: A CUDA batch holds up to this many times the device's resident threads.
_FILL_FACTOR = 4
#: A CPU batch holds up to this many particle slots: four CPU runs of the default 1024 particles.
#: A cap, so that a CPU sweep's runs finish (and are archived) one after the other as on CUDA,
#: instead of all at the end, and a kill loses at most the runs in flight.
CPU_FILL = 4096

#: benchmarks/sweep_rate.py sets a list here: each launch round of every batch appends its
#: ``variant``, start (``time.perf_counter()``), wall and drain seconds, the launch's GPU seconds
#: (CUDA events; None on the CPU), runs, particles and particle-steps launched, and the most steps
#: a run took (the round lasts as long as its longest run's threads).
ROUNDS: list | None = None


@dataclass
class RunRequest:
    """One run, as ``simulate(problem, events=..., particles=..., max_steps=..., seed=...)``."""

    problem: Problem
    events: int
    particles: int | None = None
    max_steps: int | None = None
    seed: int = 0


@dataclass
class _Plan:
    """What ``simulate`` derives for a run before it launches."""

    index: int  # in the requests
    req: RunRequest
    particles: int
    nchunks: int
    steps_per_launch: int
    min_time: float
    min_steps: int
    prm: object = None
    lanes: int = 0
    key: tuple = ()
    sizing: object = None  # RunSize, simulate's info["particles_sizing"] where the default count was lowered
    segs: list = field(default_factory=list)  # segment indices of the batch
    rule: StopRule | None = None
    pids: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    launches: int = 0
    overflows: int = 0
    wall: float = 0.0
    j: int = 0  # in its batch


def _plan(index: int, req: RunRequest, dev: str, chunks: int | None) -> _Plan:
    from . import simulate as sm
    from .kernels.params import LAWS

    if not isinstance(req.problem, Problem):
        raise ValueError(f"problem must be a Problem, got {type(req.problem).__name__}")
    ms = req.max_steps
    if ms is not None and not (isinstance(ms, (int, np.integer)) and ms >= 1):
        raise ValueError(f"max_steps must be an integer >= 1 or None, got {ms!r}")
    if not (isinstance(req.seed, (int, np.integer)) and 0 <= req.seed < 2**32):
        raise ValueError(f"seed must be an integer in [0, 2^32), got {req.seed!r}")
    kind = "cpu" if dev == "cpu" else "cuda"
    particles, sizing = req.particles, None
    sm.check_run_size(particles or 1, req.events, dev)
    if particles is None:  # as simulate() sizes it: the start-up rule's default count
        from .sweep._cost import default_particles

        particles, sizing = default_particles(req.problem, int(req.events), kind, min_time=None, max_steps=ms,
                                              lanes=sm.cpu_lanes_mode(req.problem, dev) != sm.LANES_OFF)
    sm.check_run_size(particles, req.events, dev)
    particles = int(particles)
    nchunks = sm._default_chunks(dev) if chunks is None else int(chunks)
    nchunks = max(1, min(nchunks, particles))
    min_time = float(sm.default_min_time(req.problem))
    min_steps = int(math.ceil(min_time / req.problem.dt - 1e-9)) if min_time > 0 else 0
    prm = sm.step_params(req.problem)
    lanes = sm.cpu_lanes_mode(req.problem, dev)
    ptrs = int(prm.ptrs) if prm.scheme == 0 else 0
    law = int(LAWS[req.problem.law])
    key = (req.problem.precision, int(prm.scheme), int(prm.kind), ptrs, int(lanes), law)
    p = _Plan(index=index, req=req, particles=particles, nchunks=nchunks,
              steps_per_launch=sm._default_steps_per_launch(dev, particles), min_time=min_time,
              min_steps=min_steps, prm=prm, lanes=lanes, key=key, sizing=sizing)
    p.rule = StopRule(events=req.events, max_steps=ms, min_steps=min_steps, relax=True, particles=particles,
                      steps_per_launch=p.steps_per_launch, dt=req.problem.dt)
    return p


def variant(problem: Problem, device: str) -> tuple:
    """The kernel variant of ``problem`` on the Warp device ``device``: runs of one variant can
    share a batch. ``(precision, scheme, potential kind, regime, lanes mode, law)``."""
    return _plan(0, RunRequest(problem, 1, 1), device, 1).key


def _fill(dev: str) -> int:
    if dev == "cpu":
        return CPU_FILL
    import warp as wp

    return _FILL_FACTOR * _RESIDENT_PER_SM * int(wp.get_device(dev).sm_count)


def _batches(plans: list[_Plan], dev: str, fill: int | None) -> list[tuple[list[_Plan], int]]:
    """The batches, ``(runs in order of admission, slot capacity)``: per variant, a pool of
    ``fill`` particle slots (default ``CPU_FILL`` on the CPU, ``_FILL_FACTOR`` times the resident
    threads on CUDA) that admits the variant's runs longest first (``sweep._cost.run_cost``) as
    others finish; a run larger than the pool runs alone in it."""
    by_key: dict = {}
    for p in plans:
        by_key.setdefault(p.key, []).append(p)
    from .sweep._cost import run_cost

    fill = _fill(dev) if fill is None else int(fill)
    return [(sorted(group, key=lambda p: -run_cost(p.req.problem, p.req.events, p.particles)), fill)
            for group in by_key.values()]


def run_batched(requests, device: str = "auto", *, on_done=None, chunks: int | None = None,
                fill: int | None = None, timers: dict | None = None) -> list:
    """Run every request, many at once; return their ``SimulationResult``s in request order.

    Parameters
    ----------
    requests : sequence of RunRequest
    device : {"auto", "cpu", "cuda", "cuda:N"}
    on_done : callable, optional
        ``on_done(index, result)`` as each run finishes (before the others of its batch), called
        from the thread that builds the results (one, in the order the runs finish); an exception
        it raises stops the batch at the next finished run and is raised here.
    chunks : int, optional
        Chunks per run, as ``simulate``'s (default: the CPU's cores, 1 on CUDA).
    fill : int, optional
        Particle slots of a batch: a run starts when slots are free (default: a variant's runs
        all at once on the CPU, four times the resident threads on CUDA).
    timers : dict, optional
        Filled with ``{index: {"startup_s", "launch_s", "drain_s"}}``: each run's share of its
        batch's set-up, launches and event reads (benchmarks/sweep_rate.py).

    Every result equals ``simulate(r.problem, events=r.events, particles=r.particles,
    max_steps=r.max_steps, seed=r.seed, device=device)`` in everything but wall time: escape
    times, counts, status and ``info`` (but ``particle_steps_per_s``).
    """
    from .simulate import resolve_device

    dev = resolve_device(device)
    plans = [_plan(i, r, dev, chunks) for i, r in enumerate(requests)]
    results: list = [None] * len(plans)

    def deliver(p: _Plan, batch: _Batch, res) -> None:
        results[p.index] = res
        if timers is not None:
            timers[p.index] = batch.timers[p.index]
        if on_done is not None:
            on_done(p.index, res)

    # a finished run's result (its escape times sorted per particle: most of the host's work
    # at many escapes) is built on the finisher thread while the launches go on
    finisher = ThreadPoolExecutor(max_workers=1, thread_name_prefix="escape-finish")
    pending: list = []

    try:
        for group, capacity in _batches(plans, dev, fill):
            batch = _Batch(group, dev, capacity)
            try:
                for p, build in batch.run():
                    raise_failed(pending)
                    pending.append(finisher.submit(lambda p=p, b=batch, f=build: deliver(p, b, f())))
            finally:
                batch.close()
    finally:
        finisher.shutdown(wait=True)  # the runs finished so far are delivered, whatever ended the loop
    raise_failed(pending)  # all done now
    return results


def raise_failed(futures) -> None:
    """Raise the error of the first of ``futures`` that is done and failed (the background
    threads of a batch: results built, archive writes)."""
    for f in futures:
        if f.done() and f.exception() is not None:
            raise f.exception()


def _host_copy(arr) -> np.ndarray:
    """A host array of the device array ``arr`` that later launches leave alone: CUDA's
    ``numpy()`` is a copy already, the CPU's a view of the reused buffer."""
    return arr.numpy() if arr.device.is_cuda else arr.numpy().copy()


class _Batch:
    """The runs of one variant on one device: a pool of particle slots, the segments (chunks)
    of the runs admitted to it, their event buffers, the launches."""

    def __init__(self, plans: list[_Plan], dev: str, capacity: int):
        import warp as wp

        from . import simulate as sm
        from .kernels import batch_kernel as bk
        from .kernels.cpu_lanes import LANES
        from .kernels.params import kernel_params, kernel_structs

        t0 = time.perf_counter()
        self.wp, self.dev, self.plans = wp, dev, plans
        self.timers = {p.index: {"startup_s": 0.0, "launch_s": 0.0, "drain_s": 0.0} for p in plans}
        precision, scheme, kind, ptrs, lanes, law = plans[0].key
        self.T = T = sm._float_type(precision)
        self.lanes = lanes
        self.group = LANES if lanes else 1
        self.kernel = bk.batch_kernel(T, scheme, kind, ptrs, lanes, law)
        wp.load_module(self.kernel.module, device=dev)
        # every run's chunks, as EscapeSimulation's; their slots are assigned on admission
        seg_pid, seg_point, seg_n = [], [], []
        for j, p in enumerate(plans):
            p.j = j
            bounds = np.linspace(0, p.particles, p.nchunks + 1).astype(np.int64)
            p.segs = list(range(len(seg_n), len(seg_n) + p.nchunks))
            for c in range(p.nchunks):
                seg_n.append(int(bounds[c + 1] - bounds[c]))
                seg_pid.append(int(bounds[c]))
                seg_point.append(j)
            p.block = sum(self._padded(seg_n[s]) for s in p.segs)
        nseg = len(seg_n)
        self.seg_n = np.array(seg_n, np.int64)
        self.seg_local = np.array(seg_pid, np.int64)  # a chunk's first particle id in its run
        self.seg_off = np.zeros(nseg, np.int64)
        need = max(p.block for p in plans)
        cap = max(int(capacity), need)
        if cap >= 2**31:
            raise ValueError(f"a batch of {cap} particle slots exceeds Warp's 32-bit indices")
        self.free = [(0, cap)]  # free slot ranges (start, length), sorted
        self.queue = list(plans)
        self.active: list[_Plan] = []
        with wp.ScopedDevice(dev):
            self.x = wp.zeros(cap, dtype=T)
            self.y = wp.zeros(cap, dtype=T)
            self.step = wp.zeros(cap, dtype=wp.int64)
            self.start = wp.zeros(cap, dtype=wp.int64)
            self.tau = wp.zeros(cap, dtype=wp.float64)
            self.counts = wp.zeros((nseg, 1), dtype=wp.int32)
            self.placeholder = [sm.event_buffer(1, dev, count=self.counts[s]) for s in range(nseg)]
            self.evlist = list(self.placeholder)
            self.seg_point = wp.array(np.array(seg_point, np.int32), dtype=wp.int32)
            self.seeds = wp.array(np.array([p.req.seed for p in plans], np.uint32), dtype=wp.uint32)
            # kept: a wide-table struct (Poisson, ptrs = 2) holds its run's table array, whose
            # address the array of structs copies
            self.kparams = [kernel_params(p.prm, dev) for p in plans]
            self.prms = wp.array(self.kparams, dtype=kernel_structs(law, scheme, ptrs)[T])
            self.n_steps_host = np.zeros(len(plans), np.int64)
            self.n_steps = wp.zeros(len(plans), dtype=wp.int64)
        self.seg_of_host = np.full(cap, -1, np.int32)
        self._slots_cache: dict = {}
        self._gpu_timer = None  # CUDA events timing a round's launch, while ROUNDS is set
        self._slots_lock = threading.Lock()
        self.nthreads = sm._default_chunks(dev) if dev == "cpu" else 1
        self._pool = ThreadPoolExecutor(max_workers=self.nthreads) if self.nthreads > 1 else None
        self._setup_s = time.perf_counter() - t0

    def _padded(self, n: int) -> int:
        return -(-n // self.group) * self.group

    # -- the slot pool ----------------------------------------------------------------------
    def _alloc(self, n: int) -> int | None:
        for k, (a, m) in enumerate(self.free):
            if m >= n:
                self.free[k:k + 1] = [(a + n, m - n)] if m > n else []
                return a
        return None

    def _release(self, p: _Plan) -> None:
        a = int(self.seg_off[p.segs[0]])
        self.free.append((a, p.block))
        self.free.sort()
        merged: list = []
        for b, m in self.free:
            if merged and merged[-1][0] + merged[-1][1] == b:
                merged[-1] = (merged[-1][0], merged[-1][1] + m)
            else:
                merged.append((b, m))
        self.free = merged
        for s in p.segs:
            self.evlist[s] = self.placeholder[s]
            self.seg_of_host[self.seg_off[s]:self.seg_off[s] + self.seg_n[s]] = -1
        self.active.remove(p)

    def _admit(self) -> list[_Plan]:
        """Admit queued runs, in order, while their slots fit: place and initialise them."""
        wp = self.wp
        from . import simulate as sm
        from .kernels import escape_kernel as ek

        t0 = time.perf_counter()
        new = []
        while self.queue:
            a = self._alloc(self.queue[0].block)
            if a is None:
                break
            p = self.queue.pop(0)
            for s in p.segs:
                n = int(self.seg_n[s])
                self.seg_off[s] = a
                self.seg_of_host[a:a + n] = s
                self.evlist[s] = sm.event_buffer(max(1024, 2 * n), self.dev, count=self.counts[s])
                a += self._padded(n)
            new.append(p)
        if not new:
            return new
        with wp.ScopedDevice(self.dev):
            init = ek.OVERLOADS[self.T]["init"]
            for p in new:
                for s in p.segs:
                    a, n = int(self.seg_off[s]), int(self.seg_n[s])
                    views = [arr[a:a + n] for arr in (self.x, self.y, self.step, self.tau)]
                    wp.launch(init, dim=n, inputs=[*views, p.prm, int(self.seg_local[s]),
                                                   wp.uint32(p.req.seed)])
                    self.start[a:a + n].zero_()
            self.active += new
            self._upload()
            wp.synchronize_device(self.dev)
        share = (time.perf_counter() - t0 + self._setup_s) / len(new)
        self._setup_s = 0.0
        for p in new:
            self.timers[p.index]["startup_s"] += share
            p.wall += share
        return new

    def _upload(self) -> None:
        """The segment tables of the runs admitted now, on the device."""
        wp = self.wp
        from .kernels.params import EventBuffer

        self.evs = wp.array(self.evlist, dtype=EventBuffer)
        self.seg_pid0 = wp.array((self.seg_local - self.seg_off).astype(np.int32), dtype=wp.int32)
        if self.lanes:
            g_base, g_n, g_seg = [], [], []
            self.seg_groups = {}
            for p in self.active:
                for s in p.segs:
                    off, n, first = int(self.seg_off[s]), int(self.seg_n[s]), len(g_base)
                    for b in range(0, n, self.group):
                        g_base.append(off + b)
                        g_n.append(min(self.group, n - b))
                        g_seg.append(s)
                    self.seg_groups[s] = np.arange(first, len(g_base), dtype=np.int32)
            self.g_base, self.g_n, self.g_seg = (wp.array(np.array(v, np.int32), dtype=wp.int32)
                                                 for v in (g_base, g_n, g_seg))
        else:
            self.seg_of = wp.array(self.seg_of_host, dtype=wp.int32)

    # -- launching --------------------------------------------------------------------------
    def _pieces(self, segs: list[int], cost: np.ndarray) -> list[list[int]]:
        """``segs`` split into at most ``nthreads`` runs of whole segments of similar cost."""
        k = self.nthreads
        if k == 1 or len(segs) == 1:
            return [segs]
        total = float(cost.sum())
        out, cur, acc = [], [], 0.0
        for s, c in zip(segs, cost, strict=True):
            cur.append(s)
            acc += float(c)
            if len(out) < k - 1 and acc >= total * (len(out) + 1) / k:
                out.append(cur)
                cur = []
        if cur:
            out.append(cur)
        return out

    def _launch_piece(self, segs: list[int]) -> None:
        wp = self.wp
        with wp.ScopedDevice(self.dev):
            if self.lanes:
                idx = np.concatenate([self.seg_groups[s] for s in segs])
                wp.launch(self.kernel, dim=len(idx), inputs=[
                    self.x, self.y, self.step, self.start, self.tau, wp.array(idx, dtype=wp.int32),
                    self.g_base, self.g_n, self.g_seg, self.seg_pid0, self.seg_point, self.n_steps,
                    self.seeds, self.prms, self.evs])
            else:
                slots = self._slot_list(segs)
                wp.launch(self.kernel, dim=slots.shape[0], inputs=[
                    self.x, self.y, self.step, self.start, self.tau, slots,
                    self.seg_of, self.seg_pid0, self.seg_point, self.n_steps, self.seeds, self.prms,
                    self.evs])
            if self.dev != "cpu":
                if self._gpu_timer is not None:
                    wp.record_event(self._gpu_timer[1])
                wp.synchronize_device(self.dev)

    def _slot_list(self, segs: list[int]):
        """The slots of the segments ``segs``, on the device, kept for the next launches (a
        segment's slots do not change while its run is in the batch, and successive launches
        mostly launch the same runs); the CPU's host threads each ask for their own piece."""
        key = tuple(segs)
        arr = self._slots_cache.get(key)
        if arr is None:
            off, n = self.seg_off, self.seg_n
            idx = np.concatenate([np.arange(off[s], off[s] + n[s], dtype=np.int32) for s in segs])
            arr = self.wp.array(idx, dtype=self.wp.int32, device=self.dev)
            with self._slots_lock:
                if len(self._slots_cache) >= 4 * self.nthreads:  # lists of launches gone by
                    self._slots_cache.clear()
                self._slots_cache[key] = arr
        return arr

    def _round(self, runs: list[_Plan], steps: list[int]) -> list[_Plan]:
        """One launch of ``runs``, run ``j`` by ``steps[j]`` steps: record the events, grow
        overflowed buffers; returns the runs whose buffers overflowed."""
        from .kernels.params import EventBuffer
        from .simulate import event_buffer

        wp = self.wp
        t0 = time.perf_counter()
        self.n_steps_host[:] = 0
        segs, cost = [], []
        for p, n in zip(runs, steps, strict=True):
            self.n_steps_host[p.j] = n
            for s in p.segs:
                segs.append(s)
                cost.append(max(n, 1) * int(self.seg_n[s]))
        self.n_steps.assign(self.n_steps_host)
        pieces = self._pieces(segs, np.array(cost, np.float64))
        timing = ROUNDS is not None and self.dev != "cpu"
        if timing:  # the round's GPU time, from CUDA events around its launch
            if self._gpu_timer is None:
                self._gpu_timer = tuple(wp.Event(self.dev, enable_timing=True) for _ in range(2))
            with wp.ScopedDevice(self.dev):
                wp.record_event(self._gpu_timer[0])
        if self._pool is not None and len(pieces) > 1:
            list(self._pool.map(self._launch_piece, pieces))
        else:
            for piece in pieces:
                self._launch_piece(piece)
        t1 = time.perf_counter()
        counts = self.counts.numpy()[:, 0]
        overflowed = []
        for p in runs:
            over = False
            for s in p.segs:
                rec = int(counts[s])
                if rec == 0:
                    continue
                ev = self.evlist[s]
                m = min(rec, ev.capacity)
                p.pids.append(_host_copy(ev.pid[:m]))
                p.steps.append(_host_copy(ev.steps[:m]))
                p.rule.add_events(m)
                if rec > ev.capacity:
                    # parked particles record at the zero-step relaunch, into a larger buffer
                    p.overflows += 1
                    over = True
                    self.evlist[s] = event_buffer(2 * max(ev.capacity, rec), self.dev, count=ev.count)
            if over:
                overflowed.append(p)
        self.counts.zero_()
        if overflowed:
            self.evs = wp.array(self.evlist, dtype=EventBuffer, device=self.dev)
        t2 = time.perf_counter()
        work = np.array([max(n, 1) * p.particles for p, n in zip(runs, steps, strict=True)], np.float64)
        if ROUNDS is not None:
            launched = int(sum(n * p.particles for p, n in zip(runs, steps, strict=True)))
            gpu = wp.get_event_elapsed_time(*self._gpu_timer) / 1e3 if timing else None
            ROUNDS.append({"variant": list(runs[0].key), "t0": t0, "wall_s": t2 - t0, "drain_s": t2 - t1,
                           "gpu_s": gpu, "runs": len(runs), "particles": int(sum(p.particles for p in runs)),
                           "particle_steps": launched, "max_steps": int(max(steps))})
        for p, f in zip(runs, work / work.sum(), strict=True):
            tm = self.timers[p.index]
            tm["launch_s"] += f * (t1 - t0)
            tm["drain_s"] += f * (t2 - t1)
            p.wall += f * (t2 - t0)
        return overflowed

    # -- the runs ---------------------------------------------------------------------------
    def _slots(self, p: _Plan, arr: np.ndarray) -> np.ndarray:
        return np.concatenate([arr[self.seg_off[s]:self.seg_off[s] + self.seg_n[s]] for s in p.segs])

    def run(self):
        """Launch until every run is done; yields ``(plan, build)`` as runs finish, ``build()``
        making the run's result (``_finish``)."""
        while self.active or self.queue:
            step = self.step.numpy()
            runs, steps = [], []
            for p in list(self.active):
                counts = self._slots(p, step)
                n = p.rule.next_steps(int(counts.sum()), int(counts.min()))
                if n is None:
                    build = self._finish(p, step)
                    self._release(p)
                    yield p, build
                else:
                    runs.append(p)
                    steps.append(n)
            for p in self._admit():  # into the slots of the runs just finished
                runs.append(p)
                steps.append(p.rule.next_steps(0, 0))  # every particle at step 0
            if not runs:
                continue
            over = self._round(runs, steps)
            for p in runs:
                p.launches += 1
            while over:
                over = self._round(over, [0] * len(over))

    def _finish(self, p: _Plan, step: np.ndarray):
        """What a finished run leaves (its step counts, events, launch facts; read here, before its
        slots are released), and a function that builds its result from them (on another thread)."""
        from types import SimpleNamespace

        from ._stopping import Run as _Run
        from .simulate import _result

        t0 = time.perf_counter()
        counts = self._slots(p, step)
        start = self._slots(p, self.start.numpy())
        rule = p.rule
        pids, steps = p.pids, p.steps
        p.pids, p.steps = [], []
        view = SimpleNamespace(problem=p.req.problem, steps_per_launch=p.steps_per_launch,
                               launches=p.launches, chunks=p.segs, overflows=p.overflows, lanes=p.lanes,
                               device=self.dev, seed=int(p.req.seed), particles=p.particles)
        censored = int(np.count_nonzero(counts > start))
        p.wall += time.perf_counter() - t0

        def build():
            run = _Run(pids=np.concatenate(pids) if pids else np.zeros(0, np.int32),
                       steps=np.concatenate(steps) if steps else np.zeros(0, np.int64),
                       events=rule.n_events, particle_steps=rule.particle_steps, status=rule.status,
                       min_steps=rule.min_steps, censored=censored, step_counts=counts.astype(np.int64))
            return _result(view, run, min_time=p.min_time, wall=p.wall, sizing=p.sizing)

        return build

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
