"""The one ``ti.init`` of a process: backend choice, f64, offline cache. Idempotent.

A second ``ti.init`` destroys every Taichi array and compiled kernel (reading a stale one
segfaults), so nothing else in the package calls it.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import logging
import os
import tempfile
import time
from pathlib import Path

from .errors import TikwrcError

_log = logging.getLogger(__name__)
_state: dict[str, str] = {}
_exit_lock: list = []

ARCHES = ("cpu", "gpu", "cuda", "vulkan")


class BackendError(TikwrcError, RuntimeError):
    """The requested Taichi backend is not available or cannot do f64."""


def _cheap_source_positions(ti) -> None:
    """Taichi 1.7's front end renders a caret-marked, text-wrapped source excerpt for every AST
    node of a kernel as it transforms it — eagerly, for error messages it will not show unless
    compilation fails. Keep the file, line and source line, without the wrapping: it saves
    0.4 s of every process's first kernel call (the offline cache does not skip the front end).
    """
    try:
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:  # another Taichi layout: leave it alone
        return
    context = getattr(utils, "ASTTransformerContext", None)
    if context is None or not hasattr(context, "get_pos_info"):
        return

    def get_pos_info(self, node):
        line = node.lineno + self.lineno_offset
        return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n{self.src[node.lineno - 1]}\n'

    context.get_pos_info = get_pos_info


def _cache_lock_path() -> Path:
    return Path(tempfile.gettempdir()) / f"tikwrc-taichi-cache-{os.getuid() if hasattr(os, 'getuid') else 0}.lock"


@contextlib.contextmanager
def _cache_lock():
    """Hold an exclusive lock shared by every tikwrc process of this user.

    Taichi's offline cache takes a lock file of its own when it reads its metadata (at
    ``ti.init``) and when it writes it (as the process ends), and gives up after a few tries:
    processes of a pool starting or ending together then see a cold cache (10–20 s of
    compiling) and print warnings. tikwrc's processes take turns instead.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, Taichi's own retries only
        yield
        return
    with open(_cache_lock_path(), "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


#: Taichi holds its cache lock for a moment; one older than this was left by a killed process
STALE_CACHE_LOCK_SECONDS = 30.0


def _clear_stale_cache_lock(ti) -> None:
    """Remove Taichi's cache lock file if a killed process left it behind.

    Taichi's lock is a file's existence: a process killed while holding it leaves every later
    process with a cold cache and a warning, until ``ti cache clean``. Called under
    :func:`_cache_lock`, so no tikwrc process holds Taichi's lock meanwhile; an old lock file
    is therefore stale.
    """
    try:
        lock = Path(ti.lang.impl.default_cfg().offline_cache_file_path) / "ticache.lock"
        age = time.time() - lock.stat().st_mtime
    except (AttributeError, OSError):
        return
    if age > STALE_CACHE_LOCK_SECONDS:
        with contextlib.suppress(OSError):
            lock.unlink()
            _log.warning("removed a stale Taichi cache lock (%s, %.0f s old)", lock, age)


def _lock_until_exit() -> None:
    """At exit, take the cache lock and keep it: Taichi writes its cache metadata after the
    atexit handlers, and the lock goes with the process."""
    try:
        import fcntl
    except ImportError:
        return
    handle = open(_cache_lock_path(), "a")
    fcntl.flock(handle, fcntl.LOCK_EX)
    _exit_lock.append(handle)  # kept open (and locked) until the process is gone


def init(arch: str = "cpu", cpu_threads: int | None = None) -> str:
    """Initialise Taichi once for ``arch`` (cpu | gpu | cuda | vulkan) with f64 defaults.

    Returns the backend actually in use. A later call with the same arch is a no-op; a call
    with a different arch raises, since re-initialising would invalidate every array.
    """
    if arch not in ARCHES:
        raise BackendError(f"unknown arch {arch!r}; choose one of {', '.join(ARCHES)}")
    if _state:
        if arch != _state["requested"]:
            raise BackendError(f"Taichi already runs on {_state['arch']}; one backend per process")
        return _state["arch"]
    # Taichi prints a banner at import and the arch at init; tikwrc's stdout is for its own report
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    import taichi as ti

    _cheap_source_positions(ti)
    # "gpu" tries CUDA, then Vulkan, each without Taichi's silent CPU fallback; Taichi's own
    # ti.gpu would go on to probe OpenGL, which segfaults on a headless machine
    candidates = {"cpu": [ti.cpu], "gpu": [ti.cuda, ti.vulkan], "cuda": [ti.cuda], "vulkan": [ti.vulkan]}[arch]
    options = dict(default_fp=ti.f64, default_ip=ti.i32, offline_cache=True, enable_fallback=False)
    if cpu_threads is not None:
        options["cpu_max_num_threads"] = int(cpu_threads)
    banner = io.StringIO()
    failures = []
    for backend in candidates:
        try:
            with contextlib.redirect_stdout(banner), _cache_lock():
                _clear_stale_cache_lock(ti)
                ti.init(arch=backend, **options)
            break
        except RuntimeError as err:
            failures.append(f"{backend}: {err}")
    else:
        raise BackendError(f"arch={arch!r}: no usable GPU backend on this machine ({'; '.join(failures)})")
    _log.info("%s", banner.getvalue().strip())
    actual = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    if actual == "vulkan":
        # Vulkan's f64 support depends on the device; Taichi would silently demote to f32 elsewhere
        _log.warning("Vulkan backend: f64 arithmetic requires device support (shaderFloat64)")
    _state.update(requested=arch, arch=actual)
    atexit.register(_lock_until_exit)
    return actual


def requested_arch() -> str | None:
    """The ``arch`` :func:`init` was called with (cpu, gpu, cuda, vulkan), or None before it."""
    return _state.get("requested")


def current_arch() -> str | None:
    """The backend in use, or None before :func:`init`."""
    return _state.get("arch")
