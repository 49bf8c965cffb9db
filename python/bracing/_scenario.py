"""``Scenario`` (a whole run as data, its fields generated in ``_specs``) and ``sweep`` (many
runs in parallel)."""

from __future__ import annotations

import concurrent.futures
import copy
import importlib
import json
import os
import pathlib
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Literal, TypeGuard, cast, overload

import numpy as np

from . import _bracing, _specs, _study
from ._bracing import BracedSystem, BracingError, InputError, Model, Result, StandaloneController
from ._spec_base import Controller
from ._specs import BracingSpec, ConstantInput, ControllerSpec, GravityCompensation
from ._study import grid

__all__ = ["Controller", "Scenario", "grid", "sweep"]


def _plain(value: Any) -> Any:
    """numpy scalars and arrays put into the lists of a scenario, for ``json.dumps``."""
    if isinstance(value, np.generic) and value.dtype.kind in "iuf":
        return float(value)
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return value.astype(float).tolist()
    raise TypeError(f"cannot write {value!r} into a scenario document")


def _document_json(value: Any, what: str) -> str:
    """``value`` as JSON for the core; InputError naming ``what`` for NaN, inf or an object
    JSON cannot hold."""
    try:
        return json.dumps(value, allow_nan=False, default=_plain)
    except (TypeError, ValueError) as e:
        raise InputError(f"{what}: {e}") from None


def _is_builtin(controller: object) -> TypeGuard[ControllerSpec]:
    return isinstance(controller, BracingSpec | GravityCompensation | ConstantInput)


def _base_dir(what: str, value: Any) -> pathlib.Path | None:
    if value is None:
        return None
    if isinstance(value, str | os.PathLike):
        return pathlib.Path(value)
    raise InputError(f"{what} must be None or a path, got {value!r}")


class Scenario(_specs.Scenario):
    """Everything that defines a run: model, contacts, actuation, controller, integrator and
    initial state, as in a scenario file (``[simulation]`` is ``sc.simulation``, ``[system]``
    ``sc.system``, ``[initial]`` ``sc.initial``; every name is the file's). Mutable; every
    field can be assigned, at any depth, and is checked at once::

        sc = Scenario.paper()
        sc.actuation = "voltage"
        sc.simulation.dt = 0.001
        sc.controller.form = "priority"
        sc.controller.tasks[0].kp = 200
        sc.contacts[0].friction = 0.0
        sc.system.baumgarte = (40.0, 400.0)        # or None

    ``controller`` may also be a Python object with ``control(t, state)`` (see
    :class:`Controller`); such a scenario runs but cannot be written to a file or swept.
    Equality compares every field but ``base_dir``. Pickles (as a plain object; its parts
    pickle too), so multiprocessing, Dask or Ray can ship it.

    Nothing is sent to the core until the scenario is used: ``run()``, ``to_json()``,
    ``save()`` and ``sweep()`` convert it with ``to_dict()`` (the scenario-file form) and the
    core reads that, checking every value against the model. Reading goes the other way: the
    core parses a file or document (so errors carry the field's path, line and column) and
    returns its canonical form, which becomes Python objects. Floats cross as JSON text, which
    round-trips exactly, so a scenario read from Python runs bit for bit like the same scenario
    in Rust.
    """

    _extra: ClassVar[tuple[str, ...]] = ("base_dir",)
    _base: pathlib.Path | None = None

    @property
    def base_dir(self) -> pathlib.Path | None:
        """Folder that a relative model path is resolved against (set by ``from_file``)."""
        return self._base

    @base_dir.setter
    def base_dir(self, value: str | os.PathLike[str] | None) -> None:
        object.__setattr__(self, "_base", _base_dir("Scenario.base_dir", value))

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
        return cls._from_canonical(_bracing._paper_scenario_json(), None)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], what: str | None = None) -> Scenario:
        """A scenario from its scenario-file form (as ``to_dict`` returns it).

        The dict is checked by the core first (unknown fields, wrong types:
        :class:`ScenarioError` with the field's path), then turned into Python objects.
        """
        if not isinstance(d, Mapping):
            raise InputError(f"a scenario document must be a dict, got {d!r}")
        text = _document_json(d, what or "scenario")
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
        sc = cls._from_fields(json.loads(text), "scenario")
        sc.base_dir = base_dir
        return sc

    # ---- the scenario-file form ---------------------------------------------------------
    def uses_python_controller(self) -> bool:
        """Whether the controller is a Python object (not a built-in controller)."""
        return not _is_builtin(self.controller)

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form (InputError for a Python controller, which has none)."""
        if self.uses_python_controller():
            kind = type(self.controller).__name__
            raise InputError(
                f"scenario {self.name!r} has a Python controller ({kind}), which cannot be "
                "written to a scenario document; use a built-in controller"
            )
        return super().to_dict()

    def _json(self, run: bool = False) -> str:
        """The document as JSON text; for a run, with a placeholder for a Python controller
        (which the core then calls instead)."""
        if run and self.uses_python_controller():
            # The fields' form with a placeholder controller (no copy of the user's object).
            doc = super().to_dict()
            doc["controller"] = ConstantInput(u=[]).to_dict()
        else:
            doc = self.to_dict()
        # (fails on something put into a list after assignment)
        return _document_json(doc, f"scenario {self.name!r}")

    def to_json(self) -> str:
        """The scenario as a (pretty-printed) JSON document, as the core writes it."""
        return _bracing._scenario_render(self._json(), "json")

    def to_toml(self) -> str:
        """The scenario as a TOML document, as the core writes it."""
        return _bracing._scenario_render(self._json(), "toml")

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the scenario (``.toml`` or ``.json`` by extension), creating folders.

        Atomic (a temporary file renamed into place: a failed write keeps the previous file).
        Raises ScenarioError for a file that cannot be written (the ``OSError`` is the
        ``__cause__``)."""
        _bracing._scenario_save(self._json(), path)

    def unbraced(self) -> Scenario:
        """The unbraced baseline: the same arm, hand task, actuation, noise and controller
        model with no contact, under the inverse-dynamics (computed-torque) form, the other
        tasks kept below the hand's as a posture task in the null space; named
        ``<name> (unbraced)``. Built by the core (``Scenario::unbraced``). InputError for a
        controller that is not a bracing controller."""
        return Scenario._from_canonical(_bracing._scenario_unbraced(self._json()), self.base_dir)

    def with_value(self, path: str, value: Any) -> Scenario:
        """A copy with the value at a dotted ``path`` of the scenario file replaced, e.g.
        ``sc.with_value("contacts[0].surface.offset", 0.05)``; checked by the core
        (``Scenario::with_value``): InputError naming an unknown path."""
        if not isinstance(path, str):
            raise InputError(f"path must be a string, got {path!r}")
        text = _document_json(value, path)
        doc = _bracing._scenario_with_value(self._json(), path, text)
        return Scenario._from_canonical(doc, self.base_dir)

    def copy(self) -> Scenario:
        """A deep copy (contacts and controller included)."""
        return copy.deepcopy(self)

    # ---- using it -----------------------------------------------------------------------
    def load_model(self) -> Model:
        """The model (loaded by the core from its file if ``model`` is a path, relative to
        ``base_dir``)."""
        if isinstance(self.model, Model):
            return self.model
        base = None if self.base_dir is None else os.fspath(self.base_dir)
        return _bracing._load_model(self.model, base)

    def braced_system(self) -> BracedSystem:
        """The braced system of this scenario (model, contacts, actuation, settings, and the
        candidate contacts of its obstacles)."""
        return BracedSystem(
            self.load_model(), self.contacts, self.actuation, self.system, self.obstacles
        )

    def standalone_controller(self) -> StandaloneController:
        """This scenario's controller on its own over :meth:`braced_system` (its settings,
        initial state and disturbances unused): ``command(t, q, qd, current)`` at a fixed rate.
        Raises InputError for a Python controller or a controller model (the controller would
        compute with another model)."""
        if self.controller_model is not None:
            raise InputError(
                "a standalone controller computes with the scenario's model; "
                "remove the controller model"
            )
        if not _is_builtin(self.controller):
            raise InputError(
                "a standalone controller needs a built-in controller (a ControllerSpec)"
            )
        return StandaloneController(self.braced_system(), self.controller)

    def run(self, progress: bool | Callable[[int, int], object] = False) -> Result:
        """Runs the scenario to the end and returns its :class:`Result`.

        The run releases the GIL (other Python threads go on meanwhile); a Python controller
        re-takes it for each call. ``progress``: True shows a progress bar on stderr (tqdm when
        installed), or a callable ``progress(step, total)`` called about 100 times.
        Ctrl-C stops the run (KeyboardInterrupt).

        Raises: InputError (settings that do not fit the model, a step longer than the
        duration, bad controller output), ModelError (also for a model name that is neither
        built in nor a file), ContactError (inconsistent or pulling contact, or a contact that
        does not start on its surface), SimulationError (non-finite state), OutOfMemoryError
        (also a MemoryError: a recording larger than 16 GB, or refused by the allocator);
        ContactError and SimulationError carry ``step`` and ``time`` and every BracingError
        from the run carries the partial Result as ``result``. An exception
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


@overload
def sweep(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    progress: bool | Callable[[int, int], object] = False,
    errors: Literal["raise", "return"] = "raise",
    *,
    record: Literal["full"] = "full",
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int | None = None,
) -> list[Result | BracingError]: ...
@overload
def sweep(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    progress: bool | Callable[[int, int], object] = False,
    errors: Literal["raise", "return"] = "raise",
    *,
    record: Literal["summary"],
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int | None = None,
) -> Any: ...  # a pandas DataFrame
@overload
def sweep(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    progress: bool | Callable[[int, int], object] = False,
    errors: Literal["raise", "return"] = "raise",
    *,
    record: int,
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int | None = None,
) -> list[Result | BracingError]: ...
def sweep(
    scenarios: Sequence[Scenario],
    workers: int | None = None,
    progress: bool | Callable[[int, int], object] = False,
    errors: Literal["raise", "return"] = "raise",
    *,
    record: Literal["full", "summary"] | int = "full",
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int | None = None,
) -> Any:
    """Runs scenarios in parallel in the core (rayon, ``workers`` threads, all cores when
    None) with the GIL released; returns their results in order, bit-identical to running
    them one by one.

    ``errors="raise"`` (default): if any run fails, raises the error of the first failing
    scenario (lowest index), with ``scenario <i> ("<name>"): `` in front of its message,
    ``index`` set to i and ``results`` holding the whole list (Result or exception per slot);
    the other runs are completed first. ``errors="return"``: a failing slot holds the
    exception object instead. Scenarios with a Python controller cannot be swept (InputError):
    run them one by one, or in processes (scenarios pickle).

    ``workers`` is capped to the number of scenarios and to 256 (the core's maximum). A
    scenario the core cannot read is reported like a failing run (its slot, ``index``,
    ``results``; the others run). Ctrl-C (KeyboardInterrupt) cancels the runs in progress and
    raises at once.

    ``progress``: True shows a bar on stderr, or a callable ``progress(done, total)`` called
    after each run (after each chunk with ``record="summary"`` or an ``executor``).

    ``record="summary"``: returns a pandas DataFrame, one row per scenario in order: ``name``,
    ``error`` (None, or ``"<ErrorClass>: <message>"`` of a failed run, whose figures are NaN)
    and the flattened summary (``forces[0].sample_max``, ``tasks[0].rms``,
    ``effort.torque_rms``, ...). No time series is kept (the core drops each run's as soon as
    it is summarized), so memory stays flat in the number of runs; ``errors`` does not apply.

    ``record=n`` (an int ≥ 1): full Results whose time series keep only every n-th row
    (samples 0, n, 2n, … and always the final one), thinned in the core as each run ends, so a
    held Result takes about 1/n of the memory (a run still records all its samples while it
    steps). The events are kept whole (their ``step`` counts the full run's samples), and
    ``Result.summary()`` is the full run's, computed before thinning (default windows only:
    other windows raise InputError). ``record=1`` is ``"full"``.

    ``executor``: any ``concurrent.futures.Executor`` (a ``ProcessPoolExecutor``, or a Dask
    cluster's ``Client.get_executor()``). The scenarios go out in chunks of ``chunk_size``
    (default: about 1 s of work on one core), each worker runs its chunk in the core across
    its cores (``workers`` threads, default all it may use), and the rows (or Results) come
    back in order, bit-identical to the in-process sweep. A chunk whose worker is lost is
    resubmitted (up to 3 times); Dask also reschedules it itself.
    """
    if errors not in ("raise", "return"):
        raise InputError(f'errors must be "raise" or "return", got {errors!r}')
    kept = _study.check_record(record)
    executor = _study.check_executor(executor)
    chunk_size = _study.check_chunk_size(chunk_size)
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
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int):
            raise InputError(f"workers must be a positive int or None, got {workers!r}")
        if workers < 1:
            raise InputError(f"workers must be at least 1 (or None for all cores), got {workers}")
        # More threads than runs would idle; the core caps at the same maximum.
        workers = min(workers, max(len(docs), 1), _bracing._SWEEP_MAX_WORKERS)
    if kept == "summary" or executor is not None:
        return _chunked(scenarios, docs, workers, progress, errors, kept, executor, chunk_size)
    every = 1 if kept == "full" else int(kept)
    callback = _progress_callback(progress, "sweep", "runs")
    try:
        results: list[Result | BracingError] = _bracing._sweep(docs, workers, callback, every)
    finally:
        if isinstance(callback, _Bar):
            callback.close()
    return _raise_first(results, errors)


def _raise_first(results: list[Result | BracingError], errors: str) -> list[Result | BracingError]:
    if errors == "raise":
        for r in results:
            if isinstance(r, BaseException):
                r.results = results
                raise r
    return results


def _chunked(
    scenarios: Sequence[Scenario],
    docs: list[tuple[str, str | None]],
    workers: int | None,
    progress: bool | Callable[[int, int], object],
    errors: str,
    record: str | int,
    executor: concurrent.futures.Executor | None,
    chunk_size: int | None,
) -> Any:
    """``sweep`` by chunks (summary mode, or on an executor)."""
    names = [sc.name for sc in scenarios]
    size = chunk_size or _study.default_chunk_size(scenarios)
    callback = _progress_callback(progress, "sweep", "runs" if executor is None else "chunks")
    try:
        rows = _study.sweep_chunks(docs, names, record, executor, size, workers, callback)
    finally:
        if isinstance(callback, _Bar):
            callback.close()
    if record == "summary":
        return _study.summary_frame(rows, names)
    results: list[Result | BracingError] = []
    for i, r in enumerate(rows):
        if isinstance(r, _study._ErrorText):
            e = BracingError(f"scenario {i} ({names[i]!r}): {r}")
            e.index = i
            r = e
        results.append(r)
    return _raise_first(results, errors)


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
