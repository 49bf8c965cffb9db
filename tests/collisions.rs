//! Collision candidates: the model's spheres and capsules against a scenario's
//! obstacles, as contacts.
//!
//! Oracles: gaps, normals and rates computed here from the link poses alone (the centres
//! transformed by hand, a capsule's segment sampled densely, the closed-form planar tips of the
//! paper arm), finite differences for the gap rate; the paper scenario file for
//! `paper_collisions.toml`.

mod support;

use bracing::contact::collision::{Gap, candidate_gaps, contact_gap};
use bracing::contact::{ObstacleSpec, Plane, Sphere, SurfaceSpec, candidate_contacts};
use bracing::model::{Collision, PAPER_INITIAL_Q, Shape};
use bracing::{Contact, Data, Error, Model, Scenario, dynamics};
use nalgebra::Vector3;
use rand::RngExt;
use support::{package_path, random_state, rng, tree};

fn table() -> SurfaceSpec {
    SurfaceSpec::Plane(Plane {
        normal: [0.0, 0.0, 1.0],
        offset: 0.0,
    })
}

fn obstacle(name: &str, surface: SurfaceSpec) -> ObstacleSpec {
    ObstacleSpec {
        name: name.into(),
        surface,
        friction: 0.2,
        static_friction: Some(0.3),
        restitution: 0.5,
    }
}

/// The world position of a link-fixed point, from the link's pose alone.
fn world(data: &Data, link: usize, x: &[f64; 3]) -> Vector3<f64> {
    let pose = data.link_pose(link).unwrap();
    pose.rotation * Vector3::from(*x) + pose.translation
}

/// The signed distance of a ball of radius `r` about `c` from a surface (the independent gap)
/// and the unit normal pointing from the surface to the ball.
fn ball_gap(surface: &SurfaceSpec, c: &Vector3<f64>, r: f64) -> (f64, Vector3<f64>) {
    match surface {
        SurfaceSpec::Plane(p) => {
            let n = Vector3::from(p.normal);
            let n = n / n.norm();
            (n.dot(c) - p.offset - r, n)
        }
        SurfaceSpec::Sphere(s) => {
            let d = c - Vector3::from(s.center);
            if s.inside {
                (s.radius - d.norm() - r, -d / d.norm())
            } else {
                (d.norm() - s.radius - r, d / d.norm())
            }
        }
    }
}

/// The gap of a capsule: the smallest gap of the balls about 2001 points of its segment (which
/// include the ends).
fn capsule_gap(surface: &SurfaceSpec, a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> f64 {
    (0..=2000)
        .map(|k| {
            let s = k as f64 / 2000.0;
            ball_gap(surface, &(a + (b - a) * s), r).0
        })
        .fold(f64::INFINITY, f64::min)
}

/// The model with random spheres and capsules (positive radii, centres off the links) on every
/// link.
fn with_random_collisions(model: &Model, seed: u64) -> Model {
    let mut g = rng(seed);
    let mut spec = model.spec().clone();
    spec.collisions.clear();
    let v = |g: &mut rand_chacha::ChaCha8Rng| [0, 1, 2].map(|_| g.random_range(-0.3..0.3));
    for (i, link) in model.links().iter().enumerate() {
        spec.collisions.push(Collision {
            name: format!("ball{i}"),
            link: link.name.clone(),
            shape: Shape::Sphere {
                center: v(&mut g),
                radius: g.random_range(0.0..0.05),
            },
        });
        spec.collisions.push(Collision {
            name: String::new(),
            link: link.name.clone(),
            shape: Shape::Capsule {
                a: v(&mut g),
                b: v(&mut g),
                radius: g.random_range(0.0..0.05),
            },
        });
    }
    Model::new(spec).unwrap()
}

/// Gaps, normals and gap rates of sphere and capsule candidates against a tilted plane, a ball
/// and a bowl, on random states of the paper arm (planar path) and the tree (general path).
#[test]
fn gaps_normals_and_rates_match_an_independent_computation() {
    let plane = SurfaceSpec::Plane(Plane {
        normal: [0.3, -0.4, 1.2],
        offset: -0.2,
    });
    let ball = SurfaceSpec::Sphere(Sphere {
        center: [0.1, 0.4, 0.2],
        radius: 0.3,
        inside: false,
    });
    let bowl = SurfaceSpec::Sphere(Sphere {
        center: [0.0, 0.1, 0.3],
        radius: 2.5,
        inside: true,
    });
    let mut checked = 0;
    for (seed, base) in [(1, Model::paper_arm()), (2, tree())] {
        let model = with_random_collisions(&base, seed);
        // A capsule may touch a ball between its ends: the spheres only, there.
        let spheres_only = {
            let mut spec = model.spec().clone();
            spec.collisions
                .retain(|c| matches!(c.shape, Shape::Sphere { .. }));
            Model::new(spec).unwrap()
        };
        let mut data = model.create_data();
        let mut g = rng(seed + 10);
        for surface in [plane, ball, bowl] {
            let m = if surface == ball {
                &spheres_only
            } else {
                &model
            };
            let contacts = candidate_contacts(m, &[obstacle("o", surface)], &[]).unwrap();
            // Every candidate has its contact: the random centres are all distinct.
            assert_eq!(contacts.len(), m.candidates().len());
            for _ in 0..20 {
                let (q, qd, _) = random_state(m, &mut g);
                dynamics::forward_kinematics(m, &mut data, &q).unwrap();
                let gaps: Vec<Gap> = contacts
                    .iter()
                    .map(|c| contact_gap(m, &mut data, c, &q, &qd).unwrap())
                    .collect();
                dynamics::forward_kinematics(m, &mut data, &q).unwrap();
                for (k, col) in m.spec().collisions.iter().enumerate() {
                    let link = m.link_index(&col.link).unwrap();
                    let ours: Vec<&Gap> = contacts
                        .iter()
                        .zip(&gaps)
                        .filter(|(c, _)| c.collision() == Some(k))
                        .map(|(_, g)| g)
                        .collect();
                    match col.shape {
                        Shape::Sphere { center, radius } => {
                            let c = world(&data, link, &center);
                            let (gap, normal) = ball_gap(&surface, &c, radius);
                            assert_eq!(ours.len(), 1);
                            assert!(
                                (ours[0].gap - gap).abs() < 1e-12,
                                "{} vs {gap}",
                                ours[0].gap
                            );
                            assert!((ours[0].normal - normal).norm() < 1e-12);
                        }
                        Shape::Capsule { a, b, radius } => {
                            let (a, b) = (world(&data, link, &a), world(&data, link, &b));
                            let gap = capsule_gap(&surface, &a, &b, radius);
                            assert_eq!(ours.len(), 2);
                            let min = ours[0].gap.min(ours[1].gap);
                            assert!((min - gap).abs() < 1e-12, "{min} vs {gap}");
                        }
                    }
                    checked += 1;
                }
                // The gap rate against central differences of the independent gap along q̇.
                let h = 1e-6;
                for (c, g) in contacts.iter().zip(&gaps) {
                    let cand = m
                        .candidates()
                        .iter()
                        .find(|x| x.point == c.point())
                        .unwrap();
                    let center = cand.center.into();
                    let mut at = |t: f64| {
                        let qt: Vec<f64> = q.iter().zip(&qd).map(|(q, v)| q + t * v).collect();
                        dynamics::forward_kinematics(m, &mut data, &qt).unwrap();
                        ball_gap(&surface, &world(&data, cand.link, &center), cand.radius).0
                    };
                    let fd = (at(h) - at(-h)) / (2.0 * h);
                    assert!((fd - g.rate).abs() < 1e-7, "rate {} vs {fd}", g.rate);
                }
            }
        }
    }
    assert!(checked > 500, "{checked}");
}

/// The paper arm's collision geometry, in code and in its file.
#[test]
fn paper_arm_candidates() {
    let code = Model::paper_arm();
    let file = Model::from_file(package_path("models/paper_arm.toml")).unwrap();
    assert_eq!(code, file);
    let names: Vec<&str> = code.candidates().iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "elbow", "wrist", "hand", "link2.a", "link2.b", "link3.a", "link3.b", "link4.a",
            "link4.b"
        ]
    );
    // Candidate centres are points after the named ones; the named points are unchanged.
    assert_eq!(code.point_count(), 2);
    for (k, c) in code.candidates().iter().enumerate() {
        assert_eq!(c.point.0, 2 + k);
        assert_eq!(c.radius, 0.0);
    }
    // The elbow sphere is the elbow point.
    let mut data = code.create_data();
    let q = PAPER_INITIAL_Q;
    let elbow = dynamics::point_position(&code, &mut data, &q, code.point_id("elbow").unwrap());
    let sphere =
        dynamics::point_position(&code, &mut data, &q, code.candidate("elbow").unwrap().point);
    assert_eq!(elbow.unwrap(), sphere.unwrap());
}

/// The planar tips of the paper arm (closed form): link k's tip is at
/// y = −Σ l sin(q₁ + … + q_i), z = Σ l cos(q₁ + … + q_i), i ≤ k.
fn tip(q: &[f64], k: usize) -> (f64, f64) {
    let mut phi = 0.0;
    let (mut y, mut z) = (0.0, 0.0);
    for qi in &q[..k] {
        phi += qi;
        y -= 0.5 * phi.sin();
        z += 0.5 * phi.cos();
    }
    (y, z)
}

/// `scenarios/paper_collisions.toml` is the paper scenario plus the table as obstacle, and
/// builds the expected candidate contacts with the right names, surfaces, coefficients and
/// gaps; `scenarios/paper.toml` keeps collisions off.
#[test]
fn paper_collisions_scenario_builds_the_candidate_contacts() {
    let sc = Scenario::from_file(package_path("scenarios/paper_collisions.toml")).unwrap();
    let mut paper = Scenario::from_file(package_path("scenarios/paper.toml")).unwrap();
    assert!(paper.obstacles.is_empty());
    assert_eq!(paper.system().unwrap().contact_count(), 1);
    paper.name = "paper_collisions".into();
    paper.obstacles = vec![ObstacleSpec {
        name: "table".into(),
        surface: table(),
        friction: 0.1,
        static_friction: None,
        restitution: 0.0,
    }];
    assert_eq!(sc, paper);

    let system = sc.system().unwrap();
    let names: Vec<&str> = system.contacts().iter().map(|c| c.name()).collect();
    // The elbow's candidates (its sphere, the ends of links 2 and 3 there) are held by
    // elbow_on_table; the other capsule ends repeat the wrist and hand spheres.
    assert_eq!(
        names,
        [
            "elbow_on_table",
            "wrist/table",
            "hand/table",
            "link2.a/table"
        ]
    );
    let braced = &system.contacts()[0];
    assert!(!braced.is_candidate() && braced.is_bilateral());
    let model = system.model();
    let mut data = model.create_data();
    let q = PAPER_INITIAL_Q;
    let qd = [0.3, -0.2, 0.5, 0.1];
    let links = [3, 4, 1]; // wrist: tip of link 3; hand: link 4; link2.a: tip of link 1
    for (c, k) in system.contacts()[1..].iter().zip(links) {
        assert!(c.is_candidate());
        assert!(!c.is_bilateral());
        assert_eq!(
            (c.friction(), c.static_friction(), c.restitution()),
            (0.1, 0.1, 0.0)
        );
        assert!(c.spec().is_none());
        let g = contact_gap(model, &mut data, c, &q, &qd).unwrap();
        let (_, z) = tip(&q, k);
        assert!((g.gap - z).abs() < 1e-12, "{}: {} vs {z}", c.name(), g.gap);
        assert_eq!(g.normal, Vector3::new(0.0, 0.0, 1.0));
        // ż of the tip, by central differences of the closed form.
        let h = 1e-6;
        let zt = |t: f64| {
            let qt: Vec<f64> = q.iter().zip(&qd).map(|(q, v)| q + t * v).collect();
            tip(&qt, k).1
        };
        assert!((g.rate - (zt(h) - zt(-h)) / (2.0 * h)).abs() < 1e-8);
    }
    // At the paper's start the wrist is above the table and the elbow on it.
    assert!(tip(&q, 3).1 > 0.0 && tip(&q, 2).1.abs() < 1e-12);
}

/// The per-step check: the candidate gaps from the step's kinematics equal the gaps computed
/// on their own, and nothing else is counted.
#[test]
fn candidate_gaps_from_the_prepared_kinematics() {
    // Four candidates on a floor below the arm and no other contact, so that the four rows
    // are independent and the system prepares.
    let mut sc = Scenario::paper();
    sc.contacts.clear();
    sc.obstacles = vec![obstacle(
        "floor",
        SurfaceSpec::Plane(Plane {
            normal: [0.0, 0.0, 1.0],
            offset: -0.4,
        }),
    )];
    let system = sc.system().unwrap();
    let names: Vec<&str> = system.contacts().iter().map(|c| c.name()).collect();
    assert_eq!(
        names,
        ["elbow/floor", "wrist/floor", "hand/floor", "link2.a/floor"]
    );
    let mut sd = system.create_data();
    let mut out = [0.0; 4];
    assert!(matches!(
        candidate_gaps(system.model(), &sd, system.contacts(), &mut out),
        Err(Error::NotPrepared { .. })
    ));
    let mut data = system.model().create_data();
    let mut g = rng(7);
    let mut prepared = 0;
    let mut good = Vec::new();
    for _ in 0..10 {
        let q: Vec<f64> = PAPER_INITIAL_Q
            .iter()
            .map(|q| q + g.random_range(-0.1..0.1))
            .collect();
        let qd = [0.0; 4];
        if system.prepare(&mut sd, &q, &qd).is_err() {
            continue;
        }
        prepared += 1;
        good.clone_from(&q);
        candidate_gaps(system.model(), &sd, system.contacts(), &mut out).unwrap();
        for (c, gap) in system.contacts().iter().zip(out) {
            let (_, z) = tip(
                &q,
                match c.name() {
                    "elbow/floor" => 2,
                    "wrist/floor" => 3,
                    "hand/floor" => 4,
                    _ => 1,
                },
            );
            assert!((gap - (z + 0.4)).abs() < 1e-12);
            let own = contact_gap(system.model(), &mut data, c, &q, &qd).unwrap();
            assert!((gap - own.gap).abs() < 1e-15);
        }
    }
    assert!(prepared >= 5, "{prepared}");
    // (At the paper's start link 3 is upright, so the wrist's row depends on the others.)
    system.prepare(&mut sd, &good, &[0.0; 4]).unwrap();
    assert!(matches!(
        candidate_gaps(system.model(), &sd, system.contacts(), &mut [0.0; 3]),
        Err(Error::DimensionMismatch { .. })
    ));
}

fn paper_toml_with(collisions: &str) -> String {
    format!(
        "{}\n{collisions}",
        std::fs::read_to_string(package_path("models/paper_arm.toml"))
            .unwrap()
            .split("# Collision geometry")
            .next()
            .unwrap()
    )
}

/// Bad collision geometry and bad obstacles give typed errors naming the field.
#[test]
fn bad_collisions_and_obstacles_are_named() {
    let parse = |extra: &str| Model::from_toml_str(&paper_toml_with(extra)).unwrap_err();
    let negative = parse(
        "[[collisions]]\nlink = \"link3\"\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.5], radius = -0.01 }\n",
    );
    assert!(matches!(negative, Error::Parse { .. }), "{negative}");
    assert!(
        negative.to_string().contains("collisions[0].shape"),
        "{negative}"
    );
    let zero_length = parse(
        "[[collisions]]\nlink = \"link3\"\nshape = { type = \"capsule\", a = [0.0, 0.0, 0.5], b = [0.0, 0.0, 0.5], radius = 0.0 }\n",
    );
    let text = zero_length.to_string();
    assert!(
        text.contains("collisions[0].shape.b") && text.contains("length"),
        "{text}"
    );
    let unknown_link = parse(
        "[[collisions]]\nlink = \"link9\"\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.5], radius = 0.0 }\n",
    );
    let text = unknown_link.to_string();
    assert!(
        text.contains("collisions[0].link") && text.contains("link9"),
        "{text}"
    );
    let duplicate = parse(
        "[[collisions]]\nname = \"w\"\nlink = \"link3\"\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.5], radius = 0.0 }\n\
         [[collisions]]\nname = \"w\"\nlink = \"link4\"\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.5], radius = 0.0 }\n",
    );
    let text = duplicate.to_string();
    assert!(
        text.contains("collisions[1].name") && text.contains("duplicate"),
        "{text}"
    );
    let unknown_field = parse(
        "[[collisions]]\nlink = \"link3\"\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.5], radius = 0.0, colour = 1 }\n",
    );
    assert!(
        unknown_field.to_string().contains("colour"),
        "{unknown_field}"
    );

    // Obstacles in a scenario file.
    let scenario =
        std::fs::read_to_string(package_path("scenarios/paper_collisions.toml")).unwrap();
    let edit = |from: &str, to: &str| {
        assert!(scenario.contains(from));
        Scenario::from_toml_str(&scenario.replacen(from, to, 1))
    };
    let e = edit(
        "restitution = 0.0\n\n[controller]",
        "restitution = 0.0\nbounce = 1.0\n\n[controller]",
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Parse { .. }) && e.to_string().contains("bounce"),
        "{e}"
    );
    let system_error =
        |from: &str, to: &str| edit(from, to).unwrap().system().unwrap_err().to_string();
    let e = system_error(
        "restitution = 0.0\n\n[controller]",
        "restitution = 1.5\n\n[controller]",
    );
    assert!(e.contains("obstacles[0].restitution"), "{e}");
    let e = system_error(
        "friction = 0.1\nrestitution",
        "friction = 0.3\nstatic_friction = 0.2\nrestitution",
    );
    assert!(
        e.contains("obstacles[0].static_friction") && e.contains("μ_s ≥ μ_k"),
        "{e}"
    );
    let e = system_error(
        "friction = 0.1\nrestitution",
        "friction = -0.1\nrestitution",
    );
    assert!(e.contains("obstacles[0].friction"), "{e}");
    let e = system_error("name = \"table\"", "name = \"\"");
    assert!(e.contains("obstacles[0].name"), "{e}");

    // A capsule against the outside of a sphere is refused, naming the pair; a ball that does
    // not fit in a bowl too.
    let model = Model::paper_arm();
    let ball = SurfaceSpec::Sphere(Sphere {
        center: [0.0, 0.5, 0.0],
        radius: 0.1,
        inside: false,
    });
    let e = candidate_contacts(&model, &[obstacle("ball", ball)], &[]).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }));
    assert!(e.to_string().contains("link2.a/ball"), "{e}");
    let mut spec = model.spec().clone();
    spec.collisions.truncate(3);
    if let Shape::Sphere { radius, .. } = &mut spec.collisions[1].shape {
        *radius = 0.2;
    }
    let thick = Model::new(spec).unwrap();
    let bowl = SurfaceSpec::Sphere(Sphere {
        center: [0.0; 3],
        radius: 0.2,
        inside: true,
    });
    let e = candidate_contacts(&thick, &[obstacle("bowl", bowl)], &[]).unwrap_err();
    assert!(e.to_string().contains("wrist/bowl"), "{e}");
    let twice = [obstacle("t", table()), obstacle("t", table())];
    let e = candidate_contacts(&model, &twice, &[]).unwrap_err();
    assert!(e.to_string().contains("obstacles[1].name"), "{e}");
}

/// A candidate whose centre is a scenario contact's point is skipped on that contact's surface
/// only; coincidence follows joints (the base of link 3 is the tip of link 2).
#[test]
fn coincident_candidates_are_skipped_on_the_same_surface_only() {
    let model = Model::paper_arm();
    let elbow = Contact::new(&model, &support::elbow_on_table(0.1)).unwrap();
    let on_table = candidate_contacts(
        &model,
        &[obstacle("t", table())],
        std::slice::from_ref(&elbow),
    )
    .unwrap();
    let names: Vec<&str> = on_table.iter().map(|c| c.name()).collect();
    assert_eq!(names, ["wrist/t", "hand/t", "link2.a/t"]);
    let wall = SurfaceSpec::Plane(Plane {
        normal: [0.0, -1.0, 0.0],
        offset: -2.0,
    });
    let on_wall = candidate_contacts(&model, &[obstacle("w", wall)], &[elbow]).unwrap();
    let names: Vec<&str> = on_wall.iter().map(|c| c.name()).collect();
    assert_eq!(names, ["elbow/w", "wrist/w", "hand/w", "link2.a/w"]);
    for c in &on_wall {
        assert_eq!(
            (c.friction(), c.static_friction(), c.restitution()),
            (0.2, 0.3, 0.5)
        );
        assert!(!c.is_bilateral());
    }
}
