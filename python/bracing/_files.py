"""Atomic file output for the Python side, as the core writes its files.

A file is written to a temporary file in the same folder (same suffix, so writers that pick
their format from the name still do), flushed to disk, then renamed over the target: a failed
or interrupted write keeps the previous file whole, and never leaves a truncated one.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[pathlib.Path]:
    """Yields a temporary path next to ``path``; on success it is fsynced and renamed to
    ``path``, on an exception it is removed and ``path`` is left as it was. Creates the
    parent folder."""
    target = pathlib.Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = target.with_name(f".{target.name}.{os.getpid()}.tmp{target.suffix}")
    try:
        yield temp
        with open(temp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(temp, target)
    finally:
        temp.unlink(missing_ok=True)


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> None:
    """Saves a matplotlib figure atomically to ``path`` (format from its suffix: .png, .svg,
    .pdf, ...) and closes it.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt, tempfile, pathlib
    >>> fig, ax = plt.subplots()
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "f.png"
    >>> save_figure(fig, out)
    >>> out.read_bytes()[:4] == b"\\x89PNG"
    True
    """
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as temp:
            fig.savefig(temp, dpi=dpi)
    finally:
        plt.close(fig)
