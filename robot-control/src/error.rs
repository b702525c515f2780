//! The crate's error type.

use diffeo_ds::DsError;
use diffeo_ds::pose::PoseError;
use franka_kin::KinError;
use thiserror::Error;

/// Everything that can stop a tick or refuse a model. After any error of
/// [`Controller::tick`](crate::Controller::tick) the caller stops the arm (for example with
/// [`Controller::stop_tick`](crate::Controller::stop_tick) or the robot's own stop motion): no
/// command was produced.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ControlError {
    /// A measured value (joint angles or velocities) was NaN or infinite.
    #[error("non-finite value in the measured {what}")]
    NonFiniteState {
        /// Which measurement.
        what: &'static str,
    },
    /// The model file does not say what its coordinates mean (no data record with a frame).
    #[error(
        "the model does not record its frame (trained before models recorded their data?); \
         retrain it, or name the frame explicitly with Controller::with_frame"
    )]
    NoFrame,
    /// The model's frame is one the controller cannot command (task space).
    #[error(
        "a `{frame}` model cannot drive the arm; the controller takes `cartesian` (3-D), `pose` (6-D) or `joint` (7-D) models"
    )]
    UnsupportedFrame {
        /// The model's frame name.
        frame: &'static str,
    },
    /// The model's frame cannot give the command mode asked for (a joint-space model has no
    /// Cartesian velocity command).
    #[error("a `{frame}` model gives joint velocities: use CommandMode::JointVelocity")]
    UnsupportedMode {
        /// The model's frame name.
        frame: &'static str,
    },
    /// The model's normalisation names a unit its frame does not use (e.g. a `cartesian` model
    /// in mm: the controller works in metres and radians).
    #[error("a `{frame}` model must be in {expected}, this one's normalisation says `{unit}`")]
    UnitMismatch {
        /// The frame name.
        frame: &'static str,
        /// The unit the model file names.
        unit: String,
        /// The units the frame uses.
        expected: &'static str,
    },
    /// The model's dimension does not fit its frame.
    #[error("a `{frame}` model must be {expected}-D, this one is {got}-D")]
    DimensionMismatch {
        /// The frame name.
        frame: &'static str,
        /// The dimension the frame needs.
        expected: usize,
        /// The model's dimension.
        got: usize,
    },
    /// A frame given explicitly disagrees with the one the model records.
    #[error("the model records the frame `{recorded}`, not `{given}`")]
    FrameDisagrees {
        /// The recorded frame's name.
        recorded: &'static str,
        /// The given frame's name.
        given: &'static str,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {name} = {value} ({requirement})")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// Kinematics failed (a joint outside its limits, a bad IK setting).
    #[error("kinematics")]
    Kinematics(#[from] KinError),
    /// Evaluating the learned DS failed.
    #[error("evaluating the DS")]
    Ds(#[from] DsError),
    /// The pose left the log map's domain or another pose map failed.
    #[error("pose state")]
    Pose(#[from] PoseError),
    /// A simulated reach's start position has no IK solution (with the hand orientation held).
    #[error("start {start:?} is not reachable")]
    UnreachableStart {
        /// The hand position asked for (m).
        start: [f64; 3],
        /// Why IK failed.
        #[source]
        source: KinError,
    },
    /// A simulated reach was given a demonstration without samples.
    #[error("the demonstration has no samples")]
    EmptyDemonstration,
    /// A computed command was not finite (never sent).
    #[error("the computed {what} is not finite; no command was produced")]
    NonFiniteCommand {
        /// Which part of the command.
        what: &'static str,
    },
}
