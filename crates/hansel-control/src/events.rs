//! What the controller tells its log each tick: the active behaviour and the events of
//! the MAPE-K loop (line lost, stage started, reacquired, failed, ...).

use hansel_core::{Pose2, Stamp};
use serde::{Deserialize, Serialize};

/// The behaviour the decision layer chose for this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// P2 on the near mask.
    Follow,
    /// P2 on the far-field mask only (slowed).
    FollowFar,
    /// P2 on the remembered line where the camera no longer sees it
    /// (`line_following.method = memory`).
    FollowMemory,
    /// Before the line was first followed: turning within
    /// `acquire_heading_limit_deg` of the start heading until it is in view.
    Acquire,
    /// The line is absent but the grace window has not run out: the robot keeps its
    /// last line-following command (a brief dropout should not jerk it; see
    /// `decision.rs`).
    Grace,
    /// The line ran into a corner and left the view: drive on to the corner, then pivot
    /// toward the side the outgoing segment left the image by (before the grace window).
    Corner,
    /// P1: an obstacle within d_warn: slow and steer toward the larger gap.
    AvoidWarn,
    /// P1: an obstacle within d_near: bounded pivot in place.
    AvoidPivot,
    /// P3, before Stage 1 (`forward_search_m`): driving on along the last followed arc.
    Forward,
    /// P3 Stage 1: spin in place and search.
    Spin,
    /// P3 Stage 1 (`approach_max_m`): driving to a line seen too far away to confirm.
    Approach,
    /// P3 Stage 1: holding still while frames confirm a candidate.
    Confirming,
    /// Stabilisation hold after a confirmation.
    Stabilize,
    /// P3 Stage 2: driving to a breadcrumb.
    Navigate,
    /// P3 Stage 2: turning to the crumb's heading on arrival.
    AlignCrumb,
    /// Recovery failed: motors stopped for good.
    Failed,
    /// Monitor phase: the frame was unusable, motors stopped.
    SafeStop,
}

/// Why recovery gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailReason {
    /// N_max spin-navigate cycles spent.
    BudgetExhausted,
}

/// Something that happened in a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// Both line masks went empty: the grace window starts.
    GraceStarted {
        t_s: f64,
    },
    /// The line came back within the grace window.
    GraceEnded {
        t_s: f64,
    },
    /// The line is declared lost (grace window over): recovery starts.
    LineLost {
        t_s: f64,
        pose: Pose2,
    },
    /// The view changed more than the robot's own motion explains (`[kidnap]`): the
    /// pose is unknown, and what was recorded in the odometry's frame is dropped.
    KidnapDetected {
        t_s: f64,
    },
    /// The pose was found again against the keyframe map (`[relocalisation]`).
    Relocalised {
        t_s: f64,
        pose: Pose2,
        keyframe: usize,
        inliers: usize,
    },
    /// The forward search starts (`forward_search_m`), along an arc of this curvature.
    ForwardStarted {
        t_s: f64,
        curvature: f64,
    },
    /// The forward search drove its distance without a confirmation: Stage 1 follows.
    ForwardEnded {
        t_s: f64,
    },
    Stage1Started {
        t_s: f64,
        cycle: u32,
        clockwise: bool,
    },
    Stage1Timeout {
        t_s: f64,
        cycle: u32,
    },
    Stage2Started {
        t_s: f64,
        cycle: u32,
        target: Pose2,
        distance_m: f64,
    },
    /// No breadcrumb is far enough away: Stage 2 is skipped.
    Stage2NoTarget {
        t_s: f64,
        cycle: u32,
    },
    Stage2Arrived {
        t_s: f64,
        cycle: u32,
    },
    Stage2Timeout {
        t_s: f64,
        cycle: u32,
    },
    /// N_confirm consecutive frames confirmed the line: the reacquisition moment.
    /// `stage` 0 is the forward search, 1 and 2 the paper's stages.
    Reacquired {
        t_s: f64,
        cycle: u32,
        stage: u8,
    },
    /// The stabilisation hold ended with the line in view: back to following.
    Recovered {
        t_s: f64,
    },
    /// The stabilisation hold ended without the line: the search goes on.
    StabilizeLost {
        t_s: f64,
    },
    RecoveryFailed {
        t_s: f64,
        reason: FailReason,
    },
    AvoidStarted {
        t_s: f64,
        distance_m: f64,
        pivot: bool,
    },
    AvoidEnded {
        t_s: f64,
    },
    /// Monitor: the frame was rejected and the motors stopped.
    FrameRejected {
        t_s: f64,
        reason: String,
    },
    /// Monitor: too long since the previous frame; motors stopped for this tick.
    StampGap {
        t_s: f64,
        gap_s: f64,
    },
    /// The line was found for the first time (`recovery.acquire_heading_limit_deg`):
    /// following begins, `turned_deg` from the heading the robot started with.
    Acquired {
        t_s: f64,
        turned_deg: f64,
    },
}

impl Event {
    pub fn t_s(&self) -> f64 {
        match self {
            Event::GraceStarted { t_s }
            | Event::GraceEnded { t_s }
            | Event::LineLost { t_s, .. }
            | Event::ForwardStarted { t_s, .. }
            | Event::ForwardEnded { t_s }
            | Event::KidnapDetected { t_s }
            | Event::Relocalised { t_s, .. }
            | Event::Stage1Started { t_s, .. }
            | Event::Stage1Timeout { t_s, .. }
            | Event::Stage2Started { t_s, .. }
            | Event::Stage2NoTarget { t_s, .. }
            | Event::Stage2Arrived { t_s, .. }
            | Event::Stage2Timeout { t_s, .. }
            | Event::Reacquired { t_s, .. }
            | Event::Recovered { t_s }
            | Event::StabilizeLost { t_s }
            | Event::RecoveryFailed { t_s, .. }
            | Event::AvoidStarted { t_s, .. }
            | Event::AvoidEnded { t_s }
            | Event::FrameRejected { t_s, .. }
            | Event::StampGap { t_s, .. }
            | Event::Acquired { t_s, .. } => *t_s,
        }
    }
}

/// Seconds of a stamp, for events.
pub(crate) fn secs(t: Stamp) -> f64 {
    t.as_secs()
}
