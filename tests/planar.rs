//! The planar fast path against the general 6-D path as the oracle.
//!
//! `Model::general_path` switches the planar path off; on random states every algorithm and the
//! braced system's evaluation must agree to 1e-13 (scaled error), on the paper arm and on planar
//! variants that exercise what the planar path must get right: axes −e_k, placement rotations
//! about the axis, translations, centres of mass, products of inertia and points off the plane,
//! gravity with a component along the axis, another axis (z), and a branching tree.

mod support;

use bracing::model::{Inertia, JointType, ModelSpec, PAPER_INITIAL_Q};
use bracing::{Actuation, Model, PointId, dynamics};
use support::{
    assert_close, braced, elbow_on_table, plane_contact, random_state, rng, spatial7, tree,
};

const TOL: f64 = 1e-13;
const STATES: usize = 50;

/// A planar arm about ±e_z with everything the planar path must handle off the plane.
fn skewed_spec() -> ModelSpec {
    let mut spec = Model::paper_arm().spec().clone();
    spec.gravity = [0.4, -9.7, 1.3];
    for (i, link) in spec.links.iter_mut().enumerate() {
        let f = i as f64;
        link.joint.axis = [0.0, 0.0, if i % 2 == 0 { 1.0 } else { -2.0 }];
        link.joint.origin.xyz = [0.1 * f, 0.45 - 0.05 * f, 0.07 * f - 0.1];
        link.joint.origin.rpy = [0.0, 0.0, 0.3 * f - 0.4];
        link.inertial.com = [0.2, 0.05 * f, 0.03 - 0.02 * f];
        link.inertial.inertia = Inertia {
            ixx: 0.02,
            iyy: 0.03,
            izz: 0.04,
            ixy: 0.002,
            ixz: -0.003,
            iyz: 0.001,
        };
    }
    for (k, p) in spec.points.iter_mut().enumerate() {
        p.position = [0.1, 0.4, 0.05 * k as f64 - 0.02];
    }
    spec
}

/// [`skewed_spec`] with link 2 on link 0 and link 3 on link 1 (a tree).
fn tree_spec() -> ModelSpec {
    let mut spec = skewed_spec();
    let names: Vec<String> = spec.links.iter().map(|l| l.name.clone()).collect();
    spec.links[2].parent = Some(names[0].clone());
    spec.links[3].parent = Some(names[1].clone());
    spec
}

fn planar_models() -> Vec<(&'static str, Model)> {
    vec![
        ("paper_arm", Model::paper_arm()),
        ("skewed", Model::new(skewed_spec()).unwrap()),
        ("tree", Model::new(tree_spec()).unwrap()),
    ]
}

#[test]
fn planar_models_are_detected() {
    for (name, model) in planar_models() {
        assert!(model.is_planar(), "{name}");
        assert!(!model.general_path().is_planar(), "{name}");
        assert_eq!(model.general_path(), model, "{name}: same description");
    }
    assert!(!spatial7().is_planar());
    assert!(!tree().is_planar());
    type Edit = fn(&mut ModelSpec);
    let edits: [(&str, Edit); 4] = [
        ("a tilted axis", |s| {
            s.links[2].joint.axis = [1.0, 1e-9, 0.0]
        }),
        ("an axis along another coordinate", |s| {
            s.links[3].joint.axis = [0.0, 1.0, 0.0]
        }),
        ("a placement rotated off the axis", |s| {
            s.links[1].joint.origin.rpy = [0.0, 1e-6, 0.0]
        }),
        ("a prismatic joint", |s| {
            s.links[1].joint.kind = JointType::Prismatic
        }),
    ];
    for (what, edit) in edits {
        let mut spec = Model::paper_arm().spec().clone();
        edit(&mut spec);
        assert!(!Model::new(spec).unwrap().is_planar(), "{what}");
    }
}

#[test]
fn planar_dynamics_match_the_general_path() {
    for (seed, (name, planar)) in planar_models().into_iter().enumerate() {
        let general = planar.general_path();
        let (mut dp, mut dg) = (planar.create_data(), general.create_data());
        let mut rng = rng(1200 + seed as u64);
        let n = planar.dof();
        let points: Vec<PointId> = (0..planar.point_count()).map(PointId).collect();
        let close = |a: &[f64], b: &[f64], what: &str| {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert_close(*x, *y, TOL, &format!("{name}: {what}"));
            }
        };
        for _ in 0..STATES {
            let (q, qd, qdd) = random_state(&planar, &mut rng);
            let (q, qd, qdd) = (&q[..], &qd[..], &qdd[..]);
            let a = dynamics::rnea(&planar, &mut dp, q, qd, qdd)
                .unwrap()
                .clone();
            let b = dynamics::rnea(&general, &mut dg, q, qd, qdd).unwrap();
            close(a.as_slice(), b.as_slice(), "rnea");
            let a = dynamics::bias_forces(&planar, &mut dp, q, qd)
                .unwrap()
                .clone();
            let b = dynamics::bias_forces(&general, &mut dg, q, qd).unwrap();
            close(a.as_slice(), b.as_slice(), "bias forces");
            let a = dynamics::gravity_torques(&planar, &mut dp, q)
                .unwrap()
                .clone();
            let b = dynamics::gravity_torques(&general, &mut dg, q).unwrap();
            close(a.as_slice(), b.as_slice(), "gravity");
            let a = dynamics::crba_with_armature(&planar, &mut dp, q)
                .unwrap()
                .clone();
            let b = dynamics::crba_with_armature(&general, &mut dg, q).unwrap();
            close(a.as_slice(), b.as_slice(), "mass matrix");
            for &p in &points {
                let f = |m: &Model, d: &mut bracing::Data| {
                    let r = dynamics::point_position(m, d, q, p).unwrap();
                    let v = dynamics::point_velocity(m, d, q, qd, p).unwrap();
                    let c = dynamics::point_drift(m, d, q, qd, p).unwrap();
                    let j = dynamics::point_jacobian(m, d, q, p).unwrap().clone();
                    (r, v, c, j)
                };
                let (a, b) = (f(&planar, &mut dp), f(&general, &mut dg));
                close(a.0.as_slice(), b.0.as_slice(), "point position");
                close(a.1.as_slice(), b.1.as_slice(), "point velocity");
                close(a.2.as_slice(), b.2.as_slice(), "point drift");
                close(a.3.as_slice(), b.3.as_slice(), "point Jacobian");
            }
            dynamics::forward_velocity(&planar, &mut dp, q, qd).unwrap();
            dynamics::forward_velocity(&general, &mut dg, q, qd).unwrap();
            for i in 0..n {
                let (pa, pb) = (dp.link_pose(i).unwrap(), dg.link_pose(i).unwrap());
                close(pa.rotation.as_slice(), pb.rotation.as_slice(), "rotation");
                close(
                    pa.translation.as_slice(),
                    pb.translation.as_slice(),
                    "origin",
                );
                for (ma, mb, what) in [
                    (dp.link_velocity(i), dg.link_velocity(i), "velocity"),
                    (dp.joint_subspace(i), dg.joint_subspace(i), "subspace"),
                ] {
                    let (ma, mb) = (ma.unwrap(), mb.unwrap());
                    close(ma.angular.as_slice(), mb.angular.as_slice(), what);
                    close(ma.linear.as_slice(), mb.linear.as_slice(), what);
                }
            }
        }
    }
}

/// The braced system's evaluation (M̃, n, contact rows, a, bᵀ, q̈, f_n) on both paths.
#[test]
fn planar_braced_system_matches_the_general_path() {
    for (seed, (name, planar)) in planar_models().into_iter().enumerate() {
        let general = planar.general_path();
        let actuation = if planar.has_motors() {
            Actuation::Voltage
        } else {
            Actuation::Torque
        };
        // The skewed arms move in the x–y plane: a wall there, the table for the paper arm.
        let contact = if name == "paper_arm" {
            elbow_on_table(0.1)
        } else {
            plane_contact("elbow_on_wall", "elbow", [0.2, 1.0, 0.3], 0.0, 0.1)
        };
        let sp = braced(planar.clone(), std::slice::from_ref(&contact), actuation);
        let sg = braced(general, &[contact], actuation);
        let (mut dp, mut dg) = (sp.create_data(), sg.create_data());
        let mut rng = rng(1300 + seed as u64);
        let mut solved = 0;
        for k in 0..STATES {
            let (q, qd, u) = random_state(&planar, &mut rng);
            let q = if k == 0 { &PAPER_INITIAL_Q[..] } else { &q[..] };
            let i: Vec<f64> = qd.iter().map(|v| 0.3 * v).collect();
            let a = sp.forward_dynamics(&mut dp, q, &qd, &u, Some(&i));
            let b = sg.forward_dynamics(&mut dg, q, &qd, &u, Some(&i));
            match (a, b) {
                (Ok(()), Ok(())) => {}
                // A random state may be inconsistent (Painlevé); then on both paths alike.
                (Err(a), Err(b)) => {
                    assert_eq!(a.to_string(), b.to_string(), "{name}");
                    continue;
                }
                (a, b) => panic!("{name}: planar {a:?}, general {b:?}"),
            }
            let close = |x: &[f64], y: &[f64], what: &str| {
                for (x, y) in x.iter().zip(y) {
                    assert_close(*x, *y, TOL, &format!("{name}: {what}"));
                }
            };
            // The input-independent terms come straight from the planar passes.
            close(
                dp.mass_matrix().as_slice(),
                dg.mass_matrix().as_slice(),
                "M",
            );
            close(
                dp.nonlinear_effects().as_slice(),
                dg.nonlinear_effects().as_slice(),
                "n",
            );
            close(
                dp.gravity_torques().as_slice(),
                dg.gravity_torques().as_slice(),
                "g",
            );
            close(
                dp.contact_jacobian().as_slice(),
                dg.contact_jacobian().as_slice(),
                "J_c",
            );
            close(
                dp.sliding_jacobian().as_slice(),
                dg.sliding_jacobian().as_slice(),
                "J_t",
            );
            close(
                dp.constraint_drift().as_slice(),
                dg.constraint_drift().as_slice(),
                "gamma",
            );
            let (aa, ba) = dp.reaction_coefficients();
            let (ab, bb) = dg.reaction_coefficients();
            close(aa.as_slice(), ab.as_slice(), "a");
            close(ba.as_slice(), bb.as_slice(), "bT");
            // f_n = a − bᵀτ cancels: its rounding scales with |a| + Σ|b_j τ_j|, not |f_n|.
            let tau = dg.joint_torques();
            for c in 0..aa.len() {
                let scale = ab[c].abs()
                    + (0..tau.len())
                        .map(|j| (bb[(c, j)] * tau[j]).abs())
                        .sum::<f64>();
                let err = (dp.normal_forces()[c] - dg.normal_forces()[c]).abs() / scale.max(1.0);
                assert!(err <= TOL, "{name}: f_n scaled error {err:e}");
            }
            close(dp.qdd().as_slice(), dg.qdd().as_slice(), "qdd");
            solved += 1;
        }
        assert!(
            solved >= STATES / 2,
            "{name}: only {solved} consistent states"
        );
    }
}
