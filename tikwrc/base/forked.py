"""A call run in a forked child process while this one goes on: a study's serial work (a
batch's summaries) on the core that this process leaves idle while it builds and starts the
next batch.

The child is a fork of this process, so the call's arguments need no pickling (only its result
comes back, pickled, through a pipe). It runs numpy and scipy, never Taichi (whose threads a
fork does not copy; a fork is taken between kernel launches, and only where this process runs
one Python thread). Only on Linux: macOS's Accelerate and Objective-C runtime are not safe in
a forked child, and Windows has no fork; there, and where ``TIKWRC_FORK=0`` or the fork fails,
the call runs in this process when its result is asked for. The child ignores Ctrl-C (the
parent decides what an interrupt keeps) and ends at once with its result sent; if it raised or
died, the call runs again here, so that an error is this process's own, with its traceback.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: ``TIKWRC_FORK=0`` runs every forked call in this process
ENVIRONMENT = "TIKWRC_FORK"


def fork_available() -> bool:
    """Whether calls are forked here: Linux with ``os.fork``, not switched off, and this
    process's one Python thread (another could hold a lock, the logging module's or a
    library's, that the child would wait on for ever)."""
    return (sys.platform.startswith("linux") and hasattr(os, "fork") and os.environ.get(ENVIRONMENT, "1") != "0"
            and threading.active_count() == 1)


class Forked(Generic[T]):
    """``function(*args)`` started in a forked child now; :meth:`result` waits for its value.
    Call :meth:`result` or :meth:`cancel` once: a child whose result is never read waits on its
    pipe until this process ends."""

    def __init__(self, function: Callable[..., T], *args: Any) -> None:
        self._function = function
        self._args = args
        self._pid: int | None = None
        self._read: int | None = None
        if not fork_available():
            return
        try:
            read, write = os.pipe()
        except OSError:
            return
        try:
            pid = os.fork()
        except OSError:
            os.close(read)
            os.close(write)
            return
        if pid == 0:
            _child(read, write, function, args)
        os.close(write)
        self._pid, self._read = pid, read

    @property
    def forked(self) -> bool:
        """Whether a child runs the call (False: it runs here, in :meth:`result`)."""
        return self._pid is not None

    def result(self) -> T:
        """The call's value: the child's, or computed here where there is none, or where it
        raised or died."""
        if self._pid is None or self._read is None:
            return self._function(*self._args)
        chunks = []
        try:
            with os.fdopen(self._read, "rb") as pipe:
                self._read = None
                while chunk := pipe.read(1 << 20):
                    chunks.append(chunk)
        finally:
            self._reap()
        try:
            status, value = pickle.loads(b"".join(chunks))
        except Exception:  # the child died before it sent its result
            status, value = "failed", None
        if status == "ok":
            return value
        return self._function(*self._args)

    def cancel(self) -> None:
        """Stop the child, if it still runs, and forget its result."""
        if self._read is not None:
            os.close(self._read)
            self._read = None
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self._reap()

    def _reap(self) -> None:
        if self._pid is not None:
            try:
                os.waitpid(self._pid, 0)
            except ChildProcessError:
                pass
            self._pid = None


def _child(read: int, write: int, function: Callable[..., Any], args: tuple) -> None:
    """The forked child: run the call, send ``("ok", value)`` or ``("failed", None)``, exit
    without running this process's exit handlers or flushing its inherited buffers."""
    code = 0
    try:
        gc.disable()  # a collection could finalise the parent's objects (Taichi's) in a copy without its threads
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        os.close(read)
        try:
            payload = pickle.dumps(("ok", function(*args)), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException:
            payload = pickle.dumps(("failed", None))
        with os.fdopen(write, "wb") as pipe:
            pipe.write(payload)
    except BaseException:  # the parent is gone (a broken pipe): nothing to send to
        code = 1
    finally:
        os._exit(code)


__all__ = ["ENVIRONMENT", "Forked", "fork_available"]
