"""Controller phases (approach, touch-down, ramp, task, ramp down, release) and passive
contacts from Python: the scenario file, the generated phase classes, and a ramp that the
braced force follows exactly at the samples (bilateral contact on the table)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

import bracing

SCENARIO = ROOT / "scenarios" / "approach_brace_release.toml"


def test_scenario_file_has_its_phases() -> None:
    sc = bracing.Scenario.from_file(SCENARIO)
    ctl = sc.controller
    assert isinstance(ctl, bracing.BracingSpec)
    kinds = [type(p).__name__ for p in ctl.phases]
    assert kinds == [
        "ApproachPhase",
        "TouchDownPhase",
        "RampPhase",
        "TaskPhase",
        "RampDownPhase",
        "ReleasePhase",
    ]
    assert sc == bracing.Scenario.from_toml(sc.to_toml())


def test_ramp_is_exact_at_the_samples() -> None:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = 1.5
    ctl = sc.controller
    assert isinstance(ctl, bracing.BracingSpec)
    ctl.form = "priority"
    ctl.phases = [
        bracing.TouchDownPhase(0.2, force=[4.0]),
        bracing.RampPhase(1.0, profile="linear"),
    ]
    r = sc.run()
    t = np.asarray(r.t)
    expected = np.where(t < 0.2 - 1e-9, 4.0, 4.0 + 26.0 * np.clip(t - 0.2, 0.0, 1.0))
    np.testing.assert_allclose(r.f_n[:, 0], expected, rtol=0, atol=1e-9)
    phase = np.asarray(r.telemetry["phase"])
    np.testing.assert_array_equal(phase, np.where(t < 0.2 - 1e-9, 0.0, 1.0))
    np.testing.assert_array_equal(r.telemetry["force_on_elbow_on_table"], np.ones(len(t)))


def test_bad_phase_is_a_clear_error() -> None:
    sc = bracing.Scenario.paper()
    ctl = sc.controller
    assert isinstance(ctl, bracing.BracingSpec)
    ctl.phases = [bracing.TaskPhase(1.0), bracing.RampPhase(0.0)]
    with pytest.raises(ValueError, match=r"controller\.phases\[1\]\.duration"):
        sc.run()
