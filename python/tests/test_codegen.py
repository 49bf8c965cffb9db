"""The scenario classes come from the core's schema alone: a field added to a Rust type reaches
Python with its default, check, docstring and file key, with no hand edit on the Python side.

The test adds a field to the committed schema (as `cargo run --example schema` would write it
after the Rust type gained the field), generates the module from it and uses the new field.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import pathlib
import sys
import types
from typing import Any

import pytest

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCHEMA = json.loads((ROOT / "docs" / "schema" / "scenario.schema.json").read_text())


def generator() -> types.ModuleType:
    path = ROOT / "python" / "codegen" / "generate.py"
    spec = importlib.util.spec_from_file_location("bracing_codegen", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bracing_codegen"] = module
    spec.loader.exec_module(module)
    return module


def generated(schema: dict[str, Any]) -> Any:
    """The module generated from ``schema``, imported inside the package."""
    gen = generator()
    source = gen.SpecGenerator(gen.Schema(schema)).render()
    module = types.ModuleType("bracing._specs_probe")
    module.__package__ = "bracing"
    exec(compile(source, "<generated>", "exec"), module.__dict__)
    return module


def test_a_new_rust_field_needs_no_python_edit() -> None:
    schema = copy.deepcopy(SCHEMA)
    schema["$defs"]["ContactSpec"]["properties"]["stiffness"] = {
        "type": "number",
        "format": "double",
        "description": "Stiffness coefficient of a compliant contact.",
        "default": 0.25,
    }
    specs = generated(schema)
    c = specs.ContactSpec("elbow", specs.Plane())
    assert c.stiffness == 0.25 and type(c.stiffness) is float
    c.stiffness = 1
    assert c.to_dict()["stiffness"] == 1.0
    assert specs.ContactSpec.from_dict(c.to_dict()) == c
    with pytest.raises(bracing.InputError, match=r"^ContactSpec\.stiffness must be a real"):
        c.stiffness = "bouncy"
    with pytest.raises(bracing.InputError, match=r"unknown field\(s\) \['stiffness'\]"):
        bracing.ContactSpec.from_dict(c.to_dict())  # the committed classes do not have it
    assert "Stiffness coefficient" in (type(c).__dict__["stiffness"].__doc__ or "")


def test_a_new_required_field_and_variant() -> None:
    schema = copy.deepcopy(SCHEMA)
    surface = schema["$defs"]["SurfaceSpec"]["oneOf"]
    surface.append(
        {
            "type": "object",
            "properties": {
                "type": {"type": "string", "const": "cylinder"},
                "radius": {"type": "number", "description": "Radius (m)."},
            },
            "required": ["type", "radius"],
            "description": "A cylinder.",
        }
    )
    specs = generated(schema)
    c = specs.ContactSpec.from_dict(
        {"point": "elbow", "surface": {"type": "cylinder", "radius": 0.1}}
    )
    assert isinstance(c.surface, specs.Cylinder) and c.surface.radius == 0.1
    assert c.to_dict()["surface"] == {"type": "cylinder", "radius": 0.1}
    with pytest.raises(TypeError):
        specs.Cylinder()  # the required field has no default
    with pytest.raises(bracing.InputError, match=r"missing field\(s\) \['radius'\]"):
        specs.Cylinder.from_dict({"type": "cylinder"})


def test_the_committed_module_is_what_the_schema_gives() -> None:
    gen = generator()
    text = (ROOT / "python" / "bracing" / "_specs.py").read_text()
    assert text == gen.formatted(
        gen.SpecGenerator(gen.Schema(SCHEMA)).render(), str(gen.PACKAGE / "_specs.py")
    )


def test_python_defaults_are_the_schemas() -> None:
    """Every default in the generated classes is the one the Rust ``Default`` gave (the
    schema's), and a section left out of a file is the section's ``Default``."""
    for name in ("SimulationSettings", "SystemSettings", "DampedLeastSquares"):
        props = SCHEMA["$defs"][name]["properties"]
        fresh = getattr(bracing, name)().to_dict()
        assert fresh == {k: p["default"] for k, p in props.items()}, name
    for section in ("simulation", "system"):
        cls = type(getattr(bracing.Scenario.paper(), section))
        assert cls().to_dict() == SCHEMA["properties"][section]["default"], section
