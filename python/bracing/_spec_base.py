"""The runtime behind the generated specification classes (``bracing._specs``).

``_specs.py`` is generated from the core's JSON Schema (``python/codegen/generate.py``); this
module is what it is made of, written by hand once:

- the field checks (``_real``, ``_vec3``, ...), which normalize a value (numbers become
  ``float``, 3-vectors ``tuple[float, float, float]``, joint-space vectors ``list[float]``) or
  raise :class:`bracing.InputError` naming the field;
- :class:`Field`, the descriptor of one field: it runs the check on every assignment and knows
  the field's key in the scenario-file form;
- :class:`Spec`, the base class: keyword/positional construction with the core's defaults,
  ``to_dict`` / ``from_dict`` (the scenario-file form), equality, ``repr``, and an
  ``AttributeError`` for unknown attribute names (so a typo cannot pass silently);
- the hooks for the three values that are more than data: the model source (a name, a path or
  a :class:`bracing.Model`), the initial currents (``"controller"``, ``"zero"`` or currents)
  and a trajectory's ``sample()``.

Whether the values fit a particular model (point names, vector lengths, positive radii, ...) is
checked by the core when the object is used (``BracedSystem(...)``, ``Scenario.run()``).
"""

from __future__ import annotations

import copy
import json
import math
import numbers
import os
from collections.abc import Callable, Iterable, Mapping
from typing import (
    TYPE_CHECKING,
    Any,
    ClassVar,
    Generic,
    Protocol,
    TypeAlias,
    TypeVar,
    get_args,
    overload,
    runtime_checkable,
)

import numpy as np
import numpy.typing as npt

from ._bracing import ControlState, InputError, Model, _sample_trajectory

if TYPE_CHECKING:
    from typing_extensions import Self

Vec3: TypeAlias = tuple[float, float, float]
Check: TypeAlias = Callable[[str, Any], Any]

G = TypeVar("G")
S = TypeVar("S")

# ---- field checks -------------------------------------------------------------------------


def _real(what: str, value: Any) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(f"{what} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {v}")
    return v


def _int(what: str, value: Any) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise InputError(f"{what} must be an integer, got {value!r}")
    return int(value)


def _bool(what: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{what} must be True or False, got {value!r}")
    return bool(value)


def _str(what: str, value: Any) -> str:
    if not isinstance(value, str):
        raise InputError(f"{what} must be a str, got {value!r}")
    return value


def _choice(*choices: str) -> Check:
    def check(what: str, value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            allowed = ", ".join(repr(c) for c in choices)
            raise InputError(f"{what} must be one of {allowed}; got {value!r}")
        return str(value)

    return check


def _array(what: str, value: Any, shape: str) -> npt.NDArray[np.float64]:
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as e:  # ragged lists
        raise InputError(f"{what} must be an array of shape {shape} of real numbers: {e}") from e
    if a.dtype.kind not in "iuf":
        raise InputError(
            f"{what} must be an array of shape {shape} of real numbers, got dtype {a.dtype}"
        )
    a = a.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(a.ravel()))
    if bad.size:
        raise InputError(f"{what} must be finite, got {a.ravel()[bad[0]]} at index {bad[0]}")
    return a


def _floats(what: str, value: Any) -> list[float]:
    """A 1-D vector of any length (joint-space vectors, force targets)."""
    a = _array(what, value, "(n,)")
    if a.ndim != 1:
        raise InputError(f"{what} must be a 1-D array of shape (n,), got shape {a.shape}")
    return [float(v) for v in a]


def _vec3(what: str, value: Any) -> Vec3:
    a = _array(what, value, "(3,)")
    if a.shape != (3,):
        raise InputError(f"{what} must be an array of shape (3,), got shape {a.shape}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _vec3s(what: str, value: Any) -> list[Vec3]:
    a = _array(what, value, "(n, 3)")
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputError(f"{what} must be an array of shape (n, 3), got shape {a.shape}")
    return [(float(r[0]), float(r[1]), float(r[2])) for r in a]


def _optional(check: Check) -> Check:
    def optional(what: str, value: Any) -> Any:
        return None if value is None else check(what, value)

    return optional


def _struct(c: type[Spec]) -> Check:
    """A nested object: an instance, its scenario-file form (a dict), or its fields as a
    tuple in order (``(alpha, beta)``)."""

    def check(what: str, value: Any) -> Spec:
        if isinstance(value, c):
            return value
        if isinstance(value, Mapping):
            return c.from_dict(value, what)
        if isinstance(value, tuple | list):  # the fields in their order, defaults included
            names = list(c._fields)
            if len(value) > len(names):
                raise InputError(f"{what}: {c.__name__} has {len(names)} fields, got {value!r}")
            try:
                return c(**dict(zip(names, value, strict=False)))
            except TypeError as e:
                raise InputError(f"{what}: {e}") from None
        raise InputError(f"{what} must be a {c.__name__} or a dict, got {value!r}")

    return check


def _union(name: str, union: Any) -> Check:
    """One of the variants of a tagged enum (``union``: ``Plane | Sphere``): an instance of a
    variant, its scenario-file form (a dict with the tag), or the tag alone for a variant whose
    fields all have defaults."""
    classes: tuple[type[Spec], ...] = get_args(union) or (union,)

    def check(what: str, value: Any) -> Spec:
        if isinstance(value, classes):
            return value
        key = classes[0]._tag[0]
        tags = {c._tag[1]: c for c in classes}
        tag = value.get(key) if isinstance(value, Mapping) else value
        cls = tags.get(tag) if isinstance(tag, str) else None
        if cls is None:
            allowed = ", ".join(c.__name__ for c in classes)
            raise InputError(
                f"{what} must be a {name} ({allowed}), its dict form with {key!r} one of "
                f"{list(tags)}, or such a name; got {value!r}"
            )
        if isinstance(value, Mapping):
            return cls.from_dict(value, what)
        try:
            return cls()
        except TypeError:
            raise InputError(f"{what}: {cls.__name__} needs its fields, not only {tag!r}") from None

    return check


def _list_of(item: Check) -> Check:
    def check(what: str, value: Any) -> list[Any]:
        if isinstance(value, str | Mapping | Spec) or not isinstance(value, Iterable):
            raise InputError(f"{what} must be a list, got {value!r}")
        return [item(f"{what}[{i}]", v) for i, v in enumerate(value)]

    return check


# ---- hooks: values that are more than data ------------------------------------------------


def _model_source(what: str, value: Any) -> str | Model:
    if isinstance(value, Model):
        return value
    if isinstance(value, str | os.PathLike):
        return os.fspath(value)
    if isinstance(value, Mapping):  # an inline model in a scenario document
        return Model.from_json(json.dumps(value, allow_nan=False))
    raise InputError(
        f'{what} must be "paper_arm", a model file path or a bracing.Model, got {value!r}'
    )


def _dump_model_source(value: str | Model) -> Any:
    return json.loads(value.to_json()) if isinstance(value, Model) else value


InitialCurrent: TypeAlias = str | list[float]


def _initial_current(what: str, value: Any) -> InitialCurrent:
    if isinstance(value, str) and value in ("controller", "zero"):
        return value
    if isinstance(value, str):
        raise InputError(f'{what} must be "controller", "zero" or currents (A), got {value!r}')
    if isinstance(value, Mapping) and set(value) == {"given"}:  # the scenario-file form
        value = value["given"]
    return _floats(what, value)


def _dump_initial_current(value: InitialCurrent) -> Any:
    return value if isinstance(value, str) else {"given": list(value)}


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
      ``initial.current="controller"``, the current (A) the first call asked for, to start the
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


def _or_python_controller(builtin: Check) -> Check:
    """A built-in controller (``builtin``'s values) or a Python :class:`Controller`."""

    def check(what: str, value: Any) -> Any:
        if not isinstance(value, Spec | Mapping | str) and callable(
            getattr(value, "control", None)
        ):
            return value
        try:
            return builtin(what, value)
        except InputError as e:
            raise InputError(f"{e}; or a Python object with a control(t, state) method") from None

    return check


# ---- the descriptor and the base class ----------------------------------------------------


class Field(Generic[G, S]):
    """One field of a :class:`Spec`: reading gives the normalized value (type ``G``);
    assigning accepts ``S`` and runs the check. ``key`` is the name in the scenario-file form
    (the attribute name, or with a trailing underscore dropped for Python keywords:
    ``from_`` is ``from``)."""

    def __init__(
        self,
        check: Check,
        doc: str,
        *,
        required: bool = True,
        default: Any = None,
        none_is_default: bool = False,
        dump: Callable[[Any], Any] | None = None,
    ) -> None:
        self.check, self.__doc__ = check, doc
        self.required, self.default, self.dump = required, default, dump
        self.none_is_default = none_is_default
        self.name = self.key = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.key = name, name.removesuffix("_") if name.endswith("_") else name

    @overload
    def __get__(self, obj: None, owner: type) -> Field[G, S]: ...
    @overload
    def __get__(self, obj: object, owner: type) -> G: ...
    def __get__(self, obj: object | None, owner: type) -> Field[G, S] | G:
        if obj is None:
            return self
        try:
            return obj.__dict__[self.name]  # type: ignore[no-any-return]
        except KeyError:
            raise AttributeError(self.name) from None

    def __set__(self, obj: object, value: S) -> None:
        obj.__dict__[self.name] = self.check(f"{type(obj).__name__}.{self.name}", value)


def _dump(value: Any) -> Any:
    if isinstance(value, Spec):
        return value.to_dict()
    if isinstance(value, tuple | list):
        return [_dump(v) for v in value]
    return value


class Spec:
    """Base of the specification classes: checks and normalizes every assignment."""

    _fields: ClassVar[dict[str, Field[Any, Any]]] = {}
    _tag: ClassVar[tuple[str, str]] = ("", "")
    """(key, value) of a tagged-enum variant: ``("type", "circle")``; empty otherwise."""
    _extra: ClassVar[tuple[str, ...]] = ()
    """Plain attributes beside the fields (not in the scenario-file form)."""

    def __init_subclass__(cls) -> None:
        super().__init_subclass__()
        own = {k: v for k, v in vars(cls).items() if isinstance(v, Field)}
        cls._fields = {**cls._fields, **own}

    def _init(self, values: dict[str, Any]) -> None:
        """Sets every field from ``__init__``'s arguments (None for a list or an object: the
        core's default, a fresh copy of it)."""
        for name, f in self._fields.items():
            v = values[name]
            setattr(self, name, copy.deepcopy(f.default) if v is None and f.none_is_default else v)

    if not TYPE_CHECKING:  # (hidden from type checkers, which then flag unknown attributes)

        def __setattr__(self, name: str, value: Any) -> None:
            if name not in self._fields and name not in self._extra:
                known = ", ".join(self._fields)
                raise AttributeError(
                    f"{type(self).__name__} has no field {name!r} (fields: {known})"
                )
            object.__setattr__(self, name, value)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(getattr(self, n) == getattr(other, n) for n in self._fields)

    __hash__ = None  # type: ignore[assignment]  # mutable

    def __repr__(self) -> str:
        fields = ", ".join(f"{n}={getattr(self, n)!r}" for n in self._fields)
        return f"{type(self).__name__}({fields})"

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form (what ``json.dumps`` writes into a scenario document)."""
        d: dict[str, Any] = {self._tag[0]: self._tag[1]} if self._tag[0] else {}
        for f in self._fields.values():
            v = getattr(self, f.name)
            d[f.key] = f.dump(v) if f.dump is not None and v is not None else _dump(v)
        return d

    def to_json(self) -> str:
        """The scenario-file form as JSON text."""
        return json.dumps(self.to_dict(), allow_nan=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], what: str | None = None) -> Self:
        """An object from its scenario-file form (as ``to_dict`` returns it). InputError for
        a field that is not one of this class's, a missing field or a wrong value."""
        return cls._from_fields(d, what or cls.__name__)

    @classmethod
    def _from_fields(cls, d: Mapping[str, Any], what: str) -> Self:
        if not isinstance(d, Mapping):
            raise InputError(f"{what} must be a dict, got {d!r}")
        keys = {f.key: f.name for f in cls._fields.values()}
        tag_key, tag = cls._tag
        if tag_key and d.get(tag_key, tag) != tag:
            raise InputError(f"{what}: {tag_key!r} must be {tag!r}, got {d[tag_key]!r}")
        unknown = [k for k in d if k not in keys and k != tag_key]
        if unknown:
            raise InputError(f"{what}: unknown field(s) {unknown}; expected {list(keys)}")
        missing = [k for k, n in keys.items() if cls._fields[n].required and k not in d]
        if missing:
            raise InputError(f"{what}: missing field(s) {missing}")
        return cls(**{keys[k]: v for k, v in d.items() if k != tag_key})


class TrajectoryBase(Spec):
    """Base of the trajectory classes: ``sample(t)`` through the core."""

    def sample(
        self, t: float | npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The desired position (m), velocity (m/s) and acceleration (m/s²) at time(s) ``t``.

        Shapes (3,) each for a scalar ``t``, (N, 3) each for ``t`` of shape (N,). Computed by the
        core (the same code the controllers use); raises InputError for invalid parameters.
        """
        ts = _array("t", t, "() or (N,)")
        if ts.ndim > 1:
            raise InputError(f"t must be a scalar or of shape (N,), got shape {ts.shape}")
        p, v, a = _sample_trajectory(self.to_json(), np.atleast_1d(ts))
        if ts.ndim == 0:
            return p[0], v[0], a[0]
        return p, v, a
