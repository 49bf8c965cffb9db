//! The planar fast path: kinematics, RNEA, CRBA, gravity and point terms in 3-D planar spatial
//! algebra, for models whose joints all turn about one world axis (see [`Model::is_planar`]).
//!
//! Let `e_k` be the common axis and `(e₁, e₂)` the plane normal to it with `e_k × e₁ = e₂`
//! (for the paper arm, k = x and the plane is y–z). Every link then rotates about `e_k` by the
//! cumulative angle `θ_i = θ_λ + φ_i + σ_i q_i` (φ_i the placement's rotation about `e_k`,
//! σ_i = ±1 the joint axis' sign), and the spatial quantities that the joints see have three
//! components, written in the plane at the world origin as in [`spatial`](crate::spatial):
//!
//! ```text
//! motion  (ω, v)  ω ∈ ℝ (about e_k, rad/s), v ∈ ℝ² (m/s)     S_i = σ_i (1, (p₂, −p₁))
//! force   (n, f)  n ∈ ℝ (about e_k, N·m),   f ∈ ℝ² (N)        p_i: joint origin in the plane
//! inertia (m, h, I_O)  h = m c ∈ ℝ² (kg·m), I_O = I_c,kk + m |c|² (kg·m²)
//! I (ω, v) = (I_O ω + h × v, m v + ω J h)     J = [[0, −1], [1, 0]],  a × b = a₁b₂ − a₂b₁
//! (ω, v) ×ₘ (ω', v') = (0, ω J v' − ω' J v)    (ω, v) ×* (n, f) = (v × f, ω J f)
//! ```
//!
//! This is exact, not an approximation: with ω ∥ e_k and v ⊥ e_k, the out-of-plane components
//! of the 6-D forces (moments about e₁, e₂ and forces along e_k, from products of inertia, COM
//! offsets along e_k or gravity along e_k) never reach a joint torque `S_iᵀ f` and never feed
//! back into the in-plane components. Consequently the out-of-plane parts of placements, COMs,
//! point offsets and gravity are allowed: gravity along e_k produces no torque and is dropped,
//! and a point keeps the constant coordinate `r_k` (its velocity, drift and Jacobian have zero
//! e_k rows). `forward_kinematics` and `forward_velocity` also fill the 6-D poses, subspaces,
//! velocities and bias accelerations of [`Data`] from the planar ones ([`embed_spatial`]), for
//! its accessors; every other function reads the planar buffers only.

use crate::model::{Data, Model, PointId};
use crate::spatial::{Motion, Pose};
use nalgebra::{Matrix3, Matrix3xX, Vector2, Vector3};

/// What the planar passes need from the model, compiled once by [`Planar::detect`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Planar {
    /// The common axis index k and the plane's coordinates (e₁, e₂).
    pub(crate) axis: usize,
    pub(crate) plane: [usize; 2],
    /// Per link, the constants that the passes read (see [`PlanarBody`]).
    pub(crate) bodies: Vec<PlanarBody>,
    /// Per link: the placement's cumulative offset along e_k (the link origin's r_k).
    pub(crate) axial: Vec<f64>,
    /// Per point: the in-plane offset (link frame) and the constant world coordinate r_k.
    pub(crate) point_offset: Vec<Vector2<f64>>,
    pub(crate) point_axial: Vec<f64>,
    /// Gravity in the plane (m/s²); its e_k component exerts no joint torque.
    pub(crate) gravity: Vector2<f64>,
}

/// One link's constants of the planar passes, side by side in the order the pass reads them
/// (one record per link instead of one array per quantity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PlanarBody {
    /// The joint axis' sign σ_i = ±1.
    pub(crate) sign: f64,
    /// The joint placement's in-plane translation (parent frame, m) and, when it has one,
    /// its rotation φ_i about e_k as (cos φ_i, sin φ_i).
    pub(crate) translation: Vector2<f64>,
    pub(crate) rotation: Option<(f64, f64)>,
    /// The link's mass (kg), COM in the plane (link frame, m) and `I_c,kk` (kg·m²).
    pub(crate) mass: f64,
    pub(crate) com: Vector2<f64>,
    pub(crate) inertia_kk: f64,
}

impl Planar {
    /// The planar description when every joint is revolute about ±e_k for one k, and every
    /// placement rotation is a rotation about e_k (only `rpy[k]` non-zero); `None` otherwise.
    pub(crate) fn detect(model: &Model) -> Option<Planar> {
        let links = model.links();
        let first = links.first()?;
        let k = first.joint.axis.iter().position(|a| *a != 0.0)?;
        let plane = [(k + 1) % 3, (k + 2) % 3];
        let mut pl = Planar {
            axis: k,
            plane,
            bodies: Vec::with_capacity(links.len()),
            axial: Vec::with_capacity(links.len()),
            point_offset: Vec::new(),
            point_axial: Vec::new(),
            gravity: Vector2::new(model.gravity[plane[0]], model.gravity[plane[1]]),
        };
        let in_plane = |v: &[f64; 3]| Vector2::new(v[plane[0]], v[plane[1]]);
        for (i, link) in links.iter().enumerate() {
            let j = &link.joint;
            let a = &j.axis;
            let aligned = (0..3).all(|m| m == k || a[m] == 0.0) && a[k] != 0.0;
            let about_axis = (0..3).all(|m| m == k || j.origin.rpy[m] == 0.0);
            if j.kind != crate::model::JointType::Revolute || !aligned || !about_axis {
                return None;
            }
            let phi = j.origin.rpy[k];
            pl.bodies.push(PlanarBody {
                sign: a[k].signum(),
                translation: in_plane(&j.origin.xyz),
                rotation: (phi != 0.0).then(|| (phi.cos(), phi.sin())),
                mass: model.masses[i],
                com: in_plane(&link.inertial.com),
                inertia_kk: link.inertial.inertia.matrix()[(k, k)],
            });
            let parent_axial = model.parents[i].map_or(0.0, |p| pl.axial[p]);
            pl.axial.push(parent_axial + j.origin.xyz[k]);
        }
        for (p, &link) in model.point_offsets.iter().zip(&model.point_links) {
            pl.point_offset.push(Vector2::new(p[plane[0]], p[plane[1]]));
            pl.point_axial.push(pl.axial[link] + p[k]);
        }
        Some(pl)
    }

    /// A plane vector as a world 3-vector with e_k component `axial`.
    #[inline]
    fn embed(&self, v: &Vector2<f64>, axial: f64) -> Vector3<f64> {
        // plane = [(k + 1) % 3, (k + 2) % 3], spelled out (no stores by runtime index).
        match self.axis {
            0 => Vector3::new(axial, v.x, v.y),
            1 => Vector3::new(v.y, axial, v.x),
            _ => Vector3::new(v.x, v.y, axial),
        }
    }

    /// A world 3-vector's plane components `(v[e₁], v[e₂])` (the inverse of [`embed`](Self::embed)
    /// but for the e_k component).
    #[inline]
    pub(crate) fn project(&self, v: &Vector3<f64>) -> Vector2<f64> {
        match self.axis {
            0 => Vector2::new(v.y, v.z),
            1 => Vector2::new(v.z, v.x),
            _ => Vector2::new(v.x, v.y),
        }
    }

    /// The rotation about e_k by the angle with cosine `c` and sine `s`.
    #[inline]
    fn rotation(&self, c: f64, s: f64) -> Matrix3<f64> {
        let [a, b] = self.plane;
        let mut r = Matrix3::zeros();
        r[(self.axis, self.axis)] = 1.0;
        r[(a, a)] = c;
        r[(b, a)] = s;
        r[(a, b)] = -s;
        r[(b, b)] = c;
        r
    }
}

/// A planar motion `(ω, v)` at the world origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PlanarMotion {
    pub(crate) angular: f64,
    pub(crate) linear: Vector2<f64>,
}

/// A planar force `(n, f)`: moment about e_k at the world origin, and force in the plane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PlanarForce {
    pub(crate) angular: f64,
    pub(crate) linear: Vector2<f64>,
}

/// A planar spatial inertia at the world origin: mass, first moment `m c`, inertia about e_k.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PlanarInertia {
    pub(crate) mass: f64,
    pub(crate) first_moment: Vector2<f64>,
    pub(crate) rotational: f64,
}

/// `J v`: v turned by +90° in the plane (`e_k × v`).
#[inline]
fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// The e_k component of `a × b` for plane vectors.
#[inline]
fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl PlanarMotion {
    #[inline]
    fn new(angular: f64, linear: Vector2<f64>) -> Self {
        PlanarMotion { angular, linear }
    }

    #[inline]
    fn scale(&self, s: f64) -> Self {
        PlanarMotion::new(self.angular * s, self.linear * s)
    }

    #[inline]
    fn add(&self, o: &Self) -> Self {
        PlanarMotion::new(self.angular + o.angular, self.linear + o.linear)
    }

    /// `self ×ₘ m = (0, ω J v' − ω' J v)`.
    #[inline]
    fn cross_motion(&self, m: &Self) -> Self {
        PlanarMotion::new(
            0.0,
            perp(&m.linear) * self.angular - perp(&self.linear) * m.angular,
        )
    }

    /// `self ×* f = (v × f, ω J f)`.
    #[inline]
    fn cross_force(&self, f: &PlanarForce) -> PlanarForce {
        PlanarForce {
            angular: cross(&self.linear, &f.linear),
            linear: perp(&f.linear) * self.angular,
        }
    }

    #[inline]
    fn dot(&self, f: &PlanarForce) -> f64 {
        self.angular * f.angular + self.linear.dot(&f.linear)
    }

    /// `v + ω J r`: the velocity of the body point at plane position r.
    #[inline]
    fn linear_at(&self, r: &Vector2<f64>) -> Vector2<f64> {
        self.linear + perp(r) * self.angular
    }
}

impl PlanarInertia {
    /// `I (ω, v) = (I_O ω + h × v, m v + ω J h)`.
    #[inline]
    fn mul_motion(&self, m: &PlanarMotion) -> PlanarForce {
        PlanarForce {
            angular: self.rotational * m.angular + cross(&self.first_moment, &m.linear),
            linear: m.linear * self.mass + perp(&self.first_moment) * m.angular,
        }
    }

    #[inline]
    fn add(&self, o: &Self) -> Self {
        PlanarInertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

/// Per-link work buffers of the planar passes (inside [`Data`]).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PlanarLink {
    /// cos θ_i, sin θ_i and the link origin in the plane.
    pub(crate) cos: f64,
    pub(crate) sin: f64,
    pub(crate) origin: Vector2<f64>,
    pub(crate) subspace: PlanarMotion,
    pub(crate) inertia: PlanarInertia,
    pub(crate) composite: PlanarInertia,
    pub(crate) velocity: PlanarMotion,
    pub(crate) bias: PlanarMotion,
    pub(crate) acceleration: PlanarMotion,
    pub(crate) force: PlanarForce,
}

impl PlanarLink {
    /// A link-frame plane vector in the world plane: `p + R(θ) x`.
    #[inline]
    fn transform(&self, x: &Vector2<f64>) -> Vector2<f64> {
        self.origin
            + Vector2::new(
                self.cos * x.x - self.sin * x.y,
                self.sin * x.x + self.cos * x.y,
            )
    }
}

/// Poses, subspaces and (with `inertias`) world inertias: one `sincos` per joint (musl's, the `libm` crate).
pub(crate) fn positions(pl: &Planar, model: &Model, data: &mut Data, q: &[f64], inertias: bool) {
    for i in 0..model.dof() {
        let body = &pl.bodies[i];
        place(body, model.parents[i], &mut data.planar, q[i], i);
        if inertias {
            let link = &mut data.planar[i];
            link.inertia = world_inertia(body, link);
        }
    }
}

/// Link i's placement and subspace from its parent's (`parent`, `None` at the base); `q` its
/// joint angle.
#[inline(always)]
fn place(body: &PlanarBody, parent: Option<usize>, links: &mut [PlanarLink], q: f64, i: usize) {
    // θ_i = θ_λ + φ_i + σ_i q_i by angle addition from sincos(σ_i q_i): one sincos per joint,
    // rounded as the general path's rotation products.
    let (cp, sp, origin) = match parent {
        Some(p) => {
            let l = &links[p];
            (l.cos, l.sin, l.transform(&body.translation))
        }
        None => (1.0, 0.0, body.translation),
    };
    let (cp, sp) = match body.rotation {
        Some((c, s)) => (cp * c - sp * s, sp * c + cp * s),
        None => (cp, sp),
    };
    let sigma = body.sign;
    let (s, c) = libm::sincos(sigma * q);
    let (cos, sin) = (cp * c - sp * s, sp * c + cp * s);
    let link = &mut links[i];
    link.cos = cos;
    link.sin = sin;
    link.origin = origin;
    link.subspace = PlanarMotion::new(sigma, Vector2::new(origin.y, -origin.x) * sigma);
}

/// The world inertia of a link (`body`'s constants, `link` placed).
#[inline(always)]
fn world_inertia(body: &PlanarBody, link: &PlanarLink) -> PlanarInertia {
    let m = body.mass;
    let c = link.transform(&body.com);
    PlanarInertia {
        mass: m,
        first_moment: c * m,
        rotational: body.inertia_kk + m * c.norm_squared(),
    }
}

/// Link i's velocity `v_i = v_λ + S_i q̇_i` and velocity-product acceleration
/// `c_i = c_λ + v_i ×ₘ S_i q̇_i` from its parent's (its subspace current); `qd` its joint rate.
#[inline(always)]
fn advance(parent: Option<usize>, links: &mut [PlanarLink], qd: f64, i: usize) {
    let (vp, cp) = match parent {
        Some(p) => (links[p].velocity, links[p].bias),
        None => (PlanarMotion::default(), PlanarMotion::default()),
    };
    let link = &mut links[i];
    let sq = link.subspace.scale(qd);
    let v = vp.add(&sq);
    link.velocity = v;
    link.bias = cp.add(&v.cross_motion(&sq));
}

/// Link i's force at q̈ = 0, `f_i = I_i (c_i + a) + v_i ×* I_i v_i` (`a` the base acceleration,
/// `inertia` the link's world inertia).
#[inline(always)]
fn bias_force(inertia: &PlanarInertia, link: &PlanarLink, a: &PlanarMotion) -> PlanarForce {
    let v = link.velocity;
    inertia
        .mul_motion(&link.bias.add(a))
        .add(&v.cross_force(&inertia.mul_motion(&v)))
}

/// The free-arm terms of one evaluation of the braced system in one pass out and one back,
/// the same operations as [`positions`], [`velocities`], [`rnea_pass`] (q̈ = 0, gravity),
/// [`crba`] and [`gravity_from_composites`] one after the other: out, each link's placement,
/// inertia, velocity, bias acceleration and force; back, the composite inertias, the mass
/// matrix M (into `mass`, s × s column-major), the bias torques `h + g` (into `bias`) and the
/// gravity torques g (into `gravity`). Fills the planar buffers of `data` as those passes do.
pub(crate) fn evaluation_terms(
    pl: &Planar,
    model: &Model,
    data: &mut Data,
    (q, qd): (&[f64], &[f64]),
    mass: &mut [f64],
    bias: &mut [f64],
    gravity: &mut [f64],
) {
    let n = model.dof();
    let links = &mut data.planar[..n];
    let ag = PlanarMotion::new(0.0, -pl.gravity);
    for i in 0..n {
        let parent = model.parents[i];
        place(&pl.bodies[i], parent, links, q[i], i);
        links[i].inertia = world_inertia(&pl.bodies[i], &links[i]);
        advance(parent, links, qd[i], i);
        links[i].force = bias_force(&links[i].inertia, &links[i], &ag);
    }
    let (mass, bias, gravity) = (&mut mass[..n * n], &mut bias[..n], &mut gravity[..n]);
    let a = -pl.gravity;
    if !model.is_chain {
        mass.fill(0.0);
        for l in links.iter_mut() {
            l.composite = l.inertia;
        }
    }
    // For a chain the composite and the force of link i are running sums from the tip.
    let (mut ic, mut f) = (PlanarInertia::default(), PlanarForce::default());
    for i in (0..n).rev() {
        if model.is_chain {
            ic = ic.add(&links[i].inertia);
            f = f.add(&links[i].force);
            links[i].composite = ic;
            links[i].force = f;
        } else {
            (ic, f) = (links[i].composite, links[i].force);
            if let Some(p) = model.parents[i] {
                links[p].composite = links[p].composite.add(&ic);
                links[p].force = links[p].force.add(&f);
            }
        }
        let s = links[i].subspace;
        bias[i] = s.dot(&f);
        gravity[i] = s.angular * cross(&ic.first_moment, &a) + ic.mass * s.linear.dot(&a);
        // Column i, rows of i and its ancestors: M_ki = S_kᵀ I^c_i S_i; the row by symmetry.
        let fi = ic.mul_motion(&s);
        mass[i * n + i] = s.dot(&fi);
        if model.is_chain {
            for (k, l) in links[..i].iter().enumerate() {
                let v = l.subspace.dot(&fi);
                mass[i * n + k] = v;
                mass[k * n + i] = v;
            }
        } else {
            let mut j = model.parents[i];
            while let Some(k) = j {
                let v = links[k].subspace.dot(&fi);
                mass[i * n + k] = v;
                mass[k * n + i] = v;
                j = model.parents[k];
            }
        }
    }
}

/// [`evaluation_terms`] for a serial chain (λ(i) = i − 1) of `N` joints, `N` a compile-time
/// constant (fixed arrays: no bounds checks, loops of known length), with the joints' armature
/// and damping added as [`BracedSystem::prepare`](crate::BracedSystem::prepare) adds them:
/// `mass` (N × N column-major) receives M̃ = M + J_m and `bias` n = h + g + D̃q̇, `gravity`
/// g. `bodies` and `g` are [`Planar::bodies`] and [`Planar::gravity`]. The same operations in
/// the same order as [`evaluation_terms`] followed by those additions (bit for bit). Of the
/// planar buffers it fills what is read after it (by the contact rows, the point functions and
/// the controller): placements, subspaces, velocities and bias accelerations; the world
/// inertias, composites and forces stay on the stack.
#[inline(always)]
pub(crate) fn chain_terms<const N: usize>(
    (bodies, g): (&[PlanarBody; N], Vector2<f64>),
    links: &mut [PlanarLink; N],
    (q, qd): (&[f64; N], &[f64; N]),
    (armature, damping): (&[f64; N], &[f64; N]),
    (mass, bias, gravity): (&mut [f64], &mut [f64; N], &mut [f64; N]),
) {
    let ag = PlanarMotion::new(0.0, -g);
    let mut inertia = [PlanarInertia::default(); N];
    let mut force = [PlanarForce::default(); N];
    for i in 0..N {
        let parent = i.checked_sub(1);
        place(&bodies[i], parent, links, q[i], i);
        inertia[i] = world_inertia(&bodies[i], &links[i]);
        advance(parent, links, qd[i], i);
        force[i] = bias_force(&inertia[i], &links[i], &ag);
    }
    let mass = &mut mass[..N * N];
    let a = -g;
    // The composite and the force of link i are running sums from the tip.
    let (mut ic, mut f) = (PlanarInertia::default(), PlanarForce::default());
    for i in (0..N).rev() {
        ic = ic.add(&inertia[i]);
        f = f.add(&force[i]);
        let s = links[i].subspace;
        bias[i] = s.dot(&f) + damping[i] * qd[i];
        gravity[i] = s.angular * cross(&ic.first_moment, &a) + ic.mass * s.linear.dot(&a);
        // Column i, rows k ≤ i: M_ki = S_kᵀ I^c_i S_i; the row by symmetry.
        let fi = ic.mul_motion(&s);
        mass[i * N + i] = s.dot(&fi) + armature[i];
        for k in 0..i {
            let v = links[k].subspace.dot(&fi);
            mass[i * N + k] = v;
            mass[k * N + i] = v;
        }
    }
}

/// Writes the 6-D poses and subspaces (and with `velocities` the link velocities and bias
/// accelerations) of `data` from the current planar ones, for the public accessors of [`Data`].
pub(crate) fn embed_spatial(pl: &Planar, data: &mut Data, velocities: bool) {
    for (i, link) in data.planar.iter().enumerate() {
        data.poses[i] = Pose {
            rotation: pl.rotation(link.cos, link.sin),
            translation: pl.embed(&link.origin, pl.axial[i]),
        };
        data.subspaces[i] = embed_motion(pl, &link.subspace);
        if velocities {
            data.velocities[i] = embed_motion(pl, &link.velocity);
            data.bias_accelerations[i] = embed_motion(pl, &link.bias);
        }
    }
}

fn embed_motion(pl: &Planar, m: &PlanarMotion) -> Motion {
    let mut angular = Vector3::zeros();
    angular[pl.axis] = m.angular;
    Motion::new(angular, pl.embed(&m.linear, 0.0))
}

/// Link velocities and velocity-product accelerations (positions must be current).
pub(crate) fn velocities(model: &Model, data: &mut Data, qd: &[f64]) {
    for i in 0..model.dof() {
        advance(model.parents[i], &mut data.planar, qd[i], i);
    }
}

/// CRBA on current planar inertias: writes the mass matrix (composite inertias kept per link).
pub(crate) fn crba(model: &Model, data: &mut Data) {
    let n = model.dof();
    if model.is_chain {
        return crba_chain(data, n);
    }
    for link in data.planar.iter_mut() {
        link.composite = link.inertia;
    }
    let m = data.mass_matrix.as_mut_slice(); // column-major n × n
    if !model.is_chain {
        m.fill(0.0);
    }
    for i in (0..n).rev() {
        let ic = data.planar[i].composite;
        if let Some(p) = model.parents[i] {
            data.planar[p].composite = data.planar[p].composite.add(&ic);
        }
        let f = ic.mul_motion(&data.planar[i].subspace);
        m[i * n + i] = data.planar[i].subspace.dot(&f);
        let mut j = model.parents[i];
        while let Some(k) = j {
            let v = data.planar[k].subspace.dot(&f);
            m[i * n + k] = v;
            m[k * n + i] = v;
            j = model.parents[k];
        }
    }
}

/// [`crba`] for a serial chain: the composite of link i is the running sum from the tip, and
/// every joint before i is an ancestor.
fn crba_chain(data: &mut Data, n: usize) {
    let m = data.mass_matrix.as_mut_slice(); // column-major n × n
    let links = &mut data.planar[..n];
    let mut ic = PlanarInertia::default();
    for i in (0..n).rev() {
        ic = ic.add(&links[i].inertia);
        links[i].composite = ic;
        let f = ic.mul_motion(&links[i].subspace);
        // Column i, rows k ≤ i: M_ki = S_kᵀ I^c_i S_i; the row i by symmetry.
        for (k, l) in links[..=i].iter().enumerate() {
            let v = l.subspace.dot(&f);
            m[i * n + k] = v;
            m[k * n + i] = v;
        }
    }
}

/// Forward (accelerations, forces) and backward (torques) RNEA passes on current planar
/// kinematics, as the general `rnea_pass`: `qdd = None` means q̈ = 0, `gravity` adds the base
/// acceleration −g (in the plane). Writes `data.tau`.
pub(crate) fn rnea_pass(
    pl: &Planar,
    model: &Model,
    data: &mut Data,
    qdd: Option<&[f64]>,
    gravity: bool,
) {
    let n = model.dof();
    let ag = if gravity {
        PlanarMotion::new(0.0, -pl.gravity)
    } else {
        PlanarMotion::default()
    };
    for i in 0..n {
        let mut a = data.planar[i].bias.add(&ag);
        if let Some(qdd) = qdd {
            // u_i = u_λ + S_i q̈_i, kept apart from c_i so that children add only u.
            let up =
                model.parents[i].map_or(PlanarMotion::default(), |p| data.planar[p].acceleration);
            let u = up.add(&data.planar[i].subspace.scale(qdd[i]));
            data.planar[i].acceleration = u;
            a = a.add(&u);
        }
        let link = &mut data.planar[i];
        let v = link.velocity;
        link.force = link
            .inertia
            .mul_motion(&a)
            .add(&v.cross_force(&link.inertia.mul_motion(&v)));
    }
    for i in (0..n).rev() {
        let f = data.planar[i].force;
        data.tau[i] = data.planar[i].subspace.dot(&f);
        if let Some(p) = model.parents[i] {
            let fp = &mut data.planar[p].force;
            *fp = fp.add(&f);
        }
    }
}

impl PlanarForce {
    #[inline]
    fn add(&self, o: &Self) -> Self {
        PlanarForce {
            angular: self.angular + o.angular,
            linear: self.linear + o.linear,
        }
    }
}

/// Gravity torques from the composite inertias of the last [`crba`]:
/// `g_i = S_iᵀ I^c_i a_g = ω_i (h_i × a) + m_i v_i · a`, `a = −g` in the plane.
pub(crate) fn gravity_from_composites(pl: &Planar, model: &Model, data: &Data, out: &mut [f64]) {
    let a = -pl.gravity;
    for (i, o) in out.iter_mut().enumerate().take(model.dof()) {
        let c = &data.planar[i].composite;
        let s = &data.planar[i].subspace;
        *o = s.angular * cross(&c.first_moment, &a) + c.mass * s.linear.dot(&a);
    }
}

/// World position of a point: `p_k + R(θ_k) x` in the plane, the constant r_k along e_k.
pub(crate) fn point_position(
    pl: &Planar,
    model: &Model,
    data: &Data,
    point: PointId,
) -> Vector3<f64> {
    let link = &data.planar[model.point_links[point.0]];
    pl.embed(
        &link.transform(&pl.point_offset[point.0]),
        pl.point_axial[point.0],
    )
}

/// World velocity of a point, `v + ω J r` (no e_k component).
pub(crate) fn point_velocity(
    pl: &Planar,
    model: &Model,
    data: &Data,
    point: PointId,
) -> Vector3<f64> {
    let link = &data.planar[model.point_links[point.0]];
    let r = link.transform(&pl.point_offset[point.0]);
    pl.embed(&link.velocity.linear_at(&r), 0.0)
}

/// Drift J̇q̇ of a point, `c + α J r + ω J ṙ` with c the link's bias acceleration.
pub(crate) fn point_drift(pl: &Planar, model: &Model, data: &Data, point: PointId) -> Vector3<f64> {
    let link = &data.planar[model.point_links[point.0]];
    let r = link.transform(&pl.point_offset[point.0]);
    let rd = link.velocity.linear_at(&r);
    pl.embed(
        &(link.bias.linear_at(&r) + perp(&rd) * link.velocity.angular),
        0.0,
    )
}

/// Writes the point Jacobian into `out` (3 × s): columns `v_S + ω_S J r` in the plane rows,
/// zero in the e_k row and outside the point's support.
pub(crate) fn point_jacobian(
    pl: &Planar,
    model: &Model,
    data: &Data,
    point: PointId,
    out: &mut Matrix3xX<f64>,
) {
    let k = model.point_links[point.0];
    let r = data.planar[k].transform(&pl.point_offset[point.0]);
    jacobian_columns(pl, model, data, k, &r, out);
}

fn jacobian_columns(
    pl: &Planar,
    model: &Model,
    data: &Data,
    link: usize,
    r: &Vector2<f64>,
    out: &mut Matrix3xX<f64>,
) {
    let [a, b] = pl.plane;
    let cols = out.as_mut_slice(); // column-major 3 × s
    if model.is_chain {
        // Support = links 0..=link: every column written once, no fill.
        for (i, (col, l)) in cols.chunks_exact_mut(3).zip(&data.planar).enumerate() {
            let v = if i <= link {
                l.subspace.linear_at(r)
            } else {
                Vector2::zeros()
            };
            col[pl.axis] = 0.0;
            col[a] = v.x;
            col[b] = v.y;
        }
        return;
    }
    cols.fill(0.0);
    let mut j = Some(link);
    while let Some(i) = j {
        let v = data.planar[i].subspace.linear_at(r);
        cols[3 * i + a] = v.x;
        cols[3 * i + b] = v.y;
        j = model.parents[i];
    }
}

/// Gravity torques `g(q)` into `data.tau` (positions current): at rest only the masses and the
/// centres of mass matter, accumulated from the tips as composite mass m_i and first moment
/// h_i; `g_i = S_iᵀ (h_i × a, m_i a)` with `a = −g` in the plane.
pub(crate) fn gravity_torques(pl: &Planar, model: &Model, data: &mut Data) {
    for i in 0..model.dof() {
        let m = model.masses[i];
        let c = data.planar[i].transform(&pl.bodies[i].com);
        data.planar[i].composite = PlanarInertia {
            mass: m,
            first_moment: c * m,
            rotational: 0.0,
        };
    }
    let a = -pl.gravity;
    for i in (0..model.dof()).rev() {
        let c = data.planar[i].composite;
        let s = &data.planar[i].subspace;
        data.tau[i] = s.angular * cross(&c.first_moment, &a) + c.mass * s.linear.dot(&a);
        if let Some(p) = model.parents[i] {
            let cp = &mut data.planar[p].composite;
            *cp = cp.add(&c);
        }
    }
}

/// A point's motion on the planar path ([`point_motion`]): in-plane components (m, m/s, m/s²).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PointMotion {
    /// The link the point is fixed on.
    pub(crate) link: usize,
    /// r, ṙ = v + ω J r and the drift J̇q̇ = c + α J r + ω J ṙ in the plane.
    pub(crate) position: Vector2<f64>,
    pub(crate) velocity: Vector2<f64>,
    pub(crate) drift: Vector2<f64>,
    /// The constant world coordinate r_k along the axis.
    pub(crate) axial: f64,
}

impl PointMotion {
    /// (r, ṙ, J̇q̇) as world 3-vectors (ṙ and J̇q̇ have no e_k component).
    #[inline(always)]
    pub(crate) fn embed(&self, pl: &Planar) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        (
            pl.embed(&self.position, self.axial),
            pl.embed(&self.velocity, 0.0),
            pl.embed(&self.drift, 0.0),
        )
    }
}

/// Position, velocity and drift of a point (planar data current).
#[inline(always)]
pub(crate) fn point_motion(pl: &Planar, model: &Model, data: &Data, point: PointId) -> PointMotion {
    let k = model.point_links[point.0];
    let link = &data.planar[k];
    let r = link.transform(&pl.point_offset[point.0]);
    let v = &link.velocity;
    let rd = v.linear_at(&r);
    PointMotion {
        link: k,
        position: r,
        velocity: rd,
        drift: link.bias.linear_at(&r) + perp(&rd) * v.angular,
        axial: pl.point_axial[point.0],
    }
}

/// The point Jacobian's rows along two plane directions, `(d₀ᵀ J_p, d₁ᵀ J_p)`, column by
/// column: `out(j, [d₀·J_j, d₁·J_j])` for every joint j, zeros off the point's support. The
/// e_k row of J_p is zero, so the directions' e_k components do not matter; the sums are those
/// of the 3-D dot products with the zero term left out.
#[inline]
pub(crate) fn projected_jacobian(
    model: &Model,
    data: &Data,
    m: &PointMotion,
    d: [Vector2<f64>; 2],
    mut out: impl FnMut(usize, [f64; 2]),
) {
    let r = &m.position;
    if model.is_chain {
        for (j, l) in data.planar[..model.dof()].iter().enumerate() {
            out(j, chain_column(l, j, m, r, &d));
        }
        return;
    }
    for j in 0..model.dof() {
        out(j, [0.0; 2]);
    }
    let mut j = Some(m.link);
    while let Some(i) = j {
        out(i, projected_column(&data.planar[i], r, &d));
        j = model.parents[i];
    }
}

/// [`projected_jacobian`] on a serial chain of `N` links (`links`, N a compile-time constant:
/// loops of known length).
#[inline(always)]
pub(crate) fn projected_jacobian_chain<const N: usize>(
    links: &[PlanarLink; N],
    m: &PointMotion,
    d: [Vector2<f64>; 2],
    mut out: impl FnMut(usize, [f64; 2]),
) {
    for (j, l) in links.iter().enumerate() {
        out(j, chain_column(l, j, m, &m.position, &d));
    }
}

/// Column j of the projected Jacobian on a chain: zero past the point's link.
#[inline(always)]
fn chain_column(
    l: &PlanarLink,
    j: usize,
    m: &PointMotion,
    r: &Vector2<f64>,
    d: &[Vector2<f64>; 2],
) -> [f64; 2] {
    if j <= m.link {
        projected_column(l, r, d)
    } else {
        [0.0; 2]
    }
}

/// `(d₀·J_j, d₁·J_j)` with `J_j = v_S + ω_S J r` the column of joint j (link `l`) at r.
#[inline(always)]
fn projected_column(l: &PlanarLink, r: &Vector2<f64>, d: &[Vector2<f64>; 2]) -> [f64; 2] {
    let v = l.subspace.linear_at(r);
    [d[0].dot(&v), d[1].dot(&v)]
}

/// Position, velocity and drift of a point, and its Jacobian into `jac` (planar data current).
pub(crate) fn point_terms(
    pl: &Planar,
    model: &Model,
    data: &Data,
    point: PointId,
    jac: &mut Matrix3xX<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let m = point_motion(pl, model, data, point);
    jacobian_columns(pl, model, data, m.link, &m.position, jac);
    m.embed(pl)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-size chain pass against the generic pass followed by `prepare`'s armature and
    /// damping additions on the paper arm: the same operations in the same order, so M̃, n, g
    /// and the planar buffers agree bit for bit (compared as bits, so a sign of zero counts).
    #[test]
    fn chain_terms_match_evaluation_terms_bit_for_bit() {
        let model = Model::paper_arm();
        let pl = model.planar.clone().expect("the paper arm is planar");
        assert!(model.is_chain && model.dof() == 4);
        let bodies = pl.bodies.first_chunk::<4>().expect("four links");
        let (armature, damping) = ([0.01, 0.02, 0.0, 0.03], [0.1, 0.0, 0.2, 0.05]);
        let mut uniform = crate::testing::uniform(0x9e37_79b9_7f4a_7c15_u64);
        let (mut generic, mut fixed) = (model.create_data(), model.create_data());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for _ in 0..50 {
            let q: [f64; 4] = std::array::from_fn(|_| uniform(-3.0, 3.0));
            let qd: [f64; 4] = std::array::from_fn(|_| uniform(-4.0, 4.0));
            let (mut m1, mut n1, mut g1) = ([0.0; 16], [0.0; 4], [0.0; 4]);
            evaluation_terms(
                &pl,
                &model,
                &mut generic,
                (&q, &qd),
                &mut m1,
                &mut n1,
                &mut g1,
            );
            for j in 0..4 {
                m1[j * 4 + j] += armature[j];
                n1[j] += damping[j] * qd[j];
            }
            let (mut m2, mut n2, mut g2) = ([0.0; 16], [0.0; 4], [0.0; 4]);
            let links = <&mut [PlanarLink; 4]>::try_from(fixed.planar.as_mut_slice())
                .expect("one buffer per link");
            chain_terms(
                (bodies, pl.gravity),
                links,
                (&q, &qd),
                (&armature, &damping),
                (&mut m2, &mut n2, &mut g2),
            );
            assert_eq!(bits(&m1), bits(&m2), "M̃ at q = {q:?}");
            assert_eq!(bits(&n1), bits(&n2), "n at q = {q:?}");
            assert_eq!(bits(&g1), bits(&g2), "g at q = {q:?}");
            // The buffers that chain_terms fills, those read after it (its inertias,
            // composites and forces are intermediates of M̃, n and g, compared above).
            for (a, b) in generic.planar.iter().zip(&fixed.planar) {
                let link = |l: &PlanarLink| {
                    let (v, c) = (l.velocity, l.bias);
                    bits(&[
                        l.cos,
                        l.sin,
                        l.origin.x,
                        l.origin.y,
                        v.angular,
                        v.linear.x,
                        v.linear.y,
                        c.angular,
                        c.linear.x,
                        c.linear.y,
                        l.subspace.angular,
                        l.subspace.linear.x,
                        l.subspace.linear.y,
                    ])
                };
                assert_eq!(link(a), link(b), "planar buffers at q = {q:?}");
            }
        }
    }
}
