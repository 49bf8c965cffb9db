//! What bracing buys: disturbances and imperfect knowledge, the unbraced baseline,
//! the effort metrics of the summary, scenario edits by path.
//!
//! Every test prints the figures it measures (run with `--nocapture`).

use bracing::sim::{ControllerModel, ControllerSpec, Disturbances, Scenario, Summary};
use bracing::{Error, SimulationResult};

/// The paper scenario, `duration` s long.
fn paper(duration: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.simulation.duration = duration;
    sc
}

fn noisy(duration: f64, seed: u64) -> Scenario {
    let mut sc = paper(duration);
    sc.disturbances = Disturbances {
        seed,
        torque_sigma: vec![0.5, 0.4, 0.3, 0.2],
        q_sigma: vec![1e-4; 4],
        qd_sigma: vec![1e-3; 4],
    };
    sc
}

fn bits(r: &SimulationResult) -> Vec<u64> {
    let ts = &r.series;
    [&ts.q, &ts.qd, &ts.tau, &ts.f_n, &ts.f_n_held]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn noise_is_reproducible_bit_for_bit_and_seeds_differ() {
    let a = noisy(1.0, 7).run().unwrap();
    let b = noisy(1.0, 7).run().unwrap();
    let c = noisy(1.0, 8).run().unwrap();
    assert_eq!(bits(&a), bits(&b), "same seed, different bits");
    let d = max_diff(&a.series.q, &c.series.q);
    println!("seeds 7 and 8: max |Δq| = {d:.3e} rad");
    assert!(d > 1e-9, "different seeds gave the same run");
    // Through a scenario file, too.
    let text = noisy(1.0, 7).to_toml_string().unwrap();
    let e = Scenario::from_toml_str(&text).unwrap().run().unwrap();
    assert_eq!(bits(&a), bits(&e), "the file's run differs");
}

#[test]
fn exact_model_and_no_noise_equal_todays_run() {
    let plain = paper(2.0).run().unwrap();
    // An exact controller model and zero σ take the perturbed path (its own system and data).
    let mut exact = paper(2.0);
    exact.controller_model = Some(ControllerModel::default());
    exact.disturbances.torque_sigma = vec![0.0; 4];
    exact.disturbances.q_sigma = vec![0.0; 4];
    let r = exact.run().unwrap();
    let ts = (&plain.series, &r.series);
    let d = [
        max_diff(&ts.0.q, &ts.1.q),
        max_diff(&ts.0.qd, &ts.1.qd),
        max_diff(&ts.0.f_n, &ts.1.f_n),
        max_diff(&ts.0.tau, &ts.1.tau),
    ];
    println!("exact controller model, no noise: max |Δ| (q, qd, f_n, tau) = {d:?}");
    assert!(d.iter().all(|&x| x <= 1e-12), "{d:?}");
}

/// With torque noise w only the plant knows, f_n at a sample is f_nd − bᵀw: the controller set
/// `a − bᵀτ = f_nd` exactly, the plant applied τ + w.
#[test]
fn torque_noise_moves_f_n_by_minus_bt_w() {
    let mut sc = paper(2.0);
    sc.disturbances = Disturbances {
        seed: 3,
        torque_sigma: vec![0.5, 0.4, 0.3, 0.2],
        ..Default::default()
    };
    let r = sc.run().unwrap();
    let system = sc.system().unwrap();
    let mut sd = system.create_data();
    let km = system.motor_torque_constants().to_vec();
    let f_nd = 30.0;
    let (mut worst, mut biggest, mut sum_w2, mut count) = (0.0f64, 0.0f64, [0.0; 4], 0);
    let ts = &r.series;
    for k in 0..r.rows {
        let q = &ts.q[4 * k..4 * k + 4];
        let qd = &ts.qd[4 * k..4 * k + 4];
        // w = applied torque − the actuators' K_m i (current mode).
        let w: Vec<f64> = (0..4)
            .map(|j| ts.tau[4 * k + j] - km[j] * ts.input[4 * k + j])
            .collect();
        let (_, bt) = system.reaction_coefficients(&mut sd, q, qd).unwrap();
        let btw: f64 = (0..4).map(|j| bt[(0, j)] * w[j]).sum();
        let err = (ts.f_n[k] - f_nd) - (-btw);
        worst = worst.max(err.abs());
        biggest = biggest.max(btw.abs());
        for j in 0..4 {
            sum_w2[j] += w[j] * w[j];
        }
        count += 1;
    }
    let sd_w: Vec<f64> = sum_w2.iter().map(|s| (s / count as f64).sqrt()).collect();
    println!(
        "f_n − f_nd + bᵀw: max {worst:.2e} N over {count} samples (max |bᵀw| {biggest:.3} N); \
         sample σ of w {sd_w:.3?} (set 0.5, 0.4, 0.3, 0.2)"
    );
    assert!(worst <= 1e-12, "{worst}");
    assert!(biggest > 0.1, "the noise did not reach the force");
    for (s, want) in sd_w.iter().zip([0.5, 0.4, 0.3, 0.2]) {
        assert!((s / want - 1.0).abs() < 0.1, "σ {s} against {want}");
    }
}

#[test]
fn a_mismatched_mass_breaks_the_exact_force() {
    let summary = |scale: f64| {
        let mut sc = paper(2.0);
        sc.controller_model = Some(ControllerModel {
            mass_scale: scale,
            ..Default::default()
        });
        Summary::new(&sc.run().unwrap()).forces[0].sample_max
    };
    let (exact, off) = (summary(1.0), summary(1.1));
    println!("max |f_n − f_nd| at the samples: exact model {exact:.2e} N, masses +10% {off:.3} N");
    assert!(exact < 1e-9);
    assert!(off > 1e-2);
}

#[test]
fn bad_disturbances_are_named() {
    let mut sc = paper(0.1);
    sc.disturbances.torque_sigma = vec![0.1, -0.2, 0.0, 0.0];
    let e = sc.run().unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    assert!(e.to_string().contains("torque_sigma"), "{e}");
    assert!(e.to_string().contains("-0.2"), "{e}");
    let mut sc = paper(0.1);
    sc.disturbances.q_sigma = vec![0.1; 3];
    assert!(sc.run().unwrap_err().to_string().contains("q_sigma"));
    let mut sc = paper(0.1);
    sc.controller_model = Some(ControllerModel {
        mass_scale: 0.0,
        ..Default::default()
    });
    assert!(sc.run().unwrap_err().to_string().contains("mass_scale"));
}

#[test]
fn the_unbraced_baseline_tracks_the_hand_task() {
    // A reachable circle (radius 0.1 m), as the README's inverse-dynamics figure.
    let mut sc = paper(20.0);
    let edited = sc
        .with_value(
            "controller.tasks[0].trajectory.radius",
            serde_json::json!(0.1),
        )
        .unwrap();
    sc = edited;
    let free = sc.unbraced().unwrap();
    assert!(free.contacts.is_empty());
    let ControllerSpec::Bracing(spec) = &free.controller else {
        panic!()
    };
    assert!(spec.force_target.is_empty());
    let summary = Summary::new(&free.run().unwrap());
    let hand = &summary.tasks[0];
    println!(
        "unbraced hand error: RMS {:.3} mm, max {:.3} mm over the last 10 s; true RMS {:.3} mm",
        hand.rms * 1e3,
        hand.window_max * 1e3,
        summary.effort.hand_error_rms * 1e3
    );
    assert!(summary.forces.is_empty());
    assert!(hand.window_max < 1e-3, "{}", hand.window_max);
}

/// The true hand error against the distance written here from the recorded hand position and
/// the target channel.
#[test]
fn true_hand_error_matches_the_series() {
    let sc = noisy(12.0, 1);
    let r = sc.run().unwrap();
    let e = Summary::new(&r).effort;
    let target = r.telemetry_index("hand_target_x").unwrap();
    let nt = r.info.telemetry.len();
    let hand = r.point_index("hand").unwrap();
    let np = r.info.points.len();
    let err: Vec<f64> = (0..r.rows)
        .filter(|&k| r.series.t[k] >= 12.0 - 10.0 - 1e-9)
        .map(|k| {
            let p = &r.series.point_position[3 * (k * np + hand)..][..3];
            let d = &r.series.telemetry[k * nt + target..][..3];
            ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2) + (d[2] - p[2]).powi(2)).sqrt()
        })
        .collect();
    let rms = (err.iter().map(|x| x * x).sum::<f64>() / err.len() as f64).sqrt();
    let max = err.iter().fold(0.0f64, |m, x| m.max(*x));
    println!(
        "true hand error under noise: RMS {:.3} mm, max {:.3} mm",
        rms * 1e3,
        max * 1e3
    );
    assert!((e.hand_error_rms - rms).abs() <= 1e-12);
    assert!((e.hand_error_max - max).abs() <= 1e-12);
}

/// The effort figures against the recorded series: RMS and peak over the samples, the time
/// integrals the recorded ones (integrated at the RK4 stages) at the last sample. The
/// integrals themselves are checked against closed forms and the energy balance in
/// `tests/effort.rs`.
#[test]
fn effort_metrics_match_the_series() {
    for actuation in [
        bracing::Actuation::Current,
        bracing::Actuation::Voltage,
        bracing::Actuation::Torque,
    ] {
        let mut sc = paper(1.0);
        sc.actuation = actuation;
        let r = sc.run().unwrap();
        let e = Summary::new(&r).effort;
        let ts = &r.series;
        let n = r.rows;
        let at = |v: &[f64], k: usize, j: usize| v[4 * k + j];
        let tt = |k: usize| (0..4).map(|j| at(&ts.tau, k, j).powi(2)).sum::<f64>();
        let rms = ((0..n).map(tt).sum::<f64>() / n as f64).sqrt();
        let peak = ts.tau.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let last = |v: &[f64]| v[n - 1];
        println!(
            "{actuation:?}: τ RMS {:.4} N·m, ∫τᵀτ {:.4}, work {:.4} J, copper {:.4} J, electrical {:.4} J",
            e.torque_rms,
            e.torque_squared_integral,
            e.mechanical_work,
            e.copper_loss,
            e.electrical_energy
        );
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{what}: {a} vs {b}"
            );
        };
        close(e.torque_rms, rms, "torque RMS");
        close(e.torque_peak, peak, "torque peak");
        close(
            e.torque_squared_integral,
            last(&ts.torque_squared_integral),
            "∫τᵀτ",
        );
        close(e.mechanical_work, last(&ts.mechanical_work), "work");
        match actuation {
            bracing::Actuation::Voltage | bracing::Actuation::Current => {
                close(e.copper_loss, last(&ts.copper_loss), "copper");
                close(
                    e.electrical_energy,
                    last(&ts.electrical_energy),
                    "electrical",
                );
                assert!(e.copper_loss > 0.0);
            }
            bracing::Actuation::Torque => {
                assert!(e.copper_loss.is_nan() && e.electrical_energy.is_nan());
            }
        }
        if actuation == bracing::Actuation::Current {
            close(
                e.electrical_energy,
                e.copper_loss + e.mechanical_work,
                "current-mode electrical",
            );
        }
    }
}

#[test]
fn edits_by_path_are_checked() {
    let sc = paper(1.0);
    let moved = sc
        .with_value("contacts[0].surface.offset", serde_json::json!(0.05))
        .unwrap();
    let bracing::contact::SurfaceSpec::Plane(plane) = &moved.contacts[0].surface else {
        panic!()
    };
    assert_eq!(plane.offset, 0.05);
    let f = sc
        .with_value("controller.force_target[0]", serde_json::json!(20.0))
        .unwrap();
    let ControllerSpec::Bracing(spec) = &f.controller else {
        panic!()
    };
    assert_eq!(spec.force_target, vec![20.0]);
    let seeded = sc
        .with_value("disturbances.seed", serde_json::json!(5))
        .unwrap();
    assert_eq!(seeded.disturbances.seed, 5);
    assert!(seeded.controller_model.is_none());
    let heavier = sc
        .with_value("controller_model.mass_scale", serde_json::json!(1.1))
        .unwrap();
    assert_eq!(heavier.controller_model.unwrap().mass_scale, 1.1);
    for (path, needle) in [
        ("contacts[0].surface.offst", "offst"),
        ("contacts[3].friction", "out of range"),
        ("controler.form", "controler"),
        ("name[0]", "not a list"),
    ] {
        let e = sc.with_value(path, serde_json::json!(1.0)).unwrap_err();
        println!("{path}: {e}");
        assert!(e.to_string().contains(needle), "{e}");
    }
    assert!(
        sc.with_value("controller.force_target[0]", serde_json::json!("x"))
            .is_err()
    );
}

/// The rows of `record = n`: samples 0, n, 2n, … and the final one.
fn kept_rows(rows: usize, n: usize) -> Vec<usize> {
    let mut k: Vec<usize> = (0..rows).step_by(n).collect();
    if k.last() != Some(&(rows - 1)) {
        k.push(rows - 1);
    }
    k
}

#[test]
fn thinned_results_keep_every_nth_row_and_the_full_summary() {
    use bracing::sim::{SummaryOptions, sweep_cancellable, sweep_thinned};
    use std::sync::atomic::AtomicBool;
    let scs = [noisy(0.5, 1), noisy(0.5, 2)];
    let none = AtomicBool::new(false);
    let full = sweep_cancellable(&scs, Some(2), &|_, _| {}, &none).unwrap();
    for n in [7, 10, 1_000_000] {
        let thin = sweep_thinned(&scs, Some(2), &|_, _| {}, &none, n).unwrap();
        for (f, r) in full.iter().zip(&thin) {
            let (f, r) = (f.as_ref().unwrap(), r.as_ref().unwrap());
            let rows = kept_rows(f.rows, n);
            assert_eq!(r.rows, rows.len());
            assert!(r.rows < f.rows && *rows.last().unwrap() == f.rows - 1);
            r.check().unwrap();
            for (s, column, w) in r.series.columns(&r.info) {
                let whole = f.series.series(s.name).unwrap();
                let expected: Vec<u64> = rows
                    .iter()
                    .flat_map(|&k| whole[k * w..(k + 1) * w].iter().map(|x| x.to_bits()))
                    .collect();
                let got: Vec<u64> = column.iter().map(|x| x.to_bits()).collect();
                assert_eq!(got, expected, "series {}", s.name);
            }
            assert_eq!(r.events, f.events);
            // The full run's summary (the two runs differ only in wall-clock figures).
            let (sr, sf) = (Summary::new(r), Summary::new(f));
            assert_eq!(sr.samples, f.rows);
            let clockless = |s: Summary| Summary {
                wall_time: 0.0,
                real_time_factor: 0.0,
                ..s
            };
            assert_eq!(clockless(sr), clockless(sf));
            // Summarizing the thinned rows themselves would count fewer samples.
            let mut bare = r.clone();
            bare.thinning = None;
            assert_eq!(Summary::new(&bare).samples, rows.len());
            let other = SummaryOptions {
                force_window: 1.0,
                ..SummaryOptions::default()
            };
            let e = Summary::with_options(r, &other).unwrap_err();
            assert!(
                matches!(&e, Error::InvalidParameter { what, .. } if what == "force_window"),
                "{e}"
            );
            // JSON keeps the thinning and the summary.
            let back: SimulationResult =
                serde_json::from_str(&serde_json::to_string(r).unwrap()).unwrap();
            assert_eq!(Summary::new(&back), Summary::new(r));
        }
    }
    // n = 1 is the full result; n = 0 is refused, naming `record`.
    let one = sweep_thinned(&scs, Some(2), &|_, _| {}, &none, 1).unwrap();
    for (f, r) in full.iter().zip(&one) {
        let (f, r) = (f.as_ref().unwrap(), r.as_ref().unwrap());
        assert_eq!(bits(f), bits(r));
        assert!(r.thinning.is_none() && r.rows == f.rows);
        assert_eq!(f.series.t.len(), r.series.t.len());
    }
    let e = sweep_thinned(&scs, None, &|_, _| {}, &none, 0).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what == "record"),
        "{e}"
    );
    let r = full[0].as_ref().unwrap().clone();
    let e = r.thinned(0).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what == "record"),
        "{e}"
    );
}
