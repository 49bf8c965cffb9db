"""What bracing buys on the paper's arm: braced against free under noise, paired by seed;
effort and precision over brace position × f_nd; force error against model-mass error.

    python python/examples/bracing_study.py --out docs/figures   # the README figures
    python python/examples/bracing_study.py --quick --out DIR     # a small version (CI)

The braced arm is the paper's scenario under the inverse-dynamics form (hand on a reachable
circle of radius 0.1 m); the free arm is its ``Scenario.unbraced()`` baseline (the same hand
task, computed torque, the elbow's task as posture in the null space). Both see the same seeded
joint-torque noise and measurement noise. Prints the figures the README quotes.
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import bracing

TORQUE_SIGMA = [0.5, 0.5, 0.3, 0.2]  # N·m
Q_SIGMA = [2e-4] * 4  # rad
QD_SIGMA = [2e-3] * 4  # rad/s


def base(duration: float) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.simulation.duration = duration
    assert isinstance(sc.controller, bracing.BracingSpec)
    sc.controller.form = "inverse_dynamics"
    sc.controller.feedforward = "none"
    circle = sc.controller.tasks[0].trajectory
    assert isinstance(circle, bracing.Circle)
    circle.radius = 0.1
    sc.disturbances.torque_sigma = TORQUE_SIGMA
    sc.disturbances.q_sigma = Q_SIGMA
    sc.disturbances.qd_sigma = QD_SIGMA
    return sc


def ci95(x: np.ndarray) -> tuple[float, float]:
    """Mean and the half-width of its 95% confidence interval (normal approximation)."""
    return float(np.mean(x)), float(1.96 * np.std(x, ddof=1) / np.sqrt(len(x)))


def paired(sc: bracing.Scenario, seeds: int, out: pathlib.Path) -> None:
    braced, _ = bracing.grid(sc, {"disturbances.seed": list(range(seeds))})
    free = [s.unbraced() for s in braced]
    b = bracing.sweep(braced, record="summary")
    f = bracing.sweep(free, record="summary")
    assert b["error"].isna().all() and f["error"].isna().all(), (b["error"], f["error"])
    metrics = [
        ("effort.torque_squared_integral", "∫τᵀτ dt (N²m²s)", 1.0),
        ("effort.electrical_energy", "electrical energy (J)", 1.0),
        ("effort.hand_error_rms", "hand error RMS (mm)", 1e3),
    ]
    fig, axes = plt.subplots(1, len(metrics), figsize=(11, 3.6))
    for ax, (col, label, scale) in zip(axes, metrics, strict=True):
        xb, xf = b[col].to_numpy() * scale, f[col].to_numpy() * scale
        (mb, hb), (mf, hf) = ci95(xb), ci95(xf)
        md, hd = ci95(xb - xf)
        ax.bar(["braced", "free"], [mb, mf], yerr=[hb, hf], capsize=6, color=["C0", "C1"])
        ax.set_title(f"{label}\nbraced − free = {md:.3g} ± {hd:.2g}", fontsize=9)
        print(
            f"{label}: braced {mb:.4g} ± {hb:.2g}, free {mf:.4g} ± {hf:.2g}, "
            f"paired difference {md:.4g} ± {hd:.2g} ({md / mf:+.1%}) over {seeds} seeds"
        )
    fig.suptitle("Braced against free, paired by noise seed (95% CI)")
    fig.tight_layout()
    bracing.save_figure(fig, out / "study_paired.png", dpi=110)


def heat_maps(sc: bracing.Scenario, n: int, out: pathlib.Path) -> None:
    ys = list(np.linspace(0.48, 0.60, n))
    forces = list(np.linspace(10.0, 50.0, n))
    scs, params = bracing.grid(
        sc, {"controller.tasks[1].trajectory.position[1]": ys, "controller.force_target[0]": forces}
    )
    df = params.join(bracing.sweep(scs, record="summary"))
    failed = int(df["error"].notna().sum())
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (col, label, scale) in zip(
        axes,
        [
            ("effort.torque_squared_integral", "∫τᵀτ dt (N²m²s)", 1.0),
            ("effort.hand_error_rms", "hand error RMS (mm)", 1e3),
        ],
        strict=True,
    ):
        grid = df[col].to_numpy().reshape(n, n) * scale
        im = ax.imshow(
            grid.T,
            origin="lower",
            aspect="auto",
            extent=(ys[0], ys[-1], forces[0], forces[-1]),
        )
        fig.colorbar(im, ax=ax)
        ax.set_xlabel("brace position: elbow y on the table (m)")
        ax.set_ylabel("f_nd (N)")
        ax.set_title(label)
        best = np.unravel_index(np.nanargmin(grid), grid.shape)
        print(
            f"{label}: lowest {np.nanmin(grid):.4g} at y = {ys[best[0]]:.3f} m, "
            f"f_nd = {forces[best[1]]:.1f} N; highest {np.nanmax(grid):.4g}"
        )
    print(f"heat maps: {len(df)} runs, {failed} failed")
    fig.tight_layout()
    bracing.save_figure(fig, out / "study_heatmaps.png", dpi=110)


def mass_error(sc: bracing.Scenario, n: int, out: pathlib.Path) -> None:
    errors = list(np.linspace(0.0, 0.2, n))
    quiet = sc.copy()
    quiet.disturbances = bracing.Disturbances()  # the model error alone
    scs, _ = bracing.grid(quiet, {"controller_model.mass_scale": [1.0 + e for e in errors]})
    df = bracing.sweep(scs, record="summary")
    fig, ax = plt.subplots(figsize=(6, 4))
    pct = np.array(errors) * 100
    ax.semilogy(pct, df["forces[0].sample_rms"], "o-", label="at the samples (RMS)")
    ax.semilogy(pct, df["forces[0].held_rms"], "s-", label="inside the steps (RMS)")
    ax.semilogy(pct, df["forces[0].sample_max"], "^--", label="at the samples (max)")
    ax.set_xlabel("controller's mass error (%)")
    ax.set_ylabel("|f_n − f_nd| (N)")
    ax.set_title("Force error against model-mass error (f_nd = 30 N)")
    ax.legend()
    fig.tight_layout()
    bracing.save_figure(fig, out / "study_mass_error.png", dpi=110)
    for e, rms, mx in zip(pct, df["forces[0].sample_rms"], df["forces[0].sample_max"], strict=True):
        print(f"mass error {e:4.1f}%: force error at the samples RMS {rms:.3g} N, max {mx:.3g} N")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("docs/figures"))
    ap.add_argument("--quick", action="store_true", help="a few short runs (CI)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    duration, seeds, n, masses = (3.0, 4, 3, 3) if args.quick else (20.0, 30, 9, 11)
    sc = base(duration)
    paired(sc, seeds, args.out)
    heat_maps(sc, n, args.out)
    mass_error(sc, masses, args.out)


if __name__ == "__main__":
    main()
