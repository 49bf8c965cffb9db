//! The one error type of the crate.
//!
//! Every fallible function returns [`Result<T>`](Result). The variants say *what* is wrong and
//! *where* (the field of a model, the argument of a call, the contact, the step of a run), so
//! that a message is enough to fix the input. Nothing in the public API panics on bad input.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in `bracing`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A model description is not physical or not consistent.
    ///
    /// `field` is a path into the description, e.g. `links[2].inertial.mass`.
    #[error("invalid model: {field}: {reason}")]
    InvalidModel {
        /// Path of the offending field in the description.
        field: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A file could not be parsed (syntax, wrong type, or a value rejected while reading).
    #[error("cannot read {what} from {source_name}{}: {message}", position(*line, *column))]
    Parse {
        /// What was being read (`"model"`, `"scenario"`, ...).
        what: &'static str,
        /// File path or `"<string>"`.
        source_name: String,
        /// 1-based line of the error, when the parser knows it.
        line: Option<usize>,
        /// 1-based column of the error, when the parser knows it.
        column: Option<usize>,
        /// The parser's message.
        message: String,
    },

    /// A file could not be read or written.
    #[error("cannot access {}: {source}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },

    /// A file cannot be written because a path above it exists and is not a directory.
    #[error("cannot write {}: {} is not a directory", file.display(), path.display())]
    NotADirectory {
        /// The path that is not a directory (a regular file, for instance).
        path: PathBuf,
        /// The file that was to be written.
        file: PathBuf,
    },

    /// A scenario's `model` that names no built-in model and no file (and has no `.toml` or
    /// `.json` extension, so it is not a missing model file either).
    #[error(
        "no built-in model or model file {name:?} ({} does not exist): the built-in models are \
         {built_in:?}; a model file needs a .toml or .json extension",
        path.display()
    )]
    UnknownModel {
        /// The name as written.
        name: String,
        /// The path it was looked for at (resolved against the scenario's folder).
        path: PathBuf,
        /// The built-in model names.
        built_in: Vec<String>,
    },

    /// A file extension that is neither `.json` nor `.toml`.
    #[error("unsupported file format for {}: expected a .json or .toml extension", path.display())]
    UnsupportedFormat {
        /// The path involved.
        path: PathBuf,
    },

    /// An argument has the wrong length.
    #[error("{argument} has length {actual}, expected {expected}")]
    DimensionMismatch {
        /// Name of the argument (`"q"`, `"qd"`, `"tau"`, ...).
        argument: &'static str,
        /// Expected length.
        expected: usize,
        /// Length that was passed.
        actual: usize,
    },

    /// An argument holds NaN or an infinity.
    #[error("{argument}[{index}] is not finite ({value})")]
    NonFinite {
        /// Name of the argument.
        argument: &'static str,
        /// Index of the first non-finite entry.
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// A named point that the model does not define.
    #[error("unknown point {name:?}; the model defines {known:?}")]
    UnknownPoint {
        /// The name asked for.
        name: String,
        /// The names the model defines.
        known: Vec<String>,
    },

    /// A named link that the model does not define.
    #[error("unknown link {name:?}; the model defines {known:?}")]
    UnknownLink {
        /// The name asked for.
        name: String,
        /// The names the model defines.
        known: Vec<String>,
    },

    /// A setting or parameter outside its valid range (contacts, controllers, integrator, ...).
    #[error("invalid {what}: {reason}")]
    InvalidParameter {
        /// Which parameter (e.g. `"contact \"elbow_on_table\".friction"`).
        what: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A [`SimulationResult`](crate::SimulationResult) whose fields do not fit together (a
    /// series whose length is not `rows × width`, e.g. after editing the fields by hand); found
    /// by [`check`](crate::SimulationResult::check) before a result is written or read.
    #[error("inconsistent result: {field}: {reason}")]
    InvalidResult {
        /// The field, e.g. `series.q` or `info`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },

    /// The rigid-contact problem has no consistent solution at this state: the contact matrix
    /// `m_c = J_c (M+J_m)⁻¹ (J_c − K J_t)ᵀ` is singular or has a non-positive diagonal entry
    /// (possible with large friction: Painlevé's paradox), or a contact's surface gradient
    /// vanishes.
    #[error("contact {contact:?}: {reason}")]
    InconsistentContact {
        /// Name of the contact.
        contact: String,
        /// What is wrong, with the numbers.
        reason: String,
    },

    /// A contact that does not start on its surface (|C(q₀)| above
    /// [`initial_gap_tolerance`](crate::sim::SimulationSettings::initial_gap_tolerance)) or
    /// starts moving off it (|Ċ(q₀, q̇₀)| above
    /// [`initial_rate_tolerance`](crate::sim::SimulationSettings::initial_rate_tolerance)):
    /// every contact is bilateral, so a run from there would hold the point off the surface
    /// and report the force as if it were braced.
    #[error(
        "contact {contact:?} does not start on its surface: C(q0) = {gap} m, dC/dt = {rate} m/s \
         (tolerances {gap_tolerance} m and {rate_tolerance} m/s: \
         simulation.initial_gap_tolerance and initial_rate_tolerance)"
    )]
    ContactNotClosed {
        /// Name of the contact.
        contact: String,
        /// The gap C(q₀) (m; positive: off the surface on the side of the normal).
        gap: f64,
        /// Its rate Ċ(q₀, q̇₀) (m/s).
        rate: f64,
        /// The gap tolerance (m).
        gap_tolerance: f64,
        /// The rate tolerance (m/s).
        rate_tolerance: f64,
    },

    /// A call that needs a successful [`prepare`](crate::BracedSystem::prepare) of the same
    /// [`SystemData`](crate::SystemData) first (`solve`, `constrained_map`, ...): none was made,
    /// or the last one failed.
    #[error("{call} needs a successful prepare of this system data first")]
    NotPrepared {
        /// The call that was made out of order.
        call: &'static str,
    },

    /// A matrix that must be symmetric positive definite failed its Cholesky factorization,
    /// e.g. the mass matrix `M + J_m` of a model with a joint that moves no inertia.
    #[error("{matrix} is not positive definite{}", hint(matrix))]
    NotPositiveDefinite {
        /// Which matrix (e.g. `"the mass matrix M + J_m"`).
        matrix: &'static str,
    },

    /// A matrix of the contact problem is singular: the augmented matrix M* (eqs. (36)–(41))
    /// or, equivalently while M̃ is positive definite, the contact matrix
    /// `m_c = J_c M̃⁻¹ Wᵀ`. `contacts` names the contacts whose constraint rows are linearly
    /// dependent (redundant or conflicting contacts, e.g. two on one point); it is empty when
    /// the dependence involves no contact row.
    #[error("{matrix} is singular: {}", dependent(contacts))]
    SingularMatrix {
        /// Which matrix (`"the augmented matrix M*"`, `"the contact matrix m_c"`, ...).
        matrix: &'static str,
        /// The contacts whose rows are dependent (possibly none).
        contacts: Vec<String>,
    },

    /// [`Simulation::step`](crate::sim::Simulation::step) after the run has taken all its
    /// steps.
    #[error("the simulation has finished: it has taken all its {steps} steps (t = {time} s)")]
    SimulationFinished {
        /// Steps of the run.
        steps: usize,
        /// The final time (s).
        time: f64,
    },

    /// A contact would have to pull (f_n < 0) and the simulation is set to stop on it.
    #[error("contact {contact:?} would pull at t = {time} s (step {step}): f_n = {force} N < 0")]
    PullingContact {
        /// Name of the contact.
        contact: String,
        /// Step index.
        step: usize,
        /// Simulation time (s).
        time: f64,
        /// The normal force (N).
        force: f64,
    },

    /// Memory that a run needs could not be had: its recording is larger than
    /// [`MAX_RECORDING_BYTES`](crate::sim::MAX_RECORDING_BYTES), or the allocator refused it
    /// (checked before the run starts, and again each time the recording grows).
    #[error("out of memory: {what} needs {} ({reason})", bytes_text(*bytes))]
    OutOfMemory {
        /// What needed the memory (e.g. `"the recording of 200000001 samples × 61 values"`).
        what: String,
        /// How much it needed (bytes).
        bytes: u64,
        /// Why it could not be had (the limit, or the allocator's refusal).
        reason: String,
    },

    /// A computed quantity came out NaN or infinite although every input was finite: the
    /// inputs or parameters are too large for `f64` (e.g. velocities of 1e200).
    #[error(
        "{quantity}[{index}] came out non-finite ({value}): the inputs or parameters are too \
         large"
    )]
    NonFiniteOutput {
        /// The quantity, e.g. `"gravity torques"`, `"qdd"`.
        quantity: &'static str,
        /// Index of the first non-finite entry (column-major for matrices).
        index: usize,
        /// Its value.
        value: f64,
    },

    /// The run was cancelled (a sweep's cancel flag, e.g. on Ctrl-C) before it finished.
    #[error("the run was cancelled at step {step} (t = {time} s)")]
    Cancelled {
        /// Steps taken.
        step: usize,
        /// Simulation time (s).
        time: f64,
    },

    /// The integrated state (or a quantity derived from it) became NaN or infinite.
    #[error("non-finite {quantity} at step {step} (t = {time} s)")]
    NonFiniteState {
        /// Step index.
        step: usize,
        /// Simulation time (s).
        time: f64,
        /// Which quantity, e.g. `qd[2]`.
        quantity: String,
    },

    /// A URDF document uses something bracing does not support (a floating, planar or mimic
    /// joint, an unknown joint type).
    #[error("cannot load URDF {source_name}{}: {element}: {reason}", position(*line, None))]
    UnsupportedUrdf {
        /// File path or `"<string>"`.
        source_name: String,
        /// 1-based line of the element.
        line: Option<usize>,
        /// The element, e.g. `<joint name="j2">`.
        element: String,
        /// What is not supported, and what to do instead.
        reason: String,
    },

    /// A URDF document is not a valid robot: a duplicate name, a missing link, a closed loop,
    /// a non-physical inertia, a zero axis, a value that is not a finite number.
    #[error("invalid URDF {source_name}{}: {element}: {reason}", position(*line, None))]
    InvalidUrdf {
        /// File path or `"<string>"`.
        source_name: String,
        /// 1-based line of the element.
        line: Option<usize>,
        /// The element, e.g. `<inertia>` of `<link name="l3">`.
        element: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// A byte count in human units (decimal: 1 GB = 1e9 bytes).
pub(crate) fn bytes_text(bytes: u64) -> String {
    let b = bytes as f64;
    match b {
        b if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        b if b >= 1e6 => format!("{:.1} MB", b / 1e6),
        _ => format!("{bytes} bytes"),
    }
}

fn hint(matrix: &str) -> &'static str {
    if matrix.starts_with("the mass matrix") {
        " at this configuration: a joint moves no inertia"
    } else {
        ""
    }
}

fn dependent(contacts: &[String]) -> String {
    match contacts {
        [] => "the dependence involves no contact".into(),
        [c] => format!("the constraint of contact {c:?} depends on the others"),
        cs => format!("the constraints of contacts {cs:?} are linearly dependent"),
    }
}

fn position(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(" at line {l}, column {c}"),
        (Some(l), None) => format!(" at line {l}"),
        _ => String::new(),
    }
}

impl Error {
    pub(crate) fn invalid_model(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidModel {
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub(crate) fn invalid_parameter(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            what: what.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that `values` has length `expected` and only finite entries.
#[inline]
pub(crate) fn check_vector(argument: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::DimensionMismatch {
            argument,
            expected,
            actual: values.len(),
        });
    }
    check_finite(argument, values)
}

/// Checks that every entry of a computed quantity is finite ([`Error::NonFiniteOutput`]).
#[inline]
pub(crate) fn check_output(quantity: &'static str, values: &[f64]) -> Result<()> {
    if all_finite(values) {
        return Ok(());
    }
    first_non_finite(values).map_or(Ok(()), |(index, value)| {
        Err(Error::NonFiniteOutput {
            quantity,
            index,
            value,
        })
    })
}

/// Whether every entry is finite, in one add per entry: a NaN or infinite entry makes the sum
/// NaN or infinite, so a finite sum proves every entry finite; a sum of finite entries that
/// overflows falls back to the test entry by entry.
#[inline]
fn all_finite(values: &[f64]) -> bool {
    values.iter().sum::<f64>().is_finite() || values.iter().all(|v| v.is_finite())
}

#[cold]
fn first_non_finite(values: &[f64]) -> Option<(usize, f64)> {
    let index = values.iter().position(|v| !v.is_finite())?;
    Some((index, values[index]))
}

/// Checks that every entry of `values` is finite.
#[inline]
pub(crate) fn check_finite(argument: &'static str, values: &[f64]) -> Result<()> {
    if all_finite(values) {
        return Ok(());
    }
    first_non_finite(values).map_or(Ok(()), |(index, value)| {
        Err(Error::NonFinite {
            argument,
            index,
            value,
        })
    })
}
