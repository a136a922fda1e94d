"""Numba threading: the layer is chosen explicitly (OpenMP when available, else numba's own
workqueue), and the thread count can be set per simulation. Results do not depend on either.

fragdem's own array code avoids BLAS (``@`` and ``np.dot`` on float arrays) in the time loop,
using ``np.einsum`` or integer arithmetic instead: after a large enough BLAS call, OpenBLAS's
worker threads keep spinning for a while, on the same cores as numba's threads, and a run
with two threads then went at half speed for the steps after every such call (measured: a
float dot product at each neighbour build slowed the settled 20k bed from 1.05 to 2.1 ms per
step). User code that calls BLAS between steps can do the same; OPENBLAS_NUM_THREADS=1 avoids
it."""
from __future__ import annotations

import os

import numba

from . import validation


def _select_layer() -> str:
    requested = os.environ.get("FRAGDEM_THREADING_LAYER")
    if requested:
        return requested
    try:
        from numba.np.ufunc import omppool  # noqa: F401
        return "omp"
    except ImportError:
        return "workqueue"


numba.config.THREADING_LAYER = _select_layer()


def configure_threads(threads: int | None) -> int:
    """Set the number of numba threads (None: keep the current setting)."""
    if threads is not None:
        threads = validation.integer_at_least("threads", threads, 1)
        threads = min(threads, numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(threads)
    return numba.get_num_threads()
