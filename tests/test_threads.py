"""radlog.threads: one-thread native pools for radlog's own parallel layouts."""

from __future__ import annotations

import numpy as np
import pytest

from radlog.threads import POOL_ENV_VARS, single_threaded_blas, single_threaded_env


def test_child_environment_has_one_thread_pools_and_keeps_the_rest() -> None:
    env = single_threaded_env({"PATH": "/bin", "OMP_NUM_THREADS": "8"})
    assert env["PATH"] == "/bin"
    assert all(env[var] == "1" for var in POOL_ENV_VARS)
    assert "OPENBLAS_NUM_THREADS" in POOL_ENV_VARS


def test_blas_runs_on_one_thread_inside_the_block_and_as_before_after_it() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    np.ones((4, 4)) @ np.ones((4, 4))  # numpy's BLAS is loaded

    def blas_threads() -> list[int]:
        return [int(p["num_threads"]) for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]

    before = blas_threads()
    if not before:
        pytest.skip("numpy without a BLAS that threadpoolctl can see")
    with single_threaded_blas():
        assert blas_threads() == [1] * len(before)
        assert float((np.ones((64, 64)) @ np.ones((64, 64)))[0, 0]) == 64.0
    assert blas_threads() == before
