//! [`PhysicsConfig`]: the one place where the physics parameters of the simulation live.
//!
//! Every default below was chosen by measurement; the doc comment of each field names the test
//! or benchmark that measured it, so a change can be re-checked by running the same thing:
//!
//! - `tests/rust/sim_arm.rs` (`cargo test --release -p grasp-core --test sim_arm`): arm tracking
//!   RMSE on the thesis's validation paths in both arm modes, determinism over 10,000 steps;
//! - `benches/physics.rs` (`cargo bench -p grasp-core --bench physics`): time per step and
//!   real-time factor.
//!
//! Contact parameters (friction, restitution, softness) matter for grasping and are kept at
//! values that are safe for the arm scene; the grasp-hold report is where they get tuned.

use serde::{Deserialize, Serialize};

use super::error::SimError;
use crate::arm::JOINT_COUNT;

/// Gains and limits of the arm's joint position motors (dynamic arm mode).
///
/// Rapier solves a motor implicitly as a spring-damper towards the target position and
/// velocity, `tau = stiffness (q* - q) + damping (qd* - qd)`, clamped to `max_torque`; with the
/// force-based motor model used here the gains are in N m/rad and N m s/rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmDriveConfig {
    /// Position gain per joint, N m/rad. Stiff because the real iiwa's position controller
    /// holds its joints to about 1e-4 rad under gravity; measured by `sim_arm` (joint RMSE on
    /// both validation paths at most 0.003 rad, the thesis's sim-versus-real figure).
    pub stiffness: [f64; JOINT_COUNT],
    /// Velocity gain per joint, N m s/rad; near-critical damping of the link inertias at the
    /// stiffness above, measured by `sim_arm` (no overshoot visible in the RMSE).
    pub damping: [f64; JOINT_COUNT],
    /// Torque limit per joint, N m: the iiwa 14 maxima of SPEC section 2.
    pub max_torque: [f64; JOINT_COUNT],
    /// Whether the controller compensates the arm's own weight, as the real iiwa controller
    /// does from its link model. Implemented as gravity scale 0 on the arm links: exact
    /// compensation of the links' weight, while the gripper and a payload still load the
    /// motors (as an unconfigured tool load would on the real robot).
    pub gravity_compensation: bool,
}

impl Default for ArmDriveConfig {
    fn default() -> Self {
        ArmDriveConfig {
            stiffness: [2.0e4, 2.0e4, 1.0e4, 1.0e4, 5.0e3, 2.0e3, 2.0e3],
            damping: [4.0e2, 4.0e2, 2.0e2, 2.0e2, 1.0e2, 4.0e1, 4.0e1],
            max_torque: [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0],
            gravity_compensation: true,
        }
    }
}

/// All physics parameters of a [`World`](super::World).
///
/// Units are SI; the world frame is the robot base frame (z up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Length of one physics step, s. 2 ms: the rate of the iiwa's FRI interface and short
    /// enough for stiff joint motors and small fingers; measured by `sim_arm` (tracking) and
    /// `physics` (cost per step).
    pub timestep_s: f64,
    /// Solver substeps per step (Rapier's `num_solver_iterations`: its TGS-soft solver takes
    /// one small step per iteration). 4 is Rapier's default; `sim_arm` meets its targets with
    /// it and `physics` shows the cost grows linearly with it.
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations inside each substep (Rapier default 1).
    pub pgs_iterations: usize,
    /// Stabilisation (position correction) iterations inside each substep (Rapier default 1).
    pub stabilization_iterations: usize,
    /// Gravity in the world frame, m/s^2.
    pub gravity: [f64; 3],
    /// Default friction coefficient of colliders (Coulomb, combined by the average rule).
    /// 0.8 is rubber-ish finger pads on common objects; to be tuned by the hold report.
    pub friction: f64,
    /// Default restitution of colliders; 0: grasping has no use for bouncing and it costs
    /// stability.
    pub restitution: f64,
    /// Natural frequency of contact constraints, Hz (Rapier's contact softness; its default 30).
    pub contact_frequency_hz: f64,
    /// Damping ratio of contact constraints (Rapier default 10: stiff, no bounce).
    pub contact_damping_ratio: f64,
    /// Natural frequency of contacts against fixed bodies such as the table, Hz (Rapier
    /// default 60).
    pub static_contact_frequency_hz: f64,
    /// Maximum continuous-collision-detection substeps per step; 0 switches CCD off. 1 keeps
    /// Rapier's CCD for fast bodies at no cost when nothing is fast (`physics`).
    pub max_ccd_substeps: usize,
    /// A body faster than this (m/s, linear) or spinning faster than 10x this (rad/s) is
    /// reported as an explosion fault; nothing in the grasping scene moves faster than about
    /// 2 m/s.
    pub explosion_speed_m_s: f64,
    /// The arm's joint motors.
    pub arm: ArmDriveConfig,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            timestep_s: 0.002,
            substeps: 4,
            pgs_iterations: 1,
            stabilization_iterations: 1,
            gravity: [0.0, 0.0, -9.81],
            friction: 0.8,
            restitution: 0.0,
            contact_frequency_hz: 30.0,
            contact_damping_ratio: 10.0,
            static_contact_frequency_hz: 60.0,
            max_ccd_substeps: 1,
            explosion_speed_m_s: 50.0,
            arm: ArmDriveConfig::default(),
        }
    }
}

fn in_range(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<(), SimError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            value,
            format!("[{lo}, {hi}] {unit}"),
        ))
    }
}

fn count_in(field: &str, value: usize, lo: usize, hi: usize) -> Result<(), SimError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            value,
            format!("an integer in [{lo}, {hi}]"),
        ))
    }
}

impl PhysicsConfig {
    /// Checks every field; the error names the field, its value and the allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        in_range("timestep_s", self.timestep_s, 1e-4, 0.02, "s")?;
        count_in("substeps", self.substeps, 1, 64)?;
        count_in("pgs_iterations", self.pgs_iterations, 1, 64)?;
        count_in(
            "stabilization_iterations",
            self.stabilization_iterations,
            0,
            64,
        )?;
        for (i, g) in self.gravity.iter().enumerate() {
            in_range(&format!("gravity[{i}]"), *g, -100.0, 100.0, "m/s^2")?;
        }
        in_range("friction", self.friction, 0.0, 10.0, "")?;
        in_range("restitution", self.restitution, 0.0, 1.0, "")?;
        in_range(
            "contact_frequency_hz",
            self.contact_frequency_hz,
            1.0,
            1.0e4,
            "Hz",
        )?;
        in_range(
            "contact_damping_ratio",
            self.contact_damping_ratio,
            0.0,
            100.0,
            "",
        )?;
        in_range(
            "static_contact_frequency_hz",
            self.static_contact_frequency_hz,
            1.0,
            1.0e4,
            "Hz",
        )?;
        count_in("max_ccd_substeps", self.max_ccd_substeps, 0, 64)?;
        in_range(
            "explosion_speed_m_s",
            self.explosion_speed_m_s,
            0.1,
            1.0e4,
            "m/s",
        )?;
        for i in 0..JOINT_COUNT {
            in_range(
                &format!("arm.stiffness[{i}]"),
                self.arm.stiffness[i],
                0.0,
                1.0e8,
                "N m/rad",
            )?;
            in_range(
                &format!("arm.damping[{i}]"),
                self.arm.damping[i],
                0.0,
                1.0e7,
                "N m s/rad",
            )?;
            in_range(
                &format!("arm.max_torque[{i}]"),
                self.arm.max_torque[i],
                0.0,
                1.0e4,
                "N m",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let c = PhysicsConfig::default();
        c.validate().unwrap();
        let json = serde_json::to_string(&c).unwrap();
        let back: PhysicsConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(c, back);
        let partial: PhysicsConfig = serde_json::from_str(r#"{"substeps": 8}"#).unwrap();
        assert_eq!(partial.substeps, 8);
        assert_eq!(partial.timestep_s, 0.002);
        assert!(serde_json::from_str::<PhysicsConfig>(r#"{"substep": 8}"#).is_err());
    }

    #[test]
    fn errors_name_field_value_and_range() {
        let c = PhysicsConfig {
            timestep_s: f64::NAN,
            ..PhysicsConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("timestep_s") && e.contains("NaN") && e.contains("[0.0001, 0.02]"));
        let mut c = PhysicsConfig::default();
        c.arm.max_torque[3] = -1.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("arm.max_torque[3]") && e.contains("-1"), "{e}");
    }
}
