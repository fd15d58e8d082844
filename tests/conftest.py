"""Shared fixtures: run device tests once on ``cpu`` and once on ``cuda:0`` (like Warp's tests).

A test that takes the ``device`` fixture is collected twice, ``[cpu]`` and ``[cuda:0]``; the
CUDA copy carries the ``cuda`` marker and is skipped when no CUDA device is available. Warp is
imported only when such a test runs, so theory-only test modules never load it.

Subprocesses (the CLI tests), spawned workers and Dask workers inherit the environment, so they
use the test process's Warp kernel cache (Warp's default, or ``WARP_CACHE_PATH`` where it is
set): the kernels that ``.ci/run`` warms or a first test compiles are not compiled again.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile

import pytest

DEVICES = ("cpu", "cuda:0")


@functools.cache
def cuda_available() -> bool:
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return bool(wp.is_cuda_available())


_CACHE = tempfile.mkdtemp(prefix="escape-test-cache-")


def pytest_configure(config):
    # The theory cache (escape._cache) of the tests is their own: the user's is neither read nor
    # filled, and a session starts empty. Subprocesses inherit it through the environment.
    os.environ.setdefault("ESCAPE_CACHE_DIR", _CACHE)


def pytest_unconfigure(config):
    shutil.rmtree(_CACHE, ignore_errors=True)


def pytest_generate_tests(metafunc):
    if "device" in metafunc.fixturenames:
        metafunc.parametrize(
            "device",
            [pytest.param("cpu", id="cpu"), pytest.param("cuda:0", id="cuda:0", marks=pytest.mark.cuda)],
            indirect=True,
        )


@pytest.fixture
def device(request) -> str:
    name = request.param
    if name.startswith("cuda") and not cuda_available():
        pytest.skip("no CUDA device")
    return name
