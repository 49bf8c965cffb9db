"""The hand-written bases of the generated record classes (``bracing._records``).

The core's output values cross into Python through serde (``conv::to_python`` in the
extension): a struct becomes the class of the same name in ``bracing._records``, built with its
fields as keyword arguments, in the order the Rust struct declares them; a struct without a
class there becomes a dict.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from . import _bracing


class Record:
    """``to_dict()``: the fields as (nested) dicts and lists, the structure of the core's JSON."""

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict (nested records as dicts; NaN stays NaN)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload, no-any-return]


class SummaryText(Record):
    """``str(summary)`` is the text that ``cargo run --example paper`` prints (the core's
    ``Display``); ``to_dict()`` the structure of its ``paper_summary.json``."""

    def __str__(self) -> str:
        return _bracing._summary_text(self)  # type: ignore[arg-type]
