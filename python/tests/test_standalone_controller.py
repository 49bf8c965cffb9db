"""``StandaloneController``: a built-in controller on its own at a fixed rate.

Fed the recorded (t, q, q̇, i) of a short paper run's samples in order, ``command`` returns
bit for bit the input the run applied there (the ``input`` series; nothing saturates without
limits), in each actuation mode. Bad arguments raise InputError.
"""

from __future__ import annotations

import numpy as np
import pytest

import bracing


def _short(actuation: str, form: str) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.actuation = actuation  # type: ignore[assignment]
    sc.simulation.duration = 0.5
    # Zero initial currents: the run then calls the controller at the samples only.
    sc.initial.current = "zero"
    assert isinstance(sc.controller, bracing.BracingSpec)
    sc.controller.form = form  # type: ignore[assignment]
    if form == "priority":
        sc.controller.feedforward = "full"
    return sc


@pytest.mark.parametrize(
    ("actuation", "form"), [("current", "paper"), ("torque", "priority"), ("voltage", "paper")]
)
def test_commands_equal_the_inputs_a_run_applies(actuation: str, form: str) -> None:
    sc = _short(actuation, form)
    r = sc.run()
    ctrl = sc.standalone_controller()
    voltage = actuation == "voltage"
    commands = np.array(
        [
            ctrl.command(t, q, qd, i if voltage else None)
            for t, q, qd, i in zip(r.t, r.q, r.qd, r.current, strict=True)
        ]
    )
    assert commands.shape == r.input.shape and len(r.t) > 50
    np.testing.assert_array_equal(commands, r.input)
    # Negative control: a fresh controller at the first state but a later time differs.
    assert isinstance(sc.controller, bracing.BracingSpec)
    fresh = bracing.StandaloneController(sc.braced_system(), sc.controller)
    assert not np.array_equal(fresh.command(r.t[40], r.q[0], r.qd[0]), r.input[0])


def test_bad_input_raises_input_error() -> None:
    sc = bracing.Scenario.paper()
    ctrl = sc.standalone_controller()
    q = np.asarray(sc.initial.q, dtype=float)
    qd = np.zeros(4)
    assert ctrl.command(0.0, q, qd).shape == (4,)
    with pytest.raises(bracing.InputError, match="q"):
        ctrl.command(0.0, q[:3], qd)
    bad = qd.copy()
    bad[1] = np.nan
    with pytest.raises(bracing.InputError, match=r"qd\[1\]"):
        ctrl.command(0.0, q, bad)
    with pytest.raises(bracing.InputError, match="t"):
        ctrl.command(float("inf"), q, qd)
    with pytest.raises(bracing.InputError, match="current"):
        ctrl.command(0.0, q, qd, np.zeros(5))
    with pytest.raises(bracing.InputError):
        bracing.StandaloneController(sc.braced_system(), {"type": "constant", "u": [1.0]})
    with_model = sc.copy()
    with_model.controller_model = bracing.ControllerModel(mass_scale=1.1)
    with pytest.raises(bracing.InputError, match="controller model"):
        with_model.standalone_controller()
    assert "StandaloneController" in repr(ctrl) and ctrl.system.dof == 4
