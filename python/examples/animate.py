"""Runs a scenario and writes a 3-D animation of it (self-contained HTML, or GIF/MP4).

    python python/examples/animate.py [SCENARIO.toml] [--out run.html] [--duration S]

Links are drawn from the scenario model's kinematics, contacts with their normal-force arrows,
the surfaces, and the task points' paths (:meth:`bracing.Result.animate`).
"""

from __future__ import annotations

import argparse
import pathlib

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=ROOT / "scenarios" / "paper.toml")
    parser.add_argument("--out", default="animation.html", help=".html, .gif or .mp4")
    parser.add_argument("--duration", type=float, default=None, help="simulated time (s)")
    parser.add_argument("--frames", type=int, default=120, help="at most this many frames")
    args = parser.parse_args()
    scenario = bracing.Scenario.from_file(args.scenario)
    if args.duration is not None:
        scenario.simulation.duration = args.duration
    result = scenario.run()
    result.animate(args.out, scenario=scenario, max_frames=args.frames)
    print(f"{args.out}: {result.samples} samples, {args.frames} frames at most")


if __name__ == "__main__":
    main()
