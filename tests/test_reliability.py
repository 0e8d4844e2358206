"""Issue 11: nothing lost, nothing wrong without a word — study identity, locks, output folders,
worker processes. Each test names the item of the issue it pins; each failed on the main before
the fix."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner
from helpers import SCENARIOS, pool_workers

from tikwrc.cli import main
from tikwrc.config.model import build
from tikwrc.config.scenario import load_scenario
from tikwrc.studies.montecarlo import Study, StudyError, run_study

CLI = [sys.executable, "-c", "from tikwrc.cli import entry; entry()"]
SHORT = ("solver.duration=1.0",)


def _copy_scenario(tmp_path, name="fra_sprung_mass"):
    path = tmp_path / f"{name}.toml"
    shutil.copy(SCENARIOS / f"{name}.toml", path)
    return path


def _study(path, samples, seed=7):
    return Study(scenario=str(path), overrides=SHORT, seed=seed, samples=samples)


def _model(path):
    return build(load_scenario(path, SHORT))


@pytest.fixture(scope="module")
def study_of_four(tmp_path_factory):
    """A study of four samples and the scenario file it ran (a copy that the tests may edit)."""
    root = tmp_path_factory.mktemp("study4")
    path = _copy_scenario(root)
    out = root / "reference"
    run_study(_study(path, 4), _model(path), out, batch=2)
    return path, out


def _copy_study(reference, target):
    target.mkdir(parents=True, exist_ok=True)
    for name in ("samples.csv", "study.json"):
        shutil.copy(reference / name, target / name)


# -- item 2: resume accepts only the same study, and only rows it can trust ------------------


def test_resume_refuses_an_edited_scenario_naming_the_key(study_of_four, tmp_path):
    path, reference = study_of_four
    edited = tmp_path / "edited.toml"
    edited.write_text(path.read_text().replace("speed = 27.78", "speed = 35.0"))
    assert edited.read_text() != path.read_text()
    _copy_study(reference, tmp_path / "out")
    with pytest.raises(StudyError, match=r"different study \(scenario\.speed was 27\.78, is 35\.0\)"):
        run_study(_study(edited, 6), _model(edited), tmp_path / "out", resume=True)


def test_resume_refuses_a_changed_psd_table_behind_the_same_name(tmp_path):
    """The identity holds what a file holds, not its name."""
    table = tmp_path / "track.csv"
    table.write_text("wavenumber_rad_per_m,psd_m2_per_rad_per_m\n0.01,1e-5\n0.1,1e-7\n1.0,1e-9\n10,1e-11\n")
    text = (SCENARIOS / "fra_sprung_mass.toml").read_text()
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    overrides = SHORT + ("irregularity.psd_file='track.csv'", "irregularity.psd=''")
    from tikwrc.studies.batches import scenario_identity

    def identity():
        loaded = load_scenario(scenario, SHORT + (f"irregularity.psd_file='{table}'",))
        return scenario_identity(loaded)

    with pytest.raises(Exception):  # psd and psd_file together are refused: drop psd from the file
        load_scenario(scenario, overrides)
    scenario.write_text("\n".join(line for line in text.splitlines() if not line.startswith("psd =")) + "\n")
    before = identity()
    table.write_text(table.read_text().replace("1e-7", "2e-7"))
    after = identity()
    assert before["irregularity.psd_file"].startswith("sha256:")
    assert before["irregularity.psd_file"] != after["irregularity.psd_file"]


BAD_ROWS = {
    "seed of another study": lambda cells: cells.__setitem__(1, "2026"),
    "negative sample index": lambda cells: cells.__setitem__(0, "-3"),
    "an edited value": lambda cells: cells.__setitem__(3, repr(float(cells[3]) * 1.01)),
    "a word for a number": lambda cells: cells.__setitem__(3, "abc"),
}


@pytest.mark.parametrize("bad", list(BAD_ROWS), ids=list(BAD_ROWS))
def test_a_bad_row_is_dropped_with_a_warning_and_rerun(study_of_four, tmp_path, caplog, bad):
    path, reference = study_of_four
    out = tmp_path / "out"
    _copy_study(reference, out)
    lines = (out / "samples.csv").read_text().splitlines()
    cells = lines[2].split(",")
    BAD_ROWS[bad](cells)
    lines[2] = ",".join(cells)
    (out / "samples.csv").write_text("\n".join(lines) + "\n")
    with caplog.at_level("WARNING"):
        outcome = run_study(_study(path, 4), _model(path), out, resume=True)
    assert outcome.ran == 1 and len(outcome.rows) == 4
    assert "line 3" in caplog.text and "runs again" in caplog.text
    assert (out / "samples.csv").read_text() == (reference / "samples.csv").read_text()


def test_duplicated_rows_and_non_utf8_lines_are_handled(study_of_four, tmp_path, caplog):
    path, reference = study_of_four
    out = tmp_path / "out"
    _copy_study(reference, out)
    data = (out / "samples.csv").read_bytes().splitlines(keepends=True)
    # sample 0 twice (identical: kept once), sample 1's line not UTF-8 (dropped, rerun)
    broken = data[:2] + [data[1], b"\xff\xfe" + data[2][2:]] + data[3:]
    (out / "samples.csv").write_bytes(b"".join(broken))
    with caplog.at_level("WARNING"):
        outcome = run_study(_study(path, 4), _model(path), out, resume=True)
    assert outcome.ran == 1
    assert "not UTF-8" in caplog.text and "appears 2 times" in caplog.text
    assert (out / "samples.csv").read_text() == (reference / "samples.csv").read_text()


def test_a_sweep_resume_refuses_an_edited_scenario(tmp_path):
    path = _copy_scenario(tmp_path, "two_mass")
    args = ["sweep", str(path), "--speed", "30:40:10", "--workers", "1", "--out", str(tmp_path / "out")]
    first = CliRunner().invoke(main, args)
    assert first.exit_code == 0, first.output
    path.write_text(path.read_text().replace("elements_per_span = 40", "elements_per_span = 20"))
    again = CliRunner().invoke(main, args + ["--resume"])
    assert again.exit_code == 2
    assert "different sweep (scenario.bridge.elements_per_span was 40, is 20)" in again.output
    # and a finished sweep is not overwritten without --resume (item 13)
    path.write_text(path.read_text().replace("elements_per_span = 20", "elements_per_span = 40"))
    over = CliRunner().invoke(main, args)
    assert over.exit_code == 2 and "already holds a sweep" in over.output


# -- item 3: one process per output folder ----------------------------------------------------

HOLD = ("import sys, time\nfrom pathlib import Path\nfrom tikwrc.output.outdir import output_folder\n"
        "with output_folder(Path(sys.argv[1])):\n    print('held', flush=True)\n    time.sleep(120)\n")


def test_a_second_process_on_one_folder_is_refused_and_a_dead_holder_is_taken_over(tmp_path):
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        result = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--out", str(out)])
        assert result.exit_code == 2
        assert f"in use by tikwrc process {holder.pid}" in result.output
        assert not (out / "summary.json").exists()  # refused before any work
    finally:
        holder.kill()
        holder.wait()
    result = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--out", str(out)])
    assert result.exit_code == 0, result.output


# -- item 5: worker processes ------------------------------------------------------------------


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait(condition, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


SWEEP = ["sweep", str(SCENARIOS / "two_mass.toml"), "--speed", "20:65:2.5"]


def _rows_written(path):
    return path.exists() and path.read_text().count("\n") >= 2  # the header and a row


def test_a_sweep_recovers_from_a_dead_worker(tmp_path):
    serial = CliRunner().invoke(main, SWEEP + ["--workers", "1", "--out", str(tmp_path / "serial")])
    assert serial.exit_code == 0, serial.output
    proc = subprocess.Popen(CLI + SWEEP + ["--workers", "2", "--out", str(tmp_path / "pool")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # kill a worker once the pool is at work (a row written), with most of the 19 speeds to go
    assert _wait(lambda: _rows_written(tmp_path / "pool" / "sweep.csv") or proc.poll() is not None, 120)
    workers = pool_workers(proc.pid)
    assert proc.poll() is None and workers, "the sweep finished before a worker could be killed"
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert "worker process died" in err.decode()
    assert (tmp_path / "pool" / "sweep.csv").read_text() == (tmp_path / "serial" / "sweep.csv").read_text()


def test_pool_workers_die_with_their_parent(tmp_path):
    args = ["montecarlo", str(SCENARIOS / "fra_sprung_mass.toml"), "--samples", "200", "--workers", "2",
            "--batch", "1", "--no-plots", "--out", str(tmp_path), *(f"--set={o}" for o in SHORT)]
    proc = subprocess.Popen(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert _wait(lambda: len(pool_workers(proc.pid)) == 2, 120), "the pool did not start"
    workers = pool_workers(proc.pid)
    proc.kill()
    proc.wait()
    assert _wait(lambda: not any(_alive(w) for w in workers), 10), "pool workers outlived their parent"


# -- item 7: output folders checked before the work; SIGTERM; umask ----------------------------


@pytest.mark.parametrize("where, words", [
    ("file", "exists and is not a folder"),
    ("under_file", "cannot create the folder: a part of its path is a file"),
    ("device", "exists and is not a folder"),
])
def test_an_unusable_out_is_one_line_before_any_work(tmp_path, where, words):
    (tmp_path / "file").write_text("x")
    out = {"file": tmp_path / "file", "under_file": tmp_path / "file" / "out", "device": "/dev/null"}[where]
    started = time.perf_counter()
    result = CliRunner().invoke(main, ["run", "freight_viaduct", "--out", str(out)])
    assert result.exit_code == 2
    assert result.output.startswith(f"error: --out {out}: {words}") and result.output.count("\n") == 1
    assert time.perf_counter() - started < 30  # the 25 s main job was not run first


def test_an_unwritable_or_full_out_is_refused_before_any_work(tmp_path, monkeypatch):
    import tikwrc.output.outdir

    class Usage:
        free = 10_000

    monkeypatch.setattr(tikwrc.output.outdir.shutil, "disk_usage", lambda path: Usage)
    result = CliRunner().invoke(main, ["run", "freight_viaduct", "--out", str(tmp_path / "full")])
    assert result.exit_code == 2 and "the outputs need about" in result.output and "10.0 KB free" in result.output
    monkeypatch.undo()

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tikwrc.output.outdir.tempfile, "mkstemp", refuse)
    result = CliRunner().invoke(main, ["run", "sprung_mass", "--out", str(tmp_path / "ro")])
    assert result.exit_code == 2 and "not writable (Permission denied)" in result.output


@pytest.mark.parametrize("stop", ["SIGTERM", "Ctrl-C"])
def test_sigterm_or_ctrl_c_stops_a_run_and_keeps_what_it_finished(tmp_path, stop):
    """SIGTERM to the command; Ctrl-C as a terminal sends it, SIGINT to the whole process group,
    the plot worker included (which ignores it and draws the finished steps)."""
    # the main job on a quarter step: 249,312 steps, about a minute of solving here, so that 12 s
    # is past the build (3 s here) and well before the end on a machine several times faster
    plots = ["--no-plots"] if stop == "SIGTERM" else []
    proc = subprocess.Popen(CLI + ["run", "freight_viaduct", *plots, "--set", "solver.dt=0.00025",
                                   "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    time.sleep(12.0)
    assert proc.poll() is None, "the run finished before it could be stopped"
    if stop == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()[-2000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True and 0 < summary["steps"] < 249312
    if stop == "Ctrl-C":
        assert (tmp_path / "midspan.png").stat().st_size > 10_000 and (tmp_path / "wheels.png").exists()
        assert "Traceback" not in err.decode()


def test_outputs_honour_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        result = CliRunner().invoke(main, ["run", "sprung_mass", "--out", str(tmp_path)])
    finally:
        os.umask(old)
    assert result.exit_code == 0, result.output
    for name in ("summary.json", "history.csv", "midspan.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


# -- item 6: results do not depend on the BLAS thread count ------------------------------------


def test_results_do_not_depend_on_the_blas_thread_count():
    """A 300-element damped beam (602 DOFs: dense eigen-solve and statics) differed by 1.2e-8
    between 1 and 2 BLAS threads before the pinning; now it is the same to the bit."""
    from threadpoolctl import threadpool_limits

    from tikwrc.output.runner import run

    summaries = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api="blas"):
            model = build(load_scenario(SCENARIOS / "two_mass.toml",
                                        ["bridge.elements_per_span=300", "bridge.damping_ratio=0.02"]))
            summaries.append(run(model).summary)
    one, two = ({k: v for k, v in s.items() if k != "wall_time"} for s in summaries)
    assert json.dumps(one) == json.dumps(two)


# -- item 11: a diverging run is stopped and said to be one -------------------------------------


def test_a_diverging_run_stops_and_says_so():
    """Central differences just above their stability limit grow exponentially; the run stops
    at the model's bound instead of reporting a −459 km deflection as a result."""
    import dataclasses

    from tikwrc.output.results import summarize
    from tikwrc.solve.driver import simulate
    from tikwrc.solve.guards import response_bound

    model = build(load_scenario(SCENARIOS / "sprung_mass.toml", ["solver.scheme=central_difference",
                                                                 "solver.dt=1e-7"]))
    limit = model.stability.dt
    bound = response_bound(model.system, [model.system.profile], 0.2)
    # the bound: 1 m + 100 × (span under the train's weight WL³/48EI + static compression)
    weight = 5750.0 * 9.81
    expected = 1.0 + 100.0 * (weight * 25.0 ** 3 / (48 * 2.87e9 * 2.9) + weight / 1.595e6)
    assert bound.displacement == pytest.approx(expected, rel=1e-9)
    for factor in (0.99, 1.05):
        settings = dataclasses.replace(model.settings, dt=factor * limit, steps=int(0.2 / (factor * limit)))
        history = simulate(model.system, settings, model.probes)[0]
        if factor < 1.0:
            assert history.diverged is None and history.steps == settings.steps
            continue
        assert history.diverged is not None and history.steps < settings.steps
        assert "beyond" in history.diverged or "not finite" in history.diverged
        summary = summarize(dataclasses.replace(model, settings=settings), history, 0.0, "cg", "cpu")
        assert summary["diverged"] is True and summary["divergence"] == history.diverged
        # it ends at the first step beyond the bound (before the guard it went on to NaN)
        fields = ("displacement", "wheel_displacement", "force_min", "force_max")
        rows = {name: getattr(history, name) for name in fields}
        assert bound.violation({k: v[:-1] for k, v in rows.items()}, history.t[:-1]) is None
        assert bound.violation({k: v[-1:] for k, v in rows.items()}, history.t[-1:])[1] == history.diverged


def test_a_diverged_run_is_one_line_from_the_cli(tmp_path, monkeypatch):
    """The CLI's side: outputs written with "diverged": true, one error line, exit 2 (the bound
    made tiny here so that an ordinary run trips it)."""
    import tikwrc.solve.guards

    monkeypatch.setattr(tikwrc.solve.guards, "FLOOR", 0.0)
    monkeypatch.setattr(tikwrc.solve.guards, "FACTOR", 0.01)
    result = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "error:" in result.output and "the run diverged (" in result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["diverged"] is True and summary["steps"] < 200


# -- item 8: a run's size is known and checked before it starts -------------------------------


def test_a_run_too_large_for_the_machine_is_refused_by_validate():
    result = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", "solver.dt=1e-7", "--set",
                                       "solver.duration=100"])
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "solver.dt: the run needs 1,000,000,000 steps, 83 DOFs, about" in result.output
    assert "GB of memory available; raise solver.dt" in result.output
    ok = CliRunner().invoke(main, ["validate", "freight_viaduct"])
    assert "size: 62,328 steps, 3,920 DOFs, about" in ok.output and "of histories in memory" in ok.output


def test_the_size_estimate_bounds_what_a_run_holds():
    """The estimate against the arrays of a real run: the histories it returns and the kernels'
    arrays as built (the estimate counts each history row twice, as the run holds it)."""
    from tikwrc.models.statics import initial_state
    from tikwrc.output.runner import run
    from tikwrc.solve.packing import build_arrays

    model = build(load_scenario(SCENARIOS / "two_mass.toml", []))
    history = run(model).history
    held = sum(getattr(history, f).nbytes for f in ("displacement", "acceleration", "wheel_displacement",
                                                   "wheel_acceleration", "wheel_force", "force_min", "force_max",
                                                   "separated", "cg_iterations", "contact_passes", "unsettled",
                                                   "cg_unconverged", "unloading"))
    assert held <= model.size.history_bytes <= 4 * held
    arrays = build_arrays(model.system, model.settings, model.probes, [model.system.profile],
                          [initial_state(model.system)], chunk=min(model.settings.steps, 20000))
    total = sum(a.nbytes for a in arrays.values())
    assert 0.5 * total <= model.size.array_bytes <= 2 * total


@pytest.mark.parametrize("override, words", [
    ("train.wagons=4611686018427387904", "train.wagons: expected an integer <= 1,000"),
    ("irregularity.terms=4611686018427387904", "irregularity.terms: expected an integer <= 1,000,000"),
])
def test_sizes_that_would_exhaust_memory_are_refused(override, words):
    name = "freight_viaduct" if override.startswith("train") else "fra_sprung_mass"
    result = CliRunner().invoke(main, ["validate", name, "--set", override])
    assert result.exit_code == 2 and words in result.output


def test_output_every_thins_the_history_file(tmp_path):
    import numpy as np

    full = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--out", str(tmp_path / "full")])
    thin = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--set", "output.every=7",
                                     "--out", str(tmp_path / "thin")])
    assert full.exit_code == 0 and thin.exit_code == 0, thin.output
    every = np.loadtxt(tmp_path / "full" / "history.csv", delimiter=",", skiprows=1)
    kept = np.loadtxt(tmp_path / "thin" / "history.csv", delimiter=",", skiprows=1)
    rows = list(range(0, 201, 7)) + [200]
    np.testing.assert_array_equal(kept, every[rows])
    summaries = [json.loads((tmp_path / d / "summary.json").read_text()) for d in ("full", "thin")]
    for key in ("midspan_displacement_min", "midspan_acceleration_max_abs", "contact_force_max", "daf"):
        assert summaries[0][key] == summaries[1][key]  # the summary sees every step


# -- item 10: extreme values are one line, not a traceback ------------------------------------


@pytest.mark.parametrize("args, words", [
    (["validate", "sprung_mass", "--set", "bridge.spans=[1e300, 1e300]"], "bridge.spans[0]: 1e+300 m is outside"),
    (["validate", "sprung_mass", "--set", "bridge.mass_per_length=1e-300"], "bridge.mass_per_length: 1e-300 kg/m"),
    (["validate", "fra_sprung_mass", "--set", "irregularity.wavelength_min=1e-300"], "irregularity.wavelength_min:"),
    (["validate", "sprung_mass", "--set", "bridge.E=123456789012345678901234567890123456789"
      "0123456789012345678901234567890123456789012345678901234567890123456789012345678901234567890"
      "1234567890123456789012345678901234567890123456789012345678901234567890123456789012345678901"
      "23456789012345678901234567890123456789012345678901234567890123456789"], "bridge.E"),
    (["irregularity", "--psd", "fra-5", "--length", "1", "--dx", "5"], "--length 1 m holds fewer than two steps"),
    (["montecarlo", "fra_sprung_mass", "--samples", "2", "--scheduler", "garbage"], "--scheduler garbage: cannot"),
    (["run", "sprung_mass", "--out", "/dev/null"], "--out /dev/null: exists and is not a folder"),
])
def test_extreme_inputs_are_one_line(args, words, tmp_path):
    result = CliRunner().invoke(main, args + (["--out", str(tmp_path)] if args[0] in ("irregularity", "montecarlo")
                                              else []))
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code == 2 and result.output.count("\n") == 1 and words in result.output, result.output


def test_a_lost_dask_scheduler_is_one_line_and_keeps_the_finished_samples(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from distributed.comm.core import CommClosedError

    path = SCENARIOS / "fra_sprung_mass.toml"

    def lost(futures):
        yield futures[0]
        raise CommClosedError("in <TCP (closed)>: Stream is closed")

    monkeypatch.setattr(distributed, "as_completed", lost)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with pytest.raises(StudyError, match="lost the Dask scheduler .*CommClosedError.*--resume completes"):
            run_study(_study(path, 4), _model(path), tmp_path, batch=2, scheduler=cluster.scheduler_address)
    header, *rows = (tmp_path / "samples.csv").read_text().splitlines()
    assert len(rows) == 2  # the first batch, finished before the loss, is kept


# -- item 4: a mesh too fine for f64 is refused; a solution that misses its equations says so --


@pytest.mark.parametrize("elements", [10_000, 20_000])
def test_a_mesh_too_fine_for_f64_is_refused_with_one_that_holds(elements):
    """10,000 elements per span gave f1 = 4.816 Hz (true 4.778) and 20,000 a DAF of 3.26, exit 0."""
    import re

    import numpy as np

    result = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", f"bridge.elements_per_span={elements}"])
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert f"bridge.elements_per_span: {elements:,} elements per span make the bridge's stiffness" in result.output
    holds = int(re.search(r"; ([\d,]+) keep it", result.output).group(1).replace(",", ""))
    assert 1000 <= holds < elements
    model = build(load_scenario(SCENARIOS / "sprung_mass.toml", [f"bridge.elements_per_span={holds}"]))
    exact = (np.pi / 25.0) ** 2 * np.sqrt(2.87e9 * 2.9 / 2303.0) / (2 * np.pi)
    assert model.frequencies[0] == pytest.approx(exact, rel=1e-5)


def test_the_equilibrium_residual_is_round_off_and_flags_a_mesh_at_the_edge(tmp_path, monkeypatch):
    """Ordinary runs meet the assembled equations to round-off (measured 8e-13); the 25 m beam
    with 2,500 elements per span, near the edge of f64, misses them by 7e-6 to 1.2e-5 (round-off
    of its ill-conditioned bands: the value varies with the kernels' thread count). That mesh
    sits at the static-accuracy gate itself (its static solve kept just under 1e-5 with one
    scipy build and 1.2e-5 with scipy 1.17.1), so the gate is opened for it: this test is about the monitor."""
    import tikwrc.config.model
    import tikwrc.solve.guards

    monkeypatch.setattr(tikwrc.config.model, "STATIC_ACCURACY", 1e-4)

    ordinary = CliRunner().invoke(main, ["run", "bouncing_wheel", "--no-plots", "--out", str(tmp_path / "a")])
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert ordinary.exit_code == 0 and summary["equilibrium_residual_max"] < 1e-10
    monkeypatch.setattr(tikwrc.solve.guards, "EQUILIBRIUM_TOLERANCE", 1e-7)
    edge = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--set", "bridge.elements_per_span=2500",
                                     "--out", str(tmp_path / "b")])
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert edge.exit_code == 0 and summary["equilibrium_residual_max"] > 1e-6
    assert "warning: the solution misses the assembled equation of motion" in edge.output


# -- item 9: physics the inputs make dubious is said; overlapping vehicles are refused --------


def test_a_contact_spring_the_step_cannot_resolve_is_warned_about():
    """A 1e15 N/m contact spring under the 5.75 t mass: period 2π √(m/k) = 1.51e-5 s against a
    4.5 ms step (the peak force then went 67 kN at 4.5 ms, 142 kN at 0.1 ms, without a word)."""
    import numpy as np

    result = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", "vehicles.0.contact_stiffness=1e15"])
    period = 2 * np.pi * np.sqrt(5750.0 / 1e15)
    assert result.exit_code == 0
    assert f"shortest contact period ({period:.3g} s" in result.output
    # the shipped scenarios are not warned about (the main job: 4.1 steps per contact period,
    # where halving dt twice moves its peak contact force by 0.47 %)
    for name in ("sprung_mass", "freight_viaduct", "two_mass", "bouncing_wheel"):
        assert "warning" not in CliRunner().invoke(main, ["validate", name]).output, name


def test_an_irregularity_far_beyond_the_linear_range_is_warned_about(tmp_path):
    """A 0.3 m sine of 2.5 m wavelength launched the two-mass wheel 17 m up, exit 0, no word."""
    result = CliRunner().invoke(main, ["run", "two_mass_irregular", "--no-plots", "--set", "irregularity.amplitudes=[0.3]",
                                       "--out", str(tmp_path)])
    assert result.exit_code == 0
    assert "the rail profile's slope reaches 0.75" in result.output
    assert "a recorded wheel rose" in result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["warnings"]) == 2
    shipped = CliRunner().invoke(main, ["run", "two_mass_irregular", "--no-plots", "--out", str(tmp_path / "ok")])
    assert "warning" not in shipped.output


def test_overlapping_vehicles_are_refused():
    from helpers import scenario_table

    from tikwrc.config.scenario import ScenarioError, scenario_from_dict

    carriage = dict(type="car", preset="paper-carriage")
    table = scenario_table([dict(position=-2.0, **carriage), dict(position=-6.0, **carriage)], duration=2.0)
    with pytest.raises(ScenarioError, match=r"vehicles.1.position: paper-carriage .* overlaps .*one behind the other"):
        build(scenario_from_dict(table))
    table["vehicles"][1]["position"] = -40.0
    table["track"] = dict(approach=60.0)
    build(scenario_from_dict(table))  # one behind the other


# -- item 12: overrides and start-up -------------------------------------------------------------


def test_a_measured_profile_can_be_switched_off_from_the_command_line(tmp_path):
    (tmp_path / "rail.csv").write_text("x,f\n-100,0\n0,0.001\n100,0\n200,0\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text((SCENARIOS / "sprung_mass.toml").read_text()
                        + '\n[irregularity]\nkind = "file"\npath = "rail.csv"\n')
    off = CliRunner().invoke(main, ["validate", str(scenario), "--set", "irregularity.kind=none"])
    assert off.exit_code == 0, off.output
    still = CliRunner().invoke(main, ["validate", str(scenario), "--set", "irregularity.kind=none",
                                      "--set", "irregularity.terms=3"])
    assert still.exit_code == 2 and "irregularity.terms: unknown key" in still.output
    assert "(allowed here: " in still.output


def test_a_vehicle_that_does_not_reach_the_bridge_in_a_short_run_is_a_warning(tmp_path):
    from helpers import TWO_MASS, scenario_table

    from tikwrc.config.scenario import ScenarioError, scenario_from_dict

    table = scenario_table([dict(position=0.0, **TWO_MASS), dict(position=-25.0, **TWO_MASS)], duration=0.5)
    model = build(scenario_from_dict(table))
    assert any("vehicles.1.position" in w and "never reaches the bridge" in w for w in model.warnings)
    table["vehicles"] = [dict(position=-25.0, **TWO_MASS)]
    with pytest.raises(ScenarioError, match="vehicles.0.position: .*nor does any axle of the run"):
        build(scenario_from_dict(table))


def test_a_wheel_starting_on_a_support_starts_at_rest():
    """The central difference for the start velocity straddled the bridge's end: −4.9e-7 m/s."""
    from tikwrc.models.statics import initial_state

    model = build(load_scenario(SCENARIOS / "sprung_mass.toml", []))
    assert model.system.axle_x0[0] == 0.0
    assert initial_state(model.system).v[model.system.n_beam:].tolist() == [0.0]


# -- item 13: smaller things a user notices ---------------------------------------------------


def test_an_explicit_run_does_not_claim_a_linear_solver(tmp_path):
    result = CliRunner().invoke(main, ["run", "two_mass", "--no-plots", "--set", "bridge.model=modal", "--set",
                                       "bridge.modes=5", "--set", "solver.scheme=central_difference",
                                       "--set", "solver.dt=0.0005", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["solver"] == "explicit" and summary["cg_iterations_mean"] is None
    assert "(central_difference, explicit)" in result.output


def test_messages_read_right():
    from tikwrc.models.irregularity import ProfileError, measured_profile

    misspelt = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", "solver.dtx=1"])
    assert "unknown key; did you mean 'dt'? (allowed here" in misspelt.output
    unknown = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", "solver.zzzzzz=1"])
    assert "unknown key (allowed here" in unknown.output and "; (" not in unknown.output
    fast = CliRunner().invoke(main, ["validate", "sprung_mass", "--set", "speed=500"])
    assert "(with --set speed=500): track.exit:" in fast.output  # the override named, though on another key
    listing = CliRunner().invoke(main, ["vehicles"]).output
    assert " 1 axles" not in listing and "4 axles" in listing
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "p.csv")
        with open(path, "w") as handle:
            handle.write("x,f\n0,0\n1,nan\n2,0\n3,0\n4,0\n")
        with pytest.raises(ProfileError, match=r"data row 2 \(1, nan\) is not finite"):
            measured_profile(path)


def test_drawing_a_smooth_scenarios_profile_is_refused(tmp_path):
    result = CliRunner().invoke(main, ["irregularity", "--scenario", "sprung_mass", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "the scenario's rail is smooth" in result.output


def test_plots_have_titles_and_whole_counts(tmp_path):
    """Read back from the figures as drawn (matplotlib objects, not pixels)."""
    import matplotlib

    matplotlib.use("Agg")
    import numpy as np

    import tikwrc.output.plotting as plotting

    captured = []
    monkey = pytest.MonkeyPatch()
    monkey.setattr(plotting, "_save", lambda fig, path: captured.append((path.name, fig)) or path)
    try:
        from tikwrc.output.runner import run

        model = build(load_scenario(SCENARIOS / "sprung_mass.toml", []))
        plotting.plot_history(run(model), tmp_path)
        header = ["speed", "speed_ratio", "span1_daf", "span1_midspan_acceleration_max_abs"]
        plotting.plot_sweep(header, np.array([[20.0, 0.1, 1.0, 0.5], [30.0, 0.15, 1.1, 0.6]]), tmp_path,
                            title="a sweep", against="speed_ratio")
        values = {"contact_unloading_max": np.array([0.9, 1.0, 1.0, 0.95, 1.0])}
        stats = {"contact_unloading_max": {"mean": 0.97, "p95": 1.0}, "study": {"confidence": 0.95}}
        plotting.plot_study(values, stats, tmp_path, "a study")
    finally:
        monkey.undo()
    figures = dict(captured)
    assert figures["wheels.png"].axes[0].get_title().endswith("recorded wheels")
    sweep = figures["sweep.png"]
    assert sweep.axes[0].get_title() == "a sweep" and "speed ratio" in sweep.axes[1].get_xlabel()
    ticks = figures["histogram_contact_unloading_max.png"].axes[0].get_yticks()
    assert np.allclose(ticks, np.round(ticks))
    band = figures["running_mean.png"].axes[0].collections[0].get_paths()[0].vertices[:, 1]
    assert band.max() <= 1.0 + 1e-12


def test_histories_stream_to_disk_and_give_the_same_outputs(tmp_path, monkeypatch):
    """Item 8: a history over the threshold is spooled block by block to memory-mapped files that
    are unlinked at once (nothing left behind, even by kill -9); its outputs equal the in-memory
    run's to the byte."""
    import numpy as np

    import tikwrc.solve.recording
    from tikwrc.output.runner import run
    from tikwrc.solve.recording import HistorySpool

    model = build(load_scenario(SCENARIOS / "bouncing_wheel.toml", []))
    memory = CliRunner().invoke(main, ["run", "bouncing_wheel", "--no-plots", "--out", str(tmp_path / "memory")])
    monkeypatch.setattr(tikwrc.solve.recording, "SPOOL_THRESHOLD", 0)
    spool = HistorySpool(model.probes, 10, 2, folder=str(tmp_path))
    assert spool.spooled and isinstance(spool.arrays[0]["displacement"], np.memmap)
    assert not list(tmp_path.glob(".tikwrc-history-*"))  # mapped, then unlinked
    history = run(model, spool_folder=str(tmp_path)).history
    assert isinstance(history.displacement.base, np.memmap) or isinstance(history.displacement, np.memmap)
    disk = CliRunner().invoke(main, ["run", "bouncing_wheel", "--no-plots", "--out", str(tmp_path / "disk")])
    assert memory.exit_code == 0 and disk.exit_code == 0, disk.output
    assert (tmp_path / "disk" / "history.csv").read_bytes() == (tmp_path / "memory" / "history.csv").read_bytes()
    drop = ("wall_time",)
    one, two = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("memory", "disk"))
    assert {k: v for k, v in one.items() if k not in drop} == {k: v for k, v in two.items() if k not in drop}
    assert not list((tmp_path / "disk").glob(".tikwrc-history-*"))


def test_a_disk_that_fills_while_writing_is_one_line(tmp_path, monkeypatch):
    """The free-space check passed, then the disk filled (simulated ENOSPC on history.csv)."""
    import errno

    import tikwrc.output.results

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tikwrc.output.results, "write_history_csv", full)
    monkeypatch.setattr("tikwrc.output.runner.write_history_csv", full)
    result = CliRunner().invoke(main, ["run", "sprung_mass", "--no-plots", "--out", str(tmp_path)])
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "writing the outputs failed (No space left on device); summary.json written" in result.output
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 200
