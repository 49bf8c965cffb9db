"""3-D animation of a run (:meth:`bracing.Result.animate`), with matplotlib.

What is drawn, per frame (a subsample of at most ``max_frames`` samples):

- the links as segments, from each link frame's origin to its children's (and from the world
  origin to the first links), plus segments to the named points on each link (tips, hands),
  computed with :meth:`Model.link_origins` from the recorded ``q`` when a model is known
  (``model``, else the scenario's, else the one the result records in ``info["model"]``);
  without one (a result written before models were recorded), a polyline through the
  recorded named points;
- the contact points and their normal forces as arrows along the surface normal (length
  0.005 m/N, i.e. 20 N → 0.1 m);
- the surfaces: planes as a square patch around the contacts, spheres as wireframes (the
  scenario's contacts, else the ones the result records in ``info["contact_specs"]``);
- the path of every task point (a telemetry channel ``<point>_error``, else the last recorded
  point) up to the frame.

An ``.html`` path gets ``FuncAnimation.to_jshtml()`` (frames embedded as base64 PNG, script
inline: no network); ``.gif`` uses Pillow, ``.mp4`` ffmpeg, when matplotlib has the writer.
The file is written atomically (a temporary file renamed into place).
"""

from __future__ import annotations

import itertools
import json
import os
import pathlib
import re
import types
from typing import Any

import numpy as np

from ._bracing import Model
from ._files import atomic_path

FORCE_SCALE = 0.005  # m per N of normal force


# matplotlib's player links Font Awesome from a CDN for its button icons; inline text glyphs
# instead, so that the page needs no network.
_ICONS = {
    "fast-backward": "|<<",
    "step-backward": "|<",
    "pause": "||",
    "play": ">",
    "step-forward": ">|",
    "fast-forward": ">>|",
    "minus": "-",
    "plus": "+",
}


def _offline(html: str) -> str:
    css = "".join(f'.fa-{k}::before{{content:"{v}"}}' for k, v in _ICONS.items())
    return re.sub(r"<link[^>]*font-awesome[^>]*>", lambda _: f"<style>{css}</style>", html)


def _surfaces(scenario: Any) -> list[tuple[str, str, Any]]:
    """(contact name, point name, surface spec) of each contact of a scenario."""
    out = []
    for c in getattr(scenario, "contacts", None) or []:
        out.append((c.name or c.point, c.point, c.surface))
    return out


def _recorded_surfaces(info: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """(contact name, point name, surface) of each contact a result records (its
    ``info["contact_specs"]``; a custom surface records none and is not drawn)."""
    out = []
    for c in info.get("contact_specs") or []:
        if c is not None:
            out.append((c["name"] or c["point"], c["point"], types.SimpleNamespace(**c["surface"])))
    return out


def geometry(result: Any, scenario: Any = None, model: Any = None) -> tuple[Any, list[Any]]:
    """The model and the contacts (name, point, surface) to draw ``result`` with: ``model``
    and the scenario's when given, else what the result itself records."""
    info = result.info
    if model is None and scenario is not None:
        model = scenario.load_model()
    if model is None and info.get("model") is not None:
        model = Model.from_json(json.dumps(info["model"]))
    contacts = _surfaces(scenario) if scenario is not None else _recorded_surfaces(info)
    return model, contacts


def link_segments(result: Any, model: Any, frames: np.ndarray) -> np.ndarray:
    """The segments drawn for the links at the samples ``frames``: shape (T', m, 2, 3), from
    ``model``'s kinematics at the recorded ``q`` (each link from its parent's origin, and to
    its named points), or a polyline through the recorded points without a model."""
    points = {k: np.asarray(v) for k, v in result.points.items()}
    if model is not None:
        q = np.asarray(result.q)[frames]
        origins = np.asarray(model.link_origins(q))  # (T', s, 3)
        segs = []
        for i, p in enumerate(model.parents):
            start = np.zeros((len(frames), 3)) if p < 0 else origins[:, p]
            segs.append(np.stack([start, origins[:, i]], axis=1))
        for name, link in zip(model.point_names, model.point_links, strict=True):
            if name in points:
                segs.append(np.stack([origins[:, link], points[name][frames]], axis=1))
        return np.stack(segs, axis=1)
    chain = [np.zeros((len(frames), 3))] + [v[frames] for v in points.values()]
    return np.stack([np.stack([a, b], axis=1) for a, b in itertools.pairwise(chain)], axis=1)


def plane_patch(surface: Any, anchor: np.ndarray, half: float) -> np.ndarray:
    """The corners (2, 2, 3) of a square of side ``2 half`` on the plane ``surface`` (normal
    and offset), centred at ``anchor``'s projection onto it."""
    n = np.asarray(surface.normal, dtype=float)
    n = n / np.linalg.norm(n)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    anchor = anchor - n * (n @ anchor - surface.offset)
    s_, r_ = np.meshgrid([-half, half], [-half, half])
    out: np.ndarray = anchor + s_[..., None] * u + r_[..., None] * v
    return out


def _normal(surface: Any, x: np.ndarray) -> np.ndarray:
    if hasattr(surface, "normal"):
        n: np.ndarray = np.asarray(surface.normal, dtype=float)
        return n / float(np.linalg.norm(n))
    d: np.ndarray = x - np.asarray(surface.center, dtype=float)
    out: np.ndarray = d / max(float(np.linalg.norm(d)), 1e-12)
    return -out if getattr(surface, "inside", False) else out


def animate(
    result: Any,
    path: str | os.PathLike[str],
    scenario: Any = None,
    model: Any = None,
    fps: float = 20.0,
    max_frames: int = 120,
) -> None:
    """Writes the animation of ``result`` to ``path`` (.html, .gif or .mp4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    path = pathlib.Path(path)
    ext = path.suffix.lower()
    if ext not in (".html", ".htm", ".gif", ".mp4"):
        raise ValueError(f"animate: unsupported extension {ext!r} (use .html, .gif or .mp4)")
    model, contacts = geometry(result, scenario, model)
    t = np.asarray(result.t)
    count = len(t)
    if count == 0:
        raise ValueError("animate: the result has no samples")
    frames = np.unique(np.linspace(0, count - 1, min(max_frames, count)).round().astype(int))
    points = {k: np.asarray(v) for k, v in result.points.items()}

    segments = link_segments(result, model, frames)

    f_n = np.asarray(result.f_n)
    telemetry = result.telemetry
    traced = [p for p in points if f"{p}_error" in telemetry] or list(points)[-1:]

    every = segments.reshape(-1, 3)
    lo, hi = every.min(axis=0), every.max(axis=0)
    center = (lo + hi) / 2
    half = max(float((hi - lo).max()) / 2 * 1.15, 0.05)

    fig = plt.figure(figsize=(6.4, 6.4), dpi=80)
    ax = fig.add_subplot(projection="3d")
    ax.set_xlim(center[0] - half, center[0] + half)
    ax.set_ylim(center[1] - half, center[1] + half)
    ax.set_zlim(center[2] - half, center[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    for _, point, surface in contacts:
        if hasattr(surface, "normal"):
            anchor = points[point][frames].mean(axis=0) if point in points else center
            patch = plane_patch(surface, anchor, half)
            ax.plot_surface(patch[..., 0], patch[..., 1], patch[..., 2], alpha=0.25, color="tan")
        else:
            c = np.asarray(surface.center, dtype=float)
            uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
            r = surface.radius
            ax.plot_wireframe(
                c[0] + r * np.cos(uu) * np.sin(vv),
                c[1] + r * np.sin(uu) * np.sin(vv),
                c[2] + r * np.cos(vv),
                color="tan",
                linewidth=0.5,
            )
    links = [ax.plot([], [], [], "-o", color="tab:blue", lw=4, ms=4)[0] for _ in segments[0]]
    paths = [ax.plot([], [], [], "-", color="tab:green", lw=1)[0] for _ in traced]
    arrows: list[Any] = []
    title = ax.set_title("")

    def draw(k: int) -> list[Any]:
        for line, seg in zip(links, segments[k], strict=True):
            line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        for line, name in zip(paths, traced, strict=True):
            trail = points[name][: frames[k] + 1]
            line.set_data_3d(trail[:, 0], trail[:, 1], trail[:, 2])
        while arrows:
            arrows.pop().remove()
        for j, (_, point, surface) in enumerate(contacts):
            if point not in points or j >= f_n.shape[1]:
                continue
            x = points[point][frames[k]]
            d = _normal(surface, x) * f_n[frames[k], j] * FORCE_SCALE
            arrows.append(ax.quiver(*x, *d, color="tab:red", linewidth=2))
        title.set_text(f"{result.name}  t = {t[frames[k]]:.2f} s")
        return [*links, *paths, *arrows]

    anim = animation.FuncAnimation(fig, draw, frames=len(frames), interval=1000 / fps)
    try:
        if ext in (".html", ".htm"):
            html = _offline(anim.to_jshtml(fps=round(fps), embed_frames=True))
            with atomic_path(path) as temp:
                temp.write_text(html, encoding="utf-8")
        else:
            writer = "pillow" if ext == ".gif" else "ffmpeg"
            if not animation.writers.is_available(writer):
                raise RuntimeError(f"animate: no {writer} writer for {ext} (try .html)")
            with atomic_path(path) as temp:
                anim.save(str(temp), writer=writer, fps=round(fps))
    finally:
        plt.close(fig)
