"""Speed sweeps: the rows do not depend on workers or interruptions."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner
from helpers import SCENARIOS

from tikwrc.cli import main
from tikwrc.studies.sweep import SweepError, grid

ARGS = ["sweep", str(SCENARIOS / "two_mass.toml"), "--speed", "20:65:5"]


def _rows(path):
    with open(path, newline="") as handle:
        return list(csv.reader(handle))


def test_grid_is_inclusive():
    assert list(grid(20.0, 60.0, 10.0)) == [20.0, 30.0, 40.0, 50.0, 60.0]
    assert len(grid(0.1, 1.0, 0.1)) == 10
    with pytest.raises(SweepError):
        grid(5.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    result = CliRunner().invoke(main, ARGS + ["--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_sweep_writes_a_row_per_speed_and_a_plot(serial_sweep):
    rows = _rows(serial_sweep / "sweep.csv")
    header = rows[0]
    for column in ("speed", "speed_ratio", "daf", "midspan_displacement_min", "midspan_acceleration_max_abs",
                   "contact_force_min", "contact_force_max", "separated", "span1_daf"):
        assert column in header
    assert [float(r[0]) for r in rows[1:]] == [20.0 + 5.0 * k for k in range(10)]
    ratio = dict(zip(header, rows[1]))["speed_ratio"]
    # f1 of the 4.1 span: (π/L)² √(EI/m) / 2π = 4.778 Hz
    assert float(ratio) == pytest.approx(20.0 / (2 * 25.0 * 4.7778536), rel=1e-6)
    assert (serial_sweep / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_rows_do_not_depend_on_the_number_of_workers(serial_sweep, tmp_path):
    result = CliRunner().invoke(main, ARGS + ["--workers", "2", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "sweep.csv").read_text() == (serial_sweep / "sweep.csv").read_text()


def test_an_interrupted_sweep_resumed_gives_the_same_file(serial_sweep, tmp_path):
    """Start the sweep in a process, interrupt it (SIGINT) once a row is written, resume."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-c", "from tikwrc.cli import entry; entry()", *ARGS, "--workers", "1",
                             "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    target = tmp_path / "sweep.csv"
    deadline = time.monotonic() + 240.0
    while time.monotonic() < deadline and proc.poll() is None:
        if target.exists() and len(_rows(target)) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()[-2000:]
    partial = _rows(target)
    assert 2 <= len(partial) < 11  # kept what it had finished, no half-written file
    result = CliRunner().invoke(main, ARGS + ["--workers", "1", "--resume", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert target.read_text() == (serial_sweep / "sweep.csv").read_text()


def test_resume_refuses_a_different_sweep(serial_sweep, tmp_path):
    (tmp_path / "sweep.csv").write_text((serial_sweep / "sweep.csv").read_text())
    (tmp_path / "sweep.json").write_text((serial_sweep / "sweep.json").read_text())
    other = ["sweep", str(SCENARIOS / "two_mass.toml"), "--speed", "20:40:10", "--resume", "--out", str(tmp_path)]
    result = CliRunner().invoke(main, other)
    assert result.exit_code == 2 and "different sweep" in result.output


def test_a_crossing_interrupted_inside_its_run_is_not_a_row(monkeypatch):
    """Ctrl-C during a speed's kernel launches ends that run early, marked interrupted: the sweep
    must stop there, not write the partial crossing as the speed's row (seen: a row from 0 of
    1,000 steps, and exit status 0)."""
    import types

    import tikwrc.output.runner
    from tikwrc.studies.sweep import run_speed

    monkeypatch.setattr(tikwrc.output.runner, "run", lambda model, arch="cpu": types.SimpleNamespace(
        summary={"interrupted": True, "diverged": False}))
    with pytest.raises(KeyboardInterrupt):
        run_speed(str(SCENARIOS / "two_mass.toml"), (), 30.0)
