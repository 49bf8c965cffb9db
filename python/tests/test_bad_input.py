"""Bad input to the braced system, scenarios and runs raises the documented exceptions with
helpful messages (the Model's own checks are in test_errors.py); nothing panics."""

from __future__ import annotations

import json
import pathlib
import pickle
import re
from typing import Any

import numpy as np
import pytest
from conftest import MODEL_FILES

import bracing

Q = bracing.PAPER_INITIAL_Q
Z = np.zeros(4)


@pytest.fixture(scope="module")
def system() -> bracing.BracedSystem:
    contact = bracing.ContactSpec("elbow", bracing.Plane(), friction=0.1, name="elbow_on_table")
    return bracing.BracedSystem(bracing.Model.paper_arm(), [contact], "voltage")


# ---- arrays -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda s, bad: s.forward_dynamics(bad, Z, Z, Z), "q"),
        (lambda s, bad: s.forward_dynamics(Q, bad, Z, Z), "qd"),
        (lambda s, bad: s.forward_dynamics(Q, Z, bad, Z), "u"),
        (lambda s, bad: s.forward_dynamics(Q, Z, Z, bad), "current"),
        (lambda s, bad: s.reaction_coefficients(Q, bad), "qd"),
        (lambda s, bad: s.augmented_matrix(Q, Z, bad), "u"),
        (lambda s, bad: s.constrained_map(bad, Z), "q"),
        (lambda s, bad: s.contact_jacobian(bad), "q"),
        (lambda s, bad: s.terms(Q, bad), "qd"),
    ],
)
@pytest.mark.parametrize(
    ("bad", "shape"), [(np.zeros(3), "(3,)"), (np.zeros((4, 1)), "(4, 1)"), (0.5, "()")]
)
def test_wrong_shapes_name_the_argument(
    system: bracing.BracedSystem, call: Any, argument: str, bad: Any, shape: str
) -> None:
    pattern = rf"^{argument} must be a 1-D array of shape \(4,\), got shape {re.escape(shape)}$"
    with pytest.raises(bracing.InputError, match=pattern):
        call(system, bad)


@pytest.mark.parametrize("dtype", ["int32", "int64", "float32", "uint8", ">f8"])
def test_integer_and_float32_arrays_are_converted(system: bracing.BracedSystem, dtype: str) -> None:
    q = np.array([1, 2, 3, 1])  # representable in every dtype below
    qd = np.array([0, 1, 0, 0])
    expected = system.forward_dynamics(q.astype(float), qd.astype(float), Z, Z)
    got = system.forward_dynamics(q.astype(dtype), qd.astype(dtype), [0, 0, 0, 0], Z)
    np.testing.assert_array_equal(got.qdd, expected.qdd)
    np.testing.assert_array_equal(got.f_n, expected.f_n)
    a, _ = system.reaction_coefficients(q.astype(dtype), qd.tolist())
    np.testing.assert_array_equal(a, system.reaction_coefficients(q.astype(float), qd)[0])


@pytest.mark.parametrize(("value", "text"), [(np.nan, "NaN"), (np.inf, "inf")])
def test_non_finite_entries(system: bracing.BracedSystem, value: float, text: str) -> None:
    bad = Z.copy()
    bad[1] = value
    with pytest.raises(bracing.InputError, match=rf"^qd\[1\] is not finite \({text}\)$") as e:
        system.forward_dynamics(Q, bad, Z, Z)
    assert e.value.argument == "qd"
    with pytest.raises(bracing.InputError, match=r"^u\[1\] is not finite"):
        system.forward_dynamics(Q, Z, bad, Z)
    with pytest.raises(bracing.InputError, match=r"^current\[1\] is not finite"):
        system.forward_dynamics(Q, Z, Z, bad)
    with pytest.raises(bracing.InputError, match=r"^q\[1\] is not finite"):
        system.contact_jacobian(bad)
    with pytest.raises(bracing.InputError, match=r"^t must be finite"):
        system.control(bracing.GravityCompensation(), float(value), Q, Z)


def test_non_numeric_dtypes(system: bracing.BracedSystem) -> None:
    with pytest.raises(bracing.InputError, match=r"^u must be .* real numbers .*got dtype bool$"):
        system.forward_dynamics(Q, Z, np.ones(4, dtype=bool), Z)
    with pytest.raises(bracing.InputError, match="cannot convert list"):
        system.forward_dynamics(Q, Z, [1.0, [2.0], 3.0, 4.0], Z)  # type: ignore[arg-type]


def test_voltage_mode_needs_the_current(system: bracing.BracedSystem) -> None:
    with pytest.raises(bracing.InputError, match="voltage actuation needs the motor current"):
        system.forward_dynamics(Q, Z, Z)
    # Inspection and control default it to zero.
    assert system.augmented_matrix(Q, Z)[0].shape == (9, 9)


# ---- building a system --------------------------------------------------------------------


def test_bad_systems() -> None:
    model = bracing.Model.paper_arm()
    plane = bracing.ContactSpec("elbow", bracing.Plane())
    on = bracing.ContactSpec  # (short lines in the table below)
    settings = bracing.SystemSettings
    volts: Any = "volts"
    lu: Any = "lu"
    cases: list[tuple[Any, type[Exception], str]] = [
        (lambda: bracing.BracedSystem(model, [plane], volts), bracing.InputError,
         r'^actuation: unknown variant `volts`, expected one of `torque`, `current`, `voltage`$'),
        (lambda: bracing.BracedSystem(model, [plane], settings={"solver": lu}), bracing.InputError,
         "settings.solver: unknown variant `lu`, expected `structured` or `general`"),
        (lambda: bracing.BracedSystem(model, plane), bracing.InputError,  # type: ignore[arg-type]
         "got a single contact; wrap it in a list"),
        (lambda: bracing.BracedSystem(model, [on("knee", bracing.Plane())]), bracing.ModelError,
         r'^unknown point "knee"; the model defines \["elbow", "hand"\]$'),
        (lambda: bracing.BracedSystem(model, [on("elbow", bracing.Plane(), friction=-1.0)]),
         bracing.InputError, r'^invalid contact "elbow" friction: must be finite and non-negative'),
        (lambda: bracing.BracedSystem(model, [on("elbow", bracing.Plane(normal=(0, 0, 0)))]),
         bracing.InputError, "plane normal must be non-zero"),
        (lambda: bracing.BracedSystem(model, [on("hand", bracing.Sphere((0, 0, 0), 0.0))]),
         bracing.InputError, "sphere radius must be positive"),
        (lambda: bracing.BracedSystem(model, [plane, plane]), bracing.InputError,
         "duplicate contact name"),
        (lambda: bracing.BracedSystem(model, [{"point": "elbow"}]), bracing.InputError,
         r"^contacts\[0\]: missing field `surface`"),
        (lambda: bracing.BracedSystem(model, [{"point": "elbow", "colour": 1}]), bracing.InputError,
         r"^contacts\[0\]\.colour: unknown field `colour`"),
        (lambda: bracing.BracedSystem(model, [plane], None, settings(friction_regularization=0.0)),
         bracing.InputError, "friction_regularization: must be positive"),
        (lambda: bracing.BracedSystem(model, [plane], None, settings(baumgarte=(-1.0, 0.0))),
         bracing.InputError,
         "baumgarte: gains must be finite and non-negative"),
        (lambda: bracing.BracedSystem(bracing.Model.from_file(MODEL_FILES["tree"]), [], "current"),
         bracing.InputError, "current actuation needs a motor on every joint; joint 0"),
        (lambda: bracing.BracedSystem("paper_arm", [plane]), TypeError, "Model"),  # type: ignore[arg-type]
    ]  # fmt: skip
    for call, cls, pattern in cases:
        with pytest.raises(cls, match=pattern):
            call()


def test_control_with_settings_that_do_not_fit() -> None:
    system = bracing.Scenario.paper().braced_system()
    ctrl = bracing.BracingSpec(force_target=[1.0, 2.0], tasks=[])
    with pytest.raises(bracing.InputError, match=r"controller\.force_target has length 2"):
        system.control(ctrl, 0.0, Q, Z)
    task = bracing.TaskSpec("knee", 1.0, 1.0, bracing.Constant((0, 0, 0)))
    ctrl = bracing.BracingSpec(form="priority", force_target=[1.0], tasks=[task])
    with pytest.raises(bracing.ModelError, match='unknown point "knee"'):
        system.control(ctrl, 0.0, Q, Z)
    with pytest.raises(bracing.InputError, match="paper form takes exactly two tasks"):
        system.control(bracing.BracingSpec(force_target=[1.0], tasks=[]), 0.0, Q, Z)
    with pytest.raises(bracing.InputError, match=r"controller\.u has length 2, expected 4"):
        system.control(bracing.ConstantInput([1.0, 2.0]), 0.0, Q, Z)
    with pytest.raises(bracing.InputError, match=r"^controller\.type: unknown variant `pid`"):
        system.control({"type": "pid"}, 0.0, Q, Z)


# ---- Painlevé -----------------------------------------------------------------------------


def test_painleve_inconsistent_states_raise_contact_errors() -> None:
    """With K = 20 the contact matrix m_c = J_c M̃⁻¹ (J_c − K J_t)ᵀ changes sign with the
    sliding direction; a seeded search finds states where it is negative."""
    contact = bracing.ContactSpec(
        "elbow", bracing.Plane(), friction=20.0, name="elbow_on_table", bilateral=True
    )
    settings = bracing.SystemSettings(friction_model="regularized")
    system = bracing.BracedSystem(bracing.Model.paper_arm(), [contact], "torque", settings)
    rng = np.random.default_rng(20)
    inconsistent = []
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 4)
        q[0] = rng.uniform(-0.45 * np.pi, -0.05 * np.pi)
        q[1] = np.pi - 2.0 * q[0]  # the elbow on the plane
        qd = rng.uniform(-1.5, 1.5, 4)
        try:
            system.reaction_coefficients(q, qd)
        except bracing.ContactError:
            inconsistent.append((q, qd))
    assert len(inconsistent) >= 10, len(inconsistent)
    pattern = (
        r'^contact "elbow_on_table": m_c\[0,0\] = -\S+ ≤ 0 \(frictionless \S+\) with friction '
        r"K = 20: the rigid contact problem has no consistent solution \(Painlevé\); reduce "
        r"the friction$"
    )
    for q, qd in inconsistent:
        for call in (
            system.reaction_coefficients,
            system.terms,
            system.augmented_matrix,
            system.constrained_map,
        ):
            with pytest.raises(bracing.ContactError, match=pattern) as info:
                call(q, qd)
            assert info.value.contact == "elbow_on_table" and info.value.step is None
        with pytest.raises(bracing.ContactError, match=pattern):
            system.forward_dynamics(q, qd, Z)
        # At rest there is no sliding direction and no friction term: consistent.
        system.reaction_coefficients(q, Z)
    # The paper's friction K = 0.1 is consistent at every such state.
    fine = bracing.BracedSystem(
        bracing.Model.paper_arm(), [bracing.ContactSpec("elbow", bracing.Plane(), friction=0.1)]
    )
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 4)
        fine.reaction_coefficients(q, rng.uniform(-1.5, 1.5, 4))


def test_contact_errors_pickle_with_their_attributes() -> None:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = 1.0
    sc.contacts[0].friction = 20.0
    with pytest.raises(bracing.ContactError) as info:
        sc.run()
    clone = pickle.loads(pickle.dumps(info.value))
    assert type(clone) is bracing.ContactError and str(clone) == str(info.value)
    assert clone.contact == "elbow_on_table" and clone.step == info.value.step
    assert isinstance(clone.result, bracing.Result)


def test_unknown_points_in_tasks_at_run() -> None:
    sc = bracing.Scenario.paper()
    assert isinstance(sc.controller, bracing.BracingSpec)
    sc.controller.tasks[1].point = "knee"
    with pytest.raises(bracing.ModelError, match=r'^unknown point "knee"; the model defines'):
        sc.run()


# ---- scenario files -----------------------------------------------------------------------

VALID = bracing.PAPER_SCENARIO_TOML


def test_toml_syntax_error(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "broken.toml"
    text = VALID.replace("[simulation]", "[simulation", 1)
    line = text.splitlines().index("[simulation") + 1
    path.write_text(text)
    pattern = (
        rf"^cannot read scenario from .*broken\.toml at line {line}, column \d+: unclosed table"
    )
    with pytest.raises(bracing.ScenarioError, match=pattern):
        bracing.Scenario.from_file(path)
    assert not issubclass(bracing.ScenarioError, ValueError)


def test_wrong_type_names_the_field_and_line(tmp_path: pathlib.Path) -> None:
    text = VALID.replace("dt = 0.005 ", 'dt = "fast" ', 1)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("dt = "))
    with pytest.raises(
        bracing.ScenarioError,
        match=rf"at line {line}, column \d+: simulation\.dt: invalid type: string",
    ):
        bracing.Scenario.from_toml(text)
    # Inside the tagged controller table: the full path, the value's line.
    text = VALID.replace("kp = 300.0", "kp = [300.0]", 1)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("kp = [300.0]"))
    pattern = (
        rf"at line {line}, column \d+: controller\.tasks\[0\]\.kp: invalid type: sequence, "
        "expected f64"
    )
    with pytest.raises(bracing.ScenarioError, match=pattern):
        bracing.Scenario.from_toml(text)


def test_unknown_fields_and_variants() -> None:
    with pytest.raises(bracing.ScenarioError, match="unknown field `colour`"):
        bracing.Scenario.from_toml(VALID + '\ncolour = "red"\n')
    with pytest.raises(bracing.ScenarioError, match=r"actuation: unknown variant `volts`"):
        bracing.Scenario.from_toml(VALID.replace('actuation = "current"', 'actuation = "volts"'))
    with pytest.raises(bracing.ScenarioError, match="missing field `controller`"):
        bracing.Scenario.from_json('{"model": "paper_arm", "initial": {"q": [0, 0, 0, 0]}}')
    with pytest.raises(
        bracing.ScenarioError, match=r"^cannot read scenario from <string> at line 1, column 2"
    ):
        bracing.Scenario.from_json("{,}")
    doc = bracing.Scenario.paper().to_dict()
    doc["simulation"]["durration"] = 1.0
    with pytest.raises(bracing.ScenarioError, match="unknown field `durration`"):
        bracing.Scenario.from_dict(doc)
    with pytest.raises(bracing.InputError, match="a scenario document must be a dict"):
        bracing.Scenario.from_dict([])  # type: ignore[arg-type]


def test_scenario_file_access(tmp_path: pathlib.Path) -> None:
    with pytest.raises(bracing.ScenarioError, match=r"^cannot access .*missing\.toml") as info:
        bracing.Scenario.from_file(tmp_path / "missing.toml")
    assert isinstance(info.value.__cause__, FileNotFoundError)
    (tmp_path / "s.yaml").write_text(VALID)
    with pytest.raises(bracing.ScenarioError, match=r"unsupported file format .*s\.yaml"):
        bracing.Scenario.from_file(tmp_path / "s.yaml")
    with pytest.raises(bracing.ScenarioError, match="unsupported file format"):
        bracing.Scenario.paper().save(tmp_path / "s.txt")
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(bracing.ScenarioError, match="cannot access") as info:
        bracing.Scenario.from_file(tmp_path / "dir.json")
    assert isinstance(info.value.__cause__, IsADirectoryError)


def test_model_file_errors_inside_a_scenario(tmp_path: pathlib.Path) -> None:
    (tmp_path / "arm.toml").write_text(
        MODEL_FILES["paper_arm"].read_text().replace("mass = 1.0", "mass = -1.0", 1)
    )
    sc = bracing.Scenario.paper()
    sc.model = "arm.toml"
    sc.save(tmp_path / "sc.json")
    loaded = bracing.Scenario.from_file(tmp_path / "sc.json")
    with pytest.raises(bracing.ModelError, match=r"cannot read model from .*arm\.toml at line \d+"):
        loaded.run()
    doc = json.loads(bracing.Scenario.paper().to_json())
    doc["model"] = {"links": []}
    with pytest.raises(bracing.ModelError, match="at least one link"):
        bracing.Scenario.from_dict(doc)


def test_nan_sneaked_into_a_list() -> None:
    sc = bracing.Scenario.paper()
    sc.initial.q.append(float("nan"))  # lists are not checked on append; the run is
    with pytest.raises(
        bracing.InputError, match="Out of range float values are not JSON compliant"
    ):
        sc.run()


# ---- non-finite numbers, wrong lengths and nested errors in scenario files -----------------

PAPER_TOML = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "paper.toml"


@pytest.mark.parametrize(
    ("old", "new", "path"),
    [
        ("dt = 0.005", "dt = nan", "simulation.dt"),
        ("friction = 0.1", "friction = -inf", "contacts[0].friction"),
        ("kd = 20.0", "kd = inf", "controller.tasks[1].kd"),
        ("kd = 20.0", "kd = 'x'", "controller.tasks[1].kd"),
        ("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 1.0, 99]", "contacts[0].surface.normal"),
    ],
)
def test_scenario_file_errors_name_file_path_and_line(
    tmp_path: pathlib.Path, old: str, new: str, path: str
) -> None:
    text = PAPER_TOML.read_text()
    assert old in text
    text = text.replace(old, new)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if new in t)
    file = tmp_path / "bad.toml"
    file.write_text(text)
    at = rf"at line {line}, column \d+: {re.escape(path)}: "
    with pytest.raises(bracing.ScenarioError, match=rf"bad\.toml {at}"):
        bracing.Scenario.from_file(file)
    with pytest.raises(bracing.ScenarioError, match=at):
        bracing.Scenario.from_toml(text)


# ---- huge values and summary windows --------------------------------------------------------


def test_huge_model_parameters_are_rejected() -> None:
    text = bracing.PAPER_ARM_TOML.replace("mass = 1.0", "mass = 1e308", 1)
    with pytest.raises(bracing.ModelError, match=r"links\[0\]\.inertial\.mass: must be at most"):
        bracing.Model.from_toml(text)
    text = bracing.PAPER_ARM_TOML.replace("gear_ratio = 3.0", "gear_ratio = 1e200", 1)
    with pytest.raises(bracing.ModelError, match=r"motor\.gear_ratio: must be at most"):
        bracing.Model.from_toml(text)


@pytest.mark.parametrize(
    ("position_window", "force_window", "name"),
    [
        (-1.0, -1.0, "position_window"),
        (10.0, float("nan"), "force_window"),
        (0.0, 1.0, "position_window"),
    ],
)
def test_summary_windows_must_be_positive(
    position_window: float, force_window: float, name: str
) -> None:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = 0.05
    result = sc.run()
    with pytest.raises(bracing.InputError, match=rf"{name}.*must be a positive, finite"):
        result.summary(position_window, force_window)


def test_non_finite_outputs_name_the_quantity(system: bracing.BracedSystem) -> None:
    model = bracing.Model.paper_arm()
    with pytest.raises(bracing.BracingError, match=r"^bias forces\[\d\] came out non-finite"):
        model.bias(Q, [1e200] * 4)
    with pytest.raises(bracing.BracingError, match=r"came out non-finite"):
        system.forward_dynamics(Q, [1e200] * 4, Z, Z)
