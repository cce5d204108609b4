//! The messages that nodes exchange. Every message carries the tick it belongs to; a tick is the
//! chain true pose → scan → pose estimate and map update → goal and path → velocity command → next
//! true pose. Messages are plain serde types; the wire format is the codec's business.

mod control;
mod decision;
mod mapping;
mod planning;
mod sensing;
mod trial;

pub use control::VelocityCommand;
pub use decision::{
    CellRun, DECISION_CANDIDATES_MAX, Decision, DecisionCandidate, DtDecisionTerms, LabelRun, SegmentLabels,
    SegmentLabelsError,
};
pub use mapping::{CellUpdate, MapUpdate, PoseEstimate, RebasedInsertion, ScanInsertion};
pub use planning::{ExplorerState, ExplorerStatus, Goal, GoalReason, Path};
pub use sensing::{Odometry, Scan, TruePose};
pub use trial::{Termination, TrialState, TrialStatus};

/// The index of a simulation step; tick `k` starts at sim time `k · dt_s`.
pub type Tick = u64;
