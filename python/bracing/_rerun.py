"""A rerun recording of a run (:meth:`bracing.Result.to_rerun`), with ``rerun-sdk``.

``rerun-sdk`` is optional (``pip install rerun-sdk``) and imported only here, when a recording
is written; without it :meth:`Result.to_rerun` raises :class:`ImportError` saying so.

What the ``.rrd`` file holds, on the timeline ``time`` (the sample times, s):

- ``world/links``: the links as line strips, one 2-point strip per segment, as
  :meth:`Result.animate` draws them (each link from its parent's origin, and to its named
  points), from the model's kinematics at the recorded ``q``;
- ``world/points``: the named points, labelled;
- ``world/contacts``: each contact's normal force as an arrow from the contact point along the
  surface normal (0.005 m/N, as :meth:`Result.animate`), labelled ``<contact>: <f_n> N``;
- ``world/path/<point>``: the whole path of each task point (static), and
  ``plots/f_n/<contact>``: f_n as a scalar series;
- ``world/surfaces/<contact>``: planes as a square mesh around the contact, spheres as
  ellipsoids (static);
- ``world/collisions``: the model's collision candidates (spheres, including URDF meshes'
  bounding spheres) as ellipsoids at their centres.

The file is written atomically: the recording is kept in memory, written to a temporary file
in the target folder, and renamed over ``path``.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from typing import Any

import numpy as np

from ._animate import FORCE_SCALE, _normal, geometry, link_segments, plane_patch


def to_rerun(
    result: Any,
    path: str | os.PathLike[str],
    scenario: Any = None,
    model: Any = None,
) -> None:
    """Writes the rerun recording of ``result`` to ``path`` (see the module docs)."""
    try:
        import rerun as rr
    except ImportError as e:
        raise ImportError(
            "Result.to_rerun needs the optional package rerun-sdk (pip install rerun-sdk)"
        ) from e
    path = pathlib.Path(path)
    model, contacts = geometry(result, scenario, model)
    t = np.asarray(result.t, dtype=float)
    count = len(t)
    if count == 0:
        raise ValueError("to_rerun: the result has no samples")
    frames = np.arange(count)
    points = {k: np.asarray(v, dtype=float) for k, v in result.points.items()}
    segments = link_segments(result, model, frames)  # (T, m, 2, 3)

    rec = rr.RecordingStream("bracing", recording_id=result.name or "run")
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    memory = rec.memory_recording()
    times = rr.TimeColumn("time", duration=t)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    m = segments.shape[1]
    rec.send_columns(
        "world/links",
        indexes=[times],
        columns=rr.LineStrips3D.columns(strips=list(segments.reshape(-1, 2, 3))).partition(
            [m] * count
        ),
    )
    if points:
        names = list(points)
        stacked = np.stack([points[n] for n in names], axis=1)  # (T, k, 3)
        rec.send_columns(
            "world/points",
            indexes=[times],
            columns=rr.Points3D.columns(positions=stacked.reshape(-1, 3)).partition(
                [len(names)] * count
            ),
        )
        rec.log("world/points", rr.Points3D.from_fields(labels=names), static=True)

    f_n = np.asarray(result.f_n, dtype=float).reshape(count, -1)
    drawn = [
        (j, name, point, surface)
        for j, (name, point, surface) in enumerate(contacts)
        if point in points and j < f_n.shape[1]
    ]
    if drawn:
        origins = np.stack([points[p] for _, _, p, _ in drawn], axis=1)  # (T, c, 3)
        vectors = np.stack(
            [
                np.array([_normal(s, x) for x in points[p]]) * np.nan_to_num(f_n[:, [j]])
                for j, _, p, s in drawn
            ],
            axis=1,
        )
        labels = [
            f"{name}: {f:.2f} N"
            for k in range(count)
            for j, name, _, _ in drawn
            for f in [f_n[k, j]]
        ]
        rec.send_columns(
            "world/contacts",
            indexes=[times],
            columns=rr.Arrows3D.columns(
                origins=origins.reshape(-1, 3),
                vectors=(vectors * FORCE_SCALE).reshape(-1, 3),
                labels=labels,
            ).partition([len(drawn)] * count),
        )
    for j, (name, _, _) in enumerate(contacts):
        if j < f_n.shape[1]:
            rec.send_columns(
                f"plots/f_n/{name}",
                indexes=[times],
                columns=rr.Scalars.columns(scalars=f_n[:, j]),
            )

    telemetry = result.telemetry
    traced = [p for p in points if f"{p}_error" in telemetry] or list(points)[-1:]
    for name in traced:
        rec.log(f"world/path/{name}", rr.LineStrips3D([points[name]]), static=True)

    every = segments.reshape(-1, 3)
    half = max(float((every.max(axis=0) - every.min(axis=0)).max()) / 2 * 1.15, 0.05)
    for name, point, surface in contacts:
        if hasattr(surface, "normal"):
            anchor = points[point].mean(axis=0) if point in points else every.mean(axis=0)
            corners = plane_patch(surface, anchor, half).reshape(-1, 3)
            rec.log(
                f"world/surfaces/{name}",
                rr.Mesh3D(
                    vertex_positions=corners,
                    triangle_indices=[[0, 1, 3], [0, 3, 2]],
                    albedo_factor=[210, 180, 140, 120],
                ),
                static=True,
            )
        elif hasattr(surface, "center"):
            rec.log(
                f"world/surfaces/{name}",
                rr.Ellipsoids3D(
                    centers=[surface.center],
                    half_sizes=[[surface.radius] * 3],
                    fill_mode="majorwireframe",
                ),
                static=True,
            )

    if model is not None and model.candidate_names:
        _log_candidates(rr, rec, result, model, times, count)

    rec.flush()
    data = memory.drain_as_bytes()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


def _log_candidates(rr: Any, rec: Any, result: Any, model: Any, times: Any, count: int) -> None:
    """The collision candidates as spheres at their centres (the model's kinematics at the
    recorded ``q``)."""
    q = np.asarray(result.q, dtype=float)
    names = list(model.candidate_names)
    radii = model.candidate_radii
    centres = np.asarray(model.candidate_positions(q))  # (T, k, 3)
    rec.send_columns(
        "world/collisions",
        indexes=[times],
        columns=rr.Ellipsoids3D.columns(centers=centres.reshape(-1, 3)).partition(
            [len(names)] * count
        ),
    )
    rec.log(
        "world/collisions",
        rr.Ellipsoids3D.from_fields(
            half_sizes=[[r, r, r] for r in radii], labels=names, fill_mode="majorwireframe"
        ),
        static=True,
    )
