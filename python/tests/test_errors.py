"""Bad inputs raise the documented exceptions with helpful messages; nothing panics."""

from __future__ import annotations

import copy
import pathlib
import pickle
import re
import threading
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import numpy as np
import pytest
from conftest import MODEL_FILES

import bracing

Q = bracing.PAPER_INITIAL_Q


@pytest.fixture(scope="module")
def model() -> bracing.Model:
    return bracing.Model.paper_arm()


# ---- the hierarchy ------------------------------------------------------------------------


def test_exception_hierarchy() -> None:
    for cls in (
        bracing.ModelError,
        bracing.InputError,
        bracing.ContactError,
        bracing.SimulationError,
    ):
        assert issubclass(cls, bracing.BracingError)
        assert cls.__module__ == "bracing"
    assert issubclass(bracing.BracingError, Exception)
    assert issubclass(bracing.InputError, ValueError)
    assert not issubclass(bracing.ModelError, ValueError)


def test_exceptions_pickle() -> None:
    for cls in (bracing.ModelError, bracing.InputError, bracing.BracingError):
        e = pickle.loads(pickle.dumps(cls("message")))
        assert type(e) is cls and str(e) == "message"


# ---- array arguments ----------------------------------------------------------------------


def expect_input_error(pattern: str) -> AbstractContextManager[Any]:
    return pytest.raises(bracing.InputError, match=pattern)


@pytest.mark.parametrize(
    ("bad", "shape"),
    [
        (np.zeros(3), "(3,)"),
        (np.zeros(5), "(5,)"),
        (np.zeros(0), "(0,)"),
        (np.zeros((4, 1)), "(4, 1)"),
        (np.zeros((1, 4)), "(1, 4)"),
        (np.zeros((2, 2)), "(2, 2)"),
        (np.float64(0.5), "()"),
        (0.5, "()"),
        ([1.0, 2.0, 3.0], "(3,)"),
        ([[1.0, 2.0, 3.0, 4.0]], "(1, 4)"),
    ],
)
def test_wrong_shapes_name_argument_and_expected_shape(
    model: bracing.Model, bad: Any, shape: str
) -> None:
    message = rf"^qd must be a 1-D array of shape \(4,\), got shape {re.escape(shape)}$"
    with expect_input_error(message):
        model.rnea(Q, bad, Q)
    with pytest.raises(ValueError, match=r"qd must be a 1-D array of shape \(4,\)"):
        model.point_velocity(Q, bad, "hand")


@pytest.mark.parametrize("argument", ["q", "qd", "qdd"])
def test_each_argument_is_named(model: bracing.Model, argument: str) -> None:
    args = {"q": Q, "qd": Q, "qdd": Q, argument: np.zeros(2)}
    with expect_input_error(rf"^{argument} must be a 1-D array of shape \(4,\), got shape \(2,\)"):
        model.rnea(args["q"], args["qd"], args["qdd"])


@pytest.mark.parametrize(
    "dtype", ["int8", "int32", "int64", "uint8", "uint64", "float16", "float32", ">f8", "<f8"]
)
def test_integer_and_float_dtypes_are_converted(model: bracing.Model, dtype: str) -> None:
    q = np.array([0, 1, 3, 2])  # representable in every dtype below
    expected = model.rnea(q.astype(np.float64), q.astype(np.float64), q.astype(np.float64))
    x = q.astype(dtype)
    np.testing.assert_array_equal(model.rnea(x, x, x), expected)
    assert x.dtype == np.dtype(dtype)  # the caller's array is not changed


def test_float32_is_converted_exactly_as_numpy_does(model: bracing.Model) -> None:
    q32 = Q.astype(np.float32)
    np.testing.assert_array_equal(
        model.point_position(q32, "hand"), model.point_position(q32.astype(np.float64), "hand")
    )


def test_lists_tuples_and_strided_views(model: bracing.Model) -> None:
    expected = model.rnea(Q, Q, Q)
    as_list = [float(v) for v in Q]
    np.testing.assert_array_equal(model.rnea(as_list, tuple(as_list), Q), expected)
    wide = np.repeat(Q, 3)[::3]  # stride 24 bytes
    assert not wide.flags.c_contiguous
    np.testing.assert_array_equal(model.rnea(wide, Q[::-1][::-1], Q), expected)
    read_only = Q.copy()
    read_only.flags.writeable = False
    np.testing.assert_array_equal(model.rnea(read_only, Q, Q), expected)
    np.testing.assert_array_equal(model.rnea(Q.tolist(), Q, Q), expected)
    mixed = [1, 2.0, np.float32(3.0), np.int64(4)]
    np.testing.assert_array_equal(
        model.gravity_torques(mixed), model.gravity_torques([1.0, 2.0, 3.0, 4.0])
    )


def test_unaligned_float64_array(model: bracing.Model) -> None:
    raw = np.zeros(4 * 8 + 1, dtype=np.uint8)
    unaligned = raw[1:].view(np.float64)
    unaligned[:] = Q
    assert not unaligned.flags.aligned
    np.testing.assert_array_equal(model.rnea(unaligned, Q, Q), model.rnea(Q, Q, Q))


@pytest.mark.parametrize(
    ("bad", "dtype"),
    [
        (np.array([True, False, True, False]), "bool"),
        (np.zeros(4, dtype=complex), "complex128"),
        (np.array(["0", "1", "2", "3"]), "<U1"),
        (np.array([0.0, 1.0, None, 2.0], dtype=object), "object"),
        ([0.0, 1.0, "x", 2.0], "<U32"),
        ([True, False, True, False], "bool"),
        ((1, 2, 3, 10**400), "object"),
        (None, "object"),
    ],
)
def test_non_numeric_dtypes_are_rejected(model: bracing.Model, bad: Any, dtype: str) -> None:
    pattern = rf"^q must be a 1-D array of shape \(4,\) of real numbers .*got dtype {dtype}$"
    with expect_input_error(pattern):
        model.gravity_torques(bad)


def test_ragged_lists_are_rejected(model: bracing.Model) -> None:
    with expect_input_error(r"^qdd must be a 1-D array of shape \(4,\) .*cannot convert list"):
        model.rnea(Q, Q, [1.0, [2.0, 3.0], 4.0, 5.0])  # type: ignore[arg-type]


@pytest.mark.parametrize(("value", "text"), [(np.nan, "NaN"), (np.inf, "inf"), (-np.inf, "-inf")])
def test_non_finite_entries_name_argument_and_index(
    model: bracing.Model, value: float, text: str
) -> None:
    bad = Q.copy()
    bad[2] = value
    with expect_input_error(rf"^qd\[2\] is not finite \({text}\)$"):
        model.rnea(Q, bad, Q)
    with expect_input_error(r"^q\[2\] is not finite"):
        model.mass_matrix(bad)
    with expect_input_error(r"^q\[2\] is not finite"):
        model.point_jacobian(bad, "elbow")
    with expect_input_error(r"^qd\[2\] is not finite"):
        model.damping_torques(bad)
    with expect_input_error(r"^q\[2\] is not finite"):
        model.point_position(bad.astype(np.float32), "hand")


def test_huge_values_do_not_panic(model: bracing.Model) -> None:
    big = np.full(4, 1e300)
    # Overflows to inf/nan inside: an error naming the quantity, not a crash or a silent NaN.
    with pytest.raises(bracing.BracingError, match=r"^rnea torques\[\d\] came out non-finite"):
        model.rnea(Q, big, big)
    assert model.point_position(big, "hand").shape == (3,)


def test_argument_type_errors(model: bracing.Model) -> None:
    with pytest.raises(TypeError):
        model.rnea(Q, Q)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        model.point_position(Q, 3)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        model.mass_matrix(Q, True)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        bracing.Model()


# ---- names --------------------------------------------------------------------------------


def test_unknown_point_lists_the_known_ones(model: bracing.Model) -> None:
    pattern = r'^unknown point "knee"; the model defines \["elbow", "hand"\]$'
    calls: list[Callable[[], object]] = [
        lambda: model.point_position(Q, "knee"),
        lambda: model.point_velocity(Q, Q, "knee"),
        lambda: model.point_jacobian(Q, "knee"),
        lambda: model.point_drift(Q, Q, "knee"),
    ]
    for call in calls:
        with pytest.raises(bracing.ModelError, match=pattern):
            call()
    with pytest.raises(bracing.ModelError, match="unknown point"):
        model.point_position(Q, "")
    with pytest.raises(bracing.ModelError, match="unknown point"):
        model.point_position(Q, "ellbow\u00e9\U0001f600")


def test_shape_is_checked_before_the_name(model: bracing.Model) -> None:
    with expect_input_error("^q must be"):
        model.point_position(np.zeros(2), "knee")


# ---- model files --------------------------------------------------------------------------

VALID = MODEL_FILES["paper_arm"].read_text()


def test_toml_syntax_error_has_line_and_column() -> None:
    text = VALID.replace("[[links]]", "[[links]", 1)
    with pytest.raises(bracing.ModelError, match=r"^cannot read model from <string> at line \d+"):
        bracing.Model.from_toml(text)


def test_json_syntax_error_has_line_and_column() -> None:
    text = bracing.Model.paper_arm().to_json()
    broken = text.replace('"links"', '"links', 1)
    with pytest.raises(bracing.ModelError, match=r"^cannot read model from <string> at line 9"):
        bracing.Model.from_json(broken)
    with pytest.raises(bracing.ModelError, match=r"at line 1, column 2: .*key must be a string"):
        bracing.Model.from_json("{,}")
    with pytest.raises(bracing.ModelError, match="cannot read model"):
        bracing.Model.from_json("")


def test_invalid_mass_names_the_field_and_line(tmp_path: pathlib.Path) -> None:
    lines = VALID.splitlines()
    mass_line = next(i for i, line in enumerate(lines) if line.startswith("mass = "))
    lines[mass_line] = "mass = -1.0"
    path = tmp_path / "bad_mass.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(bracing.ModelError) as info:
        bracing.Model.from_file(path)
    message = str(info.value)
    # The core reports the line of the `[links.inertial]` table that holds the bad mass (the
    # check runs on the whole table), or of the `mass` key itself.
    line = re.search(r" at line (\d+), column \d+: ", message)
    assert line is not None, message
    assert int(line.group(1)) in (mass_line, mass_line + 1), message
    assert "mass" in message and "must be positive" in message and "-1" in message, message
    assert str(path) in message, message


def test_inconsistent_names_are_model_errors() -> None:
    text = VALID.replace('link = "link2"', 'link = "link9"', 1)
    with pytest.raises(bracing.ModelError, match='unknown link "link9"'):
        bracing.Model.from_toml(text)
    with pytest.raises(bracing.ModelError, match="at least one link"):
        bracing.Model.from_json('{"links": []}')
    with pytest.raises(bracing.ModelError, match="unknown field"):
        bracing.Model.from_toml(VALID + "\ncolour = 'red'\n")


def test_unknown_extension(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "arm.yaml"
    path.write_text(VALID)
    with pytest.raises(bracing.ModelError, match=r"unsupported file format .*arm\.yaml"):
        bracing.Model.from_file(path)
    with pytest.raises(bracing.ModelError, match="unsupported file format"):
        bracing.Model.paper_arm().save(tmp_path / "arm")


def test_missing_file_keeps_the_os_error(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "missing.toml"
    with pytest.raises(bracing.ModelError, match=r"^cannot access .*missing\.toml") as info:
        bracing.Model.from_file(path)
    cause = info.value.__cause__
    assert isinstance(cause, FileNotFoundError)
    assert cause.filename == str(path) or pathlib.Path(cause.filename) == path
    directory = tmp_path / "dir.toml"
    directory.mkdir()
    with pytest.raises(bracing.ModelError, match="cannot access") as info:
        bracing.Model.from_file(directory)
    assert isinstance(info.value.__cause__, IsADirectoryError)


def test_save_and_load_both_formats(tmp_path: pathlib.Path) -> None:
    model = bracing.Model.from_file(MODEL_FILES["spatial7"])
    for suffix in ("toml", "json", "TOML"):
        path = tmp_path / "sub" / f"spatial7.{suffix}"
        model.save(str(path) if suffix == "json" else path)
        assert bracing.Model.from_file(path) == model
    assert bracing.Model.from_json(model.to_json()) == model
    assert bracing.Model.from_toml(model.to_toml()) == model


# ---- Python protocol ----------------------------------------------------------------------


def test_pickle_round_trip_is_exact() -> None:
    for path in MODEL_FILES.values():
        model = bracing.Model.from_file(path)
        for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
            clone = pickle.loads(pickle.dumps(model, protocol=protocol))
            assert isinstance(clone, bracing.Model) and clone == model and clone is not model
            q = np.linspace(-1.0, 1.0, model.dof)
            np.testing.assert_array_equal(clone.rnea(q, q, q), model.rnea(q, q, q))


def test_copy_and_deepcopy(model: bracing.Model) -> None:
    for clone in (copy.copy(model), copy.deepcopy(model)):
        assert clone == model and clone is not model


def test_equality_and_hash() -> None:
    a, b = bracing.Model.paper_arm(), bracing.Model.from_toml(bracing.PAPER_ARM_TOML)
    other = bracing.Model.from_file(MODEL_FILES["tree"])
    assert a == b
    assert not a != b  # noqa: SIM202 (__ne__ is derived from __eq__)
    assert a != other
    assert a != "paper_arm" and a != None  # noqa: E711
    with pytest.raises(TypeError, match="unhashable"):
        hash(a)


def test_repr(model: bracing.Model) -> None:
    assert repr(model) == "<bracing.Model 'paper_arm': dof=4, points=['elbow', 'hand']>"
    assert "dof=7" in repr(bracing.Model.from_file(MODEL_FILES["spatial7"]))


def test_model_is_immutable(model: bracing.Model) -> None:
    with pytest.raises(AttributeError):
        model.dof = 3  # type: ignore[misc]
    with pytest.raises(AttributeError):
        model.extra = 1  # type: ignore[attr-defined]


def test_threads_share_one_model() -> None:
    model = bracing.Model.from_file(MODEL_FILES["spatial7"])
    rng = np.random.default_rng(7)
    qs = rng.uniform(-1.0, 1.0, (64, model.dof))
    expected = [model.rnea(q, q, q) for q in qs]
    failures: list[str] = []

    def work() -> None:
        for _ in range(20):
            for q, e in zip(qs, expected, strict=True):
                if not np.array_equal(model.rnea(q, q, q), e):
                    failures.append("mismatch")

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures
