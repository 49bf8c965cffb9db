//! The paper's simulation (section 4) as a built-in scenario.

use super::scenario::{ControllerSpec, ModelSource, Scenario};
use super::simulation::{InitialCurrent, InitialState, SimulationSettings};
use crate::contact::{ContactSpec, Plane, SurfaceSpec};
use crate::control::{
    BracingForm, BracingSpec, DampedLeastSquares, FeedForward, TaskSpec, TrajectorySpec, VoltageLaw,
};
use crate::model::PAPER_INITIAL_Q;
use crate::system::{Actuation, FrictionModel, Solver, SystemSettings};

/// The paper scenario as a file (`scenarios/paper.toml`), embedded in the library.
pub const PAPER_SCENARIO_TOML: &str = include_str!("../../scenarios/paper.toml");

impl Scenario {
    /// The paper's simulation (section 4), with the conventions of `docs/paper.md`:
    ///
    /// - the paper arm ([`Model::paper_arm`](crate::Model::paper_arm)), elbow held on the plane
    ///   z = 0 with friction K = 0.1 (not given by the paper), target force f_2d = 30 N;
    /// - hand: the circle of centre (0, 1.1, 0.6) m, radius 0.2 m, period 10 s, counter-clockwise
    ///   seen from +x, phase 0, on y and z, k_p = 300, k_d = 50;
    /// - elbow: y = 0.54 m along the surface, k_pe = 100, k_de = 20;
    /// - the paper's form (42)–(45), no feed-forward; current actuation (the motor's inertia
    ///   and friction are in the dynamics and the current is commanded, so f_n = f_nd holds at
    ///   the samples; use voltage actuation for the full electrical dynamics);
    /// - 20 s, 5 ms, RK4, zero-order hold, initial angles (−0.2π, −0.6π, 0.8π, −0.4π) at rest.
    ///
    /// `scenarios/paper.toml` holds the same scenario (a test checks they are equal).
    pub fn paper() -> Scenario {
        let axis_y = [0.0, 1.0, 0.0];
        let axis_z = [0.0, 0.0, 1.0];
        Scenario {
            name: "paper".into(),
            model: ModelSource::Name("paper_arm".into()),
            actuation: Actuation::Current,
            // The paper's step and duration (section 4); the rest is the core's default
            // (zero-order hold, stop on a pulling contact).
            simulation: SimulationSettings {
                dt: 0.005,
                duration: 20.0,
                ..SimulationSettings::default()
            },
            system: SystemSettings {
                friction_regularization: 1e-2,
                friction_model: FrictionModel::Regularized,
                baumgarte: None,
                solver: Solver::Structured,
            },
            initial: InitialState {
                q: PAPER_INITIAL_Q.to_vec(),
                qd: vec![0.0; 4],
                current: InitialCurrent::Controller,
            },
            contacts: vec![ContactSpec {
                name: "elbow_on_table".into(),
                point: "elbow".into(),
                surface: SurfaceSpec::Plane(Plane {
                    normal: [0.0, 0.0, 1.0],
                    offset: 0.0,
                }),
                friction: 0.1,
                static_friction: None,
                restitution: 0.0,
                bilateral: true,
            }],
            obstacles: Vec::new(),
            controller: ControllerSpec::Bracing(BracingSpec {
                form: BracingForm::Paper,
                force_target: vec![30.0],
                tasks: vec![
                    TaskSpec {
                        point: "hand".into(),
                        axes: Some(vec![axis_y, axis_z]),
                        kp: 300.0,
                        kd: 50.0,
                        trajectory: Some(TrajectorySpec::Circle {
                            center: [0.0, 1.1, 0.6],
                            radius: 0.2,
                            period: 10.0,
                            phase: 0.0,
                            clockwise: false,
                            u: axis_y,
                            v: axis_z,
                        }),
                        orientation: None,
                    },
                    TaskSpec {
                        point: "elbow".into(),
                        axes: Some(vec![axis_y]),
                        kp: 100.0,
                        kd: 20.0,
                        trajectory: Some(TrajectorySpec::Constant {
                            position: [0.0, 0.54, 0.0],
                        }),
                        orientation: None,
                    },
                ],
                feedforward: FeedForward::None,
                damping: DampedLeastSquares::default(),
                null_damping: 0.0,
                voltage_law: VoltageLaw::Compensated { current_gain: 10.0 },
                phases: Vec::new(),
                posture: None,
            }),
            disturbances: Default::default(),
            controller_model: None,
            base_dir: None,
        }
    }
}
