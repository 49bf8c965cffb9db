"""bracing: simulation and position/force control of robot arms that brace a link.

The rigid-body core is written in Rust; this package exposes it to numpy. SI units and the
world frame throughout; ``s = model.dof`` joints, vectors of shape ``(s,)``.

>>> import bracing
>>> model = bracing.Model.paper_arm()
>>> model.point_position(bracing.PAPER_INITIAL_Q, "elbow").round(4)
array([0.    , 0.5878, 0.    ])

Array arguments accept any array-like of real numbers (float64 arrays are read in place; other
integer or floating dtypes, lists and tuples are converted to float64). Results are new float64
arrays. Errors derive from :class:`BracingError`; bad arguments raise :class:`InputError`, which
is also a ``ValueError``.
"""

from ._bracing import (
    PAPER_ARM_TOML,
    PAPER_INITIAL_Q,
    BracingError,
    ContactError,
    InputError,
    Model,
    ModelError,
    SimulationError,
    __version__,
)

__all__ = [
    "PAPER_ARM_TOML",
    "PAPER_INITIAL_Q",
    "BracingError",
    "ContactError",
    "InputError",
    "Model",
    "ModelError",
    "SimulationError",
    "__version__",
]
