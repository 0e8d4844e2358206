"""Monte Carlo studies: determinism whatever runs them, resume after interruption, statistics.

The study here is the shipped ``fra_sprung_mass`` scenario cut to 1 s (the wheel on the random
rigid rail, then 0.28 s on the bridge): about 0.05 s of solving per sample.
"""

import math
import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import SCENARIOS, pool_workers

from tikwrc.base.statistics import describe, proportion
from tikwrc.base.tables import read_rows
from tikwrc.cli import main
from tikwrc.config.model import build
from tikwrc.config.scenario import load_scenario, scenario_from_dict
from tikwrc.models.irregularity import psd_model
from tikwrc.output.runner import run
from tikwrc.studies.montecarlo import QUANTITIES, Study, StudyError, run_study

PATH = str((SCENARIOS / "fra_sprung_mass.toml").resolve())
SHORT = ("solver.duration=1.0",)
CLI = [sys.executable, "-c", "from tikwrc.cli import entry; entry()"]


def _study(samples=6, seed=7, overrides=SHORT, path=PATH):
    return Study(scenario=path, overrides=tuple(overrides), seed=seed, samples=samples)


def _model(overrides=SHORT, path=PATH):
    return build(load_scenario(path, overrides))


def _files(folder):
    return (folder / "samples.csv").read_text(), (folder / "stats.json").read_text()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study run in this process, one sample at a time."""
    out = tmp_path_factory.mktemp("mc-reference")
    outcome = run_study(_study(), _model(), out, batch=1)
    assert not outcome.interrupted and len(outcome.rows) == 6
    return out


def test_rows_hold_the_summary_quantities_of_each_sample(reference):
    header, rows, dropped = read_rows(reference / "samples.csv")
    assert dropped == 0 and header[:2] == ["sample", "seed"] and tuple(header[2:-1]) == QUANTITIES and header[-1] == "check"
    assert [int(r[0]) for r in rows] == list(range(6)) and {r[1] for r in rows} == {"7"}
    daf = [float(r[header.index("daf")]) for r in rows]
    assert len(set(daf)) == 6  # every sample its own rail


@pytest.mark.parametrize("workers, batch", [(1, 4), (2, 1)])
def test_rows_do_not_depend_on_workers_or_batch(reference, tmp_path, workers, batch):
    run_study(_study(), _model(), tmp_path, workers=workers, batch=batch)
    assert _files(tmp_path) == _files(reference)


def test_rows_on_a_dask_cluster_equal_the_local_ones(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_study(_study(), _model(), tmp_path, batch=2, scheduler=cluster.scheduler_address)
    assert _files(tmp_path) == _files(reference)


DIP = "irregularity.dipped_joints=[{x = 12.5, depth = 0.002, length = 1.0}]"


@pytest.mark.parametrize("defects", [False, True], ids=["smooth", "with a dipped joint"])
def test_zero_amplitude_samples_equal_the_deterministic_run(tmp_path, defects):
    """Samples of a zero-amplitude random rail are the deterministic run — with a local defect
    too, which every sample keeps beside its own profile."""
    overrides = SHORT + ("irregularity.scale=0",) + ((DIP,) if defects else ())
    outcome = run_study(_study(samples=3, overrides=overrides), _model(overrides), tmp_path, batch=3)
    table = tomllib.loads(open(PATH, encoding="utf-8").read())
    table["irregularity"] = {"kind": "none"}
    if defects:
        table["irregularity"]["dipped_joints"] = [{"x": 12.5, "depth": 0.002, "length": 1.0}]
    table["solver"]["duration"] = 1.0
    summary = run(build(scenario_from_dict(table))).summary
    for k in range(3):
        row = outcome.rows[k]
        for key in QUANTITIES:
            expected = summary[key]
            if isinstance(expected, bool):
                assert row[key] == ("true" if expected else "false"), key
            elif expected is None:
                assert row[key] == "", key
            else:
                # the study runs the kernel compiled for samples on threads of their own, `run`
                # the one for a lone sample: the same arithmetic, ordered differently by the
                # compiler; each step's solve is exact to the PCG tolerance (1e-10 of its
                # increment), so 1e-9 bounds the difference (measured 2.4e-12 on the DAF)
                assert float(row[key]) == pytest.approx(expected, rel=1e-9, abs=1e-13), key


def test_statistics_match_numpy_on_the_same_rows(reference):
    import json

    stats = json.loads((reference / "stats.json").read_text())
    header, rows, _ = read_rows(reference / "samples.csv")
    for name in ("daf", "midspan_acceleration_max_abs", "contact_force_min"):
        values = np.array([float(r[header.index(name)]) for r in rows])
        s = stats[name]
        assert s["count"] == 6
        assert s["mean"] == pytest.approx(np.mean(values), rel=1e-14)
        assert s["std"] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
        for p in (5, 50, 95, 99):
            assert s[f"p{p}"] == pytest.approx(np.percentile(values, p), rel=1e-14)
            low, high = s[f"p{p}_ci"]
            assert values.min() <= low <= high <= values.max()
    separated = sum(r[header.index("separated")] == "true" for r in rows)
    assert stats["separated"]["successes"] == separated and stats["separated"]["count"] == 6


def test_bootstrap_interval_of_the_mean_matches_normal_theory():
    """For 400 normal values the bootstrap interval of the mean is x̄ ± 1.96 s/√n to a few %."""
    values = np.random.default_rng(3).normal(2.0, 0.5, 400)
    s = describe(values, resamples=4000, seed=1)
    half = 1.959964 * np.std(values, ddof=1) / math.sqrt(400)
    low, high = s["mean_ci"]
    assert 0.5 * (high - low) == pytest.approx(half, rel=0.06)
    assert 0.5 * (high + low) == pytest.approx(np.mean(values), abs=0.1 * half)


def test_separation_interval_is_clopper_pearson():
    # closed forms at the ends: 0 of n has upper bound 1 - (α/2)^(1/n); n of n the mirror
    none = proportion(0, 20)
    assert none["probability"] == 0.0 and none["ci"][0] == 0.0
    assert none["ci"][1] == pytest.approx(1.0 - 0.025 ** (1 / 20), rel=1e-10)
    every = proportion(20, 20)
    assert every["ci"] == [pytest.approx(0.025 ** (1 / 20), rel=1e-10), 1.0]
    # inside: the bounds are where the binomial tails hold α/2 (Clopper & Pearson's definition)
    from scipy.stats import binom

    low, high = proportion(5, 20)["ci"]
    assert binom.sf(4, 20, low) == pytest.approx(0.025, rel=1e-9)
    assert binom.cdf(5, 20, high) == pytest.approx(0.025, rel=1e-9)


LINEAR_SCENARIO = """
name = "wheel on a random rigid rail"
speed = 10.0
[bridge]
spans = [25.0]
E = 2.87e9
I = 2.9
mass_per_length = 2303.0
elements_per_span = 10
[track]
approach = 30.0
exit = 5.0
[[vehicles]]
{vehicle}
position = -20.0            # at x = 0 (the support: a rigid point) at the end of the run
[irregularity]
kind = "psd"
psd = "fra-5"
wavelength_min = 2.0
wavelength_max = 60.0
terms = 400
seed = 11
[solver]
dt = 0.001
duration = 2.0
"""


@pytest.mark.parametrize("vehicle", [
    'type = "moving_force"\nforce = 56400.0',
    # Hertzian spring of 1e9 N/m under 5.75 t: 66 Hz, far above the 5 Hz the 2 m waves give at 10 m/s
    'type = "sprung_mass"\nmass = 5750.0\ncontact_stiffness = 1.0e9',
], ids=["moving_force", "sprung_mass"])
def test_wheel_displacement_spread_converges_to_the_profile_std(tmp_path, vehicle):
    """A wheel on rigid rail at low speed follows the rail: across samples, its displacement at
    the end has the profile's standard deviation, σ² = ∫ S dΩ over the band (scipy quad)."""
    from scipy.integrate import quad

    path = tmp_path / "linear.toml"
    path.write_text(LINEAR_SCENARIO.format(vehicle=vehicle))
    model = build(load_scenario(path))
    run_study(_study(samples=200, seed=11, overrides=(), path=str(path)), model, tmp_path / "out",
              batch=8)
    psd = psd_model("fra-5")
    variance, _ = quad(lambda w: float(psd(np.array([w]))[0]), 2 * np.pi / 60.0, 2 * np.pi / 2.0, limit=200)
    import json

    stats = json.loads((tmp_path / "out" / "stats.json").read_text())["wheel_displacement_final"]
    low, high = stats["std_ci"]
    assert stats["count"] == 200
    print(f"std {stats['std']:.6g} (CI {low:.6g} … {high:.6g}) against {math.sqrt(variance):.6g} m")
    assert low <= math.sqrt(variance) <= high, (stats["std"], math.sqrt(variance))
    assert stats["std"] == pytest.approx(math.sqrt(variance), rel=0.15)  # the interval is about ±10 %


def _rows_in(path):
    return len(read_rows(path)[1]) if path.exists() else 0


def _wait_for_rows(proc, path, count, timeout=240.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if _rows_in(path) >= count:
            return
        time.sleep(0.02)


ARGS = ["montecarlo", PATH, "--samples", "30", "--seed", "7", "--batch", "1", "--no-plots", *(f"--set={o}" for o in SHORT)]


@pytest.fixture(scope="module")
def reference_30(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc-30")
    run_study(_study(samples=30), _model(), out, batch=1)
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_study_resumed_gives_the_same_files(reference_30, tmp_path, sig):
    proc = subprocess.Popen(CLI + ARGS + ["--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    _wait_for_rows(proc, tmp_path / "samples.csv", 3)
    assert proc.poll() is None, "the study finished before it could be interrupted"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()[-2000:]
    kept = _rows_in(tmp_path / "samples.csv")
    assert 3 <= kept < 30
    result = CliRunner().invoke(main, ARGS + ["--resume", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert f"this run {30 - kept} in" in result.output
    assert _files(tmp_path) == _files(reference_30)


def test_a_killed_worker_loses_only_its_unfinished_samples(reference_30, tmp_path):
    proc = subprocess.Popen(CLI + ARGS + ["--workers", "2", "--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    _wait_for_rows(proc, tmp_path / "samples.csv", 2)
    workers = pool_workers(proc.pid)
    assert proc.poll() is None and workers, "no pool worker to kill"
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert "worker process died" in err.decode()
    assert _files(tmp_path) == _files(reference_30)


def test_resume_refuses_a_different_study(reference, tmp_path):
    for name in ("samples.csv", "study.json"):
        (tmp_path / name).write_text((reference / name).read_text())
    with pytest.raises(StudyError, match="different study .*seed"):
        run_study(_study(seed=8), _model(), tmp_path, resume=True)
    with pytest.raises(StudyError, match="already holds samples"):
        run_study(_study(), _model(), tmp_path)
    with pytest.raises(StudyError, match="at least 6"):
        run_study(_study(samples=4), _model(), tmp_path, resume=True)


def test_cli_refuses_a_scenario_without_random_track():
    result = CliRunner().invoke(main, ["montecarlo", str(SCENARIOS / "sprung_mass.toml"), "--samples", "3"])
    assert result.exit_code == 2
    assert "sprung_mass.toml: irregularity.kind" in result.output and "psd" in result.output


def test_cli_writes_the_study_and_its_plots(reference, tmp_path):
    result = CliRunner().invoke(main, ["montecarlo", PATH, "--samples", "6", "--seed", "7", "--batch", "3",
                                       *(f"--set={o}" for o in SHORT), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert _files(tmp_path) == _files(reference)
    for name in ("histogram_daf.png", "histogram_contact_unloading_max.png", "running_mean.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert "daf: mean" in result.output and "separation:" in result.output


def test_a_cut_off_last_line_is_dropped_and_rerun(reference, tmp_path):
    """A crash in the middle of an append leaves a line without its end: resume reruns it."""
    text = (reference / "samples.csv").read_text()
    (tmp_path / "samples.csv").write_text(text[:-25])
    (tmp_path / "study.json").write_text((reference / "study.json").read_text())
    outcome = run_study(_study(), _model(), tmp_path, resume=True)
    assert outcome.ran == 1
    assert _files(tmp_path) == _files(reference)
