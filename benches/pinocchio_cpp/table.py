"""Prints bracing's criterion medians and Pinocchio's (bench.cpp) side by side.

    python table.py PINOCCHIO_OUTPUT CRITERION_DIR [CRITERION_NATIVE_DIR]

PINOCCHIO_OUTPUT holds bench.cpp's "result ALGORITHM LABEL MEDIAN P10 P90" lines; a criterion
dir is where `cargo bench --bench dynamics` left ALGORITHM/ARM/new/estimates.json (run.sh sets
CRITERION_HOME to target/pinocchio_cpp/criterion, or .../criterion-native for the build with
-C target-cpu=native; a plain `cargo bench` writes target/criterion).
"""

from __future__ import annotations

import datetime
import json
import pathlib
import sys

ALGORITHMS = ["rnea", "crba", "bias_forces", "gravity_torques", "point_jacobian_drift"]
BLOCKS = ["forward_kinematics", "forward_velocity"]
ARMS = ["paper_arm", "spatial7", "panda"]
NOTES = {
    "crba": "Pinocchio: upper triangle only",
    "point_jacobian_drift": "bracing: 2 position passes; Pinocchio: 1",
    "forward_kinematics": "bracing also: world inertias, S_i",
    "forward_velocity": "bracing also: world inertias, S_i, c_i",
}
Results = dict[tuple[str, str], float]
# The constrained evaluation of the paper arm with its elbow on the table: bench.cpp's
# "constrained_eval" against these criterion ids of `cargo bench --bench system`.
CONSTRAINED = {
    "evaluate_paper_arm_p1_voltage_structured": "prepare + solve (structured)",
    "evaluate_paper_arm_p1_voltage_general_lu": "prepare + solve (faer LU of M*)",
    "prepare_paper_arm_p1_voltage": "prepare alone",
}


def criterion(directory: pathlib.Path) -> tuple[Results, Results, float | None]:
    """Criterion's medians and 10th percentiles (ns per call over its samples) by (algorithm,
    arm), and the time of the newest result."""
    median: Results = {}
    p10: Results = {}
    newest = None
    for algorithm in ALGORITHMS + BLOCKS:
        for arm in ARMS:
            new = directory / algorithm / arm / "new"
            if (new / "estimates.json").exists():
                estimates = json.loads((new / "estimates.json").read_text())
                median[(algorithm, arm)] = estimates["median"]["point_estimate"]
                sample = json.loads((new / "sample.json").read_text())
                per_call = sorted(
                    t / n for t, n in zip(sample["times"], sample["iters"], strict=True)
                )
                p10[(algorithm, arm)] = per_call[int(0.1 * (len(per_call) - 1))]
                mtime = (new / "estimates.json").stat().st_mtime
                newest = mtime if newest is None else max(newest, mtime)
    return median, p10, newest


def constrained(directory: pathlib.Path, pin: Results, pin_p10: Results) -> None:
    """bracing's prepare + solve next to Pinocchio's hand-written constrained evaluation."""
    p, p10 = (
        pin.get(("constrained_eval", "paper_arm")),
        pin_p10.get(("constrained_eval", "paper_arm")),
    )
    rx = pin.get(("constrained_eval", "paper_arm:aligned"))
    if p is None:
        return
    print()
    print("one constrained evaluation, paper arm, elbow on the table (ns per call)")
    print(
        f"Pinocchio crba + nle + J + drift + LU (no motors, no friction): median {p:.0f}, "
        f"p10 {p10:.0f}" + (f", RX build {rx:.0f}" if rx is not None else "")
    )
    for bench_id, what in CONSTRAINED.items():
        new = directory / bench_id / "new" / "estimates.json"
        if new.exists():
            median = json.loads(new.read_text())["median"]["point_estimate"]
            print(
                f"bracing {what} (voltage mode, K = 0.1): median {median:.0f}, "
                f"{median / p:.2f}× Pinocchio" + (f", {median / rx:.2f}× RX" if rx else "")
            )


def table(title: str, rust: Results, native: Results, pin: Results) -> None:
    print()
    print(title)
    head = (
        f"{'algorithm':<21} {'arm':<10} {'bracing':>8} {'native':>7} {'Pinocchio':>10}"
        f" {'ratio':>6}  {'Pin.RX':>6}  note"
    )
    print(head)
    print("-" * len(head))
    for algorithm in ALGORITHMS + BLOCKS:
        if algorithm == BLOCKS[0]:
            print("building blocks:")
        for arm in ARMS:
            r = rust.get((algorithm, arm))
            p = pin.get((algorithm, arm))
            rx = pin.get((algorithm, f"{arm}:aligned")) if arm in ("paper_arm", "panda") else None
            ratio = r / p if r is not None and p else None
            print(
                f"{algorithm:<21} {arm:<10} {cell(r, 8)} {cell(native.get((algorithm, arm)), 7)}"
                f" {cell(p, 10)} {cell(ratio, 6, 2)}  {cell(rx, 6)}  {NOTES.get(algorithm, '')}"
            )


def cell(x: float | None, width: int, digits: int = 0) -> str:
    return f"{x:>{width}.{digits}f}" if x is not None else f"{'-':>{width}}"


def main() -> None:
    pin: Results = {}
    pin_p10: Results = {}
    for line in pathlib.Path(sys.argv[1]).read_text().splitlines():
        parts = line.split()
        if parts and parts[0] == "result":
            pin[(parts[1], parts[2])] = float(parts[3])
            pin_p10[(parts[1], parts[2])] = float(parts[4])
    rust, rust_p10, rust_time = criterion(pathlib.Path(sys.argv[2]))
    native, native_p10, native_time = (
        criterion(pathlib.Path(sys.argv[3])) if len(sys.argv) > 3 else ({}, {}, None)
    )

    table(
        "median ns per call (bracing: criterion's median; Pinocchio: median over batches)",
        rust,
        native,
        pin,
    )
    extras = sorted((k, v) for k, v in pin.items() if k[0] not in ALGORITHMS + BLOCKS)
    if extras:
        print("Pinocchio variants: " + ", ".join(f"{a} {arm} {v:.0f}" for (a, arm), v in extras))
    table(
        "10th percentile, ns per call (less affected by other load on the machine)",
        rust_p10,
        native_p10,
        pin_p10,
    )
    print("bracing: default cargo build; native: built with -C target-cpu=native;")
    print("ratio = bracing / Pinocchio (> 1: bracing slower); Pin.RX: the paper arm built with")
    print("JointModelRX (what Pinocchio's URDF parser makes) instead of RevoluteUnaligned.")
    for name, when in (("bracing", rust_time), ("native", native_time)):
        if when is not None:
            stamp = datetime.datetime.fromtimestamp(when).strftime("%Y-%m-%d %H:%M:%S")
            print(f"({name} results written {stamp})")
    constrained(pathlib.Path(sys.argv[2]), pin, pin_p10)
    if rust_time is None:
        print(f"(no bracing results in {sys.argv[2]}: run run.sh with --rust)")


if __name__ == "__main__":
    main()
