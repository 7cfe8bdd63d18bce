//! A scripted top-down grasp planner that acts on the observation alone (the same vector
//! an agent sees): centre the tool point over the object, turn the hand so that it closes
//! across the outline's narrow axis, then go down until the palm sensor starts the grasp.
//! With a grasp trigger of its own (`action.grasp_now`) it also grasps where the sensor would
//! fire over the object's top by the observed height: the sensor's ray through a gap or an
//! opening (a horseshoe's, a mug's) sees the table or nothing, and the hand would go on down
//! onto the object. It is the baseline beside trained agents and a source of demonstrations.

use serde::{Deserialize, Serialize};

use super::config::{ActionKind, TaskConfig};
use super::observation::PRIMARY_LEN;
use crate::sim::grasp::PALM_FACE_Y;
use crate::sim::gripper_body::TOOL_POINT_IN_PALM;

/// Height of the palm face above the tool point of a top-down hand, m.
const PALM_FACE_ABOVE_TOOL: f64 = TOOL_POINT_IN_PALM[1] - PALM_FACE_Y;

/// Tolerances of the planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScriptedPlanner {
    /// Horizontal error under which the hand goes down, m.
    pub position_tolerance: f64,
    /// Yaw error under which the hand goes down, degrees.
    pub yaw_tolerance_deg: f64,
    /// Turn the hand to the outline's narrow axis (false: keep yaw 0).
    pub align_yaw: bool,
    /// Offset of the grasp point along the hand's closing axis (across the outline's narrow
    /// axis), m; 0: the outline's centroid.
    pub offset_across: f64,
    /// Offset of the grasp point along the outline's long axis, m.
    pub offset_along: f64,
    /// Turn of the hand from the outline's narrow axis, degrees.
    pub yaw_offset_deg: f64,
    /// Height of the grasp trigger above the one where the palm sensor would fire over the
    /// object's observed top (with `action.grasp_now`), m; below 0 the hand goes lower.
    pub height_offset: f64,
}

impl Default for ScriptedPlanner {
    fn default() -> Self {
        ScriptedPlanner {
            position_tolerance: 0.005,
            yaw_tolerance_deg: 3.0,
            align_yaw: true,
            offset_across: 0.0,
            offset_along: 0.0,
            yaw_offset_deg: 0.0,
            height_offset: 0.0,
        }
    }
}

/// Angle of the major axis of 2-D points (second moments), radians in (-pi/2, pi/2]; `None`
/// for fewer than three points or a round outline.
pub fn major_axis(points: &[[f64; 2]]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // Nearly isotropic: no preferred axis.
    let spread = sxx + syy;
    let anisotropy = ((sxx - syy).powi(2) + 4.0 * sxy * sxy).sqrt();
    if spread.is_nan() || spread <= 0.0 || anisotropy < 0.05 * spread {
        return None;
    }
    Some(0.5 * (2.0 * sxy).atan2(sxx - syy))
}

/// `a` wrapped into (-pi/2, pi/2] (a grasp axis has no direction).
fn wrap_half_turn(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut x = a % pi;
    if x <= -pi / 2.0 {
        x += pi;
    } else if x > pi / 2.0 {
        x -= pi;
    }
    x
}

impl ScriptedPlanner {
    /// The action for observation `obs` under `config`, in the agent's action space: where
    /// zeros are the planner ([`TaskConfig::zero_action_is_planner`]: residual actions, the
    /// grasp choice) zeros; otherwise [`ScriptedPlanner::absolute_action`].
    pub fn act(&self, config: &TaskConfig, obs: &[f32]) -> Vec<f32> {
        if config.zero_action_is_planner() {
            return vec![0.0; config.action_dim()];
        }
        self.absolute_action(config, obs)
    }

    /// The planner's action itself for observation `obs` under `config` (translational
    /// actions; for positional ones the target itself), whatever the residual setting. Under
    /// the grasp choice (`action.kind = "grasp"`), the step it executes: see
    /// [`ScriptedPlanner::grasp_step`].
    pub fn absolute_action(&self, config: &TaskConfig, obs: &[f32]) -> Vec<f32> {
        let act = &config.action;
        let (motion, trigger) = self.plan(config, obs, act.kind, act.grasp_now);
        let mut a = motion.to_vec();
        if act.grasp_now {
            a.push(if trigger { 1.0 } else { -1.0 });
        }
        if act.grip_mode_choice {
            a.push(-1.0);
        }
        a.into_iter().map(|v| v as f32).collect()
    }

    /// The translational motion (four values in [-1, 1]) and whether to trigger the grasp
    /// now, for observation `obs` under `config`, with the planner's own trigger: one step
    /// of a grasp choice (`action.kind = "grasp"`).
    pub fn grasp_step(&self, config: &TaskConfig, obs: &[f32]) -> ([f64; 4], bool) {
        self.plan(config, obs, ActionKind::Translational, true)
    }

    /// The planner for the grasp choice `choice` (the agent's four values: across, along,
    /// yaw, height, each clipped to [-1, 1]) scaled by `config.action`'s ranges.
    pub fn with_choice(&self, config: &TaskConfig, choice: [f64; 4]) -> ScriptedPlanner {
        let a = &config.action;
        let c = choice.map(|v| {
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        });
        ScriptedPlanner {
            offset_across: self.offset_across + c[0] * a.choice_offset,
            offset_along: self.offset_along + c[1] * a.choice_offset,
            yaw_offset_deg: self.yaw_offset_deg + c[2] * a.choice_yaw_deg,
            height_offset: self.height_offset + c[3] * a.choice_height,
            ..*self
        }
    }

    /// The motion values of `kind` and the trigger (when `own_trigger`) for `obs`.
    fn plan(
        &self,
        config: &TaskConfig,
        obs: &[f32],
        kind: ActionKind,
        own_trigger: bool,
    ) -> ([f64; 4], bool) {
        let o = |i: usize| f64::from(obs.get(i).copied().unwrap_or(0.0));
        let (tx, ty, tz, yaw) = (o(0), o(1), o(2), o(3));
        let (centre_dx, centre_dy) = (o(7), o(8));
        let object_height = o(13);
        // The outline in table coordinates (shape features, if any, follow it).
        let outline_end = config.table_frame_dim().min(obs.len());
        let points: Vec<[f64; 2]> = obs
            .get(PRIMARY_LEN..outline_end)
            .unwrap_or(&[])
            .chunks_exact(2)
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        // The hand closes across its x axis: put that on the outline's minor axis.
        let axis_yaw = match (self.align_yaw, major_axis(&points)) {
            (true, Some(major)) => wrap_half_turn(major + std::f64::consts::FRAC_PI_2),
            _ => 0.0,
        };
        // The grasp point, offset in the frame of the outline's axes: across is the closing
        // axis of the hand turned onto the narrow axis.
        let (sin_a, cos_a) = axis_yaw.sin_cos();
        let dx = centre_dx + self.offset_across * cos_a - self.offset_along * sin_a;
        let dy = centre_dy + self.offset_across * sin_a + self.offset_along * cos_a;
        let yaw_goal = wrap_half_turn(axis_yaw + self.yaw_offset_deg.to_radians());
        let yaw_err = wrap_half_turn(yaw_goal - yaw);
        let aligned = dx.hypot(dy) < self.position_tolerance
            && yaw_err.abs() < self.yaw_tolerance_deg.to_radians();
        let act = &config.action;
        // The tool height at which the palm sensor fires over the object's observed top.
        let trigger_z = object_height + config.grasp.trigger_distance - PALM_FACE_ABOVE_TOOL
            + self.height_offset;
        let mut trigger = false;
        let motion = match kind {
            ActionKind::Translational | ActionKind::Grasp => {
                let step = act.translation_step.max(1e-9);
                let rot = act.rotation_step_deg.to_radians().max(1e-9);
                let down = if !aligned {
                    0.0
                } else if own_trigger {
                    // The last step down ends at the trigger height, and the grasp follows.
                    let above = (tz - trigger_z).max(0.0);
                    trigger = above <= step;
                    -(above / step).min(1.0)
                } else {
                    -1.0
                };
                [
                    (dx / step).clamp(-1.0, 1.0),
                    (dy / step).clamp(-1.0, 1.0),
                    down,
                    (yaw_err / rot).clamp(-1.0, 1.0),
                ]
            }
            ActionKind::Positional => {
                let s = &config.scene;
                let to_unit = |r: [f64; 2], v: f64| {
                    if r[1] > r[0] {
                        (2.0 * (v - r[0]) / (r[1] - r[0]) - 1.0).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    }
                };
                let z = if !aligned {
                    tz
                } else if own_trigger {
                    trigger = tz - 0.05 <= trigger_z;
                    (tz - 0.05).max(trigger_z)
                } else {
                    tz - 0.05
                };
                [
                    to_unit(s.workspace_x, tx + dx),
                    to_unit(s.workspace_y, ty + dy),
                    to_unit(s.workspace_z, z),
                    to_unit(s.yaw_range_deg, yaw_goal.to_degrees()),
                ]
            }
        };
        (motion, trigger)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn major_axis_of_a_tilted_rectangle() {
        let angle: f64 = 0.4;
        let (c, s) = (angle.cos(), angle.sin());
        let pts: Vec<[f64; 2]> = [(-0.1, -0.02), (0.1, -0.02), (0.1, 0.02), (-0.1, 0.02)]
            .iter()
            .map(|&(x, y)| [c * x - s * y, s * x + c * y])
            .collect();
        assert!((major_axis(&pts).unwrap() - angle).abs() < 1e-9);
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(major_axis(&square), None);
        assert!((wrap_half_turn(3.0) - (3.0 - std::f64::consts::PI)).abs() < 1e-12);
    }
}
