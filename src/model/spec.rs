//! The robot description: the types a model file is made of.
//!
//! A model is a kinematic tree (usually a serial chain) of links, each attached to its parent by a
//! one-degree-of-freedom joint, plus named points fixed on links and the gravity vector.
//!
//! # File format (TOML shown; JSON has the same structure)
//!
//! ```toml
//! name = "two_link"
//! gravity = [0.0, 0.0, -9.81]          # m/s², world frame
//!
//! [[links]]
//! name = "upper"                       # unique; "base" is reserved for the fixed world
//! # parent = "base"                    # optional: default is the previous link (base for the first)
//! [links.joint]
//! type = "revolute"                    # "revolute" (rad) or "prismatic" (m)
//! axis = [1.0, 0.0, 0.0]               # in the joint frame; normalized on load
//! origin = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }  # joint frame in the parent link frame
//! damping = 2.9                        # viscous joint friction D_i, N·m·s/rad (N·s/m), default 0
//! limits = { lower = -3.0, upper = 3.0 }                     # optional, informational
//! motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17,
//!           rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }  # optional
//! [links.inertial]
//! mass = 1.0                           # kg, > 0
//! com = [0.0, 0.0, 0.25]               # centre of mass in the link frame, m
//! inertia = { ixx = 0.0208, iyy = 0.0208, izz = 0.0 }  # about the COM, link axes, kg·m²
//!                                      # (ixy, ixz, iyz default to 0)
//! [[points]]
//! name = "tip"
//! link = "upper"
//! position = [0.0, 0.0, 0.5]           # in the link frame, m
//! ```
//!
//! `origin.rpy` are roll–pitch–yaw angles (rad) as in URDF: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
//! The link frame equals the joint frame moved by the joint: rotated by `q` about `axis` (revolute)
//! or translated by `q·axis` (prismatic).
//!
//! Values are checked while a file is read (so the message carries the line and column) and again
//! when a [`Model`](super::Model) is built from these types in code.

use super::de::de_finite3;
use crate::bounds::{
    MAX_DAMPING, MAX_FRICTION, MAX_GRAVITY, MAX_INDUCTANCE, MAX_INERTIA, MAX_LENGTH,
    MAX_RESISTANCE, MAX_ROTOR_INERTIA, MAX_TORQUE_CONSTANT, within, within3,
};
pub use crate::bounds::{MAX_GEAR_RATIO, MAX_MASS};
use schemars::JsonSchema;
use serde::{Deserialize, Deserializer, Serialize};

/// The joint type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    /// Rotation about the axis; q in rad, q̇ in rad/s, torque in N·m.
    Revolute,
    /// Translation along the axis; q in m, q̇ in m/s, force in N.
    Prismatic,
}

/// Placement of a joint frame in its parent link's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    /// Translation (m), components at most 10³ m (`bounds::MAX_LENGTH`).
    #[serde(default, deserialize_with = "de_length3")]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad), `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    #[serde(default, deserialize_with = "de_finite3")]
    pub rpy: [f64; 3],
}

/// Joint position limits (informational: the dynamics do not enforce them).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit (rad or m), greater than `lower`.
    pub upper: f64,
}

/// A DC motor driving a joint through a gear (paper eqs. (21)–(32)).
///
/// With gear ratio k (motor turns per joint turn) the joint sees the torque constant
/// `K_m = K k`, the reflected rotor inertia `J_m = I_m k²` and the reflected viscous friction
/// `D_m = d_m k²`; the armature obeys `L di/dt = v − R i − K_m q̇`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DcMotor {
    /// Torque constant K (N·m/A), equal to the back-EMF constant (V·s/rad), in (0, 10³]
    /// (`bounds::MAX_TORQUE_CONSTANT`).
    #[serde(deserialize_with = "de_torque_constant")]
    pub torque_constant: f64,
    /// Armature resistance R (Ω), in (0, 10⁶] (`bounds::MAX_RESISTANCE`).
    #[serde(deserialize_with = "de_resistance")]
    pub resistance: f64,
    /// Armature inductance L (H), in [0, 10³] (`bounds::MAX_INDUCTANCE`;
    /// voltage drive needs > 0).
    #[serde(deserialize_with = "de_inductance")]
    pub inductance: f64,
    /// Rotor inertia I_m (kg·m²), in [0, 10³] (`bounds::MAX_ROTOR_INERTIA`).
    #[serde(deserialize_with = "de_rotor_inertia")]
    pub rotor_inertia: f64,
    /// Gear ratio k (motor side / joint side), in (0, 10⁴] (`bounds::MAX_GEAR_RATIO`).
    #[serde(deserialize_with = "de_gear_ratio")]
    pub gear_ratio: f64,
    /// Viscous friction of the motor and gear d_m on the motor side (N·m·s/rad), in [0, 10⁹]
    /// (`bounds::MAX_DAMPING`).
    #[serde(default, deserialize_with = "de_damping")]
    pub gear_damping: f64,
    /// Optional saturation of the terminal voltage |v| ≤ limit (V).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_limit"
    )]
    pub voltage_limit: Option<f64>,
    /// Optional saturation of the armature current |i| ≤ limit (A).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_limit"
    )]
    pub current_limit: Option<f64>,
}

impl DcMotor {
    /// Joint-side torque constant `K_m = K k` (N·m/A).
    pub fn joint_torque_constant(&self) -> f64 {
        self.torque_constant * self.gear_ratio
    }

    /// Reflected rotor inertia `J_m = I_m k²` (kg·m²), added to the mass-matrix diagonal.
    pub fn armature(&self) -> f64 {
        self.rotor_inertia * self.gear_ratio * self.gear_ratio
    }

    /// Reflected viscous friction `D_m = d_m k²` (N·m·s/rad).
    pub fn reflected_damping(&self) -> f64 {
        self.gear_damping * self.gear_ratio * self.gear_ratio
    }

    /// Checks the constants; `Err((field, reason))` names the first bad one.
    pub(crate) fn check(&self) -> Result<(), (String, String)> {
        let fields = [
            (
                "torque_constant",
                at_most(self.torque_constant, MAX_TORQUE_CONSTANT),
            ),
            ("resistance", at_most(self.resistance, MAX_RESISTANCE)),
            ("inductance", bounded(self.inductance, MAX_INDUCTANCE)),
            (
                "rotor_inertia",
                bounded(self.rotor_inertia, MAX_ROTOR_INERTIA),
            ),
            ("gear_ratio", at_most(self.gear_ratio, MAX_GEAR_RATIO)),
            ("gear_damping", bounded(self.gear_damping, MAX_DAMPING)),
            ("voltage_limit", limit(&self.voltage_limit)),
            ("current_limit", limit(&self.current_limit)),
        ];
        for (name, check) in fields {
            check.map_err(|r| (name.to_string(), r))?;
        }
        Ok(())
    }
}

/// A joint: type, axis, placement in the parent, damping, limits and motor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// Revolute or prismatic.
    #[serde(rename = "type")]
    pub kind: JointType,
    /// Axis in the joint frame (any non-zero length; normalized when the model is built).
    #[serde(deserialize_with = "de_axis")]
    pub axis: [f64; 3],
    /// Joint frame in the parent link's frame.
    #[serde(default)]
    pub origin: Origin,
    /// Viscous joint friction D_i (N·m·s/rad or N·s/m), in [0, 10⁹]
    /// (`bounds::MAX_DAMPING`).
    #[serde(default, deserialize_with = "de_damping")]
    pub damping: f64,
    /// Optional position limits.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_limits"
    )]
    pub limits: Option<Limits>,
    /// Optional DC motor driving this joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<DcMotor>,
    /// Coulomb joint friction (N·m or N), ≥ 0, as URDF's `<dynamics friction>`. Informational:
    /// the dynamics do not apply it yet.
    #[serde(
        default,
        skip_serializing_if = "is_zero",
        deserialize_with = "de_friction"
    )]
    pub friction: f64,
    /// Optional speed limit |q̇| ≤ limit (rad/s or m/s), as URDF's `<limit velocity>`.
    /// Informational.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_limit"
    )]
    pub velocity_limit: Option<f64>,
    /// Optional effort limit |τ| ≤ limit (N·m or N), as URDF's `<limit effort>`. Informational.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_limit"
    )]
    pub effort_limit: Option<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Joint {
    /// A revolute joint about `axis` placed at `xyz` (no rotation) in the parent, no damping.
    pub fn revolute(axis: [f64; 3], xyz: [f64; 3]) -> Self {
        Joint {
            kind: JointType::Revolute,
            axis,
            origin: Origin { xyz, rpy: [0.0; 3] },
            damping: 0.0,
            limits: None,
            motor: None,
            friction: 0.0,
            velocity_limit: None,
            effort_limit: None,
        }
    }

    /// A prismatic joint along `axis` placed at `xyz` (no rotation) in the parent, no damping.
    pub fn prismatic(axis: [f64; 3], xyz: [f64; 3]) -> Self {
        Joint {
            kind: JointType::Prismatic,
            ..Joint::revolute(axis, xyz)
        }
    }

    pub(crate) fn check(&self) -> Result<(), (String, String)> {
        let at = |f: &'static str| move |r: String| (f.to_string(), r);
        axis(&self.axis).map_err(at("axis"))?;
        within3(&self.origin.xyz, MAX_LENGTH).map_err(at("origin.xyz"))?;
        finite3(&self.origin.rpy).map_err(at("origin.rpy"))?;
        bounded(self.damping, MAX_DAMPING).map_err(at("damping"))?;
        limits(&self.limits).map_err(at("limits"))?;
        bounded(self.friction, MAX_FRICTION).map_err(at("friction"))?;
        limit(&self.velocity_limit).map_err(at("velocity_limit"))?;
        limit(&self.effort_limit).map_err(at("effort_limit"))?;
        if let Some(m) = &self.motor {
            m.check().map_err(|(f, r)| (format!("motor.{f}"), r))?;
        }
        Ok(())
    }
}

/// The six independent entries of a symmetric 3×3 inertia tensor about the centre of mass,
/// in the link frame (kg·m²). `ixy` etc. are the tensor's off-diagonal entries (not their negatives).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Inertia {
    /// I_xx.
    pub ixx: f64,
    /// I_yy.
    pub iyy: f64,
    /// I_zz.
    pub izz: f64,
    /// I_xy.
    #[serde(default)]
    pub ixy: f64,
    /// I_xz.
    #[serde(default)]
    pub ixz: f64,
    /// I_yz.
    #[serde(default)]
    pub iyz: f64,
}

impl Inertia {
    /// The tensor as a symmetric matrix.
    pub fn matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.ixx, self.ixy, self.ixz, self.ixy, self.iyy, self.iyz, self.ixz, self.iyz,
            self.izz,
        )
    }

    /// The tensor from a matrix: its diagonal and upper triangle (`m` is taken as symmetric).
    pub fn from_matrix(m: &nalgebra::Matrix3<f64>) -> Self {
        Inertia {
            ixx: m[(0, 0)],
            iyy: m[(1, 1)],
            izz: m[(2, 2)],
            ixy: m[(0, 1)],
            ixz: m[(0, 2)],
            iyz: m[(1, 2)],
        }
    }

    /// Diagonal inertia.
    pub fn diagonal(ixx: f64, iyy: f64, izz: f64) -> Self {
        Inertia {
            ixx,
            iyy,
            izz,
            ..Default::default()
        }
    }
}

/// Mass properties of a link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Inertial {
    /// Mass (kg), in (0, 10⁶] kg (`bounds::MAX_MASS`), or 0 on a link that carries links with
    /// mass (its joint then moves only them; accepted with a warning, `Model::warnings`, unless
    /// the mass matrix is singular).
    #[serde(deserialize_with = "de_mass")]
    pub mass: f64,
    /// Centre of mass in the link frame (m), components at most 10³ m
    /// (`bounds::MAX_LENGTH`).
    #[serde(deserialize_with = "de_length3")]
    pub com: [f64; 3],
    /// Inertia about the centre of mass, link axes (kg·m²): symmetric positive semi-definite and
    /// satisfying the triangle inequality of principal moments, entries at most 10⁹ kg·m²
    /// (`bounds::MAX_INERTIA`).
    #[serde(deserialize_with = "de_inertia")]
    pub inertia: Inertia,
}

impl Inertial {
    pub(crate) fn check(&self) -> Result<(), (String, String)> {
        let at = |f: &'static str| move |r: String| (f.to_string(), r);
        mass(self.mass).map_err(at("mass"))?;
        within3(&self.com, MAX_LENGTH).map_err(at("com"))?;
        inertia(&self.inertia).map_err(at("inertia"))?;
        Ok(())
    }
}

/// A link: its name, its parent, the joint that carries it and its mass properties.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// Unique name (not `"base"`).
    pub name: String,
    /// Parent link name, `"base"` for the fixed world; `None` means the previous link
    /// (the base for the first link), i.e. a serial chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// The joint between the parent and this link.
    pub joint: Joint,
    /// Mass properties.
    pub inertial: Inertial,
}

/// A named point fixed on a link (an elbow, a hand, a contact point).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Unique name.
    pub name: String,
    /// The link it is fixed on.
    pub link: String,
    /// Position in the link frame (m), components at most 10³ m
    /// (`bounds::MAX_LENGTH`).
    #[serde(deserialize_with = "de_length3")]
    pub position: [f64; 3],
}

/// The serialized form of a [`Model`](super::Model): exactly what a model file holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// A name for the robot.
    #[serde(default)]
    pub name: String,
    /// Gravity acceleration in the world frame (m/s²), components at most 10³ m/s²
    /// (`bounds::MAX_GRAVITY`).
    #[serde(default = "default_gravity", deserialize_with = "de_gravity3")]
    pub gravity: [f64; 3],
    /// Links, parents before children.
    pub links: Vec<Link>,
    /// Named points.
    #[serde(default)]
    pub points: Vec<Point>,
    /// Collision candidates: simple shapes fixed on links (see [`Collision`]), checked against a
    /// scenario's obstacles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub collisions: Vec<Collision>,
}

/// Standard gravity along −z, 9.81 m/s².
pub fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

// Checks shared by `Model::new` and the file readers. Each returns the reason a value is bad.

fn positive(v: f64) -> Result<(), String> {
    if !v.is_finite() {
        Err(format!("must be finite, got {v}"))
    } else if v <= 0.0 {
        Err(format!("must be positive, got {v}"))
    } else {
        Ok(())
    }
}

fn at_most(v: f64, max: f64) -> Result<(), String> {
    positive(v)?;
    if v > max {
        Err(format!("must be at most {max:e}, got {v:e}"))
    } else {
        Ok(())
    }
}

/// A link mass: positive and at most [`MAX_MASS`], or 0 (a massless link, which
/// [`Model::new`](super::Model::new) accepts only when it carries links with mass).
fn mass(v: f64) -> Result<(), String> {
    if v == 0.0 {
        return Ok(());
    }
    at_most(v, MAX_MASS).map_err(|r| match v.is_finite() && v < 0.0 {
        true => format!("must be positive (or 0 on a link that carries links with mass), got {v}"),
        false => r,
    })
}

/// Non-negative and at most `max`.
fn bounded(v: f64, max: f64) -> Result<(), String> {
    nonnegative(v)?;
    within(v, max)
}

fn nonnegative(v: f64) -> Result<(), String> {
    if !v.is_finite() {
        Err(format!("must be finite, got {v}"))
    } else if v < 0.0 {
        Err(format!("must not be negative, got {v}"))
    } else {
        Ok(())
    }
}

fn limit(v: &Option<f64>) -> Result<(), String> {
    v.map_or(Ok(()), positive)
}

pub(crate) fn finite3(v: &[f64; 3]) -> Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("must be finite, got {v:?}"))
    }
}

fn axis(v: &[f64; 3]) -> Result<(), String> {
    finite3(v)?;
    if v.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-12 {
        return Err(format!("must be non-zero, got {v:?}"));
    }
    Ok(())
}

fn limits(l: &Option<Limits>) -> Result<(), String> {
    let Some(l) = l else { return Ok(()) };
    if !l.lower.is_finite() || !l.upper.is_finite() {
        return Err(format!("must be finite, got {l:?}"));
    }
    if l.lower >= l.upper {
        return Err(format!(
            "lower ({}) must be below upper ({})",
            l.lower, l.upper
        ));
    }
    Ok(())
}

fn inertia(i: &Inertia) -> Result<(), String> {
    let entries = [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz];
    if entries.iter().any(|x| !x.is_finite()) {
        return Err(format!("must be finite, got {i:?}"));
    }
    if let Some(x) = entries.iter().find(|x| x.abs() > MAX_INERTIA) {
        return Err(format!(
            "entries must be at most {MAX_INERTIA:e} kg·m² in magnitude, got {x:e}"
        ));
    }
    let m = i.matrix();
    let tol = 1e-9 * m.abs().max().max(f64::MIN_POSITIVE);
    let mut ev = nalgebra::SymmetricEigen::new(m).eigenvalues;
    ev.as_mut_slice().sort_by(|a, b| a.total_cmp(b));
    if ev[0] < -tol {
        return Err(format!(
            "must be positive semi-definite; principal moments are {:.6e}, {:.6e}, {:.6e} kg·m²",
            ev[0], ev[1], ev[2]
        ));
    }
    if ev[0] + ev[1] < ev[2] - tol {
        return Err(format!(
            "principal moments {:.6e}, {:.6e}, {:.6e} kg·m² break the triangle inequality \
             (the two smaller must sum to at least the largest)",
            ev[0], ev[1], ev[2]
        ));
    }
    Ok(())
}

/// Defines a serde `deserialize_with` function that applies a check, so that a file reader
/// reports a bad value at its own line and column.
macro_rules! checked {
    ($name:ident, $ty:ty, $check:expr) => {
        fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<$ty, D::Error> {
            let v = <$ty>::deserialize(d)?;
            ($check)(&v).map_err(serde::de::Error::custom)?;
            Ok(v)
        }
    };
}

checked!(de_torque_constant, f64, |v: &f64| at_most(
    *v,
    MAX_TORQUE_CONSTANT
));
checked!(de_resistance, f64, |v: &f64| at_most(*v, MAX_RESISTANCE));
checked!(de_inductance, f64, |v: &f64| bounded(*v, MAX_INDUCTANCE));
checked!(de_rotor_inertia, f64, |v: &f64| bounded(
    *v,
    MAX_ROTOR_INERTIA
));
checked!(de_damping, f64, |v: &f64| bounded(*v, MAX_DAMPING));
checked!(de_mass, f64, |v: &f64| mass(*v));
checked!(de_gear_ratio, f64, |v: &f64| at_most(*v, MAX_GEAR_RATIO));
checked!(de_limit, Option<f64>, limit);
checked!(de_friction, f64, |v: &f64| bounded(*v, MAX_FRICTION));
checked!(de_radius, f64, |v: &f64| bounded(*v, MAX_LENGTH));

fn de_length3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = de_finite3(d)?;
    within3(&v, MAX_LENGTH).map_err(serde::de::Error::custom)?;
    Ok(v)
}

fn de_gravity3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = de_finite3(d)?;
    within3(&v, MAX_GRAVITY).map_err(serde::de::Error::custom)?;
    Ok(v)
}

fn de_axis<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = super::de::de_finite3(d)?;
    axis(&v).map_err(serde::de::Error::custom)?;
    Ok(v)
}
checked!(de_limits, Option<Limits>, limits);
checked!(de_inertia, Inertia, inertia);

/// A collision shape, in the frame of the link it is fixed on (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    /// A ball: the points within `radius` of `center`. `radius` ≥ 0 (0: a point).
    Sphere {
        /// Centre (m).
        #[serde(deserialize_with = "de_length3")]
        center: [f64; 3],
        /// Radius (m), ≥ 0.
        #[serde(deserialize_with = "de_radius")]
        radius: f64,
    },
    /// A capsule: the points within `radius` of the segment from `a` to `b` (`a ≠ b`).
    Capsule {
        /// One end of the axis (m).
        #[serde(deserialize_with = "de_length3")]
        a: [f64; 3],
        /// The other end of the axis (m).
        #[serde(deserialize_with = "de_length3")]
        b: [f64; 3],
        /// Radius (m), ≥ 0.
        #[serde(deserialize_with = "de_radius")]
        radius: f64,
    },
}

impl Shape {
    /// Checks the shape; `Err((field, reason))` names the first bad value.
    pub(crate) fn check(&self) -> Result<(), (String, String)> {
        let at = |f: &'static str| move |r: String| (f.to_string(), r);
        match self {
            Shape::Sphere { center, radius } => {
                within3(center, MAX_LENGTH).map_err(at("center"))?;
                bounded(*radius, MAX_LENGTH).map_err(at("radius"))?;
            }
            Shape::Capsule { a, b, radius } => {
                within3(a, MAX_LENGTH).map_err(at("a"))?;
                within3(b, MAX_LENGTH).map_err(at("b"))?;
                bounded(*radius, MAX_LENGTH).map_err(at("radius"))?;
                let length = (0..3).map(|k| (b[k] - a[k]).powi(2)).sum::<f64>().sqrt();
                if !(length > 0.0) {
                    return Err((
                        "b".into(),
                        format!("capsule length must be positive, a = b = {a:?}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A collision candidate: a [`Shape`] fixed on a link (or on `"base"`, the fixed world).
///
/// ```toml
/// [[collisions]]
/// name = "wrist"                       # optional; names the contacts ("wrist/table")
/// link = "link3"
/// shape = { type = "sphere", center = [0.0, 0.0, 0.5], radius = 0.0 }
/// ```
///
/// A scenario's `[[obstacles]]` are checked against every candidate (see
/// [`contact::collision`](crate::contact::collision)): a sphere is the point contact of its
/// centre on the obstacle offset by the radius; a capsule becomes its two end spheres
/// (`name.a`, `name.b`). Shapes on `"base"` never move and are not candidates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Collision {
    /// Name of the candidate (unique among the collisions); `"<link>[<k>]"` (the link's k-th
    /// collision) when empty.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// The link it is fixed on, or `"base"`.
    pub link: String,
    /// The shape, in that link's frame.
    pub shape: Shape,
}
