"""``Scenario`` (a whole run as data), ``sweep`` (many runs in parallel) and Python controllers.

Design: a ``Scenario`` is a plain, mutable Python object. Its contacts and its controller are
Python objects too (``bracing._specs``), so changes through nested objects need no special
support::

    sc = Scenario.paper()
    sc.actuation = "voltage"
    sc.dt = 0.001
    sc.controller.form = "priority"
    sc.controller.tasks[0].kp = 200
    sc.contacts[0].friction = 0.0
    sc.baumgarte = (40.0, 400.0)        # or None

Nothing is sent to the core until the scenario is used: ``run()``, ``to_json()``, ``save()``
and ``sweep()`` convert it with ``to_dict()`` (the scenario-file form) and the core reads that
(checking every value against the model). Reading goes the other way: the core parses a file
or document (so syntax errors carry the line and column) and returns its canonical form, which
becomes Python objects. Floats cross as JSON text, which round-trips exactly, so a scenario read
from Python runs bit for bit like the same scenario in Rust.
"""

from __future__ import annotations

import copy
import importlib
import json
import os
import pathlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import (
    TYPE_CHECKING,
    Any,
    ClassVar,
    Literal,
    Protocol,
    TypeAlias,
    TypeGuard,
    cast,
    runtime_checkable,
)

import numpy as np
import numpy.typing as npt

from . import _bracing
from ._bracing import BracedSystem, BracingError, ControlState, InputError, Model, Result
from ._specs import (
    BracingController,
    Check,
    ConstantInput,
    Contact,
    ControllerSpec,
    GravityCompensation,
    PlaneContact,
    SphereContact,
    _choice,
    _floats,
    _real,
    _Spec,
    _str,
    contact_from_dict,
    controller_from_dict,
)

__all__ = ["Controller", "Scenario", "sweep"]

if TYPE_CHECKING:  # (string choices; stubtest cannot compare Literal aliases at runtime)
    _Actuation: TypeAlias = Literal["torque", "current", "voltage"]
    _SampleMode: TypeAlias = Literal["zero_order_hold", "continuous"]
    _PullPolicy: TypeAlias = Literal["stop", "continue"]
    _SolverName: TypeAlias = Literal["structured", "general"]
    _InitialCurrent: TypeAlias = Literal["controller", "zero"] | list[float]


@runtime_checkable
class Controller(Protocol):
    """A controller written in Python: any object with ``control(t, state)``.

    ``control(t, state)`` is called at each sample (zero-order hold) or at every RK4 stage
    (continuous sampling) with the time t (s) and a :class:`ControlState` (q, q̇, currents, the
    reaction coefficients a and bᵀ, M̃, n, g, J_c, the constrained map, and the positions,
    velocities, Jacobians and drifts of every named point) and returns the input u of shape
    (s,) in the actuation's units: joint torque (N·m), motor current (A) or voltage (V).

    Optional members:

    - ``desired_current() -> ArrayLike | None``: in voltage actuation with
      ``initial_current="controller"``, the current (A) the first call asked for, to start the
      motors without an electrical transient (zero when absent);
    - ``telemetry_names`` (a sequence of str, or a method returning one) and
      ``telemetry(state) -> ArrayLike``: extra channels recorded at each sample into
      ``Result.telemetry`` (the summary reads ``f_nd_<contact>`` and ``<point>_error``).

    Every call crosses from the core into Python (re-taking the GIL), so a run with a Python
    controller is slower than one with a built-in controller: about 1 µs per call for the
    crossing itself (python/bench/python_controller_overhead.py), plus what the controller does
    in Python (each attribute read of the state makes a new array, ~0.3 µs). An exception
    raised by the controller stops the run and propagates unchanged.
    """

    def control(self, t: float, state: ControlState) -> npt.ArrayLike: ...


ControllerLike: TypeAlias = ControllerSpec | Controller


def _plain(value: Any) -> Any:
    """numpy scalars and arrays put into the lists of a scenario, for ``json.dumps``."""
    if isinstance(value, np.generic) and value.dtype.kind in "iuf":
        return float(value)
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return value.astype(float).tolist()
    raise TypeError(f"cannot write {value!r} into a scenario document")


def _is_builtin(controller: ControllerLike) -> TypeGuard[ControllerSpec]:
    return isinstance(controller, BracingController | GravityCompensation | ConstantInput)


def _controller(what: str, value: Any) -> ControllerLike:
    if _is_builtin(value):
        return value
    if isinstance(value, _Spec):
        raise InputError(f"{what} must be a controller, got {value!r}")
    if isinstance(value, dict):
        return controller_from_dict(value)
    if callable(getattr(value, "control", None)):
        return value  # type: ignore[no-any-return]
    raise InputError(
        f"{what} must be a BracingController, GravityCompensation, ConstantInput or an object "
        f"with a control(t, state) method, got {value!r}"
    )


def _contacts(what: str, value: Any) -> list[Contact]:
    if isinstance(value, PlaneContact | SphereContact | dict | str):
        raise InputError(f"{what} must be a list of contacts, got {value!r}")
    try:
        items = list(value)
    except TypeError:
        raise InputError(f"{what} must be a list of contacts, got {value!r}") from None
    out: list[Contact] = []
    for i, c in enumerate(items):
        if isinstance(c, dict):
            c = contact_from_dict(c)
        if not isinstance(c, PlaneContact | SphereContact):
            raise InputError(f"{what}[{i}] must be a PlaneContact or SphereContact, got {c!r}")
        out.append(c)
    return out


def _model(what: str, value: Any) -> str | Model:
    if isinstance(value, Model):
        return value
    if isinstance(value, str | os.PathLike):
        return os.fspath(value)
    raise InputError(
        f'{what} must be "paper_arm", a model file path or a bracing.Model, got {value!r}'
    )


def _baumgarte(what: str, value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    if isinstance(value, tuple | list) and len(value) == 2:
        return (_real(f"{what}[0]", value[0]), _real(f"{what}[1]", value[1]))
    raise InputError(f"{what} must be None or a tuple (alpha, beta) in (1/s, 1/s²), got {value!r}")


def _initial_current(what: str, value: Any) -> _InitialCurrent:
    if isinstance(value, str) and value in ("controller", "zero"):
        return value  # type: ignore[return-value]
    if isinstance(value, str):
        raise InputError(f'{what} must be "controller", "zero" or currents (A), got {value!r}')
    return _floats(what, value)


def _optional_floats(what: str, value: Any) -> list[float] | None:
    return None if value is None else _floats(what, value)


def _base_dir(what: str, value: Any) -> pathlib.Path | None:
    if value is None:
        return None
    if isinstance(value, str | os.PathLike):
        return pathlib.Path(value)
    raise InputError(f"{what} must be None or a path, got {value!r}")


@dataclass(kw_only=True)
class Scenario(_Spec):
    """Everything that defines a run: model, contacts, actuation, controller, integrator and
    initial state. Mutable; every field can be assigned (and is checked at once).

    Fields mirror the scenario-file sections (``[simulation]``: ``dt``, ``duration``,
    ``sample``, ``on_pull``, ``pull_tolerance``; ``[system]``: ``friction_regularization``,
    ``baumgarte``, ``solver``; ``[initial]``: ``initial_q``, ``initial_qd``,
    ``initial_current``). Equality compares every field but ``base_dir``. Pickles (as a plain
    object; its parts pickle too), so multiprocessing, Dask or Ray can ship it.
    """

    name: str = ""
    """A name for the run (results and messages carry it)."""
    model: str | Model = "paper_arm"
    """``"paper_arm"`` (built in), a model file path (relative paths are resolved against
    ``base_dir``), or a :class:`Model` (written inline into scenario files)."""
    actuation: _Actuation = "torque"
    """What the input is: ``"torque"`` (N·m), ``"current"`` (A) or ``"voltage"`` (V)."""
    dt: float = 0.005
    """Step and sample time h (s), > 0."""
    duration: float = 20.0
    """Duration (s); the run takes round(duration / dt) steps."""
    sample: _SampleMode = "zero_order_hold"
    """``"zero_order_hold"`` (controller at each sample, held over the step) or
    ``"continuous"`` (at every RK4 stage)."""
    on_pull: _PullPolicy = "stop"
    """A contact that would pull: ``"stop"`` (ContactError) or ``"continue"`` (an event)."""
    pull_tolerance: float = 1e-9
    """A contact pulls when f_n < −pull_tolerance (N)."""
    friction_regularization: float = 0.01
    """Sliding-speed regularization ε of the friction direction (m/s)."""
    baumgarte: tuple[float, float] | None = None
    """Baumgarte stabilization (α in 1/s, β in 1/s²), or None (off, as in the paper);
    critically damped at ω rad/s: (2ω, ω²)."""
    solver: _SolverName = "structured"
    """``"structured"`` (block elimination, default) or ``"general"`` (LU of M*)."""
    initial_q: list[float]
    """Joint positions at t = 0 (rad), shape (s,)."""
    initial_qd: list[float] | None = None
    """Joint velocities at t = 0 (rad/s), shape (s,); zeros when None."""
    initial_current: _InitialCurrent = "controller"
    """Motor currents at t = 0 in voltage mode: ``"controller"`` (what the controller asks
    for, no electrical transient), ``"zero"``, or currents (A) of shape (s,)."""
    contacts: list[Contact] = field(default_factory=list)
    """The contacts (PlaneContact, SphereContact)."""
    controller: ControllerLike
    """A built-in controller (BracingController, GravityCompensation, ConstantInput), or a
    Python object with ``control(t, state)`` (see :class:`Controller`; such a scenario runs
    but cannot be written to a file or swept)."""
    base_dir: pathlib.Path | None = field(default=None, compare=False)
    """Folder that a relative model path is resolved against (set by ``from_file``)."""

    _checks: ClassVar[dict[str, Check]] = {
        "name": _str,
        "model": _model,
        "actuation": _choice("torque", "current", "voltage"),
        "dt": _real,
        "duration": _real,
        "sample": _choice("zero_order_hold", "continuous"),
        "on_pull": _choice("stop", "continue"),
        "pull_tolerance": _real,
        "friction_regularization": _real,
        "baumgarte": _baumgarte,
        "solver": _choice("structured", "general"),
        "initial_q": _floats,
        "initial_qd": _optional_floats,
        "initial_current": _initial_current,
        "contacts": _contacts,
        "controller": _controller,
        "base_dir": _base_dir,
    }

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def paper(cls) -> Scenario:
        """The paper's simulation (section 4), as ``cargo run --example paper`` runs it.

        The paper arm with its elbow on the table z = 0 (friction K = 0.1, target 30 N), the
        hand on the circle of centre (0, 1.1, 0.6) m, radius 0.2 m, period 10 s (k_p = 300,
        k_d = 50), the elbow at y = 0.54 m (k_pe = 100, k_de = 20), the paper's controller form,
        current actuation, 20 s at 5 ms (RK4, zero-order hold), initial angles
        (−0.2π, −0.6π, 0.8π, −0.4π) rad at rest.
        """
        return cls.from_dict(json.loads(_bracing._paper_scenario_json()))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """A scenario from its scenario-file form (as ``to_dict`` returns it).

        The dict is checked by the core first (unknown fields, wrong types:
        :class:`ScenarioError` with the field's path), then turned into Python objects.
        """
        text = json.dumps(d, allow_nan=False) if isinstance(d, dict) else None
        if text is None:
            raise InputError(f"a scenario document must be a dict, got {d!r}")
        return cls._from_canonical(_bracing._scenario_parse(text, "json"), None)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """Reads a scenario from a JSON document (ScenarioError with line and column)."""
        return cls._from_canonical(_bracing._scenario_parse(text, "json"), None)

    @classmethod
    def from_toml(cls, text: str) -> Scenario:
        """Reads a scenario from a TOML document (ScenarioError with line and column)."""
        return cls._from_canonical(_bracing._scenario_parse(text, "toml"), None)

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Scenario:
        """Reads a scenario file (``.toml`` or ``.json``); a relative model path in it is
        resolved against the file's folder (``base_dir``).

        Raises ScenarioError for a missing file (the OSError is the ``__cause__``), another
        extension, a syntax error, an unknown field or a wrong type (with line and column).
        """
        text, base = _bracing._scenario_load(path)
        return cls._from_canonical(text, base)

    @classmethod
    def _from_canonical(cls, text: str, base_dir: str | os.PathLike[str] | None) -> Scenario:
        d = json.loads(text)
        model = d["model"]
        if isinstance(model, dict):
            model = Model.from_json(json.dumps(model))
        sim, system, initial = d["simulation"], d["system"], d["initial"]
        b = system.get("baumgarte")
        current = initial.get("current", "controller")
        if isinstance(current, dict):
            current = current["given"]
        return cls(
            name=d.get("name", ""),
            model=model,
            actuation=d["actuation"],
            dt=sim["dt"],
            duration=sim["duration"],
            sample=sim["sample"],
            on_pull=sim["on_pull"],
            pull_tolerance=sim["pull_tolerance"],
            friction_regularization=system["friction_regularization"],
            baumgarte=None if b is None else (b["alpha"], b["beta"]),
            solver=system["solver"],
            initial_q=initial["q"],
            initial_qd=initial.get("qd") or None,
            initial_current=current,
            contacts=[contact_from_dict(c) for c in d.get("contacts", [])],
            controller=controller_from_dict(d["controller"]),
            base_dir=None if base_dir is None else pathlib.Path(base_dir),
        )

    # ---- the scenario-file form ---------------------------------------------------------
    def uses_python_controller(self) -> bool:
        """Whether the controller is a Python object (not a built-in controller)."""
        return not _is_builtin(self.controller)

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form (InputError for a Python controller, which has none)."""
        if not _is_builtin(self.controller):
            kind = type(self.controller).__name__
            raise InputError(
                f"scenario {self.name!r} has a Python controller ({kind}), which cannot be "
                "written to a scenario document; use a built-in controller"
            )
        return self._document(self.controller.to_dict())

    def _document(self, controller: dict[str, Any]) -> dict[str, Any]:
        model: Any = self.model
        if isinstance(model, Model):
            model = json.loads(model.to_json())
        current: Any = self.initial_current
        if isinstance(current, list):
            current = {"given": list(current)}
        b = self.baumgarte
        return {
            "name": self.name,
            "model": model,
            "actuation": self.actuation,
            "simulation": {
                "dt": self.dt,
                "duration": self.duration,
                "sample": self.sample,
                "on_pull": self.on_pull,
                "pull_tolerance": self.pull_tolerance,
            },
            "system": {
                "friction_regularization": self.friction_regularization,
                "baumgarte": None if b is None else {"alpha": b[0], "beta": b[1]},
                "solver": self.solver,
            },
            "initial": {
                "q": list(self.initial_q),
                "qd": [] if self.initial_qd is None else list(self.initial_qd),
                "current": current,
            },
            "contacts": [c.to_dict() for c in self.contacts],
            "controller": controller,
        }

    def _json(self, run: bool = False) -> str:
        """The document as JSON text; for a run, with a placeholder for a Python controller
        (which the core then calls instead)."""
        if run and self.uses_python_controller():
            doc = self._document({"type": "constant", "u": []})
        else:
            doc = self.to_dict()
        try:
            return json.dumps(doc, allow_nan=False, default=_plain)
        except (TypeError, ValueError) as e:  # something put into a list after assignment
            raise InputError(f"scenario {self.name!r}: {e}") from None

    def to_json(self) -> str:
        """The scenario as a (pretty-printed) JSON document, as the core writes it."""
        return _bracing._scenario_render(self._json(), "json")

    def to_toml(self) -> str:
        """The scenario as a TOML document, as the core writes it."""
        return _bracing._scenario_render(self._json(), "toml")

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the scenario (``.toml`` or ``.json`` by extension), creating folders."""
        _bracing._scenario_save(self._json(), path)

    def copy(self) -> Scenario:
        """A deep copy (contacts and controller included)."""
        return copy.deepcopy(self)

    # ---- using it -----------------------------------------------------------------------
    def load_model(self) -> Model:
        """The model (loaded from its file if ``model`` is a path)."""
        if isinstance(self.model, Model):
            return self.model
        if self.model == "paper_arm":
            return Model.paper_arm()
        path = pathlib.Path(self.model)
        if not path.is_absolute() and self.base_dir is not None:
            path = self.base_dir / path
        return Model.from_file(path)

    def system(self) -> BracedSystem:
        """The braced system of this scenario (model, contacts, actuation, settings)."""
        return BracedSystem(
            self.load_model(),
            self.contacts,
            self.actuation,
            self.friction_regularization,
            self.baumgarte,
            self.solver,
        )

    def run(self, progress: bool | Callable[[int, int], object] = False) -> Result:
        """Runs the scenario to the end and returns its :class:`Result`.

        The run releases the GIL (other Python threads go on meanwhile); a Python controller
        re-takes it for each call. ``progress``: True shows a progress bar on stderr (tqdm when
        installed), or a callable ``progress(step, total)`` called about 100 times.
        Ctrl-C stops the run (KeyboardInterrupt).

        Raises: InputError (settings that do not fit the model, bad controller output),
        ModelError, ContactError (inconsistent or pulling contact), SimulationError
        (non-finite state); ContactError and SimulationError carry ``step`` and ``time`` and
        every BracingError from the run carries the partial Result as ``result``. An exception
        raised by a Python controller propagates unchanged.
        """
        callback = _progress_callback(progress, self.name or "run", "steps")
        controller = None if _is_builtin(self.controller) else cast(Controller, self.controller)
        try:
            return _bracing._run(
                self._json(run=True),
                None if self.base_dir is None else os.fspath(self.base_dir),
                controller,
                callback,
            )
        finally:
            if isinstance(callback, _Bar):
                callback.close()


def sweep(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    progress: bool | Callable[[int, int], object] = False,
    errors: Literal["raise", "return"] = "raise",
) -> list[Result | BracingError]:
    """Runs scenarios in parallel in the core (rayon, ``workers`` threads, all cores when
    None) with the GIL released; returns their results in order, bit-identical to running
    them one by one.

    ``errors="raise"`` (default): if any run fails, raises the error of the first failing
    scenario (lowest index), with ``scenario <i> ("<name>"): `` in front of its message,
    ``index`` set to i and ``results`` holding the whole list (Result or exception per slot);
    the other runs are completed first. ``errors="return"``: a failing slot holds the
    exception object instead. Scenarios with a Python controller cannot be swept (InputError):
    run them one by one, or in processes (scenarios pickle).

    ``progress``: True shows a bar on stderr, or a callable ``progress(done, total)`` called
    after each run.
    """
    if errors not in ("raise", "return"):
        raise InputError(f'errors must be "raise" or "return", got {errors!r}')
    docs = []
    for i, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise InputError(f"scenarios[{i}] must be a Scenario, got {sc!r}")
        if sc.uses_python_controller():
            raise InputError(
                f"scenarios[{i}] ({sc.name!r}) has a Python controller, which sweep cannot run "
                "in parallel; run it with Scenario.run"
            )
        docs.append((sc._json(), None if sc.base_dir is None else os.fspath(sc.base_dir)))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise InputError(f"workers must be a positive int or None, got {workers!r}")
    callback = _progress_callback(progress, "sweep", "runs")
    try:
        results: list[Result | BracingError] = _bracing._sweep(docs, workers, callback)
    finally:
        if isinstance(callback, _Bar):
            callback.close()
    if errors == "raise":
        for r in results:
            if isinstance(r, BaseException):
                r.results = results
                raise r
    return results


# ---- progress -----------------------------------------------------------------------------


class _Bar:
    """A minimal text progress bar on stderr (tqdm when it is installed)."""

    width: ClassVar[int] = 30

    def __init__(self, label: str, unit: str) -> None:
        self.label, self.unit = label, unit
        self.tqdm: Any = None
        try:
            tqdm = importlib.import_module("tqdm.auto").tqdm
        except ImportError:
            pass
        else:
            self.tqdm = tqdm(desc=label, unit=unit.rstrip("s"), file=sys.stderr)
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if self.tqdm is not None:
            self.tqdm.total = total
            self.tqdm.update(done - self.tqdm.n)
            return
        filled = self.width * done // max(total, 1)
        bar = "=" * filled + (">" if filled < self.width else "") + " " * (self.width - filled)
        sys.stderr.write(f"\r{self.label} [{bar[: self.width]}] {done}/{total} {self.unit}")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.tqdm is not None:
            self.tqdm.close()
        elif self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _progress_callback(
    progress: bool | Callable[[int, int], object], label: str, unit: str
) -> Callable[[int, int], object] | None:
    if progress is True:
        return _Bar(label, unit)
    if progress is False or progress is None:
        return None
    if callable(progress):
        return progress
    raise InputError(f"progress must be True, False or a callable(done, total), got {progress!r}")
