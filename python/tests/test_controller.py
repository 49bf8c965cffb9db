"""Controllers written in Python: the same trajectory as the built-in ones, what they see, and
their errors."""

from __future__ import annotations

import pickle
import traceback
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import bracing

Vec = npt.NDArray[np.float64]


class PyGravity:
    """τ = g(q), converted to the actuation's input as the built-in GravityCompensation does
    (τ / K_m in current mode; the quasi-static law v = R i_d + K_m q̇ in voltage mode)."""

    def __init__(self) -> None:
        self.desired: Vec | None = None

    def control(self, t: float, state: bracing.ControlState) -> Vec:
        tau = state.gravity
        system = state.system
        if system.actuation == "torque":
            return tau
        self.desired = tau / system.motor_torque_constants
        if system.actuation == "current":
            return self.desired
        return system.resistances * self.desired + system.motor_torque_constants * state.qd

    def desired_current(self) -> Vec | None:
        return self.desired


class PyBracing:
    """The paper's force part and hand task from the state (a, bᵀ, point Jacobians), in
    torque mode: f_n = f_nd exactly at the samples."""

    def __init__(self, target: float) -> None:
        self.target = target
        self.circle = bracing.Circle((0.0, 1.1, 0.6), 0.2, 10.0)

    def control(self, t: float, state: bracing.ControlState) -> Vec:
        a, bt = state.a, state.bT
        b_pinv = bt.T @ np.linalg.inv(bt @ bt.T)
        tau_f = b_pinv @ (a - self.target)
        m1 = np.eye(state.dof) - b_pinv @ bt
        r, v = state.points["hand"], state.point_velocities["hand"]
        jac = state.point_jacobians["hand"][1:]
        rd, vd, _ = self.circle.sample(t)
        dtau = jac.T @ (300.0 * (rd - r)[1:] + 50.0 * (vd - v)[1:])
        out: Vec = tau_f + m1 @ dtau
        return out

    telemetry_names = ("f_nd_elbow_on_table", "hand_error")

    def telemetry(self, state: bracing.ControlState) -> list[float]:
        rd, _, _ = self.circle.sample(state.t)
        return [self.target, float(np.linalg.norm((rd - state.points["hand"])[1:]))]


def gravity_scenario(actuation: Any, controller: Any) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.actuation = actuation
    sc.simulation.duration = 2.0
    sc.simulation.on_pull = "continue"
    sc.controller = controller
    return sc


@pytest.mark.parametrize("actuation", ["torque", "current", "voltage"])
def test_python_gravity_compensation_equals_the_builtin(actuation: str) -> None:
    builtin = gravity_scenario(actuation, bracing.GravityCompensation()).run()
    python = gravity_scenario(actuation, PyGravity()).run()
    for name in ("t", "q", "qd", "current", "input", "tau", "f_n", "f_n_held"):
        a, b = getattr(python, name), getattr(builtin, name)
        scale = max(1.0, float(np.max(np.abs(b))))
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, name
    np.testing.assert_array_equal(python.q, builtin.q)  # in fact bit for bit
    assert python.events == builtin.events


def test_a_python_bracing_controller_sets_the_force() -> None:
    sc = bracing.Scenario.paper()
    sc.actuation = "torque"
    sc.simulation.duration = 3.0
    sc.controller = PyBracing(25.0)
    r = sc.run()
    np.testing.assert_allclose(r.f_n, 25.0, rtol=1e-11)
    np.testing.assert_array_equal(r.telemetry["f_nd_elbow_on_table"], np.full(len(r), 25.0))
    s = r.summary()
    assert s.forces[0].target == 25.0 and s.forces[0].sample_max < 1e-9
    assert [t.point for t in s.tasks] == ["hand"] and s.tasks[0].final_error < 0.05


def test_the_state_a_controller_sees() -> None:
    states: list[bracing.ControlState] = []

    class Recorder:
        def control(self, t: float, state: bracing.ControlState) -> Vec:
            states.append(state)
            return state.gravity / state.system.motor_torque_constants

    sc = gravity_scenario("current", Recorder())
    sc.simulation.sample = "continuous"
    sc.simulation.duration = 0.05
    sc.run()
    assert len(states) == 4 * 10 + 1  # four RK4 stages per step, and the final sample
    system = sc.braced_system()
    model = system.model
    for st in states[::7]:
        q, qd = st.q, st.qd
        assert st.dof == 4 and st.contact_count == 1 and q.shape == (4,) and st.t >= 0.0
        np.testing.assert_array_equal(st.current, st.q * 0.0)
        a, bt = system.reaction_coefficients(q, qd)
        np.testing.assert_array_equal(st.a, a)
        np.testing.assert_array_equal(st.bT, bt)
        terms = system.terms(q, qd)
        np.testing.assert_array_equal(st.mass_matrix, terms.mass_matrix)
        np.testing.assert_array_equal(st.nonlinear_effects, terms.nonlinear_effects)
        np.testing.assert_array_equal(st.contact_jacobian, terms.contact_jacobian)
        np.testing.assert_array_equal(st.contact_force_map, terms.contact_force_map)
        np.testing.assert_allclose(st.gravity, model.gravity_torques(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            st.mass_matrix, model.mass_matrix(q, armature=True), rtol=0, atol=1e-12
        )
        qmap, qdd0 = st.constrained_map
        ref_map, ref_off = system.constrained_map(q, qd)
        np.testing.assert_array_equal(qmap, ref_map)
        np.testing.assert_array_equal(qdd0, ref_off)
        assert list(st.points) == ["elbow", "hand"]
        for name in ("elbow", "hand"):
            for got, expected in [
                (st.points[name], model.point_position(q, name)),
                (st.point_velocities[name], model.point_velocity(q, qd, name)),
                (st.point_jacobians[name], model.point_jacobian(q, name)),
                (st.point_drifts[name], model.point_drift(q, qd, name)),
            ]:
                np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert st.system.actuation == "current"
        assert repr(st).startswith("<bracing.ControlState t=")


def test_exceptions_propagate_unchanged() -> None:
    class Boom(Exception):
        pass

    raised: list[BaseException] = []

    class Failing:
        def control(self, t: float, state: bracing.ControlState) -> Vec:
            if t > 0.1:
                e = Boom(f"failed at t = {t}")
                raised.append(e)
                raise e
            return state.gravity

    sc = gravity_scenario("torque", Failing())
    with pytest.raises(Boom, match=r"failed at t = 0\.105") as info:
        sc.run()
    assert info.value is raised[0] and len(raised) == 1
    frames = [f.name for f in traceback.extract_tb(info.value.__traceback__)]
    assert "control" in frames


def test_exception_in_the_first_call_and_in_telemetry() -> None:
    class Fails:
        def control(self, t: float, state: bracing.ControlState) -> Vec:
            raise KeyError("no")

    sc = gravity_scenario("voltage", Fails())  # the initial current calls it in set-up
    with pytest.raises(KeyError, match="no"):
        sc.run()

    class BadTelemetry(PyGravity):
        telemetry_names = ("x",)

        def telemetry(self, state: bracing.ControlState) -> list[float]:
            if state.t > 0.5:
                raise ZeroDivisionError("telemetry")
            return [1.0]

    with pytest.raises(ZeroDivisionError, match="telemetry"):
        gravity_scenario("torque", BadTelemetry()).run()


def test_bad_controller_output() -> None:
    class Short:
        def control(self, t: float, state: bracing.ControlState) -> list[float]:
            return [0.0, 0.0, 0.0]

    with pytest.raises(
        bracing.InputError,
        match=r"^controller output must be a 1-D array of shape \(4,\), got shape \(3,\)$",
    ):
        gravity_scenario("torque", Short()).run()

    class Text:
        def control(self, t: float, state: bracing.ControlState) -> str:
            return "zero"

    with pytest.raises(bracing.InputError, match="controller output must be a 1-D array"):
        gravity_scenario("torque", Text()).run()

    class NaN:
        def control(self, t: float, state: bracing.ControlState) -> Vec:
            return np.array([0.0, np.nan, 0.0, 0.0]) if t > 0.02 else state.gravity

    with pytest.raises(bracing.SimulationError, match=r"controller output u\[1\]") as info:
        gravity_scenario("torque", NaN()).run()
    assert info.value.step == 5 and info.value.quantity is not None

    class Int32:
        def control(self, t: float, state: bracing.ControlState) -> Vec:
            return np.zeros(4, dtype=np.int32)  # converted as any argument

    assert len(gravity_scenario("torque", Int32()).run()) == 401


def test_python_controllers_cannot_be_written_or_swept() -> None:
    sc = gravity_scenario("torque", PyGravity())
    assert sc.uses_python_controller()
    with pytest.raises(bracing.InputError, match=r"has a Python controller \(PyGravity\)"):
        sc.to_json()
    with pytest.raises(bracing.InputError, match="cannot be written"):
        sc.save("never.toml")
    with pytest.raises(bracing.InputError, match="sweep cannot run"):
        bracing.sweep([sc])
    with pytest.raises(
        bracing.InputError, match=r"or a Python object with a control\(t, state\) method"
    ):
        sc.controller = object()  # type: ignore[assignment]
    assert isinstance(PyGravity(), bracing.Controller)


def test_a_scenario_with_a_python_controller_pickles() -> None:
    sc = gravity_scenario("current", PyGravity())
    clone = pickle.loads(pickle.dumps(sc))
    assert isinstance(clone.controller, PyGravity)
    np.testing.assert_array_equal(clone.run().q, sc.run().q)


def test_telemetry_names_need_a_telemetry_method() -> None:
    class NoMethod(PyGravity):
        telemetry_names = ("x",)

    with pytest.raises(bracing.InputError, match=r"needs a telemetry\(state\) method"):
        gravity_scenario("torque", NoMethod()).run()
