"""The command line's start-up shortcuts: plots drawn by a worker process started before Taichi
(:mod:`tikwrc.output.plot_worker`) and the exit without Python's module teardown
(:func:`tikwrc.runtime.exit_now`). Each runs in a fresh process: the worker is forked, and this
test process runs Taichi's threads."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python(folder: Path, code: str, *args: str, env: dict | None = None,
            timeout: float = 300) -> subprocess.CompletedProcess:
    """``code`` run as a script of its own (Taichi reads a kernel's source from its file)."""
    script = folder / "script.py"
    script.write_text(textwrap.dedent(code))
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=timeout,
                          env=env, cwd=ROOT)


WORKER_CHECKS = """
    import json, sys
    from pathlib import Path
    import numpy as np
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario
    from tikwrc.output import plot_worker
    from tikwrc.output.results import history_figures
    from tikwrc.output.runner import run

    if __name__ == "__main__":  # (a spawned worker imports this script again)
        out = Path(sys.argv[1])
        # the direct solver: no Taichi in this process, as in the command before its ti.init
        result = run(build(load_scenario("scenarios/defects_two_mass.toml", ["solver.dt=0.002"])), solver="direct")
        names = history_figures(result)
        report = {"names": [n.split(":")[1] for n in names], "matplotlib_here": None}
        worker = plot_worker.PlotWorker()
        by_worker = worker.submit(names, result, out / "worker")()
        report["matplotlib_here"] = "matplotlib" in sys.modules
        by_here = plot_worker.draw_here(names, result, out / "here")
        report["same_files"] = [p.name for p in by_worker] == [p.name for p in by_here]
        report["same_bytes"] = all(a.read_bytes() == b.read_bytes() for a, b in zip(by_worker, by_here))
        waiting = worker.submit(names, result, out / "submitted")  # drawn while this process goes on
        report["submitted_same_bytes"] = all(a.read_bytes() == b.read_bytes() for a, b in zip(waiting(), by_here))
        (out / "a file").write_text("")
        for key, draw in (("error", lambda *a: worker.submit(*a)()), ("error_here", plot_worker.draw_here)):
            try:
                draw(names, result, out / "a file" / "folder")
            except OSError as err:
                report[key] = type(err).__name__
        report["worker_alive_after_error"] = worker._process.is_alive()
        worker._process.kill()
        worker._process.join()
        report["after_death"] = [p.name for p in worker.submit(names, result, out / "fallback")()]
        worker.close()
        plot_worker.FORKS = False  # as on macOS and Windows: a spawned worker, figures one by one
        spawned = plot_worker.PlotWorker()
        report["spawned_same_bytes"] = all(a.read_bytes() == b.read_bytes() for a, b in
                                           zip(spawned.submit(names, result, out / "spawned")(), by_here))
        spawned.close()
        spool = np.memmap(out / "spool", dtype=float, mode="w+", shape=(4,))
        report["memmap_sent"] = plot_worker._array_bytes((spool,)) <= plot_worker.MAX_SENT_BYTES
        report["small_sent"] = plot_worker._array_bytes((result,)) <= plot_worker.MAX_SENT_BYTES
        print(json.dumps(report))
"""


def test_the_worker_draws_what_this_process_would_and_falls_back_when_it_cannot(tmp_path):
    import json

    for folder in ("worker", "here", "submitted", "fallback", "spawned"):
        (tmp_path / folder).mkdir()
    done = _python(tmp_path, WORKER_CHECKS, str(tmp_path))
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    # the defects scenario records wheels over rail defects: three figures, drawn side by side
    assert report["names"] == ["plot_midspan", "plot_wheels", "plot_contact_along"]
    assert report["matplotlib_here"] is False  # the worker imported it, this process did not
    assert report["same_files"] and report["same_bytes"] and report["submitted_same_bytes"]
    assert report["error"] == report["error_here"] == "NotADirectoryError" and report["worker_alive_after_error"]
    assert report["after_death"] == ["midspan.png", "wheels.png", "contact_along.png"]
    assert report["memmap_sent"] is False and report["small_sent"] is True
    assert report["spawned_same_bytes"]


def test_the_worker_ends_with_its_parent(tmp_path):
    """A parent killed outright (SIGKILL: no exit handlers) leaves no worker behind."""
    code = """
        import os, signal, sys
        from tikwrc.output.plot_worker import PlotWorker
        worker = PlotWorker()
        print(worker._process.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """
    done = _python(tmp_path, code)
    assert done.returncode == -signal.SIGKILL
    pid = int(done.stdout.strip())
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and _running(pid):
        time.sleep(0.1)
    assert not _running(pid), f"the plot worker {pid} outlived its parent"


def _running(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended but not yet reaped by a container's init, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


EXIT_CHECKS = """
    import sys, threading, time
    from pathlib import Path
    import numpy as np
    from tikwrc import runtime

    mode = sys.argv[1]
    runtime.init("cpu")
    import taichi as ti

    @ti.kernel
    def doubled(a: ti.types.ndarray()):
        for i in range(a.shape[0]):
            a[i] = 2.0 * a[i]

    values = np.arange(3.0)
    doubled(values)
    print(values.tolist(), flush=False)  # flushed by exit_now
    if mode == "thread":  # a thread still at work: Python's own exit, which waits for it
        threading.Thread(target=lambda: (time.sleep(0.5), Path(sys.argv[2]).write_text("done"))).start()
    runtime.exit_now({"status": 3, "message": "a message", "thread": 0}[mode])
"""


@pytest.mark.parametrize("mode", ["status", "message", "thread"])
def test_exit_now_keeps_the_status_the_output_and_taichi_s_cache(tmp_path, mode):
    cache = tmp_path / "cache"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    done = _python(tmp_path, EXIT_CHECKS, mode, str(tmp_path / "thread.txt"), env=env)
    assert done.returncode == {"status": 3, "message": 1, "thread": 0}[mode], done.stderr[-3000:]
    assert done.stdout.strip().splitlines()[-1] == "[0.0, 2.0, 4.0]"
    if mode == "message":
        assert done.stderr.strip().splitlines()[-1] == "a message"
    if mode == "thread":
        assert (tmp_path / "thread.txt").read_text() == "done"
    # Taichi finalised: the kernel and the cache's metadata written for the next process
    files = [p.name for p in cache.rglob("*") if p.is_file()]
    assert any(name.endswith(".tic") for name in files) and "ticache.tcb" in files, files
