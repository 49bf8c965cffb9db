"""Shared fixtures: the models under test and their Pinocchio twins.

The Pinocchio model is built from the same TOML file by ``build`` in
tests/oracle/pinocchio_dynamics.py (imported from there, so the Rust and the Python comparisons
use one definition of the reference model).
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True, scope="session")
def _python_sigint_handler() -> None:
    """Python's own SIGINT handler, which the Ctrl-C tests' ``_thread.interrupt_main`` needs.

    A process started in the background by a non-interactive shell inherits SIGINT ignored,
    and Python then installs no handler: ``interrupt_main`` does nothing and those tests would
    test the launcher instead of bracing.
    """
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


MODEL_FILES = {
    "paper_arm": ROOT / "models" / "paper_arm.toml",
    "spatial7": ROOT / "models" / "spatial7.toml",
    "tree": ROOT / "tests" / "models" / "tree.toml",
}


def _oracle_build() -> Callable[[pathlib.Path], tuple[Any, dict[str, int]]]:
    path = ROOT / "tests" / "oracle" / "pinocchio_dynamics.py"
    spec = importlib.util.spec_from_file_location("pinocchio_dynamics", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    build: Callable[[pathlib.Path], tuple[Any, dict[str, int]]] = module.build
    return build


@dataclass
class Twin:
    """One of our models, its Pinocchio twin and the motor armature from the file."""

    name: str
    model: bracing.Model
    pin_model: Any
    pin_data: Any
    frames: dict[str, int]
    armature: np.ndarray[Any, np.dtype[np.float64]]


@pytest.fixture(scope="session", params=sorted(MODEL_FILES))
def twin(request: pytest.FixtureRequest) -> Twin:
    name: str = request.param
    path = MODEL_FILES[name]
    pin_model, frames = _oracle_build()(path)
    model = bracing.Model.from_file(path)
    # J_m = I_m k² from the file's motor constants (tomllib would need Python 3.11).
    spec = json.loads(model.to_json())
    armature = np.array(
        [
            m["rotor_inertia"] * m["gear_ratio"] ** 2 if (m := link["joint"].get("motor")) else 0.0
            for link in spec["links"]
        ]
    )
    return Twin(
        name=name,
        model=model,
        pin_model=pin_model,
        pin_data=pin_model.createData(),
        frames=frames,
        armature=armature,
    )


@pytest.fixture
def paper() -> bracing.Model:
    return bracing.Model.paper_arm()
