"""Figures of the Franka Panda bracing its elbow on a table (``scenarios/panda_brace.toml``)
in the three controller forms.

    python python/examples/panda_figures.py                  # writes out/figures/*.png
    python python/examples/panda_figures.py --out DIR --duration 10

Figures (PNG, matplotlib with the Agg backend):

- ``panda_brace.png``: the arm (its link frames' origins joined) at several instants, seen
  from the side and from above, with the table, the elbow contact and the hand's circle
  (inverse-dynamics form);
- ``panda_force.png``: per form, the elbow force f_n against f_nd = 20 N at the samples, the
  hand (TCP) error and the pen's angle from vertical over time.

The URDF is read from the installed ``example-robot-data`` package (``bracing.robot_data_dir()``:
``$BRACING_ROBOT_DATA``, else this interpreter's ``importlib.metadata``). The pen angle is
the angle between −z and the direction from the recorded point ``pen_top`` (10 cm up the TCP's
z axis) to the TCP. The Jacobian-transpose forms (paper, priority) take their gains (N/m,
N·m/rad) and the gravity feed-forward from ``scenarios/panda_brace.jt_gains.toml``, as
``cargo run --example panda_brace`` does.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import bracing

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser, from PyPI
    import tomli as tomllib  # type: ignore[import-not-found]

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "panda_brace.toml"
FORMS = ("paper", "priority", "inverse_dynamics")
COLORS = {"paper": "tab:blue", "priority": "tab:orange", "inverse_dynamics": "tab:green"}
LABELS = {"paper": "paper (42)–(45)", "priority": "priority", "inverse_dynamics": "inverse dyn."}
# The Jacobian-transpose forms' gains and feed-forward: edits of the scenario by dotted path.
JT_GAINS = ROOT / "scenarios" / "panda_brace.jt_gains.toml"
CHAIN = [f"panda_link{k}" for k in range(1, 8)] + ["hand"]
SETTLE = 1.0


def scenario(form: str, duration: float) -> bracing.Scenario:
    sc = bracing.Scenario.from_file(SCENARIO)
    sc.simulation.duration = duration
    sc = sc.with_value("controller.form", form)
    if form != "inverse_dynamics":
        for path, value in tomllib.loads(JT_GAINS.read_text(encoding="utf-8")).items():
            sc = sc.with_value(path, value)
    return sc


def hand_target(r: bracing.Result) -> np.ndarray[Any, Any]:
    """The hand's desired position at the samples (the controller's telemetry), shape (T, 3)."""
    return np.stack([r.telemetry[f"hand_target_{a}"] for a in "xyz"], axis=1)


def pen_angle(r: bracing.Result) -> np.ndarray[Any, Any]:
    d = r.points["hand"] - r.points["pen_top"]
    cos = -d[:, 2] / np.linalg.norm(d, axis=1)
    angle: np.ndarray[Any, Any] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return angle


def panda_brace(r: bracing.Result, table: float, out: pathlib.Path) -> None:
    fig, (side, top) = plt.subplots(1, 2, figsize=(11, 4.8))
    target = hand_target(r)
    instants = np.linspace(0.0, min(r.t[-1], 10.0), 4, endpoint=False)  # one lap
    shades = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(instants)))
    side.fill_between([-0.1, 0.7], table - 0.08, table, color="0.85", zorder=0)
    side.axhline(table, color="0.4", lw=2, zorder=0)
    side.text(0.68, table - 0.05, f"table z = {table} m", ha="right", fontsize=8, color="0.3")
    for t, c in zip(instants, shades, strict=True):
        k = int(np.argmin(np.abs(r.t - t)))
        pts = np.array([r.points[p][k] for p in CHAIN])
        side.plot(pts[:, 0], pts[:, 2], "-o", color=c, lw=1.6, ms=3, label=f"t = {r.t[k]:.0f} s")
        top.plot(pts[:, 0], pts[:, 1], "-o", color=c, lw=1.6, ms=3)
        pad = r.points["elbow_pad"][k]
        side.plot(pad[0], pad[2], "v", color="tab:red", ms=6)
        top.plot(pad[0], pad[1], "v", color="tab:red", ms=6)
    hand = r.points["hand"]
    side.plot(target[:, 0], target[:, 2], "k--", lw=0.8)
    side.plot(hand[:, 0], hand[:, 2], color="0.5", lw=0.6)
    top.plot(target[:, 0], target[:, 1], "k--", lw=0.8, label="hand circle (target)")
    top.plot(hand[:, 0], hand[:, 1], color="0.5", lw=0.6, label="hand (TCP)")
    top.plot(*r.points["elbow_pad"][:, :2].T, color="tab:red", lw=0.8, label="elbow pad path")
    side.set_title("side view (x–z)", fontsize=10)
    top.set_title("top view (x–y)", fontsize=10)
    for ax, ylabel in ((side, "z (m)"), (top, "y (m)")):
        ax.set_xlabel("x (m)")
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal")
    side.legend(fontsize=7, loc="upper left")
    top.legend(fontsize=7, loc="upper left")
    fig.suptitle(
        "Panda bracing its elbow on the table (f_nd = 20 N) while the hand draws a 10 cm circle "
        "5 cm above it, pen vertical (inverse dynamics)",
        fontsize=10,
    )
    fig.tight_layout()
    bracing.save_figure(fig, out / "panda_brace.png")


def panda_force(results: dict[str, bracing.Result], out: pathlib.Path) -> None:
    fig, (force, hand, pen) = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for form, r in results.items():
        c = COLORS[form]
        err = np.linalg.norm(r.points["hand"] - hand_target(r), axis=1)
        f_nd = r.telemetry["f_nd_elbow_on_table"]
        force.plot(r.t, r.f_n[:, 0] - f_nd, color=c, lw=1.0, label=LABELS[form])
        hand.semilogy(r.t, np.maximum(err, 1e-9) * 1e3, color=c, lw=1.0, label=LABELS[form])
        pen.semilogy(r.t, np.maximum(pen_angle(r), 1e-7), color=c, lw=1.0, label=LABELS[form])
        late = r.t >= SETTLE
        print(
            f"{form}: max |f_n - f_nd| = {np.max(np.abs(r.f_n[:, 0] - f_nd)):.2e} N at the "
            f"samples, hand RMS {np.sqrt(np.mean(err[late] ** 2)) * 1e3:.4f} mm, "
            f"pen max {np.max(pen_angle(r)[late]):.4f} deg"
        )
    force.set_ylabel("f_n − f_nd at the samples (N)")
    force.set_title("elbow force error (exact at the samples in every form)", fontsize=9)
    force.legend(fontsize=8)
    hand.set_ylabel("hand error (mm)")
    pen.set_ylabel("pen angle from vertical (°)")
    pen.axhline(1.0, color="k", ls="--", lw=0.8)
    pen.set_xlabel("t (s)")
    fig.tight_layout()
    bracing.save_figure(fig, out / "panda_force.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "out" / "figures")
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scenarios = {form: scenario(form, args.duration) for form in FORMS}
    results = {form: sc.run() for form, sc in scenarios.items()}
    surface = scenarios["inverse_dynamics"].contacts[0].surface
    assert isinstance(surface, bracing.Plane)
    table = surface.offset
    panda_brace(results["inverse_dynamics"], table, args.out)
    panda_force(results, args.out)
    print(f"wrote {args.out / 'panda_brace.png'} and {args.out / 'panda_force.png'}")


if __name__ == "__main__":
    main()
