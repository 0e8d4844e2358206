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


@pytest.fixture(scope="module", autouse=True)
def forked_summaries():
    """The batches' summaries in forked children (tikwrc.base.forked), as in a process of one
    Python thread (a test before may have left an idle one, Dask's offload thread, after which
    tikwrc forks nothing) with summaries slow enough to be worth a fork: else these tests would
    not see that path."""
    import tikwrc.base.forked
    import tikwrc.studies.sweep

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(tikwrc.base.forked.threading, "active_count", lambda: 1)
        patch.setattr(tikwrc.studies.sweep, "FORK_MINIMUM_SECONDS", 0.0)  # these models' summaries are quick
        yield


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


# -- speeds as the batch axis of one kernel (issue 16 item 3) ----------------------------------


def test_batched_speeds_give_the_rows_of_speeds_run_one_by_one(serial_sweep, tmp_path):
    """The fixture ran its ten speeds four to a batch (the default); one by one gives the same
    file, to the byte. A random rail tabulated on a grid: two speeds batched against alone."""
    result = CliRunner().invoke(main, ARGS + ["--workers", "1", "--batch", "1", "--out", str(tmp_path / "one")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "one" / "sweep.csv").read_text() == (serial_sweep / "sweep.csv").read_text()
    rough = ["sweep", str(SCENARIOS / "montecarlo_fra.toml"), "--speed", "24:25:1", "--workers", "1"]
    for batch in ("1", "2"):
        result = CliRunner().invoke(main, rough + ["--batch", batch, "--out", str(tmp_path / f"rough{batch}")])
        assert result.exit_code == 0, result.output
    assert (tmp_path / "rough1" / "sweep.csv").read_text() == (tmp_path / "rough2" / "sweep.csv").read_text()


def _models(name, *overrides_of_each):
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario

    return [build(load_scenario(SCENARIOS / name, list(overrides))) for overrides in overrides_of_each]


def test_a_batch_ends_each_history_at_its_own_step_count():
    """Two crossings of the bouncing wheel (dropped 5 m before the bridge), one stopped at 0.3 s,
    after it lands (0.046 s) and before it leaves the rail again (0.345 s): run together, the
    short one has the history it has alone — the separations the batch went on to compute past
    its end are not its own."""
    import numpy as np

    from tikwrc.output.runner import run, run_together

    short, long = _models("bouncing_wheel.toml", ["vehicles.0.position=-5", "solver.duration=0.3"],
                          ["vehicles.0.position=-5", "solver.duration=2.0"])
    together = run_together([short, long])
    for model, result in zip((short, long), together):
        alone = run(model)
        assert len(result.history.t) == model.settings.steps + 1
        for name in ("t", "displacement", "acceleration", "wheel_force", "separated", "cg_iterations"):
            assert np.array_equal(getattr(result.history, name), getattr(alone.history, name)), name
        assert result.history.first_separation_time == alone.history.first_separation_time
        for key in ("contact_force_min", "contact_force_max", "daf", "separated", "first_separation_time"):
            assert result.summary[key] == alone.summary[key], key
    # the wheel starts in the air: the long run leaves the rail again after its first landing
    assert together[1].history.first_separation_time is not None
    assert together[0].history.first_separation_time is None


def test_a_batch_stopped_by_ctrl_c_keeps_the_crossings_that_had_ended():
    from tikwrc.output.runner import run_together

    short, long = _models("two_mass.toml", ["solver.duration=0.02"], [])  # 40 steps, and 1,000

    def stop(done, total):
        raise KeyboardInterrupt  # after the first chunk of 50 steps

    done = run_together([short, long], progress=stop)
    assert done[0].summary["interrupted"] is False and done[0].summary["steps"] == short.settings.steps
    assert done[1].summary["interrupted"] is True and done[1].summary["steps"] < long.settings.steps


def test_models_that_differ_beyond_their_motion_are_not_batched():
    from tikwrc.output.runner import BatchError, run_together

    coarse, fine = _models("two_mass.toml", [], ["bridge.elements_per_span=20"])
    with pytest.raises(BatchError, match="differ only in their motion"):
        run_together([coarse, fine])


def test_a_speed_built_like_another_is_the_speed_built_alone():
    """A batch builds its speeds after the first with ``like`` (the bridge and the random rail
    reused): every array the same to the bit as the speed built alone."""
    import numpy as np

    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario

    def at(speed):
        return load_scenario(SCENARIOS / "montecarlo_fra.toml", [f"speed={speed}"])

    first = build(at(20.0))
    like, alone = build(at(23.0), like=first), build(at(23.0))
    assert like.system.bridge is first.system.bridge and like.system.profile is first.system.profile
    x = np.linspace(-30.0, alone.system.bridge.length + 30.0, 20001)
    assert np.array_equal(like.system.profile(x), alone.system.profile(x))
    for a, b in zip(like.system.structural_matrices(), alone.system.structural_matrices()):
        assert (a != b).nnz == 0
    assert like.system.rayleigh == alone.system.rayleigh
    assert np.array_equal(like.frequencies, alone.frequencies)
    assert like.settings == alone.settings and like.warnings == alone.warnings
    assert np.array_equal(like.system.axle_positions(1.0), alone.system.axle_positions(1.0))


class _QuickBatch:
    """A batch whose four summaries take no time (tikwrc.studies.sweep.SpeedBatch's interface)."""

    def pending(self):
        return [0, 1, 2, 3]

    def summaries(self, part=slice(None)):
        return [{"speed": k} for k in self.pending()[part]]


@pytest.mark.parametrize("last", [False, True])
@pytest.mark.parametrize("minimum", [0.0, float("inf")])
def test_a_batchs_summaries_are_forked_only_where_worth_it(monkeypatch, minimum, last):
    import tikwrc.studies.sweep as sweep

    forks = []

    class Recorded(sweep.Forked):
        def __init__(self, *args):
            super().__init__(*args)
            forks.append(args[1])

    monkeypatch.setattr(sweep, "Forked", Recorded)
    monkeypatch.setattr(sweep, "FORK_MINIMUM_SECONDS", minimum)
    summaries = sweep._start_summaries(_QuickBatch(), last)
    assert summaries.result() == [{"speed": k} for k in range(4)]  # in order, wherever made
    # the first is made here and timed: a fork for the rest (on the last batch, its second half)
    # only where that took the minimum
    expected = [] if minimum > 0.0 else [slice(2, None) if last else slice(1, None)]
    assert forks == (expected if sys.platform.startswith("linux") else [])


@pytest.mark.parametrize("stop", [KeyboardInterrupt, SweepError])
def test_ctrl_c_in_a_batch_keeps_the_rows_of_the_batch_before(monkeypatch, tmp_path, stop):
    """Batches run in turn, each one's summaries computed in a forked child while the next one
    runs: a Ctrl-C (or an error) while the second batch starts keeps the first batch's rows."""
    import tikwrc.studies.sweep as sweep

    started = []
    real = sweep.start_speeds

    def start(*args, **kwargs):
        started.append(args[2])
        if len(started) == 2:
            raise stop("the scenario changed") if stop is SweepError else stop
        return real(*args, **kwargs)

    forks = []

    class Recorded(sweep.Forked):
        def __init__(self, *args):
            super().__init__(*args)
            forks.append(self.forked)

    monkeypatch.setattr(sweep, "start_speeds", start)
    monkeypatch.setattr(sweep, "Forked", Recorded)
    plan = sweep.SweepPlan(scenario=str(SCENARIOS / "two_mass.toml"), overrides=(), speeds=(20.0, 25.0, 30.0, 35.0))
    if stop is SweepError:
        with pytest.raises(SweepError, match="changed"):
            sweep.run_sweep(plan, tmp_path, 1, batch=2)
    else:
        rows, interrupted = sweep.run_sweep(plan, tmp_path, 1, batch=2)
        assert interrupted and sorted(rows) == [0, 1]
    assert started == [(20.0, 25.0), (30.0, 35.0)]
    assert forks == [sys.platform.startswith("linux")]  # the first batch's summaries: in a child on Linux
    written = _rows(tmp_path / "sweep.csv")
    assert [float(r[0]) for r in written[1:]] == [20.0, 25.0]
