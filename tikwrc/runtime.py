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
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import NoReturn

from tikwrc.base.errors import TikwrcError
from tikwrc.base.registry import BACKENDS

_log = logging.getLogger(__name__)
_state: dict[str, str] = {}
_exit_lock: list = []
#: the exit hooks registered (once per process)
_exit_hooks: list = []

ARCHES = BACKENDS.names
#: the backends whose kernels run in this process's memory, on its CPU threads
HOST_ARCHES = ("x64", "arm64")
#: the offline cache's size before Taichi cleans it (see :func:`init`)
OFFLINE_CACHE_BYTES = 1 << 30


class BackendError(TikwrcError, RuntimeError):
    """The requested Taichi backend is not available or cannot do f64."""


def _cheap_source_positions(ti) -> None:
    """Shorten three steps of Taichi 1.7's front end that spend start-up time on messages for
    errors that do not happen (the offline cache does not skip the front end):

    - it renders a caret-marked, text-wrapped source excerpt for every AST node of a kernel as
      it transforms it: keep the file, line and source line, without the wrapping (0.4 s of
      every process's first kernel call; :func:`short_source_positions`);
    - it looks a function's source up again at every inlined ``ti.func`` call: remember it
      (:func:`remembered_sources`);
    - it checks whether each decorated function is inside a class through
      ``inspect.getframeinfo``, which scans every loaded module: read the line through
      ``linecache`` (0.3 s of importing tikwrc's kernels; :func:`quick_class_check`).

    ``TIKWRC_TAICHI_PATCH=0`` leaves Taichi alone; should the short source position ever raise
    (another Taichi's context), Taichi's own method answers instead.
    """
    if os.environ.get("TIKWRC_TAICHI_PATCH", "1").strip().lower() in ("0", "false", "no", "off"):
        return
    try:
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:  # another Taichi layout: leave it alone
        return
    context = getattr(utils, "ASTTransformerContext", None)
    if context is not None:
        short_source_positions(context)
    try:
        from taichi.lang import kernel_impl
    except ImportError:
        return
    remembered_sources(kernel_impl)
    quick_class_check(kernel_impl)


def quick_class_check(module) -> None:
    """Give ``module`` (Taichi's kernel_impl) an ``_inside_class`` that reads the decorating
    frame's source line through ``linecache`` — Taichi's own gets the same line through
    ``inspect.getframeinfo``, which scans every loaded module for the file's (0.3 s to import
    tikwrc's kernels) — and matches it against Taichi's own patterns. Idempotent."""
    import linecache

    original = getattr(module, "_inside_class", None)
    patterns = getattr(module, "_KERNEL_CLASS_STACKFRAME_STMT_RES", None)
    if original is None or patterns is None or getattr(original, "_tikwrc_patched", False):
        return

    def inside_class(level_of_class_stackframe):
        try:
            # this function stands where Taichi's did: the same frame depth
            frame = sys._getframe(level_of_class_stackframe)
            line = linecache.getline(frame.f_code.co_filename, frame.f_lineno, frame.f_globals).strip()
        except (ValueError, AttributeError):
            line = ""
        # no line (a frozen importlib frame, say): Taichi's getframeinfo finds no source either
        # and answers False
        return bool(line) and any(pattern.match(line) for pattern in patterns)

    inside_class._tikwrc_patched = True  # type: ignore[attr-defined]
    inside_class.taichis_own = original  # type: ignore[attr-defined]
    module._inside_class = inside_class


def remembered_sources(module) -> None:
    """Give ``module`` (Taichi's kernel_impl) ``getsourcelines``/``getsourcefile`` that remember
    each function's answer. Taichi 1.7 inlines every ``ti.func`` call and looks its source up
    again at each call site (``inspect.getmodule`` scans every loaded module: 256 lookups, 0.3 s
    of the first launch of tikwrc's kernel); the source of a function does not change within a
    process. A lookup that raises is not remembered (Taichi's own error then). Idempotent."""
    for name in ("getsourcelines", "getsourcefile"):
        original = getattr(module, name, None)
        if original is None or getattr(original, "_tikwrc_remembered", False):
            continue
        module.__dict__[name] = _remembering(original)


def _remembering(lookup):
    answers: dict = {}

    def remembered(obj):
        try:
            return answers[obj]
        except KeyError:
            pass
        except TypeError:  # unhashable: look it up
            return lookup(obj)
        answer = lookup(obj)
        answers[obj] = answer
        return answer

    remembered._tikwrc_remembered = True
    return remembered


def short_source_positions(context: type) -> None:
    """Give ``context`` (Taichi's AST transformer context class) the short ``get_pos_info``,
    falling back to its own method where the short form raises. Idempotent."""
    if not hasattr(context, "get_pos_info") or getattr(context, "_tikwrc_patched", False):
        return
    original = context.get_pos_info

    def get_pos_info(self, node):
        try:
            line = node.lineno + self.lineno_offset
            return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n{self.src[node.lineno - 1]}\n'
        except Exception:  # noqa: BLE001 (any surprise: Taichi's own rendering)
            return original(self, node)

    context.get_pos_info = get_pos_info
    context._tikwrc_patched = True  # type: ignore[attr-defined]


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
#: a lock created this long after tikwrc marked its turn (seconds) is taken as tikwrc's
MARK_WINDOW_SECONDS = 10.0


def _taichi_lock_path(ti) -> Path | None:
    try:
        return Path(ti.lang.impl.default_cfg().offline_cache_file_path) / "ticache.lock"
    except AttributeError:
        return None


def _mark_turn(lock: Path | None) -> None:
    """Record, beside Taichi's lock, that this tikwrc process is about to let Taichi take it."""
    if lock is None:
        return
    with contextlib.suppress(OSError):
        lock.parent.mkdir(parents=True, exist_ok=True)
        lock.with_name(lock.name + ".tikwrc").write_text(f"{os.getpid()}\n")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clear_stale_cache_lock(ti) -> None:
    """Remove Taichi's cache lock file if a tikwrc process that was killed left it behind.

    Taichi's lock is a file's existence: a process killed while holding it leaves every later
    process with a cold cache and a warning, until ``ti cache clean``. tikwrc marks its turn
    (``ticache.lock.tikwrc``: its PID) just before Taichi takes the lock; a lock older than
    :data:`STALE_CACHE_LOCK_SECONDS`, created within :data:`MARK_WINDOW_SECONDS` of a mark whose
    process is gone, was tikwrc's and is removed. Any other lock — another program's — is left
    alone, with a warning.
    """
    lock = _taichi_lock_path(ti)
    if lock is None:
        return
    try:
        created = lock.stat().st_mtime
    except OSError:
        return
    if time.time() - created <= STALE_CACHE_LOCK_SECONDS:
        return
    mark = lock.with_name(lock.name + ".tikwrc")
    try:
        pid = int(mark.read_text().strip())
        marked = mark.stat().st_mtime
    except (OSError, ValueError):
        pid, marked = None, None
    if pid is not None and marked is not None and not _alive(pid) and 0.0 <= created - marked <= MARK_WINDOW_SECONDS:
        with contextlib.suppress(OSError):
            lock.unlink()
            _log.warning("removed a stale Taichi cache lock left by tikwrc process %d (%s)", pid, lock)
        return
    _log.warning("Taichi's cache lock %s is %.0f s old and was not left by tikwrc; if no Taichi program is "
                 "running, remove it (ti cache clean) to use the offline cache again", lock, time.time() - created)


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
    import taichi as ti

    _mark_turn(_taichi_lock_path(ti))


def init(arch: str = "cpu", cpu_threads: int | None = None) -> str:
    """Initialise Taichi once for ``arch`` (cpu | gpu | cuda | vulkan) with f64 defaults.

    Returns the backend actually in use. A later call with the same arch is a no-op; a call
    with a different arch raises, since re-initialising would invalidate every array.
    """
    BACKENDS.lookup(arch, BackendError)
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
    # the cache may hold 1 GiB (Taichi's default 100 MB): tikwrc compiles a variant of its kernel per
    # scheme, model and track half-bandwidth, and past the cap Taichi evicts and cleans files as a
    # process ends, which a process running beside it may have mapped (`ti cache clean` empties it)
    options = dict(default_fp=ti.f64, default_ip=ti.i32, offline_cache=True, enable_fallback=False,
                   offline_cache_max_size_of_files=OFFLINE_CACHE_BYTES)
    if cpu_threads is not None:
        options["cpu_max_num_threads"] = int(cpu_threads)
    banner = io.StringIO()
    failures = []
    # registered before the first try: a ti.init that fails part-way may leave a program that
    # writes the cache's metadata as the process ends, which must take its turn too
    if _lock_until_exit not in _exit_hooks:
        atexit.register(_lock_until_exit)
        _exit_hooks.append(_lock_until_exit)
    for backend in candidates:
        try:
            with contextlib.redirect_stdout(banner), _cache_lock():
                _clear_stale_cache_lock(ti)
                _mark_turn(_taichi_lock_path(ti))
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
    return actual


def exit_now(code: object = 0) -> NoReturn:
    """End the process with ``code`` (a ``SystemExit``'s: None, a status, or a message for stderr
    and status 1) as Python's exit would, less its teardown of every module: 0.2 s after a run,
    most of it Taichi's. The atexit handlers run (tikwrc's cache lock among them), then Taichi's
    program is finalised, which writes its offline cache, and the standard streams are flushed.

    A process with a thread besides the main one exits the usual way: Python joins its threads.
    """
    if not isinstance(code, int) and code is not None:
        print(code, file=sys.stderr)
        code = 1
    status = code or 0
    if threading.active_count() > 1:
        sys.exit(status)
    atexit._run_exitfuncs()
    if _state:
        import taichi as ti

        try:
            ti.reset()
        except Exception:  # noqa: BLE001 (a finalisation that fails: Python's own exit, which tries again)
            sys.exit(status)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed pipe (tikwrc ... | head)
            stream.flush()
    os._exit(status)


class RuntimeNotInitialised(TikwrcError, RuntimeError):
    """A library function that needs Taichi was called before :func:`init`."""


def require(arch: str | None = None) -> str:
    """The backend in use, for library code that needs Taichi: the entry point (the CLI, the
    :mod:`tikwrc.api` functions, a worker process's task, the user's script) initialises it;
    a library function does not. ``arch`` given: it must be the one initialised."""
    if not _state:
        raise RuntimeNotInitialised("Taichi is not initialised: call tikwrc.runtime.init(\"cpu\") (or \"cuda\", "
                                    "\"vulkan\", \"gpu\") once before running (the command line and tikwrc.api do)")
    if arch is not None and arch != _state["requested"]:
        raise BackendError(f"Taichi already runs on {_state['arch']} (initialised for {_state['requested']!r}); "
                           f"{arch!r} asked; one backend per process")
    return _state["arch"]


def requested_arch() -> str | None:
    """The ``arch`` :func:`init` was called with (cpu, gpu, cuda, vulkan), or None before it."""
    return _state.get("requested")


def current_arch() -> str | None:
    """The backend in use, or None before :func:`init`."""
    return _state.get("arch")


def host_threads() -> int:
    """The CPU threads this process's work may use: Taichi's on the CPU backend (a worker's
    share of the cores), the machine's cores otherwise."""
    if _state.get("arch") in HOST_ARCHES:
        import taichi as ti

        return max(1, int(ti.lang.impl.current_cfg().cpu_max_num_threads))
    return max(1, os.cpu_count() or 1)
