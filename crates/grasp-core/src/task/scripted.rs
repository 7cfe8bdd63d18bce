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
}

impl Default for ScriptedPlanner {
    fn default() -> Self {
        ScriptedPlanner {
            position_tolerance: 0.005,
            yaw_tolerance_deg: 3.0,
            align_yaw: true,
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
    /// The action for observation `obs` under `config`, in the agent's action space: under
    /// residual actions (`action.residual_scale` above 0) the planner's own residual, zeros
    /// (the environment adds the planner's action itself); otherwise
    /// [`ScriptedPlanner::absolute_action`].
    pub fn act(&self, config: &TaskConfig, obs: &[f32]) -> Vec<f32> {
        if config.action.residual_scale > 0.0 {
            return vec![0.0; config.action_dim()];
        }
        self.absolute_action(config, obs)
    }

    /// The planner's action itself for observation `obs` under `config` (translational
    /// actions; for positional ones the target itself), whatever the residual setting.
    pub fn absolute_action(&self, config: &TaskConfig, obs: &[f32]) -> Vec<f32> {
        let o = |i: usize| f64::from(obs.get(i).copied().unwrap_or(0.0));
        let (tx, ty, tz, yaw) = (o(0), o(1), o(2), o(3));
        let (dx, dy) = (o(7), o(8));
        let object_height = o(13);
        let points: Vec<[f64; 2]> = obs
            .get(PRIMARY_LEN..)
            .unwrap_or(&[])
            .chunks_exact(2)
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        // The hand closes across its x axis: put that on the outline's minor axis.
        let yaw_goal = match (self.align_yaw, major_axis(&points)) {
            (true, Some(major)) => wrap_half_turn(major + std::f64::consts::FRAC_PI_2),
            _ => 0.0,
        };
        let yaw_err = wrap_half_turn(yaw_goal - yaw);
        let aligned = dx.hypot(dy) < self.position_tolerance
            && yaw_err.abs() < self.yaw_tolerance_deg.to_radians();
        let act = &config.action;
        // The tool height at which the palm sensor fires over the object's observed top.
        let trigger_z = object_height + config.grasp.trigger_distance - PALM_FACE_ABOVE_TOOL;
        let mut trigger = false;
        let mut a = match act.kind {
            ActionKind::Translational => {
                let step = act.translation_step.max(1e-9);
                let rot = act.rotation_step_deg.to_radians().max(1e-9);
                let down = if !aligned {
                    0.0
                } else if act.grasp_now {
                    // The last step down ends at the trigger height, and the grasp follows.
                    let above = (tz - trigger_z).max(0.0);
                    trigger = above <= step;
                    -(above / step).min(1.0)
                } else {
                    -1.0
                };
                vec![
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
                } else if act.grasp_now {
                    trigger = tz - 0.05 <= trigger_z;
                    (tz - 0.05).max(trigger_z)
                } else {
                    tz - 0.05
                };
                vec![
                    to_unit(s.workspace_x, tx + dx),
                    to_unit(s.workspace_y, ty + dy),
                    to_unit(s.workspace_z, z),
                    to_unit(s.yaw_range_deg, yaw_goal.to_degrees()),
                ]
            }
        };
        if act.grasp_now {
            a.push(if trigger { 1.0 } else { -1.0 });
        }
        if act.grip_mode_choice {
            a.push(-1.0);
        }
        a.into_iter().map(|v| v as f32).collect()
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
