"""Runs: the paper scenario against the Rust example, the Result object and its files, pickling,
sweeps, progress, the GIL, and the errors a run raises."""

from __future__ import annotations

import _thread
import itertools
import json
import math
import pathlib
import pickle
import shutil
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
import pytest
from conftest import ROOT

import bracing

SERIES = [
    "t",
    "q",
    "qd",
    "current",
    "input",
    "tau",
    "f_n",
    "f_n_held",
    "f_t",
    "residual",
    "residual_rate",
    "sliding_speed",
]


def paper(duration: float = 20.0) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = duration
    return sc


def bracing_controller(sc: bracing.Scenario) -> bracing.BracingSpec:
    assert isinstance(sc.controller, bracing.BracingSpec)
    return sc.controller


@pytest.fixture(scope="module")
def paper_result() -> bracing.Result:
    return paper().run()


def assert_same_run(a: bracing.Result, b: bracing.Result) -> None:
    for name in SERIES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for d in ("points", "point_velocities", "telemetry"):
        da, db = getattr(a, d), getattr(b, d)
        assert list(da) == list(db)
        for k in da:
            np.testing.assert_array_equal(da[k], db[k], err_msg=f"{d}[{k}]")
    assert a.events == b.events and a.info == b.info and a.name == b.name


# ---- against the Rust example -------------------------------------------------------------


def compare(py: Any, rust: Any, path: str = "summary") -> None:
    if isinstance(rust, dict):
        assert isinstance(py, dict) and set(py) == set(rust), path
        for k in rust:
            if k not in ("wall_time", "real_time_factor"):
                compare(py[k], rust[k], f"{path}.{k}")
    elif isinstance(rust, list):
        assert isinstance(py, list | tuple) and len(py) == len(rust), path
        for i, (p, r) in enumerate(zip(py, rust, strict=True)):
            compare(p, r, f"{path}[{i}]")
    elif isinstance(rust, float) or isinstance(py, float):
        if rust is None:  # NaN is written as null
            assert math.isnan(py), path
        else:
            assert math.isclose(py, rust, rel_tol=1e-12, abs_tol=0.0), f"{path}: {py} != {rust}"
    else:
        assert py == rust, f"{path}: {py!r} != {rust!r}"


@pytest.mark.skipif(shutil.which("cargo") is None, reason="needs cargo")
def test_paper_summary_equals_the_rust_example(tmp_path: pathlib.Path) -> None:
    """`cargo run --release --example paper` and Scenario.paper().run() give the same figures
    (every summary field but wall time and real-time factor, to 1e-12 relative) and text."""
    run = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "paper", "--", "--out", tmp_path],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    rust = json.loads((tmp_path / "paper_summary.json").read_text())
    summary = paper().run().summary()
    compare(summary.to_dict(), rust)
    lines = str(summary).splitlines()
    printed = run.stdout.splitlines()
    assert printed[0].startswith("controller: Paper form")
    assert lines[-1].startswith("  wall time")
    assert printed[1 : len(lines)] == lines[:-1]
    # The example also writes the time series; the Python result is the same run.
    rust_csv = np.loadtxt(tmp_path / "paper.csv", delimiter=",", skiprows=1)
    result = paper().run()
    np.testing.assert_array_equal(rust_csv[:, 0], result.t)
    np.testing.assert_array_equal(rust_csv[:, 1:5], result.q)


# ---- the result ---------------------------------------------------------------------------


def test_result_series(paper_result: bracing.Result) -> None:
    r = paper_result
    n = 4001
    assert len(r) == r.samples == n and r.name == "paper" and r.wall_time > 0.0
    shapes = {
        "t": (n,),
        **{k: (n, 4) for k in ("q", "qd", "current", "input", "tau")},
        **{k: (n, 1) for k in SERIES[6:]},
    }
    for name, shape in shapes.items():
        a = getattr(r, name)
        assert a.shape == shape and a.dtype == np.float64, name
        assert not a.flags.writeable and getattr(r, name) is a, name
    np.testing.assert_allclose(r.t, np.arange(n) * 0.005, rtol=1e-14)
    np.testing.assert_allclose(r.f_n, 30.0, rtol=1e-12)
    np.testing.assert_array_equal(r.current, r.input)
    np.testing.assert_allclose(r.tau, 0.6 * r.input, rtol=1e-15)
    np.testing.assert_allclose(r.f_t, 0.1 * r.f_n, rtol=1e-15)
    assert r.voltage is None
    assert list(r.points) == ["elbow", "hand"] and r.points["hand"].shape == (n, 3)
    np.testing.assert_allclose(r.points["hand"][0], [0.0, 1.0633, 0.6545], atol=5e-5)
    assert r.point_velocities["elbow"].shape == (n, 3)
    np.testing.assert_allclose(r.points["elbow"][:, 2], 0.0, atol=1e-12)
    tel = r.telemetry
    assert {"hand_error", "elbow_error", "f_nd_elbow_on_table", "task_manipulability"} <= set(tel)
    np.testing.assert_array_equal(tel["f_nd_elbow_on_table"], np.full(n, 30.0))
    r.telemetry.clear()  # a new dict each time
    assert r.telemetry
    assert r.events == [] and r.events_dropped == 0
    info = r.info
    assert info["actuation"] == "current" and info["dof"] == 4 and info["friction"] == [0.1]
    assert info["contacts"] == ["elbow_on_table"] and info["sample"] == "zero_order_hold"
    assert r.columns[:3] == ["t", "q_link1", "q_link2"] and r.columns[-1] == "tau_cmd_3"
    assert repr(r) == (
        '<bracing.Result "paper": 4001 samples over 20 s, current actuation, 0 events>'
    )


def test_voltage_mode(paper_result: bracing.Result) -> None:
    sc = paper(2.0)
    sc.actuation = "voltage"
    r = sc.run()
    assert r.voltage is r.input and r.voltage is not None
    np.testing.assert_allclose(r.tau, 0.6 * r.current, rtol=1e-15)
    assert not np.array_equal(r.current, r.input)
    s = r.summary()
    assert s.mode == "voltage actuation, zero-order hold"
    assert 0.0 < s.forces[0].sample_max < 30.0
    sc.initial.current = "zero"
    np.testing.assert_array_equal(sc.run().current[0], np.zeros(4))
    sc.initial.current = [0.5, 0.5, 0.5, 0.5]
    np.testing.assert_array_equal(sc.run().current[0], np.full(4, 0.5))


def test_summary_object(paper_result: bracing.Result) -> None:
    s = paper_result.summary()
    d = s.to_dict()
    assert s.name == d["name"] == "paper" and s.samples == 4001 and s.duration == 20.0
    assert s.friction == [0.1] and s.pull_events == 0 and s.saturation_events == 0
    f = s.forces[0]
    assert f.contact == "elbow_on_table" and f.target == 30.0 and f.to_dict() == d["forces"][0]
    assert f.sample_max < 1e-12 and f.held_max > 0.1
    assert [t.point for t in s.tasks] == ["hand", "elbow"]
    assert s.tasks[0].to_dict() == d["tasks"][0] and s.tasks[0].final_error < 0.01
    assert s.closest_singularity is not None and s.closest_singularity[0] > 0.0
    assert s.residual_max < 1e-12 and s.real_time_factor > 1.0
    assert str(s).startswith('run "paper": 20.000 s simulated, 4001 samples')
    assert "ForceSummary(contact=" in repr(f) and "TaskSummary(point=" in repr(s.tasks[0])
    shorter = paper_result.summary(position_window=1.0, force_window=1.0)
    assert shorter.tasks[0].rms != s.tasks[0].rms


def test_files(paper_result: bracing.Result, tmp_path: pathlib.Path) -> None:
    r = paper_result
    r.to_csv(tmp_path / "out" / "run.csv")
    lines = (tmp_path / "out" / "run.csv").read_text().splitlines()
    assert lines[0].split(",") == r.columns and len(lines) == 4002
    data = np.loadtxt(tmp_path / "out" / "run.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], r.t)
    np.testing.assert_array_equal(data[:, 1:5], r.q)  # shortest round-trip text: exact
    r.to_json(tmp_path / "run.json")
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["name"] == "paper" and doc["rows"] == 4001 and doc["info"] == r.info
    np.testing.assert_array_equal(np.reshape(doc["series"]["q"], (-1, 4)), r.q)
    assert_same_run(bracing.Result.from_json(tmp_path / "run.json"), r)
    with pytest.raises(bracing.BracingError, match="cannot access") as info:
        bracing.Result.from_json(tmp_path / "missing.json")
    assert isinstance(info.value.__cause__, FileNotFoundError)
    doc["series"]["q"] = doc["series"]["q"][:-1]
    (tmp_path / "short.json").write_text(json.dumps(doc))
    with pytest.raises(bracing.InputError, match=r"result: series\.q: has 16003 entries"):
        bracing.Result.from_json(tmp_path / "short.json")
    with pytest.raises(bracing.BracingError, match=r"run\.csv is not a directory$") as info:
        r.to_csv(tmp_path / "out" / "run.csv" / "x.csv")  # a file in the way
    assert isinstance(info.value.__cause__, NotADirectoryError)


def test_to_pandas(paper_result: bracing.Result) -> None:
    pytest.importorskip("pandas")
    df = paper_result.to_pandas()
    assert df.index.name == "t" and list(df.columns) == paper_result.columns[1:]
    np.testing.assert_array_equal(df.index.to_numpy(), paper_result.t)
    np.testing.assert_array_equal(df["q_link2"].to_numpy(), paper_result.q[:, 1])
    np.testing.assert_array_equal(df["hand_y"].to_numpy(), paper_result.points["hand"][:, 1])
    np.testing.assert_array_equal(df["f_n_elbow_on_table"].to_numpy(), paper_result.f_n[:, 0])


def test_to_pandas_without_pandas(
    paper_result: bracing.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"to_pandas\(\) needs pandas.*pip install pandas"):
        paper_result.to_pandas()


def test_result_pickles_exactly(paper_result: bracing.Result) -> None:
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        clone = pickle.loads(pickle.dumps(paper_result, protocol=protocol))
        assert_same_run(clone, paper_result)
        assert str(clone.summary()) == str(paper_result.summary())
        assert np.isnan(clone.telemetry["hand_sigma"]).all()  # NaN survives
    # A corrupted pickle is refused, not trusted.
    ctor, (header, series, thinning) = paper_result.__reduce__()
    assert thinning is None  # a full result
    series = dict(series, q=series["q"][:-8])
    with pytest.raises(bracing.InputError, match=r"result: series\.q: has 16003 entries"):
        ctor(header, series, thinning)


# ---- sweeps -------------------------------------------------------------------------------


def variants() -> list[bracing.Scenario]:
    out = []
    for k, (form, kp, actuation) in enumerate(
        [
            ("paper", 300.0, "current"),
            ("priority", 200.0, "current"),
            ("inverse_dynamics", 100.0, "torque"),
            ("paper", 500.0, "torque"),
            ("priority", 300.0, "voltage"),
            ("paper", 100.0, "voltage"),
            ("inverse_dynamics", 300.0, "current"),
            ("priority", 50.0, "torque"),
        ]
    ):
        sc = paper(4.0)
        sc.name = f"variant {k}"
        sc.actuation = actuation  # type: ignore[assignment]
        c = bracing_controller(sc)
        c.form = form  # type: ignore[assignment]
        c.tasks[0].kp = kp
        out.append(sc)
    return out


def test_sweep_equals_runs_one_by_one() -> None:
    scenarios = variants()
    one_by_one = [sc.run() for sc in scenarios]
    for workers in (2, None, 1):
        swept = bracing.sweep(scenarios, workers=workers)
        assert len(swept) == 8
        for a, b in zip(swept, one_by_one, strict=True):
            assert isinstance(a, bracing.Result)
            assert_same_run(a, b)


def test_sweep_errors() -> None:
    scenarios = variants()[:4]
    scenarios[2].simulation.dt = -1.0
    scenarios[3].contacts[0].friction = -1.0
    with pytest.raises(bracing.InputError, match=r'^scenario 2 \("variant 2"\): invalid dt') as e:
        bracing.sweep(scenarios)
    assert e.value.index == 2 and e.value.results is not None
    assert isinstance(e.value.results[0], bracing.Result)
    assert isinstance(e.value.results[3], bracing.InputError)
    results = bracing.sweep(scenarios, errors="return")
    assert isinstance(results[1], bracing.Result)
    err = results[2]
    assert isinstance(err, bracing.InputError) and err.index == 2 and err.argument == "dt"
    assert bracing.sweep([]) == []
    with pytest.raises(bracing.InputError, match="workers must be at least 1"):
        bracing.sweep(scenarios, workers=0)
    with pytest.raises(bracing.InputError, match=r"scenarios\[0\] must be a Scenario"):
        bracing.sweep(["paper"])  # type: ignore[list-item]
    with pytest.raises(bracing.InputError, match='errors must be "raise" or "return"'):
        bracing.sweep(scenarios, errors="ignore")  # type: ignore[call-overload]


def test_sweep_workers_are_checked_and_capped() -> None:
    scenarios = variants()[:2]
    for bad in (-1, -(10**20)):
        with pytest.raises(bracing.InputError, match=r"^workers must be at least 1"):
            bracing.sweep(scenarios, workers=bad)
    start = time.perf_counter()
    for workers in (5000, 10**20):  # capped to the two runs (5000 threads took a minute)
        results = bracing.sweep(scenarios, workers=workers)
        assert all(isinstance(r, bracing.Result) for r in results)
    assert time.perf_counter() - start < 30.0


def test_sweep_document_errors_are_run_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    scenarios = variants()[:3]
    scenarios[1].name = "unreadable"
    original = bracing.Scenario._json

    def broken(self: bracing.Scenario, run: bool = False) -> str:
        text = original(self, run)
        return text.replace('"dt":', '"dt": "x", "oops":') if self.name == "unreadable" else text

    monkeypatch.setattr(bracing.Scenario, "_json", broken)
    with pytest.raises(bracing.ScenarioError, match=r'^scenario 1 \("unreadable"\): ') as e:
        bracing.sweep(scenarios)
    assert e.value.index == 1 and e.value.results is not None
    assert isinstance(e.value.results[0], bracing.Result)
    assert isinstance(e.value.results[2], bracing.Result)
    assert e.value.results[1] is e.value
    results = bracing.sweep(scenarios, errors="return")
    assert [type(r) for r in results] == [bracing.Result, bracing.ScenarioError, bracing.Result]


def chain_scenario(duration: float) -> bracing.Scenario:
    """A 24-joint chain held upright by gravity compensation: slow steps, small records."""
    n = 24
    links = [
        {
            "name": f"l{i}",
            "joint": {
                "type": "revolute",
                "axis": [1, 0, 0],
                "origin": {"xyz": [0, 0, 0.1 if i else 0]},
                "damping": 0.1,
            },
            "inertial": {
                "mass": 0.1,
                "com": [0, 0, 0.05],
                "inertia": {"ixx": 1e-3, "iyy": 1e-3, "izz": 1e-4},
            },
        }
        for i in range(n)
    ]
    return bracing.Scenario.from_dict(
        {
            "name": "chain",
            "model": {"name": "chain", "links": links},
            "actuation": "torque",
            "simulation": {"dt": 0.005, "duration": duration},
            "initial": {"q": [0.0] * n},
            "controller": {"type": "gravity_compensation"},
        }
    )


def test_ctrl_c_stops_a_sweep() -> None:
    short = chain_scenario(5.0)
    per_second = min(short.run().wall_time for _ in range(3)) / 5.0  # wall s per simulated s
    # Four runs of about 10 s each on two workers: at least 20 s to the end.
    scenarios = [chain_scenario(10.0 / per_second) for _ in range(4)]
    timer = threading.Timer(0.5, _thread.interrupt_main)
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            bracing.sweep(scenarios, workers=2)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 8.0
    # The interpreter and the core are usable afterwards.
    assert isinstance(bracing.sweep([short])[0], bracing.Result)


def test_sweep_progress(capsys: pytest.CaptureFixture[str]) -> None:
    calls: list[tuple[int, int]] = []
    bracing.sweep(variants()[:3], progress=lambda d, t: calls.append((d, t)))
    assert sorted(calls) == [(1, 3), (2, 3), (3, 3)]
    bracing.sweep(variants()[:2], progress=True)
    assert "sweep [" in capsys.readouterr().err


# ---- progress, GIL, signals ----------------------------------------------------------------


def test_run_progress(capsys: pytest.CaptureFixture[str]) -> None:
    calls: list[tuple[int, int]] = []
    paper(2.0).run(progress=lambda k, total: calls.append((k, total)))
    assert calls[-1] == (400, 400) and len(calls) == 100
    assert all(b[0] > a[0] for a, b in itertools.pairwise(calls))
    paper(1.0).run(progress=True)
    err = capsys.readouterr().err
    assert "paper [" in err and "200/200 steps" in err and err.endswith("\n")
    with pytest.raises(bracing.InputError, match="progress must be True, False or a callable"):
        paper(1.0).run(progress="yes")  # type: ignore[arg-type]


def test_progress_callback_errors_stop_the_run() -> None:
    def fail(k: int, total: int) -> None:
        raise RuntimeError(f"stop at {k}")

    with pytest.raises(RuntimeError, match=r"^stop at 2$"):
        paper(1.0).run(progress=fail)


def test_run_releases_the_gil() -> None:
    count = [0]
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            count[0] += 1

    thread = threading.Thread(target=spin)
    thread.start()
    try:
        time.sleep(0.05)
        c0, t0 = count[0], time.perf_counter()
        time.sleep(0.05)  # sleeping releases the GIL: the spinning rate alone
        rate = (count[0] - c0) / (time.perf_counter() - t0)
        sc = paper(200.0)
        c0 = count[0]
        result = sc.run()
        spun = count[0] - c0
    finally:
        stop.set()
        thread.join()
    # With the GIL held the thread would only run between the switch intervals around the call.
    assert spun > 0.3 * rate * result.wall_time, (spun, rate, result.wall_time)


def test_ctrl_c_stops_a_run() -> None:
    # 2e4 s at 5 ms (4e6 steps, about 12 s): long enough that the run cannot end before a
    # late timer on a busy machine sends the signal; the stop is timed from the signal, which
    # the run checks at least every 50 ms.
    sc = paper(2e4)
    sent: list[float] = []

    def send() -> None:
        sent.append(time.perf_counter())
        _thread.interrupt_main()

    timer = threading.Timer(0.05, send)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        sc.run()
    stopped = time.perf_counter()
    timer.join()
    assert sent and stopped - sent[0] < 2.0


# ---- errors of a run ----------------------------------------------------------------------


def test_pulling_contact() -> None:
    sc = paper(1.0)
    bracing_controller(sc).force_target = [-1.0]
    with pytest.raises(bracing.ContactError) as info:
        sc.run()
    e = info.value
    # The message names the contact, the time, the step and f_n (−1 N up to rounding).
    prefix = 'contact "elbow_on_table" would pull at t = 0 s (step 0): f_n = '
    assert str(e).startswith(prefix) and str(e).endswith(" N < 0")
    assert abs(float(str(e)[len(prefix) : -len(" N < 0")]) + 1.0) < 1e-9
    assert e.contact == "elbow_on_table" and e.step == 0 and e.time == 0.0
    assert e.force is not None and abs(e.force + 1.0) < 1e-9
    assert isinstance(e.result, bracing.Result) and len(e.result) == 0
    sc.simulation.on_pull = "continue"
    r = sc.run()
    assert r.events[0]["kind"] == "pull_start" and r.events[0]["step"] == 0
    assert r.events[0]["contact"] == 0 and abs(r.events[0]["force"] + 1.0) < 1e-9
    assert r.summary().pull_events == 1


def test_non_finite_state() -> None:
    sc = paper(1.0)
    sc.actuation = "torque"
    sc.contacts = []
    sc.controller = bracing.ConstantInput([1e300, -1e300, 1e300, -1e300])
    with pytest.raises(bracing.SimulationError, match=r"^non-finite .* at step \d+") as info:
        sc.run()
    e = info.value
    assert isinstance(e.step, int) and isinstance(e.time, float) and isinstance(e.quantity, str)
    # The partial result holds the samples before the failed step (and its own sample when the
    # failure came at a later RK4 stage).
    assert e.result is not None and len(e.result) in (e.step, e.step + 1)


def test_inconsistent_contact_during_a_run_says_where() -> None:
    """Large friction (K = 20) makes the contact Painlevé-inconsistent once the elbow slides
    (here within the first step: at its later RK4 stages the elbow moves)."""
    sc = paper(5.0)
    sc.contacts[0].friction = 20.0
    with pytest.raises(bracing.ContactError, match="Painlevé") as info:
        sc.run()
    e = info.value
    assert e.contact == "elbow_on_table" and e.step is not None
    assert e.time == pytest.approx(e.step * 0.005)
    assert e.result is not None and len(e.result) in (e.step, e.step + 1)
