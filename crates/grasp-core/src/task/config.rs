//! Every setting of the grasping task in one serialisable, validated structure.
//!
//! [`TaskConfig`] is what a training configuration's `[env]` table deserialises into. Unknown
//! keys are refused (`deny_unknown_fields`), and [`TaskConfig::validate`] names the field, the
//! value and the allowed range of the first bad value.

use serde::{Deserialize, Serialize};

use super::error::TaskError;
use crate::config_json;
use crate::gripper::GripMode;
use crate::objects::source::ObjectEntry;
use crate::sim::grasp::QuasiStatic;
use crate::sim::{GripperBodyConfig, PhysicsConfig};

/// A closed interval of a coordinate, m.
pub type Range = [f64; 2];

/// How actions move the gripper (SPEC section 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Type 1: dx, dy, dz, d_yaw in [-1, 1], scaled by the translation and rotation steps.
    #[default]
    Translational,
    /// Type 2: px, py, pz, yaw in [-1, 1], mapped onto the workspace box and the yaw range.
    Positional,
    /// One action per episode, the grasp: offsets of the scripted planner's grasp across and
    /// along the object's outline, a turn of the hand and a trigger height, each in [-1, 1]
    /// and scaled by `action.choice_offset`, `choice_yaw_deg` and `choice_height`. The
    /// planner then moves there and grasps with its own trigger, all in that one agent step;
    /// zeros are the planner's own grasp. What an agent learns here is which grasp to take.
    Grasp,
}

/// Action settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActionConfig {
    /// Translational or positional.
    pub kind: ActionKind,
    /// Largest translation of one step (the thesis's Delta_translation), m.
    pub translation_step: f64,
    /// Largest yaw change of one step (Delta_rotation), degrees.
    pub rotation_step_deg: f64,
    /// Adds a fifth action: values above 0 close the gripper now (the agent decides when to
    /// grasp instead of the palm proximity sensor).
    pub grasp_now: bool,
    /// Adds a last action choosing the grip mode: [-1, 1] split into basic, pinch, wide,
    /// scissor.
    pub grip_mode_choice: bool,
    /// Residual actions on top of the scripted planner (0: off, the agent's action is the
    /// action). Above 0, each step executes the planner's action for the current observation
    /// plus the agent's: `residual_scale` times the agent's motion values, and twice its
    /// decision values (`grasp_now`, `grip_mode_choice`, whose planner value is -1: no trigger,
    /// basic mode), so that the agent's full range spans each decision. Clipped to [-1, 1]. An
    /// agent that outputs zeros is the planner; what it learns is what it does better.
    pub residual_scale: f64,
    /// Under `kind = "grasp"`: the largest offset of the grasp point across and along the
    /// outline's axes, m.
    pub choice_offset: f64,
    /// Under `kind = "grasp"`: the largest turn of the hand from the outline's narrow axis,
    /// degrees.
    pub choice_yaw_deg: f64,
    /// Under `kind = "grasp"`: the largest change of the trigger height, up or down, m.
    pub choice_height: f64,
}

impl Default for ActionConfig {
    fn default() -> Self {
        ActionConfig {
            kind: ActionKind::Translational,
            translation_step: 0.05,
            rotation_step_deg: 15.0,
            grasp_now: false,
            grip_mode_choice: false,
            residual_scale: 0.0,
            choice_offset: 0.02,
            choice_yaw_deg: 90.0,
            choice_height: 0.03,
        }
    }
}

/// Where the object part of the observation comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObjectSource {
    /// The top-down depth camera and perception (height, outline, centroid) - what a real
    /// robot has.
    #[default]
    Perception,
    /// The simulator's object pose and geometry (the thesis's choice, its own criticism).
    GroundTruth,
}

/// When the camera takes a new picture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VisionRefresh {
    /// One picture at the reset, with the arm parked out of the camera's view (the thesis).
    #[default]
    PerEpisode,
    /// A new picture after every step, the arm and hand in view (real-time vision); when
    /// they hide the object, the last clean estimate is kept and `info.perception` says so.
    PerStep,
}

/// Observation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Where the object's position, height and outline come from.
    pub object_source: ObjectSource,
    /// Number of outline points appended to the primary vector (0: primary vector only).
    pub perimeter_points: usize,
    /// When perception refreshes.
    pub refresh: VisionRefresh,
    /// Seed of Kinect-like depth noise (Gaussian, missing pixels, quantisation); `None`: an
    /// ideal sensor. Each environment's noise stream is this seed plus its reset seed.
    pub camera_noise_seed: Option<u64>,
    /// Appends the outline again, centred on its centroid and turned into its principal axes
    /// (2 values per outline point): the object's shape without its pose.
    pub shape_features: bool,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        ObservationConfig {
            object_source: ObjectSource::Perception,
            perimeter_points: 32,
            refresh: VisionRefresh::PerEpisode,
            camera_noise_seed: None,
            shape_features: false,
        }
    }
}

/// The distance kernel of the reaching reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DistanceKernel {
    /// r_d = 1 - tanh(K d) (eq. 4.7.1).
    #[default]
    Tanh,
    /// r_d = 1 - 1 / (1 + exp(-K d)) (eq. 4.7.2).
    Sigmoid,
}

/// Which grasp quality measure multiplies the success reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QualityMeasure {
    /// The thesis's Algorithm 6 (contact centroid against the centre of mass).
    #[default]
    CentroidScore,
    /// The Ferrari-Canny epsilon (L1), scaled by `RewardConfig::epsilon_scale` and capped at 1.
    Epsilon,
}

/// Reward terms and weights (eq. 4.7.5); the defaults are the thesis's best, eq. 5.3.1:
/// `R = 7.5 (1 - tanh(2 d)) + 0.5 r_t + r_c + r_s + r_s r_q`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// w_d.
    pub distance_weight: f64,
    /// K, 1/m.
    pub distance_gain: f64,
    /// tanh or sigmoid.
    pub distance_kernel: DistanceKernel,
    /// w_t (r_t is -1 per step beyond `time_limit_steps`).
    pub time_weight: f64,
    /// T_max, in agent steps.
    pub time_limit_steps: u32,
    /// w_c (r_c is -1 on a collision).
    pub collision_weight: f64,
    /// Reward on a successful grasp (r_s weight).
    pub success_reward: f64,
    /// Weight of the quality term r_s r_q.
    pub quality_weight: f64,
    /// Which quality measure is r_q.
    pub quality: QualityMeasure,
    /// Epsilon that maps to r_q = 1 when `quality` is `epsilon`.
    pub epsilon_scale: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            distance_weight: 7.5,
            distance_gain: 2.0,
            distance_kernel: DistanceKernel::Tanh,
            time_weight: 0.5,
            time_limit_steps: 25,
            collision_weight: 1.0,
            success_reward: 1.0,
            quality_weight: 1.0,
            quality: QualityMeasure::CentroidScore,
            epsilon_scale: 0.1,
        }
    }
}

/// What counts as a successful grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SuccessCriterion {
    /// The object is lifted at least `GraspConfig::success_height` and stays in the hand for
    /// `GraspConfig::hold_time`.
    #[default]
    Lift,
    /// The thesis's criterion: at least 3 phalanx contacts after closing (no lift).
    Contacts,
}

/// The grasp routine run when the trigger fires: close, squeeze, lift, hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraspConfig {
    /// Grip mode when the agent does not choose one.
    pub mode: GripMode,
    /// Force byte of the close (128: half force).
    pub force: u8,
    /// Speed byte of the close.
    pub speed: u8,
    /// Palm proximity sensor range along the approach axis: the grasp starts when the sensor
    /// (a ray from the palm centre) sees the object this near the palm face, m. 0.17: the open
    /// fingertips hang 152 mm below the palm face, so they are then about 18 mm above the
    /// object's top; the grasp routine takes the hand down from there as the fingers close.
    pub trigger_distance: f64,
    /// Longest close before the grasp is given up, s.
    pub close_timeout: f64,
    /// Time the closed hand squeezes before the lift, s.
    pub squeeze_time: f64,
    /// Lift travel of the tool point, m.
    pub lift_travel: f64,
    /// Lift speed, m/s.
    pub lift_speed: f64,
    /// Hold time after the lift, s.
    pub hold_time: f64,
    /// Least rise of the object's centre of mass for a lift success, m.
    pub success_height: f64,
    /// Success criterion.
    pub success: SuccessCriterion,
    /// When the hold ends before `hold_time` because the object is at rest in the hand (the
    /// verdict it gives is the full hold's: `tests/rust/task.rs`); `{"enabled": false}` runs
    /// every hold step.
    pub quasi_static: QuasiStatic,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            mode: GripMode::Basic,
            force: 128,
            speed: 255,
            trigger_distance: 0.17,
            close_timeout: 3.0,
            squeeze_time: 0.2,
            lift_travel: 0.15,
            lift_speed: 0.2,
            hold_time: 2.0,
            success_height: 0.10,
            success: SuccessCriterion::Lift,
            quasi_static: QuasiStatic::default(),
        }
    }
}

/// The scene: where the gripper may go and where objects appear.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Tool-point workspace, x (base frame), m; targets are clamped into it.
    pub workspace_x: Range,
    /// Tool-point workspace, y, m.
    pub workspace_y: Range,
    /// Tool-point workspace, z (height above the table top), m.
    pub workspace_z: Range,
    /// Range of the tool yaw, degrees.
    pub yaw_range_deg: Range,
    /// Object placement, x of the object frame, m.
    pub object_x: Range,
    /// Object placement, y, m.
    pub object_y: Range,
    /// Random object yaw range, degrees.
    pub object_yaw_deg: Range,
    /// Height of the table top in the base frame, m.
    pub table_top_z: f64,
    /// Home tool point (x, y, height above the table), m; yaw 0.
    pub home: [f64; 3],
    /// Random offset added to the home x and y at reset, +- m.
    pub home_jitter: f64,
    /// The object counts as struck when it moves this far before the grasp, m.
    pub displacement_limit: f64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            workspace_x: [0.40, 0.80],
            workspace_y: [-0.25, 0.25],
            workspace_z: [0.0, 0.45],
            yaw_range_deg: [-90.0, 90.0],
            object_x: [0.50, 0.70],
            object_y: [-0.15, 0.15],
            object_yaw_deg: [-180.0, 180.0],
            table_top_z: 0.0,
            home: [0.60, 0.0, 0.35],
            home_jitter: 0.05,
            displacement_limit: 0.02,
        }
    }
}

/// Domain randomisation: what changes from episode to episode beyond the object and its
/// pose, for training policies that hold up when the world is not the model (all off by
/// default, so evaluation sees the nominal world unless asked). Each episode draws its
/// values from its own stream, keyed by the episode seed apart from the scene's draws:
/// turning randomisation on changes nothing else in an episode, and an episode is the same
/// on every run (snapshots, replays).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizationConfig {
    /// Range of the factor on the object's mass (and inertia), drawn per episode.
    pub object_mass_scale: Range,
    /// Range of the factor on the object's friction coefficient.
    pub object_friction_scale: Range,
    /// Range of the factor on the finger pads' friction coefficient.
    pub pad_friction_scale: Range,
    /// Standard deviation of the error with which each move reaches its tool target, per
    /// horizontal axis and in height, m (actuation noise: the arm goes a little elsewhere
    /// than asked, as a real controller's tracking and calibration do).
    pub move_error_m: f64,
    /// Standard deviation of the error of each move's yaw, deg.
    pub move_error_yaw_deg: f64,
    /// Probability that a picture is lost (a dropped frame, a reflective or dark object):
    /// the observation keeps the last estimate, or at the episode's start has none, as for
    /// a degenerate scene; `info.perception` reads `dropout`. Perception observations only.
    pub perception_dropout: f64,
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        RandomizationConfig {
            object_mass_scale: [1.0, 1.0],
            object_friction_scale: [1.0, 1.0],
            pad_friction_scale: [1.0, 1.0],
            move_error_m: 0.0,
            move_error_yaw_deg: 0.0,
            perception_dropout: 0.0,
        }
    }
}

impl RandomizationConfig {
    /// Whether anything is randomised.
    pub fn is_active(&self) -> bool {
        *self != Self::default()
    }

    /// Checks every field; the error names it (under `randomization.`), its value and the
    /// allowed range.
    pub fn validate(&self) -> Result<(), TaskError> {
        range_in(
            "randomization.object_mass_scale",
            self.object_mass_scale,
            0.1,
            10.0,
        )?;
        range_in(
            "randomization.object_friction_scale",
            self.object_friction_scale,
            0.1,
            5.0,
        )?;
        range_in(
            "randomization.pad_friction_scale",
            self.pad_friction_scale,
            0.1,
            5.0,
        )?;
        in_range("randomization.move_error_m", self.move_error_m, 0.0, 0.02)?;
        in_range(
            "randomization.move_error_yaw_deg",
            self.move_error_yaw_deg,
            0.0,
            10.0,
        )?;
        in_range(
            "randomization.perception_dropout",
            self.perception_dropout,
            0.0,
            0.9,
        )
    }
}

/// The whole task configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// The objects to draw from, in order (object indices in infos refer to it): names of
    /// built-ins, held-out meshes (`mesh_vase`, ...), `"procedural"` (training) or
    /// `"procedural_heldout"` (evaluation) for a fresh random object of that family each
    /// episode, `"irregular"` (training), `"irregular_validation"` (choosing checkpoints) or
    /// `"irregular_heldout"` (evaluation) for every member of that collection of generated
    /// meshes (or one member, `"irregular_07"`;
    /// [`crate::objects::irregular`]), and tables of files (`{"mesh": PATH}`, `{"dir": PATH, "fit_extent": 0.08}`,
    /// `{"urdf": PATH}`; [`crate::objects::source`]). Empty: all 24 built-ins.
    pub objects: Vec<ObjectEntry>,
    /// Episode length limit in agent steps (truncation).
    pub max_steps: u32,
    /// Shortest duration of one agent step's motion, s (the control period; a longer move
    /// takes as long as the joint speed limits need).
    pub control_period: f64,
    /// Fraction of the iiwa's joint speed limits used by the motions, (0, 1].
    pub speed_scale: f64,
    /// Scene and workspace.
    pub scene: SceneConfig,
    /// Actions.
    pub action: ActionConfig,
    /// Observations.
    pub observation: ObservationConfig,
    /// Reward.
    pub reward: RewardConfig,
    /// The grasp routine and the success criterion.
    pub grasp: GraspConfig,
    /// Physics parameters.
    pub physics: PhysicsConfig,
    /// Domain randomisation (off by default).
    pub randomization: RandomizationConfig,
    /// Gripper physics parameters.
    pub gripper: GripperBodyConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            objects: Vec::new(),
            max_steps: 50,
            control_period: 0.1,
            speed_scale: 0.5,
            scene: SceneConfig::default(),
            action: ActionConfig::default(),
            observation: ObservationConfig::default(),
            reward: RewardConfig::default(),
            grasp: GraspConfig::default(),
            physics: PhysicsConfig::default(),
            gripper: GripperBodyConfig::default(),
            randomization: RandomizationConfig::default(),
        }
    }
}

/// The names an `objects` entry may give: the built-ins, the held-out meshes and the two
/// random families.
pub fn known_object_names() -> Vec<String> {
    let mut known: Vec<String> = crate::objects::builtin_objects()
        .into_iter()
        .map(|s| s.name)
        .collect();
    known.extend(
        crate::objects::heldout::heldout_mesh_names()
            .into_iter()
            .map(String::from),
    );
    known.push(crate::objects::procedural::PROCEDURAL_NAME.into());
    known.push(crate::objects::heldout::PROCEDURAL_HELDOUT_NAME.into());
    known.extend(crate::objects::irregular::known_names());
    known
}

/// The known names as an error message lists them: every name, except that each collection
/// of generated objects shows its first and last member.
fn known_names_listed() -> String {
    use crate::objects::irregular::{member, Collection};
    let mut listed: Vec<String> = known_object_names()
        .into_iter()
        .filter(|n| member(n).is_none())
        .collect();
    for c in Collection::ALL {
        listed.push(format!(
            "{}..{}",
            c.member_name(0),
            c.member_name(c.len() - 1)
        ));
    }
    listed.join(", ")
}

fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), TaskError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(TaskError::invalid(field, value, format!("[{lo}, {hi}]")))
    }
}

fn range_in(field: &str, r: Range, lo: f64, hi: f64) -> Result<(), TaskError> {
    in_range(&format!("{field}[0]"), r[0], lo, hi)?;
    in_range(&format!("{field}[1]"), r[1], lo, hi)?;
    if r[0] > r[1] {
        return Err(TaskError::invalid(
            field,
            format!("[{}, {}]", r[0], r[1]),
            "lower <= upper",
        ));
    }
    Ok(())
}

impl TaskConfig {
    /// Parses JSON (unknown keys refused) and validates. A value that does not parse is
    /// named by its key path, as [`validate`](Self::validate) names one out of range.
    pub fn from_json(text: &str) -> Result<Self, TaskError> {
        let config: TaskConfig = config_json::parse(text)
            .map_err(|e| TaskError::invalid(e.field_or("configuration"), e.value, e.allowed))?;
        config.validate()?;
        Ok(config)
    }

    /// Number of action values.
    pub fn action_dim(&self) -> usize {
        4 + usize::from(self.action.grasp_now) + usize::from(self.action.grip_mode_choice)
    }

    /// Whether a policy that outputs zeros is the scripted planner (residual actions, or the
    /// grasp choice).
    pub fn zero_action_is_planner(&self) -> bool {
        self.action.residual_scale > 0.0 || self.action.kind == ActionKind::Grasp
    }

    /// Number of observation values: the 14 of the primary vector, then 2 per outline point
    /// (twice that with `observation.shape_features`).
    pub fn observation_dim(&self) -> usize {
        let o = &self.observation;
        self.table_frame_dim() + 2 * o.perimeter_points * usize::from(o.shape_features)
    }

    /// Number of observation values up to the end of the table-frame outline (where shape
    /// features, if any, begin): the 14 of the primary vector and 2 per outline point.
    pub fn table_frame_dim(&self) -> usize {
        super::observation::PRIMARY_LEN + 2 * self.observation.perimeter_points
    }

    /// Checks every field; the error names the field, the value and the allowed range.
    pub fn validate(&self) -> Result<(), TaskError> {
        self.physics.validate()?;
        self.gripper.validate()?;
        self.randomization.validate()?;
        if !(1..=100_000).contains(&self.max_steps) {
            return Err(TaskError::invalid(
                "max_steps",
                self.max_steps,
                "[1, 100000]",
            ));
        }
        in_range("control_period", self.control_period, 0.01, 10.0)?;
        in_range("speed_scale", self.speed_scale, 0.01, 1.0)?;
        let s = &self.scene;
        range_in("scene.workspace_x", s.workspace_x, -1.2, 1.2)?;
        range_in("scene.workspace_y", s.workspace_y, -1.2, 1.2)?;
        range_in("scene.workspace_z", s.workspace_z, -0.2, 1.2)?;
        range_in("scene.yaw_range_deg", s.yaw_range_deg, -180.0, 180.0)?;
        range_in("scene.object_x", s.object_x, -1.2, 1.2)?;
        range_in("scene.object_y", s.object_y, -1.2, 1.2)?;
        range_in("scene.object_yaw_deg", s.object_yaw_deg, -360.0, 360.0)?;
        in_range("scene.table_top_z", s.table_top_z, -1.0, 1.0)?;
        in_range(
            "scene.home[0]",
            s.home[0],
            s.workspace_x[0],
            s.workspace_x[1],
        )?;
        in_range(
            "scene.home[1]",
            s.home[1],
            s.workspace_y[0],
            s.workspace_y[1],
        )?;
        in_range(
            "scene.home[2]",
            s.home[2],
            s.workspace_z[0],
            s.workspace_z[1],
        )?;
        in_range("scene.home_jitter", s.home_jitter, 0.0, 0.2)?;
        in_range("scene.displacement_limit", s.displacement_limit, 0.0, 1.0)?;
        let a = &self.action;
        in_range("action.translation_step", a.translation_step, 0.0, 0.5)?;
        in_range("action.rotation_step_deg", a.rotation_step_deg, 0.0, 180.0)?;
        in_range("action.residual_scale", a.residual_scale, 0.0, 2.0)?;
        in_range("action.choice_offset", a.choice_offset, 0.0, 0.1)?;
        in_range("action.choice_yaw_deg", a.choice_yaw_deg, 0.0, 90.0)?;
        in_range("action.choice_height", a.choice_height, 0.0, 0.1)?;
        if a.kind == ActionKind::Grasp {
            // The planner executes the chosen grasp with its own trigger.
            if a.grasp_now {
                return Err(TaskError::invalid(
                    "action.grasp_now",
                    true,
                    "false under action.kind = \"grasp\" (the planner triggers the chosen grasp)",
                ));
            }
            if a.residual_scale > 0.0 {
                return Err(TaskError::invalid(
                    "action.residual_scale",
                    a.residual_scale,
                    "0 under action.kind = \"grasp\" (the action is the grasp, not a residual)",
                ));
            }
        }
        if self.observation.object_source == ObjectSource::Perception
            && !(3..=1024).contains(&self.observation.perimeter_points)
        {
            return Err(TaskError::invalid(
                "observation.perimeter_points",
                self.observation.perimeter_points,
                "[3, 1024] with object_source = \"perception\"",
            ));
        }
        if self.observation.object_source == ObjectSource::Perception {
            // Camera and perception settings are checked by building them once.
            super::env::VisionRig::new(self)?;
        }
        if self.observation.perimeter_points > 1024 {
            return Err(TaskError::invalid(
                "observation.perimeter_points",
                self.observation.perimeter_points,
                "[0, 1024]",
            ));
        }
        let r = &self.reward;
        in_range("reward.distance_weight", r.distance_weight, -1e4, 1e4)?;
        in_range("reward.distance_gain", r.distance_gain, 0.0, 1e3)?;
        in_range("reward.time_weight", r.time_weight, -1e4, 1e4)?;
        in_range("reward.collision_weight", r.collision_weight, -1e4, 1e4)?;
        in_range("reward.success_reward", r.success_reward, -1e4, 1e4)?;
        in_range("reward.quality_weight", r.quality_weight, -1e4, 1e4)?;
        in_range("reward.epsilon_scale", r.epsilon_scale, 1e-9, 1e3)?;
        let g = &self.grasp;
        in_range("grasp.trigger_distance", g.trigger_distance, 0.0, 0.3)?;
        in_range("grasp.close_timeout", g.close_timeout, 0.1, 30.0)?;
        in_range("grasp.squeeze_time", g.squeeze_time, 0.0, 10.0)?;
        in_range("grasp.lift_travel", g.lift_travel, 0.0, 0.5)?;
        in_range("grasp.lift_speed", g.lift_speed, 0.01, 2.0)?;
        in_range("grasp.hold_time", g.hold_time, 0.0, 60.0)?;
        in_range("grasp.success_height", g.success_height, 0.0, 0.5)?;
        g.quasi_static.validate("grasp.quasi_static")?;
        if g.success == SuccessCriterion::Lift && g.success_height > g.lift_travel {
            return Err(TaskError::invalid(
                "grasp.success_height",
                g.success_height,
                format!("at most grasp.lift_travel = {}", g.lift_travel),
            ));
        }
        let known = known_object_names();
        for (i, entry) in self.objects.iter().enumerate() {
            let name = match entry {
                ObjectEntry::Source(source) => {
                    source
                        .validate(&format!("objects[{i}]"))
                        .map_err(TaskError::from_source)?;
                    continue;
                }
                ObjectEntry::Name(name) => name,
            };
            if !known.contains(name) {
                let looks_like_a_path =
                    name.contains(['/', '\\']) || std::path::Path::new(name).extension().is_some();
                let hint = if looks_like_a_path {
                    " (a file or folder goes in a table: {\"mesh\": PATH}, {\"dir\": PATH} or {\"urdf\": PATH})"
                } else {
                    ""
                };
                return Err(TaskError::invalid(
                    format!("objects[{i}]"),
                    name,
                    format!(
                        "a built-in or held-out mesh object, \"procedural\" or \"procedural_heldout\", a collection of generated objects (\"irregular\", \"irregular_validation\", \"irregular_heldout\") or one of its members: {}, or a table of files{hint}",
                        known_names_listed()
                    ),
                ));
            }
            if self.objects[..i].iter().any(|e| e.name() == Some(name)) {
                return Err(TaskError::invalid(
                    format!("objects[{i}]"),
                    name,
                    "each object at most once",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let c = TaskConfig::default();
        c.validate().unwrap();
        let back = TaskConfig::from_json(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        assert_eq!(c.action_dim(), 4);
        assert_eq!(c.observation_dim(), 14 + 64);
    }

    #[test]
    fn errors_name_the_field() {
        let e = TaskConfig::from_json(r#"{"max_step": 3}"#).unwrap_err();
        assert!(e.to_string().contains("max_step"), "{e}");
        let e = TaskConfig::from_json(r#"{"reward": {"distance_gain": -1}}"#).unwrap_err();
        assert!(e.to_string().contains("reward.distance_gain"), "{e}");
        let e = TaskConfig::from_json(r#"{"objects": ["unicorn"]}"#).unwrap_err();
        assert!(e.to_string().contains("objects[0]") && e.to_string().contains("unicorn"));
        let e = TaskConfig::from_json(r#"{"physics": {"substeps": 0}}"#).unwrap_err();
        assert!(e.to_string().contains("substeps"), "{e}");
    }

    #[test]
    fn object_entries_are_names_or_tables_checked_without_touching_files() {
        let c = TaskConfig::from_json(
            r#"{"objects": ["mug", {"dir": "/nowhere/objects", "fit_extent": 0.08}]}"#,
        )
        .unwrap();
        assert_eq!(c.objects[0], "mug");
        let back = TaskConfig::from_json(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        for (text, expected) in [
            (
                r#"{"objects": [{"mesh": "a.obj", "scale": 0.001, "fit_extent": 0.1}]}"#,
                "objects[0].fit_extent = 0.1; allowed: not together with objects[0].scale",
            ),
            (
                r#"{"objects": ["mug", {"dir": "x", "fit_extnt": 0.1}]}"#,
                "objects[1].fit_extnt = 0.1; allowed: a known key: one of mesh, dir, urdf",
            ),
            (
                r#"{"objects": [{"dir": "x", "up": "x"}]}"#,
                "objects[0].up = \"x\"; allowed: one of z, y",
            ),
            (
                r#"{"objects": [{"mesh": "a.obj", "scale": "big"}]}"#,
                "objects[0].scale = \"big\"",
            ),
            (r#"{"objects": [3]}"#, "objects[0] = 3"),
            (
                r#"{"objects": ["my/mug.obj"]}"#,
                "a file or folder goes in a table",
            ),
        ] {
            let e = TaskConfig::from_json(text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
    }

    #[test]
    fn parse_errors_name_key_value_and_allowed() {
        for (text, expected) in [
            (
                r#"{"grasp": {"force": -1}}"#,
                "grasp.force = -1; allowed: an integer in 0..=255",
            ),
            (
                r#"{"grasp": {"hold_time": 0.5, "force": NaN}}"#,
                "grasp.force = NaN; allowed: a finite number",
            ),
            (
                r#"{"scene": {"home": [0.6, Infinity, 0.3]}}"#,
                "scene.home[1] = Infinity; allowed: a finite number",
            ),
            (
                r#"{"max_steps": "many"}"#,
                "max_steps = \"many\"; allowed: an integer in 0..=4294967295",
            ),
            (
                r#"{"physics": {"substeps": 2.5}}"#,
                "physics.substeps = 2.5; allowed: a non-negative integer",
            ),
            (
                r#"{"grasp": {"mode": "claw"}}"#,
                "grasp.mode = \"claw\"; allowed: one of",
            ),
            (
                r#"{"grasp": {"forse": 200}}"#,
                "grasp.forse = 200; allowed: a known key: one of mode, force, speed",
            ),
            (
                "[1, 2]",
                "configuration = [1,2]; allowed: a JSON object, got a list",
            ),
            (
                r#"{"grasp": [200]}"#,
                "grasp = [200]; allowed: a JSON object, got a list",
            ),
        ] {
            let e = TaskConfig::from_json(text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
    }
}
