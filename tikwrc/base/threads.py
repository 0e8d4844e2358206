"""BLAS thread pinning: results that do not depend on the machine's thread settings.

OpenBLAS splits a matrix product or a factorisation between its threads, and the order of the
partial sums changes with their number: the same model built with 1 or 2 BLAS threads differs
by ~1e-8 (a Dask worker runs with one, a local process with all). Every numerically
significant numpy/scipy call of tikwrc — the model's eigen-solves, statics and references, a
run's post-processing — runs under :func:`one_blas_thread`, so a result is the same to the bit
on one machine with one set of library versions, whatever the thread settings.

:func:`side_by_side` runs independent pieces of such work on Python threads: numpy's array
operations and BLAS release Python's lock, so a batch's large array work (its samples' rail
profiles) uses the cores the kernel uses next, and each piece gives the same bits on any thread.
"""

from __future__ import annotations

import contextlib
import functools
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

F = TypeVar("F", bound=Callable)
T = TypeVar("T")
R = TypeVar("R")
_depth = [0]
_depth_lock = threading.Lock()  # the blocks of several threads nest in one count


def _enter_nested() -> bool:
    """Count a block in if one is open already (then it costs nothing)."""
    with _depth_lock:
        if _depth[0]:
            _depth[0] += 1
            return True
        return False


def _leave() -> None:
    with _depth_lock:
        _depth[0] -= 1


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS to one thread for the ``with`` block (nested blocks cost nothing). A block
    opened on another thread while one is open nests in it: the open one must outlast it, as
    :func:`side_by_side`'s caller's does."""
    if _enter_nested():
        try:
            yield
        finally:
            _leave()
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        with _depth_lock:
            _depth[0] += 1
        try:
            yield
        finally:
            _leave()


def pinned(function: F) -> F:
    """Decorate ``function`` to run under :func:`one_blas_thread`."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def side_by_side(function: Callable[[T], R], items: Sequence[T], threads: int) -> list[R]:
    """``[function(item) for item in items]``, computed on up to ``threads`` Python threads under
    one BLAS thread each (the same results to the bit as one after another). Worth it where
    ``function`` is mostly large array operations, which release Python's lock."""
    items = list(items)
    with one_blas_thread():
        if threads <= 1 or len(items) <= 1:
            return [function(item) for item in items]
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=min(threads, len(items))) as pool:
            return list(pool.map(function, items))
