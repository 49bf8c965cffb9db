//! The paper's simulation (section 4): the arm braces its elbow on the table with 30 N while
//! the hand follows a circle.
//!
//! ```sh
//! cargo run --release --example paper                       # the built-in paper scenario
//! cargo run --release --example paper -- --form priority --actuation voltage
//! cargo run --release --example paper -- --help             # every option
//! cargo run --release --example paper -- --realtime 1        # paced at real time (20 s)
//! ```
//!
//! With `--realtime F` the run is paced against the wall clock (`Simulation::run_paced`): each
//! 5 ms step is due at k·h/F after the start; the example prints the missed deadlines and the
//! wake jitter.
//!
//! Writes the time series to `out/paper.csv` and `out/paper.json`, the scenario that was run to
//! `out/paper_scenario.toml` (load it with `--scenario` to repeat the run exactly) and the
//! summary to `out/paper_summary.json`, then prints the summary.

use bracing::control::{BracingForm, FeedForward, TrajectorySpec, VoltageLaw};
use bracing::sim::{ControllerSpec, SampleMode, Scenario, Summary, WallClock};
use bracing::system::Baumgarte;
use bracing::{Actuation, Result};
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Form {
    Paper,
    Priority,
    InverseDynamics,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Act {
    Torque,
    Current,
    Voltage,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Law {
    QuasiStatic,
    Compensated,
    Predictive,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Sample {
    Zoh,
    Continuous,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Ff {
    None,
    Gravity,
    Full,
}

/// Run the paper's bracing simulation and print its summary.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Scenario file (TOML or JSON); the built-in paper scenario when omitted.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Controller form.
    #[arg(long, value_enum)]
    form: Option<Form>,
    /// Actuation mode.
    #[arg(long, value_enum)]
    actuation: Option<Act>,
    /// Voltage law (voltage actuation).
    #[arg(long, value_enum)]
    voltage_law: Option<Law>,
    /// Current feedback gain of the compensated voltage law (V/A).
    #[arg(long)]
    current_gain: Option<f64>,
    /// Friction coefficient K of the elbow contact.
    #[arg(long)]
    friction: Option<f64>,
    /// Hand position gain k_p.
    #[arg(long)]
    kp: Option<f64>,
    /// Hand velocity gain k_d.
    #[arg(long)]
    kd: Option<f64>,
    /// Elbow position gain k_pe.
    #[arg(long)]
    kpe: Option<f64>,
    /// Elbow velocity gain k_de.
    #[arg(long)]
    kde: Option<f64>,
    /// Hand circle radius (m).
    #[arg(long)]
    radius: Option<f64>,
    /// Null-space feed-forward (paper and priority forms).
    #[arg(long, value_enum)]
    feedforward: Option<Ff>,
    /// Controller sampling: zero-order hold (digital) or at every RK4 stage.
    #[arg(long, value_enum)]
    sample: Option<Sample>,
    /// Baumgarte stabilization with this natural frequency (rad/s), critically damped.
    #[arg(long)]
    baumgarte: Option<f64>,
    /// Duration (s).
    #[arg(long)]
    duration: Option<f64>,
    /// Step and sample time (s).
    #[arg(long)]
    dt: Option<f64>,
    /// Pace the run against the wall clock at this real-time factor (1 = real time).
    #[arg(long)]
    realtime: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

fn scenario(args: &Args) -> Result<Scenario> {
    let mut sc = match &args.scenario {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::paper(),
    };
    if let Some(a) = args.actuation {
        sc.actuation = match a {
            Act::Torque => Actuation::Torque,
            Act::Current => Actuation::Current,
            Act::Voltage => Actuation::Voltage,
        };
    }
    if let Some(k) = args.friction {
        for c in &mut sc.contacts {
            c.friction = k;
        }
    }
    if let Some(s) = args.sample {
        sc.simulation.sample = match s {
            Sample::Zoh => SampleMode::ZeroOrderHold,
            Sample::Continuous => SampleMode::Continuous,
        };
    }
    if let Some(w) = args.baumgarte {
        sc.system.baumgarte = Some(Baumgarte::critical(w));
    }
    if let Some(d) = args.duration {
        sc.simulation.duration = d;
    }
    if let Some(h) = args.dt {
        sc.simulation.dt = h;
    }
    if let ControllerSpec::Bracing(b) = &mut sc.controller {
        if let Some(f) = args.form {
            b.form = match f {
                Form::Paper => BracingForm::Paper,
                Form::Priority => BracingForm::Priority,
                Form::InverseDynamics => BracingForm::InverseDynamics,
            };
        }
        if let Some(f) = args.feedforward {
            b.feedforward = match f {
                Ff::None => FeedForward::None,
                Ff::Gravity => FeedForward::Gravity,
                Ff::Full => FeedForward::Full,
            };
        }
        let gain = match b.voltage_law {
            VoltageLaw::Compensated { current_gain } => current_gain,
            VoltageLaw::QuasiStatic | VoltageLaw::Predictive => 10.0,
        };
        let gain = args.current_gain.unwrap_or(gain);
        if let Some(l) = args.voltage_law {
            b.voltage_law = match l {
                Law::QuasiStatic => VoltageLaw::QuasiStatic,
                Law::Compensated => VoltageLaw::Compensated { current_gain: gain },
                Law::Predictive => VoltageLaw::Predictive,
            };
        } else if let VoltageLaw::Compensated { current_gain } = &mut b.voltage_law {
            *current_gain = gain;
        }
        let set = |v: Option<f64>, slot: &mut f64| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        if let Some(hand) = b.tasks.get_mut(0) {
            set(args.kp, &mut hand.kp);
            set(args.kd, &mut hand.kd);
            if let (Some(r), Some(TrajectorySpec::Circle { radius, .. })) =
                (args.radius, &mut hand.trajectory)
            {
                *radius = r;
            }
        }
        if let Some(elbow) = b.tasks.get_mut(1) {
            set(args.kpe, &mut elbow.kp);
            set(args.kde, &mut elbow.kd);
        }
    }
    Ok(sc)
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let sc = scenario(&args)?;
    let mut sim = sc.build()?;
    let total = sim.total_steps();
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} steps ({elapsed})")?
            .progress_chars("=> "),
    );
    bar.set_message(format!("{} ({} s)", sc.name, sc.simulation.duration));
    let start = Instant::now();
    let mut pacing = None;
    let run = match args.realtime {
        Some(factor) => {
            bar.finish_and_clear();
            sim.run_paced(factor, &mut WallClock::new())
                .map(|r| pacing = Some(r))
        }
        None => sim.run_with_progress((total / 200).max(1), &mut |k, _| bar.set_position(k as u64)),
    };
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let steps = sim.step_index();
    let mut result = sim.into_result();
    result.wall_time = wall;
    result.name = sc.name.clone();
    std::fs::create_dir_all(&args.out)?;
    let stem = if sc.name.is_empty() {
        "run".to_string()
    } else {
        sc.name.clone()
    };
    let path = |suffix: &str| args.out.join(format!("{stem}{suffix}"));
    result.to_csv(path(".csv"))?;
    result.to_json(path(".json"))?;
    sc.save(path("_scenario.toml"))?;
    if let Err(e) = run {
        eprintln!("the run stopped at step {steps} of {total}: {e}");
        eprintln!("(partial results written to {})", path(".csv").display());
        std::process::exit(1);
    }
    let summary = Summary::new(&result);
    bracing::model::write_text(
        &path("_summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    if let ControllerSpec::Bracing(b) = &sc.controller {
        println!(
            "controller: {:?} form, feed-forward {:?}, voltage law {:?}",
            b.form, b.feedforward, b.voltage_law
        );
    }
    println!("{summary}");
    // The paper arm's reach singularity: links 3 and 4 aligned (q4 = 0 mod π).
    if result.info.dof == 4 {
        let (angle, t) = (0..result.rows)
            .map(|k| {
                let q4 = result.series.q[k * 4 + 3];
                (q4.sin().abs().asin(), result.series.t[k])
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((f64::NAN, f64::NAN));
        println!(
            "  links 3–4 closest to aligned: {:.2}° from straight at t = {t:.3} s",
            angle.to_degrees()
        );
    }
    println!(
        "  {} steps in {:.2} ms: {:.2} µs per step; written {}, {}, {}",
        steps,
        wall * 1e3,
        wall * 1e6 / steps.max(1) as f64,
        path(".csv").display(),
        path(".json").display(),
        path("_scenario.toml").display()
    );
    if let Some(r) = pacing {
        println!(
            "  paced at {}x: {} of {} deadlines missed (worst lateness {:.1} µs, least slack {:.1} µs); \
             wake jitter mean {:.1} µs, RMS {:.1} µs, max {:.1} µs",
            r.factor,
            r.missed,
            r.steps,
            r.max_lateness * 1e6,
            r.min_slack * 1e6,
            r.jitter_mean * 1e6,
            r.jitter_rms * 1e6,
            r.jitter_max * 1e6
        );
    }
    Ok(())
}
