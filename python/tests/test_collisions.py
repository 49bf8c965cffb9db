"""Collision candidates from Python: the paper arm's geometry, scenario obstacles and the
candidate contacts they add. The Rust tests (tests/collisions.rs) check the
gaps against an independent computation; here: what Python sees, its round trips and errors."""

from __future__ import annotations

import pickle

import pytest
from conftest import ROOT

import bracing

COLLISIONS_FILE = ROOT / "scenarios" / "paper_collisions.toml"


def test_paper_arm_collision_geometry() -> None:
    m = bracing.Model.paper_arm()
    assert m == bracing.Model.from_file(ROOT / "models" / "paper_arm.toml")
    names = [c["name"] for c in m.collisions]
    assert names == ["elbow", "wrist", "hand", "link2", "link3", "link4"]
    shapes = {c["name"]: c["shape"] for c in m.collisions}
    assert shapes["wrist"] == {"type": "sphere", "center": [0.0, 0.0, 0.5], "radius": 0.0}
    assert shapes["link3"]["type"] == "capsule"
    assert m.candidate_names == [
        "elbow",
        "wrist",
        "hand",
        "link2.a",
        "link2.b",
        "link3.a",
        "link3.b",
        "link4.a",
        "link4.b",
    ]
    # The named points (what results record) are unchanged.
    assert m.point_names == ["elbow", "hand"]


def test_obstacles_add_candidate_contacts() -> None:
    sc = bracing.Scenario.from_file(COLLISIONS_FILE)
    assert sc.obstacles == [bracing.ObstacleSpec("table", bracing.Plane(), friction=0.1)]
    # The paper scenario with the table added, nothing else.
    paper = bracing.Scenario.paper()
    assert paper.obstacles == []
    paper.name = "paper_collisions"
    paper.obstacles = [{"name": "table", "surface": {"type": "plane"}, "friction": 0.1}]
    assert paper == sc
    system = sc.braced_system()
    assert system.contact_names == [
        "elbow_on_table",
        "wrist/table",
        "hand/table",
        "link2.a/table",
    ]
    # contacts: the scenario's own; obstacles: where the candidate contacts come from.
    assert [c.name for c in system.contacts] == ["elbow_on_table"]
    assert system.obstacles == sc.obstacles
    again = pickle.loads(pickle.dumps(system))
    assert again.contact_names == system.contact_names
    assert again.obstacles == system.obstacles
    assert bracing.Scenario.from_toml(sc.to_toml()) == sc
    assert bracing.Scenario.paper().braced_system().contact_names == ["elbow_on_table"]


def test_bad_obstacles_are_named() -> None:
    sc = bracing.Scenario.from_file(COLLISIONS_FILE)
    sc.obstacles[0].restitution = 1.5
    with pytest.raises(bracing.InputError, match=r"obstacles\[0\]\.restitution"):
        sc.braced_system()
    sc = bracing.Scenario.from_file(COLLISIONS_FILE)
    sc.obstacles[0].static_friction = 0.05
    with pytest.raises(bracing.InputError, match=r"obstacles\[0\]\.static_friction"):
        sc.braced_system()
    ball = {"name": "ball", "surface": {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.1}}
    model = bracing.Model.paper_arm()
    with pytest.raises(bracing.InputError, match=r"link2\.a/ball"):
        bracing.BracedSystem(model, obstacles=[ball])
    text = COLLISIONS_FILE.read_text().replace(
        "restitution = 0.0\n", "restitution = 0.0\nbounce = 1\n", 1
    )
    with pytest.raises(bracing.ScenarioError, match="bounce"):
        bracing.Scenario.from_toml(text)
