//! Recorded time series, events, and their CSV/JSON output.

use super::simulation::{SampleMode, SimulationSettings};
use crate::control::TelemetryChannel;
use crate::dynamics::kinematics::{cached_point_position, cached_point_velocity};
use crate::error::{Error, Result};
use crate::model::PointId;
pub use crate::system::Limit;
use crate::system::{Actuation, BracedSystem, Solver, SystemData};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Something that happened during a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    /// A contact's force went below zero at a sample (the surface would have to pull).
    PullStart {
        /// Contact index.
        contact: usize,
        /// f_n at that sample (N).
        force: f64,
    },
    /// The contact force is non-negative again.
    PullEnd {
        /// Contact index.
        contact: usize,
    },
    /// A motor limit started clipping the input or the current.
    SaturationStart {
        /// Joint index.
        joint: usize,
        /// Which limit.
        limit: Limit,
    },
    /// The motor limit is no longer active.
    SaturationEnd {
        /// Joint index.
        joint: usize,
        /// Which limit.
        limit: Limit,
    },
}

/// An event with its step and time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Step index (sample k is at t = k h).
    pub step: usize,
    /// Time (s).
    pub time: f64,
    /// What happened.
    #[serde(flatten)]
    pub kind: EventKind,
}

/// What a run was: the settings that shape its results, and the names of the channels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Number of joints s.
    pub dof: usize,
    /// Joint (link) names.
    pub joints: Vec<String>,
    /// Contact names (p).
    pub contacts: Vec<String>,
    /// Friction coefficient K of each contact.
    pub friction: Vec<f64>,
    /// Named points whose position and velocity are recorded.
    pub points: Vec<String>,
    /// Extra columns recorded by the controller (the column names of `telemetry_channels`).
    pub telemetry: Vec<String>,
    /// The controller's telemetry channels, side by side in `telemetry` (empty in results
    /// written before channels were declared; the summary then reads meanings from the names).
    #[serde(default)]
    pub telemetry_channels: Vec<TelemetryChannel>,
    /// Actuation mode.
    pub actuation: Actuation,
    /// Controller sampling.
    pub sample: SampleMode,
    /// Step h (s).
    pub dt: f64,
    /// Duration (s).
    pub duration: f64,
    /// Baumgarte gains (α, β), if on.
    pub baumgarte: Option<(f64, f64)>,
    /// Friction regularization ε (m/s).
    pub friction_regularization: f64,
    /// Linear solver.
    pub solver: Solver,
}

impl RunInfo {
    /// (joints s, contacts p, points, telemetry channels).
    pub fn widths(&self) -> (usize, usize, usize, usize) {
        (
            self.dof,
            self.contacts.len(),
            self.points.len(),
            self.telemetry.len(),
        )
    }

    pub(crate) fn new(
        system: &BracedSystem,
        settings: &SimulationSettings,
        telemetry_channels: Vec<TelemetryChannel>,
    ) -> Self {
        let model = system.model();
        RunInfo {
            dof: system.dof(),
            joints: model.links().iter().map(|l| l.name.clone()).collect(),
            contacts: system
                .contacts()
                .iter()
                .map(|c| c.name().to_string())
                .collect(),
            friction: system.contacts().iter().map(|c| c.friction()).collect(),
            points: model.point_names().map(String::from).collect(),
            telemetry: crate::control::telemetry::column_names(&telemetry_channels),
            telemetry_channels,
            actuation: system.actuation(),
            sample: settings.sample,
            dt: settings.dt,
            duration: settings.duration,
            baumgarte: system.settings().baumgarte.map(|b| (b.alpha, b.beta)),
            friction_regularization: system.settings().friction_regularization,
            solver: system.settings().solver,
        }
    }
}

/// JSON writes NaN as `null`; read it back as NaN.
fn nullable_floats<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<f64>, D::Error> {
    let v: Vec<Option<f64>> = Deserialize::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

/// Time series of a run, one row per sample `t_k = k h`, stored row-major per quantity
/// (e.g. `q[k * s + j]` is joint j at sample k).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSeries {
    /// Sample times (s).
    #[serde(deserialize_with = "nullable_floats")]
    pub t: Vec<f64>,
    /// Joint positions (rows × s).
    #[serde(deserialize_with = "nullable_floats")]
    pub q: Vec<f64>,
    /// Joint velocities (rows × s).
    #[serde(deserialize_with = "nullable_floats")]
    pub qd: Vec<f64>,
    /// Motor currents (A, rows × s): the state in voltage mode, the input in current mode.
    #[serde(deserialize_with = "nullable_floats")]
    pub current: Vec<f64>,
    /// The input after saturation (rows × s): τ, i or v by the actuation mode.
    #[serde(deserialize_with = "nullable_floats")]
    pub input: Vec<f64>,
    /// Joint torque applied by the actuators (N·m, rows × s).
    #[serde(deserialize_with = "nullable_floats")]
    pub tau: Vec<f64>,
    /// Normal forces at the sample with this sample's input (N, rows × p).
    #[serde(deserialize_with = "nullable_floats")]
    pub f_n: Vec<f64>,
    /// Normal forces at the sample with the previous step's input still held, i.e. at the end
    /// of the previous step under zero-order hold (N, rows × p; equal to `f_n` at the first
    /// sample and under continuous control, where nothing is held).
    #[serde(deserialize_with = "nullable_floats")]
    pub f_n_held: Vec<f64>,
    /// Friction magnitudes K f_n (N, rows × p).
    #[serde(deserialize_with = "nullable_floats")]
    pub f_t: Vec<f64>,
    /// Constraint residuals C(q) (m, rows × p).
    #[serde(deserialize_with = "nullable_floats")]
    pub residual: Vec<f64>,
    /// Constraint velocity residuals Ċ (m/s, rows × p).
    #[serde(deserialize_with = "nullable_floats")]
    pub residual_rate: Vec<f64>,
    /// Sliding speeds of the contact points (m/s, rows × p).
    #[serde(deserialize_with = "nullable_floats")]
    pub sliding_speed: Vec<f64>,
    /// Named point positions (m, rows × 3·points).
    #[serde(deserialize_with = "nullable_floats")]
    pub point_position: Vec<f64>,
    /// Named point velocities (m/s, rows × 3·points).
    #[serde(deserialize_with = "nullable_floats")]
    pub point_velocity: Vec<f64>,
    /// Controller telemetry (rows × telemetry channels).
    #[serde(deserialize_with = "nullable_floats")]
    pub telemetry: Vec<f64>,
}

impl TimeSeries {
    /// The names of the series, in the order of [`TimeSeries::columns`] (and the CSV).
    pub const NAMES: [&'static str; 15] = [
        "t",
        "q",
        "qd",
        "current",
        "input",
        "tau",
        "f_n",
        "f_n_held",
        "f_t",
        "residual",
        "residual_rate",
        "sliding_speed",
        "point_position",
        "point_velocity",
        "telemetry",
    ];

    fn fields(&self) -> [&Vec<f64>; 15] {
        [
            &self.t,
            &self.q,
            &self.qd,
            &self.current,
            &self.input,
            &self.tau,
            &self.f_n,
            &self.f_n_held,
            &self.f_t,
            &self.residual,
            &self.residual_rate,
            &self.sliding_speed,
            &self.point_position,
            &self.point_velocity,
            &self.telemetry,
        ]
    }

    fn fields_mut(&mut self) -> [&mut Vec<f64>; 15] {
        [
            &mut self.t,
            &mut self.q,
            &mut self.qd,
            &mut self.current,
            &mut self.input,
            &mut self.tau,
            &mut self.f_n,
            &mut self.f_n_held,
            &mut self.f_t,
            &mut self.residual,
            &mut self.residual_rate,
            &mut self.sliding_speed,
            &mut self.point_position,
            &mut self.point_velocity,
            &mut self.telemetry,
        ]
    }

    /// Row width of each series, in the order of [`TimeSeries::NAMES`].
    fn widths(info: &RunInfo) -> [usize; 15] {
        let (s, p, np, nt) = info.widths();
        [1, s, s, s, s, s, p, p, p, p, p, p, 3 * np, 3 * np, nt]
    }

    /// Every series with its row width, in the order of [`TimeSeries::NAMES`].
    pub fn columns(&self, info: &RunInfo) -> [(&[f64], usize); 15] {
        let w = Self::widths(info);
        let f = self.fields();
        std::array::from_fn(|k| (f[k].as_slice(), w[k]))
    }

    fn columns_mut(&mut self, info: &RunInfo) -> impl Iterator<Item = (&mut Vec<f64>, usize)> {
        self.fields_mut().into_iter().zip(Self::widths(info))
    }

    /// The series called `name` (one of [`TimeSeries::NAMES`]).
    pub fn series(&self, name: &str) -> Option<&[f64]> {
        let k = Self::NAMES.iter().position(|n| *n == name)?;
        Some(self.fields()[k].as_slice())
    }

    /// The series called `name`, to fill (e.g. when rebuilding a result from storage).
    pub fn series_mut(&mut self, name: &str) -> Option<&mut Vec<f64>> {
        let k = Self::NAMES.iter().position(|n| *n == name)?;
        self.fields_mut().into_iter().nth(k)
    }
}

/// Collects samples into preallocated storage.
#[derive(Clone, Debug)]
pub struct Recorder {
    info: RunInfo,
    series: TimeSeries,
    events: Vec<Event>,
    events_dropped: usize,
    rows: usize,
}

const EVENT_CAPACITY: usize = 4096;

impl Recorder {
    pub(crate) fn with_capacity(info: RunInfo, rows: usize) -> Self {
        let mut series = TimeSeries::default();
        for (column, width) in series.columns_mut(&info) {
            column.reserve_exact(rows * width);
        }
        Recorder {
            series,
            info,
            events: Vec::with_capacity(EVENT_CAPACITY),
            events_dropped: 0,
            rows: 0,
        }
    }

    /// Samples recorded so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The run's description.
    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    /// The series so far.
    pub fn series(&self) -> &TimeSeries {
        &self.series
    }

    /// Events so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Drops samples beyond the first `rows` (and the events after them); never allocates.
    pub(crate) fn truncate(&mut self, rows: usize) {
        if self.rows <= rows {
            return;
        }
        for (column, width) in self.series.columns_mut(&self.info) {
            column.truncate(rows * width);
        }
        self.events.retain(|e| e.step < rows);
        self.rows = rows;
    }

    pub(crate) fn event(&mut self, e: Event) {
        if self.events.len() < EVENT_CAPACITY {
            self.events.push(e);
        } else {
            self.events_dropped += 1;
        }
    }

    /// Appends the sample at time `t` from a solved system data.
    pub(crate) fn record(
        &mut self,
        t: f64,
        system: &BracedSystem,
        sd: &SystemData,
        f_n_held: &[f64],
        telemetry: &[f64],
    ) {
        let ts = &mut self.series;
        let model = system.model();
        ts.t.push(t);
        ts.q.extend_from_slice(sd.positions().as_slice());
        ts.qd.extend_from_slice(sd.velocities().as_slice());
        ts.current.extend_from_slice(sd.currents().as_slice());
        ts.input.extend_from_slice(sd.applied_input().as_slice());
        ts.tau.extend_from_slice(sd.joint_torques().as_slice());
        ts.f_n.extend_from_slice(sd.normal_forces().as_slice());
        ts.f_n_held.extend_from_slice(f_n_held);
        ts.f_t.extend_from_slice(sd.friction_forces().as_slice());
        ts.residual
            .extend_from_slice(sd.constraint_residual().as_slice());
        ts.residual_rate
            .extend_from_slice(sd.constraint_rate().as_slice());
        ts.sliding_speed
            .extend_from_slice(sd.sliding_speeds().as_slice());
        for k in 0..model.point_count() {
            let r = cached_point_position(model, sd.rigid_body(), PointId(k));
            let v = cached_point_velocity(model, sd.rigid_body(), PointId(k));
            ts.point_position.extend_from_slice(r.as_slice());
            ts.point_velocity.extend_from_slice(v.as_slice());
        }
        ts.telemetry.extend_from_slice(telemetry);
        self.rows += 1;
    }

    pub(crate) fn into_result(self) -> SimulationResult {
        SimulationResult {
            name: String::new(),
            info: self.info,
            series: self.series,
            events: self.events,
            events_dropped: self.events_dropped,
            rows: self.rows,
            wall_time: 0.0,
        }
    }
}

/// A finished (or stopped) run: its description, time series and events.
///
/// Deserializing checks that every series has `rows × width` entries.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulationResult {
    /// Name of the scenario (empty when run without one).
    #[serde(default)]
    pub name: String,
    /// What was run.
    pub info: RunInfo,
    /// The time series.
    pub series: TimeSeries,
    /// Events in order.
    pub events: Vec<Event>,
    /// Events not stored because the event log was full.
    pub events_dropped: usize,
    /// Number of samples.
    pub rows: usize,
    /// Wall-clock time of the run (s; 0 when not measured).
    #[serde(default)]
    pub wall_time: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ResultFields {
    #[serde(default)]
    name: String,
    info: RunInfo,
    series: TimeSeries,
    events: Vec<Event>,
    events_dropped: usize,
    rows: usize,
    #[serde(default)]
    wall_time: f64,
}

impl<'de> Deserialize<'de> for SimulationResult {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let f = ResultFields::deserialize(d)?;
        let r = SimulationResult {
            name: f.name,
            info: f.info,
            series: f.series,
            events: f.events,
            events_dropped: f.events_dropped,
            rows: f.rows,
            wall_time: f.wall_time,
        };
        r.check().map_err(serde::de::Error::custom)?;
        Ok(r)
    }
}

impl SimulationResult {
    /// Checks that the series have `rows × width` entries and the info is consistent.
    ///
    /// # Errors
    /// The first inconsistent series.
    pub fn check(&self) -> Result<()> {
        for ((column, width), name) in self
            .series
            .columns(&self.info)
            .iter()
            .zip(TimeSeries::NAMES)
        {
            if column.len() != self.rows * width {
                return Err(Error::invalid_parameter(
                    format!("result series {name}"),
                    format!(
                        "has {} entries, expected {} rows × {width}",
                        column.len(),
                        self.rows
                    ),
                ));
            }
        }
        if self.info.friction.len() != self.info.contacts.len()
            || self.info.joints.len() != self.info.dof
        {
            return Err(Error::invalid_parameter(
                "result info",
                "joint or contact lists do not match their counts",
            ));
        }
        Ok(())
    }

    /// Row `k` of a series of width `w` (`None` beyond the end).
    pub fn row<'a>(&self, series: &'a [f64], k: usize, w: usize) -> Option<&'a [f64]> {
        series.get(k * w..(k + 1) * w)
    }

    /// Index of a named point in the point series.
    ///
    /// # Errors
    /// Unknown name.
    pub fn point_index(&self, name: &str) -> Result<usize> {
        self.info
            .points
            .iter()
            .position(|p| p == name)
            .ok_or_else(|| Error::UnknownPoint {
                name: name.to_string(),
                known: self.info.points.clone(),
            })
    }

    /// Position of a named point at sample `k` (m).
    ///
    /// # Errors
    /// Unknown name; `k` beyond the recorded samples.
    pub fn point_position(&self, name: &str, k: usize) -> Result<[f64; 3]> {
        let i = self.point_index(name)?;
        if k >= self.rows {
            return Err(Error::invalid_parameter(
                "sample index",
                format!("{k} is out of range: the run has {} samples", self.rows),
            ));
        }
        let w = 3 * self.info.points.len();
        let r = &self.series.point_position[k * w + 3 * i..k * w + 3 * i + 3];
        Ok([r[0], r[1], r[2]])
    }

    /// Index of a telemetry channel.
    pub fn telemetry_index(&self, name: &str) -> Option<usize> {
        self.info.telemetry.iter().position(|n| n == name)
    }

    /// The column names of [`SimulationResult::to_csv`], in order.
    pub fn csv_header(&self) -> Vec<String> {
        let info = &self.info;
        let mut h = vec!["t".to_string()];
        for prefix in ["q", "qd", "current", "input", "tau"] {
            h.extend(info.joints.iter().map(|j| format!("{prefix}_{j}")));
        }
        for prefix in [
            "f_n",
            "f_n_held",
            "f_t",
            "residual",
            "residual_rate",
            "sliding_speed",
        ] {
            h.extend(info.contacts.iter().map(|c| format!("{prefix}_{c}")));
        }
        for p in &info.points {
            h.extend(["x", "y", "z"].iter().map(|a| format!("{p}_{a}")));
        }
        for p in &info.points {
            h.extend(["vx", "vy", "vz"].iter().map(|a| format!("{p}_{a}")));
        }
        h.extend(info.telemetry.iter().cloned());
        h
    }

    /// Writes the time series as CSV (one row per sample, columns [`csv_header`](Self::csv_header)).
    ///
    /// # Errors
    /// I/O errors.
    pub fn to_csv(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let io = |e: csv::Error| Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let mut w = csv::Writer::from_path(path).map_err(io)?;
        w.write_record(self.csv_header()).map_err(io)?;
        let columns = self.series.columns(&self.info);
        let mut row: Vec<f64> = Vec::new();
        for k in 0..self.rows {
            row.clear();
            for (series, width) in &columns {
                row.extend_from_slice(&series[k * width..(k + 1) * width]);
            }
            w.write_record(row.iter().map(|v| format!("{v}")))
                .map_err(io)?;
        }
        w.flush().map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a result written by [`to_json`](Self::to_json) (checked like any deserialization).
    ///
    /// # Errors
    /// [`Error::Parse`] with the position, including inconsistent series.
    pub fn from_json_str(text: &str) -> Result<Self> {
        crate::model::parse("result", "<string>", text, crate::model::Format::Json)
    }

    /// Reads a result file written by [`to_json`](Self::to_json).
    ///
    /// # Errors
    /// [`Error::Io`] and the errors of [`from_json_str`](Self::from_json_str).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::model::read_text(path)?;
        crate::model::parse(
            "result",
            &path.display().to_string(),
            &text,
            crate::model::Format::Json,
        )
    }

    /// Writes the whole result (info, series, events) as JSON.
    ///
    /// # Errors
    /// I/O errors.
    pub fn to_json(&self, path: impl AsRef<Path>) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| {
            Error::invalid_parameter("result", format!("cannot be written as JSON: {e}"))
        })?;
        crate::model::write_text(path.as_ref(), &text)
    }
}
