"""Core records crossing into Python through serde: the dataclasses of ``bracing._records``."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import pytest

import bracing


@pytest.fixture(scope="module")
def short_result() -> bracing.Result:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = 0.5
    return sc.run()


def test_summaries_are_frozen_dataclasses(short_result: bracing.Result) -> None:
    s = short_result.summary()
    assert type(s) is bracing.Summary and type(s).__module__ == "bracing._records"
    assert isinstance(s.forces[0], bracing.ForceSummary)
    assert isinstance(s.tasks[0], bracing.TaskSummary)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "other"  # type: ignore[misc]
    assert s == short_result.summary(), "equal fields, equal records"
    d = s.to_dict()
    assert list(d) == [f.name for f in dataclasses.fields(bracing.Summary)]
    assert d["forces"][0] == s.forces[0].to_dict() and isinstance(d["tasks"][0], dict)


def test_text_of_any_summary_is_the_cores(short_result: bracing.Result) -> None:
    s = short_result.summary()
    renamed = dataclasses.replace(s, name="renamed", tasks=[])
    text = str(renamed)
    assert text.startswith('run "renamed": 0.500 s simulated, 101 samples')
    assert "error  final" in str(s) and "error  final" not in text


def test_nan_stays_nan(short_result: bracing.Result, tmp_path: pathlib.Path) -> None:
    path = tmp_path / "run.json"
    short_result.to_json(path)
    doc = json.loads(path.read_text())
    del doc["wall_time"]  # not measured: no real-time factor
    path.write_text(json.dumps(doc))
    s = bracing.Result.from_json(path).summary()
    assert s.wall_time == 0.0 and math.isnan(s.real_time_factor)
    assert math.isnan(s.to_dict()["real_time_factor"])
    assert str(s).endswith("real-time factor NaNx")
