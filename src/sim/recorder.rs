//! Recorded time series, events, and their CSV/JSON output.
//!
//! Memory: a recording holds `rows × values per row` f64 (8 bytes each; one row per sample,
//! the values of every [`TimeSeries::SERIES`] side by side). A run reserves room for
//! min(its samples, [`RESERVE_CHUNK_ROWS`]) rows up front (a paced run also writes it once
//! before its clock starts, [`Recorder::prefault`]), so a run of up to that many samples never
//! allocates while it steps; a longer one grows its storage geometrically (doubling, at
//! most to the run's samples) as samples arrive, with fallible reservation. A run whose whole
//! recording would be larger than [`MAX_RECORDING_BYTES`], or that the allocator refuses, is
//! refused before it starts with [`Error::OutOfMemory`] naming its size; an allocation refused
//! while it grows stops the run with the same error (the samples so far are kept).

use super::settings::{SampleMode, SimulationSettings};
use super::summary::Summary;
use crate::control::TelemetryChannel;
use crate::dynamics::kinematics::{cached_point_position, cached_point_velocity};
use crate::error::{Error, Result};
use crate::integrate::extend_small;
use crate::model::{Data, Model, PointId};
pub use crate::system::Limit;
use crate::system::{Actuation, BracedSystem, Solver, SystemData};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::num::NonZeroUsize;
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
    /// An open unilateral contact reached its surface (its gap crossed 0 approaching), located
    /// inside the step; an [`Impact`](EventKind::Impact) follows when it arrives moving.
    TouchDown {
        /// Contact index.
        contact: usize,
        /// The normal approach speed −v_n⁻ (m/s).
        speed: f64,
    },
    /// A closed unilateral contact opened: its force would have gone below 0.
    LiftOff {
        /// Contact index.
        contact: usize,
    },
    /// A sliding contact stopped: its sliding speed reached 0 and the force is inside the cone.
    Stick {
        /// Contact index.
        contact: usize,
    },
    /// A sticking contact started sliding: its tangential force reached μ_s f_n.
    Slip {
        /// Contact index.
        contact: usize,
    },
    /// The velocity jump of a touch-down (Newton restitution, complementarity).
    Impact {
        /// Contact index (the one touching down).
        contact: usize,
        /// Its normal impulse (N·s).
        impulse: f64,
        /// Its tangential impulse magnitude (N·s).
        tangential_impulse: f64,
        /// The kinetic energy the impact removed (J).
        energy_lost: f64,
        /// Whether the contact stays closed after it (plastic, or below the closing speed).
        closed: bool,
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
    /// Armature resistance R of each joint's motor (Ω; empty in results written before it was
    /// recorded).
    #[serde(default)]
    pub resistance: Vec<f64>,
    /// The description of the model run (links, joints, points, collision shapes), so that a
    /// result can be drawn on its own (Python's `Result.animate`); `None` in results written
    /// before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<crate::model::ModelSpec>,
    /// Each contact's description (point, surface, friction), in contact order (p); `None`
    /// for a contact on a custom surface. Empty in results written before it was recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contact_specs: Vec<Option<crate::contact::ContactSpec>>,
}

impl RunInfo {
    /// The CSV column names of a result with this description, in order (one per value of a
    /// row: `t`, `q_<joint>`, ..., then the telemetry names).
    pub fn column_names(&self) -> Vec<String> {
        let mut h = Vec::new();
        for s in TimeSeries::SERIES {
            s.width.column_names(s.name, self, &mut h);
        }
        h
    }

    /// Checks that every column name is used once: the controller's telemetry names must
    /// differ from each other and from the result's own columns (a CSV file or a DataFrame
    /// with two columns of one name loses one of them).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first repeated column.
    pub fn check_column_names(&self) -> Result<()> {
        let names = self.column_names();
        let mut seen = std::collections::HashSet::with_capacity(names.len());
        match names.iter().find(|n| !seen.insert(n.as_str())) {
            Some(n) => Err(Error::invalid_parameter(
                "controller telemetry",
                format!(
                    "the column {n:?} appears twice in the recording: telemetry names must be \
                     unique and differ from the result's own columns"
                ),
            )),
            None => Ok(()),
        }
    }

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
            resistance: system.resistances().to_vec(),
            model: Some(model.spec().clone()),
            contact_specs: system.contacts().iter().map(|c| c.spec()).collect(),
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

/// How many values a series has per sample (its row width), and how its CSV columns are named.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// One value per sample; the column is named after the series.
    Scalar,
    /// One per joint (s); columns `<series>_<joint>`.
    Joints,
    /// One per contact (p); columns `<series>_<contact>`.
    Contacts,
    /// Three per named point; columns `<point>_<axis>` with these axis labels.
    Points([&'static str; 3]),
    /// One per controller telemetry channel; columns named after the channels.
    Telemetry,
}

impl Width {
    /// Values per sample in a run described by `info`.
    pub fn of(self, info: &RunInfo) -> usize {
        match self {
            Width::Scalar => 1,
            Width::Joints => info.dof,
            Width::Contacts => info.contacts.len(),
            Width::Points(_) => 3 * info.points.len(),
            Width::Telemetry => info.telemetry.len(),
        }
    }

    /// Appends the CSV column names of series `name` (one per value of a row) to `out`.
    fn column_names(self, name: &str, info: &RunInfo, out: &mut Vec<String>) {
        match self {
            Width::Scalar => out.push(name.to_string()),
            Width::Joints => out.extend(info.joints.iter().map(|j| format!("{name}_{j}"))),
            Width::Contacts => out.extend(info.contacts.iter().map(|c| format!("{name}_{c}"))),
            Width::Points(axes) => {
                for p in &info.points {
                    out.extend(axes.iter().map(|a| format!("{p}_{a}")));
                }
            }
            Width::Telemetry => out.extend(info.telemetry.iter().cloned()),
        }
    }
}

/// The declaration of one recorded series (an entry of [`TimeSeries::SERIES`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Series {
    /// Name: the field of [`TimeSeries`], the JSON key, the Python attribute.
    pub name: &'static str,
    /// Values per sample and CSV column naming.
    pub width: Width,
    /// Unit of the values.
    pub unit: &'static str,
    /// What the values are.
    pub meaning: &'static str,
}

/// What one sample is recorded from.
pub(crate) struct Sample<'a> {
    pub(crate) t: f64,
    pub(crate) system: &'a BracedSystem,
    pub(crate) sd: &'a SystemData,
    pub(crate) f_n_held: &'a [f64],
    pub(crate) telemetry: &'a [f64],
}

/// Appends one sample's row of a series (gives the closures of the table their types).
#[inline(always)]
fn record_into(x: &Sample<'_>, out: &mut Vec<f64>, f: impl FnOnce(&Sample<'_>, &mut Vec<f64>)) {
    f(x, out)
}

/// The shape of a series in the field docs.
macro_rules! rows_of {
    (Scalar) => {
        "one per sample"
    };
    (Joints) => {
        "rows × s"
    };
    (Contacts) => {
        "rows × p"
    };
    (Points) => {
        "rows × 3·points"
    };
    (Telemetry) => {
        "rows × telemetry channels"
    };
}

/// Declares [`TimeSeries`] from its table: one line per series with its name, width, unit,
/// meaning and how a sample's row is recorded. Everything else (the struct and its JSON form,
/// [`TimeSeries::SERIES`], reserving, truncating, recording, the CSV header and rows, the
/// result check, the Python getters and `to_pandas`) is derived from it.
macro_rules! time_series {
    ($( $name:ident : $width:ident $(($axes:expr))?, $unit:literal, $meaning:literal,
        $record:expr; )*) => {
        /// Time series of a run, one row per sample `t_k = k h`, stored row-major per quantity
        /// (e.g. `q[k * s + j]` is joint j at sample k); see [`TimeSeries::SERIES`].
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct TimeSeries {
            $(
                #[doc = concat!($meaning, " (", $unit, "; ", rows_of!($width), ").")]
                #[serde(deserialize_with = "nullable_floats")]
                pub $name: Vec<f64>,
            )*
        }

        impl TimeSeries {
            /// Every series, in the order of the fields, the JSON and the CSV columns.
            pub const SERIES: &'static [Series] = &[$(
                Series {
                    name: stringify!($name),
                    width: Width::$width $(($axes))?,
                    unit: $unit,
                    meaning: $meaning,
                },
            )*];

            fn fields(&self) -> [&Vec<f64>; Self::SERIES.len()] {
                [$(&self.$name),*]
            }

            fn fields_mut(&mut self) -> [&mut Vec<f64>; Self::SERIES.len()] {
                [$(&mut self.$name),*]
            }

            /// Appends one sample to every series.
            #[inline]
            fn record(&mut self, x: &Sample<'_>) {
                $(record_into(x, &mut self.$name, $record);)*
            }
        }
    };
}

/// Appends a point quantity (`at`: position or velocity) of every named point.
#[inline(always)]
fn points(x: &Sample<'_>, out: &mut Vec<f64>, at: impl Fn(&Model, &Data, PointId) -> Vector3<f64>) {
    let model = x.system.model();
    for k in 0..model.point_count() {
        out.extend_from_slice(at(model, x.sd.rigid_body(), PointId(k)).as_slice());
    }
}

time_series! {
    t: Scalar, "s", "Sample times",
        |x, out| out.push(x.t);
    q: Joints, "rad or m", "Joint positions",
        |x, out| extend_small(out, x.sd.positions().as_slice());
    qd: Joints, "rad/s or m/s", "Joint velocities",
        |x, out| extend_small(out, x.sd.velocities().as_slice());
    current: Joints, "A",
        "Motor currents: the state in voltage mode, the input in current mode",
        |x, out| extend_small(out, x.sd.currents().as_slice());
    input: Joints, "N·m, A or V by the actuation mode", "The input after saturation",
        |x, out| extend_small(out, x.sd.applied_input().as_slice());
    tau: Joints, "N·m or N", "Joint torques applied by the actuators",
        |x, out| extend_small(out, x.sd.joint_torques().as_slice());
    f_n: Contacts, "N", "Normal forces at the sample with this sample's input",
        |x, out| extend_small(out, x.sd.normal_forces().as_slice());
    f_n_held: Contacts, "N",
        "Normal forces at the sample with the previous step's input still held, i.e. at the \
         end of the previous step under zero-order hold (equal to `f_n` at the first sample \
         and under continuous control, where nothing is held)",
        |x, out| extend_small(out, x.f_n_held);
    f_t: Contacts, "N", "Friction magnitudes: K f_n (regularized), μ_k f_n (sliding), |f_t| (sticking), 0 (open)",
        |x, out| extend_small(out, x.sd.friction_forces().as_slice());
    residual: Contacts, "m", "Constraint residuals C(q)",
        |x, out| extend_small(out, x.sd.constraint_residual().as_slice());
    residual_rate: Contacts, "m/s", "Constraint velocity residuals Ċ",
        |x, out| extend_small(out, x.sd.constraint_rate().as_slice());
    sliding_speed: Contacts, "m/s", "Sliding speeds of the contact points",
        |x, out| extend_small(out, x.sd.sliding_speeds().as_slice());
    contact_modes: Contacts, "0 open, 1 sticking, 2 sliding",
        "Contact modes (small integers as f64: 0 open, 1 sticking, 2 sliding)",
        |x, out| out.extend(x.sd.contact_modes().iter().map(|m| f64::from(m.code())));
    friction_margin: Contacts, "N",
        "Tangential margin μ_s f_n − |f_t| of sticking contacts under Coulomb friction (0 otherwise)",
        |x, out| extend_small(out, x.sd.friction_margins().as_slice());
    impact_energy: Scalar, "J", "Kinetic energy removed by impacts since the start",
        |x, out| out.push(x.sd.impact_energy());
    torque_squared_integral: Scalar, "N²·m²·s",
        "∫τᵀτ dt since the start, integrated at the RK4 stages",
        |x, out| out.push(x.sd.effort_integrals().torque_squared);
    mechanical_work: Scalar, "J",
        "Work of the joint torques ∫τᵀq̇ dt since the start, integrated at the RK4 stages",
        |x, out| out.push(x.sd.effort_integrals().mechanical_work);
    copper_loss: Scalar, "J",
        "Copper loss ∫iᵀRi dt since the start, integrated at the RK4 stages (0 in torque mode)",
        |x, out| out.push(x.sd.effort_integrals().copper_loss);
    electrical_energy: Scalar, "J",
        "Electrical input energy since the start, integrated at the RK4 stages: ∫vᵀi dt in \
         voltage mode, ∫(iᵀRi + τᵀq̇) dt in current mode (the inductance neglected), 0 in \
         torque mode",
        |x, out| out.push(x.sd.effort_integrals().electrical_energy);
    point_position: Points(["x", "y", "z"]), "m", "World positions of the named points",
        |x, out| points(x, out, cached_point_position);
    point_velocity: Points(["vx", "vy", "vz"]), "m/s", "World velocities of the named points",
        |x, out| points(x, out, cached_point_velocity);
    telemetry: Telemetry, "by channel", "Controller telemetry",
        |x, out| extend_small(out, x.telemetry);
}

impl TimeSeries {
    /// Every series with its row width, in the order of [`TimeSeries::SERIES`].
    pub fn columns(
        &self,
        info: &RunInfo,
    ) -> impl Iterator<Item = (&'static Series, &[f64], usize)> {
        Self::SERIES
            .iter()
            .zip(self.fields())
            .map(|(s, v)| (s, v.as_slice(), s.width.of(info)))
    }

    fn columns_mut(&mut self, info: &RunInfo) -> impl Iterator<Item = (&mut Vec<f64>, usize)> {
        let widths = Self::SERIES.iter().map(|s| s.width.of(info));
        self.fields_mut().into_iter().zip(widths)
    }

    /// The series called `name` (one of [`TimeSeries::SERIES`]).
    pub fn series(&self, name: &str) -> Option<&[f64]> {
        let k = Self::SERIES.iter().position(|s| s.name == name)?;
        Some(self.fields()[k].as_slice())
    }

    /// The series called `name`, to fill (e.g. when rebuilding a result from storage).
    pub fn series_mut(&mut self, name: &str) -> Option<&mut Vec<f64>> {
        let k = Self::SERIES.iter().position(|s| s.name == name)?;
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
    /// Rows every series has room for.
    capacity: usize,
    /// Rows of the whole run.
    planned: usize,
}

const EVENT_CAPACITY: usize = 4096;

/// Rows (samples) a recorder reserves up front at most: 65 536, i.e. 327 s of a run at 5 ms;
/// the paper's arm records 64 values per row, so this is 34 MB. Longer runs grow their
/// storage as samples arrive.
pub const RESERVE_CHUNK_ROWS: usize = 1 << 16;

/// The largest recording a run accepts: 16 GB (16e9 bytes) of time series, e.g. 3.1e7 samples
/// of the paper's arm (64 values per sample), 1.6e5 s at 5 ms. A larger run is refused with
/// [`Error::OutOfMemory`] before it starts.
pub const MAX_RECORDING_BYTES: u64 = 16_000_000_000;

/// Reserves room for `additional` more values in `column`, as [`Error::OutOfMemory`] when the
/// allocator refuses.
fn try_reserve(column: &mut Vec<f64>, additional: usize, what: impl Fn() -> String) -> Result<()> {
    column
        .try_reserve_exact(additional)
        .map_err(|e| Error::OutOfMemory {
            what: what(),
            bytes: (additional as u64).saturating_mul(8),
            reason: format!("the allocator refused: {e}"),
        })
}

impl Recorder {
    /// A recorder for a run of `rows` samples: refuses a recording larger than
    /// [`MAX_RECORDING_BYTES`] or than the allocator can give, then reserves the first
    /// [`RESERVE_CHUNK_ROWS`] rows.
    pub(crate) fn with_capacity(info: RunInfo, rows: usize) -> Result<Self> {
        let mut series = TimeSeries::default();
        let width: usize = series.columns_mut(&info).map(|(_, w)| w).sum();
        let what = || format!("the recording of {rows} samples × {width} values");
        let bytes = (rows as u64).saturating_mul(width as u64).saturating_mul(8);
        if bytes > MAX_RECORDING_BYTES {
            return Err(Error::OutOfMemory {
                what: what(),
                bytes,
                reason: format!(
                    "more than the limit of {}, MAX_RECORDING_BYTES; shorten the run or \
                     lengthen its step",
                    crate::error::bytes_text(MAX_RECORDING_BYTES)
                ),
            });
        }
        // Can the whole recording be had at all? (Address space only: nothing is touched.)
        try_reserve(&mut Vec::new(), rows.saturating_mul(width), what)?;
        let mut recorder = Recorder {
            series,
            info,
            events: Vec::with_capacity(EVENT_CAPACITY),
            events_dropped: 0,
            rows: 0,
            capacity: 0,
            planned: rows,
        };
        recorder.grow(rows.min(RESERVE_CHUNK_ROWS))?;
        Ok(recorder)
    }

    /// Makes room for `rows` rows in every series.
    fn grow(&mut self, rows: usize) -> Result<()> {
        let planned = self.planned;
        for (column, width) in self.series.columns_mut(&self.info) {
            let additional = (rows * width).saturating_sub(column.len());
            try_reserve(column, additional, || {
                format!("the recording of {planned} samples (growing to {rows} samples)")
            })?;
        }
        self.capacity = rows;
        Ok(())
    }

    /// Writes the reserved room of every series once (zeros, then back to the recorded
    /// length; the capacity stays), so that no later sample pays a first-touch page fault:
    /// for a paced run ([`Sink::prefault`](super::Sink::prefault)), where a fault would be
    /// jitter. A batch run does without (the faults cost the same inside the run as here).
    pub fn prefault(&mut self) {
        for (column, _) in self.series.columns_mut(&self.info) {
            let len = column.len();
            column.resize(column.capacity(), 0.0);
            column.truncate(len);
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
    ) -> Result<()> {
        if self.rows >= self.capacity {
            let rows = self
                .capacity
                .saturating_mul(2)
                .min(self.planned)
                .max(self.rows + 1);
            self.grow(rows)?;
        }
        self.series.record(&Sample {
            t,
            system,
            sd,
            f_n_held,
            telemetry,
        });
        self.rows += 1;
        Ok(())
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
            thinning: None,
        }
    }
}

/// Checks a thinning stride (`record` = n: every n-th sample kept).
///
/// # Errors
/// [`Error::InvalidParameter`] naming `record` when `every` is 0.
pub(crate) fn record_every(every: usize) -> Result<NonZeroUsize> {
    NonZeroUsize::new(every).ok_or_else(|| {
        Error::invalid_parameter(
            "record",
            "every how many samples to keep must be at least 1, got 0",
        )
    })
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
    /// Set when the series were thinned ([`SimulationResult::thinned`]): which samples were
    /// kept, and the summary of the full run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thinning: Option<Thinning>,
}

/// How a result's series were thinned ([`SimulationResult::thinned`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thinning {
    /// Every how many samples a row was kept (samples 0, n, 2n, … and the final one).
    pub every: usize,
    /// Number of samples of the full run.
    pub full_rows: usize,
    /// The summary of the full run (default windows), which the thinned series cannot give.
    /// JSON writes its NaN and infinite figures as `null`; they read back as NaN.
    #[serde(deserialize_with = "nullable_summary")]
    pub summary: Summary,
}

/// A summary whose `null` numbers read as NaN (JSON has no NaN).
fn nullable_summary<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Summary, D::Error> {
    let v = serde_json::Value::deserialize(d)?;
    Summary::deserialize(NullAsNan(v)).map_err(serde::de::Error::custom)
}

/// A JSON value read with `null` as NaN where a number is expected (and as None where an
/// option is).
struct NullAsNan(serde_json::Value);

impl<'de> serde::de::IntoDeserializer<'de, serde_json::Error> for NullAsNan {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

impl<'de> serde::Deserializer<'de> for NullAsNan {
    type Error = serde_json::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(
        self,
        visitor: V,
    ) -> std::result::Result<V::Value, Self::Error> {
        use serde::de::value::{MapDeserializer, SeqDeserializer};
        use serde_json::Value;
        match self.0 {
            Value::Object(m) => visitor.visit_map(MapDeserializer::new(
                m.into_iter().map(|(k, v)| (k, Self(v))),
            )),
            Value::Array(a) => visitor.visit_seq(SeqDeserializer::new(a.into_iter().map(Self))),
            v => serde::Deserializer::deserialize_any(v, visitor),
        }
    }

    fn deserialize_f64<V: serde::de::Visitor<'de>>(
        self,
        visitor: V,
    ) -> std::result::Result<V::Value, Self::Error> {
        match self.0 {
            serde_json::Value::Null => visitor.visit_f64(f64::NAN),
            v => serde::Deserializer::deserialize_f64(v, visitor),
        }
    }

    fn deserialize_option<V: serde::de::Visitor<'de>>(
        self,
        visitor: V,
    ) -> std::result::Result<V::Value, Self::Error> {
        match self.0 {
            serde_json::Value::Null => visitor.visit_none(),
            v => visitor.visit_some(Self(v)),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 char str string bytes byte_buf unit
        unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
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
    #[serde(default)]
    thinning: Option<Thinning>,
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
            thinning: f.thinning,
        };
        r.check().map_err(serde::de::Error::custom)?;
        Ok(r)
    }
}

impl SimulationResult {
    /// The result with only every `every`-th row of each series kept: samples 0, n, 2n, …
    /// and always the final one (n = `every`), so it holds about 1/n of the memory. The events
    /// are kept whole (their `step` still counts the full run's samples), and the summary of
    /// the full run (default windows) is computed first and kept in [`Self::thinning`], so
    /// [`Summary::new`] of the thinned result equals that of the full one. `every` = 1 returns
    /// the result unchanged. Thinning a thinned result thins its rows again (`every`
    /// multiplies) and keeps the first summary.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `record` when `every` is 0.
    pub fn thinned(self, every: usize) -> Result<Self> {
        Ok(self.thinned_by(record_every(every)?))
    }

    /// [`Self::thinned`] with a stride known to be at least 1.
    pub(crate) fn thinned_by(mut self, every: NonZeroUsize) -> Self {
        let every = every.get();
        if every == 1 {
            return self;
        }
        let rows = self.rows;
        // Before the rows go: the summary must be the full run's.
        let thinning = match self.thinning.take() {
            Some(t) => Thinning {
                every: t.every.saturating_mul(every),
                ..t
            },
            None => Thinning {
                every,
                full_rows: rows,
                summary: Summary::new(&self),
            },
        };
        let kept = |k: usize| k % every == 0 || k + 1 == rows;
        let kept_rows = (0..rows).filter(|&k| kept(k)).count();
        let info = &self.info;
        for (column, width) in self.series.columns_mut(info) {
            let mut out = Vec::with_capacity(kept_rows * width);
            for k in (0..rows).filter(|&k| kept(k)) {
                out.extend_from_slice(&column[k * width..(k + 1) * width]);
            }
            // A new vector: the full column's memory is given back.
            *column = out;
        }
        self.thinning = Some(thinning);
        self.rows = kept_rows;
        self
    }

    /// Checks that the series have `rows × width` entries and the info is consistent.
    ///
    /// # Errors
    /// The first inconsistent series.
    pub fn check(&self) -> Result<()> {
        for (series, column, width) in self.series.columns(&self.info) {
            if Some(column.len()) != self.rows.checked_mul(width) {
                return Err(Error::InvalidResult {
                    field: format!("series.{}", series.name),
                    reason: format!(
                        "has {} entries, expected {} rows × {width}",
                        column.len(),
                        self.rows
                    ),
                });
            }
        }
        if self.info.friction.len() != self.info.contacts.len()
            || self.info.joints.len() != self.info.dof
        {
            return Err(Error::InvalidResult {
                field: "info".into(),
                reason: "joint or contact lists do not match their counts".into(),
            });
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

    /// The column names of [`SimulationResult::to_csv`], in order (see [`Width`]).
    pub fn csv_header(&self) -> Vec<String> {
        self.info.column_names()
    }

    /// Writes the time series as CSV (one row per sample, columns [`csv_header`](Self::csv_header)),
    /// atomically ([`write_atomic`](crate::model::write_atomic): a failed write keeps the
    /// previous file).
    ///
    /// # Errors
    /// [`Error::InvalidResult`] when the fields are inconsistent ([`check`](Self::check), e.g.
    /// edited by hand), before anything is written; [`Error::Io`] (with the OS error) and
    /// [`Error::NotADirectory`].
    pub fn to_csv(&self, path: impl AsRef<Path>) -> Result<()> {
        self.check()?;
        let columns: Vec<_> = self.series.columns(&self.info).collect();
        crate::model::write_atomic(path.as_ref(), |file| {
            let mut w = csv::Writer::from_writer(file);
            w.write_record(self.csv_header()).map_err(csv_io)?;
            let mut row: Vec<f64> = Vec::new();
            for k in 0..self.rows {
                row.clear();
                for (_, series, width) in &columns {
                    row.extend_from_slice(&series[k * width..(k + 1) * width]);
                }
                w.write_record(row.iter().map(|v| format!("{v}")))
                    .map_err(csv_io)?;
            }
            w.flush()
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

    /// Writes the whole result (info, series, events) as JSON, atomically (as
    /// [`to_csv`](Self::to_csv)).
    ///
    /// # Errors
    /// As [`to_csv`](Self::to_csv).
    pub fn to_json(&self, path: impl AsRef<Path>) -> Result<()> {
        self.check()?;
        crate::model::write_atomic(path.as_ref(), |w| Ok(serde_json::to_writer(w, self)?))
    }
}

/// The I/O error inside a CSV error (keeping its OS error code), or the CSV error as one.
fn csv_io(e: csv::Error) -> std::io::Error {
    if !e.is_io_error() {
        return std::io::Error::other(e);
    }
    match e.into_kind() {
        csv::ErrorKind::Io(io) => io,
        other => std::io::Error::other(format!("{other:?}")),
    }
}
