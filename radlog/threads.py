"""Thread pools of the native libraries under radlog's own parallelism.

numpy's OpenBLAS starts one worker per core and, after each call, keeps them spinning for a while.  Where
radlog already runs its stages on several threads or processes (``radlog calibrate``'s pipelined chain and
camera process, ``radlog audit``'s workers), those spinning workers take CPU from the stages' own work: on
the 2-core benchmark machine, ``radlog calibrate`` on 60 s of parking-lot spent about 15 % more CPU with them.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

#: The environment variables that size the native pools of a process started after they are set.
POOL_ENV_VARS: tuple[str, ...] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of ``env`` (default: this process's) that starts child processes with one-thread native pools."""
    out = dict(os.environ if env is None else env)
    out.update(dict.fromkeys(POOL_ENV_VARS, "1"))
    return out


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Within the block, numpy's BLAS (already loaded in this process) runs on the calling thread only.

    Does nothing where ``threadpoolctl`` is not installed (the work is the same, only slower).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


__all__ = ["POOL_ENV_VARS", "single_threaded_blas", "single_threaded_env"]
