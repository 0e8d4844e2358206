"""The plots of a command drawn by a process of its own, started as the command starts:
matplotlib's import (0.4 s) then runs on the other core while Taichi starts and loads its
kernel, instead of after the run.

- The worker takes one job at a time: plotting functions by their names (``module:function``,
  so that naming them imports nothing here) and their arguments, pickled. It draws the figures
  side by side, each beyond the first in a process forked from it (0.13 s a figure), while the
  command writes its other files.
- It ignores Ctrl-C (the command writes what it finished, plots included) and ends with its
  parent however that ends.
- It is started only where Taichi is not yet running: the command line's ``run``, before its
  ``ti.init``.
- Where it cannot help — a history too large to send (spooled to disk, or over
  :data:`MAX_SENT_BYTES`), arguments that do not pickle, a worker that has died — the drawing is
  done in the command's own process, with the same files and errors.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

#: the most bytes of arrays a drawing's arguments may hold to be sent to the worker: a longer
#: history is drawn where it is (matplotlib's import is then a small part of the run)
MAX_SENT_BYTES = 64 << 20
#: how long the worker may take to end once told to (seconds), before it is terminated
CLOSE_SECONDS = 5.0
#: whether the worker is forked, and forks its figures: on Linux. macOS's system libraries
#: (Accelerate's BLAS, the Objective-C runtime) are not safe in a forked child, and Windows has
#: no fork: there the worker is spawned (it imports numpy and tikwrc again, so it is ready later)
#: and draws its figures one by one
FORKS = sys.platform.startswith("linux")


def _array_bytes(value: Any, depth: int = 0) -> int:
    """The bytes of the numpy arrays in ``value`` (dataclasses, dicts, lists and tuples walked);
    a memory-mapped array counts as too large: it is a spooled history."""
    if isinstance(value, np.memmap):
        return MAX_SENT_BYTES + 1
    if isinstance(value, np.ndarray):
        return value.nbytes
    if depth > 3:
        return 0
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return sum(_array_bytes(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value))
    if isinstance(value, dict):
        return sum(_array_bytes(v, depth + 1) for v in value.values())
    if isinstance(value, (list, tuple)):
        return sum(_array_bytes(v, depth + 1) for v in value)
    return 0


def _draw_one(name: str, args: tuple) -> list[Path]:
    """The plotting function ``name`` (``module:function``) called with ``args``; the files it
    wrote (one returned as a list)."""
    module, _, function = name.partition(":")
    written = getattr(importlib.import_module(module), function)(*args)
    return [written] if isinstance(written, Path) else list(written)


def _outcome(names: list[str], args: tuple, drawing: Any) -> tuple[str, Any]:
    """``("done", files)`` of ``drawing(names, args)``, or ``("failed", error)``: what a worker
    sends back, for the receiver to raise."""
    try:
        return "done", drawing(names, args)
    except Exception as err:  # noqa: BLE001 (sent back, raised there)
        return "failed", err


def draw_here(names: list[str], *args: Any) -> list[Path]:
    """The plotting functions ``names`` called with ``args`` in this process, one by one; the
    files they wrote."""
    return [path for name in names for path in _draw_one(name, args)]


def _draw_side_by_side(names: list[str], args: tuple) -> list[Path]:
    """``names`` drawn at once, each beyond the first by a forked process (one by one where
    :data:`FORKS` is false); the files in the order of ``names``. The first error raised, raised."""
    if len(names) < 2 or not FORKS:
        return draw_here(names, *args)
    children = []
    for name in names[1:]:
        ours, theirs = multiprocessing.Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child: draw, send the outcome, end without the parent's exit handlers
            exit_status = 1  # (an outcome that does not pickle: the parent draws it again)
            try:
                ours.close()
                theirs.send(_outcome([name], args, _draw_side_by_side))  # one: drawn here
                exit_status = 0
            finally:
                os._exit(exit_status)
        theirs.close()
        children.append((pid, ours, name))
    written: list[list[Path]] = [[] for _ in names]
    failure: BaseException | None = None
    try:
        written[0] = _draw_one(names[0], args)
    except Exception as err:  # noqa: BLE001 (raised once the children are collected)
        failure = err
    for k, (pid, connection, name) in enumerate(children, start=1):
        try:
            status, value = connection.recv()
        except (EOFError, OSError):  # the child died: draw it here
            status, value = "done", None
        connection.close()
        os.waitpid(pid, 0)
        if status == "failed":
            failure = failure or value
        elif value is None:
            try:
                written[k] = _draw_one(name, args)
            except Exception as err:  # noqa: BLE001
                failure = failure or err
        else:
            written[k] = value
    if failure is not None:
        raise failure
    return [path for paths in written for path in paths]


def _serve(connection: multiprocessing.connection.Connection) -> None:
    """The worker: import the plotting module, then draw what arrives until told to stop or the
    parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the command's handler raises KeyboardInterrupt
    import tikwrc.output.plotting  # noqa: F401 (the import is the point: matplotlib, ready)

    parent = multiprocessing.parent_process()
    watched = [connection] + ([parent.sentinel] if parent is not None else [])
    while True:
        ready = multiprocessing.connection.wait(watched)
        if connection not in ready:
            return  # the parent ended
        try:
            job = connection.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        names, args = job
        try:
            connection.send(_outcome(names, args, _draw_side_by_side))
        except Exception:  # noqa: BLE001 (the parent gone, or an error that does not pickle: it draws again)
            return


class PlotWorker:
    """A process that has imported matplotlib and draws on request (see the module's text)."""

    def __init__(self) -> None:
        context: Any = multiprocessing.get_context("fork" if FORKS else "spawn")
        self._connection, theirs = context.Pipe()
        self._process: Any = context.Process(target=_serve, args=(theirs,), daemon=True, name="tikwrc-plots")
        self._process.start()
        theirs.close()

    def submit(self, names: list[str], *args: Any) -> Callable[[], list[Path]]:
        """Start drawing the plotting functions ``names`` (``module:function``) with ``args`` in
        the worker, and return what waits for their files (which draws them in this process,
        then, where the worker cannot): the command writes its other files meanwhile."""
        here = functools.partial(draw_here, names, *args)
        if self._process is None or _array_bytes(args) > MAX_SENT_BYTES:
            return here
        try:
            job = pickle.dumps((names, args), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 (something in the arguments that does not pickle: drawn here)
            return here
        try:
            self._connection.send_bytes(job)
        except OSError:  # the worker died: drawn here
            self.close()
            return here

        def files() -> list[Path]:
            try:
                status, value = self._connection.recv()
            except (EOFError, OSError):  # the worker died: draw here
                self.close()
                return here()
            if status == "failed":
                raise value
            return value

        return files

    def close(self) -> None:
        """Tell the worker to end and wait for it (terminated after :data:`CLOSE_SECONDS`)."""
        if self._process is None:
            return
        with contextlib.suppress(OSError, ValueError):
            self._connection.send(None)
        self._process.join(CLOSE_SECONDS)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._connection.close()
        self._process = None


def submit(worker: PlotWorker | None, names: list[str], *args: Any) -> Callable[[], list[Path]]:
    """:meth:`PlotWorker.submit` to ``worker``; without one, what draws them here when called."""
    return functools.partial(draw_here, names, *args) if worker is None else worker.submit(names, *args)


@contextlib.contextmanager
def plot_worker(enabled: bool = True) -> Iterator[PlotWorker | None]:
    """A :class:`PlotWorker` for the block, closed after it; None where ``enabled`` is false or
    Taichi already runs in this process (its start-up, which the worker overlaps, is over, and a
    process running Taichi's threads is not forked)."""
    from tikwrc import runtime

    if not enabled or runtime.current_arch() is not None:
        yield None
        return
    worker = PlotWorker()
    try:
        yield worker
    finally:
        worker.close()
