//! The four-link planar arm of the paper (section 4), built in.

use super::{Collision, DcMotor, Inertia, Inertial, Joint, Link, Model, ModelSpec, Point, Shape};
use std::f64::consts::PI;

/// The paper's arm as a model file (`models/paper_arm.toml`), embedded in the library.
pub const PAPER_ARM_TOML: &str = include_str!("../../models/paper_arm.toml");

/// The paper's initial joint angles (rad): (−0.2π, −0.6π, 0.8π, −0.4π).
pub const PAPER_INITIAL_Q: [f64; 4] = [-0.2 * PI, -0.6 * PI, 0.8 * PI, -0.4 * PI];

impl Model {
    /// The paper's arm: four thin uniform rods of 1 kg and 0.5 m in the world y–z plane, every
    /// joint about +x, each driven by a DC motor through a gear (table of section 4).
    ///
    /// At q = 0 every link points along +z; link frames sit at the joints. Named points:
    /// `"elbow"` (tip of link 2) and `"hand"` (tip of link 4). Joint damping D = 2.9 N·m·s/rad.
    /// Motors: K = 0.2 N·m/A, R = 0.6 Ω, L = 0.17 H, I_m = 1.64e-4 kg·m², k = 3, d_m = 0.1.
    /// Each rod's inertia about its centre is m l²/12 about the two perpendicular axes and 0
    /// about its own axis. Gravity is 9.81 m/s² along −z.
    ///
    /// Collision geometry (candidates for a scenario's obstacles, see
    /// [`contact::collision`](crate::contact::collision)), all of radius 0 like the paper's
    /// thin rods: spheres `"elbow"`, `"wrist"` (tip of link 3) and `"hand"` at the link tips,
    /// and capsules `"link2"`, `"link3"`, `"link4"` along those links. Against a plane a
    /// zero-radius capsule is its two ends, so the capsules add the tip of link 1 (`link2.a`)
    /// to the spheres; the other ends coincide with the spheres and are dropped as duplicates.
    /// Link 1 has no capsule: its base end sits on the table plane z = 0 at the fixed origin,
    /// a contact that would always touch and could never move. A positive radius is not used
    /// either: the braced elbow is held at z = 0, so a thick link 2 or 3 would start inside
    /// the table.
    ///
    /// Built in code; `models/paper_arm.toml` holds the same arm (a test checks they are equal).
    pub fn paper_arm() -> Model {
        let (mass, length) = (1.0, 0.5);
        let i_perp = mass * length * length / 12.0;
        let motor = DcMotor {
            torque_constant: 0.2,
            resistance: 0.6,
            inductance: 0.17,
            rotor_inertia: 1.64e-4,
            gear_ratio: 3.0,
            gear_damping: 0.1,
            voltage_limit: None,
            current_limit: None,
        };
        let links = (0..4)
            .map(|i| Link {
                name: format!("link{}", i + 1),
                parent: None,
                joint: Joint {
                    damping: 2.9,
                    motor: Some(motor),
                    ..Joint::revolute(
                        [1.0, 0.0, 0.0],
                        [0.0, 0.0, if i == 0 { 0.0 } else { length }],
                    )
                },
                inertial: Inertial {
                    mass,
                    com: [0.0, 0.0, length / 2.0],
                    inertia: Inertia::diagonal(i_perp, i_perp, 0.0),
                },
            })
            .collect();
        let point = |name: &str, link: &str| Point {
            name: name.into(),
            link: link.into(),
            position: [0.0, 0.0, length],
        };
        let spec = ModelSpec {
            name: "paper_arm".into(),
            gravity: [0.0, 0.0, -9.81],
            links,
            points: vec![point("elbow", "link2"), point("hand", "link4")],
            collisions: paper_collisions(length),
        };
        Model::new(spec).expect("the built-in paper arm is valid")
    }
}

/// The paper arm's collision geometry (see [`Model::paper_arm`]).
fn paper_collisions(length: f64) -> Vec<Collision> {
    let tip = [0.0, 0.0, length];
    let sphere = |name: &str, link: &str| Collision {
        name: name.into(),
        link: link.into(),
        shape: Shape::Sphere {
            center: tip,
            radius: 0.0,
        },
    };
    let capsule = |link: &str| Collision {
        name: link.into(),
        link: link.into(),
        shape: Shape::Capsule {
            a: [0.0; 3],
            b: tip,
            radius: 0.0,
        },
    };
    vec![
        sphere("elbow", "link2"),
        sphere("wrist", "link3"),
        sphere("hand", "link4"),
        capsule("link2"),
        capsule("link3"),
        capsule("link4"),
    ]
}
