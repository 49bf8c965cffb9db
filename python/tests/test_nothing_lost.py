"""Nothing lost, nothing crashes: a run too long to record raises instead of
aborting the process, Ctrl-C stops a run promptly whatever its step count, writers replace
files atomically, contacts must start on their surfaces, and the smaller errors."""

from __future__ import annotations

import _thread
import errno
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

import bracing
from bracing import _bracing


def paper(duration: float) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = duration
    return sc


# ---- a long run: an error, not an abort -----------------------------------------------------


def test_a_run_too_long_to_record_raises_memory_error_quickly() -> None:
    start = time.perf_counter()
    with pytest.raises(MemoryError) as info:
        paper(1e6).run()
    elapsed = time.perf_counter() - start
    e = info.value
    assert isinstance(e, bracing.OutOfMemoryError) and isinstance(e, bracing.BracingError)
    assert "200000001 samples" in str(e) and " GB " in str(e)
    assert isinstance(e.bytes, int) and e.bytes > 16e9
    assert elapsed < 2.0


def test_a_sweep_with_a_run_too_long_returns_the_others() -> None:
    short = paper(0.5)
    results = bracing.sweep([short, paper(1e6), short], workers=2, errors="return")
    assert isinstance(results[1], bracing.OutOfMemoryError)
    assert results[1].index == 1
    for r in (results[0], results[2]):
        assert isinstance(r, bracing.Result) and len(r) == 101


def test_out_of_memory_error_pickles() -> None:
    import pickle

    e = pickle.loads(pickle.dumps(bracing.OutOfMemoryError("message")))
    assert type(e) is bracing.OutOfMemoryError and str(e) == "message"


# ---- Ctrl-C: checked by time, not only by step count -----------------------------------------


def interrupt_after(delay: float) -> tuple[threading.Timer, list[float]]:
    sent: list[float] = []

    def send() -> None:
        sent.append(time.perf_counter())
        _thread.interrupt_main()

    timer = threading.Timer(delay, send)
    timer.start()
    return timer, sent


def test_ctrl_c_is_checked_by_time_between_progress_reports() -> None:
    # Progress only at the end (every = 1e9 steps): the signal is still seen within ~50 ms.
    # 2e4 s at 5 ms is 4e6 steps, about 12 s: the run cannot end before the signal.
    sc = paper(2e4)
    timer, sent = interrupt_after(0.05)
    with pytest.raises(KeyboardInterrupt):
        _bracing._run(sc._json(run=True), None, None, None, 10**9)
    stopped = time.perf_counter()
    timer.join()
    assert sent and stopped - sent[0] < 2.0


# ---- writers: atomic, and their errors ------------------------------------------------------

_FAILING_WRITE = """
import resource, signal, sys
import bracing
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, resource.RLIM_INFINITY))
sc = bracing.Scenario.paper()
sc.simulation.duration = 1.0
try:
    sc.run().to_csv(sys.argv[1])
except bracing.BracingError as e:
    c = e.__cause__
    assert isinstance(c, OSError), repr(c)
    print(c.errno, c.strerror, c.filename, sep="|")
"""


def test_a_write_that_fails_midway_keeps_the_old_file(tmp_path: Path) -> None:
    # A file-size limit (RLIMIT_FSIZE, in a child process) makes the write fail with EFBIG
    # after 20 kB: the previous file stays whole and no temporary file is left behind.
    path = tmp_path / "run.csv"
    paper(0.01).run().to_csv(path)
    before = path.read_bytes()
    child = subprocess.run(
        [sys.executable, "-c", _FAILING_WRITE, str(path)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    code, strerror, filename = child.stdout.strip().split("|")
    assert int(code) == errno.EFBIG and strerror == os.strerror(errno.EFBIG)
    assert filename == str(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_to_csv_cause_has_errno_strerror_and_filename(tmp_path: Path) -> None:
    r = paper(0.01).run()
    (tmp_path / "taken").mkdir()
    with pytest.raises(bracing.BracingError, match="cannot access") as info:
        r.to_csv(tmp_path / "taken")  # a directory where the file should go
    cause = info.value.__cause__
    assert isinstance(cause, IsADirectoryError), repr(cause)
    assert cause.errno == errno.EISDIR and cause.strerror == os.strerror(errno.EISDIR)
    assert os.fspath(cause.filename) == str(tmp_path / "taken")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_a_parent_that_is_a_file_is_named(tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    plain.write_text("x")
    sc = paper(0.01)
    r = sc.run()
    calls: list[tuple[type[bracing.BracingError], Callable[[], None]]] = [
        (bracing.BracingError, lambda: r.to_csv(plain / "run.csv")),
        (bracing.BracingError, lambda: r.to_json(plain / "a" / "run.json")),
        (bracing.ScenarioError, lambda: sc.save(plain / "sc.toml")),
        (bracing.ModelError, lambda: bracing.Model.paper_arm().save(plain / "m.toml")),
    ]
    for cls, call in calls:
        with pytest.raises(cls, match=re.escape(f"{plain} is not a directory") + "$") as info:
            call()
        cause = info.value.__cause__
        assert isinstance(cause, NotADirectoryError) and cause.errno == errno.ENOTDIR
        assert os.fspath(cause.filename) == str(plain)


# ---- contacts must start on their surfaces ----------------------------------------------------


def test_a_contact_off_its_surface_is_a_contact_error() -> None:
    sc = paper(0.1)
    plane = sc.contacts[0].surface
    assert isinstance(plane, bracing.Plane)
    plane.offset = 0.3
    with pytest.raises(bracing.ContactError, match=r"does not start on its surface") as info:
        sc.run()
    assert info.value.contact == "elbow_on_table"
    assert "C(q0) = -0.3" in str(info.value)
    sc.simulation.initial_gap_tolerance = 0.5  # a way through, for a start off the surface
    assert len(sc.run()) == 21


# ---- smaller errors ---------------------------------------------------------------------------


def test_a_step_longer_than_the_duration_raises() -> None:
    sc = paper(0.002)
    with pytest.raises(bracing.InputError, match="longer than the duration") as info:
        sc.run()
    assert info.value.argument == "dt"


def test_an_unknown_model_name_lists_the_built_in_models() -> None:
    sc = paper(0.1)
    sc.model = "paperarm"
    with pytest.raises(bracing.ModelError) as info:
        sc.run()
    text = str(info.value)
    assert 'no built-in model or model file "paperarm"' in text and '["paper_arm"]' in text
    assert "unsupported file format" not in text


# ---- figures and animations: written atomically ---------------------------------------------


def test_save_figure_keeps_the_previous_file_when_the_write_fails(tmp_path: Path) -> None:
    import doctest

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bracing import _files

    failures, tried = doctest.testmod(_files, verbose=False)
    assert tried > 0 and failures == 0

    out = tmp_path / "fig.png"
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    bracing.save_figure(fig, out)
    good = out.read_bytes()
    assert good[:4] == b"\x89PNG"

    class Broken(Exception):
        pass

    def half_then_fail(temp: Path, **_: object) -> None:
        temp.write_bytes(b"half")  # a truncated figure, as a full disk would leave
        raise Broken

    fig, ax = plt.subplots()
    fig.savefig = half_then_fail  # type: ignore[method-assign, assignment]
    with pytest.raises(Broken):
        bracing.save_figure(fig, out)
    assert out.read_bytes() == good  # the old figure, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]  # no temporary left
    assert not plt.fignum_exists(fig.number)  # closed even on failure
