//! [`PhysicsConfig`]: the one place where the physics parameters of the simulation live.
//!
//! Every default was chosen by measurement; the doc comment of each field names the test or
//! report that measured it, so a change can be re-checked by running the same thing:
//!
//! - `tests/rust/sim_arm.rs`: arm tracking RMSE on the thesis's validation paths in both arm
//!   modes, determinism over 10,000 steps;
//! - the physics benchmark (`trigrasp bench physics`, `benches/physics.rs`): time per step
//!   and real-time factor;
//! - the `hold` report (`trigrasp validate hold`, with `--physics '{"substeps": S,
//!   "pgs_iterations": P}'` to try other values; `tests/rust/sim_hold.rs` requires at least 22
//!   of 24): objects held of 24 by the scripted grasp, and the step cost of its scenes.
//!
//! # Why these values
//!
//! The solver settings trade holding against step cost. Rapier rebuilds and factors each
//! multibody's mass matrix every substep and solves its joint rows in every PGS iteration of
//! a substep, so few substeps with more iterations hold as well as many substeps with few, for
//! less work: 3 substeps x 6 PGS iterations hold 23 of the 24 built-ins, as many as 8 x 2 and
//! more than any other setting swept, and one substep holds at most 20 whatever the
//! iterations (the fingers' contacts are too soft at a 2 ms step). Stiffer contacts (60 Hz
//! rather than Rapier's 30) recovered objects that slipped; continuous collision detection on
//! the objects changed nothing. While the fingers close in free air only their motors act on
//! them, and one substep of one iteration tracks the state machine's angles as well (the empty
//! close), for less than half the cost of a full step. Every setting swept, with its failures
//! and its step cost, is in `docs/physics-tuning.md`.

use serde::{Deserialize, Serialize};

use super::error::SimError;
use crate::arm::JOINT_COUNT;
use crate::config_json;

/// Gains and limits of the arm's joint position motors (dynamic arm mode).
///
/// Rapier solves a motor implicitly as a spring-damper towards the target position and
/// velocity, `tau = stiffness (q* - q) + damping (qd* - qd)`, clamped to `max_torque`; with the
/// force-based motor model used here the gains are in N m/rad and N m s/rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmDriveConfig {
    /// Position gain per joint, N m/rad. Stiff, like the real iiwa's position controller;
    /// measured by `sim_arm` (largest joint RMSE on the grid / circle paths, target 0.003 rad):
    /// these gains 1.06e-3 / 1.20e-3 rad, half of them 1.30e-3 / 1.62e-3, twice 1.06e-3 /
    /// 1.08e-3 - past this point the error no longer falls with the gain.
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
    /// one small step per iteration). 3, chosen by the `hold` report together with
    /// `pgs_iterations` (module docs; the sweep in `docs/physics-tuning.md`): 3 x 6 holds 23
    /// of 24 like 8 x 2, with fewer of the substeps that rebuild the gripper's multibodies;
    /// with 4 substeps and 1-2 PGS iterations the grasped objects creep in the fingers (slips
    /// of 10-28 mm). Also measured on the
    /// `sim_arm` validation (dynamic arm, largest joint RMSE grid / circle): 3 x 6 1.13e-3 /
    /// 1.16e-3 rad (position 5.9e-4 / 7.7e-4 m); with 1 PGS iteration: 1 substep 1.70e-3 /
    /// 1.73e-3 rad, 2: 1.27e-3 / 1.30e-3, 4: 1.06e-3 / 1.20e-3, 8: 0.96e-3 / 1.18e-3. The
    /// gripper's empty close against eq. 4.4.4: RMSE 0.27 / 0.29 / 0.14 deg at 3 x 6, 0.28 /
    /// 0.30 / 0.15 at 8 x 2.
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations inside each substep (Rapier default 1). 6 with 3
    /// substeps, measured by the `hold` report (`docs/physics-tuning.md`): at 8 substeps 2
    /// iterations were what kept the 50 mm sphere out of the table under the fingers'
    /// squeeze and stopped the bowl's rim sliding; with fewer substeps more iterations do
    /// that job more cheaply (an iteration costs less than a substep).
    pub pgs_iterations: usize,
    /// Stabilisation (position correction) iterations inside each substep (Rapier default 1).
    pub stabilization_iterations: usize,
    /// Substeps of a step in which the gripper's fingers close in free air (nothing within
    /// `free_air_margin_m` of any gripper collider, see
    /// [`World::set_next_phase`](super::World::set_next_phase)); 0 runs every step
    /// with `substeps`. 1, measured by the `gripper` report and the grasp attempt of the
    /// `physics` benchmark (`docs/physics-tuning.md`): only the motors act on the fingers
    /// then, and the empty close against eq. 4.4.4 stays at RMSE 0.31 / 0.23 / 0.11 deg
    /// (0.27 / 0.29 / 0.14 at 3 x 6); 166 of the cube's 201 closing steps run at this cost.
    pub free_air_substeps: usize,
    /// PGS iterations inside each free-air substep. 1: 2 held one object fewer in the `hold`
    /// report (21 of 24), for more work.
    pub free_air_pgs_iterations: usize,
    /// Distance between the bounding boxes of a gripper collider and anything else below
    /// which a step runs with the full solver settings, m. 5 mm: 10 and 20 mm held 21 and 22
    /// of 24 in the `hold` report, as 5 mm does 22, for fewer free-air steps.
    pub free_air_margin_m: f64,
    /// Substeps of a step of the grasp's lift and hold (the hand carries the object;
    /// [`StepPhase::Held`](super::StepPhase::Held)); 0 (the default) runs them with
    /// `substeps`. Off, measured (`docs/physics-tuning.md`): at 2 x 6 the grasp attempt costs
    /// about 10 % less time and the `hold` report still holds 22 of 24, but the quasi-static
    /// shortcuts then miss a slip the full script sees (1 of 96 scripted verdicts); at 2 x 10
    /// every verdict stays, 20 of 24 hold and the attempt costs more (its hold ends later).
    pub held_substeps: usize,
    /// PGS iterations inside each substep of the lift and the hold (with `held_substeps`).
    pub held_pgs_iterations: usize,
    /// Gravity in the world frame, m/s^2.
    pub gravity: [f64; 3],
    /// Friction coefficient of the table ([`Table::add`](super::Table::add); Coulomb, combined
    /// with the other body's by the average rule), 0.8, rubber-like. The grip depends on the
    /// coefficients of the finger pads and the objects
    /// ([`GripperBodyConfig::pad_friction`](super::GripperBodyConfig::pad_friction),
    /// [`Material::friction`](crate::objects::Material::friction)).
    pub friction: f64,
    /// Default restitution of colliders; 0: grasping has no use for bouncing and it costs
    /// stability.
    pub restitution: f64,
    /// Natural frequency of contact constraints, Hz (Rapier's contact softness; its default 30).
    /// 60, measured by the `hold` report: stiffer finger contacts recovered the cylinder, the
    /// disc and the smartphone at 8 substeps (`docs/physics-tuning.md`), at no step cost.
    pub contact_frequency_hz: f64,
    /// Damping ratio of contact constraints (Rapier default 10: stiff, no bounce).
    pub contact_damping_ratio: f64,
    /// Natural frequency of contacts against fixed bodies such as the table, Hz (Rapier
    /// default 60).
    pub static_contact_frequency_hz: f64,
    /// Maximum continuous-collision-detection substeps per step; 0 switches CCD off. 1 keeps
    /// Rapier's CCD for fast bodies at no cost when nothing is fast (`physics`).
    pub max_ccd_substeps: usize,
    /// Continuous collision detection on the grasped objects' bodies (Rapier's CCD motion
    /// clamping against the table and the fingers). Off: measured by the `hold` report, it
    /// changed nothing (the sphere's fall through the table is a slow squeeze through the
    /// contact, not a fast body tunnelling; `pgs_iterations` 2 is what fixed it).
    pub object_ccd: bool,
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
            substeps: 3,
            pgs_iterations: 6,
            stabilization_iterations: 1,
            free_air_substeps: 1,
            free_air_pgs_iterations: 1,
            free_air_margin_m: 0.005,
            held_substeps: 0,
            held_pgs_iterations: 6,
            gravity: [0.0, 0.0, -9.81],
            friction: 0.8,
            restitution: 0.0,
            contact_frequency_hz: 60.0,
            contact_damping_ratio: 10.0,
            static_contact_frequency_hz: 60.0,
            max_ccd_substeps: 1,
            object_ccd: false,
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
    /// Parameters from a JSON object of overrides, the defaults filling the rest (as in
    /// [`TaskConfig::from_json`](crate::task::TaskConfig::from_json)), validated. Errors:
    /// [`SimError::InvalidParameter`] for text that is not such an object, an unknown key
    /// (named with the known ones), a value of the wrong type or not finite (named by its key
    /// path) or a value out of range.
    pub fn from_json(text: &str) -> Result<Self, SimError> {
        let config: PhysicsConfig = config_json::parse(text)
            .map_err(|e| SimError::invalid(e.field_or("physics"), e.value, e.allowed))?;
        config.validate()?;
        Ok(config)
    }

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
        count_in("free_air_substeps", self.free_air_substeps, 0, 64)?;
        count_in(
            "free_air_pgs_iterations",
            self.free_air_pgs_iterations,
            1,
            64,
        )?;
        in_range("free_air_margin_m", self.free_air_margin_m, 0.0, 1.0, "m")?;
        count_in("held_substeps", self.held_substeps, 0, 64)?;
        count_in("held_pgs_iterations", self.held_pgs_iterations, 1, 64)?;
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
    fn from_json_fills_defaults_and_names_bad_keys_and_values() {
        let config = PhysicsConfig::from_json(r#"{"substeps": 4}"#).unwrap();
        assert_eq!(config.substeps, 4);
        assert_eq!(
            config.pgs_iterations,
            PhysicsConfig::default().pgs_iterations
        );
        for (text, named) in [
            (r#"{"substep": 4}"#, "substep"),
            (r#"{"substeps": 0}"#, "substeps"),
            (
                r#"{"free_air_pgs_iterations": 0}"#,
                "free_air_pgs_iterations",
            ),
            (
                r#"{"held_substeps": 65}"#,
                "held_substeps = 65; allowed: an integer in [0, 64]",
            ),
            (r#"{"held_pgs_iterations": 0}"#, "held_pgs_iterations"),
            (
                r#"{"free_air_margin_m": -1}"#,
                "free_air_margin_m = -1; allowed: [0, 1] m",
            ),
            ("substeps=4", "physics"),
            (
                r#"{"friction": NaN}"#,
                "friction = NaN; allowed: a finite number",
            ),
            (
                r#"{"arm": {"stiffness": [1, 2]}}"#,
                "arm.stiffness = [1,2]; allowed: a list of 7 items, got 2 items",
            ),
            (
                r#"{"substeps": -1}"#,
                "substeps = -1; allowed: a non-negative integer",
            ),
            ("[4]", "physics = [4]; allowed: a JSON object, got a list"),
        ] {
            let e = PhysicsConfig::from_json(text).unwrap_err().to_string();
            assert!(e.contains(named), "{text}: {e}");
        }
    }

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
