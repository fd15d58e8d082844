"""Shared fixtures: run device tests once on ``cpu`` and once on ``cuda:0`` (like Warp's tests).

A test that takes the ``device`` fixture is collected twice, ``[cpu]`` and ``[cuda:0]``; the
CUDA copy carries the ``cuda`` marker and is skipped when no CUDA device is available. Warp is
imported only when such a test runs, so theory-only test modules never load it.
"""

from __future__ import annotations

import functools

import pytest

DEVICES = ("cpu", "cuda:0")


@functools.cache
def cuda_available() -> bool:
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return bool(wp.is_cuda_available())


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
