"""Specifications: contacts, trajectories, motion tasks and controllers, as plain Python objects.

These classes describe things; the Rust core builds and runs them. Each is a mutable dataclass
whose fields mirror the core's scenario-file format one to one (``to_dict()`` gives that form,
``*_from_dict`` reads it back), so a scenario read from a file, changed in Python and written
again loses nothing. Assigning a field checks and normalizes the value at once (numbers become
``float``, 3-vectors ``tuple[float, float, float]``, joint-space vectors ``list[float]``,
names are checked against the allowed choices) and raises :class:`bracing.InputError` naming the
field; an unknown attribute name raises ``AttributeError`` (so a typo cannot pass silently).
Whether the values fit a particular model (point names, vector lengths, positive radii, ...) is
checked by the core when the object is used (``BracedSystem(...)``, ``Scenario.run()``).

SI units throughout: m, s, N, N·m, rad.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal, TypeAlias, cast

import numpy as np
import numpy.typing as npt

from ._bracing import InputError, _sample_trajectory

__all__ = [
    "BracingController",
    "Circle",
    "Constant",
    "ConstantInput",
    "Contact",
    "ControllerSpec",
    "DampedLeastSquares",
    "GravityCompensation",
    "Line",
    "PlaneContact",
    "Sampled",
    "SphereContact",
    "Task",
    "Trajectory",
    "VoltageLaw",
    "contact_from_dict",
    "controller_from_dict",
    "trajectory_from_dict",
]

Vec3: TypeAlias = tuple[float, float, float]

if TYPE_CHECKING:  # (string choices; stubtest cannot compare Literal aliases at runtime)
    _Form: TypeAlias = Literal["paper", "priority", "inverse_dynamics"]
    _FeedForward: TypeAlias = Literal["none", "gravity", "full"]
    _LawName: TypeAlias = Literal["quasi_static", "compensated", "predictive"]
    _LineProfile: TypeAlias = Literal["linear", "minimum_jerk"]
    _Interpolation: TypeAlias = Literal["linear", "cubic"]

# ---- field checks -------------------------------------------------------------------------

Check: TypeAlias = Callable[[str, Any], Any]


def _real(what: str, value: Any) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(f"{what} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {v}")
    return v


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


def _instance(*types: type, parse: Callable[[Any], Any] | None = None) -> Check:
    names = " or ".join(t.__name__ for t in types)

    def check(what: str, value: Any) -> Any:
        if isinstance(value, types):
            return value
        if parse is not None:
            return parse(value)
        raise InputError(f"{what} must be a {names}, got {value!r}")

    return check


class _Spec:
    """Base of the specification dataclasses: checks and normalizes every assignment."""

    _checks: ClassVar[dict[str, Check]] = {}

    if not TYPE_CHECKING:  # (hidden from type checkers, which then flag unknown attributes)

        def __setattr__(self, name: str, value: Any) -> None:
            check = type(self)._checks.get(name)
            if check is None:
                known = ", ".join(type(self)._checks)
                raise AttributeError(
                    f"{type(self).__name__} has no field {name!r} (fields: {known})"
                )
            object.__setattr__(self, name, check(f"{type(self).__name__}.{name}", value))

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form (what ``json.dumps`` writes into a scenario)."""
        raise NotImplementedError

    def to_json(self) -> str:
        """The scenario-file form as JSON text."""
        return json.dumps(self.to_dict())


def _from(what: str, d: Any, keys: Iterable[str]) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise InputError(f"{what} must be a dict, got {d!r}")
    unknown = set(d) - set(keys)
    if unknown:
        raise InputError(f"{what}: unknown field(s) {sorted(unknown)}; expected {list(keys)}")
    return d


# ---- contacts -----------------------------------------------------------------------------


@dataclass
class PlaneContact(_Spec):
    """A named point held on the plane ``n̂ · r = offset`` (n̂ = normal / |normal|).

    The plane pushes along n̂ (towards the free side); ``friction`` is the Coulomb coefficient
    K = f_t / f_n (≥ 0, the paper's K). ``name`` identifies the contact in results and errors
    (the point's name when empty). The paper's table: ``PlaneContact("elbow", friction=0.1)``.
    """

    point: str
    """The model's named point held on the plane."""
    normal: Vec3 = (0.0, 0.0, 1.0)
    """Normal (any non-zero length), pointing to the free side."""
    offset: float = 0.0
    """Signed distance of the plane from the origin along the unit normal (m)."""
    friction: float = 0.0
    """Coulomb friction coefficient K (≥ 0)."""
    name: str = ""
    """Contact name (the point's name when empty)."""

    _checks: ClassVar[dict[str, Check]] = {
        "point": _str,
        "normal": _vec3,
        "offset": _real,
        "friction": _real,
        "name": _str,
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "point": self.point,
            "friction": self.friction,
            "surface": {"type": "plane", "normal": list(self.normal), "offset": self.offset},
        }


@dataclass
class SphereContact(_Spec):
    """A named point held on a sphere of ``radius`` about ``center``.

    Outside (default): C = |r − c| − R, pushing outward; ``inside=True`` (a spherical bowl):
    C = R − |r − c|, pushing inward. ``friction`` is the Coulomb coefficient K (≥ 0).
    """

    point: str
    """The model's named point held on the sphere."""
    center: Vec3
    """Centre (m)."""
    radius: float
    """Radius (m), > 0."""
    friction: float = 0.0
    """Coulomb friction coefficient K (≥ 0)."""
    inside: bool = False
    """Whether the point is held on the inside of the sphere."""
    name: str = ""
    """Contact name (the point's name when empty)."""

    _checks: ClassVar[dict[str, Check]] = {
        "point": _str,
        "center": _vec3,
        "radius": _real,
        "friction": _real,
        "inside": _bool,
        "name": _str,
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "point": self.point,
            "friction": self.friction,
            "surface": {
                "type": "sphere",
                "center": list(self.center),
                "radius": self.radius,
                "inside": self.inside,
            },
        }


Contact: TypeAlias = PlaneContact | SphereContact


def contact_from_dict(d: dict[str, Any]) -> Contact:
    """A contact from its scenario-file form (``{"point": ..., "surface": {"type": ...}}``)."""
    d = _from("contact", d, ("name", "point", "friction", "surface"))
    surface = d.get("surface")
    kind = surface.get("type") if isinstance(surface, dict) else None
    common = {"name": d.get("name", ""), "friction": d.get("friction", 0.0)}
    if "point" not in d:
        raise InputError("contact: missing field 'point'")
    if kind == "plane":
        s = _from("contact.surface", surface, ("type", "normal", "offset"))
        return PlaneContact(d["point"], s["normal"], s.get("offset", 0.0), **common)
    if kind == "sphere":
        s = _from("contact.surface", surface, ("type", "center", "radius", "inside"))
        return SphereContact(
            d["point"], s["center"], s["radius"], inside=s.get("inside", False), **common
        )
    raise InputError(f'contact.surface must have type "plane" or "sphere", got {surface!r}')


# ---- trajectories -------------------------------------------------------------------------


class _Trajectory(_Spec):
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


@dataclass
class Constant(_Trajectory):
    """A fixed point (m)."""

    position: Vec3
    """The point (m)."""

    _checks: ClassVar[dict[str, Check]] = {"position": _vec3}

    def to_dict(self) -> dict[str, Any]:
        return {"type": "constant", "position": list(self.position)}


@dataclass
class Circle(_Trajectory):
    """``r_d = c + R (cos θ û + sin θ v̂)``, ``θ = ±2π t / T + φ``.

    Counter-clockwise seen from û × v̂ unless ``clockwise``; the defaults û = +y, v̂ = +z give the
    paper's circle in the y–z plane, counter-clockwise seen from +x. v is orthogonalized
    against u; both are normalized.
    """

    center: Vec3
    """Centre c (m)."""
    radius: float
    """Radius R (m), > 0."""
    period: float
    """Period T (s), > 0."""
    phase: float = 0.0
    """Phase φ (rad) at t = 0."""
    clockwise: bool = False
    """Run clockwise (seen from û × v̂)."""
    u: Vec3 = (0.0, 1.0, 0.0)
    """First in-plane axis."""
    v: Vec3 = (0.0, 0.0, 1.0)
    """Second in-plane axis."""

    _checks: ClassVar[dict[str, Check]] = {
        "center": _vec3,
        "radius": _real,
        "period": _real,
        "phase": _real,
        "clockwise": _bool,
        "u": _vec3,
        "v": _vec3,
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "circle",
            "center": list(self.center),
            "radius": self.radius,
            "period": self.period,
            "phase": self.phase,
            "clockwise": self.clockwise,
            "u": list(self.u),
            "v": list(self.v),
        }


@dataclass
class Line(_Trajectory):
    """A straight segment from ``from_point`` to ``to_point``, from time ``start`` for
    ``duration`` seconds; before it the point is at ``from_point``, after it at ``to_point``.

    ``profile``: ``"minimum_jerk"`` (zero velocity and acceleration at both ends, default) or
    ``"linear"`` (constant speed). In scenario files the points are ``from`` and ``to``.
    """

    from_point: Vec3
    """Start point (m)."""
    to_point: Vec3
    """End point (m)."""
    duration: float
    """Duration (s), > 0."""
    start: float = 0.0
    """Start time (s)."""
    profile: _LineProfile = "minimum_jerk"
    """Speed profile: ``"minimum_jerk"`` or ``"linear"``."""

    _checks: ClassVar[dict[str, Check]] = {
        "from_point": _vec3,
        "to_point": _vec3,
        "duration": _real,
        "start": _real,
        "profile": _choice("linear", "minimum_jerk"),
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "line",
            "from": list(self.from_point),
            "to": list(self.to_point),
            "start": self.start,
            "duration": self.duration,
            "profile": self.profile,
        }


@dataclass
class Sampled(_Trajectory):
    """Positions at given times, interpolated (``"cubic"`` Catmull–Rom Hermite, default, or
    ``"linear"``); held constant outside ``[t[0], t[-1]]``."""

    t: list[float]
    """Strictly increasing times (s), at least 2."""
    positions: list[Vec3]
    """Positions (m), one per time: shape (N, 3)."""
    interpolation: _Interpolation = "cubic"
    """``"cubic"`` or ``"linear"``."""

    _checks: ClassVar[dict[str, Check]] = {
        "t": _floats,
        "positions": _vec3s,
        "interpolation": _choice("linear", "cubic"),
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "sampled",
            "t": list(self.t),
            "positions": [list(p) for p in self.positions],
            "interpolation": self.interpolation,
        }


Trajectory: TypeAlias = Constant | Circle | Line | Sampled


def trajectory_from_dict(d: dict[str, Any]) -> Trajectory:
    """A trajectory from its scenario-file form (``{"type": "circle", ...}``)."""
    if not isinstance(d, dict):
        raise InputError(f"trajectory must be a dict, got {d!r}")
    kind = d.get("type")
    rest = {k: v for k, v in d.items() if k != "type"}
    if kind == "constant":
        _from("trajectory", rest, ("position",))
        return Constant(**rest)
    if kind == "circle":
        _from("trajectory", rest, ("center", "radius", "period", "phase", "clockwise", "u", "v"))
        return Circle(**rest)
    if kind == "line":
        _from("trajectory", rest, ("from", "to", "start", "duration", "profile"))
        rest["from_point"] = rest.pop("from", None)
        rest["to_point"] = rest.pop("to", None)
        return Line(**rest)
    if kind == "sampled":
        _from("trajectory", rest, ("t", "positions", "interpolation"))
        return Sampled(**rest)
    raise InputError(
        f'trajectory type must be "constant", "circle", "line" or "sampled", got {kind!r}'
    )


def _trajectory(what: str, value: Any) -> Trajectory:
    if isinstance(value, Constant | Circle | Line | Sampled):
        return value
    if isinstance(value, dict):
        return trajectory_from_dict(value)
    raise InputError(f"{what} must be a Constant, Circle, Line or Sampled, got {value!r}")


# ---- tasks and controllers ----------------------------------------------------------------


@dataclass
class Task(_Spec):
    """A named point following a trajectory on chosen world directions.

    ``axes``: the world directions the task controls (rows of the selection S, normalized by the
    core; 1 to 3 of them), all three when None. Gains: K_p in N/m and K_d in N·s/m for the
    Jacobian-transpose forms (``"paper"``, ``"priority"``), 1/s² and 1/s for
    ``"inverse_dynamics"``.
    """

    point: str
    """The model's named point."""
    kp: float
    """Position gain K_p (≥ 0)."""
    kd: float
    """Velocity gain K_d (≥ 0)."""
    trajectory: Trajectory
    """The desired trajectory r_d(t)."""
    axes: list[Vec3] | None = None
    """Controlled world directions, or None for all three."""

    _checks: ClassVar[dict[str, Check]] = {
        "point": _str,
        "kp": _real,
        "kd": _real,
        "trajectory": _trajectory,
        "axes": _optional(_vec3s),
    }

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "point": self.point,
            "kp": self.kp,
            "kd": self.kd,
            "trajectory": self.trajectory.to_dict(),
        }
        if self.axes is not None:
            d["axes"] = [list(a) for a in self.axes]
        return d


def task_from_dict(d: dict[str, Any]) -> Task:
    """A task from its scenario-file form."""
    d = _from("task", d, ("point", "axes", "kp", "kd", "trajectory"))
    return Task(**d)


def _tasks(what: str, value: Any) -> list[Task]:
    if isinstance(value, Task | dict) or not isinstance(value, Iterable):
        raise InputError(f"{what} must be a list of Task, got {value!r}")
    out = []
    for i, t in enumerate(value):
        if isinstance(t, dict):
            t = task_from_dict(t)
        if not isinstance(t, Task):
            raise InputError(f"{what}[{i}] must be a Task, got {t!r}")
        out.append(t)
    return out


@dataclass
class VoltageLaw(_Spec):
    """How a controller turns its desired torque into a voltage in voltage actuation.

    With the desired current i_d = τ_d / K_m:

    - ``"quasi_static"``: v = R i_d + K_m q̇ (the steady-state motor model);
    - ``"compensated"``: v = R i_d + K_m q̇ + L di_d/dt + k_i (i_d − i), with the current
      feedback gain k_i = ``current_gain`` (V/A; 0 disables the feedback);
    - ``"predictive"``: deadbeat current control over the zero-order-hold step.

    ``current_gain`` is used by ``"compensated"`` only. A field that takes a VoltageLaw also
    accepts the law's name (``"predictive"``).
    """

    law: _LawName = "quasi_static"
    """``"quasi_static"``, ``"compensated"`` or ``"predictive"``."""
    current_gain: float = 0.0
    """Current feedback gain k_i (V/A) of the compensated law."""

    _checks: ClassVar[dict[str, Check]] = {
        "law": _choice("quasi_static", "compensated", "predictive"),
        "current_gain": _real,
    }

    def to_dict(self) -> dict[str, Any]:
        if self.law == "compensated":
            return {"law": "compensated", "current_gain": self.current_gain}
        return {"law": self.law}


def voltage_law_from_dict(d: dict[str, Any]) -> VoltageLaw:
    """A voltage law from its scenario-file form (``{"law": "compensated", ...}``)."""
    d = _from("voltage_law", d, ("law", "current_gain"))
    return VoltageLaw(**d)


def _voltage_law(what: str, value: Any) -> VoltageLaw:
    if isinstance(value, VoltageLaw):
        return value
    if isinstance(value, str):
        law = _choice("quasi_static", "compensated", "predictive")(what, value)
        return VoltageLaw(cast("_LawName", law))
    if isinstance(value, dict):
        return voltage_law_from_dict(value)
    raise InputError(f"{what} must be a VoltageLaw or a law name, got {value!r}")


@dataclass
class DampedLeastSquares(_Spec):
    """Damped least squares of the priority and inverse-dynamics forms.

    With σ the smallest singular value of a task map B_k, the damping is
    λ² = λ_max² (1 − (σ/ε)²) when σ < ε, else 0. A field that takes it also accepts a tuple
    ``(lambda_max, threshold)``.
    """

    lambda_max: float = 0.5
    """Largest damping λ_max (units of the singular values of B_k)."""
    threshold: float = 0.5
    """Singular value ε below which damping starts."""

    _checks: ClassVar[dict[str, Check]] = {"lambda_max": _real, "threshold": _real}

    def to_dict(self) -> dict[str, Any]:
        return {"lambda_max": self.lambda_max, "threshold": self.threshold}


def _damping(what: str, value: Any) -> DampedLeastSquares:
    if isinstance(value, DampedLeastSquares):
        return value
    if isinstance(value, dict):
        return DampedLeastSquares(**_from(what, value, ("lambda_max", "threshold")))
    if isinstance(value, tuple | list) and len(value) == 2:
        return DampedLeastSquares(value[0], value[1])
    raise InputError(
        f"{what} must be a DampedLeastSquares or a tuple (lambda_max, threshold), got {value!r}"
    )


@dataclass(kw_only=True)
class BracingController(_Spec):
    """The bracing position/force controller (paper section 3) and its corrected forms.

    With f_n = a − bᵀτ, the force part τ_f = (bᵀ)⁺(a − f_nd) sets the contact forces to
    ``force_target`` exactly; the motion ``tasks`` (in priority order; the paper: hand, then
    elbow) are added in the null space of bᵀ in one of three forms:

    - ``"paper"``: eqs. (42)–(45) as printed, exactly two tasks; the second (elbow) term
      vanishes identically (M₁M₂ = 0), as the shared README explains;
    - ``"priority"``: force, then each task in the dynamically consistent null space of
      everything above it (Jacobian-transpose PD terms);
    - ``"inverse_dynamics"``: computed torque on the constrained system, tasks in priority,
      damped least squares near singularities (gains are then accelerations).

    ``feedforward`` (paper and priority forms): ``"none"`` (the paper), ``"gravity"``
    (M₁(g − J_cᵀ f_nd)) or ``"full"`` (M₁(n − J_cᵀ f_nd)). ``null_damping``: joint-velocity
    damping (N·m·s/rad) in the null space left after all tasks (priority and inverse-dynamics
    forms). ``voltage_law``: torque → voltage in voltage actuation.
    """

    form: _Form = "paper"
    """``"paper"``, ``"priority"`` or ``"inverse_dynamics"``."""
    force_target: list[float]
    """Desired normal force per contact f_nd (N), shape (p,)."""
    tasks: list[Task]
    """Motion tasks in priority order."""
    feedforward: _FeedForward = "none"
    """``"none"``, ``"gravity"`` or ``"full"``."""
    damping: DampedLeastSquares = field(default_factory=DampedLeastSquares)
    """Damped least squares (priority and inverse-dynamics forms)."""
    null_damping: float = 0.0
    """Null-space joint damping (N·m·s/rad)."""
    voltage_law: VoltageLaw = field(default_factory=VoltageLaw)
    """Torque → voltage law in voltage actuation."""

    _checks: ClassVar[dict[str, Check]] = {
        "form": _choice("paper", "priority", "inverse_dynamics"),
        "force_target": _floats,
        "tasks": _tasks,
        "feedforward": _choice("none", "gravity", "full"),
        "damping": _damping,
        "null_damping": _real,
        "voltage_law": _voltage_law,
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "bracing",
            "form": self.form,
            "force_target": list(self.force_target),
            "tasks": [t.to_dict() for t in self.tasks],
            "feedforward": self.feedforward,
            "damping": self.damping.to_dict(),
            "null_damping": self.null_damping,
            "voltage_law": self.voltage_law.to_dict(),
        }


@dataclass
class GravityCompensation(_Spec):
    """Gravity compensation τ = g(q) (plus D̃ q̇ with ``compensate_damping``), converted to the
    actuation's input (τ / K_m in current mode, ``voltage_law`` in voltage mode)."""

    compensate_damping: bool = False
    """Also cancel the joint viscous friction D̃ q̇."""
    voltage_law: VoltageLaw = field(default_factory=VoltageLaw)
    """Torque → voltage law in voltage actuation."""

    _checks: ClassVar[dict[str, Check]] = {
        "compensate_damping": _bool,
        "voltage_law": _voltage_law,
    }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "gravity_compensation",
            "compensate_damping": self.compensate_damping,
            "voltage_law": self.voltage_law.to_dict(),
        }


@dataclass
class ConstantInput(_Spec):
    """A constant input ``u`` in the actuation's units (N·m, A or V), shape (s,)."""

    u: list[float]
    """The input, shape (s,)."""

    _checks: ClassVar[dict[str, Check]] = {"u": _floats}

    def to_dict(self) -> dict[str, Any]:
        return {"type": "constant", "u": list(self.u)}


ControllerSpec: TypeAlias = BracingController | GravityCompensation | ConstantInput


def controller_from_dict(d: dict[str, Any]) -> ControllerSpec:
    """A built-in controller from its scenario-file form (``{"type": "bracing", ...}``)."""
    if not isinstance(d, dict):
        raise InputError(f"controller must be a dict, got {d!r}")
    kind = d.get("type")
    rest = {k: v for k, v in d.items() if k != "type"}
    if kind == "bracing":
        _from(
            "controller",
            rest,
            (
                "form",
                "force_target",
                "tasks",
                "feedforward",
                "damping",
                "null_damping",
                "voltage_law",
            ),
        )
        return BracingController(**rest)
    if kind == "gravity_compensation":
        _from("controller", rest, ("compensate_damping", "voltage_law"))
        return GravityCompensation(**rest)
    if kind == "constant":
        _from("controller", rest, ("u",))
        return ConstantInput(**rest)
    raise InputError(
        f'controller type must be "bracing", "gravity_compensation" or "constant", got {kind!r}'
    )
