//! The robot description ([`Model`], read-only) and its work buffers ([`Data`]).
//!
//! A [`Model`] is built from a [`ModelSpec`] (in code, or read from a TOML/JSON file, see
//! [`spec`](self::ModelSpec) for the format) and validated once; afterwards it never changes.
//! All algorithms take `(&Model, &mut Data, …)`; [`Data`] holds every buffer they need, so no
//! algorithm allocates once a `Data` exists.
//!
//! Conventions: `s = model.dof()` joints, one coordinate each, in link order; link `i` is moved by
//! joint `i`. Vectors `q`, `q̇`, `q̈`, `τ` have length `s` (rad, rad/s, rad/s², N·m for revolute
//! joints; m, m/s, m/s², N for prismatic ones).

mod data;
pub(crate) mod de;
mod io;
pub mod mesh;
mod paper;
pub mod robot_data;
mod spec;
pub mod urdf;

pub use data::Data;
pub(crate) use io::{Format, parse, read_text, render, toml_position};
pub use io::{write_atomic, write_text};
pub use paper::{PAPER_ARM_TOML, PAPER_INITIAL_Q};
pub use robot_data::{robot_data_dir, set_python_interpreter};
pub use spec::{
    Collision, DcMotor, Inertia, Inertial, Joint, JointType, Limits, Link, MAX_GEAR_RATIO,
    MAX_MASS, ModelSpec, Origin, Point, Shape, default_gravity,
};
pub use urdf::{MeshPolicy, MimicPolicy, UrdfOverlay};

use crate::dynamics::planar::Planar;
use crate::error::{Error, Result};
use crate::spatial::Pose;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Index of a point of a model: a named point (see [`Model::point_id`]), `0..point_count()`,
/// or the centre of a collision candidate (see [`Candidate::point`]), numbered after them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PointId(pub usize);

/// A collision candidate as the contacts see it: a sphere of `radius` about a link-fixed
/// centre. A [`Shape::Sphere`] gives one; a [`Shape::Capsule`] its two end spheres (named
/// `<name>.a` and `<name>.b`), which is where a capsule first touches a plane.
///
/// The centre is a model point with its own [`PointId`] after the named points, so its
/// kinematics are the named points' (same cached terms, same cost), and the results, which
/// record the named points only, are unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Name, unique among the candidates (used in contact names, `"<name>/<obstacle>"`).
    pub name: String,
    /// Index of the [`Collision`] it comes from in [`ModelSpec::collisions`].
    pub collision: usize,
    /// The link it is fixed on.
    pub link: usize,
    /// Centre in the link frame (m).
    pub center: Vector3<f64>,
    /// Radius (m), ≥ 0.
    pub radius: f64,
    /// Whether it is an end sphere of a capsule.
    pub capsule_end: bool,
    /// Its point id (≥ [`Model::point_count`]).
    pub point: PointId,
}

/// Motion of a joint, compiled from its [`Joint`] description.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum JointMotion {
    /// Rotation about a unit axis (joint frame); `aligned` = (k, ±1) when the axis is ±e_k.
    /// `k1 = R_pl [a]×`, `k2 = R_pl [a]×²` (R_pl: the placement rotation), so that the link
    /// rotation is `R_λ (R_pl + sin q k1 + (1 − cos q) k2)` (Rodrigues, one product).
    Revolute {
        axis: Vector3<f64>,
        aligned: Option<(usize, f64)>,
        k1: Matrix3<f64>,
        k2: Matrix3<f64>,
    },
    /// Translation along a unit axis (joint frame).
    Prismatic(Vector3<f64>),
}

/// A symmetric 3 × 3 inertia written as `λ 1 + Σ_k c_k u_k u_kᵀ` with at most two terms
/// (principal axes u_k); rods and discs need one term, spheres none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PrincipalInertia {
    pub(crate) base: f64,
    pub(crate) terms: [(f64, Vector3<f64>); 2],
    pub(crate) count: usize,
}

impl PrincipalInertia {
    fn new(i: &Matrix3<f64>) -> Self {
        let eig = nalgebra::SymmetricEigen::new(*i);
        let mut idx = [0, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let l = idx.map(|k| eig.eigenvalues[k]);
        let u = idx.map(|k| eig.eigenvectors.column(k).into_owned());
        let tol = 1e-14 * l[2].abs().max(f64::MIN_POSITIVE);
        // Take the repeated eigenvalue as the base when there is one, to drop a term.
        let (base, rest): (f64, [usize; 2]) = if (l[1] - l[2]).abs() <= tol {
            (l[1], [0, 2])
        } else {
            (l[0], [1, 2])
        };
        let mut terms = [(0.0, Vector3::zeros()); 2];
        let mut count = 0;
        for k in rest {
            let c = l[k] - base;
            if c.abs() > tol {
                terms[count] = (c, u[k]);
                count += 1;
            }
        }
        PrincipalInertia { base, terms, count }
    }

    /// `R I Rᵀ`.
    #[inline]
    pub(crate) fn rotated(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        let mut out = Matrix3::from_diagonal_element(self.base);
        for &(c, u) in &self.terms[..self.count] {
            let w = r * u;
            out += w * w.transpose() * c;
        }
        out
    }
}

/// A validated, read-only robot description with precomputed per-link quantities.
///
/// Serializes as its [`ModelSpec`]; deserializing validates.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "ModelSpec", into = "ModelSpec")]
pub struct Model {
    spec: ModelSpec,
    pub(crate) parents: Vec<Option<usize>>,
    /// Whether every link's parent is the previous link (a serial chain).
    pub(crate) is_chain: bool,
    pub(crate) placements: Vec<Pose>,
    /// Whether a placement has a non-identity rotation.
    pub(crate) placement_rotated: Vec<bool>,
    pub(crate) motions: Vec<JointMotion>,
    /// Each link's inertia about its COM as `λ 1 + Σ c_k u_k u_kᵀ` (principal axes u_k, link
    /// frame), so that the world inertia is `λ 1 + Σ c_k (R u_k)(R u_k)ᵀ`.
    pub(crate) principal: Vec<PrincipalInertia>,
    pub(crate) masses: Vec<f64>,
    pub(crate) coms: Vec<Vector3<f64>>,
    pub(crate) point_links: Vec<usize>,
    pub(crate) point_offsets: Vec<Vector3<f64>>,
    candidates: Vec<Candidate>,
    pub(crate) gravity: Vector3<f64>,
    damping: Vec<f64>,
    armature: Vec<f64>,
    /// The planar fast path's description when the model is planar (see [`Model::is_planar`]).
    pub(crate) planar: Option<Planar>,
    /// What the loader accepted but reports (see [`Model::warnings`]).
    pub(crate) warnings: Vec<String>,
}

impl PartialEq for Model {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

impl TryFrom<ModelSpec> for Model {
    type Error = Error;
    fn try_from(spec: ModelSpec) -> Result<Self> {
        Model::new(spec)
    }
}

impl From<Model> for ModelSpec {
    fn from(m: Model) -> Self {
        m.spec
    }
}

impl Model {
    /// Validates a description and builds the model.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] naming the field (e.g. `links[1].inertial.mass`) when a value is not
    /// finite or not physical, a name is empty, duplicated or refers to nothing, or a parent comes
    /// after its child.
    pub fn new(spec: ModelSpec) -> Result<Self> {
        if spec.links.is_empty() {
            return Err(Error::invalid_model(
                "links",
                "a model needs at least one link",
            ));
        }
        if let Err(reason) = crate::bounds::within3(&spec.gravity, crate::bounds::MAX_GRAVITY) {
            return Err(Error::invalid_model("gravity", reason));
        }
        let n = spec.links.len();
        let mut parents = Vec::with_capacity(n);
        let mut placements = Vec::with_capacity(n);
        let mut placement_rotated = Vec::with_capacity(n);
        let mut motions = Vec::with_capacity(n);
        let mut principal = Vec::with_capacity(n);
        let mut masses = Vec::with_capacity(n);
        let mut coms = Vec::with_capacity(n);
        let mut damping = Vec::with_capacity(n);
        let mut armature = Vec::with_capacity(n);
        // Name → index, so that a long chain (10⁴ links from a URDF) builds in linear time.
        let mut index: std::collections::HashMap<&str, usize> =
            std::collections::HashMap::with_capacity(n);
        for (i, link) in spec.links.iter().enumerate() {
            let at = |f: &str| format!("links[{i}].{f}");
            if link.name.trim().is_empty() {
                return Err(Error::invalid_model(at("name"), "must not be empty"));
            }
            if link.name == "base" {
                return Err(Error::invalid_model(
                    at("name"),
                    "\"base\" is reserved for the fixed world",
                ));
            }
            if let Some(j) = index.insert(&link.name, i) {
                return Err(Error::invalid_model(
                    at("name"),
                    format!("duplicate link name {:?} (also links[{j}])", link.name),
                ));
            }
            let parent = match link.parent.as_deref() {
                None => i.checked_sub(1),
                Some("base") => None,
                Some(p) => match index.get(p).copied().filter(|&j| j < i) {
                    Some(j) => Some(j),
                    None => {
                        let later = spec.links[i..].iter().any(|l| l.name == p);
                        return Err(Error::invalid_model(
                            at("parent"),
                            if later {
                                format!("parent {p:?} must be listed before its child")
                            } else {
                                format!("unknown link {p:?}")
                            },
                        ));
                    }
                },
            };
            link.joint
                .check()
                .map_err(|(f, r)| Error::invalid_model(at(&format!("joint.{f}")), r))?;
            link.inertial
                .check()
                .map_err(|(f, r)| Error::invalid_model(at(&format!("inertial.{f}")), r))?;

            let o = &link.joint.origin;
            placements.push(Pose {
                rotation: *Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]).matrix(),
                translation: Vector3::from(o.xyz),
            });
            placement_rotated.push(o.rpy != [0.0; 3]);
            let axis = Vector3::from(link.joint.axis).normalize();
            let aligned = (0..3).find_map(|k| {
                let others_zero = (0..3).all(|j| j == k || axis[j] == 0.0);
                (others_zero && axis[k].abs() == 1.0).then_some((k, axis[k]))
            });
            let rpl = placements
                .last()
                .map_or(Matrix3::identity(), |p: &Pose| p.rotation);
            let ax = crate::spatial::skew(&axis);
            motions.push(match link.joint.kind {
                JointType::Revolute => JointMotion::Revolute {
                    axis,
                    aligned,
                    k1: rpl * ax,
                    k2: rpl * ax * ax,
                },
                JointType::Prismatic => JointMotion::Prismatic(axis),
            });
            principal.push(PrincipalInertia::new(&link.inertial.inertia.matrix()));
            parents.push(parent);
            masses.push(link.inertial.mass);
            coms.push(Vector3::from(link.inertial.com));
            damping.push(link.joint.damping);
            armature.push(link.joint.motor.map_or(0.0, |m| m.armature()));
        }
        let mut point_links = Vec::with_capacity(spec.points.len());
        let mut point_offsets = Vec::with_capacity(spec.points.len());
        let mut point_index: std::collections::HashMap<&str, usize> =
            std::collections::HashMap::with_capacity(spec.points.len());
        for (k, p) in spec.points.iter().enumerate() {
            let at = |f: &str| format!("points[{k}].{f}");
            if p.name.trim().is_empty() {
                return Err(Error::invalid_model(at("name"), "must not be empty"));
            }
            if let Some(j) = point_index.insert(&p.name, k) {
                return Err(Error::invalid_model(
                    at("name"),
                    format!("duplicate point name {:?} (also points[{j}])", p.name),
                ));
            }
            let Some(&link) = index.get(p.link.as_str()) else {
                return Err(Error::invalid_model(
                    at("link"),
                    format!("unknown link {:?}", p.link),
                ));
            };
            if let Err(reason) = crate::bounds::within3(&p.position, crate::bounds::MAX_LENGTH) {
                return Err(Error::invalid_model(at("position"), reason));
            }
            point_links.push(link);
            point_offsets.push(Vector3::from(p.position));
        }
        let mut candidates: Vec<Candidate> = Vec::new();
        let mut per_link: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
        let mut collision_names: std::collections::HashMap<String, usize> =
            std::collections::HashMap::new();
        for (k, c) in spec.collisions.iter().enumerate() {
            let at = |f: &str| format!("collisions[{k}].{f}");
            if c.link != "base" && !index.contains_key(c.link.as_str()) {
                return Err(Error::invalid_model(
                    at("link"),
                    format!("unknown link {:?}", c.link),
                ));
            }
            c.shape
                .check()
                .map_err(|(f, r)| Error::invalid_model(at(&format!("shape.{f}")), r))?;
            let nth = per_link.entry(c.link.as_str()).or_insert(0);
            let name = if c.name.is_empty() {
                format!("{}[{nth}]", c.link)
            } else {
                c.name.clone()
            };
            *nth += 1;
            if let Some(j) = collision_names.insert(name.clone(), k) {
                return Err(Error::invalid_model(
                    at("name"),
                    format!("duplicate collision name {name:?} (also collisions[{j}])"),
                ));
            }
            // Shapes on the base never move: nothing to check them against.
            let Some(&link) = index.get(c.link.as_str()) else {
                continue;
            };
            let mut push = |name: String, center: &[f64; 3], radius: f64, capsule_end: bool| {
                candidates.push(Candidate {
                    name,
                    collision: k,
                    link,
                    center: Vector3::from(*center),
                    radius,
                    capsule_end,
                    point: PointId(0),
                });
            };
            match c.shape {
                Shape::Sphere { center, radius } => push(name, &center, radius, false),
                Shape::Capsule { a, b, radius } => {
                    push(format!("{name}.a"), &a, radius, true);
                    push(format!("{name}.b"), &b, radius, true);
                }
            }
        }
        for c in &mut candidates {
            c.point = PointId(point_links.len());
            point_links.push(c.link);
            point_offsets.push(c.center);
        }
        let is_chain = parents
            .iter()
            .enumerate()
            .all(|(i, p)| *p == i.checked_sub(1));
        let mut model = Model {
            is_chain,
            gravity: Vector3::from(spec.gravity),
            spec,
            parents,
            placements,
            placement_rotated,
            motions,
            principal,
            masses,
            coms,
            point_links,
            point_offsets,
            candidates,
            damping,
            armature,
            planar: None,
            warnings: Vec::new(),
        };
        model.planar = Planar::detect(&model);
        model.warnings = model.massless_links()?;
        Ok(model)
    }

    /// Checks the massless links (mass 0) and returns one warning for each: a massless link
    /// must carry a link with mass, and the mass matrix with the motors' reflected inertia,
    /// M(0) + J_m, must be positive definite (Cholesky) at q = 0.
    fn massless_links(&self) -> Result<Vec<String>> {
        if self.masses.iter().all(|&m| m > 0.0) {
            return Ok(Vec::new());
        }
        let n = self.dof();
        // The mass of each link with every link it carries (parents come first).
        let mut carried = self.masses.clone();
        for i in (0..n).rev() {
            if let Some(p) = self.parents[i] {
                carried[p] += carried[i];
            }
        }
        let field = |i: usize| format!("links[{i}].inertial.mass");
        let mut warnings = Vec::new();
        for i in (0..n).filter(|&i| self.masses[i] == 0.0) {
            let name = &self.spec.links[i].name;
            if !(carried[i] > 0.0) {
                return Err(Error::invalid_model(
                    field(i),
                    format!(
                        "link {name:?} has no mass and carries no link with mass: a body moved \
                         by a joint needs mass on it or beyond it (a massless leaf would make \
                         the mass matrix singular)"
                    ),
                ));
            }
            warnings.push(format!(
                "link {name:?} has no mass: its joint moves only the links it carries"
            ));
        }
        let mut data = self.create_data();
        let m = crate::dynamics::crba_with_armature(self, &mut data, &vec![0.0; n])?;
        if m.clone().cholesky().is_none() {
            let i = (0..n).find(|&i| self.masses[i] == 0.0).unwrap_or(0);
            let names: Vec<&str> = (0..n)
                .filter(|&i| self.masses[i] == 0.0)
                .map(|i| self.spec.links[i].name.as_str())
                .collect();
            return Err(Error::invalid_model(
                field(i),
                format!(
                    "the mass matrix is singular at q = 0 with the massless link(s) {names:?}: \
                     give them mass and inertia"
                ),
            ));
        }
        Ok(warnings)
    }

    /// `true` when the dynamics run on the planar fast path: every joint is revolute about the
    /// same world axis ±e_k (k = x, y or z, the same for all joints) and every placement rotation
    /// is a rotation about e_k (only `rpy[k]` non-zero), as on the paper arm. Detected once, when
    /// the model is built. Translations, centres of mass and points may lie off the plane normal
    /// to e_k, and gravity may have an e_k component: none of these reaches a joint torque, so the
    /// planar algorithms are exact (see [`dynamics`](crate::dynamics) and the planar module's
    /// equations). Prismatic joints, or axes that are not coordinate axes, take the general path.
    pub fn is_planar(&self) -> bool {
        self.planar.is_some()
    }

    /// This model with the planar fast path switched off: every algorithm takes the general 6-D
    /// path. For checking one path against the other; the two agree to rounding.
    pub fn general_path(&self) -> Model {
        Model {
            planar: None,
            ..self.clone()
        }
    }

    /// What [`Model::new`] accepted but reports, one sentence each: a link with no mass that
    /// carries links with mass (e.g. a massless URDF link between two joints; a singular mass
    /// matrix is refused instead). Empty for most models.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The description this model was built from.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The robot's name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// Number of joints s (= number of links = length of q).
    pub fn dof(&self) -> usize {
        self.parents.len()
    }

    /// Links in order (joint `i` moves link `i`).
    pub fn links(&self) -> &[Link] {
        &self.spec.links
    }

    /// Parent index of link `i` (`None` for the fixed base).
    pub fn parent(&self, link: usize) -> Option<usize> {
        self.parents.get(link).copied().flatten()
    }

    /// Gravity in the world frame (m/s²).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Viscous joint friction D_i per joint (length s).
    pub fn damping(&self) -> &[f64] {
        &self.damping
    }

    /// Reflected motor inertia J_m = I_m k² per joint (0 where a joint has no motor; length s).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// The motor of joint `i`, if it has one.
    pub fn motor(&self, joint: usize) -> Option<&DcMotor> {
        self.spec
            .links
            .get(joint)
            .and_then(|l| l.joint.motor.as_ref())
    }

    /// `true` when every joint has a motor.
    pub fn has_motors(&self) -> bool {
        self.spec.links.iter().all(|l| l.joint.motor.is_some())
    }

    /// Index of a link by name.
    ///
    /// # Errors
    /// [`Error::UnknownLink`] listing the known names.
    pub fn link_index(&self, name: &str) -> Result<usize> {
        self.spec
            .links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| Error::UnknownLink {
                name: name.to_string(),
                known: self.spec.links.iter().map(|l| l.name.clone()).collect(),
            })
    }

    /// Names of the named points, in order.
    pub fn point_names(&self) -> impl Iterator<Item = &str> {
        self.spec.points.iter().map(|p| p.name.as_str())
    }

    /// Number of named points.
    pub fn point_count(&self) -> usize {
        self.spec.points.len()
    }

    /// Looks a named point up.
    ///
    /// # Errors
    /// [`Error::UnknownPoint`] listing the known names.
    pub fn point_id(&self, name: &str) -> Result<PointId> {
        self.spec
            .points
            .iter()
            .position(|p| p.name == name)
            .map(PointId)
            .ok_or_else(|| Error::UnknownPoint {
                name: name.to_string(),
                known: self.point_names().map(String::from).collect(),
            })
    }

    /// The name of a point (`None` for an id out of range).
    pub fn point_name(&self, id: PointId) -> Option<&str> {
        self.spec.points.get(id.0).map(|p| p.name.as_str())
    }

    /// The link a point is fixed on (`None` for an id out of range).
    pub fn point_link(&self, id: PointId) -> Option<usize> {
        self.point_links.get(id.0).copied()
    }

    /// The collision candidates (spheres; a capsule gives two), in the order of
    /// [`ModelSpec::collisions`]. Shapes on `"base"` are not candidates.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// Looks a collision candidate up by name.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] listing the candidates' names.
    pub fn candidate(&self, name: &str) -> Result<&Candidate> {
        self.candidates
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| {
                Error::invalid_parameter(
                    "collision candidate",
                    format!(
                        "unknown candidate {name:?}; the model has {:?}",
                        self.candidates.iter().map(|c| &c.name).collect::<Vec<_>>()
                    ),
                )
            })
    }

    /// The point `offset` on `link` written on the lowest link it stays fixed to: while the
    /// point lies on the axis of its link's revolute joint, the joint does not move it, so it
    /// is the parent's point at `placement · offset`. Two link-fixed points coincide for
    /// every q when their canonical forms agree (e.g. the tip of link 2 and the base of
    /// link 3). `None` as link: the fixed base.
    pub(crate) fn canonical_point(
        &self,
        link: usize,
        offset: Vector3<f64>,
    ) -> (Option<usize>, Vector3<f64>) {
        let (mut link, mut offset) = (Some(link), offset);
        while let Some(i) = link {
            let JointMotion::Revolute { axis, .. } = self.motions[i] else {
                break;
            };
            let scale = offset.norm().max(1.0);
            if (offset - axis * axis.dot(&offset)).norm() > 1e-12 * scale {
                break;
            }
            offset = self.placements[i].transform_point(&offset);
            link = self.parents[i];
        }
        (link, offset)
    }

    /// The link and offset of any point (named or candidate centre).
    pub(crate) fn point_frame(&self, id: PointId) -> Option<(usize, Vector3<f64>)> {
        Some((*self.point_links.get(id.0)?, self.point_offsets[id.0]))
    }

    /// Allocates the work buffers for this model.
    pub fn create_data(&self) -> Data {
        Data::new(self)
    }

    pub(crate) fn check_point(&self, id: PointId) -> Result<()> {
        if id.0 < self.point_links.len() {
            Ok(())
        } else {
            Err(Error::invalid_parameter(
                "point id",
                format!(
                    "{} is out of range: the model has {} points ({} named, then the centres of \
                     its collision candidates)",
                    id.0,
                    self.point_links.len(),
                    self.point_count()
                ),
            ))
        }
    }
}
