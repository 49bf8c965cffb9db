//! The limits on physical parameters, written once: the file readers, [`Model::new`](crate::Model::new)
//! and the scenario checks refuse values beyond them with a typed error naming the field (and,
//! when read from a file, its line).
//!
//! They are far beyond any real robot, and small enough that the dynamics of a model inside
//! them cannot overflow: a product of a few such values stays below 10⁶⁰, against the 10³⁰⁸ of
//! `f64`. An input beyond them is a typo or a hostile file (`mass = 1e308` once gave NaN
//! gravity torques without an error).
//!
//! | quantity | limit | constant |
//! |---|---|---|
//! | lengths and positions (joint placements, centres of mass, points, surfaces, trajectories), per component | ≤ 10³ m | [`MAX_LENGTH`] |
//! | link mass | (0, 10⁶] kg | [`MAX_MASS`] |
//! | inertia tensor entries | ≤ 10⁹ kg·m² | [`MAX_INERTIA`] |
//! | gravity, per component | ≤ 10³ m/s² | [`MAX_GRAVITY`] |
//! | joint and gear viscous friction | ≤ 10⁹ N·m·s/rad | [`MAX_DAMPING`] |
//! | joint Coulomb friction | ≤ 10⁹ N·m (N) | [`MAX_FRICTION`] |
//! | motor torque constant | (0, 10³] N·m/A | [`MAX_TORQUE_CONSTANT`] |
//! | armature resistance | (0, 10⁶] Ω | [`MAX_RESISTANCE`] |
//! | armature inductance | ≤ 10³ H | [`MAX_INDUCTANCE`] |
//! | rotor inertia | ≤ 10³ kg·m² | [`MAX_ROTOR_INERTIA`] |
//! | gear ratio | (0, 10⁴] | [`MAX_GEAR_RATIO`] |
//! | task gains K_p, K_d | ≤ 10⁹ | [`MAX_GAIN`] |
//! | circle period, line duration | ≥ 10⁻⁶ s | [`MIN_TRAJECTORY_TIME`] |

/// The largest joint Coulomb friction (N·m, or N for a prismatic joint).
pub const MAX_FRICTION: f64 = 1e9;

/// The largest length or position component (m).
pub const MAX_LENGTH: f64 = 1e3;

/// The largest link mass (kg).
pub const MAX_MASS: f64 = 1e6;

/// The largest entry of an inertia tensor (kg·m²).
pub const MAX_INERTIA: f64 = 1e9;

/// The largest gravity component (m/s²): 100 g.
pub const MAX_GRAVITY: f64 = 1e3;

/// The largest joint or gear viscous friction (N·m·s/rad or N·s/m).
pub const MAX_DAMPING: f64 = 1e9;

/// The largest motor torque constant (N·m/A).
pub const MAX_TORQUE_CONSTANT: f64 = 1e3;

/// The largest armature resistance (Ω).
pub const MAX_RESISTANCE: f64 = 1e6;

/// The largest armature inductance (H).
pub const MAX_INDUCTANCE: f64 = 1e3;

/// The largest rotor inertia (kg·m²).
pub const MAX_ROTOR_INERTIA: f64 = 1e3;

/// The largest gear ratio (motor turns per joint turn; the reflected inertia grows with its
/// square).
pub const MAX_GEAR_RATIO: f64 = 1e4;

/// The largest task gain K_p or K_d (N/m, N·s/m, 1/s² or 1/s by controller form).
pub const MAX_GAIN: f64 = 1e9;

/// The shortest circle period and line duration (s): 1 µs, far below any sample time, so that
/// `2π/T` and `1/T` cannot overflow.
pub const MIN_TRAJECTORY_TIME: f64 = 1e-6;

/// `Err(reason)` when `|v|` exceeds `max` (or `v` is not finite).
pub(crate) fn within(v: f64, max: f64) -> Result<(), String> {
    if !v.is_finite() {
        Err(format!("must be finite, got {v}"))
    } else if v.abs() > max {
        Err(format!("must be at most {max:e} in magnitude, got {v:e}"))
    } else {
        Ok(())
    }
}

/// [`within`] for each component of a vector.
pub(crate) fn within3(v: &[f64; 3], max: f64) -> Result<(), String> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(format!("must be finite, got {v:?}"));
    }
    match v.iter().find(|x| x.abs() > max) {
        Some(x) => Err(format!(
            "components must be at most {max:e} in magnitude, got {x:e} in {v:?}"
        )),
        None => Ok(()),
    }
}
