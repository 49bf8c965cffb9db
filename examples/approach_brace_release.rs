//! Approach, brace, release: the paper arm lowers its elbow from 5 cm above the table
//! onto it, ramps the elbow force to 30 N, draws the hand circle braced, ramps the force down
//! and lifts the elbow off (`scenarios/approach_brace_release.toml`, phases in
//! `src/control/phase.rs`).
//!
//! ```sh
//! cargo run --release --example approach_brace_release               # the scenario file
//! cargo run --release --example approach_brace_release -- OTHER.toml # another one
//! ```
//!
//! Prints f_n and the elbow's gap at every phase change, the recorded events (touch-down,
//! impact, lift-off, ...), the smallest f_n while the force task was on and the final gap, and
//! writes the time series to `out/approach_brace_release.csv`. A run that stops with an error
//! still prints what it recorded up to there, then exits with the error.

use bracing::Result;
use bracing::sim::{ControllerSpec, Scenario};

fn main() -> Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/approach_brace_release.toml"
        )
        .into()
    });
    let sc = Scenario::from_file(&path)?;
    let ControllerSpec::Bracing(spec) = &sc.controller else {
        return Err(bracing::Error::InvalidParameter {
            what: "controller".into(),
            reason: "this example runs a bracing controller with phases".into(),
        });
    };
    let contact = sc
        .contacts
        .first()
        .map(|c| c.name.clone())
        .unwrap_or_default();
    let mut sim = sc.build()?;
    let outcome = sim.run();
    let r = sim.into_result();
    let ts = &r.series;
    let (p, nt) = (r.info.contacts.len(), r.info.telemetry.len());
    let column = |name: &str| r.telemetry_index(name);
    let (phase, on) = (column("phase"), column(&format!("force_on_{contact}")));
    let tel = |k: usize, c: Option<usize>| c.map_or(f64::NAN, |c| ts.telemetry[k * nt + c]);
    println!("{}: {} samples, {} contacts", sc.name, r.rows, p);
    println!("phase changes (contact {contact:?}):");
    let mut last = f64::NAN;
    let mut min_on = f64::INFINITY;
    for k in 0..r.rows {
        let i = tel(k, phase);
        if tel(k, on) == 1.0 {
            min_on = min_on.min(ts.f_n[k * p]);
        }
        if i != last && i.is_finite() {
            let name = spec.phases.get(i as usize).map_or("?", |s| s.kind());
            println!(
                "  t = {:8.3} s  {name:<10}  f_n = {:9.4} N  gap = {:+.3e} m",
                ts.t[k],
                ts.f_n[k * p],
                ts.residual[k * p]
            );
            last = i;
        }
    }
    println!("events:");
    for e in &r.events {
        println!("  t = {:8.4} s  step {:5}  {:?}", e.time, e.step, e.kind);
    }
    if r.events.is_empty() {
        println!("  (none)");
    }
    if let Some(k) = r.rows.checked_sub(1) {
        println!(
            "smallest f_n with the force task on: {min_on:.4} N; final gap {:+.4e} m at t = {:.3} s",
            ts.residual[k * p],
            ts.t[k]
        );
    }
    std::fs::create_dir_all("out").map_err(|e| bracing::Error::Io {
        path: "out".into(),
        source: e,
    })?;
    r.to_csv("out/approach_brace_release.csv")?;
    println!("wrote out/approach_brace_release.csv");
    outcome
}
