//! The figures that describe a run: force tracking, task errors, residuals, events, speed.
//!
//! The force and task figures come from the controller's telemetry, found by the
//! [`Meaning`] of its declared channels ([`RunInfo::telemetry_channels`](super::RunInfo::telemetry_channels))
//! at their offsets: a [`Meaning::ForceTarget`] channel gives the target f_nd of its contact, a
//! [`Meaning::TaskError`] channel a task (in the controller's order), the first
//! [`Meaning::TaskManipulability`] channel the closest approach to a singularity. A result whose
//! channels are missing (written before channels were declared) or do not add up to its
//! telemetry columns falls back to the documented column names, read by
//! [`TelemetryChannel::from_name`]: `f_nd_<contact>`, `<point>_error` and
//! `task_manipulability`.

use super::recorder::{EventKind, SimulationResult};
use crate::control::telemetry::{Meaning, TelemetryChannel, with_offsets};
use crate::error::{Error, Result};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Windows over which the summary averages (the last seconds of the run).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SummaryOptions {
    /// Task errors: RMS and max over the last `position_window` seconds (10 s by default).
    pub position_window: f64,
    /// Force errors: RMS over the last `force_window` seconds (15 s by default).
    pub force_window: f64,
}

impl SummaryOptions {
    /// Checks the windows: each must be positive and finite (s).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `position_window` or `force_window`.
    pub fn check(&self) -> Result<()> {
        for (name, w) in [
            ("position_window", self.position_window),
            ("force_window", self.force_window),
        ] {
            if !(w > 0.0 && w.is_finite()) {
                return Err(Error::invalid_parameter(
                    name,
                    format!("must be a positive, finite number of seconds, got {w}"),
                ));
            }
        }
        Ok(())
    }
}

impl Default for SummaryOptions {
    fn default() -> Self {
        SummaryOptions {
            position_window: 10.0,
            force_window: 15.0,
        }
    }
}

/// Force tracking of one contact (N).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ForceSummary {
    /// Contact name.
    pub contact: String,
    /// Target f_nd (N), from the controller's [`Meaning::ForceTarget`] telemetry channel.
    pub target: f64,
    /// max |f_n − f_nd| at the samples, whole run.
    pub sample_max: f64,
    /// RMS of f_n − f_nd at the samples, over the force window.
    pub sample_rms: f64,
    /// max |f_n − f_nd| at the end of each step with the input still held (inside the steps).
    pub held_max: f64,
    /// RMS of the held-input error over the force window.
    pub held_rms: f64,
    /// max |f_n − f_nd| at the samples over the force window.
    pub window_max: f64,
    /// Smallest f_n at the samples.
    pub min_force: f64,
}

/// Time in each contact mode, and the smallest tangential margin, of one contact.
///
/// Read from the recorded `contact_modes` and `friction_margin` series at the sample
/// resolution: each sample's mode counts until the next sample (a mode switch located inside
/// a step is credited to the sample after it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ContactModeSummary {
    /// Contact name.
    pub contact: String,
    /// Time open (s).
    pub time_open: f64,
    /// Time sticking (s).
    pub time_sticking: f64,
    /// Time sliding (s).
    pub time_sliding: f64,
    /// Smallest tangential margin μ_s f_n − |f_t| over the sticking samples (N; NaN when the
    /// contact never sticks under Coulomb friction).
    pub min_friction_margin: f64,
}

/// Tracking of one motion task (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskSummary {
    /// The task's point.
    pub point: String,
    /// |S(r_d − r)| at the end.
    pub final_error: f64,
    /// RMS of |S(r_d − r)| over the position window.
    pub rms: f64,
    /// Max of |S(r_d − r)| over the position window.
    pub window_max: f64,
    /// Max over the whole run.
    pub max: f64,
}

/// Effort and precision of a run (the whole run unless stated). The time integrals are those
/// integrated at the RK4 stages (the recorded series `torque_squared_integral`,
/// `mechanical_work`, `copper_loss` and `electrical_energy` at the last sample; see
/// [`EffortIntegrals`](crate::system::EffortIntegrals)): they carry RK4's error, not a
/// quadrature's over the samples, and in voltage mode pair the voltage held over each step with
/// the current inside it, so ∫vᵀi dt balances the copper loss, the magnetic and mechanical
/// energy and the losses. Under zero-order hold in current and torque mode they are exact per
/// step. A result without these series (written before they were recorded) has NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EffortSummary {
    /// RMS over the samples of |τ| (N·m; τ the recorded joint torque, disturbance included).
    pub torque_rms: f64,
    /// max |τ_j| over samples and joints (N·m).
    pub torque_peak: f64,
    /// ∫ τᵀτ dt (N²·m²·s).
    pub torque_squared_integral: f64,
    /// Mechanical work of the joint torques ∫ τᵀq̇ dt (J).
    pub mechanical_work: f64,
    /// Copper loss ∫ iᵀ R i dt (J; NaN in torque mode or without recorded resistances).
    pub copper_loss: f64,
    /// Electrical input energy (J): ∫ vᵀ i dt in voltage mode; in current mode its
    /// equivalent with the inductance neglected, copper loss + mechanical work; NaN in torque
    /// mode.
    pub electrical_energy: f64,
    /// max |i_j| over samples and joints (A; NaN in torque mode).
    pub current_peak: f64,
    /// RMS of the first task's true 3-D error |r_d − r| (m): the recorded position of its
    /// point against its target channel, over the position window (NaN without one). Unlike
    /// [`TaskSummary`], which reports the error the controller saw, this is the plant's.
    pub hand_error_rms: f64,
    /// Max of that error over the position window (m).
    pub hand_error_max: f64,
}

/// The figures of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// Simulated time (s).
    pub duration: f64,
    /// Samples.
    pub samples: usize,
    /// Actuation mode and sampling, as text.
    pub mode: String,
    /// Friction coefficients.
    pub friction: Vec<f64>,
    /// Per contact with a force target.
    pub forces: Vec<ForceSummary>,
    /// Per motion task (in the controller's order).
    pub tasks: Vec<TaskSummary>,
    /// Per contact: time in each mode and the smallest tangential margin (empty for results
    /// recorded without contact modes).
    #[serde(default)]
    pub contact_modes: Vec<ContactModeSummary>,
    /// max |C(q)| (m).
    pub residual_max: f64,
    /// max |Ċ| (m/s).
    pub residual_rate_max: f64,
    /// Smallest task manipulability (σ_min of the stacked task Jacobians on the constraint's
    /// null space, m/rad) and when (s), if the controller records it: `(value, time)`, a list
    /// `[value, time]` in Python.
    pub closest_singularity: Option<(f64, f64)>,
    /// Effort and precision.
    pub effort: EffortSummary,
    /// Number of samples with a pulling contact.
    pub pull_events: usize,
    /// Number of saturation onsets.
    pub saturation_events: usize,
    /// Wall-clock time (s).
    pub wall_time: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0f64, |m, x| m.max(x.abs()))
}

impl Summary {
    /// Summarizes a result with the default windows. A thinned result
    /// ([`SimulationResult::thinned`]) gives the summary of its full run, kept when it was
    /// thinned (with the result's current name).
    pub fn new(result: &SimulationResult) -> Self {
        match &result.thinning {
            Some(t) => Summary {
                name: result.name.clone(),
                ..t.summary.clone()
            },
            None => Self::summarize(result, &SummaryOptions::default()),
        }
    }

    /// Summarizes a result. A result whose series are inconsistent (see
    /// [`SimulationResult::check`]) gives a summary without force and task figures.
    ///
    /// # Errors
    /// Windows that are not positive and finite ([`SummaryOptions::check`]); windows other
    /// than the default for a thinned result, whose full-run summary was kept with the default
    /// windows only ([`Error::InvalidParameter`] naming the window).
    pub fn with_options(result: &SimulationResult, options: &SummaryOptions) -> Result<Self> {
        options.check()?;
        if result.thinning.is_some() {
            let default = SummaryOptions::default();
            for (name, w, d) in [
                (
                    "position_window",
                    options.position_window,
                    default.position_window,
                ),
                ("force_window", options.force_window, default.force_window),
            ] {
                if w != d {
                    return Err(Error::invalid_parameter(
                        name,
                        format!(
                            "this result's series were thinned (record every n-th sample), so \
                             only its full run's summary with the default windows is known; \
                             got {w}, the default is {d}"
                        ),
                    ));
                }
            }
            return Ok(Self::new(result));
        }
        Ok(Self::summarize(result, options))
    }

    fn summarize(result: &SimulationResult, options: &SummaryOptions) -> Self {
        let consistent = result.check().is_ok();
        let info = &result.info;
        let ts = &result.series;
        let n = result.rows;
        let p = info.contacts.len();
        let nt = info.telemetry.len();
        let end = ts.t.last().copied().unwrap_or(0.0);
        let in_window = |k: usize, w: f64| ts.t[k] >= end - w - 1e-9;
        let declared = &info.telemetry_channels;
        let channels: Vec<TelemetryChannel> =
            if !declared.is_empty() && declared.iter().map(|c| c.width).sum::<usize>() == nt {
                declared.clone()
            } else {
                info.telemetry
                    .iter()
                    .map(|n| TelemetryChannel::from_name(n))
                    .collect()
            };
        let channels: Vec<(usize, &TelemetryChannel)> = if consistent {
            with_offsets(&channels).collect()
        } else {
            Vec::new()
        };
        let mut forces = Vec::new();
        for (c, contact) in info.contacts.iter().enumerate() {
            let Some(ti) = channels.iter().find_map(|(at, ch)| match &ch.meaning {
                Meaning::ForceTarget { contact: name } if name == contact => Some(*at),
                _ => None,
            }) else {
                continue;
            };
            let target = if n > 0 { ts.telemetry[ti] } else { f64::NAN };
            let err = |series: &[f64], k: usize| series[k * p + c] - ts.telemetry[k * nt + ti];
            let window = |k: &usize| in_window(*k, options.force_window);
            forces.push(ForceSummary {
                contact: contact.clone(),
                target,
                sample_max: max_abs((0..n).map(|k| err(&ts.f_n, k))),
                sample_rms: rms((0..n).filter(window).map(|k| err(&ts.f_n, k))),
                held_max: max_abs((1..n).map(|k| err(&ts.f_n_held, k))),
                held_rms: rms((1..n).filter(window).map(|k| err(&ts.f_n_held, k))),
                window_max: max_abs((0..n).filter(window).map(|k| err(&ts.f_n, k))),
                min_force: (0..n)
                    .map(|k| ts.f_n[k * p + c])
                    .fold(f64::INFINITY, f64::min),
            });
        }
        let mut tasks = Vec::new();
        for (ti, ch) in &channels {
            let Meaning::TaskError { point } = &ch.meaning else {
                continue;
            };
            let ti = *ti;
            let e = |k: usize| ts.telemetry[k * nt + ti];
            let window = |k: &usize| in_window(*k, options.position_window);
            tasks.push(TaskSummary {
                point: point.clone(),
                final_error: if n > 0 { e(n - 1) } else { f64::NAN },
                rms: rms((0..n).filter(window).map(e)),
                window_max: max_abs((0..n).filter(window).map(e)),
                max: max_abs((0..n).map(e)),
            });
        }
        let closest_singularity = channels
            .iter()
            .find(|(_, ch)| ch.meaning == Meaning::TaskManipulability)
            .and_then(|&(ti, _)| {
                (0..n)
                    .map(|k| (ts.telemetry[k * nt + ti], ts.t[k]))
                    .filter(|(v, _)| v.is_finite())
                    .min_by(|a, b| a.0.total_cmp(&b.0))
            });
        let pulls = result
            .events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::PullStart { .. }))
            .count();
        let saturations = result
            .events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::SaturationStart { .. }))
            .count();
        let effort = effort(result, &channels, |k| in_window(k, options.position_window));
        let mut contact_modes = Vec::new();
        if consistent && ts.contact_modes.len() == n * p && ts.friction_margin.len() == n * p {
            for (c, contact) in info.contacts.iter().enumerate() {
                let mut time = [0.0f64; 3];
                let mut margin = f64::NAN;
                for k in 0..n {
                    let code = ts.contact_modes[k * p + c];
                    let held = if k + 1 < n {
                        ts.t[k + 1] - ts.t[k]
                    } else {
                        0.0
                    };
                    if let Some(slot) = [0.0, 1.0, 2.0].iter().position(|&m| m == code) {
                        time[slot] += held;
                    }
                    if code == 1.0 {
                        margin = margin.min(ts.friction_margin[k * p + c]);
                    }
                }
                contact_modes.push(ContactModeSummary {
                    contact: contact.clone(),
                    time_open: time[0],
                    time_sticking: time[1],
                    time_sliding: time[2],
                    min_friction_margin: margin,
                });
            }
        }
        Summary {
            name: result.name.clone(),
            duration: end,
            samples: n,
            mode: format!(
                "{} actuation, {}",
                info.actuation.as_str(),
                match info.sample {
                    super::SampleMode::ZeroOrderHold => "zero-order hold",
                    super::SampleMode::Continuous => "continuous control",
                }
            ),
            friction: info.friction.clone(),
            forces,
            tasks,
            contact_modes,
            residual_max: max_abs(ts.residual.iter().copied()),
            residual_rate_max: max_abs(ts.residual_rate.iter().copied()),
            closest_singularity,
            effort,
            pull_events: pulls,
            saturation_events: saturations,
            wall_time: result.wall_time,
            real_time_factor: if result.wall_time > 0.0 {
                end / result.wall_time
            } else {
                f64::NAN
            },
        }
    }
}

fn effort<'a>(
    result: &'a SimulationResult,
    channels: &[(usize, &TelemetryChannel)],
    window: impl Fn(usize) -> bool,
) -> EffortSummary {
    let (info, ts, n) = (&result.info, &result.series, result.rows);
    let s = info.dof;
    let ok = ts.tau.len() == n * s && ts.current.len() == n * s;
    if !ok || n == 0 {
        let nan = f64::NAN;
        return EffortSummary {
            torque_rms: nan,
            torque_peak: nan,
            torque_squared_integral: nan,
            mechanical_work: nan,
            copper_loss: nan,
            electrical_energy: nan,
            current_peak: nan,
            hand_error_rms: nan,
            hand_error_max: nan,
        };
    }
    let row = |v: &'a [f64], k: usize| -> &'a [f64] { &v[k * s..(k + 1) * s] };
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let tt = |k: usize| {
        let tau = row(&ts.tau, k);
        dot(tau, tau)
    };
    // The integrals at the last sample (NaN for a result without them).
    let last = |v: &[f64]| if v.len() == n { v[n - 1] } else { f64::NAN };
    let motors = info.actuation != crate::system::Actuation::Torque;
    let (copper, electrical) = if motors {
        (last(&ts.copper_loss), last(&ts.electrical_energy))
    } else {
        (f64::NAN, f64::NAN)
    };
    // The first task's target channel and the recorded position of its point.
    let nt = info.telemetry.len();
    let hand = channels.iter().find_map(|(at, ch)| match &ch.meaning {
        Meaning::TaskTarget { point } if ch.width == 3 => info
            .points
            .iter()
            .position(|p| p == point)
            .map(|i| (*at, i)),
        _ => None,
    });
    let hand_error = |k: usize| {
        let (at, i) = hand.expect("checked");
        let r = &ts.point_position[k * 3 * info.points.len() + 3 * i..][..3];
        let rd = &ts.telemetry[k * nt + at..][..3];
        (0..3).map(|a| (rd[a] - r[a]).powi(2)).sum::<f64>().sqrt()
    };
    let (hand_error_rms, hand_error_max) = match hand {
        Some(_) => (
            rms((0..n).filter(|&k| window(k)).map(hand_error)),
            max_abs((0..n).filter(|&k| window(k)).map(hand_error)),
        ),
        None => (f64::NAN, f64::NAN),
    };
    EffortSummary {
        torque_rms: ((0..n).map(tt).sum::<f64>() / n as f64).sqrt(),
        torque_peak: max_abs(ts.tau.iter().copied()),
        torque_squared_integral: last(&ts.torque_squared_integral),
        mechanical_work: last(&ts.mechanical_work),
        copper_loss: copper,
        electrical_energy: electrical,
        current_peak: if motors {
            max_abs(ts.current.iter().copied())
        } else {
            f64::NAN
        },
        hand_error_rms,
        hand_error_max,
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mm = |v: f64| v * 1e3;
        writeln!(
            f,
            "run {:?}: {:.3} s simulated, {} samples, {}, friction K = {:?}",
            self.name, self.duration, self.samples, self.mode, self.friction
        )?;
        for c in &self.forces {
            writeln!(
                f,
                "  force at {:<18} target {:.3} N, smallest f_n {:.4} N",
                c.contact, c.target, c.min_force
            )?;
            writeln!(
                f,
                "    at the samples      max |e| {:.3e} N   RMS (window) {:.3e} N   max (window) {:.3e} N",
                c.sample_max, c.sample_rms, c.window_max
            )?;
            writeln!(
                f,
                "    inside the steps    max |e| {:.3e} N   RMS (window) {:.3e} N   (end of step, input held)",
                c.held_max, c.held_rms
            )?;
        }
        for t in &self.tasks {
            writeln!(
                f,
                "  {:<8} error  final {:8.3} mm   RMS (window) {:8.3} mm   max (window) {:8.3} mm   max {:8.3} mm",
                t.point,
                mm(t.final_error),
                mm(t.rms),
                mm(t.window_max),
                mm(t.max)
            )?;
        }
        writeln!(
            f,
            "  constraint residual  max |C| {:.3e} m   max |dC/dt| {:.3e} m/s",
            self.residual_max, self.residual_rate_max
        )?;
        if let Some((v, t)) = self.closest_singularity {
            writeln!(
                f,
                "  closest approach to a task singularity: manipulability {v:.4} m/rad at t = {t:.3} s"
            )?;
        }
        let e = &self.effort;
        writeln!(
            f,
            "  effort: |τ| RMS {:.3} N·m, peak {:.3} N·m, ∫τᵀτ dt {:.4e}, mechanical work {:.4} J, copper loss {:.4} J, electrical energy {:.4} J, peak current {:.3} A",
            e.torque_rms,
            e.torque_peak,
            e.torque_squared_integral,
            e.mechanical_work,
            e.copper_loss,
            e.electrical_energy,
            e.current_peak
        )?;
        writeln!(
            f,
            "  hand (true) error  RMS (window) {:.3} mm   max (window) {:.3} mm",
            mm(e.hand_error_rms),
            mm(e.hand_error_max)
        )?;
        writeln!(
            f,
            "  events: {} pulling-contact onsets, {} saturation onsets",
            self.pull_events, self.saturation_events
        )?;
        write!(
            f,
            "  wall time {:.2} ms, real-time factor {:.0}x",
            self.wall_time * 1e3,
            self.real_time_factor
        )
    }
}
