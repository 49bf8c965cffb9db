"""The paper's figures (Figs. 4–6) for the three controller forms, a decoupling figure and arm
snapshots, from the built-in paper scenario.

    python python/examples/paper_figures.py                  # writes out/figures/*.png
    python python/examples/paper_figures.py --out DIR --duration 10

Figures (PNG, matplotlib with the Agg backend):

- ``fig4_force.png``: the elbow force f_n against its target 30 N over time, at the samples
  (exact) and at the end of each zero-order-hold step (input still held);
- ``fig5_elbow.png``: the elbow position along the table (y) against its target 0.54 m;
- ``fig6_hand.png``: the hand path in the y–z plane against the circle, one panel per form;
- ``decoupling.png``: a hand-gain sweep (k_p = 100 … 500, run in parallel with
  ``bracing.sweep``): the force stays at its target while the hand error changes;
- ``arm_snapshots.png``: the links at several instants, the table and the circle.

Each figure overlays (or puts side by side) the three forms: ``paper`` (eqs. (42)–(45) as
printed), ``priority`` (task priority) and ``inverse_dynamics``. Current actuation, as the paper
scenario; the sweep uses torque actuation like ``cargo run --example decoupling``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import bracing

FORMS = ("paper", "priority", "inverse_dynamics")
COLORS = {"paper": "tab:blue", "priority": "tab:orange", "inverse_dynamics": "tab:green"}
LABELS = {"paper": "paper (42)–(45)", "priority": "priority", "inverse_dynamics": "inverse dyn."}
GAINS = (100.0, 200.0, 300.0, 500.0)


def scenario(form: str, duration: float) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = duration
    sc.name = form
    controller = sc.controller
    assert isinstance(controller, bracing.BracingSpec)
    controller.form = form  # type: ignore[assignment]
    return sc


def circle_of(sc: bracing.Scenario) -> tuple[np.ndarray[Any, Any], bracing.Circle]:
    controller = sc.controller
    assert isinstance(controller, bracing.BracingSpec)
    circle = controller.tasks[0].trajectory
    assert isinstance(circle, bracing.Circle)
    p, _, _ = circle.sample(np.linspace(0.0, circle.period, 361))
    return p, circle


def fig4_force(results: dict[str, bracing.Result], out: pathlib.Path) -> None:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for form, r in results.items():
        target = r.telemetry["f_nd_elbow_on_table"]
        top.plot(r.t, r.f_n[:, 0], color=COLORS[form], label=LABELS[form], lw=1.2)
        bottom.plot(r.t[1:], (r.f_n_held - target[:, None])[1:, 0], color=COLORS[form], lw=0.8)
    top.axhline(30.0, color="k", ls="--", lw=0.8, label="target f_2d = 30 N")
    top.set_ylabel("elbow force f_n at the samples (N)")
    top.set_ylim(29.0, 31.0)
    top.legend(loc="lower right", fontsize=8)
    top.set_title("Fig. 4: elbow force (current actuation, zero-order hold, K = 0.1)")
    bottom.set_ylabel("f_n − f_nd at step end (N)")
    bottom.set_xlabel("t (s)")
    bottom.set_title("inside the 5 ms steps, with the input held", fontsize=9)
    fig.tight_layout()
    bracing.save_figure(fig, out / "fig4_force.png")


def fig5_elbow(results: dict[str, bracing.Result], out: pathlib.Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    for form, r in results.items():
        ax.plot(r.t, r.points["elbow"][:, 1], color=COLORS[form], label=LABELS[form])
    ax.axhline(0.54, color="k", ls="--", lw=0.8, label="target r_2d = 0.54 m")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("elbow position along the table y (m)")
    ax.set_title("Fig. 5: elbow position (the paper form's elbow term vanishes: M₁M₂ = 0)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    bracing.save_figure(fig, out / "fig5_elbow.png")


def fig6_hand(
    results: dict[str, bracing.Result], circle: np.ndarray[Any, Any], out: pathlib.Path
) -> None:
    fig, axes = plt.subplots(1, len(results), figsize=(4 * len(results), 4.2), sharey=True)
    for ax, (form, r) in zip(np.atleast_1d(axes), results.items(), strict=True):
        hand = r.points["hand"]
        ax.plot(circle[:, 1], circle[:, 2], "k--", lw=0.8, label="target circle")
        ax.plot(hand[:, 1], hand[:, 2], color=COLORS[form], lw=1.0, label="hand")
        ax.plot(hand[0, 1], hand[0, 2], "o", color=COLORS[form], ms=4)
        rms = r.summary().tasks[0].rms
        ax.set_title(f"{LABELS[form]}: RMS error {rms * 1e3:.1f} mm", fontsize=9)
        ax.set_xlabel("y (m)")
        ax.set_aspect("equal")
    np.atleast_1d(axes)[0].set_ylabel("z (m)")
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Fig. 6: hand path in the y–z plane (last 10 s RMS in the titles)")
    fig.tight_layout()
    bracing.save_figure(fig, out / "fig6_hand.png")


def decoupling(duration: float, out: pathlib.Path) -> dict[str, list[float]]:
    scenarios = []
    for form in FORMS:
        for kp in GAINS:
            sc = scenario(form, duration)
            sc.actuation = "torque"
            sc.name = f"{form} kp={kp:g}"
            controller = sc.controller
            assert isinstance(controller, bracing.BracingSpec)
            controller.tasks[0].kp = kp
            scenarios.append(sc)
    start = time.perf_counter()
    results = bracing.sweep(scenarios)
    wall = time.perf_counter() - start
    print(f"decoupling sweep: {len(scenarios)} runs of {duration:g} s in {wall:.2f} s")
    by_form: dict[str, list[bracing.Result]] = {f: [] for f in FORMS}
    for sc, r in zip(scenarios, results, strict=True):
        assert isinstance(r, bracing.Result)
        by_form[sc.name.split()[0]].append(r)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    paper_runs = by_form["paper"]
    shades = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(GAINS)))
    for kp, r, c in zip(GAINS, paper_runs, shades, strict=True):
        axes[0, 0].plot(r.t, r.f_n[:, 0], color=c, label=f"k_p = {kp:g}")
        axes[0, 1].plot(r.t, r.telemetry["hand_error"] * 1e3, color=c, label=f"k_p = {kp:g}")
    axes[0, 0].set_ylim(29.0, 31.0)
    axes[0, 0].set_title("paper form: elbow force for each hand gain", fontsize=9)
    axes[0, 0].set_ylabel("f_n (N)")
    axes[0, 1].set_title("paper form: hand error for each hand gain", fontsize=9)
    axes[0, 1].set_ylabel("|r_4d − r_4| (mm)")
    axes[0, 1].set_yscale("log")
    axes[0, 1].legend(fontsize=8)
    for ax in axes[0]:
        ax.set_xlabel("t (s)")
    figures: dict[str, list[float]] = {}
    for form, runs in by_form.items():
        summaries = [r.summary() for r in runs]
        force = [max(s.forces[0].sample_max, 1e-16) for s in summaries]
        hand = [s.tasks[0].rms * 1e3 for s in summaries]
        figures[form] = hand
        axes[1, 0].plot(GAINS, force, "o-", color=COLORS[form], label=LABELS[form])
        axes[1, 1].plot(GAINS, hand, "o-", color=COLORS[form], label=LABELS[form])
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_ylabel("max |f_n − f_nd| at the samples (N)")
    axes[1, 0].set_title("the force does not depend on the hand gain", fontsize=9)
    axes[1, 1].set_ylabel("hand RMS error, last 10 s (mm)")
    axes[1, 1].set_title("the hand error does", fontsize=9)
    axes[1, 1].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("hand gain k_p (N/m; 1/s² for inverse dynamics), k_d = 50")
    fig.suptitle("Decoupling: hand-gain sweep (torque actuation)")
    fig.tight_layout()
    bracing.save_figure(fig, out / "decoupling.png")
    return figures


def joint_model() -> bracing.Model:
    """The paper arm with a named point at every joint, to draw the links."""
    spec = json.loads(bracing.Model.paper_arm().to_json())
    for link in spec["links"]:
        spec["points"].append(
            {"name": f"joint_{link['name']}", "link": link["name"], "position": [0.0, 0.0, 0.0]}
        )
    return bracing.Model.from_json(json.dumps(spec))


def arm_snapshots(
    results: dict[str, bracing.Result], circle: np.ndarray[Any, Any], out: pathlib.Path
) -> None:
    model = joint_model()
    chain = [f"joint_{n}" for n in model.link_names] + ["hand"]
    fig, axes = plt.subplots(1, len(results), figsize=(4.5 * len(results), 4.5), sharey=True)
    for ax, (form, r) in zip(np.atleast_1d(axes), results.items(), strict=True):
        ax.axhline(0.0, color="0.4", lw=3, zorder=0)
        ax.fill_between([-0.3, 1.5], -0.15, 0.0, color="0.85", zorder=0)
        ax.text(1.45, -0.1, "table z = 0", ha="right", fontsize=8, color="0.3")
        ax.plot(circle[:, 1], circle[:, 2], "k--", lw=0.8)
        end = r.t[-1]
        instants = np.linspace(0.0, end, 6)
        shades = plt.get_cmap("plasma")(np.linspace(0.0, 0.9, len(instants)))
        for t, c in zip(instants, shades, strict=True):
            k = int(np.argmin(np.abs(r.t - t)))
            pts = np.array([model.point_position(r.q[k], p) for p in chain])
            ax.plot(pts[:, 1], pts[:, 2], "-o", color=c, lw=1.5, ms=3, label=f"t = {r.t[k]:.1f} s")
        ax.plot(r.points["hand"][:, 1], r.points["hand"][:, 2], color="0.6", lw=0.5)
        ax.set_title(LABELS[form], fontsize=10)
        ax.set_xlabel("y (m)")
        ax.set_aspect("equal")
        ax.set_xlim(-0.3, 1.5)
        ax.set_ylim(-0.15, 1.0)
    first = np.atleast_1d(axes)[0]
    first.set_ylabel("z (m)")
    first.legend(fontsize=7, loc="upper left")
    fig.suptitle("The arm braced on the table (only the elbow is in contact): snapshots")
    fig.tight_layout()
    bracing.save_figure(fig, out / "arm_snapshots.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=pathlib.Path("out/figures"),
        help="output folder (default out/figures)",
    )
    parser.add_argument(
        "--duration", type=float, default=20.0, help="simulated time per run (s, default 20)"
    )
    args = parser.parse_args()
    out: pathlib.Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    results = {form: scenario(form, args.duration).run() for form in FORMS}
    for form, r in results.items():
        s = r.summary()
        force, (hand, elbow) = s.forces[0], s.tasks
        print(
            f"{form:>16}: max |f_n − 30 N| = {force.sample_max:.1e} N at the samples, "
            f"{force.held_max:.2f} N inside the steps; hand RMS {hand.rms * 1e3:.1f} mm, "
            f"elbow RMS {elbow.rms * 1e3:.1f} mm; {r.wall_time * 1e3:.0f} ms"
        )
    circle, _ = circle_of(scenario("paper", args.duration))
    fig4_force(results, out)
    fig5_elbow(results, out)
    fig6_hand(results, circle, out)
    decoupling(args.duration, out)
    arm_snapshots(results, circle, out)
    for png in sorted(out.glob("*.png")):
        print(f"wrote {png} ({png.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
