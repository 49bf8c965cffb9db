"""Records that the core returns: plain frozen dataclasses mirroring its output structs.

The core's values cross into Python through serde (``conv::to_python`` in the extension): a
struct becomes the class of the same name here, built with its fields as keyword arguments, in
the order the Rust struct declares them; a struct without a class here becomes a dict. The
classes mirror ``bracing::sim::{Summary, ForceSummary, TaskSummary}`` field for field.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from . import _bracing


class _Record:
    """``to_dict()``: the fields as (nested) dicts and lists, the structure of the core's JSON."""

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict (nested records as dicts; NaN stays NaN)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload, no-any-return]


@dataclasses.dataclass(frozen=True)
class ForceSummary(_Record):
    """Force tracking of one contact (N)."""

    contact: str
    """Contact name."""
    target: float
    """Target f_nd (N), from the controller's ``f_nd_<contact>`` telemetry."""
    sample_max: float
    """max |f_n − f_nd| at the samples, whole run."""
    sample_rms: float
    """RMS of f_n − f_nd at the samples, over the force window."""
    held_max: float
    """max |f_n − f_nd| at the end of each step with the input still held (inside the steps)."""
    held_rms: float
    """RMS of the held-input error over the force window."""
    window_max: float
    """max |f_n − f_nd| at the samples over the force window."""
    min_force: float
    """Smallest f_n at the samples."""


@dataclasses.dataclass(frozen=True)
class TaskSummary(_Record):
    """Tracking of one motion task (m)."""

    point: str
    """The task's point."""
    final_error: float
    """|S(r_d − r)| at the end."""
    rms: float
    """RMS of |S(r_d − r)| over the position window."""
    window_max: float
    """Max of |S(r_d − r)| over the position window."""
    max: float
    """Max over the whole run."""


@dataclasses.dataclass(frozen=True)
class Summary(_Record):
    """The figures of a run.

    ``str(summary)`` is the text that ``cargo run --example paper`` prints; ``to_dict()`` the
    structure of its ``paper_summary.json``.
    """

    name: str
    """Scenario name."""
    duration: float
    """Simulated time (s)."""
    samples: int
    """Samples."""
    mode: str
    """Actuation mode and sampling, as text."""
    friction: list[float]
    """Friction coefficients."""
    forces: list[ForceSummary]
    """Per contact with a force target."""
    tasks: list[TaskSummary]
    """Per motion task (in the controller's order)."""
    residual_max: float
    """max |C(q)| (m)."""
    residual_rate_max: float
    """max |Ċ| (m/s)."""
    closest_singularity: list[float] | None
    """Smallest task manipulability (σ_min of the stacked task Jacobians on the constraint's
    null space, m/rad) and when, if the controller records it: ``[value, time]``."""
    pull_events: int
    """Number of samples with a pulling contact."""
    saturation_events: int
    """Number of saturation onsets."""
    wall_time: float
    """Wall-clock time (s)."""
    real_time_factor: float
    """Simulated seconds per wall-clock second."""

    def __str__(self) -> str:
        return _bracing._summary_text(self)
