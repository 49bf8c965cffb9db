"""The Python examples run: python/examples/paper_figures.py writes its PNG figures.

(test.sh does not run the example itself; this test does, into a temporary folder.)
"""

from __future__ import annotations

import pathlib
import subprocess
import sys

from conftest import ROOT


def run_script(name: str, *args: object) -> subprocess.CompletedProcess[str]:
    """Runs `python/examples/<name>` with `args` in a fresh interpreter (fails on a non-zero
    exit) and returns what it printed."""
    return subprocess.run(
        [sys.executable, str(ROOT / "python" / "examples" / name), *map(str, args)],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )


FIGURES = ["fig4_force", "fig5_elbow", "fig6_hand", "decoupling", "arm_snapshots"]


def test_paper_figures(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "figures"
    run = run_script("paper_figures.py", "--out", out)
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.is_file(), run.stdout + run.stderr
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
    assert sorted(p.stem for p in out.iterdir()) == sorted(FIGURES)
    assert "decoupling sweep: 12 runs" in run.stdout
    assert run.stdout.count("at the samples") == 3


STUDY = ["study_paired", "study_heatmaps", "study_mass_error"]


def test_bracing_study_quick(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "study"
    run = run_script("bracing_study.py", "--quick", "--out", out)
    for name in STUDY:
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "paired difference" in run.stdout and "heat maps: 9 runs, 0 failed" in run.stdout
    # The exact model keeps the force exact at the samples; a wrong mass does not.
    assert "mass error  0.0%" in run.stdout and "mass error 20.0%" in run.stdout


def test_sweep_scale_quick() -> None:
    run = run_script("sweep_scale.py", "--runs", "36")
    assert "(0 failed)" in run.stdout and "identical: True" in run.stdout, run.stdout


def test_contact_figures(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "contact"
    run = run_script("contact_figures.py", "--out", out)
    for name in ("collision_snapshots", "contact_modes"):
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, run.stdout + run.stderr
    assert run.stdout.count("paper_collisions") == 3 and "approach_brace_release" in run.stdout


def test_panda_figures(tmp_path: pathlib.Path) -> None:
    """python/examples/panda_figures.py writes its two figures (a short run: 3 s per form)."""
    out = tmp_path / "panda"
    run = run_script("panda_figures.py", "--out", out, "--duration", "3")
    for name in ("panda_brace", "panda_force"):
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
    assert run.stdout.count("at the samples") == 3, run.stdout
