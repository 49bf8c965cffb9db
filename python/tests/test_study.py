"""What bracing buys: disturbances, the unbraced baseline, grids, summary sweeps on
executors (a Dask LocalCluster with a worker killed mid-sweep)."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import pickle
import signal
import threading
from typing import Any

import numpy as np
import pandas as pd
import pytest

import bracing
from bracing._study import summary_row

# Wall-clock figures differ from run to run; everything else must be bit-identical.
CLOCK = ["wall_time", "real_time_factor"]


def short(duration: float = 0.5) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = duration
    return sc


def noisy_grid(n_seeds: int = 6) -> list[bracing.Scenario]:
    base = short()
    base.disturbances.torque_sigma = [0.3, 0.2, 0.1, 0.1]
    base.disturbances.q_sigma = [1e-4] * 4
    scs, _ = bracing.grid(
        base,
        {"disturbances.seed": list(range(n_seeds)), "controller.force_target[0]": [20.0, 30.0]},
    )
    bad = scs[1].copy()
    bad.name = "off the table"
    bad.contacts[0].surface = bracing.Plane(offset=0.05)  # off its surface: a failed row
    return [*scs, bad]


def frame_of(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=CLOCK)


def test_noise_is_seeded_and_reproducible() -> None:
    sc = short()
    sc.disturbances.torque_sigma = [0.5, 0.4, 0.3, 0.2]
    a, b = sc.run(), sc.run()
    assert np.array_equal(a.q, b.q) and np.array_equal(a.f_n, b.f_n)
    other = sc.with_value("disturbances.seed", 1).run()
    assert np.abs(other.q - a.q).max() > 1e-9


def test_torque_noise_moves_f_n_by_minus_bt_w() -> None:
    sc = short()
    sc.actuation = "torque"
    sc.disturbances.torque_sigma = [0.5, 0.4, 0.3, 0.2]
    r = sc.run()
    system = sc.braced_system()
    w = r.tau - r.input  # torque mode: the input is the controller's torque
    worst = 0.0
    for k in range(len(r.t)):
        _, bT = system.reaction_coefficients(r.q[k], r.qd[k])
        worst = max(worst, abs((r.f_n[k, 0] - 30.0) + bT[0] @ w[k]))
    assert worst <= 1e-12
    assert np.abs(w).max() > 0.1


def test_unbraced_baseline() -> None:
    sc = short(2.0)
    free = sc.unbraced()
    assert isinstance(free.controller, bracing.BracingSpec)
    assert free.contacts == [] and free.controller.form == "inverse_dynamics"
    assert free.controller.force_target == []
    assert free.name == "paper (unbraced)"
    assert free.run().summary().forces == []
    with pytest.raises(bracing.InputError, match="bracing controller"):
        sc.with_value("controller", {"type": "gravity_compensation"}).unbraced()


def test_grid_builds_every_combination() -> None:
    base = short()
    scs, params = bracing.grid(
        base, {"contacts[0].friction": [0.0, 0.1, 0.2], "controller.force_target[0]": [10, 20]}
    )
    assert len(scs) == 6 and list(params.columns) == [
        "contacts[0].friction",
        "controller.force_target[0]",
    ]
    for sc, (_, row) in zip(scs, params.iterrows(), strict=True):
        assert isinstance(sc.controller, bracing.BracingSpec)
        assert sc.contacts[0].friction == row["contacts[0].friction"]
        assert sc.controller.force_target[0] == row["controller.force_target[0]"]
    zipped, p = bracing.grid(
        base, {"contacts[0].friction": [0.0, 0.1], "simulation.dt": [1e-3, 2e-3]}, mode="zip"
    )
    assert len(zipped) == 2 and zipped[1].simulation.dt == 2e-3 and len(p) == 2
    # numpy values (np.linspace, np.arange) are grid values like floats and ints.
    np_scs, _ = bracing.grid(base, {"controller.force_target[0]": np.arange(10, 30, 10)})
    assert [sc.controller.force_target[0] for sc in np_scs] == [10.0, 20.0]  # type: ignore[union-attr]


def test_bad_input_is_named() -> None:
    base = short()
    with pytest.raises(bracing.InputError, match="offst"):
        bracing.grid(base, {"contacts[0].surface.offst": [0.0]})
    # A non-finite value is named with its path, before any scenario is built.
    with pytest.raises(bracing.InputError, match=r"grid: contacts\[0\]\.friction"):
        bracing.grid(base, {"contacts[0].friction": [0.1, math.nan]})
    with pytest.raises(bracing.InputError, match="one length"):
        bracing.grid(
            base, {"contacts[0].friction": [0.0, 0.1], "simulation.dt": [1e-3]}, mode="zip"
        )
    sc = short()
    sc.disturbances.torque_sigma = [0.1, -0.2, 0.0, 0.0]
    with pytest.raises(bracing.InputError, match="torque_sigma"):
        sc.run()
    with pytest.raises(bracing.InputError, match="Executor"):
        bracing.sweep([base], record="summary", executor=object())  # type: ignore[call-overload]
    for size in (0, -1, 1.5, True):
        with pytest.raises(bracing.InputError, match="chunk_size"):
            bracing.sweep([base], record="summary", chunk_size=size)  # type: ignore[call-overload]
    with pytest.raises(bracing.InputError, match="record"):
        bracing.sweep([base], record="everything")  # type: ignore[call-overload]


def test_summary_sweep_equals_runs_one_by_one() -> None:
    scs = noisy_grid(3)
    df = bracing.sweep(scs, record="summary", chunk_size=2)
    assert len(df) == len(scs)
    assert df["error"].iloc[-1].startswith("ContactError") and df["error"].iloc[:-1].isna().all()
    for i, sc in enumerate(scs[:-1]):
        one = summary_row(sc.run().summary().to_dict())
        row = df.iloc[i]
        for key, value in one.items():
            if key in CLOCK:
                continue
            got = row[key]
            same = got == value or (
                isinstance(value, float) and math.isnan(value) and math.isnan(got)
            )
            assert same, (i, key, got, value)
    # The same runs, full records, on an executor: the same results.
    with cf.ThreadPoolExecutor(2) as ex:
        full = bracing.sweep(scs[:-1], executor=ex, chunk_size=2)
    for r, sc in zip(full, scs[:-1], strict=True):
        assert isinstance(r, bracing.Result)
        assert np.array_equal(r.q, sc.run().q)


def _kill_one_worker(client: Any, after: threading.Event, killed: list[int]) -> None:
    after.wait(60)
    pid = next(iter(client.run(os.getpid).values()))
    os.kill(pid, signal.SIGKILL)
    killed.append(pid)


def test_dask_local_cluster_is_bit_identical_and_survives_a_killed_worker() -> None:
    distributed = pytest.importorskip("distributed")
    scs = noisy_grid(6)
    local = bracing.sweep(scs, record="summary", chunk_size=2)
    base = short(10.0)
    base.disturbances.torque_sigma = [0.3, 0.2, 0.1, 0.1]
    many, _ = bracing.grid(base, {"disturbances.seed": list(range(40))})
    expected = bracing.sweep(many, record="summary", chunk_size=8)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        dask = bracing.sweep(scs, record="summary", executor=client.get_executor(), chunk_size=2)
        pd.testing.assert_frame_equal(frame_of(dask), frame_of(local))
        # One worker process killed once the first chunk is back: the sweep still completes.
        first, killed = threading.Event(), list[int]()
        killer = threading.Thread(target=_kill_one_worker, args=(client, first, killed))
        killer.start()
        survived = bracing.sweep(
            many,
            record="summary",
            executor=client.get_executor(),
            chunk_size=1,
            progress=lambda done, total: first.set() if done >= 1 else None,
        )
        killer.join()
        assert killed
    pd.testing.assert_frame_equal(frame_of(survived), frame_of(expected))


def _kept_rows(samples: int, n: int) -> list[int]:
    """Samples 0, n, 2n, … and the final one (the rule of record=n)."""
    rows = list(range(0, samples, n))
    return rows if rows[-1] == samples - 1 else [*rows, samples - 1]


def test_thinned_sweep_keeps_every_nth_row_and_the_full_summary() -> None:
    scs = noisy_grid(2)[:2]
    full = bracing.sweep(scs)
    for n in (7, 10, 10**6):
        thin = bracing.sweep(scs, record=n)
        for f, r in zip(full, thin, strict=True):
            assert isinstance(f, bracing.Result) and isinstance(r, bracing.Result)
            rows = _kept_rows(f.samples, n)
            assert r.samples == len(rows) < f.samples and r.record_every == n
            assert rows[-1] == f.samples - 1  # the final sample is kept
            expected = f.to_pandas().iloc[rows]
            pd.testing.assert_frame_equal(r.to_pandas(), expected, check_exact=True)
            assert r.events == f.events
            # The full run's summary, not one of the thinned rows (which would count fewer).
            got, want = r.summary().to_dict(), f.summary().to_dict()
            assert got["samples"] == f.samples
            assert {k: v for k, v in got.items() if k not in CLOCK} == {
                k: v for k, v in want.items() if k not in CLOCK
            }
            # Other windows need the rows that are gone.
            with pytest.raises(bracing.InputError, match="position_window"):
                r.summary(position_window=5.0)
            # Pickling (what a process executor does) keeps the thinning and the summary.
            back = pickle.loads(pickle.dumps(r))
            assert back.record_every == n and back.summary().to_dict() == r.summary().to_dict()
            pd.testing.assert_frame_equal(back.to_pandas(), r.to_pandas(), check_exact=True)
    # record=1 is "full".
    for f, r in zip(full, bracing.sweep(scs, record=1), strict=True):
        assert isinstance(f, bracing.Result) and isinstance(r, bracing.Result)
        assert r.record_every == 1
        pd.testing.assert_frame_equal(r.to_pandas(), f.to_pandas(), check_exact=True)
    # On an executor: the same thinned Results.
    with cf.ThreadPoolExecutor(2) as ex:
        on_ex = bracing.sweep(scs, record=7, executor=ex, chunk_size=1)
    for f, r in zip(full, on_ex, strict=True):
        assert isinstance(f, bracing.Result) and isinstance(r, bracing.Result)
        expected = f.to_pandas().iloc[_kept_rows(f.samples, 7)]
        pd.testing.assert_frame_equal(r.to_pandas(), expected, check_exact=True)


def test_thinned_json_round_trip(tmp_path: Any) -> None:
    (r,) = bracing.sweep([short()], record=9)
    assert isinstance(r, bracing.Result)
    r.to_json(tmp_path / "r.json")
    back = bracing.Result.from_json(tmp_path / "r.json")
    assert back.record_every == 9 and back.summary().to_dict() == r.summary().to_dict()


def test_bad_record_is_named() -> None:
    bad: list[Any] = [0, -1, 1.5, True, 10**30, "every"]
    for n in bad:
        with pytest.raises(bracing.InputError, match="record"):
            bracing.sweep([short()], record=n)
        with cf.ThreadPoolExecutor(1) as ex, pytest.raises(bracing.InputError, match="record"):
            bracing.sweep([short()], record=n, executor=ex)


def test_thinned_torque_mode_pickles_with_its_nan_figures(tmp_path: Any) -> None:
    sc = short()
    sc.actuation = "torque"  # copper loss and peak current are NaN in torque mode
    (r,) = bracing.sweep([sc], record=5)
    assert isinstance(r, bracing.Result)
    assert math.isnan(r.summary().effort.copper_loss)
    back = pickle.loads(pickle.dumps(r))
    assert back.record_every == 5 and back.samples == r.samples
    assert summary_row(back.summary().to_dict()).keys() == summary_row(r.summary().to_dict()).keys()
    assert str(back.summary()) == str(r.summary())
    # JSON writes NaN as null; it reads back as NaN.
    r.to_json(tmp_path / "r.json")
    loaded = bracing.Result.from_json(tmp_path / "r.json")
    assert str(loaded.summary()) == str(r.summary()) and loaded.record_every == 5
