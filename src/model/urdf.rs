//! Loading a robot from URDF ([`Model::from_urdf`]), completed by an optional TOML overlay
//! ([`UrdfOverlay`]: motors, extra points, locked joints).
//!
//! # Mapping (as Pinocchio's `buildModelFromUrdf`)
//!
//! - The root link (the one link that is no joint's child) is the fixed world, `"base"`.
//! - Each `revolute`, `continuous` (a revolute joint without limits, q ∈ ℝ) or `prismatic` joint
//!   gives one link of the [`ModelSpec`], named after the URDF child link, with the joint frame
//!   `origin` (xyz + rpy, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`) in the parent's frame and `axis`
//!   (default x, normalized) in the joint frame.
//! - `fixed` joints are merged: the child's frame is fixed in its parent body's frame
//!   `X_body←child = X_body←parent · X_origin`, its inertia is added to the body's (about the
//!   joint frame origin: `m = Σ m_k`, `c = Σ m_k c_k / m`, `I_c = Σ [R_k I_k R_kᵀ +
//!   m_k (|d_k|² 1 − d_k d_kᵀ)]`, `d_k = c_k − c`) and its children hang from the body.
//! - Joint order: depth first from the root, the children of a link in the order of their
//!   joint names (urdfdom keeps joints in a name-sorted map, so this is Pinocchio's order).
//!   Link `i` of the model is moved by the URDF joint whose child it is.
//! - `<inertial>`: `origin` (xyz + rpy) gives the centre of mass and the axes of `<inertia>`
//!   (full tensor, all six entries required); it is rotated into the link frame.
//! - `<limit lower upper velocity effort>` → [`Joint::limits`] (when `lower < upper`),
//!   [`Joint::velocity_limit`], [`Joint::effort_limit`] (when positive);
//!   `<dynamics damping friction>` → [`Joint::damping`], [`Joint::friction`].
//! - Every URDF link that is not fixed to the root becomes a named point at its frame origin
//!   (links merged by fixed joints included, e.g. the Panda's `panda_hand_tcp`).
//! - `<collision>` geometry becomes [`Collision`] candidates in the body's frame: a sphere as
//!   itself; a cylinder (and urdfdom's capsule) of radius r and length l along its z axis as the
//!   capsule with the same axis segment and radius (a cylinder is over-approximated by its
//!   hemispherical caps, at most r beyond each end); a box of size (a, b, c) as its bounding
//!   sphere of radius √(a² + b² + c²)/2 at its centre; a `<mesh filename scale>` as the
//!   bounding sphere of its vertices (Ritter's algorithm: every vertex inside, not the minimal
//!   sphere; `scale` applied per axis, then the collision origin; see [`mesh`]
//!   for the formats, STL, OBJ and COLLADA, and where `package://` files are looked for).
//!   A mesh file that cannot be found or read is an [`Error::InvalidUrdf`] naming the link,
//!   the file and the line, unless the overlay says `meshes = "skip"` (no mesh is read).
//!   Spheres over-approximate: an elongated link's sphere reaches well beyond its surface, so
//!   hand-made capsules (a [`ModelSpec`]'s `collisions`) fit arms braced near a surface
//!   better. Shapes on links fixed to the root are kept on `"base"`.
//!
//! # Not supported (typed errors naming the element and its line)
//!
//! `floating` and `planar` joints, `<mimic>` joints (unless the overlay says
//! `mimic = "independent"`, Pinocchio's default, or locks them), closed loops (a link that is
//! the child of two joints, or a cycle), several root links, duplicate link or joint names,
//! a joint whose parent or child link is missing, a negative mass, an inertia that is not
//! positive semi-definite, a missing `<inertia>` entry, a zero axis, a value that is not a
//! finite number. A massless link is fine when it is fixed to its parent (e.g. the Panda's
//! `panda_link8`). A massless body moved by a joint (after merging) becomes a link of mass 0,
//! which [`Model::new`] refuses when it carries no link with mass (a massless leaf makes the
//! mass matrix singular) or when the mass matrix is singular, and otherwise accepts with a
//! warning in [`Model::warnings`].
//!
//! The tree is walked with an explicit stack (no recursion), so a chain of 10⁴ links loads.
//!
//! # Overlay (TOML)
//!
//! ```toml
//! urdf = "panda.urdf"           # optional: the URDF, relative to this file (Model::from_file)
//! name = "panda"                # optional: replaces the robot's name
//! gravity = [0.0, 0.0, -9.81]   # optional
//! mimic = "independent"         # "error" (default) or "independent": own coordinate
//! lock = ["panda_finger_joint1", "panda_finger_joint2"]  # joints fixed at q = 0
//! [motors.panda_joint1]         # by URDF joint name, a DcMotor
//! torque_constant = 0.1
//! resistance = 1.0
//! inductance = 0.001
//! rotor_inertia = 1e-5
//! gear_ratio = 100.0
//! meshes = "spheres"            # <mesh> collisions: "spheres" (default) or "skip"
//! package_dirs = ["../share"]   # searched first for package://NAME/… (holding NAME/)
//! [[points]]                    # extra named points, on any URDF link (merged ones too)
//! name = "forearm_pad"
//! link = "panda_link5"
//! position = [0.0, 0.08, -0.1]  # in that link's frame, m
//! ```
//!
//! A scenario references a URDF model by path: `model = "arm.urdf"` or, with an overlay,
//! `model = "arm.overlay.toml"` (a file name ending in `.overlay.toml` is read as an overlay
//! whose `urdf` key names the URDF).

use super::de::de_finite3;
use super::mesh;
use super::spec::{
    Collision, DcMotor, Inertia, Inertial, Joint, JointType, Limits, Link, ModelSpec, Origin,
    Point, Shape, default_gravity,
};
use super::{Format, Model, parse, read_text};
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Rotation3, Vector3};
use roxmltree::{Document, Node};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// What to do with a URDF `<mimic>` joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum MimicPolicy {
    /// Refuse it ([`Error::UnsupportedUrdf`]).
    #[default]
    Error,
    /// Give it its own coordinate, ignoring the coupling (Pinocchio's default).
    Independent,
}

/// What to do with URDF `<mesh>` collision geometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum MeshPolicy {
    /// Read each mesh file and make its bounding sphere (see [`mesh`]); a file
    /// that cannot be found or read is an [`Error::InvalidUrdf`].
    #[default]
    Spheres,
    /// Skip meshes (no file is read): e.g. when the overlay's points or hand-made shapes
    /// stand for them, or the mesh files are not installed.
    Skip,
}

/// What a URDF does not say: motors, extra points, joints to lock (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UrdfOverlay {
    /// The URDF file, relative to the overlay file (used by [`Model::from_file`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// Replaces the robot's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Gravity in the world frame (m/s²); default `[0, 0, −9.81]`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_gravity"
    )]
    pub gravity: Option<[f64; 3]>,
    /// `<mimic>` joints: an error (default) or independent coordinates.
    #[serde(default)]
    pub mimic: MimicPolicy,
    /// Joints (by URDF name) fixed at q = 0 and merged like fixed joints.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lock: Vec<String>,
    /// Motors by URDF joint name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub motors: BTreeMap<String, DcMotor>,
    /// Extra named points; `link` is any URDF link, `position` in its frame.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<Point>,
    /// `<mesh>` collision geometry: bounding spheres (default) or skipped.
    #[serde(default)]
    pub meshes: MeshPolicy,
    /// Folders searched first for `package://NAME/…` mesh files, as `DIR/NAME/…` (see
    /// [`mesh`] for the whole search). Relative folders are relative to the
    /// overlay file when it is read with [`UrdfOverlay::from_file`], else to the working
    /// directory.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub package_dirs: Vec<String>,
    /// Whether the URDF's own `<collision>` geometry becomes candidates (default true);
    /// false to use only the overlay's `collisions`.
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub urdf_collisions: bool,
    /// Extra collision candidates; `link` is any URDF link (merged ones too), the shape in
    /// its frame.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub collisions: Vec<Collision>,
}

fn yes() -> bool {
    true
}

fn is_yes(b: &bool) -> bool {
    *b
}

impl Default for UrdfOverlay {
    fn default() -> Self {
        UrdfOverlay {
            urdf: None,
            name: None,
            gravity: None,
            mimic: MimicPolicy::default(),
            lock: Vec::new(),
            motors: BTreeMap::new(),
            points: Vec::new(),
            meshes: MeshPolicy::default(),
            package_dirs: Vec::new(),
            urdf_collisions: true,
            collisions: Vec::new(),
        }
    }
}

fn de_gravity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
    de_finite3(d).map(Some)
}

impl UrdfOverlay {
    /// Reads an overlay from a TOML document.
    ///
    /// # Errors
    /// [`Error::Parse`] with line and column.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        parse("URDF overlay", "<string>", text, Format::Toml)
    }

    /// Reads an overlay file (TOML).
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::Parse`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read_text(path)?;
        let mut overlay: Self = parse(
            "URDF overlay",
            &path.display().to_string(),
            &text,
            Format::Toml,
        )?;
        // `package_dirs` relative to the overlay's folder.
        let dir = path.parent().unwrap_or(Path::new(""));
        for d in &mut overlay.package_dirs {
            if Path::new(d.as_str()).is_relative() {
                *d = dir.join(d.as_str()).display().to_string();
            }
        }
        Ok(overlay)
    }
}

impl Model {
    /// Reads a robot from a URDF file (see [`model::urdf`](crate::model::urdf) for the mapping).
    ///
    /// # Errors
    /// [`Error::Io`]; [`Error::Parse`] (what = `"URDF"`) for malformed XML, with line and
    /// column; [`Error::UnsupportedUrdf`] and [`Error::InvalidUrdf`] naming the element and its
    /// line.
    pub fn from_urdf(path: impl AsRef<Path>) -> Result<Model> {
        Self::from_urdf_with(path, &UrdfOverlay::default())
    }

    /// Reads a robot from a URDF file completed by an overlay.
    ///
    /// # Errors
    /// As [`Model::from_urdf`]; [`Error::InvalidUrdf`] for an overlay that names an unknown joint
    /// or link.
    pub fn from_urdf_with(path: impl AsRef<Path>, overlay: &UrdfOverlay) -> Result<Model> {
        let path = path.as_ref();
        let text = read_text(path)?;
        urdf_model(&text, &path.display().to_string(), path.parent(), overlay)
    }

    /// Reads a robot from a URDF document.
    ///
    /// # Errors
    /// As [`Model::from_urdf`].
    pub fn from_urdf_str(text: &str) -> Result<Model> {
        urdf_model(text, "<string>", None, &UrdfOverlay::default())
    }

    /// Reads a robot from a URDF document completed by an overlay.
    ///
    /// # Errors
    /// As [`Model::from_urdf_with`].
    pub fn from_urdf_str_with(text: &str, overlay: &UrdfOverlay) -> Result<Model> {
        urdf_model(text, "<string>", None, overlay)
    }

    /// Reads an overlay file and the URDF its `urdf` key names (relative to the overlay).
    ///
    /// # Errors
    /// As [`UrdfOverlay::from_file`] and [`Model::from_urdf_with`]; [`Error::InvalidParameter`]
    /// when the overlay has no `urdf` key.
    pub fn from_urdf_overlay(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let overlay = UrdfOverlay::from_file(path)?;
        let Some(urdf) = &overlay.urdf else {
            return Err(Error::invalid_parameter(
                "URDF overlay",
                format!("{} has no `urdf` key naming the URDF file", path.display()),
            ));
        };
        let urdf = path
            .parent()
            .unwrap_or(Path::new(""))
            .join(expand_env(urdf)?);
        Self::from_urdf_with(urdf, &overlay)
    }
}

/// Replaces a leading `${NAME}` of an overlay's `urdf` path by the environment variable NAME,
/// so that an overlay can name a URDF installed outside the repository (e.g.
/// `${BRACING_ROBOT_DATA}/panda_description/urdf/panda.urdf`; that one variable falls back to
/// [`robot_data_dir`](super::robot_data_dir) when it is unset).
fn expand_env(path: &str) -> Result<String> {
    let Some(rest) = path.strip_prefix("${") else {
        return Ok(path.to_string());
    };
    let Some((name, tail)) = rest.split_once('}') else {
        return Err(Error::invalid_parameter(
            "URDF overlay.urdf",
            format!("unclosed `${{` in {path:?}"),
        ));
    };
    match std::env::var(name) {
        Ok(v) if !v.is_empty() => Ok(format!("{v}{tail}")),
        _ if name == super::robot_data::ROBOT_DATA_VAR => match super::robot_data_dir() {
            Some(dir) => Ok(format!("{}{tail}", dir.display())),
            None => Err(Error::invalid_parameter(
                "URDF overlay.urdf",
                format!(
                    "{path:?} names example-robot-data's robots folder, but {}",
                    super::robot_data::looked_for()
                ),
            )),
        },
        _ => Err(Error::invalid_parameter(
            "URDF overlay.urdf",
            format!("{path:?} needs the environment variable {name}, which is not set"),
        )),
    }
}

/// A rigid transform (rotation, translation): a frame in its parent's frame.
#[derive(Clone, Copy)]
struct Frame {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Frame {
    const IDENTITY: Frame = Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };
    fn then(&self, child: &Frame) -> Frame {
        Frame {
            r: self.r * child.r,
            p: self.p + self.r * child.p,
        }
    }
    fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.p + self.r * x
    }
    /// A collision shape given in this frame, in the parent's frame.
    fn place(&self, shape: &Shape) -> Shape {
        let at = |x: &[f64; 3]| -> [f64; 3] { self.apply(&(*x).into()).into() };
        match shape {
            Shape::Sphere { center, radius } => Shape::Sphere {
                center: at(center),
                radius: *radius,
            },
            Shape::Capsule { a, b, radius } => Shape::Capsule {
                a: at(a),
                b: at(b),
                radius: *radius,
            },
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

struct UJoint<'a, 'i> {
    node: Node<'a, 'i>,
    name: &'a str,
    kind: Kind,
    parent: usize,
    child: usize,
    origin: Frame,
    /// `origin`'s rpy as written (kept when the joint hangs from a link's own frame: converting
    /// a rotation back to rpy loses digits near pitch = ±π/2).
    rpy: [f64; 3],
    axis: Vector3<f64>,
    limits: Option<Limits>,
    velocity: Option<f64>,
    effort: Option<f64>,
    damping: f64,
    friction: f64,
}

/// Mass, first moment and inertia about the body origin, summed over merged links.
#[derive(Clone, Copy)]
struct MassSum {
    m: f64,
    h: Vector3<f64>,
    i_o: Matrix3<f64>,
}

fn parallel(m: f64, c: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m
}

/// Reads URDF text with line numbers for the errors.
struct Reader<'a> {
    doc: &'a Document<'a>,
    source: &'a str,
    meshes: Meshes<'a>,
}

/// How `<mesh>` files are found and read, with the vertices of each file read once.
struct Meshes<'a> {
    policy: MeshPolicy,
    urdf_dir: Option<&'a Path>,
    package_dirs: Vec<PathBuf>,
    read: RefCell<HashMap<PathBuf, Vec<[f64; 3]>>>,
}

impl<'a> Reader<'a> {
    fn line(&self, node: Node) -> Option<usize> {
        Some(self.doc.text_pos_at(node.range().start).row as usize)
    }

    /// `<tag name="…">`, then ` of <link name="…">` for an element inside a link or joint.
    fn describe(&self, node: Node) -> String {
        let one = |n: Node| match n.attribute("name") {
            Some(name) => format!("<{} name=\"{name}\">", n.tag_name().name()),
            None => format!("<{}>", n.tag_name().name()),
        };
        let mut s = one(node);
        if !matches!(node.tag_name().name(), "link" | "joint" | "robot") {
            if let Some(owner) = node
                .ancestors()
                .find(|a| matches!(a.tag_name().name(), "link" | "joint"))
            {
                s = format!("{s} of {}", one(owner));
            }
        }
        s
    }

    fn invalid(&self, node: Node, reason: impl Into<String>) -> Error {
        Error::InvalidUrdf {
            source_name: self.source.to_string(),
            line: self.line(node),
            element: self.describe(node),
            reason: reason.into(),
        }
    }

    fn unsupported(&self, node: Node, reason: impl Into<String>) -> Error {
        Error::UnsupportedUrdf {
            source_name: self.source.to_string(),
            line: self.line(node),
            element: self.describe(node),
            reason: reason.into(),
        }
    }

    fn name(&self, node: Node<'a, 'a>) -> Result<&'a str> {
        match node.attribute("name") {
            Some(n) if !n.trim().is_empty() => Ok(n),
            _ => Err(self.invalid(node, "needs a non-empty `name` attribute")),
        }
    }

    fn floats<const N: usize>(
        &self,
        node: Node,
        attr: &str,
        default: Option<[f64; N]>,
    ) -> Result<[f64; N]> {
        let Some(text) = node.attribute(attr) else {
            return default
                .ok_or_else(|| self.invalid(node, format!("missing attribute `{attr}`")));
        };
        let mut out = [0.0; N];
        let mut count = 0;
        for word in text.split_whitespace() {
            let v: f64 = word
                .parse()
                .map_err(|_| self.invalid(node, format!("`{attr}`: {word:?} is not a number")))?;
            if !v.is_finite() {
                return Err(self.invalid(node, format!("`{attr}` must be finite, got {word}")));
            }
            if count < N {
                out[count] = v;
            }
            count += 1;
        }
        if count != N {
            return Err(self.invalid(
                node,
                format!("`{attr}` needs {N} numbers, got {count} ({text:?})"),
            ));
        }
        Ok(out)
    }

    fn float(&self, node: Node, attr: &str, default: Option<f64>) -> Result<f64> {
        self.floats::<1>(node, attr, default.map(|d| [d]))
            .map(|v| v[0])
    }

    fn origin(&self, parent: Node) -> Result<Frame> {
        self.origin_rpy(parent).map(|(f, _)| f)
    }

    /// The `<origin>` child as a frame, and its rpy as written.
    fn origin_rpy(&self, parent: Node) -> Result<(Frame, [f64; 3])> {
        let Some(o) = child(parent, "origin") else {
            return Ok((Frame::IDENTITY, [0.0; 3]));
        };
        let xyz = self.floats(o, "xyz", Some([0.0; 3]))?;
        let rpy = self.floats(o, "rpy", Some([0.0; 3]))?;
        let frame = Frame {
            r: *Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix(),
            p: Vector3::from(xyz),
        };
        Ok((frame, rpy))
    }

    /// The link's `<inertial>` in its own frame, as a [`MassSum`] about the link origin.
    fn inertial(&self, link: Node) -> Result<Option<MassSum>> {
        let Some(inertial) = child(link, "inertial") else {
            return Ok(None);
        };
        let frame = self.origin(inertial)?;
        let mass_node = child(inertial, "mass")
            .ok_or_else(|| self.invalid(inertial, "missing <mass value=…>"))?;
        let m = self.float(mass_node, "value", None)?;
        if m < 0.0 {
            return Err(self.invalid(mass_node, format!("negative mass {m} kg")));
        }
        let t = child(inertial, "inertia")
            .ok_or_else(|| self.invalid(inertial, "missing <inertia ixx ixy ixz iyy iyz izz>"))?;
        let e = |a: &str| self.float(t, a, None);
        let (ixx, ixy, ixz, iyy, iyz, izz) = (
            e("ixx")?,
            e("ixy")?,
            e("ixz")?,
            e("iyy")?,
            e("iyz")?,
            e("izz")?,
        );
        let local = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let tol = 1e-9 * local.abs().max().max(f64::MIN_POSITIVE);
        let ev = nalgebra::SymmetricEigen::new(local).eigenvalues;
        if ev.min() < -tol {
            return Err(self.invalid(
                t,
                format!(
                    "the inertia is not positive semi-definite (principal moments {:.6e}, \
                     {:.6e}, {:.6e} kg·m²)",
                    ev[0], ev[1], ev[2]
                ),
            ));
        }
        let c = frame.p;
        Ok(Some(MassSum {
            m,
            h: c * m,
            i_o: frame.r * local * frame.r.transpose() + parallel(m, &c),
        }))
    }

    /// The link's collision shapes in its own frame.
    fn collisions(&self, link: Node) -> Result<Vec<Shape>> {
        let mut out = Vec::new();
        for col in link.children().filter(|n| n.has_tag_name("collision")) {
            let frame = self.origin(col)?;
            let Some(geom) =
                child(col, "geometry").and_then(|g| g.children().find(Node::is_element))
            else {
                continue;
            };
            let nonneg = |v: f64, what: &str| {
                if v < 0.0 {
                    Err(self.invalid(geom, format!("negative {what} {v}")))
                } else {
                    Ok(v)
                }
            };
            let center: [f64; 3] = frame.p.into();
            match geom.tag_name().name() {
                "sphere" => out.push(Shape::Sphere {
                    center,
                    radius: nonneg(self.float(geom, "radius", None)?, "radius")?,
                }),
                "cylinder" | "capsule" => {
                    let radius = nonneg(self.float(geom, "radius", None)?, "radius")?;
                    let length = nonneg(self.float(geom, "length", None)?, "length")?;
                    let half = frame.r * Vector3::new(0.0, 0.0, length / 2.0);
                    out.push(if length > 0.0 {
                        Shape::Capsule {
                            a: (frame.p - half).into(),
                            b: (frame.p + half).into(),
                            radius,
                        }
                    } else {
                        Shape::Sphere { center, radius }
                    });
                }
                "box" => {
                    let size = self.floats::<3>(geom, "size", None)?;
                    let radius = Vector3::from(size).norm() / 2.0;
                    out.push(Shape::Sphere {
                        center,
                        radius: nonneg(radius, "size")?,
                    });
                }
                "mesh" if self.meshes.policy == MeshPolicy::Skip => {}
                "mesh" => {
                    let (c, radius) = self.mesh_sphere(geom)?;
                    out.push(Shape::Sphere {
                        center: frame.apply(&c).into(),
                        radius,
                    });
                }
                _ => {}
            }
        }
        Ok(out)
    }
}

impl Reader<'_> {
    /// A `<mesh filename scale>`'s bounding sphere in its `<collision>` frame.
    fn mesh_sphere(&self, geom: Node) -> Result<(Vector3<f64>, f64)> {
        let filename = geom
            .attribute("filename")
            .ok_or_else(|| self.invalid(geom, "missing attribute `filename`"))?;
        let scale = Vector3::from(self.floats::<3>(geom, "scale", Some([1.0; 3]))?);
        let skip = "or set meshes = \"skip\" in the overlay";
        let path = mesh::resolve_mesh(filename, self.meshes.urdf_dir, &self.meshes.package_dirs)
            .map_err(|tried| {
                let tried: Vec<String> = tried.iter().map(|p| p.display().to_string()).collect();
                self.invalid(
                    geom,
                    format!(
                        "mesh file {filename:?} not found (tried {tried:?}); give the folder \
                         holding its package in `package_dirs` (or ROS_PACKAGE_PATH), {skip}"
                    ),
                )
            })?;
        let mut read = self.meshes.read.borrow_mut();
        if !read.contains_key(&path) {
            let v = mesh::mesh_vertices(&path)
                .map_err(|e| self.invalid(geom, format!("mesh file {filename:?}: {e}; {skip}")))?;
            read.insert(path.clone(), v);
        }
        let scaled: Vec<[f64; 3]> = read[&path]
            .iter()
            .map(|v| Vector3::from(*v).component_mul(&scale).into())
            .collect();
        let (c, r) = mesh::bounding_sphere(&scaled)
            .ok_or_else(|| self.invalid(geom, format!("mesh file {filename:?} has no vertices")))?;
        Ok((Vector3::from(c), r))
    }
}

fn child<'a, 'i>(node: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(tag))
}

fn origin_of(f: &Frame) -> Origin {
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(f.r).euler_angles();
    Origin {
        xyz: f.p.into(),
        rpy: [roll, pitch, yaw],
    }
}

fn urdf_model(
    text: &str,
    source: &str,
    urdf_dir: Option<&Path>,
    overlay: &UrdfOverlay,
) -> Result<Model> {
    let doc = Document::parse(text).map_err(|e| {
        // roxmltree places an unclosed root at 1:1; the file ends where it was cut.
        let (line, column, message) = match e {
            roxmltree::Error::UnclosedRootNode => {
                let last = text.trim_end().lines().count().max(1);
                let col = text
                    .trim_end()
                    .lines()
                    .last()
                    .map_or(0, |l| l.chars().count())
                    + 1;
                (
                    last,
                    col,
                    "the file ends before </robot> (truncated?)".to_string(),
                )
            }
            _ => (e.pos().row as usize, e.pos().col as usize, e.to_string()),
        };
        Error::Parse {
            what: "URDF",
            source_name: source.to_string(),
            line: Some(line),
            column: Some(column),
            message,
        }
    })?;
    let rd = Reader {
        doc: &doc,
        source,
        meshes: Meshes {
            policy: overlay.meshes,
            urdf_dir,
            package_dirs: overlay.package_dirs.iter().map(PathBuf::from).collect(),
            read: RefCell::new(HashMap::new()),
        },
    };
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(rd.invalid(robot, "the root element must be <robot>"));
    }

    // Links, by name.
    let link_nodes: Vec<Node> = robot
        .children()
        .filter(|n| n.has_tag_name("link"))
        .collect();
    let mut link_ix: HashMap<&str, usize> = HashMap::with_capacity(link_nodes.len());
    for (k, &node) in link_nodes.iter().enumerate() {
        let name = rd.name(node)?;
        if let Some(first) = link_ix.insert(name, k) {
            return Err(rd.invalid(
                node,
                format!(
                    "duplicate link name (first at line {})",
                    rd.line(link_nodes[first]).unwrap_or(0)
                ),
            ));
        }
    }
    if link_nodes.is_empty() {
        return Err(rd.invalid(robot, "no <link>"));
    }

    // Joints, with the tree checks.
    let mut joints: Vec<UJoint> = Vec::new();
    let mut joint_ix: HashMap<&str, usize> = HashMap::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; link_nodes.len()];
    for node in robot.children().filter(|n| n.has_tag_name("joint")) {
        let name = rd.name(node)?;
        if let Some(&first) = joint_ix.get(name) {
            return Err(rd.invalid(
                node,
                format!(
                    "duplicate joint name (first at line {})",
                    rd.line(joints[first].node).unwrap_or(0)
                ),
            ));
        }
        let locked = overlay.lock.iter().any(|l| l == name);
        let kind = match node.attribute("type") {
            Some("revolute") => Kind::Revolute,
            Some("continuous") => Kind::Continuous,
            Some("prismatic") => Kind::Prismatic,
            Some("fixed") => Kind::Fixed,
            Some(t @ ("floating" | "planar")) => {
                return Err(rd.unsupported(
                    node,
                    format!(
                        "{t} joints are not supported (only revolute, continuous, prismatic \
                         and fixed): bracing's base is fixed"
                    ),
                ));
            }
            Some(t) => return Err(rd.unsupported(node, format!("unknown joint type {t:?}"))),
            None => return Err(rd.invalid(node, "missing attribute `type`")),
        };
        if let Some(mimic) = child(node, "mimic") {
            if kind != Kind::Fixed && !locked && overlay.mimic == MimicPolicy::Error {
                return Err(rd.unsupported(
                    mimic,
                    format!(
                        "mimic joints are not supported (it follows {:?}); lock it or set \
                         mimic = \"independent\" in an overlay",
                        mimic.attribute("joint").unwrap_or("?")
                    ),
                ));
            }
        }
        let link_of = |tag: &str| -> Result<usize> {
            let el = child(node, tag)
                .ok_or_else(|| rd.invalid(node, format!("missing <{tag} link=…>")))?;
            let l = el
                .attribute("link")
                .ok_or_else(|| rd.invalid(el, "missing attribute `link`"))?;
            link_ix
                .get(l)
                .copied()
                .ok_or_else(|| rd.invalid(el, format!("{tag} link {l:?} is not defined")))
        };
        let parent = link_of("parent")?;
        let child_link = link_of("child")?;
        if parent == child_link {
            return Err(rd.invalid(node, "closed loop: the joint's parent is its child"));
        }
        if let Some(other) = parent_joint[child_link] {
            return Err(rd.invalid(
                node,
                format!(
                    "closed loop: link {:?} is already the child of joint {:?} (line {}); \
                     closed kinematic loops are not supported",
                    link_nodes[child_link].attribute("name").unwrap_or(""),
                    joints[other].name,
                    rd.line(joints[other].node).unwrap_or(0)
                ),
            ));
        }
        let axis_node = child(node, "axis");
        let axis = match axis_node {
            Some(a) => Vector3::from(rd.floats(a, "xyz", Some([1.0, 0.0, 0.0]))?),
            None => Vector3::x(),
        };
        if kind != Kind::Fixed && !(axis.norm() > 1e-12) {
            return Err(rd.invalid(axis_node.unwrap_or(node), "zero axis"));
        }
        let (mut limits, mut velocity, mut effort) = (None, None, None);
        if let Some(l) = child(node, "limit") {
            let lower = rd.float(l, "lower", Some(0.0))?;
            let upper = rd.float(l, "upper", Some(0.0))?;
            if kind != Kind::Continuous && lower < upper {
                limits = Some(Limits { lower, upper });
            }
            velocity = Some(rd.float(l, "velocity", Some(0.0))?).filter(|v| *v > 0.0);
            effort = Some(rd.float(l, "effort", Some(0.0))?).filter(|v| *v > 0.0);
        }
        let (mut damping, mut friction) = (0.0, 0.0);
        if let Some(d) = child(node, "dynamics") {
            damping = rd.float(d, "damping", Some(0.0))?;
            friction = rd.float(d, "friction", Some(0.0))?;
            if damping < 0.0 || friction < 0.0 {
                return Err(rd.invalid(d, "damping and friction must not be negative"));
            }
        }
        let (origin, rpy) = rd.origin_rpy(node)?;
        parent_joint[child_link] = Some(joints.len());
        joint_ix.insert(name, joints.len());
        joints.push(UJoint {
            node,
            name,
            kind: if locked { Kind::Fixed } else { kind },
            parent,
            child: child_link,
            origin,
            rpy,
            axis: axis / axis.norm(),
            limits,
            velocity,
            effort,
            damping,
            friction,
        });
    }
    for name in overlay.lock.iter().chain(overlay.motors.keys()) {
        if !joint_ix.contains_key(name.as_str()) {
            return Err(rd.invalid(
                robot,
                format!("the overlay names an unknown joint {name:?}"),
            ));
        }
    }

    let roots: Vec<usize> = (0..link_nodes.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(rd.invalid(
                robot,
                "closed loop: every link is the child of a joint, so there is no root link",
            ));
        }
        [_, rest @ ..] => {
            let names: Vec<&str> = roots
                .iter()
                .map(|&l| link_nodes[l].attribute("name").unwrap_or(""))
                .collect();
            return Err(rd.invalid(
                link_nodes[rest[0]],
                format!("several root links {names:?}: the links must form one tree"),
            ));
        }
    };
    // Children of each link, in joint-name order.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); link_nodes.len()];
    for (j, joint) in joints.iter().enumerate() {
        children[joint.parent].push(j);
    }
    for c in &mut children {
        c.sort_by(|&a, &b| joints[a].name.cmp(joints[b].name));
    }

    // Depth-first walk with an explicit stack. Per link: its body (None: the world) and its
    // frame in the body's frame.
    let mut place: Vec<Option<(Option<usize>, Frame)>> = vec![None; link_nodes.len()];
    place[root] = Some((None, Frame::IDENTITY));
    let mut links: Vec<Link> = Vec::new();
    let mut body_joint: Vec<usize> = Vec::new();
    let mut sums: Vec<MassSum> = Vec::new();
    let mut points = Vec::new();
    let mut collisions = Vec::new();
    let mut order: Vec<usize> = Vec::with_capacity(link_nodes.len());
    // Joints are pushed in reverse so that they pop in name order (pre-order DFS).
    let mut pending: Vec<usize> = children[root].iter().rev().copied().collect();
    order.push(root);
    while let Some(j) = pending.pop() {
        let joint = &joints[j];
        let Some((pbody, pframe)) = place[joint.parent] else {
            unreachable!("a joint is visited after its parent link")
        };
        let at_joint = pframe.then(&joint.origin);
        let (body, frame) = if joint.kind == Kind::Fixed {
            (pbody, at_joint)
        } else {
            let b = links.len();
            let name = link_nodes[joint.child].attribute("name").unwrap_or("");
            if name == "base" {
                return Err(rd.invalid(
                    link_nodes[joint.child],
                    "a link moved by a joint may not be named \"base\" (reserved for the world)",
                ));
            }
            let parent = match pbody {
                None if b == 0 => None,
                None => Some("base".to_string()),
                Some(p) if p + 1 == b => None,
                Some(p) => Some(links[p].name.clone()),
            };
            links.push(Link {
                name: name.to_string(),
                parent,
                joint: Joint {
                    kind: if joint.kind == Kind::Prismatic {
                        JointType::Prismatic
                    } else {
                        JointType::Revolute
                    },
                    axis: joint.axis.into(),
                    origin: if pframe.r == Matrix3::identity() {
                        Origin {
                            xyz: at_joint.p.into(),
                            rpy: joint.rpy,
                        }
                    } else {
                        origin_of(&at_joint)
                    },
                    damping: joint.damping,
                    limits: joint.limits,
                    motor: overlay.motors.get(joint.name).copied(),
                    friction: joint.friction,
                    velocity_limit: joint.velocity,
                    effort_limit: joint.effort,
                },
                inertial: Inertial {
                    mass: 0.0,
                    com: [0.0; 3],
                    inertia: Inertia::default(),
                },
            });
            body_joint.push(j);
            sums.push(MassSum {
                m: 0.0,
                h: Vector3::zeros(),
                i_o: Matrix3::zeros(),
            });
            (Some(b), Frame::IDENTITY)
        };
        place[joint.child] = Some((body, frame));
        order.push(joint.child);
        pending.extend(children[joint.child].iter().rev().copied());
    }
    if order.len() < link_nodes.len() {
        let lost = (0..link_nodes.len())
            .find(|&l| place[l].is_none())
            .unwrap_or(0);
        return Err(rd.invalid(
            link_nodes[lost],
            "closed loop: this link is on a cycle of joints, not reachable from the root link",
        ));
    }

    // Inertias, points and collision shapes of every link, in its body's frame.
    for &l in &order {
        let node = link_nodes[l];
        let Some((body, frame)) = place[l] else {
            continue;
        };
        let shapes = if overlay.urdf_collisions {
            rd.collisions(node)?
        } else {
            Vec::new()
        };
        let body_name = body.map_or("base".to_string(), |b| links[b].name.clone());
        for s in &shapes {
            collisions.push(Collision {
                name: String::new(),
                link: body_name.clone(),
                shape: frame.place(s),
            });
        }
        let Some(b) = body else { continue };
        points.push(Point {
            name: node.attribute("name").unwrap_or("").to_string(),
            link: body_name,
            position: frame.p.into(),
        });
        if let Some(s) = rd.inertial(node)? {
            let c = frame.apply(&(s.h / s.m.max(f64::MIN_POSITIVE)));
            let local_com = s.h / s.m.max(f64::MIN_POSITIVE);
            let i_c = s.i_o - parallel(s.m, &local_com);
            let sum = &mut sums[b];
            sum.m += s.m;
            sum.h += c * s.m;
            sum.i_o += frame.r * i_c * frame.r.transpose() + parallel(s.m, &c);
        }
    }
    for (b, link) in links.iter_mut().enumerate() {
        let s = sums[b];
        if !(s.m > 0.0) {
            // Massless (Model::new checks that it carries mass and M is regular).
            link.inertial = Inertial {
                mass: 0.0,
                com: [0.0; 3],
                inertia: Inertia::from_matrix(&((s.i_o + s.i_o.transpose()) / 2.0)),
            };
            continue;
        }
        let c = s.h / s.m;
        let i = s.i_o - parallel(s.m, &c);
        let i = (i + i.transpose()) / 2.0;
        link.inertial = Inertial {
            mass: s.m,
            com: c.into(),
            inertia: Inertia::from_matrix(&i),
        };
    }

    // Overlay points: on any link, in its frame.
    for p in &overlay.points {
        let Some(&l) = link_ix.get(p.link.as_str()) else {
            return Err(rd.invalid(
                robot,
                format!("overlay point {:?}: unknown link {:?}", p.name, p.link),
            ));
        };
        let Some((Some(b), frame)) = place[l] else {
            return Err(rd.invalid(
                link_nodes[l],
                format!(
                    "overlay point {:?}: link {:?} is fixed to the world",
                    p.name, p.link
                ),
            ));
        };
        points.push(Point {
            name: p.name.clone(),
            link: links[b].name.clone(),
            position: frame.apply(&p.position.into()).into(),
        });
    }

    // Overlay collisions: on any link, in its frame.
    for c in &overlay.collisions {
        let Some(&l) = link_ix.get(c.link.as_str()) else {
            return Err(rd.invalid(
                robot,
                format!("overlay collision {:?}: unknown link {:?}", c.name, c.link),
            ));
        };
        let Some((body, frame)) = place[l] else {
            return Err(rd.invalid(
                link_nodes[l],
                format!(
                    "overlay collision {:?}: link {:?} is not placed",
                    c.name, c.link
                ),
            ));
        };
        collisions.push(Collision {
            name: c.name.clone(),
            link: body.map_or("base".to_string(), |b| links[b].name.clone()),
            shape: frame.place(&c.shape),
        });
    }

    let spec = ModelSpec {
        name: overlay
            .name
            .clone()
            .unwrap_or_else(|| robot.attribute("name").unwrap_or("").to_string()),
        gravity: overlay.gravity.unwrap_or_else(default_gravity),
        links,
        points,
        collisions,
    };
    // What Model::new still rejects (an inertia off the triangle inequality, a duplicate
    // point name) is reported at the joint of the body it concerns.
    Model::new(spec).map_err(|e| match e {
        Error::InvalidModel { field, reason } => {
            let body = field
                .strip_prefix("links[")
                .and_then(|r| r.split(']').next())
                .and_then(|k| k.parse::<usize>().ok());
            match body {
                Some(b) if b < body_joint.len() => {
                    rd.invalid(joints[body_joint[b]].node, format!("{field}: {reason}"))
                }
                _ => rd.invalid(robot, format!("{field}: {reason}")),
            }
        }
        other => other,
    })
}
