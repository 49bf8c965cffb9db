//! Telemetry channels: what a controller records at each sample beside the state.
//!
//! A controller declares its channels once, as a list of [`TelemetryChannel`]s (name, width,
//! meaning). The recorded telemetry row is the channels side by side in that order: channel k
//! occupies the `width` columns after those of channels 0..k, named by
//! [`TelemetryChannel::column_names`] (the name itself for width 1, `<name>_x`, `_y`, `_z` for
//! a position, `<name>_<i>` otherwise). Readers such as the [`Summary`](crate::sim::Summary)
//! find a quantity by its [`Meaning`] and the channel's offset, never by its name.
//!
//! A controller that only names its columns ([`Controller::telemetry_names`](super::Controller::telemetry_names),
//! e.g. one written in Python) gets one width-1 channel per name, its meaning read from the
//! name by the documented convention of [`TelemetryChannel::from_name`]: `f_nd_<contact>` is a
//! force target, `<point>_error` a task error, `task_manipulability` the task manipulability.

use serde::{Deserialize, Serialize};

/// What a telemetry channel holds (with its unit).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Meaning {
    /// The desired position r_d(t) of a motion task's point (m, world x, y, z; width 3).
    TaskTarget {
        /// The task's point.
        point: String,
    },
    /// The task error |S(r_d − r)| (m; width 1).
    TaskError {
        /// The task's point.
        point: String,
    },
    /// The smallest singular value σ of the task map B_k (width 1; NaN where not computed).
    TaskSingularValue {
        /// The task's point.
        point: String,
    },
    /// σ_min of the stacked task Jacobians on the constraint's null space (m/rad; width 1).
    TaskManipulability,
    /// The desired normal force f_nd of a contact (N; width 1; NaN while its force task is
    /// off: the contact open, or a phase without force task).
    ForceTarget {
        /// The contact's name.
        contact: String,
    },
    /// The commanded joint torque τ before conversion to the input (N·m; width s).
    JointTorque,
    /// The index of the controller's active phase (width 1; NaN before the first call).
    Phase,
    /// Whether a contact's force task is on: 1 or 0 (width 1).
    ForceTaskOn {
        /// The contact's name.
        contact: String,
    },
    /// Anything else.
    Other,
}

/// One declared telemetry channel (see the module docs).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TelemetryChannel {
    /// The channel's name (the column name for width 1, the stem of the column names else).
    pub name: String,
    /// Number of columns (≥ 1).
    pub width: usize,
    /// What the columns hold.
    pub meaning: Meaning,
}

impl TelemetryChannel {
    /// A channel.
    pub fn new(name: impl Into<String>, width: usize, meaning: Meaning) -> Self {
        TelemetryChannel {
            name: name.into(),
            width,
            meaning,
        }
    }

    /// A width-1 channel whose meaning is read from its name: `f_nd_<contact>` →
    /// [`Meaning::ForceTarget`], `<point>_error` → [`Meaning::TaskError`],
    /// `task_manipulability` → [`Meaning::TaskManipulability`], anything else
    /// [`Meaning::Other`]. For controllers that name their columns without declaring channels.
    pub fn from_name(name: &str) -> Self {
        let meaning = if let Some(contact) = name.strip_prefix("f_nd_") {
            Meaning::ForceTarget {
                contact: contact.to_string(),
            }
        } else if name == "task_manipulability" {
            Meaning::TaskManipulability
        } else if let Some(point) = name.strip_suffix("_error") {
            Meaning::TaskError {
                point: point.to_string(),
            }
        } else {
            Meaning::Other
        };
        TelemetryChannel::new(name, 1, meaning)
    }

    /// The names of the channel's columns (see the module docs).
    pub fn column_names(&self) -> impl Iterator<Item = String> + '_ {
        let axes = matches!(self.meaning, Meaning::TaskTarget { .. }) && self.width == 3;
        (0..self.width).map(move |i| match (self.width, axes) {
            (1, _) => self.name.clone(),
            (_, true) => format!("{}_{}", self.name, ["x", "y", "z"][i]),
            _ => format!("{}_{i}", self.name),
        })
    }
}

/// The column names of channels laid side by side.
pub fn column_names(channels: &[TelemetryChannel]) -> Vec<String> {
    channels.iter().flat_map(|c| c.column_names()).collect()
}

/// Each channel with the offset of its first column, for channels laid side by side.
pub fn with_offsets(
    channels: &[TelemetryChannel],
) -> impl Iterator<Item = (usize, &TelemetryChannel)> {
    channels.iter().scan(0, |offset, c| {
        let at = *offset;
        *offset += c.width;
        Some((at, c))
    })
}
