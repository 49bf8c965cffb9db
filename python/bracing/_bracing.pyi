"""Type stubs of the extension module ``bracing._bracing`` (the Rust core, through PyO3).

Conventions: SI units, world frame. ``s = model.dof`` joints; ``q`` (rad or m), ``qd`` (rad/s or
m/s), ``qdd`` (rad/s² or m/s²) and torques (N·m or N) have shape ``(s,)``.

Array arguments (``ArrayLike``): anything ``numpy.asarray`` turns into a 1-D array of real numbers
of the expected length. float64 arrays are read in place (any strides); other integer and floating
dtypes (int32, int64, uint8, float32, float16, ...), lists and tuples are converted to float64.
Wrong ndim, wrong length, non-numeric dtypes (bool, complex, object, str) and NaN/inf entries
raise :class:`InputError` (a ``ValueError``) naming the argument and the expected shape.

Results are new, C-contiguous, writeable float64 arrays owned by the caller.
"""

import os
from typing import Any, Final, final

import numpy as np
import numpy.typing as npt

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

__version__: Final[str]

PAPER_INITIAL_Q: Final[npt.NDArray[np.float64]]
"""The paper's initial joint angles (rad), (−0.2π, −0.6π, 0.8π, −0.4π); shape (4,), read-only."""

PAPER_ARM_TOML: Final[str]
"""The paper's arm as a model file (``models/paper_arm.toml``)."""

class BracingError(Exception):
    """Base class of every error raised by bracing."""

class ModelError(BracingError):
    """A model description that cannot be read or used.

    Invalid values (the message names the field, e.g. ``links[1].inertial.mass``, and for TOML
    the line and column), a syntax error (line and column), an unsupported file extension, a
    file that cannot be read or written (the ``OSError``, e.g. ``FileNotFoundError``, is the
    ``__cause__``), or an unknown point or link name (the message lists the known names).
    """

class InputError(BracingError, ValueError):
    """A bad argument: wrong shape, ndim or dtype, a NaN or infinite entry, or a parameter
    outside its valid range. The message names the argument and the expected shape.
    Also a ``ValueError``."""

class ContactError(BracingError):
    """The rigid-contact problem has no consistent solution, or a contact would have to pull."""

class SimulationError(BracingError):
    """A simulation that cannot go on (e.g. the state became NaN or infinite)."""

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
        """Writes the model to a file (``.toml`` or ``.json``), creating parent directories."""

    # ---- description --------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of joints s (the length of q)."""

    @property
    def name(self) -> str:
        """The robot's name."""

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
