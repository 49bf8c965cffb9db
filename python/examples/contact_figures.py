"""Figures of contact that makes and breaks, from the repository's scenarios.

    python python/examples/contact_figures.py                 # writes out/figures/*.png
    python python/examples/contact_figures.py --out docs/figures

Figures (PNG, matplotlib with the Agg backend):

- ``collision_snapshots.png``: ``scenarios/paper_collisions.toml`` (the paper scenario with the
  table checked against every collision candidate of the arm) in the three controller forms:
  the links at several instants, the table, the hand circle, and the points where a candidate
  touched down. No link goes below the table.
- ``contact_modes.png``: ``scenarios/approach_brace_release.toml``: the elbow force f_n and its
  target over time, the contact's mode (open, sticking, sliding) as a band under it, the
  controller's phase, and the touch-down and lift-off events.
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]
FORMS = ("paper", "priority", "inverse_dynamics")
LABELS = {"paper": "paper (42)–(45)", "priority": "priority", "inverse_dynamics": "inverse dyn."}
MODES = ("open", "sticking", "sliding")
MODE_COLORS = ("0.85", "tab:green", "tab:orange")


def with_form(sc: bracing.Scenario, form: str) -> bracing.Scenario:
    controller = sc.controller
    assert isinstance(controller, bracing.BracingSpec)
    controller.form = form  # type: ignore[assignment]
    sc.name = form
    return sc


def collision_snapshots(out: pathlib.Path, duration: float) -> None:
    path = ROOT / "scenarios" / "paper_collisions.toml"
    fig, axes = plt.subplots(1, len(FORMS), figsize=(4.5 * len(FORMS), 4.5), sharey=True)
    for ax, form in zip(np.atleast_1d(axes), FORMS, strict=True):
        sc = with_form(bracing.Scenario.from_file(path), form)
        sc.simulation.duration = duration
        r = sc.run()
        model = sc.load_model()
        origins = model.link_origins(r.q)  # (T, links, 3)
        hand = r.points["hand"]
        chain = np.concatenate([origins, hand[:, None, :]], axis=1)
        lowest = float(np.min(chain[:, :, 2]))
        ax.axhline(0.0, color="0.4", lw=3, zorder=0)
        ax.fill_between([-0.3, 1.5], -0.15, 0.0, color="0.85", zorder=0)
        instants = np.linspace(0.0, r.t[-1], 6)
        shades = plt.get_cmap("plasma")(np.linspace(0.0, 0.9, len(instants)))
        for t, c in zip(instants, shades, strict=True):
            k = int(np.argmin(np.abs(r.t - t)))
            ax.plot(
                chain[k, :, 1],
                chain[k, :, 2],
                "-o",
                color=c,
                lw=1.5,
                ms=3,
                label=f"t = {r.t[k]:.1f} s",
            )
        ax.plot(hand[:, 1], hand[:, 2], color="0.6", lw=0.5)
        touch = [e for e in r.events if e["kind"] == "touch_down"]
        for e in touch:
            # The touching point: the joint or tip nearest the table at that sample, other
            # than the base (on the table by construction) and the braced elbow (joint 3).
            k = min(int(e["step"]) + 1, len(r.t) - 1)
            free = [i for i in range(1, chain.shape[1]) if i != 2]
            i = min(free, key=lambda i: abs(chain[k, i, 2]))
            ax.plot(chain[k, i, 1], chain[k, i, 2], "kx", ms=6)
        ax.set_title(
            f"{LABELS[form]}: {len(touch)} touch-downs, lowest z {lowest:+.1e} m",
            fontsize=9,
        )
        ax.set_xlabel("y (m)")
        ax.set_aspect("equal")
        ax.set_xlim(-0.3, 1.5)
        ax.set_ylim(-0.15, 1.0)
        print(
            f"paper_collisions {form:>16}: {len(touch)} touch-downs, lowest point z = "
            f"{lowest:+.3e} m"
        )
    first = np.atleast_1d(axes)[0]
    first.set_ylabel("z (m)")
    first.legend(fontsize=7, loc="upper left")
    fig.suptitle("The paper arm with every link checked against the table (x: touch-downs)")
    fig.tight_layout()
    bracing.save_figure(fig, out / "collision_snapshots.png")


def contact_modes(out: pathlib.Path) -> None:
    r = bracing.Scenario.from_file(ROOT / "scenarios" / "approach_brace_release.toml").run()
    f_n = r.f_n[:, 0]
    target = r.telemetry[f"f_nd_{r.info['contacts'][0]}"]
    modes = r.contact_modes[:, 0].astype(int)
    phase = r.telemetry["phase"]
    fig, (ax, band, ph) = plt.subplots(
        3, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [4, 0.6, 1.2]}
    )
    ax.plot(r.t, f_n, color="tab:blue", lw=1.2, label="f_n at the samples")
    ax.plot(r.t, target, "k--", lw=0.8, label="target f_nd (force task on)")
    top = float(np.nanmax(f_n)) if len(f_n) else 1.0
    labelled: set[str] = set()
    for e in r.events:
        kind = e["kind"]
        if kind not in ("touch_down", "lift_off"):
            continue
        color = "tab:red" if kind == "touch_down" else "tab:purple"
        ax.axvline(e["time"], color=color, lw=0.8, ls=":")
        if kind not in labelled:  # the first of each kind (a chattering release repeats them)
            labelled.add(kind)
            ax.text(
                e["time"],
                0.9 * top,
                kind.replace("_", "-"),
                rotation=90,
                fontsize=7,
                va="top",
                color=color,
            )
    ax.set_ylabel("f_n (N)")
    ax.legend(fontsize=8, loc="center right")
    for m, (name, color) in enumerate(zip(MODES, MODE_COLORS, strict=True)):
        band.fill_between(r.t, 0, 1, where=modes == m, color=color, step="post", label=name)
    band.set_yticks([])
    band.set_ylabel("mode", fontsize=8)
    band.legend(fontsize=7, ncol=3, loc="upper left", bbox_to_anchor=(0.0, 2.2))
    ph.step(r.t, phase, where="post", color="0.3")
    ph.set_ylabel("phase", fontsize=8)
    ph.set_xlabel("t (s)")
    fig.suptitle(
        "Approach, touch-down, force ramp, task, ramp down, release: the elbow on the table"
    )
    fig.tight_layout()
    bracing.save_figure(fig, out / "contact_modes.png")
    impacts = [e for e in r.events if e["kind"] == "impact"]
    lifts = [e["time"] for e in r.events if e["kind"] == "lift_off"]
    print(
        f"approach_brace_release: {len(impacts)} impact(s), the first "
        f"{impacts[0]['impulse'] if impacts else 0.0:.4f} N·s at "
        f"{impacts[0]['time'] if impacts else float('nan'):.4f} s; {len(lifts)} lift-off(s) from "
        f"{min(lifts, default=float('nan')):.3f} to {max(lifts, default=float('nan')):.3f} s; "
        f"final gap {r.residual[-1, 0]:+.4f} m"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=pathlib.Path("out/figures"),
        help="output folder (default out/figures)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=20.0,
        help="simulated time of the collision runs (s, default 20)",
    )
    args = parser.parse_args()
    out: pathlib.Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    collision_snapshots(out, args.duration)
    contact_modes(out)
    for name in ("collision_snapshots", "contact_modes"):
        png = out / f"{name}.png"
        print(f"wrote {png} ({png.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
