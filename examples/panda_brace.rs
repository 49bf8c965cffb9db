//! The Franka Panda braces its elbow on a table at 20 N while the hand traces a 10 cm circle
//! 5 cm above it with the pen held vertical (`scenarios/panda_brace.toml`), in the three
//! forms of the bracing controller.
//!
//! ```sh
//! cargo run --release --example panda_brace               # the scenario file
//! cargo run --release --example panda_brace -- OTHER.toml # a variant of it
//! ```
//!
//! The URDF comes from the installed `example-robot-data` Python package
//! ([`bracing::model::robot_data_dir`]: `$BRACING_ROBOT_DATA`, else asked of `$BRACING_PYTHON`
//! or `python3`). Prints per form the largest |f_n − f_nd| while braced, the hand
//! error (RMS and max, after the first second), the largest pen angle from vertical, the
//! smallest gap of the other links' capsules to the table, and the wall time of the run.

use bracing::Result;
use bracing::control::BracingForm;
use bracing::sim::{ControllerSpec, Scenario, SimulationResult};
use std::time::Instant;

/// The scenario file.
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/panda_brace.toml");

/// The Jacobian-transpose forms' gains, as edits of the scenario.
const JT_GAINS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/panda_brace.jt_gains.toml"
);

/// Samples before this time are the start transient (the circle starts at 3 cm/s, the arm at
/// rest), left out of the hand and pen statistics (s).
const SETTLE: f64 = 1.0;

fn main() -> Result<()> {
    if bracing::model::robot_data_dir().is_none() {
        eprintln!(
            "example-robot-data is not installed (pip install example-robot-data), or set \
             BRACING_ROBOT_DATA to its robots folder"
        );
        std::process::exit(2);
    }
    let path = std::env::args().nth(1).unwrap_or_else(|| SCENARIO.into());
    let base = Scenario::from_file(&path)?;
    println!(
        "{}: Panda, {} s, dt = {} s, {} contacts (1 braced + candidates)",
        base.name,
        base.simulation.duration,
        base.simulation.dt,
        base.system()?.contact_count()
    );
    println!(
        "{:<17} {:>12} {:>10} {:>10} {:>10} {:>12} {:>8}",
        "form", "max|f-fd| N", "hand rms", "hand max", "pen max°", "min gap m", "time s"
    );
    for form in [
        BracingForm::InverseDynamics,
        BracingForm::Priority,
        BracingForm::Paper,
    ] {
        let sc = with_form(&base, form)?;
        let start = Instant::now();
        let r = sc.run();
        let secs = start.elapsed().as_secs_f64();
        match r {
            Ok(r) => {
                let m = metrics(&r, &sc);
                println!(
                    "{:<17} {:>12.3e} {:>8.3}mm {:>8.3}mm {:>10.4} {:>12.3e} {:>8.3}",
                    format!("{form:?}"),
                    m.force,
                    m.hand_rms * 1e3,
                    m.hand_max * 1e3,
                    m.pen_max.to_degrees(),
                    m.min_gap,
                    secs
                );
            }
            Err(e) => println!("{:<17} failed: {e}", format!("{form:?}")),
        }
    }
    Ok(())
}

/// The scenario in `form`. The Jacobian-transpose forms (paper, priority) take their gains
/// (N/m, N·m/rad) and the gravity feed-forward `M₁(g − J_cᵀ f_nd)` from
/// `scenarios/panda_brace.jt_gains.toml` (edits by dotted path); the inverse-dynamics gains of
/// the scenario file are accelerations (1/s², 1/s).
fn with_form(base: &Scenario, form: BracingForm) -> Result<Scenario> {
    let mut sc = base.clone();
    let ControllerSpec::Bracing(spec) = &mut sc.controller else {
        unreachable!("the Panda scenario has a bracing controller")
    };
    spec.form = form;
    if form != BracingForm::InverseDynamics {
        let text = std::fs::read_to_string(JT_GAINS).map_err(|source| bracing::Error::Io {
            path: JT_GAINS.into(),
            source,
        })?;
        let edits: toml::Table =
            toml::from_str(&text).map_err(|e| bracing::Error::InvalidParameter {
                what: JT_GAINS.into(),
                reason: e.to_string(),
            })?;
        for (path, value) in &edits {
            sc = sc.with_value(path, serde_json::to_value(value).expect("TOML is JSON"))?;
        }
    }
    Ok(sc)
}

struct Metrics {
    force: f64,
    hand_rms: f64,
    hand_max: f64,
    pen_max: f64,
    min_gap: f64,
}

/// Metrics of a run: |f_n − f_nd| of contact 0 while closed, the hand error and the pen angle
/// (from the telemetry) after [`SETTLE`], and the smallest residual (gap) of the candidates.
fn metrics(r: &SimulationResult, sc: &Scenario) -> Metrics {
    let ts = &r.series;
    let p = r.info.contacts.len();
    let nt = r.info.telemetry.len();
    let col = |n: &str| r.telemetry_index(n).expect("telemetry column");
    let err = col("hand_error");
    let point = |n: &str| r.info.points.iter().position(|x| x == n).expect("point");
    let (hand, top) = (point("hand"), point("pen_top"));
    let np = r.info.points.len();
    let f_nd = match &sc.controller {
        ControllerSpec::Bracing(b) => b.force_target[0],
        _ => f64::NAN,
    };
    let (mut force, mut sum2, mut n, mut hand_max, mut pen_max) = (0.0f64, 0.0, 0, 0.0f64, 0.0f64);
    let mut min_gap = f64::INFINITY;
    for k in 0..r.rows {
        if ts.contact_modes[k * p] != 0.0 {
            force = force.max((ts.f_n[k * p] - f_nd).abs());
        }
        for c in 1..p {
            min_gap = min_gap.min(ts.residual[k * p + c]);
        }
        if ts.t[k] >= SETTLE {
            let e = ts.telemetry[k * nt + err];
            sum2 += e * e;
            n += 1;
            hand_max = hand_max.max(e);
            // The pen's direction from its top to the TCP (recorded points), against −z.
            let at = |i: usize| &ts.point_position[3 * (k * np + i)..3 * (k * np + i) + 3];
            let (a, b) = (at(top), at(hand));
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            pen_max = pen_max.max((-d[2] / norm).clamp(-1.0, 1.0).acos());
        }
    }
    Metrics {
        force,
        hand_rms: (sum2 / n.max(1) as f64).sqrt(),
        hand_max,
        pen_max,
        min_gap,
    }
}
