"""The particles of one chunk on one device: their state arrays and event buffer, and the host
buffers into which a launch's escapes are drained (``escape.simulate.EscapeSimulation`` launches
one chunk per host thread; ``escape.batch`` shares the event buffer builder), and a chunk's tables
for the batched kernel as a batch of one run (``_AloneRun``, the CUDA default)."""

from __future__ import annotations

import os

import numpy as np

from .kernels.cpu_lanes import LANES_OFF
from .kernels.params import LAW_POISSON, EventBuffer, kernel_structs

__all__ = ["event_buffer", "CUDA_ALONE_BATCHED", "alone_batched", "alone_kernel"]

#: On CUDA a run alone is a batch of one run: ``EscapeSimulation`` launches the batched kernel
#: (``kernels/batch_kernel.py``) with one run's tables instead of the escape kernel, so that a
#: sweep's batched runs (``escape.batch``) are its runs alone by construction, the same machine
#: code. The two kernels' float32 arithmetic differed under CUDA fast math (the step parameters
#: from a global array against kernel arguments: docs/sweeps.md). ``ESCAPE_CUDA_ALONE=kernel``
#: launches the escape kernel itself (A/B benchmarks; batched runs then differ from it in some
#: count-scheme float32 escape times). The CPU always runs the escape (or lanes) kernel, whose
#: runs the batched CPU kernels equal bit for bit.
CUDA_ALONE_BATCHED = os.environ.get("ESCAPE_CUDA_ALONE", "batched").strip() != "kernel"


def alone_batched(device: str, batched: bool | None = None) -> bool:
    """Whether a run alone on the Warp device ``device`` is a batch of one run: on CUDA, unless
    ``ESCAPE_CUDA_ALONE=kernel`` (``CUDA_ALONE_BATCHED``); ``batched`` overrides (CPU tests)."""
    return (device != "cpu" and CUDA_ALONE_BATCHED) if batched is None else bool(batched)


def alone_kernel(T, scheme: int, kind: int, ptrs: int = 0, lanes: int = LANES_OFF, law: int = LAW_POISSON, *,
                 batched: bool = False):
    """The kernel a run alone launches: the batched kernel (no lanes) where ``batched``
    (``alone_batched``), else the escape kernel (``lanes``: the CPU lanes mode); the arguments
    are those of ``kernels.escape_kernel.escape_kernel``."""
    from .kernels import escape_kernel as ek
    from .kernels.batch_kernel import batch_kernel

    if batched:
        return batch_kernel(T, scheme, kind, ptrs, LANES_OFF, law)
    return ek.escape_kernel(T, scheme, kind, ptrs, lanes, law)


def event_buffer(capacity: int, device: str, count=None) -> EventBuffer:
    """An event buffer (``kernels.params.EventBuffer``) of ``capacity`` slots on ``device``, with
    the counter ``count`` (a 1-element int32 array; default a new zeroed one)."""
    import warp as wp

    ev = EventBuffer()
    ev.count = wp.zeros(1, dtype=wp.int32, device=device) if count is None else count
    ev.pid = wp.empty(int(capacity), dtype=wp.int32, device=device)
    ev.steps = wp.empty(int(capacity), dtype=wp.int64, device=device)
    ev.capacity = int(capacity)
    return ev


class _Chunk:
    """State and event buffer of particles ``pid0 .. pid0 + n - 1`` on one device."""

    def __init__(self, wp, T, n: int, pid0: int, device: str, capacity: int):
        self.n = n
        self.pid0 = pid0
        self.device = device
        self.x = wp.empty(n, dtype=T, device=device)
        self.y = wp.empty(n, dtype=T, device=device)
        self.step = wp.zeros(n, dtype=wp.int64, device=device)
        self.start = wp.zeros(n, dtype=wp.int64, device=device)  # step of the last (re)start
        self.tau = wp.empty(n, dtype=wp.float64, device=device)
        self.ev = event_buffer(capacity, device)
        # Events accumulate on the host until drained, in buffers reused between launches and
        # grown by doubling; on CUDA they are page-locked and filled by DMA straight from the
        # device buffer (fresh host arrays per launch cost mostly page faults:
        # docs/performance.md, version 6).
        self.cuda = device != "cpu"
        self.h_count = wp.zeros(1, dtype=wp.int32, device="cpu", pinned=self.cuda)
        self.acc_n = 0
        self.acc_pid = wp.empty(4096, dtype=wp.int32, device="cpu", pinned=self.cuda)
        self.acc_steps = wp.empty(4096, dtype=wp.int64, device="cpu", pinned=self.cuda)

    def grow_events(self, capacity: int) -> None:
        """A larger event buffer (same counter), for the next launch."""
        self.ev = event_buffer(capacity, self.device, count=self.ev.count)

    def read_events(self, wp) -> int:
        """Append the last launch's events (the first ``min(recorded, capacity)``) to the host
        buffers; returns ``recorded`` (more than ``capacity``: some particles are parked).
        Waits for the launch to finish."""
        ev = self.ev
        if self.cuda:
            wp.copy(self.h_count, ev.count)
            wp.synchronize_stream(ev.count.device.stream)
            recorded = int(self.h_count.numpy()[0])
        else:
            recorded = int(ev.count.numpy()[0])
        m = min(recorded, ev.capacity)
        if m == 0:
            return recorded
        need = self.acc_n + m
        if need > self.acc_pid.shape[0]:
            size = max(need, 2 * self.acc_pid.shape[0])
            for name, dtype in (("acc_pid", wp.int32), ("acc_steps", wp.int64)):
                new = wp.empty(size, dtype=dtype, device="cpu", pinned=self.cuda)
                new.numpy()[: self.acc_n] = getattr(self, name).numpy()[: self.acc_n]
                setattr(self, name, new)
        if self.cuda:
            wp.copy(self.acc_pid, ev.pid, dest_offset=self.acc_n, count=m)
            wp.copy(self.acc_steps, ev.steps, dest_offset=self.acc_n, count=m)
            wp.synchronize_stream(ev.count.device.stream)
        else:
            self.acc_pid.numpy()[self.acc_n:need] = ev.pid.numpy()[:m]
            self.acc_steps.numpy()[self.acc_n:need] = ev.steps.numpy()[:m]
        self.acc_n = need
        return recorded

    def take_events(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the accumulated events, in the order recorded; empties the buffers."""
        n, self.acc_n = self.acc_n, 0
        return self.acc_pid.numpy()[:n].copy(), self.acc_steps.numpy()[:n].copy()


class _AloneRun:
    """A chunk's tables for the batched kernel as a batch of one run (``escape.simulate.CUDA_ALONE_BATCHED``):
    every slot is the chunk's particle ``pid0 + slot`` of run 0, which has one segment."""

    def __init__(self, wp, ch: _Chunk, seed: int):
        self.wp = wp
        with wp.ScopedDevice(ch.device):
            self.slots = wp.array(np.arange(ch.n, dtype=np.int32), dtype=wp.int32)
            self.seg_of = wp.zeros(ch.n, dtype=wp.int32)
            self.seg_pid0 = wp.array(np.array([ch.pid0], np.int32), dtype=wp.int32)
            self.seg_point = wp.zeros(1, dtype=wp.int32)
            self.seeds = wp.array(np.array([seed], np.uint32), dtype=wp.uint32)
            self.n_steps = wp.zeros(1, dtype=wp.int64)
        self._n = 0
        self._ev = self._evs = None

    @staticmethod
    def params(wp, T, prm, kparams, device: str):
        """The batched kernel's array of one struct ``kparams`` (``params.kernel_params(prm)`` of
        float type ``T``, kept alive by the caller)."""
        struct = kernel_structs(prm.law, prm.scheme, prm.ptrs)[T]
        return wp.array([kparams], dtype=struct, device=device)

    def inputs(self, ch: _Chunk, n_steps: int, prms) -> list:
        """The batched kernel's inputs advancing the chunk ``ch`` by ``n_steps``: the steps as a
        device array of one (refilled when they change), the chunk's event buffer as an array of
        one (renewed when it grows)."""
        if n_steps != self._n:
            self.n_steps.fill_(int(n_steps))
            self._n = n_steps
        if ch.ev is not self._ev:
            self._evs = self.wp.array([ch.ev], dtype=EventBuffer, device=ch.ev.count.device)
            self._ev = ch.ev
        return [ch.x, ch.y, ch.step, ch.start, ch.tau, self.slots, self.seg_of, self.seg_pid0, self.seg_point,
                self.n_steps, self.seeds, prms, self._evs]
