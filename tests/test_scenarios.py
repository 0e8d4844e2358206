"""Every shipped scenario runs and reproduces its stored summary scalars.

The goldens come from ``scripts/regenerate_goldens.py`` (the same solver on this CPU); they
guard against unintended changes, the validation tests guard the physics.
"""

import json
from pathlib import Path

import pytest
from helpers import SCENARIOS

from tikwrc.config.frame_scenario import load_any_model
from tikwrc.config.model import Model, build
from tikwrc.config.scenario import load_scenario
from tikwrc.output.frame_outputs import run_frame, summary_scalars
from tikwrc.output.runner import run

GOLDENS = json.loads((Path(__file__).parent / "goldens" / "scenarios.json").read_text())


def test_every_shipped_scenario_has_a_golden():
    shipped = {p.stem for p in SCENARIOS.glob("*.toml")}
    assert shipped == set(GOLDENS)


@pytest.mark.parametrize("name", sorted(GOLDENS))
def test_shipped_scenario_reproduces_its_golden(name):
    golden = dict(GOLDENS[name])
    overrides = golden.pop("overrides")
    model = load_any_model(SCENARIOS / f"{name}.toml", overrides)
    if not isinstance(model, Model):  # the 3D crossing (the kernel): its flat summary
        summary = summary_scalars(run_frame(model).summary)
    else:
        summary = run(model).summary
    for key, expected in golden.items():
        if isinstance(expected, float):
            # the PCG tolerance (1e-10 of each step's increment) bounds run-to-run changes
            assert summary[key] == pytest.approx(expected, rel=1e-7, abs=1e-12), key
        else:
            assert summary[key] == expected, key


@pytest.mark.parametrize("name, separates", [("fra_sprung_mass", False), ("bouncing_wheel", True)])
def test_unloading_is_the_force_drop_over_the_static_axle_load(name, separates):
    """The kernel's per-step unloading 1 − F/Q0 against the recorded force minimum, Q0 = m g."""
    model = build(load_scenario(SCENARIOS / f"{name}.toml"))
    summary = run(model).summary
    q0 = 5750.0 * 9.81
    assert model.system.axle_static_load[0] == pytest.approx(q0, rel=1e-12)
    assert summary["contact_unloading_max"] == pytest.approx(1.0 - summary["contact_force_min"] / q0, rel=1e-12)
    assert summary["separated"] is separates
    assert (summary["contact_unloading_max"] == 1.0) is separates
    wheel = summary["wheels"][0]
    assert summary["wheel_displacement_min"] == wheel["displacement_min"] <= wheel["displacement_final"]
