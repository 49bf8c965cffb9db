//! Decoupling of force and position (the paper's Figs. 4–5 claim), and what the motor
//! inductance costs the force.
//!
//! ```sh
//! cargo run --release --example decoupling
//! ```
//!
//! 1. Sweeps the hand gains (k_p, k_d) over a 4 × 3 grid for each controller form: the elbow
//!    force at the samples stays at 30 N (the largest deviation is printed per gain set) while
//!    the hand error changes.
//! 2. Runs the paper scenario in voltage mode with each voltage law (and current mode for
//!    reference) and prints the force error the inductance L = 0.17 H causes.
//!
//! Runs in parallel (rayon) with a progress bar; writes `out/decoupling.csv` and
//! `out/voltage_laws.csv`.

use bracing::control::{BracingForm, VoltageLaw};
use bracing::sim::{ControllerSpec, Scenario, Summary, sweep};
use bracing::{Actuation, SimulationResult};
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt::Write;
use std::path::Path;

const KP: [f64; 4] = [100.0, 200.0, 300.0, 500.0];
const KD: [f64; 3] = [20.0, 50.0, 80.0];
const FORMS: [BracingForm; 3] = [
    BracingForm::Paper,
    BracingForm::Priority,
    BracingForm::InverseDynamics,
];

fn bracing(sc: &mut Scenario) -> &mut bracing::control::BracingSpec {
    match &mut sc.controller {
        ControllerSpec::Bracing(b) => b,
        _ => unreachable!("the paper scenario uses the bracing controller"),
    }
}

fn run_all(label: &str, scenarios: &[Scenario]) -> Vec<SimulationResult> {
    let bar = ProgressBar::new(scenarios.len() as u64).with_style(
        ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} runs ({elapsed})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    let results =
        sweep(scenarios, None, &|done, _| bar.set_position(done as u64)).expect("thread pool");
    bar.finish_and_clear();
    results
        .into_iter()
        .zip(scenarios)
        .map(|(r, s)| r.unwrap_or_else(|e| panic!("{}: {e}", s.name)))
        .collect()
}

/// Largest |f_n − f_nd| at the samples over a run (N).
fn force_deviation(r: &SimulationResult) -> f64 {
    Summary::new(r)
        .forces
        .first()
        .map_or(f64::NAN, |f| f.sample_max)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all("out")?;
    // 1. Hand-gain sweep.
    let mut grid = Vec::new();
    for form in FORMS {
        for kp in KP {
            for kd in KD {
                let mut sc = Scenario::paper();
                sc.actuation = Actuation::Torque;
                let b = bracing(&mut sc);
                b.form = form;
                b.tasks[0].kp = kp;
                b.tasks[0].kd = kd;
                sc.name = format!("{form:?} kp={kp} kd={kd}");
                grid.push((form, kp, kd, sc));
            }
        }
    }
    let scenarios: Vec<Scenario> = grid.iter().map(|g| g.3.clone()).collect();
    let results = run_all("hand-gain sweep", &scenarios);
    let mut csv = String::new();
    writeln!(
        csv,
        "form,kp,kd,force_max_dev_samples,force_max_dev_held,hand_rms,hand_max,elbow_rms"
    )?;
    println!(
        "Hand-gain sweep, torque actuation, zero-order hold, K = 0.1 (errors over the last 10 s):"
    );
    println!(
        "{:<16} {:>6} {:>5} {:>22} {:>14} {:>14} {:>14}",
        "form", "k_p", "k_d", "max |f_n − 30| samples", "hand RMS", "hand max", "elbow RMS"
    );
    for ((form, kp, kd, _), r) in grid.iter().zip(&results) {
        let s = Summary::new(r);
        let (hand, elbow) = (&s.tasks[0], &s.tasks[1]);
        println!(
            "{:<16} {:>6} {:>5} {:>20.3e} N {:>11.3} mm {:>11.3} mm {:>11.3} mm",
            format!("{form:?}"),
            kp,
            kd,
            s.forces[0].sample_max,
            hand.rms * 1e3,
            hand.window_max * 1e3,
            elbow.rms * 1e3
        );
        writeln!(
            csv,
            "{form:?},{kp},{kd},{},{},{},{},{}",
            s.forces[0].sample_max, s.forces[0].held_max, hand.rms, hand.window_max, elbow.rms
        )?;
    }
    bracing::model::write_text(Path::new("out/decoupling.csv"), &csv)?;
    for form in FORMS {
        let devs: Vec<f64> = grid
            .iter()
            .zip(&results)
            .filter(|(g, _)| g.0 == form)
            .map(|(_, r)| force_deviation(r))
            .collect();
        let hand: Vec<f64> = grid
            .iter()
            .zip(&results)
            .filter(|(g, _)| g.0 == form)
            .map(|(_, r)| Summary::new(r).tasks[0].rms)
            .collect();
        let lo = hand.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = hand.iter().copied().fold(0.0, f64::max);
        println!(
            "{form:?}: over the whole sweep max |f_n − 30 N| at the samples = {:.3e} N, while the hand RMS error ranges {:.2}–{:.2} mm",
            devs.iter().copied().fold(0.0, f64::max),
            lo * 1e3,
            hi * 1e3
        );
    }

    // 2. Voltage laws.
    let mut laws: Vec<(String, Scenario)> = Vec::new();
    for form in FORMS {
        let mut add = |label: &str, actuation: Actuation, law: VoltageLaw| {
            let mut sc = Scenario::paper();
            sc.actuation = actuation;
            // The slow laws let the force dip below zero at the start; record it, go on.
            sc.simulation.on_pull = bracing::sim::PullPolicy::Continue;
            let b = bracing(&mut sc);
            b.form = form;
            b.voltage_law = law;
            sc.name = format!("{form:?} {label}");
            laws.push((label.to_string(), sc));
        };
        add(
            "current (ideal)",
            Actuation::Current,
            VoltageLaw::QuasiStatic,
        );
        add(
            "voltage quasi-static",
            Actuation::Voltage,
            VoltageLaw::QuasiStatic,
        );
        add(
            "voltage predictive (deadbeat)",
            Actuation::Voltage,
            VoltageLaw::Predictive,
        );
        for k in [0.0, 10.0, 30.0] {
            add(
                &format!("voltage compensated k_i={k}"),
                Actuation::Voltage,
                VoltageLaw::Compensated { current_gain: k },
            );
        }
    }
    let scenarios: Vec<Scenario> = laws.iter().map(|l| l.1.clone()).collect();
    let results = run_all("voltage laws", &scenarios);
    let mut csv = String::new();
    writeln!(
        csv,
        "scenario,force_max_samples,force_rms_last15,held_rms_last15,hand_rms,elbow_rms,pull_onsets"
    )?;
    println!("\nWhat the inductance L = 0.17 H (L/R = 0.28 s) costs the force (f_nd = 30 N):");
    println!(
        "{:<48} {:>14} {:>18} {:>12} {:>8}",
        "form, actuation / law", "max |e| (N)", "RMS last 15 s (N)", "hand RMS", "pulls"
    );
    for (sc, r) in scenarios.iter().zip(&results) {
        let s = Summary::new(r);
        let f = &s.forces[0];
        println!(
            "{:<48} {:>14.3e} {:>18.3e} {:>9.3} mm {:>8}",
            sc.name,
            f.sample_max,
            f.sample_rms,
            s.tasks[0].rms * 1e3,
            s.pull_events
        );
        writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            sc.name,
            f.sample_max,
            f.sample_rms,
            f.held_rms,
            s.tasks[0].rms,
            s.tasks[1].rms,
            s.pull_events
        )?;
    }
    bracing::model::write_text(Path::new("out/voltage_laws.csv"), &csv)?;
    println!("\nwritten out/decoupling.csv, out/voltage_laws.csv");
    Ok(())
}
