"""Result.to_rerun: the .rrd file read back with rerun's own reader holds the links, the
contact forces, the path and the collision candidates at every sample; without rerun-sdk a
clear ImportError."""

from __future__ import annotations

import builtins
import pathlib
from typing import Any

import numpy as np
import pytest

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run() -> tuple[bracing.Scenario, Any]:
    scenario = bracing.Scenario.from_file(ROOT / "scenarios" / "paper_collisions.toml")
    scenario.simulation.duration = 0.5
    return scenario, scenario.run()


def test_to_rerun_writes_a_recording_rerun_reads_back(
    tmp_path: pathlib.Path, run: tuple[bracing.Scenario, Any]
) -> None:
    rr = pytest.importorskip("rerun", reason="rerun-sdk is not installed")
    from rerun.chunk import RrdReader

    scenario, result = run
    path = tmp_path / "sub" / "run.rrd"
    result.to_rerun(path)
    assert path.read_bytes()[:4] == b"RRF2", "not an rrd file"
    assert [p.name for p in path.parent.iterdir()] == ["run.rrd"], "a temporary file is left"
    reader = RrdReader(str(path))
    assert [r.application_id for r in reader.recordings()] == ["bracing"]
    rows: dict[str, list[Any]] = {}
    for chunk in reader.store().stream().to_chunks():
        rows.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    count = len(result.t)
    model = scenario.load_model()
    for entity, column in [
        ("/world/links", "LineStrips3D:strips"),
        ("/world/contacts", "Arrows3D:vectors"),
        ("/world/collisions", "Ellipsoids3D:centers"),
        ("/world/points", "Points3D:positions"),
    ]:
        batches = [b for b in rows[entity] if "time" in b.schema.names]
        assert sum(b.num_rows for b in batches) == count, entity
        assert all(column in b.schema.names for b in batches), entity
    assert "/world/path/hand" in rows and "/world/surfaces/elbow_on_table" in rows
    # A sample read back: the strips' ends are the link origins and the arrows are f_n along
    # the table's normal, 0.005 m/N (float32 in the file).
    k = count // 2
    links = [b for b in rows["/world/links"] if "time" in b.schema.names]
    by_time = {}
    for b in links:
        for t, strips in zip(
            b.column("time").to_pylist(), b.column("LineStrips3D:strips").to_pylist(), strict=True
        ):
            by_time[t.total_seconds() if hasattr(t, "total_seconds") else t] = strips
    t_k = sorted(by_time)[k]
    strips = np.asarray(by_time[t_k], dtype=float)
    origins = np.asarray(model.link_origins(np.asarray(result.q)[k]))
    np.testing.assert_allclose(strips[: model.dof, 1], origins, atol=1e-6)
    arrows = [b for b in rows["/world/contacts"] if "time" in b.schema.names]
    vectors = np.concatenate(
        [np.asarray(b.column("Arrows3D:vectors").to_pylist(), dtype=object) for b in arrows]
    )
    first = np.asarray(vectors[0], dtype=float)
    f_n = np.asarray(result.f_n)[0]
    np.testing.assert_allclose(first[0], [0.0, 0.0, 0.005 * f_n[0]], atol=1e-5)
    centres = np.asarray(model.candidate_positions(np.asarray(result.q)[0]))
    assert centres.shape == (len(model.candidate_names), 3)
    _ = rr


def test_to_rerun_without_rerun_sdk_says_so(
    tmp_path: pathlib.Path, run: tuple[bracing.Scenario, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    real = builtins.__import__

    def no_rerun(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "rerun" or name.startswith("rerun."):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rerun)
    with pytest.raises(ImportError, match="pip install rerun-sdk"):
        run[1].to_rerun(tmp_path / "run.rrd")
    assert not list(tmp_path.iterdir())


def test_candidate_positions_follow_the_links() -> None:
    """A candidate's centre from candidate_positions equals its link's kinematics: the paper
    arm's zero-radius spheres sit at the named points of the same name."""
    model = bracing.Scenario.from_file(ROOT / "scenarios" / "paper_collisions.toml").load_model()
    q = np.array([0.3, -0.4, 0.5, 0.2])[: model.dof]
    centres = np.asarray(model.candidate_positions(q))
    matched = 0
    for name, c, r in zip(model.candidate_names, centres, model.candidate_radii, strict=True):
        if name in model.point_names:
            np.testing.assert_allclose(c, model.point_position(q, name), atol=1e-12)
            assert r == 0.0
            matched += 1
    assert matched >= 2, model.candidate_names
    both = np.asarray(model.candidate_positions(np.stack([q, q])))
    np.testing.assert_allclose(both[1], centres, atol=0)
