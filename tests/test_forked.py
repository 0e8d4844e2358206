"""tikwrc.base.forked: a call run in a forked child, its value read back; where the child
raised or died, or nothing is forked, the call runs in this process."""

import os
import sys
import threading

import numpy as np
import pytest

from tikwrc.base.forked import ENVIRONMENT, Forked, fork_available

LINUX = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="calls are forked on Linux only")
PARENT = os.getpid()


@pytest.fixture
def one_thread(monkeypatch):
    """As in a process of one Python thread (a test before may have left an idle one: Dask's
    offload thread, after which tikwrc forks nothing)."""
    import tikwrc.base.forked

    monkeypatch.setattr(tikwrc.base.forked.threading, "active_count", lambda: 1)


def _pid_and_array(n):
    return os.getpid(), np.arange(n, dtype=float) ** 0.5


@LINUX
def test_the_call_runs_in_a_child_and_its_value_comes_back_whole(one_thread):
    call = Forked(_pid_and_array, 300_000)  # 2.4 MB: more than a pipe holds at once
    assert call.forked
    pid, values = call.result()
    assert pid != PARENT
    assert np.array_equal(values, np.arange(300_000, dtype=float) ** 0.5)


def _fail_in_the_child():
    if os.getpid() != PARENT:
        raise RuntimeError("only in the child")
    return "here"


def _die_in_the_child():
    if os.getpid() != PARENT:
        os._exit(3)
    return "here"


@LINUX
@pytest.mark.parametrize("function", [_fail_in_the_child, _die_in_the_child])
def test_a_child_that_raised_or_died_has_its_call_run_here(one_thread, function):
    call = Forked(function)
    assert call.forked and call.result() == "here"


def _always_fails():
    raise ValueError("a bad input")


def test_an_error_is_raised_here_with_its_own_traceback():
    with pytest.raises(ValueError, match="a bad input"):
        Forked(_always_fails).result()


def test_nothing_is_forked_where_switched_off_or_where_another_thread_runs(monkeypatch):
    monkeypatch.setenv(ENVIRONMENT, "0")
    assert not fork_available()
    call = Forked(_pid_and_array, 3)
    assert not call.forked and call.result()[0] == PARENT
    monkeypatch.delenv(ENVIRONMENT)
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert not fork_available()
    finally:
        release.set()
        other.join()


def _sleep():
    import time

    time.sleep(60)


@LINUX
def test_a_cancelled_child_is_stopped_and_reaped(one_thread):
    call = Forked(_sleep)
    pid = call._pid
    assert call.forked and pid is not None
    call.cancel()
    with pytest.raises(ChildProcessError):  # reaped: no longer this process's child
        os.waitpid(pid, os.WNOHANG)
