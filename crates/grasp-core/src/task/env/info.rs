//! What a step reports: the outcome, the details and the reward by term.

use serde::Serialize;

use crate::sim::SimError;

/// Why an episode ended without success.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// Not ended, or ended in success.
    #[default]
    None,
    /// The grasp closed on nothing or did not lift the object.
    Missed,
    /// The hand hit the table or struck the object away.
    Collision,
    /// The object was lifted but did not stay in the hand.
    Slipped,
    /// The step limit was reached.
    Timeout,
    /// The step limit was reached while the last target was out of the arm's reach.
    IkInfeasible,
    /// The physics faulted (non-finite state, explosion, engine panic).
    SimFault,
}

impl Failure {
    /// All reasons, in their numeric code order.
    pub const ALL: [Failure; 7] = [
        Failure::None,
        Failure::Missed,
        Failure::Collision,
        Failure::Slipped,
        Failure::Timeout,
        Failure::IkInfeasible,
        Failure::SimFault,
    ];

    /// The snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            Failure::None => "none",
            Failure::Missed => "missed",
            Failure::Collision => "collision",
            Failure::Slipped => "slipped",
            Failure::Timeout => "timeout",
            Failure::IkInfeasible => "ik_infeasible",
            Failure::SimFault => "sim_fault",
        }
    }

    /// Numeric code (index in [`Failure::ALL`]).
    pub fn code(self) -> u8 {
        Failure::ALL.iter().position(|f| *f == self).unwrap_or(0) as u8
    }
}

/// The reward of one step, term by term (already weighted) and in total.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct RewardTerms {
    /// w_d r_d.
    pub distance: f64,
    /// w_t r_t.
    pub time: f64,
    /// w_c r_c.
    pub collision: f64,
    /// Success reward r_s.
    pub success: f64,
    /// w_q r_s r_q.
    pub quality: f64,
    /// Their sum.
    pub total: f64,
}

impl RewardTerms {
    /// Adds `other`'s terms to these (the rewards of several physics-level steps that one
    /// agent step ran).
    pub fn accumulate(&mut self, other: &RewardTerms) {
        self.distance += other.distance;
        self.time += other.time;
        self.collision += other.collision;
        self.success += other.success;
        self.quality += other.quality;
        self.total += other.total;
    }
}

/// The factors domain randomisation drew for an episode (`TaskConfig::randomization`); all 1
/// when it is off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DrawnWorld {
    /// Factor on the object's mass (and density).
    pub object_mass_scale: f64,
    /// Factor on the object's friction coefficient.
    pub object_friction_scale: f64,
    /// Factor on the pads' friction coefficient.
    pub pad_friction_scale: f64,
}

impl Default for DrawnWorld {
    fn default() -> Self {
        DrawnWorld {
            object_mass_scale: 1.0,
            object_friction_scale: 1.0,
            pad_friction_scale: 1.0,
        }
    }
}

/// What one step reports besides the observation.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct StepInfo {
    /// The grasp succeeded (by the configured criterion).
    pub success: bool,
    /// A grasp was attempted in this step.
    pub grasp_attempted: bool,
    /// Algorithm 6 score of the grasp (0 without a grasp).
    pub quality: f64,
    /// Ferrari-Canny epsilon (L1) of the grasp (0 without a grasp or without force closure).
    pub epsilon: f64,
    /// Phalanges touching the object after the close.
    pub contacts: u32,
    /// Why the episode ended without success.
    pub failure: Failure,
    /// Index of the object in the task's object list.
    pub object: u32,
    /// Seed of the episode ([`GraspEnv::start_episode`](super::GraspEnv::start_episode) replays it).
    pub episode_seed: u64,
    /// The action's target was refused (out of reach or outside the joint limits); the arm
    /// held its pose.
    pub ik_refused: bool,
    /// Rise of the object's centre of mass at the end of the grasp routine, m: after the
    /// hold, or when a failed lift ended the routine early (the hand clear above the object).
    pub lifted: f64,
    /// Simulated time of the episode so far, s.
    pub sim_time: f64,
    /// Agent steps of the episode so far.
    pub steps: u32,
    /// Physics steps this step ran.
    pub physics_steps: u64,
    /// The reward by term.
    pub reward: RewardTerms,
    /// The physics fault that truncated the episode, if any.
    pub fault: Option<String>,
    /// Perception status of the observation: `ok`, `ground_truth`, or why the last frame
    /// could not be trusted (`nothing_in_view`, `cut_by_border`, `touching_gripper_shadow`,
    /// `multiple_objects`, `objects_touching`; the last clean estimate is then kept).
    pub perception: &'static str,
    /// The episode's domain-randomisation draws.
    pub drawn: DrawnWorld,
}

/// Result of one step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepOutcome {
    /// Total reward.
    pub reward: f64,
    /// The episode ended (success, collision, grasp attempted, fault).
    pub terminated: bool,
    /// The step limit was reached.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

impl StepOutcome {
    /// An outcome with the reward still to be scored.
    pub(super) fn new(info: StepInfo, terminated: bool) -> Self {
        StepOutcome {
            reward: 0.0,
            terminated,
            truncated: false,
            info,
        }
    }

    /// The outcome of a step the physics faulted in: the episode is truncated, unscored.
    pub(super) fn faulted(fault: &SimError) -> Self {
        StepOutcome {
            reward: 0.0,
            terminated: false,
            truncated: true,
            info: StepInfo {
                failure: Failure::SimFault,
                fault: Some(fault.to_string()),
                ..StepInfo::default()
            },
        }
    }

    /// Whether the episode ended with this step.
    pub(super) fn ended(&self) -> bool {
        self.terminated || self.truncated
    }
}
