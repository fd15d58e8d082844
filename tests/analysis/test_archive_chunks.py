"""The archive's chunks filtered in Python (escape.archive._chunks) are the chunks HDF5's own
shuffle + deflate pipeline writes: byte for byte, and read back through that pipeline."""

from __future__ import annotations

import zlib

import h5py
import numpy as np
import pytest

from escape.archive import _chunks
from escape.archive._layout import CHUNK, GZIP_LEVEL


def _dataset(f, name, n, dtype):
    return f.create_dataset(name, shape=(n,), dtype=dtype, maxshape=(None,), chunks=(CHUNK,),
                            compression="gzip", compression_opts=GZIP_LEVEL, shuffle=True)


def _same_as_hdf5(f, ours, arr):
    ref = _dataset(f, ours.name + "_hdf5", arr.size, arr.dtype)
    ref[...] = arr  # HDF5's own filters
    f.flush()
    assert (ours.compression, ours.compression_opts, ours.shuffle) == ("gzip", GZIP_LEVEL, True)
    np.testing.assert_array_equal(ours[()], arr)  # decoded by HDF5's pipeline
    nchunks = -(-arr.size // CHUNK)
    assert ours.id.get_num_chunks() == ref.id.get_num_chunks() == nchunks
    for k in range(nchunks):
        mask, blob = ours.id.read_direct_chunk((k * CHUNK,))
        mask_ref, blob_ref = ref.id.read_direct_chunk((k * CHUNK,))
        assert mask == mask_ref == 0
        assert blob == blob_ref, f"{ours.name}: chunk {k} differs from HDF5's"


@pytest.mark.parametrize("n", [0, 1, 1000, CHUNK, 3 * CHUNK + 12345])
def test_direct_chunks_equal_the_hdf5_pipeline(tmp_path, n):
    rng = np.random.default_rng(n)
    # escape times as a run's: exponential, multiples of dt = 0.05 (float64), and the event index
    times = np.round(rng.exponential(650.0, n) / 0.05) * 0.05
    with h5py.File(tmp_path / "a.h5", "w") as f:
        ds = _dataset(f, "t", n, np.float64)
        _chunks.write_parallel(ds, times, CHUNK, GZIP_LEVEL)
        _same_as_hdf5(f, ds, times)
        ds = _dataset(f, "t_values", n, np.float64)
        _chunks.write_values(ds, times, CHUNK, GZIP_LEVEL)  # whichever path this host takes
        _same_as_hdf5(f, ds, times)
        for rep in range(2):  # the second time from the kept chunks
            ev = _dataset(f, f"e{rep}", n, np.int64)
            _chunks.write_index(ev, n, CHUNK, GZIP_LEVEL)
            _same_as_hdf5(f, ev, np.arange(n, dtype=np.int64))


def test_index_chunks_are_filtered_once():
    _chunks.index_chunk.cache_clear()
    for _ in range(3):
        _chunks.index_chunk(2, CHUNK, GZIP_LEVEL)
    info = _chunks.index_chunk.cache_info()
    assert (info.misses, info.hits) == (1, 2)
    raw = np.frombuffer(zlib.decompress(_chunks.index_chunk(2, CHUNK, GZIP_LEVEL)), np.uint8)
    back = raw.reshape(8, CHUNK).T.copy().view(np.int64).ravel()
    np.testing.assert_array_equal(back, np.arange(2 * CHUNK, 3 * CHUNK))


def test_a_chunk_is_shuffled_then_deflated():
    """The shuffle is HDF5's byte planes: byte 0 of every element, then byte 1, ... (H5Zshuffle.c)."""
    vals = np.array([0x0102030405060708, 0x1112131415161718], dtype="<i8")
    raw = zlib.decompress(_chunks.filtered_chunk(vals, 4, 1))
    assert len(raw) == 4 * 8
    planes = np.frombuffer(raw, np.uint8).reshape(8, 4)
    assert list(planes[0]) == [0x08, 0x18, 0, 0] and list(planes[7]) == [0x01, 0x11, 0, 0]


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_a_forked_child_filters_on_a_pool_of_its_own(tmp_path):
    """A child forked after the pool started (the user's own multiprocessing with fork) would wait
    forever on the parent's pool threads, which it does not have; it gets a new pool."""
    import multiprocessing as mp

    n = 2 * CHUNK + 7
    with h5py.File(tmp_path / "p.h5", "w") as f:  # the parent's pool, started
        _chunks.write_parallel(_dataset(f, "t", n, np.float64), np.arange(n, dtype=np.float64), CHUNK, 1)
    ctx = mp.get_context("fork")
    proc = ctx.Process(target=_child_writes, args=(str(tmp_path / "c.h5"), n))
    proc.start()
    proc.join(60)
    alive = proc.is_alive()
    if alive:
        proc.kill()
    assert not alive and proc.exitcode == 0
    with h5py.File(tmp_path / "c.h5", "r") as f:
        np.testing.assert_array_equal(f["t"][()], np.arange(n, dtype=np.float64))


def _child_writes(path, n):
    with h5py.File(path, "w") as f:
        _chunks.write_parallel(_dataset(f, "t", n, np.float64), np.arange(n, dtype=np.float64), CHUNK, 1)
