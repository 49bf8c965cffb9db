"""Type stubs of the extension module ``bracing._bracing`` (the Rust core, through PyO3).

Conventions: SI units, world frame. ``s = model.dof`` joints; ``q`` (rad or m), ``qd`` (rad/s or
m/s), ``qdd`` (rad/s² or m/s²) and torques (N·m or N) have shape ``(s,)``.

Array arguments (``ArrayLike``): anything ``numpy.asarray`` turns into a 1-D array of real numbers
of the expected length. float64 arrays are read in place (any strides); other integer and floating
dtypes (int32, int64, uint8, float32, float16, ...), lists and tuples are converted to float64.
Wrong ndim, wrong length, non-numeric dtypes (bool, complex, object, str) and NaN/inf entries
raise :class:`InputError` (a ``ValueError``) naming the argument and the expected shape.

Results are new, C-contiguous, writeable float64 arrays owned by the caller, except the series
of a :class:`Result`, which are read-only arrays the result keeps (``np.array(r.q)`` copies).

``p`` is the number of contacts; ``T`` the number of samples of a run.
"""

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Final, Literal, TypeAlias, final

import numpy as np
import numpy.typing as npt

from ._records import Summary
from ._spec_base import Controller as _Controller
from ._specs import ContactSpec as _Contact
from ._specs import ControllerSpec as _ControllerSpec
from ._specs import ObstacleSpec as _Obstacle
from ._specs import SystemSettings as _SystemSettings
from ._specs import _Actuation

_Array: TypeAlias = npt.NDArray[np.float64]
_Progress: TypeAlias = Callable[[int, int], object] | None

__all__ = [
    "PAPER_ARM_TOML",
    "PAPER_INITIAL_Q",
    "PAPER_SCENARIO_TOML",
    "BracedSystem",
    "BracingError",
    "ContactError",
    "ControlState",
    "ForwardDynamics",
    "InputError",
    "Model",
    "ModelError",
    "OutOfMemoryError",
    "Result",
    "ScenarioError",
    "SimulationError",
    "StandaloneController",
    "SystemTerms",
    "__version__",
    "robot_data_dir",
]

__version__: Final[str]

PAPER_INITIAL_Q: Final[npt.NDArray[np.float64]]
"""The paper's initial joint angles (rad), (−0.2π, −0.6π, 0.8π, −0.4π); shape (4,), read-only."""

PAPER_ARM_TOML: Final[str]
"""The paper's arm as a model file (``models/paper_arm.toml``)."""

PAPER_SCENARIO_TOML: Final[str]
"""The paper scenario as a scenario file (``scenarios/paper.toml``)."""

_SWEEP_MAX_WORKERS: Final[int]
"""The most worker threads a sweep starts (``bracing::sim::MAX_SWEEP_THREADS``)."""

class BracingError(Exception):
    """Base class of every error raised by bracing.

    Attributes (None unless set): ``result``, the partial :class:`Result` of a run that stopped
    (set by ``Scenario.run``: the samples up to the failed step); ``index``, the position of the
    failing scenario in a :func:`bracing.sweep`, and ``results``, the sweep's whole list (a
    Result or an exception per scenario) when the sweep raises.
    """

    result: Result | None
    index: int | None
    results: list[Result | BracingError] | None

class ModelError(BracingError):
    """A model description that cannot be read or used.

    Invalid values (the message names the field, e.g. ``links[1].inertial.mass``, and for TOML
    the line and column), a syntax error (line and column), an unsupported file extension, a
    file that cannot be read or written (the ``OSError``, e.g. ``FileNotFoundError``, is the
    ``__cause__``), an unknown point or link name (the message lists the known names), or a
    mass matrix M + J_m that is not positive definite at a configuration (a joint moves no
    inertia). A URDF that is malformed or uses what bracing does not support (floating, planar
    or mimic joints, closed loops, ...) names the element and its line.
    """

class ScenarioError(BracingError):
    """A scenario document or file that cannot be read or written.

    A syntax error, an unknown field or a value of the wrong type (the message gives the path of
    the field, e.g. ``controller.tasks[0].kp``, and the line and column), an unsupported file
    extension, or a file that cannot be accessed (the ``OSError`` is the ``__cause__``). Values
    of the right type but out of range are found when the scenario runs (InputError).
    """

class InputError(BracingError, ValueError):
    """A bad argument: wrong shape, ndim or dtype, a NaN or infinite entry, or a parameter
    outside its valid range. The message names the argument and the expected shape.
    Also a ``ValueError``.

    ``argument``: the argument or parameter the core named (e.g. ``"q"``, ``"dt"``,
    ``"controller.tasks[0].kp"``), else None.
    """

    argument: str | None

class OutOfMemoryError(BracingError, MemoryError):
    """A run whose recording does not fit in memory: larger than the core's limit (16 GB of
    time series, ``MAX_RECORDING_BYTES``) or refused by the allocator, found before the run
    starts (e.g. ``duration = 1e6`` at 5 ms: 2e8 samples, 88 GB) or while its recording grows
    (the partial result is then ``result``). The message names the size. Also a
    ``MemoryError``.

    ``bytes``: the memory it needed.
    """

    bytes: int | None

class ContactError(BracingError):
    """The rigid-contact problem has no consistent solution, or a contact would have to pull.

    Inconsistent: the contact matrix m_c = J_c M̃⁻¹ (J_c − K J_t)ᵀ has a non-positive diagonal
    entry (Painlevé's paradox: large friction) or is singular (the constraints of some
    contacts are dependent: the message names them all), the point cannot move along the
    surface normal, or the surface normal is undefined. Pulling: f_n < 0 at a sample under
    ``on_pull="stop"``. Not closed: a contact that does not start on its surface (|C(q₀)|
    above ``simulation.initial_gap_tolerance``, 1e-6 m by default) or starts moving off it
    (|Ċ| above ``simulation.initial_rate_tolerance``, 1e-6 m/s); the message gives C and Ċ.

    Attributes (None where unknown): ``contact`` (name; the first of dependent contacts),
    ``step`` and ``time`` (s) where a run stopped, ``force`` (N, a pulling contact's f_n).
    """

    contact: str | None
    step: int | None
    time: float | None
    force: float | None

class SimulationError(BracingError):
    """A simulation that cannot go on: the state, or a quantity derived from it such as the
    controller's output, became NaN or infinite.

    Attributes: ``step``, ``time`` (s) and ``quantity`` (e.g. ``"qd[2]"``,
    ``"controller output u[1] (RK4 stage 0)"``).
    """

    step: int | None
    time: float | None
    quantity: str | None

@final
class Model:
    """A validated, read-only robot description with its own work buffers.

    A kinematic tree of links with one-degree-of-freedom joints (revolute or prismatic), named
    points fixed on links, and gravity. The rigid-body dynamics are its methods. Immutable and
    safe to share between threads; equal when the descriptions are equal (so not hashable);
    pickles losslessly through its JSON form.
    """

    # ---- construction and files ---------------------------------------------------------
    @classmethod
    def paper_arm(cls) -> Model:
        """The paper's four-link planar arm (section 4), built in.

        Four thin uniform rods (1 kg, 0.5 m) in the world y–z plane, every joint about +x, each
        driven by a DC motor through a gear; points ``"elbow"`` (tip of link 2) and ``"hand"``
        (tip of link 4); joint damping 2.9 N·m·s/rad; gravity 9.81 m/s² along −z.
        """

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Model:
        """Reads a model file; the format follows the extension (``.toml`` or ``.json``).

        Raises :class:`ModelError` for a missing or unreadable file, another extension, a
        syntax error or an invalid value (with line and column).
        """

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        overlay: str | os.PathLike[str] | None = None,
        *,
        meshes: Literal["spheres", "skip"] | None = None,
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
    ) -> Model:
        """Reads a robot from a URDF file (revolute, continuous, prismatic and fixed joints;
        fixed joints merged), completed by an optional TOML overlay (motors by joint name,
        extra points, ``lock``, ``mimic``, ``meshes``, ``package_dirs``). Raises
        :class:`ModelError` naming the element and line for what is malformed or unsupported
        (floating, planar or mimic joints, loops, duplicate names, bad inertias, NaN, a
        truncated file).

        ``<mesh>`` collision geometry (STL, OBJ, COLLADA) becomes the bounding sphere of its
        vertices (Ritter's: every vertex inside, not the minimal sphere), in
        :attr:`collisions`. ``meshes="skip"`` reads no mesh file; otherwise a mesh that cannot
        be found or read is a :class:`ModelError` naming the link, the file and the line.
        ``package://NAME/...`` is looked for in ``DIR/NAME/...`` for each of ``package_dirs``,
        then ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH`` (``share/NAME``) and the folders
        above the URDF named ``NAME``. ``meshes`` and ``package_dirs`` replace the overlay's;
        a ``meshes`` other than ``"spheres"`` or ``"skip"`` is an :class:`InputError`."""
    @property
    def warnings(self) -> list[str]:
        """What the loader accepted but reports, one sentence each: a URDF link moved by a
        joint that has no mass but carries bodies with mass (loading it also issues each as a
        ``UserWarning``; a singular mass matrix is a :class:`ModelError`). Empty for models
        built from a spec or read from TOML/JSON."""
    def candidate_positions(self, q: npt.ArrayLike) -> _Array:
        """World positions of the collision candidates' centres (m), in the order of
        :attr:`candidate_names`: shape (k, 3) for q of shape (s,), (T, k, 3) for (T, s)."""
    @property
    def candidate_radii(self) -> list[float]:
        """Radii of the collision candidates (m), in the order of :attr:`candidate_names`."""
    def link_origins(self, q: npt.ArrayLike) -> _Array:
        """World positions of every link frame's origin (m): shape (s, 3) for q of shape (s,),
        (T, s, 3) for q of shape (T, s)."""
    @property
    def parents(self) -> list[int]:
        """Parent link index of every link (-1 for the fixed base)."""
    @property
    def point_links(self) -> list[int]:
        """The link index each named point is fixed on, in point order."""
    @classmethod
    def from_json(cls, text: str) -> Model:
        """Reads a model from a JSON document (same structure as the TOML format)."""

    @classmethod
    def from_toml(cls, text: str) -> Model:
        """Reads a model from a TOML document."""

    def to_json(self) -> str:
        """The model as a (pretty-printed) JSON document; floats round-trip exactly."""

    def to_toml(self) -> str:
        """The model as a TOML document."""

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the model to a file (``.toml`` or ``.json``), creating parent directories.

        Atomic: written to a temporary file in the same folder, fsynced, then renamed over
        ``path``, so a failed write keeps the previous file. Raises ModelError for a file that
        cannot be written (the ``OSError``, with ``errno``, ``strerror`` and ``filename``, is
        the ``__cause__``; ``NotADirectoryError`` when a path above it is a file)."""

    # ---- description --------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of joints s (the length of q)."""

    @property
    def is_planar(self) -> bool:
        """Whether the dynamics run on the planar fast path.

        True when every joint is revolute about the same world axis ±e_k and every placement
        rotation is about e_k (the paper arm); the kinematics, RNEA, CRBA and point terms then
        run in 3-D planar algebra, with the same results as the general 6-D path to rounding.
        Detected once, when the model is built.
        """

    @property
    def name(self) -> str:
        """The robot's name."""

    @property
    def collisions(self) -> list[dict[str, Any]]:
        """The collision shapes (dicts of the model-file form: ``name``, ``link``, ``shape``)."""
    @property
    def candidate_names(self) -> list[str]:
        """Names of the collision candidates, in order: one per sphere, ``<name>.a`` and
        ``<name>.b`` (the end spheres) per capsule; shapes on the base are not candidates."""
    @property
    def point_names(self) -> list[str]:
        """Names of the named points, in order."""

    @property
    def link_names(self) -> list[str]:
        """Names of the links, in order (joint i moves link i)."""

    @property
    def gravity(self) -> npt.NDArray[np.float64]:
        """Gravity in the world frame (m/s²), shape (3,)."""

    @property
    def damping(self) -> npt.NDArray[np.float64]:
        """Viscous joint friction D_i (N·m·s/rad or N·s/m), shape (s,)."""

    @property
    def armature(self) -> npt.NDArray[np.float64]:
        """Reflected motor inertia J_m = I_m k² per joint (kg·m²; 0 without a motor), shape (s,)."""

    # ---- rigid-body dynamics ------------------------------------------------------------
    def rnea(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, qdd: npt.ArrayLike
    ) -> npt.NDArray[np.float64]:
        """Inverse dynamics τ = M(q) q̈ + h(q, q̇) + g(q) (N·m or N), shape (s,).

        Recursive Newton–Euler. Joint friction D q̇ is not included (see ``damping_torques``).
        """

    def bias(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Bias forces h(q, q̇) + g(q), shape (s,).

        Coriolis, centrifugal and gravity terms: RNEA at q̈ = 0.
        """

    def gravity_torques(self, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Gravity torques g(q), shape (s,)."""

    def damping_torques(self, qd: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Joint viscous friction torques D q̇, shape (s,)."""

    def mass_matrix(self, q: npt.ArrayLike, *, armature: bool = False) -> npt.NDArray[np.float64]:
        """The joint-space mass matrix M(q) (kg·m² / kg), shape (s, s), symmetric positive definite.

        With ``armature=True``: M(q) + J_m, the reflected motor inertias on the diagonal (paper
        eq. (33)).
        """

    def point_position(self, q: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
        """World position r (m) of the named point, shape (3,).

        Raises :class:`ModelError` for an unknown name (the message lists the known ones).
        """

    def point_velocity(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, name: str
    ) -> npt.NDArray[np.float64]:
        """World linear velocity ṙ = J(q) q̇ (m/s) of the named point, shape (3,)."""

    def point_jacobian(self, q: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
        """World-frame linear Jacobian J(q) of the named point (m/rad or m/m), shape (3, s)."""

    def point_drift(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, name: str
    ) -> npt.NDArray[np.float64]:
        """The drift J̇(q, q̇) q̇ of the named point (m/s²), shape (3,).

        Its classical acceleration at q̈ = 0 without gravity; for a plane with unit normal n,
        nᵀ J̇ q̇ is the right-hand side term of the paper's eq. (15).
        """

    # ---- Python protocol ----------------------------------------------------------------
    def __eq__(self, other: object, /) -> bool: ...
    __hash__: None  # type: ignore[assignment]
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...
    def __copy__(self) -> Model: ...
    def __deepcopy__(self, memo: Any, /) -> Model: ...

# ---- the braced system ------------------------------------------------------------------------

@final
class ForwardDynamics:
    """The results of one forward-dynamics evaluation (paper eqs. (36)–(41)).

    Unpacks as ``qdd, f_n, f_t, di_dt, tau = system.forward_dynamics(q, qd, u)``; ``input`` is
    also available as an attribute. Pickles.
    """

    def __new__(
        cls,
        qdd: _Array,
        f_n: _Array,
        f_t: _Array,
        di_dt: _Array,
        tau: _Array,
        input: _Array,
    ) -> ForwardDynamics: ...
    @property
    def qdd(self) -> _Array:
        """Joint accelerations q̈ (rad/s²), shape (s,)."""
    @property
    def f_n(self) -> _Array:
        """Normal contact forces f_n (N; > 0 when the surface pushes), shape (p,)."""
    @property
    def f_t(self) -> _Array:
        """Friction magnitudes f_t = K f_n (N), against the sliding direction, shape (p,)."""
    @property
    def di_dt(self) -> _Array:
        """Current derivatives di/dt (A/s; zeros unless voltage actuation), shape (s,)."""
    @property
    def tau(self) -> _Array:
        """Joint torque applied by the actuators (N·m): u in torque mode, K_m i otherwise;
        shape (s,)."""
    @property
    def input(self) -> _Array:
        """The input after the motor limits (actuation units), shape (s,)."""
    def __iter__(self) -> Iterator[_Array]: ...
    def __len__(self) -> int: ...
    def to_dict(self) -> dict[str, _Array]:
        """The six fields as a dict of arrays."""
    def __reduce__(self) -> tuple[Any, tuple[_Array, ...]]: ...

@final
class SystemTerms:
    """Every input-independent term of the braced system at one state (``system.terms``)."""

    @property
    def mass_matrix(self) -> _Array:
        """M̃ = M + J_m (kg·m²; J_m only when motors are modelled), shape (s, s)."""
    @property
    def nonlinear_effects(self) -> _Array:
        """n = h + g + D̃ q̇ (N·m), shape (s,)."""
    @property
    def gravity(self) -> _Array:
        """Gravity torques g(q) (N·m), shape (s,)."""
    @property
    def contact_jacobian(self) -> _Array:
        """J_c, the unit-normal rows n̂ᵀ J_p (paper eq. (8)), shape (p, s)."""
    @property
    def sliding_jacobian(self) -> _Array:
        """J_t, the sliding-direction rows t̂ᵀ J_p (eq. (9), regularized), shape (p, s)."""
    @property
    def contact_force_map(self) -> _Array:
        """W = J_c − K J_t: Wᵀ f_n is the generalized contact force, shape (p, s)."""
    @property
    def constraint_drift(self) -> _Array:
        """γ in J_c q̈ = γ (m/s², eq. (15); Baumgarte included), shape (p,)."""
    @property
    def contact_matrix(self) -> _Array:
        """m_c = J_c M̃⁻¹ Wᵀ, shape (p, p)."""
    @property
    def a(self) -> _Array:
        """a in f_n = a − bᵀ τ (N), shape (p,)."""
    @property
    def bT(self) -> _Array:
        """bᵀ in f_n = a − bᵀ τ, shape (p, s)."""
    @property
    def residual(self) -> _Array:
        """Constraint residuals C_i(r_i(q)) (m), shape (p,)."""
    @property
    def residual_rate(self) -> _Array:
        """Constraint velocity residuals Ċ_i (m/s), shape (p,)."""
    @property
    def sliding_speed(self) -> _Array:
        """Sliding speeds |ṙ_t| of the contact points (m/s), shape (p,)."""

@final
class BracedSystem:
    """A model with contacts and an actuation mode: the augmented equations (36)–(41).

    ``contacts``: ContactSpec objects (or dicts in the scenario-file form), p of them.
    ``actuation``: ``"torque"`` (u = τ in N·m, no motor model; the default), ``"current"``
    (u = i in A, τ = K_m i, motor inertia J_m and friction D_m in the dynamics) or
    ``"voltage"`` (u = v in V, the currents are states: L di/dt = v − R i − K_m q̇).
    ``settings``: a SystemSettings (or its dict): the friction regularization ε (m/s) of the
    friction direction t̂ = ṙ_t/√(|ṙ_t|² + ε²), Baumgarte stabilization and the solver; the
    core's defaults when None. ``obstacles``: ObstacleSpec objects (or dicts) checked against
    the model's collision candidates: their unilateral, passive contacts follow ``contacts``.

    Immutable, safe to share between threads; owns its work buffers. Calls take microseconds
    and keep the GIL. Pickles. Raises InputError for bad settings or contacts (friction < 0, a
    zero normal), ModelError for an unknown point, and ContactError where the rigid-contact
    problem has no consistent solution (large friction: Painlevé).
    """

    def __new__(
        cls,
        model: Model,
        contacts: Iterable[_Contact | dict[str, Any]] | None = None,
        actuation: _Actuation | None = None,
        settings: _SystemSettings | dict[str, Any] | None = None,
        obstacles: Iterable[_Obstacle | dict[str, Any]] | None = None,
    ) -> BracedSystem: ...

    # ---- description ----------------------------------------------------------------------
    @property
    def model(self) -> Model:
        """The robot model."""
    @property
    def contacts(self) -> list[_Contact]:
        """The contacts, as new ContactSpec objects (changing them does not change the
        system)."""
    @property
    def obstacles(self) -> list[_Obstacle]:
        """The obstacles checked against the model's collision candidates (new ObstacleSpec
        objects); their contacts follow ``contacts`` in ``contact_names``."""
    @property
    def contact_names(self) -> list[str]:
        """Names of the contacts, in order (p)."""
    @property
    def friction(self) -> _Array:
        """Friction coefficient K_i of each contact, shape (p,)."""
    @property
    def actuation(self) -> _Actuation:
        """``"torque"``, ``"current"`` or ``"voltage"``."""
    @property
    def settings(self) -> _SystemSettings:
        """The settings (a new SystemSettings; changing it does not change the system)."""
    @property
    def dof(self) -> int:
        """Number of joints s."""
    @property
    def contact_count(self) -> int:
        """Number of contacts p."""
    @property
    def state_dim(self) -> int:
        """Size of the integrated state: 2s, or 3s in voltage mode (the currents)."""
    @property
    def augmented_dim(self) -> int:
        """Size n of the augmented system: s + p, plus s in voltage mode."""
    @property
    def motor_torque_constants(self) -> _Array:
        """Joint-side torque constants K_m = K k (N·m/A; zeros in torque mode), shape (s,)."""
    @property
    def total_damping(self) -> _Array:
        """Viscous friction in the dynamics D + D_m (D alone in torque mode), shape (s,)."""
    @property
    def motor_armature(self) -> _Array:
        """Reflected motor inertias J_m = I_m k² (zeros in torque mode), shape (s,)."""
    @property
    def resistances(self) -> _Array:
        """Armature resistances R (Ω; zeros in torque mode), shape (s,)."""
    @property
    def inductances(self) -> _Array:
        """Armature inductances L (H; zeros in torque mode), shape (s,)."""
    @property
    def voltage_limits(self) -> _Array:
        """Voltage limits (V; inf where none), shape (s,)."""
    @property
    def current_limits(self) -> _Array:
        """Current limits (A; inf where none), shape (s,)."""

    # ---- evaluation -----------------------------------------------------------------------
    def forward_dynamics(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        u: npt.ArrayLike,
        current: npt.ArrayLike | None = None,
    ) -> ForwardDynamics:
        """Solves the augmented system for q̈, f_n, f_t = K f_n and di/dt at (q, q̇) with input
        ``u`` (shape (s,): N·m, A or V by the actuation).

        ``current`` (A, shape (s,)) is the motor current state, required in voltage mode and
        ignored otherwise. Inputs beyond a motor limit are clipped (``input`` is the clipped
        one). With one contact on z = 0 and K = 0 this equals Pinocchio's
        ``forwardDynamics(model, data, q, v, tau − D q̇, J, γ)`` (to 1e-12).
        """
    def reaction_coefficients(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> tuple[_Array, _Array]:
        """``(a, bT)`` with f_n = a − bᵀ τ (eqs. (16)–(20), friction folded in; M + J_m and
        D + D_m when motors are modelled): a in N of shape (p,), bᵀ of shape (p, s)."""
    def contact_state(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        u: npt.ArrayLike,
        current: npt.ArrayLike | None = None,
    ) -> dict[str, Any]:
        """The contact modes the exact active set chooses at (q, q̇) with input ``u`` (and
        ``current`` in voltage mode), and the forces under them: ``modes`` (p strings,
        ``"open"``, ``"sticking"`` or ``"sliding"``), ``a`` (N, (p,)) and ``bT`` ((p, s)) with
        f_n = a − bᵀτ, ``a_t`` (N, (2p,)) and ``bT_t`` ((2p, s)) with f_t = a_t − b_tᵀτ in
        tangent coordinates (row 2i + k along t̂ₖ of contact i, zero unless sticking),
        ``tangent_basis`` ((2p, 3)), ``f_n`` (N, (p,)), ``f_t`` (N, (2p,)), ``friction_margins``
        (N, (p,): μ_s f_n − |f_t| of the sticking contacts, else 0) and ``impact_energy`` (J)."""
    def augmented_matrix(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        u: npt.ArrayLike | None = None,
        current: npt.ArrayLike | None = None,
    ) -> tuple[_Array, _Array]:
        """The augmented matrix M* (n, n) and right-hand side c (n,) of eqs. (36)–(41), for
        inspection: ``np.linalg.solve(M, c)`` is (q̈, f_n, di/dt)::

            [ M̃    −Wᵀ  0 ] [ q̈     ]   [ τ − n           ]
            [ J_c   0   0 ] [ f_n   ] = [ γ               ]
            [ 0     0   L ] [ di/dt ]   [ v − R i − K_m q̇ ]   (last block row: voltage mode)

        ``u`` and ``current`` default to zeros. With friction M* is not symmetric.
        """
    def constrained_map(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> tuple[_Array, _Array]:
        """The constrained map from joint torque to acceleration, q̈ = Q τ + q̈₀:
        ``(Q, qdd0)`` with Q = M̃⁻¹ − M̃⁻¹Wᵀbᵀ of shape (s, s) and q̈₀ = M̃⁻¹(Wᵀa − n) of
        shape (s,)."""
    def contact_jacobian(self, q: npt.ArrayLike) -> _Array:
        """J_c(q): row i is n̂ᵀ J_p of contact i (paper eq. (8), unit normal), shape (p, s)."""
    def terms(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> SystemTerms:
        """Every input-independent term at (q, q̇): M̃, n, g, J_c, J_t, W, γ, m_c, a, bᵀ, the
        residuals and sliding speeds."""
    def control(
        self,
        controller: _ControllerSpec | dict[str, Any],
        t: float,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        current: npt.ArrayLike | None = None,
    ) -> _Array:
        """The input u (shape (s,), actuation units) that a built-in controller, freshly built
        for this system, computes at time t (s) and state (q, q̇[, i]) on its first call (so a
        voltage law has no history). Raises InputError for settings that do not fit."""

    # ---- Python protocol ------------------------------------------------------------------
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]: ...

# ---- A controller on its own ------------------------------------------------------------------

@final
class StandaloneController:
    """A built-in controller on its own, called at a fixed rate without a scenario or a run.

    ``StandaloneController(system, controller)`` builds ``controller`` (a ControllerSpec or its
    dict) for ``system`` once; each ``command(t, q, qd, current)`` prepares the system at that
    state and returns the input u exactly as a simulation does at a sample (fed a run's samples
    in order it gives the run's commands bit for bit). The controller keeps its history between
    calls (a voltage law's previous current): call it once per sample, in time order.
    ``Scenario.standalone_controller()`` builds one from a scenario. Raises InputError for
    settings that do not fit the system.
    """

    def __new__(
        cls, system: BracedSystem, controller: _ControllerSpec | dict[str, Any]
    ) -> StandaloneController: ...
    @property
    def system(self) -> BracedSystem:
        """The braced system the controller computes with."""

    def command(
        self,
        t: float,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        current: npt.ArrayLike | None = None,
    ) -> _Array:
        """The input u (shape (s,), actuation units: N·m, A or V) at time t (s) and state
        (q, q̇ of shape (s,); current: the motor currents in A, the state in voltage mode, zeros
        when None). Raises InputError for a wrong shape or a non-finite t or entry; the
        controller's errors (ContactError for an inconsistent contact, say) as in a run."""

# ---- Python controllers -------------------------------------------------------------------------

@final
class ControlState:
    """What a Python controller's ``control(t, state)`` receives.

    Everything is evaluated at the state of the call and copied: the object stays valid after
    the call (keep it for logging if you like). Arrays are made when an attribute is read (each
    read returns a new array). s joints, p contacts.
    """

    @property
    def t(self) -> float:
        """Time (s)."""
    @property
    def q(self) -> _Array:
        """Joint positions (rad), shape (s,)."""
    @property
    def qd(self) -> _Array:
        """Joint velocities (rad/s), shape (s,)."""
    @property
    def current(self) -> _Array:
        """Motor currents (A): the state in voltage mode, zeros otherwise; shape (s,)."""
    @property
    def a(self) -> _Array:
        """a in f_n = a − bᵀ τ (N), shape (p,)."""
    @property
    def bT(self) -> _Array:
        """bᵀ in f_n = a − bᵀ τ, shape (p, s)."""
    @property
    def mass_matrix(self) -> _Array:
        """M̃ = M + J_m (kg·m²), shape (s, s)."""
    @property
    def nonlinear_effects(self) -> _Array:
        """n = h + g + D̃ q̇ (N·m), shape (s,)."""
    @property
    def gravity(self) -> _Array:
        """Gravity torques g(q) (N·m), shape (s,)."""
    @property
    def contact_jacobian(self) -> _Array:
        """J_c (unit-normal rows), shape (p, s)."""
    @property
    def contact_force_map(self) -> _Array:
        """W = J_c − K J_t, shape (p, s)."""
    @property
    def constrained_map(self) -> tuple[_Array, _Array]:
        """(Q of shape (s, s), q̈₀ of shape (s,)) with q̈ = Q τ + q̈₀."""
    @property
    def points(self) -> dict[str, _Array]:
        """World positions of the model's named points (m): name → shape (3,)."""
    @property
    def point_velocities(self) -> dict[str, _Array]:
        """World velocities of the named points (m/s): name → shape (3,)."""
    @property
    def point_drifts(self) -> dict[str, _Array]:
        """Drifts J̇q̇ of the named points (m/s²): name → shape (3,)."""
    @property
    def point_jacobians(self) -> dict[str, _Array]:
        """World Jacobians of the named points (m/rad): name → shape (3, s)."""
    @property
    def system(self) -> BracedSystem:
        """The braced system being simulated (actuation, motor constants, ...)."""
    @property
    def dof(self) -> int:
        """Number of joints s."""
    @property
    def contact_count(self) -> int:
        """Number of contacts p."""

# ---- results --------------------------------------------------------------------------------

@final
class Result:
    """A finished run: one row per sample t_k = k h (T rows), s joints, p contacts.

    Series are read-only float64 arrays kept by the result (each read returns the same array);
    dicts are new at each read. Pickles exactly (every series as raw float64 bytes).
    """

    @property
    def name(self) -> str:
        """Scenario name."""
    @property
    def samples(self) -> int:
        """Number of samples T."""
    def __len__(self) -> int: ...
    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run (s)."""
    @property
    def t(self) -> _Array:
        """Sample times (s), shape (T,)."""
    @property
    def q(self) -> _Array:
        """Joint positions (rad), shape (T, s)."""
    @property
    def qd(self) -> _Array:
        """Joint velocities (rad/s), shape (T, s)."""
    @property
    def current(self) -> _Array:
        """Motor currents (A): the state in voltage mode, the input in current mode, zeros in
        torque mode; shape (T, s)."""
    @property
    def input(self) -> _Array:
        """The input after the motor limits (N·m, A or V by actuation), shape (T, s)."""
    @property
    def voltage(self) -> _Array | None:
        """Terminal voltages (V), shape (T, s): the input in voltage mode; None otherwise."""
    @property
    def tau(self) -> _Array:
        """Joint torques applied by the actuators (N·m), shape (T, s)."""
    @property
    def f_n(self) -> _Array:
        """Normal forces at the samples, with the sample's input (N), shape (T, p)."""
    @property
    def f_n_held(self) -> _Array:
        """Normal forces at the samples with the previous step's input still held (N), i.e. at
        the end of each zero-order-hold step; shape (T, p)."""
    @property
    def f_t(self) -> _Array:
        """Friction magnitudes (N), shape (T, p): K f_n (regularized), μ_k f_n (sliding),
        |f_t| (sticking), 0 (open)."""
    @property
    def contact_modes(self) -> _Array:
        """Contact modes per sample, shape (T, p): small integers stored as floats, 0 open,
        1 sticking, 2 sliding."""
    @property
    def friction_margin(self) -> _Array:
        """Tangential margin μ_s f_n − |f_t| of sticking contacts under Coulomb friction (N;
        0 otherwise), shape (T, p)."""
    @property
    def impact_energy(self) -> _Array:
        """Kinetic energy removed by impacts since the start (J), shape (T,)."""
    @property
    def torque_squared_integral(self) -> _Array:
        """∫τᵀτ dt since the start (N²·m²·s), integrated at the RK4 stages, shape (T,)."""
    @property
    def mechanical_work(self) -> _Array:
        """Work of the joint torques ∫τᵀq̇ dt since the start (J), integrated at the RK4
        stages, shape (T,)."""
    @property
    def copper_loss(self) -> _Array:
        """Copper loss ∫iᵀRi dt since the start (J; 0 in torque mode), integrated at the RK4
        stages, shape (T,)."""
    @property
    def electrical_energy(self) -> _Array:
        """Electrical input energy since the start (J), integrated at the RK4 stages: ∫vᵀi dt in
        voltage mode, ∫(iᵀRi + τᵀq̇) dt in current mode, 0 in torque mode; shape (T,)."""
    @property
    def residual(self) -> _Array:
        """Constraint residuals C(q) (m), shape (T, p)."""
    @property
    def residual_rate(self) -> _Array:
        """Constraint velocity residuals Ċ (m/s), shape (T, p)."""
    @property
    def sliding_speed(self) -> _Array:
        """Sliding speeds of the contact points (m/s), shape (T, p)."""
    @property
    def points(self) -> dict[str, _Array]:
        """World positions of the named points (m): name → shape (T, 3)."""
    @property
    def point_velocities(self) -> dict[str, _Array]:
        """World velocities of the named points (m/s): name → shape (T, 3)."""
    @property
    def telemetry(self) -> dict[str, _Array]:
        """Controller channels: name → shape (T,). The bracing controller records
        ``<point>_target_{x,y,z}`` (m), ``<point>_error`` (m), ``<point>_sigma``,
        ``task_manipulability`` (m/rad), ``f_nd_<contact>`` (N) and ``tau_cmd_<j>`` (N·m)."""
    @property
    def events(self) -> list[dict[str, Any]]:
        """Events in order: dicts with ``step``, ``time`` (s), ``kind`` (``"pull_start"``,
        ``"pull_end"``, ``"saturation_start"``, ``"saturation_end"``, ``"touch_down"``,
        ``"lift_off"``, ``"stick"``, ``"slip"``, ``"impact"``) and ``contact`` (index)
        and ``force`` (N), or ``joint`` and ``limit`` (``"voltage"`` or ``"current"``); a
        touch-down has ``speed`` (m/s), an impact ``impulse``, ``tangential_impulse`` (N·s),
        ``energy_lost`` (J) and ``closed``."""
    @property
    def events_dropped(self) -> int:
        """Events not stored because the event log was full."""
    @property
    def record_every(self) -> int:
        """Every how many samples of the run the series kept (1: all; n for ``sweep(...,
        record=n)``: samples 0, n, 2n, … and the final one)."""
    @property
    def info(self) -> dict[str, Any]:
        """What was run: ``dof``, ``joints``, ``contacts``, ``friction``, ``points``,
        ``telemetry``, ``telemetry_channels`` (dicts with ``name``, ``width`` and ``meaning``),
        ``actuation``, ``sample``, ``dt``, ``duration``, ``baumgarte``,
        ``friction_regularization``, ``solver``, ``resistance``, ``model`` (the model's
        description, as ``Model.to_json``; absent in results written before it was recorded)
        and ``contact_specs`` (each contact's description as in a scenario, ``None`` for a
        custom surface)."""
    @property
    def columns(self) -> list[str]:
        """The CSV column names, in order (``t``, ``q_<joint>``, ..., telemetry)."""
    def summary(self, position_window: float = 10.0, force_window: float = 15.0) -> Summary:
        """The figures of the run (``bracing::sim::Summary``, as the dataclass
        ``bracing.Summary``), averaging task errors over the last ``position_window`` seconds
        and force errors over the last ``force_window``. Raises InputError (naming the window)
        for a window that is not positive and finite. A thinned result (``record_every`` > 1)
        gives its full run's summary, kept with the default windows only (other windows raise
        InputError)."""
    def animate(
        self,
        path: str | os.PathLike[str],
        scenario: Any = None,
        model: Model | None = None,
        fps: float = 20.0,
        max_frames: int = 120,
    ) -> None:
        """Writes a 3-D animation of the run: self-contained HTML (``.html``, matplotlib's
        ``to_jshtml``, no network), or ``.gif``/``.mp4`` when matplotlib has the writer. Links
        are drawn from ``model``'s kinematics (else the scenario's, else the model the result
        records in ``info``), contacts with their force arrows and surfaces from ``scenario``
        (else the contacts the result records), and the task points' paths. Nothing but the
        result is needed."""
    def to_rerun(
        self,
        path: str | os.PathLike[str],
        scenario: Any = None,
        model: Model | None = None,
    ) -> None:
        """Writes a rerun recording (``.rrd``) of the run, on the timeline ``time``: the links
        as line strips (as :meth:`animate` draws them), the named points, each contact's force
        as an arrow along its normal (0.005 m/N) and f_n as a scalar plot, the task points'
        paths, the surfaces, and the collision candidates (URDF meshes' bounding spheres
        included) as spheres. The model and contacts come from ``model`` and ``scenario``, else
        from what the result records. Written atomically (a temporary file in the same folder,
        renamed). Needs the optional package ``rerun-sdk`` (imported only here): without it,
        :class:`ImportError` naming it."""
    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Writes the series as CSV (one row per sample, columns ``columns``), creating
        folders.

        Atomic: written to a temporary file in the same folder, fsynced, then renamed over
        ``path``, so a failed write (disk full, a file-size limit) keeps the previous file
        and leaves no temporary one. Raises BracingError for a file that cannot be written
        (the ``OSError``, with ``errno``, ``strerror`` and ``filename``, is the
        ``__cause__``; ``NotADirectoryError`` when a path above it is a file)."""
    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Writes the whole result (info, series, events) as JSON (NaN as null); atomic and
        raising as ``to_csv``."""
    @staticmethod
    def from_json(path: str | os.PathLike[str]) -> Result:
        """Reads a result written by ``to_json`` (or by ``cargo run --example paper``); null
        reads as NaN. Raises BracingError for a file that cannot be read (the OSError is the
        ``__cause__``), InputError for a malformed or inconsistent document."""
    def to_pandas(self) -> Any:
        """The series as a ``pandas.DataFrame`` indexed by ``t`` (columns as ``columns``).

        Raises ImportError when pandas is not installed (it is not a dependency).
        """
    def __reduce__(self) -> tuple[Any, tuple[str, dict[str, bytes], Any]]: ...

# ---- used by bracing._scenario, _specs and _records (not public) -------------------------------

def robot_data_dir() -> str | None:
    """The ``robots`` folder of the installed ``example-robot-data`` package, or ``None``.

    ``$BRACING_ROBOT_DATA`` when it is set, else the folder this interpreter's
    ``importlib.metadata`` reports; an overlay's ``${BRACING_ROBOT_DATA}`` resolves to it.
    """

def _scenario_parse(text: str, format: str) -> str: ...
def _scenario_load(path: str | os.PathLike[str]) -> tuple[str, str | None]: ...
def _scenario_render(json: str, format: str) -> str: ...
def _scenario_save(json: str, path: str | os.PathLike[str]) -> None: ...
def _paper_scenario_json() -> str: ...
def _load_model(name: str, base_dir: str | None = None) -> Model: ...
def _summary_text(summary: Summary) -> str: ...
def _sample_trajectory(json: str, t: _Array) -> tuple[_Array, _Array, _Array]: ...
def _run(
    json: str,
    base_dir: str | None = None,
    controller: _Controller | None = None,
    progress: _Progress = None,
    every: int = 0,
) -> Result: ...
def _sweep(
    scenarios: Sequence[tuple[str, str | None]],
    workers: int | None = None,
    progress: _Progress = None,
    record_every: int = 1,
) -> list[Result | BracingError]: ...
def _sweep_summaries(
    scenarios: Sequence[tuple[str, str | None]],
    workers: int | None = None,
    progress: _Progress = None,
) -> list[str | BracingError]: ...
def _scenario_unbraced(json: str) -> str: ...
def _scenario_with_value(json: str, path: str, value: str) -> str: ...
