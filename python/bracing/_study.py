"""Studies over many runs: ``grid`` (scenarios over dotted-path parameters) and the summary /
executor form of ``sweep`` (chunks of scenarios, each run in the core across a worker's cores,
on any ``concurrent.futures.Executor``, a Dask cluster's included)."""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import itertools
import json
import math
import os
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

from . import _bracing
from ._bracing import BracingError, InputError

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from ._scenario import Scenario

__all__ = ["grid"]

#: Seconds of work a chunk aims at, by default (at about 3 µs per step and core).
CHUNK_SECONDS = 1.0
_STEP_SECONDS = 3e-6
#: How many times a chunk whose worker was lost is resubmitted.
RETRIES = 3


def _pandas() -> Any:
    try:
        pandas = importlib.import_module("pandas")
    except ImportError:  # pragma: no cover - pandas is in the test requirements
        raise InputError(
            "grid and summary sweeps return pandas DataFrames: install pandas"
        ) from None
    return pandas


def grid(
    base: Scenario,
    axes: Mapping[str, Sequence[Any] | NDArray[Any]],
    mode: Literal["product", "zip"] = "product",
) -> tuple[list[Scenario], Any]:
    """Scenarios over parameters given by their dotted paths in the scenario file, e.g.
    ``{"contacts[0].surface.offset": [0.0, 0.05], "controller.force_target[0]": [10, 30]}``.

    ``mode="product"`` (default): every combination (the last path varies fastest);
    ``mode="zip"``: the i-th values of every path together (all lists of the same length).
    Returns the scenarios (named ``<base name>[i]``) and a pandas DataFrame of the parameters,
    one row per scenario, one column per path. Each value is set by the core
    (``Scenario::with_value``) and checked like a file's: an unknown path raises InputError
    naming it (and the first part that does not exist), a wrong value ScenarioError or
    InputError; lists of different lengths in zip mode, an empty list, or axes that are not a
    mapping of paths to lists raise InputError.
    """
    from ._scenario import Scenario, _document_json

    if not isinstance(base, Scenario):
        raise InputError(f"grid: base must be a Scenario, got {base!r}")
    if not isinstance(axes, Mapping) or not axes:
        raise InputError(f"grid: axes must be a non-empty dict of path: values, got {axes!r}")
    if mode not in ("product", "zip"):
        raise InputError(f'grid: mode must be "product" or "zip", got {mode!r}')
    paths = list(axes)
    values: list[list[Any]] = []
    for p in paths:
        v = axes[p]
        if not isinstance(p, str):
            raise InputError(f"grid: a path must be a string, got {p!r}")
        if isinstance(v, str | bytes) or not isinstance(v, (Sequence, *_array_types())):
            raise InputError(f"grid: the values of {p!r} must be a list, got {v!r}")
        v = [_plain(x) for x in v]
        if not v:
            raise InputError(f"grid: no values for {p!r}")
        values.append(v)
    if mode == "zip" and len({len(v) for v in values}) > 1:
        lengths = ", ".join(f"{p}: {len(v)}" for p, v in zip(paths, values, strict=True))
        raise InputError(f"grid: zip mode needs lists of one length, got {lengths}")
    base_json = base._json()
    # Every path checked once, on the base, before anything is built.
    for p, v in zip(paths, values, strict=True):
        _bracing._scenario_with_value(base_json, p, _document_json(v[0], f"grid: {p}"))
    rows = itertools.product(*values) if mode == "product" else zip(*values, strict=True)
    scenarios, params = [], []
    for i, row in enumerate(rows):
        doc = base_json
        for p, v in zip(paths, row, strict=True):
            doc = _bracing._scenario_with_value(doc, p, _document_json(v, f"grid: {p}"))
        sc = Scenario._from_canonical(doc, base.base_dir)
        sc.name = f"{base.name}[{i}]"
        scenarios.append(sc)
        params.append(row)
    frame = _pandas().DataFrame(params, columns=paths)
    return scenarios, frame


def _array_types() -> tuple[type, ...]:
    import numpy as np

    return (np.ndarray,)


def _plain(x: Any) -> Any:
    """A grid value as JSON can hold it (numpy scalars and arrays to floats and lists)."""
    tolist = getattr(x, "tolist", None)
    return tolist() if callable(tolist) else x


# ---- summary sweeps -------------------------------------------------------------------------


def _flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, f"{prefix}.{k}" if prefix else k, out)
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _flatten(v, f"{prefix}[{i}]", out)
    else:
        out[prefix] = math.nan if value is None else value


def summary_row(summary: Mapping[str, Any]) -> dict[str, Any]:
    """A summary (the dict of ``Summary.to_dict()`` or of the core's JSON) as one flat row:
    ``forces[0].sample_max``, ``tasks[1].rms``, ``effort.torque_rms``, ...; null as NaN."""
    out: dict[str, Any] = {}
    _flatten(dict(summary), "", out)
    return out


def check_record(record: object) -> str | int:
    """``record``: "full", "summary", or an int n ≥ 1 (every n-th sample kept; 1 is "full")."""
    if isinstance(record, str) and record in ("full", "summary"):
        return record
    if isinstance(record, int) and not isinstance(record, bool):
        if 1 <= record <= sys.maxsize:
            return record
        raise InputError(
            f"record must be at least 1 (every how many samples to keep) and at most "
            f"{sys.maxsize}, got {record}"
        )
    raise InputError(f'record must be "full", "summary" or an int n >= 1, got {record!r}')


def run_chunk(
    docs: list[tuple[str, str | None]],
    record: str | int,
    threads: int | None,
    progress: Callable[[int, int], object] | None = None,
) -> list[Any]:
    """Runs one chunk in the core across ``threads`` threads (all cores when None): per
    scenario a flat summary row (``record="summary"``) or a Result (``"full"``, or thinned to
    every n-th sample for ``record=n``), or the ``"<ErrorClass>: <message>"`` text of its
    error. Runs in a worker of any executor."""
    slots: list[Any] = (
        _bracing._sweep_summaries(docs, threads, progress)
        if record == "summary"
        else _bracing._sweep(docs, threads, progress, 1 if record == "full" else int(record))
    )
    out: list[Any] = []
    for s in slots:
        if isinstance(s, BaseException):
            # Without the core's "scenario <index in the chunk> (<name>): " in front.
            message = _CHUNK_PREFIX.sub("", str(s), count=1)
            out.append(_ErrorText(f"{type(s).__name__}: {message}"))
        elif isinstance(s, str):
            out.append(summary_row(json.loads(s)))
        else:
            out.append(s)
    return out


_CHUNK_PREFIX = re.compile(r'^scenario \d+ \("(?:[^"\\]|\\.)*"\): ')


class _ErrorText(str):
    """A failed run's error as text (plain data: it pickles across any executor)."""


def default_chunk_size(scenarios: Sequence[Scenario]) -> int:
    """About ``CHUNK_SECONDS`` of work for one core, from the first scenario's steps."""
    if not scenarios:
        return 1
    sim = scenarios[0].simulation
    steps = max(1.0, sim.duration / sim.dt)
    return max(1, round(CHUNK_SECONDS / (steps * _STEP_SECONDS)))


def _is_lost_worker(e: BaseException) -> bool:
    """An error of the executor rather than of the runs (which come back as rows)."""
    return not isinstance(e, BracingError | InputError)


def sweep_chunks(
    docs: list[tuple[str, str | None]],
    names: list[str],
    record: str | int,
    executor: cf.Executor | None,
    chunk_size: int,
    threads: int | None,
    progress: Callable[[int, int], object] | None,
) -> list[Any]:
    """Runs the documents on ``executor`` chunk by chunk (progress over chunks), or in process
    in one core sweep (no chunks: no idle cores at chunk ends; progress over runs); a chunk
    whose worker was lost (any error of the executor) is resubmitted up to ``RETRIES``
    times."""
    if executor is None:
        return run_chunk(docs, record, threads, progress)
    chunks = [docs[i : i + chunk_size] for i in range(0, len(docs), chunk_size)]
    results: list[list[Any] | None] = [None] * len(chunks)
    done = 0
    if progress is not None:
        progress(0, len(chunks))
    tries = [0] * len(chunks)
    pending = {executor.submit(run_chunk, c, record, threads): k for k, c in enumerate(chunks)}
    while pending:
        finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
        for f in finished:
            k = pending.pop(f)
            try:
                results[k] = f.result()
            except BaseException as e:
                if not _is_lost_worker(e) or tries[k] >= RETRIES:
                    raise
                tries[k] += 1
                pending[executor.submit(run_chunk, chunks[k], record, threads)] = k
                continue
            done += 1
            if progress is not None:
                progress(done, len(chunks))
    flat = [r for chunk in results for r in (chunk or [])]
    if len(flat) != len(names):  # pragma: no cover - a chunk always returns one slot per run
        raise RuntimeError("a chunk came back with the wrong number of runs")
    return flat


def summary_frame(rows: list[Any], names: list[str]) -> Any:
    """One row per scenario: ``name``, ``error`` (None, or the failed run's error text) and
    the flattened summary (NaN for a failed run)."""
    records: list[dict[str, Any]] = []
    for name, r in zip(names, rows, strict=True):
        if isinstance(r, _ErrorText):
            records.append({"name": name, "error": str(r)})
        else:
            records.append({**r, "name": name, "error": None})
    frame = _pandas().DataFrame.from_records(records)
    first = ["name", "error"]
    return frame[first + [c for c in frame.columns if c not in first]]


def check_executor(executor: object) -> cf.Executor | None:
    if executor is None or isinstance(executor, cf.Executor):
        return executor
    raise InputError(
        "executor must be a concurrent.futures.Executor (e.g. ProcessPoolExecutor, or "
        f"dask.distributed.Client.get_executor()), got {executor!r}"
    )


def check_chunk_size(chunk_size: object) -> int | None:
    if chunk_size is None:
        return None
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise InputError(f"chunk_size must be a positive int or None, got {chunk_size!r}")
    return chunk_size


def worker_threads() -> int:
    """Threads a chunk uses: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1
