"""Hypothesis on the array boundary: every function taking arrays, given an array in any shape,
dtype, memory layout or with NaN/inf entries, returns the result of the plain float64 call or
raises InputError (a bad shape, dtype or value) — never a crash, a wrong value or another
exception class.

Each example takes a valid call (random finite state of the paper arm), re-expresses one
argument (list, tuple, integer or float32 dtype, big-endian, a strided or reversed view, a
Fortran-ordered copy, a 0-d or 2-D or wrong-length array, a complex, bool, object or str array,
NaN/inf or huge entries) and compares with the reference call on the same values as contiguous
float64.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bracing

S = 4
MODEL = bracing.Model.paper_arm()
CONTACT = bracing.ContactSpec("elbow", bracing.Plane(), friction=0.1, name="elbow_on_table")
SYSTEM = bracing.BracedSystem(MODEL, [CONTACT], "voltage")
GC = {"type": "gravity_compensation"}
SCENARIO_FIELDS = ("q", "qd")

# Each case: a name, the argument names, and the call.
Call = Callable[..., Any]
CASES: list[tuple[str, tuple[str, ...], Call]] = [
    ("rnea", ("q", "qd", "qdd"), MODEL.rnea),
    ("bias", ("q", "qd"), MODEL.bias),
    ("gravity_torques", ("q",), MODEL.gravity_torques),
    ("damping_torques", ("qd",), MODEL.damping_torques),
    ("mass_matrix", ("q",), MODEL.mass_matrix),
    ("point_position", ("q",), lambda q: MODEL.point_position(q, "hand")),
    ("point_velocity", ("q", "qd"), lambda q, qd: MODEL.point_velocity(q, qd, "hand")),
    ("point_jacobian", ("q",), lambda q: MODEL.point_jacobian(q, "elbow")),
    ("point_drift", ("q", "qd"), lambda q, qd: MODEL.point_drift(q, qd, "hand")),
    ("forward_dynamics", ("q", "qd", "u", "current"), SYSTEM.forward_dynamics),
    ("reaction_coefficients", ("q", "qd"), SYSTEM.reaction_coefficients),
    ("augmented_matrix", ("q", "qd", "u", "current"), SYSTEM.augmented_matrix),
    ("constrained_map", ("q", "qd"), SYSTEM.constrained_map),
    ("contact_jacobian", ("q",), SYSTEM.contact_jacobian),
    ("terms", ("q", "qd"), SYSTEM.terms),
    ("control", ("q", "qd", "current"), lambda q, qd, i: SYSTEM.control(GC, 0.0, q, qd, i)),
]


def flatten(value: Any) -> Any:
    """The result as plain arrays, for comparison (tuples, records and term objects)."""
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, tuple):
        return tuple(flatten(v) for v in value)
    if isinstance(value, bracing.ForwardDynamics):
        return flatten(tuple(value))
    if isinstance(value, bracing.SystemTerms):
        names = [n for n in dir(value) if not n.startswith("_")]
        return tuple(flatten(getattr(value, n)) for n in names)
    return value


def outcome(call: Call, args: list[Any]) -> tuple[str, Any]:
    """("ok", the flattened result) or ("error", the exception class)."""
    try:
        return "ok", flatten(call(*args))
    except bracing.BracingError as e:
        return "error", type(e)


def same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple):
        return (
            isinstance(b, tuple)
            and len(a) == len(b)
            and all(same(x, y) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.shape == b.shape
            and b.dtype == np.float64
            and bool(np.array_equal(a, b, equal_nan=True))
        )
    return bool(a == b)


finite = st.floats(-3.0, 3.0, allow_nan=False, width=64)
states = st.lists(finite, min_size=S, max_size=S).map(np.array)

# Same values, another representation: the result must equal the float64 call.
SAME_VALUES: list[tuple[str, Callable[[np.ndarray], Any]]] = [
    ("list", lambda a: [float(x) for x in a]),
    ("tuple", lambda a: tuple(float(x) for x in a)),
    ("list of numpy scalars", lambda a: list(a)),
    ("big-endian", lambda a: a.astype(">f8")),
    ("strided view", lambda a: np.repeat(a, 2)[::2]),
    ("reversed view", lambda a: a[::-1].copy()[::-1]),
    ("fortran copy", lambda a: np.asfortranarray(a)),
    ("unaligned", lambda a: np.frombuffer(b"\0" + a.tobytes(), dtype=np.float64, offset=1)),
    ("read-only", lambda a: _readonly(a)),
]


def _readonly(a: np.ndarray) -> np.ndarray:
    b: np.ndarray = a.copy()
    b.flags.writeable = False
    return b


# Values changed by the representation: compare with the float64 call on the changed values.
CONVERTED: list[tuple[str, Callable[[np.ndarray], np.ndarray]]] = [
    ("int64", lambda a: np.round(a).astype(np.int64)),
    ("int8", lambda a: np.round(a).astype(np.int8)),
    ("uint16", lambda a: np.abs(np.round(a)).astype(np.uint16)),
    ("float32", lambda a: a.astype(np.float32)),
    ("float16", lambda a: a.astype(np.float16)),
]

# Always an InputError.
BAD: list[tuple[str, Callable[[np.ndarray], Any]]] = [
    ("0-d", lambda a: np.float64(a[0])),
    ("python float", lambda a: float(a[0])),
    ("short", lambda a: a[:-1]),
    ("long", lambda a: np.append(a, 0.0)),
    ("empty", lambda a: np.zeros(0)),
    ("column", lambda a: a.reshape(-1, 1)),
    ("row", lambda a: a.reshape(1, -1)),
    ("2-D fortran", lambda a: np.asfortranarray(np.stack([a, a]))),
    ("complex", lambda a: a.astype(complex)),
    ("bool", lambda a: a > 0),
    ("object", lambda a: a.astype(object)),
    ("str", lambda a: a.astype(str)),
    ("nested list", lambda a: [[float(x)] for x in a]),
    ("ragged", lambda a: [1.0, [2.0, 3.0], 4.0, 5.0]),
    ("None entry", lambda a: [None, *a[1:]]),
    ("string", lambda a: "1234"),
    ("dict", lambda a: {"q": a}),
]


@st.composite
def non_finite(draw: st.DrawFn, a: np.ndarray) -> np.ndarray:
    """`a` with some entries NaN or ±inf (at least one)."""
    b: np.ndarray = a.copy()
    mask = draw(st.lists(st.booleans(), min_size=S, max_size=S).filter(any))
    values = draw(st.lists(st.sampled_from([np.nan, np.inf, -np.inf]), min_size=S, max_size=S))
    for k in range(S):
        if mask[k]:
            b[k] = values[k]
    return b


SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


@st.composite
def calls(draw: st.DrawFn) -> tuple[tuple[str, ...], Call, list[Any], int]:
    """A case with valid arguments and the index of the argument to re-express."""
    _, names, call = draw(st.sampled_from(CASES))
    args = [draw(states) for _ in names]
    return names, call, args, draw(st.integers(0, len(names) - 1))


def _same_error(a: tuple[str, Any], b: tuple[str, Any]) -> bool:
    return a[0] == b[0] == "error" and a[1] is b[1]


@SETTINGS
@given(c=calls(), form=st.sampled_from(SAME_VALUES))
def test_same_values_in_any_layout_give_the_float64_result(
    c: tuple[tuple[str, ...], Call, list[Any], int], form: tuple[str, Callable[[np.ndarray], Any]]
) -> None:
    _, call, args, k = c
    reference = outcome(call, args)
    args[k] = form[1](args[k])
    got = outcome(call, args)
    assert same(got, reference) or _same_error(got, reference), form[0]


@SETTINGS
@given(c=calls(), form=st.sampled_from(CONVERTED))
def test_other_real_dtypes_are_converted(
    c: tuple[tuple[str, ...], Call, list[Any], int], form: tuple[str, Callable[[np.ndarray], Any]]
) -> None:
    _, call, args, k = c
    converted = form[1](args[k])
    reference_args = list(args)
    reference_args[k] = converted.astype(np.float64)
    args[k] = converted
    got, want = outcome(call, args), outcome(call, reference_args)
    assert same(got, want) or _same_error(got, want), form[0]


@SETTINGS
@given(c=calls(), form=st.sampled_from(BAD))
def test_bad_shapes_and_dtypes_raise_input_error(
    c: tuple[tuple[str, ...], Call, list[Any], int], form: tuple[str, Callable[[np.ndarray], Any]]
) -> None:
    names, call, args, k = c
    args[k] = form[1](args[k])
    with pytest.raises(bracing.InputError, match=names[k]):
        call(*args)


@SETTINGS
@given(c=calls(), data=st.data())
def test_nan_and_inf_raise_input_error_naming_the_argument(
    c: tuple[tuple[str, ...], Call, list[Any], int], data: Any
) -> None:
    names, call, args, k = c
    args[k] = data.draw(non_finite(args[k]))
    with pytest.raises(bracing.InputError, match=rf"{names[k]}\[\d\] is not finite"):
        call(*args)


@SETTINGS
@given(c=calls(), huge=st.sampled_from([1e200, -1e200, 1e300, 1.7e308, 1e155]))
def test_huge_finite_values_give_finite_results_or_input_error(
    c: tuple[tuple[str, ...], Call, list[Any], int], huge: float
) -> None:
    names, call, args, k = c
    reference = outcome(call, args)
    args[k] = np.full(S, huge)
    kind, value = outcome(call, args)
    if kind == "error":
        # InputError, or the error the state gives with any input (a singular contact at q).
        assert issubclass(value, bracing.InputError) or reference == (kind, value), value
    else:
        for x in _leaves(value):
            assert np.all(np.isfinite(x)), (names[k], huge)


def _leaves(value: Any) -> list[Any]:
    if isinstance(value, tuple):
        return [leaf for v in value for leaf in _leaves(v)]
    return [value]


@SETTINGS
@given(form=st.sampled_from(SAME_VALUES + [(n, f) for n, f in CONVERTED]), base=states)
def test_scenario_vector_fields_take_any_real_array(
    form: tuple[str, Callable[[np.ndarray], Any]], base: np.ndarray
) -> None:
    value = form[1](base)
    expected = np.asarray(value, dtype=np.float64)
    for field in SCENARIO_FIELDS:
        sc = bracing.Scenario.paper()
        setattr(sc.initial, field, value)
        assert np.array_equal(np.asarray(getattr(sc.initial, field), dtype=np.float64), expected)


@SETTINGS
@given(form=st.sampled_from(BAD[2:]), base=states)
def test_scenario_vector_fields_reject_bad_arrays(
    form: tuple[str, Callable[[np.ndarray], Any]], base: np.ndarray
) -> None:
    sc = bracing.Scenario.paper()
    try:
        sc.initial.q = form[1](base)
    except bracing.InputError:
        return
    sc.simulation.duration = 2 * sc.simulation.dt
    with pytest.raises(bracing.InputError, match="q"):
        sc.run()
