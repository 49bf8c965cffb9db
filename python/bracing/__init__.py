"""bracing: simulation and position/force control of robot arms that brace a link.

The core is written in Rust; this package exposes it to numpy. SI units and the world frame
throughout; ``s = model.dof`` joints, ``p`` contacts, vectors of shape ``(s,)``.

>>> import bracing
>>> model = bracing.Model.paper_arm()
>>> model.point_position(bracing.PAPER_INITIAL_Q, "elbow").round(4)
array([0.    , 0.5878, 0.    ])
>>> system = bracing.BracedSystem(model, [bracing.PlaneContact("elbow", friction=0.1)], "current")
>>> a, bT = system.reaction_coefficients(bracing.PAPER_INITIAL_Q, [0.0] * 4)
>>> a.shape, bT.shape
((1,), (1, 4))
>>> result = bracing.Scenario.paper().run()
>>> round(float(result.f_n[-1, 0]), 6)  # the elbow force follows its target, 30 N
30.0

- :class:`Model`: the robot and its rigid-body dynamics.
- :class:`BracedSystem`: a model with contacts (:class:`PlaneContact`, :class:`SphereContact`)
  and an actuation mode; forward dynamics, reaction coefficients f_n = a − bᵀτ, the augmented
  matrix.
- Controllers (:class:`BracingController` with :class:`Task` and the trajectories
  :class:`Circle`, :class:`Line`, :class:`Constant`, :class:`Sampled`;
  :class:`GravityCompensation`, :class:`ConstantInput`, or any Python object with
  ``control(t, state)``), :class:`Scenario` (a whole run), :func:`sweep` (many runs in
  parallel), :class:`Result` and :class:`Summary`.

Array arguments accept any array-like of real numbers (float64 arrays are read in place; other
integer or floating dtypes, lists and tuples are converted to float64). Results are new float64
arrays (a :class:`Result`'s series are read-only arrays it keeps). Errors derive from
:class:`BracingError`; bad arguments raise :class:`InputError`, which is also a ``ValueError``.
"""

from ._bracing import (
    PAPER_ARM_TOML,
    PAPER_INITIAL_Q,
    PAPER_SCENARIO_TOML,
    BracedSystem,
    BracingError,
    ContactError,
    ControlState,
    ForwardDynamics,
    InputError,
    Model,
    ModelError,
    Result,
    ScenarioError,
    SimulationError,
    SystemTerms,
    __version__,
)
from ._records import ForceSummary, Summary, TaskSummary
from ._scenario import Controller, Scenario, sweep
from ._specs import (
    BracingController,
    Circle,
    Constant,
    ConstantInput,
    DampedLeastSquares,
    GravityCompensation,
    Line,
    PlaneContact,
    Sampled,
    SphereContact,
    Task,
    VoltageLaw,
)

__all__ = [
    "PAPER_ARM_TOML",
    "PAPER_INITIAL_Q",
    "PAPER_SCENARIO_TOML",
    "BracedSystem",
    "BracingController",
    "BracingError",
    "Circle",
    "Constant",
    "ConstantInput",
    "ContactError",
    "ControlState",
    "Controller",
    "DampedLeastSquares",
    "ForceSummary",
    "ForwardDynamics",
    "GravityCompensation",
    "InputError",
    "Line",
    "Model",
    "ModelError",
    "PlaneContact",
    "Result",
    "Sampled",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "SphereContact",
    "Summary",
    "SystemTerms",
    "Task",
    "TaskSummary",
    "VoltageLaw",
    "__version__",
    "sweep",
]
