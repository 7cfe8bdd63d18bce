//! Actions: the checks of one step's arguments, the decoding of an action into a motion, an
//! optional grasp trigger and grip mode, and the tool targets the motion goes to.

use nalgebra::{Isometry3, Vector3};

use super::Setup;
use crate::arm::{tool_down_pose, Joints};
use crate::gripper::GripMode;
use crate::task::config::ActionKind;
use crate::task::error::TaskError;
use crate::task::ScriptedPlanner;

/// Scale of the agent's residual on the decision values (grasp now, grip mode): their planner
/// value is -1, so twice the agent's [-1, 1] spans every decision.
const RESIDUAL_DECISION_SCALE: f64 = 2.0;

/// A decoded action.
pub(super) struct Decoded {
    /// The motion's four values (x, y, height, yaw), each in [-1, 1]; under the grasp choice
    /// (`action.kind = "grasp"`) the choice's four (across, along, yaw, height).
    pub(super) motion: [f64; 4],
    /// The agent triggers the grasp in this step.
    pub(super) grasp_now: bool,
    /// The grip mode the agent chose, if the configuration lets it.
    pub(super) mode: Option<GripMode>,
}

impl Setup {
    /// Parses and checks one action; `env` names the environment in errors.
    pub(super) fn decode_action(&self, action: &[f32], env: usize) -> Result<Decoded, TaskError> {
        let dim = self.config.action_dim();
        if action.len() != dim {
            return Err(TaskError::invalid(
                format!("env[{env}].action"),
                format!("{} values", action.len()),
                format!("exactly {dim} values"),
            ));
        }
        let mut a = [0.0f64; 6];
        for (j, v) in action.iter().enumerate() {
            let v = f64::from(*v);
            // Rounding of a policy's tanh output may overshoot by a hair: clip that only.
            if !(v.is_finite() && v.abs() <= 1.0 + 1e-4) {
                return Err(TaskError::invalid(
                    format!("env[{env}].action[{j}]"),
                    v,
                    "[-1, 1] (finite)",
                ));
            }
            a[j] = v.clamp(-1.0, 1.0);
        }
        let mut k = 4;
        let grasp_now = if self.config.action.grasp_now {
            k += 1;
            a[k - 1] > 0.0
        } else {
            false
        };
        let mode = if self.config.action.grip_mode_choice {
            let x = if self.config.action.kind == ActionKind::Grasp {
                // As a residual decision: the agent's 0 is the planner's basic mode.
                (-1.0 + RESIDUAL_DECISION_SCALE * a[k]).clamp(-1.0, 1.0)
            } else {
                a[k]
            };
            Some(if x < -0.5 {
                GripMode::Basic
            } else if x < 0.0 {
                GripMode::Pinch
            } else if x < 0.5 {
                GripMode::Wide
            } else {
                GripMode::Scissor
            })
        } else {
            None
        };
        Ok(Decoded {
            motion: [a[0], a[1], a[2], a[3]],
            grasp_now,
            mode,
        })
    }

    /// The action executed for the agent's residual `agent` (checked, of `action_dim`
    /// values) on the observation `seen`: the scripted planner's action plus the scaled
    /// residual, clipped (see [`ActionConfig::residual_scale`](crate::task::config::ActionConfig::residual_scale)).
    pub(super) fn residual_action(&self, seen: &[f32], agent: &[f32]) -> Vec<f32> {
        let base = ScriptedPlanner::default().absolute_action(&self.config, seen);
        let motion_scale = self.config.action.residual_scale;
        base.iter()
            .zip(agent)
            .enumerate()
            .map(|(j, (&b, &a))| {
                let scale = if j < 4 {
                    motion_scale
                } else {
                    RESIDUAL_DECISION_SCALE
                };
                (f64::from(b) + scale * f64::from(a)).clamp(-1.0, 1.0) as f32
            })
            .collect()
    }

    /// Refuses an observation buffer that is not exactly one observation long, before
    /// anything moves; `field` names it in the error.
    pub(super) fn check_observation_buffer(
        &self,
        obs: &[f32],
        field: impl FnOnce() -> String,
    ) -> Result<(), TaskError> {
        let dim = self.config.observation_dim();
        if obs.len() != dim {
            return Err(TaskError::invalid(
                field(),
                format!("{} values", obs.len()),
                format!("exactly observation_dim = {dim} values"),
            ));
        }
        Ok(())
    }

    /// The tool target an action moves to from `target` (x, y, height above the table, yaw),
    /// inside the workspace.
    pub(super) fn next_target(&self, target: &[f64; 4], a: &[f64; 4]) -> [f64; 4] {
        let s = &self.config.scene;
        let act = &self.config.action;
        let lerp = |r: [f64; 2], v: f64| r[0] + 0.5 * (v + 1.0) * (r[1] - r[0]);
        let t = match act.kind {
            ActionKind::Translational | ActionKind::Grasp => [
                target[0] + a[0] * act.translation_step,
                target[1] + a[1] * act.translation_step,
                target[2] + a[2] * act.translation_step,
                target[3] + a[3] * act.rotation_step_deg.to_radians(),
            ],
            ActionKind::Positional => [
                lerp(s.workspace_x, a[0]),
                lerp(s.workspace_y, a[1]),
                lerp(s.workspace_z, a[2]),
                lerp(s.yaw_range_deg, a[3]).to_radians(),
            ],
        };
        self.clamp_target(t)
    }

    /// `t` (x, y, height above the table, yaw) moved into the workspace.
    pub(super) fn clamp_target(&self, mut t: [f64; 4]) -> [f64; 4] {
        let s = &self.config.scene;
        t[0] = t[0].clamp(s.workspace_x[0], s.workspace_x[1]);
        t[1] = t[1].clamp(s.workspace_y[0], s.workspace_y[1]);
        t[2] = t[2].clamp(s.workspace_z[0], s.workspace_z[1]);
        t[3] = t[3].clamp(
            s.yaw_range_deg[0].to_radians(),
            s.yaw_range_deg[1].to_radians(),
        );
        t
    }

    /// The tool pose of a target (x, y, height above the table, yaw).
    pub(super) fn tool_pose(&self, t: &[f64; 4]) -> Isometry3<f64> {
        tool_down_pose(
            Vector3::new(t[0], t[1], t[2] + self.config.scene.table_top_z),
            t[3],
        )
    }

    /// The target (x, y, height, yaw) of the tool at joints `q`; `yaw` is the commanded yaw
    /// (the tool stays pointing down, so it is the motion's yaw up to the blend).
    pub(super) fn target_of(&self, q: &Joints, yaw: f64) -> Result<[f64; 4], TaskError> {
        let p = self.models.arm.tool_pose(q)?.translation.vector;
        // tool_down_pose(yaw) = Rz(yaw) Ry(pi): its x axis is (-cos yaw, -sin yaw, 0).
        let x_axis = self.models.arm.tool_pose(q)?.rotation * Vector3::x();
        let measured = (-x_axis.y).atan2(-x_axis.x);
        let yaw = if measured.is_finite() { measured } else { yaw };
        Ok([p.x, p.y, p.z - self.config.scene.table_top_z, yaw])
    }
}
