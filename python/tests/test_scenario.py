"""Scenarios: the paper scenario, files and documents, defaults that agree with the core,
mutation through nested objects, checks on assignment, pickling, trajectories."""

from __future__ import annotations

import copy
import json
import pathlib
import pickle
import shutil
from typing import Any

import numpy as np
import pytest
from conftest import MODEL_FILES, ROOT

import bracing
from bracing import _bracing

PAPER_FILE = ROOT / "scenarios" / "paper.toml"


def paper() -> bracing.Scenario:
    return bracing.Scenario.paper()


def bracing_controller(sc: bracing.Scenario) -> bracing.BracingSpec:
    assert isinstance(sc.controller, bracing.BracingSpec)
    return sc.controller


# ---- the paper scenario and its files -------------------------------------------------------


def test_paper_scenario_everywhere_is_the_same() -> None:
    sc = paper()
    assert sc == bracing.Scenario.from_toml(bracing.PAPER_SCENARIO_TOML)
    assert sc == bracing.Scenario.from_file(PAPER_FILE)
    assert PAPER_FILE.read_text() == bracing.PAPER_SCENARIO_TOML
    assert sc.name == "paper" and sc.actuation == "current" and sc.model == "paper_arm"
    assert (
        sc.simulation.dt == 0.005 and sc.simulation.duration == 20.0 and sc.system.baumgarte is None
    )
    np.testing.assert_array_equal(sc.initial.q, bracing.PAPER_INITIAL_Q)
    assert sc.contacts == [
        bracing.ContactSpec(
            "elbow", bracing.Plane(), friction=0.1, name="elbow_on_table", bilateral=True
        )
    ]
    c = bracing_controller(sc)
    assert c.form == "paper" and c.force_target == [30.0]
    hand, elbow = c.tasks
    assert (hand.point, hand.kp, hand.kd) == ("hand", 300.0, 50.0)
    assert hand.trajectory == bracing.Circle((0.0, 1.1, 0.6), 0.2, 10.0)
    assert (elbow.point, elbow.kp, elbow.kd, elbow.axes) == ("elbow", 100.0, 20.0, [(0, 1, 0)])
    assert c.voltage_law == bracing.Compensated(current_gain=10.0)


def test_to_dict_is_the_cores_canonical_form() -> None:
    """Reading the core's form into Python objects and writing it again loses nothing."""
    canonical = json.loads(_bracing._paper_scenario_json())
    assert paper().to_dict() == canonical
    for path in (PAPER_FILE,):
        text, _ = _bracing._scenario_load(path)
        assert bracing.Scenario.from_file(path).to_dict() == json.loads(text)


def test_round_trips(tmp_path: pathlib.Path) -> None:
    sc = paper()
    sc.system.baumgarte = (40.0, 400.0)
    sc.initial.current = [0.1, 0.2, 0.3, 0.4]
    sphere = bracing.Sphere((0, 1, 0.5), 0.3, inside=True)
    sc.contacts.append(bracing.ContactSpec("hand", sphere, friction=0.05))
    bracing_controller(sc).force_target.append(0.0)
    bracing_controller(sc).tasks[0].trajectory = bracing.Sampled(
        [0.0, 1.0, 2.0], [(0, 1, 0.5), (0, 1.1, 0.6), (0, 1.0, 0.7)], interpolation="linear"
    )
    bracing_controller(sc).tasks[1].trajectory = bracing.Line(
        (0, 0.5, 0), (0, 0.6, 0), 2.0, start=1.0, profile="linear"
    )
    assert bracing.Scenario.from_json(sc.to_json()) == sc
    assert bracing.Scenario.from_toml(sc.to_toml()) == sc
    assert bracing.Scenario.from_dict(sc.to_dict()) == sc
    for name in ("a.toml", "b.json", "sub/c.TOML"):
        sc.save(tmp_path / name)
        loaded = bracing.Scenario.from_file(tmp_path / name)
        assert loaded == sc and loaded.base_dir == (tmp_path / name).parent
    json_text = sc.to_json()
    assert json_text.startswith("{\n") and '"baumgarte"' in json_text
    assert "[system.baumgarte]" in sc.to_toml() or "baumgarte = {" in sc.to_toml()


def test_python_defaults_agree_with_the_core() -> None:
    """A document that leaves out every optional field, completed by the core, equals the
    Python objects built with their defaults."""
    minimal = {
        "model": "paper_arm",
        "initial": {"q": [0.0, 0.1, 0.2, 0.3]},
        "contacts": [
            {"point": "elbow", "surface": {"type": "plane", "normal": [0.0, 0.0, 1.0]}},
            {"point": "hand", "surface": {"type": "sphere", "center": [0, 1, 0], "radius": 1}},
        ],
        "controller": {
            "type": "bracing",
            "force_target": [1.0, 2.0],
            "tasks": [
                {"point": "hand", "kp": 1.0, "kd": 2.0, "trajectory": t}
                for t in (
                    {"type": "constant", "position": [0, 1, 0]},
                    {"type": "circle", "center": [0, 1, 0], "radius": 0.1, "period": 2.0},
                    {"type": "line", "from": [0, 1, 0], "to": [0, 1, 1], "duration": 1.0},
                    {"type": "sampled", "t": [0, 1], "positions": [[0, 1, 0], [0, 1, 1]]},
                )
            ],
        },
    }
    expected = bracing.Scenario(
        "paper_arm",
        bracing.InitialState([0.0, 0.1, 0.2, 0.3]),
        contacts=[
            bracing.ContactSpec("elbow", bracing.Plane()),
            bracing.ContactSpec("hand", bracing.Sphere((0, 1, 0), 1.0)),
        ],
        controller=bracing.BracingSpec(
            force_target=[1.0, 2.0],
            tasks=[
                bracing.TaskSpec("hand", 1.0, 2.0, bracing.Constant((0, 1, 0))),
                bracing.TaskSpec("hand", 1.0, 2.0, bracing.Circle((0, 1, 0), 0.1, 2.0)),
                bracing.TaskSpec("hand", 1.0, 2.0, bracing.Line((0, 1, 0), (0, 1, 1), 1.0)),
                bracing.TaskSpec("hand", 1.0, 2.0, bracing.Sampled([0, 1], [(0, 1, 0), (0, 1, 1)])),
            ],
        ),
    )
    assert bracing.Scenario.from_dict(minimal) == expected
    for controller in (
        {"type": "gravity_compensation"},
        {"type": "constant", "u": [0.0] * 4},
    ):
        doc = dict(minimal, controller=controller)
        python = bracing.GravityCompensation() if len(controller) == 1 else None
        parsed = bracing.Scenario.from_dict(doc).controller
        if python is not None:
            assert parsed == python
        else:
            assert parsed == bracing.ConstantInput([0.0] * 4)


# ---- mutation -----------------------------------------------------------------------------


def test_nested_mutation_is_what_runs() -> None:
    sc = paper()
    sc.actuation = "voltage"
    sc.simulation.dt = 0.001
    sc.simulation.duration = 0.2
    bracing_controller(sc).form = "priority"
    bracing_controller(sc).tasks[0].kp = 200
    sc.contacts[0].friction = 0.0
    sc.system.baumgarte = (40, 400)
    text = bracing.PAPER_SCENARIO_TOML
    for old, new in [
        ('actuation = "current"', 'actuation = "voltage"'),
        ("dt = 0.005 ", "dt = 0.001 "),
        ("duration = 20.0 ", "duration = 0.2 "),
        ('form = "paper" ', 'form = "priority" '),
        ("kp = 300.0", "kp = 200.0"),
        ("friction = 0.1 ", "friction = 0.0 "),
        ('solver = "structured"', 'solver = "structured"\nbaumgarte = { alpha = 40, beta = 400 }'),
    ]:
        assert old in text, old
        text = text.replace(old, new)
    edited = bracing.Scenario.from_toml(text)
    assert sc == edited
    stored: Any = sc.system.baumgarte
    assert stored == bracing.Baumgarte(40.0, 400.0)
    assert type(stored.alpha) is float and type(stored.beta) is float
    a, b = sc.run(), edited.run()
    np.testing.assert_array_equal(a.q, b.q)
    assert a.info["actuation"] == "voltage" and a.info["baumgarte"] == [40.0, 400.0]
    assert a.info["dt"] == 0.001 and a.info["friction"] == [0.0]
    assert len(a) == 201


def test_assignment_checks_and_normalizes() -> None:
    # Typed as Any: the values below are converted at runtime, beyond what the annotations say.
    sc: Any = paper()
    sc.initial.q = np.array([0, 1, 2, 3], dtype=np.int32)
    assert sc.initial.q == [0.0, 1.0, 2.0, 3.0] and all(type(v) is float for v in sc.initial.q)
    sc.simulation.dt = np.float32(0.5)
    assert type(sc.simulation.dt) is float and sc.simulation.dt == 0.5
    sc.contacts[0].surface.normal = np.array([0, 0, 2])
    assert sc.contacts[0].surface.normal == (0.0, 0.0, 2.0)
    sc.model = pathlib.Path("models/paper_arm.toml")
    assert sc.model == "models/paper_arm.toml"
    c = sc.controller
    c.voltage_law = "predictive"
    assert c.voltage_law == bracing.Predictive()
    c.damping = (0.1, 0.2)
    assert c.damping == bracing.DampedLeastSquares(lambda_max=0.1, threshold=0.2)
    c.tasks[0].axes = [[0, 1, 0]]
    assert c.tasks[0].axes == [(0.0, 1.0, 0.0)]
    sc.initial.current = "zero"
    sc.initial.current = np.zeros(4)
    assert sc.initial.current == [0.0] * 4

    cases: list[tuple[Any, str, Any, str]] = [
        (
            sc.simulation,
            "dt",
            "fast",
            r"^SimulationSettings\.dt must be a real number, got 'fast'$",
        ),
        (sc.simulation, "dt", float("nan"), r"^SimulationSettings\.dt must be finite, got nan$"),
        (sc.simulation, "dt", True, "must be a real number"),
        (sc, "actuation", "volt", r"^Scenario\.actuation must be one of 'torque', 'current'"),
        (sc.system, "baumgarte", 40.0, r"^SystemSettings\.baumgarte must be a Baumgarte or a dict"),
        (sc.system, "baumgarte", (1.0,), r"^SystemSettings\.baumgarte: .*missing 1 required"),
        (sc.initial, "q", [[0.0, 1.0]], r"shape \(n,\), got shape \(1, 2\)"),
        (sc.initial, "q", ["a"], "of real numbers, got dtype <U1"),
        (sc.initial, "current", "max", 'must be "controller", "zero" or currents'),
        (sc, "contacts", sc.contacts[0], "must be a list"),
        (sc, "contacts", [1], r"contacts\[0\] must be a ContactSpec or a dict"),
        (
            sc,
            "controller",
            3,
            r"must be a ControllerSpec \(ConstantInput, GravityCompensation, Bra",
        ),
        (sc, "model", 3, 'must be "paper_arm", a model file path or a bracing.Model'),
        (sc.contacts[0].surface, "normal", [0, 1], r"^Plane\.normal must be an array of shape"),
        (sc.contacts[0], "point", None, r"^ContactSpec\.point must be a str"),
        (sc.contacts[0], "surface", {"type": "cone"}, r"must be a SurfaceSpec \(Plane, Sphere\)"),
        (c, "form", "literal", "must be one of 'paper', 'priority', 'inverse_dynamics'"),
        (c, "tasks", c.tasks[0], r"BracingSpec\.tasks must be a list"),
        (c, "voltage_law", "fast", r"'law' one of \['quasi_static', 'compensated', 'predictive'\]"),
        (c, "voltage_law", "compensated", r"Compensated needs its fields, not only 'compensated'"),
        (
            c.tasks[0],
            "trajectory",
            (0, 1, 0),
            r"TrajectorySpec \(Constant, Circle, Line, Sampled\)",
        ),
        (c.tasks[0], "kp", "1", r"^TaskSpec\.kp must be a real number"),
    ]
    for obj, attr, value, pattern in cases:
        with pytest.raises(bracing.InputError, match=pattern):
            setattr(obj, attr, value)
    with pytest.raises(AttributeError, match=r"Scenario has no field 'durration' \(fields: name"):
        sc.durration = 5.0
    with pytest.raises(AttributeError, match="Circle has no field 'centre'"):
        bracing.Circle((0, 0, 0), 1.0, 1.0).centre = (1, 1, 1)  # type: ignore[attr-defined]
    with pytest.raises(bracing.InputError, match=r"^TaskSpec\.kd must be finite"):
        bracing.TaskSpec("hand", 1.0, float("inf"), bracing.Constant((0, 0, 0)))


def test_out_of_range_values_are_reported_by_the_core_at_run() -> None:
    cases: list[tuple[str, Any, str]] = [
        ("dt", -1.0, r"^invalid dt: must be positive, got -1 s$"),
        ("kp", -1.0, r"^invalid controller\.tasks\[0\]\.kp: must be finite and non-negative"),
        ("radius", 0.0, "circle radius and period must be positive"),
        ("friction", -0.5, r'^invalid contact "elbow_on_table" friction: must be finite'),
        ("q", [0.0, 1.0], r"^initial q has length 2, expected 4$"),
        ("force_target", [30.0, 1.0], "controller.force_target has length 2, expected 1"),
    ]
    for field, value, pattern in cases:
        sc = paper()
        c = bracing_controller(sc)
        target: Any = {
            "kp": c.tasks[0],
            "radius": c.tasks[0].trajectory,
            "friction": sc.contacts[0],
            "force_target": c,
            "dt": sc.simulation,
            "q": sc.initial,
        }.get(field, sc)
        setattr(target, field, value)
        with pytest.raises(bracing.InputError, match=pattern) as info:
            sc.run()
        assert info.value.argument is not None


def test_models_inline_and_by_relative_path(tmp_path: pathlib.Path) -> None:
    sc = paper()
    sc.simulation.duration = 0.1
    expected = sc.run()
    sc.model = bracing.Model.from_file(MODEL_FILES["paper_arm"])
    assert '"links"' in sc.to_json()
    assert bracing.Scenario.from_toml(sc.to_toml()) == sc
    np.testing.assert_array_equal(sc.run().q, expected.q)
    shutil.copy(MODEL_FILES["paper_arm"], tmp_path / "arm.toml")
    sc.model = "arm.toml"
    (tmp_path / "runs").mkdir()
    sc.save(tmp_path / "scenario.toml")
    loaded = bracing.Scenario.from_file(tmp_path / "scenario.toml")
    assert loaded.base_dir == tmp_path and loaded.load_model() == bracing.Model.paper_arm()
    np.testing.assert_array_equal(loaded.run().q, expected.q)
    loaded.base_dir = tmp_path / "runs"
    with pytest.raises(bracing.ModelError, match=r"cannot access .*runs/arm\.toml") as info:
        loaded.run()
    assert isinstance(info.value.__cause__, FileNotFoundError)


def test_system_of_a_scenario() -> None:
    sc = paper()
    system = sc.braced_system()
    assert system.actuation == "current" and system.contact_names == ["elbow_on_table"]
    assert system.contacts == sc.contacts


# ---- Python protocol ----------------------------------------------------------------------


def test_everything_pickles_and_copies() -> None:
    sc = paper()
    sc.model = bracing.Model.paper_arm()
    c = bracing_controller(sc)
    objects: list[Any] = [
        sc,
        sc.contacts[0],
        bracing.ContactSpec("hand", bracing.Sphere((0, 1, 0), 0.5, inside=True)),
        c,
        c.tasks[0],
        c.tasks[0].trajectory,
        bracing.Line((0, 0, 0), (1, 1, 1), 2.0),
        bracing.Sampled([0, 1], [(0, 0, 0), (1, 1, 1)]),
        bracing.GravityCompensation(
            compensate_damping=True, voltage_law=bracing.Compensated(current_gain=3.0)
        ),
        bracing.ConstantInput([1.0, 2.0]),
        bracing.DampedLeastSquares(),
    ]
    for obj in objects:
        for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
            clone = pickle.loads(pickle.dumps(obj, protocol=protocol))
            assert clone == obj and clone is not obj and type(clone) is type(obj)
        assert copy.deepcopy(obj) == obj
    clone = sc.copy()
    bracing_controller(clone).tasks[0].kp = 1.0
    assert c.tasks[0].kp == 300.0


def test_scenario_equality_ignores_base_dir() -> None:
    a, b = paper(), paper()
    b.base_dir = pathlib.Path("/tmp")
    assert a == b
    b.name = "other"
    assert a != b


# ---- trajectories -------------------------------------------------------------------------


def test_trajectory_sampling() -> None:
    circle = bracing.Circle((0.0, 1.1, 0.6), 0.2, 10.0)
    p, v, a = circle.sample(0.0)
    assert p.shape == v.shape == a.shape == (3,)
    np.testing.assert_allclose(p, [0.0, 1.3, 0.6], atol=1e-15)
    np.testing.assert_allclose(circle.sample(2.5)[0], [0.0, 1.1, 0.8], atol=1e-12)
    t = np.linspace(0.0, 10.0, 101)
    p, v, a = circle.sample(t)
    assert p.shape == (101, 3)
    np.testing.assert_allclose(np.linalg.norm(p - [0.0, 1.1, 0.6], axis=1), 0.2, rtol=1e-14)
    np.testing.assert_allclose(a, -((2 * np.pi / 10.0) ** 2) * (p - [0.0, 1.1, 0.6]), atol=1e-14)
    for traj in (
        circle,
        bracing.Circle((0, 0, 0), 0.5, 3.0, phase=0.3, clockwise=True, u=(1, 0, 0), v=(0, 1, 1)),
        bracing.Line((0, 0.5, 0.2), (0.1, 0.9, -0.3), 2.0, start=0.5),
        bracing.Line((0, 0.5, 0.2), (0.1, 0.9, -0.3), 2.0, start=0.5, profile="linear"),
        bracing.Sampled(
            [0.0, 0.7, 1.5, 2.0], [(0, 0, 0), (0.1, 0.2, 0), (0.3, 0.1, -0.1), (0, 0, 1)]
        ),
        bracing.Constant((1.0, 2.0, 3.0)),
    ):
        h = 1e-6
        ts = np.array([0.9, 1.2, 1.77])
        p, v, a = traj.sample(ts)
        pp, vp, _ = traj.sample(ts + h)
        pm, vm, _ = traj.sample(ts - h)
        np.testing.assert_allclose((pp - pm) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=2e-4)


def test_trajectory_sampling_matches_the_run() -> None:
    sc = paper()
    sc.simulation.duration = 1.0
    r = sc.run()
    hand = bracing_controller(sc).tasks[0].trajectory
    assert hand is not None
    target = np.stack([r.telemetry[f"hand_target_{a}"] for a in "xyz"], axis=1)
    np.testing.assert_array_equal(hand.sample(r.t)[0], target)


def test_trajectory_errors() -> None:
    with pytest.raises(bracing.InputError, match="circle radius and period must be positive"):
        bracing.Circle((0, 0, 0), -1.0, 1.0).sample(0.0)
    with pytest.raises(bracing.InputError, match="sampled times must increase strictly"):
        bracing.Sampled([0.0, 0.0], [(0, 0, 0), (1, 1, 1)]).sample(0.0)
    with pytest.raises(bracing.InputError, match=r"t must be finite"):
        bracing.Constant((0, 0, 0)).sample([0.0, float("nan")])
    with pytest.raises(bracing.InputError, match=r"t must be a scalar or of shape \(N,\)"):
        bracing.Constant((0, 0, 0)).sample(np.zeros((2, 2)))
    with pytest.raises(bracing.InputError, match="must be a TrajectorySpec"):
        bracing.TaskSpec("hand", 1.0, 1.0, {"type": "spiral"})
