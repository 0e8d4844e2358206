"""The command line: outputs of ``run``, and one clear message for each kind of bad input."""

import csv
import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner
from helpers import SCENARIOS

from tikwrc.cli import main

SUMMARY_KEYS = {"scenario", "steps", "dt", "midspan_displacement_min", "midspan_displacement_max",
                "midspan_acceleration_max_abs", "static_midspan_displacement", "daf", "contact_force_min",
                "contact_force_max", "separated", "first_separation_time", "wall_time", "spans",
                "cg_iterations_mean", "cg_iterations_max"}


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_run_writes_summary_history_and_plots(tmp_path):
    result = invoke("run", SCENARIOS / "sprung_mass.toml", "--out", tmp_path, "--set", "output.probes=[6.25, 18.75]")
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["steps"] == 200 and summary["dt"] == 0.0045
    assert summary["daf"] == pytest.approx(summary["midspan_displacement_min"] / summary["static_midspan_displacement"])
    assert summary["separated"] is False and summary["first_separation_time"] is None
    assert summary["spans"][0]["midspan_x"] == 12.5
    with open(tmp_path / "history.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "midspan1_displacement", "midspan1_acceleration", "x6.25_displacement", "x6.25_acceleration",
                       "x18.75_displacement", "x18.75_acceleration", "wheel0_displacement", "wheel0_acceleration",
                       "wheel0_contact_force"]
    assert len(rows) == 1 + 201
    assert min(float(r[1]) for r in rows[1:]) == pytest.approx(summary["midspan_displacement_min"], rel=1e-9)
    for png in ("midspan.png", "wheels.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporary files


def test_direct_solver_gives_the_same_summary(tmp_path):
    out = {}
    for solver in ("cg", "direct"):
        result = invoke("run", SCENARIOS / "two_mass.toml", "--out", tmp_path / solver, "--solver", solver, "--no-plots")
        assert result.exit_code == 0, result.output
        out[solver] = json.loads((tmp_path / solver / "summary.json").read_text())
    for key in ("midspan_displacement_min", "daf", "contact_force_min", "contact_force_max"):
        assert out["cg"][key] == pytest.approx(out["direct"][key], rel=1e-9)
    assert out["direct"]["cg_iterations_mean"] is None


def test_scenarios_lists_every_shipped_file():
    result = invoke("scenarios")
    assert result.exit_code == 0
    for path in SCENARIOS.glob("*.toml"):
        assert path.stem in result.output


def test_run_by_shipped_name_and_validate(tmp_path):
    assert invoke("validate", "bouncing_wheel").exit_code == 0
    result = invoke("run", "moving_force", "--out", tmp_path, "--no-plots", "--set", "speed=30")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "summary.json").read_text())["speed"] == 30.0


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


BASE = (SCENARIOS / "sprung_mass.toml").read_text()


@pytest.mark.parametrize("edit, key, words", [
    (lambda s: s.replace("E = 2.87e9", "Ee = 2.87e9"), "bridge.Ee", "unknown key"),
    (lambda s: "colour = 'red'\n" + s, "colour", "unknown key"),
    (lambda s: s + "\nwheel = [0]\n", "output.wheel", "did you mean 'wheels'?"),
    (lambda s: s.replace("E = 2.87e9\n", ""), "bridge.E", "missing"),
    (lambda s: s.replace("speed = 27.78", "speed = 'fast'"), "speed", "expected a number"),
    (lambda s: s.replace("elements_per_span = 40", "elements_per_span = 4.5"), "bridge.elements_per_span",
     "expected an integer"),
    (lambda s: s.replace("mass = 5750.0", "mass = -5750.0"), "vehicles.0.mass", "must be > 0"),
    (lambda s: s.replace("speed = 27.78", "speed = 0"), "speed", "must be > 0"),
    (lambda s: s.replace("contact_stiffness = 1.595e6", "contact_stiffness = 0.0"), "vehicles.0.contact_stiffness",
     "must be > 0"),
    (lambda s: s.replace("spans = [25.0]", "spans = [-25.0]"), "bridge.spans[0]", "must be > 0"),
    (lambda s: s.replace("dt = 0.0045", "dt = 0.0"), "solver.dt", "must be > 0"),
    (lambda s: s.replace("dt = 0.0045", "dt = 2.0"), "solver.dt", "longer than the run"),
    (lambda s: s.replace("position = 0.0", "position = 40.0"), "vehicles.0.position", "never reaches the bridge"),
    (lambda s: s.replace("position = 0.0", "position = -28.0"), "vehicles.0.position", "never reaches the bridge"),
    (lambda s: s.replace("position = 0.0", "position = -35.0").replace("duration = 0.9", "duration = 2.5"),
     "vehicles.0.position", "before the start of the approach rail"),
    (lambda s: s.replace("duration = 0.9", "duration = 5.0"), "track.exit", "past the end of the exit rail"),
    (lambda s: s.replace('type = "sprung_mass"', 'type = "tram"'), "vehicles.0.type", "not one of"),
    (lambda s: s.replace("probes = [6.25]", "probes = [30.0]"), "output.probes[0]", "not on the bridge"),
    (lambda s: s + "\nwheels = [3]\n", "output.wheels[0]", "does not exist"),
    (lambda s: s.replace("[solver]", "[solver]\nbeta = 0.1"), "solver.beta", "unconditionally stable"),
    (lambda s: s.replace("name = ", "name = = "), "", "not valid TOML"),
])
def test_bad_scenarios_stop_with_one_clear_message(tmp_path, edit, key, words):
    path = _scenario(tmp_path, edit(BASE))
    result = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    message = result.output.strip()
    assert message.startswith(f"error: {path}")
    assert f": {key}: " in message or not key
    assert words in message
    assert "Traceback" not in message and len(message.splitlines()) == 1
    assert not (tmp_path / "out").exists()  # nothing was run


@pytest.mark.parametrize("override, words", [
    ("solver.dtt=0.001", "solver.dtt: unknown key"),
    ("vehicles.3.mass=1", "vehicles.3: no item 3"),
    ("vehicles.0.mass=heavy", "vehicles.0.mass: expected a number, got the string 'heavy'"),
    ("speed", "expected KEY=VALUE"),
    ("bridge.spans=[20, 0]", "bridge.spans[1]: must be > 0"),
])
def test_bad_overrides_name_the_override(tmp_path, override, words):
    result = CliRunner().invoke(main, ["run", str(SCENARIOS / "sprung_mass.toml"), "--set", override,
                                       "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "--set" in result.output and words in result.output
    assert "Traceback" not in result.output


def test_missing_file_is_one_line(tmp_path):
    result = CliRunner().invoke(main, ["run", str(tmp_path / "nope.toml")])
    assert result.exit_code == 2 and "no such file" in result.output


def test_gpu_without_a_gpu_is_a_clear_error(tmp_path):
    """A fresh process (one ti.init per process): --arch gpu here, where no GPU exists."""
    import subprocess
    import sys

    code = "from tikwrc.cli import entry; entry()"
    proc = subprocess.run([sys.executable, "-c", code, "run", str(SCENARIOS / "moving_force.toml"), "--arch", "gpu",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    if proc.returncode == 0:
        pytest.skip("this machine has a GPU: the run succeeded on it")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "GPU" in proc.stderr and "Traceback" not in proc.stderr


def test_verbose_run_says_where_the_start_up_time_went(tmp_path):
    result = CliRunner().invoke(main, ["--verbose", "run", "sprung_mass", "--no-plots", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    line = next(text for text in result.output.splitlines() if text.strip().startswith("time:"))
    for phase in ("imports", "build", "Taichi init", "run", "files"):
        assert f"{phase} " in line, line
    seconds = [float(value) for value in re.findall(r"([0-9.]+) s", line)]
    assert abs(sum(seconds[:-1]) - seconds[-1]) <= 0.01 * len(seconds)  # the phases add up to the total
