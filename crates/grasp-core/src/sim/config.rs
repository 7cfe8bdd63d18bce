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
//! - the `hold` report (`sim_hold`'s `hold_report_holds_at_least_22_of_24`; sweeps with
//!   `PHYS='{..}' HOLD='{..}' OBJ=a,b cargo run --release -p grasp-core --example hold_sweep`):
//!   objects held of 24 by the scripted grasp, and the step cost of its scenes.
//!
//! # The hold report's measurements (solver and contact parameters)
//!
//! All 24 objects unless noted; pad friction 1.5, 2 cores; cost = wall time per step of the
//! floating-gripper + object scene, one thread.
//!
//! | substeps | pgs | contact Hz | other               | held  | failures                                          | us/step |
//! |---------:|----:|-----------:|---------------------|------:|---------------------------------------------------|--------:|
//! | 4        | 1   | 30         | (old defaults)      | 15/24 | cube_40, sphere, smartphone, bowl dropped; cube_60 11.1, cylinder 28.3, book_hardcover 13.5, tennis_ball 10.9, cup 14.6 mm | 467 |
//! | 4        | 1   | 30         | squeeze 1.0 s       | 17/24 | + tennis_ball 27.6 mm                             | 518 |
//! | 4        | 1   | 30         | pad friction 2.0    | 17/24 | cylinder 25.8, book 11.2, cup 14.9 mm ...         | 414 |
//! | 8        | 1   | 30         |                     | 19/24 | cube_40, disc, sphere, smartphone dropped; cylinder 12.0 mm | 891 |
//! | 8        | 1   | 60         |                     | 21/24 | cube_40, sphere dropped; bowl 11.6 mm             | 892 |
//! | 8        | 1   | 60         | pad friction 2.0    | 19/24 | + flat_plate 10.0, smartphone 14.2 mm             | 884 |
//! | 8        | 1   | 60         | object CCD          | = 21  | identical figures on the failing six              | 902 |
//! | 8        | 2   | 60         | **defaults**        | 22/24 | cube_40 dropped; flat_plate 10.5 mm               | 885 |
//! | 4        | 2   | 60         |                     | 20/24 | + cylinder 10.7, cup 11.1 mm                      | 402 |
//!
//! The rows above are the single 17-dof gripper multibody. Since the gripper is three
//! multibodies joined by impulse scissor joints (`gripper_body` module docs), at the defaults:
//! 10 g scissor bases held 20/24 (cube_40 10.3, flat_plate 11.2, disc 17.5, sphere 19.0 mm);
//! 150 g bases hold **23/24** (flat_plate 10.1 mm).
//!
//! Stop 13 swept substeps against PGS iterations on the three-multibody gripper, all 24
//! objects, contact 60 Hz (`trigrasp validate hold --physics '{"substeps": S,
//! "pgs_iterations": P}'`; us/step from the same report, both cores, partly loaded machine,
//! so compare within the column only):
//!
//! | substeps | pgs | held  | failures (mm of creep, or dropped)                        | us/step |
//! |---------:|----:|------:|-----------------------------------------------------------|--------:|
//! | 8        | 2   | 23/24 | flat_plate 10.1 (the stop-12 defaults)                    | 1,061   |
//! | 6        | 2   | 20/24 | cube_40 dropped; flat_plate 10.6, sphere 12.6, mouse 10.5 | 945     |
//! | 5        | 3   | 21/24 | flat_plate 10.8, sphere 11.9, mouse 12.3                  | 746     |
//! | 4        | 2   | 19/24 | ... smartphone 28.0                                       | 613     |
//! | 4        | 4   | 22/24 | cube_40 dropped; flat_plate 10.5                          | 593     |
//! | 4        | 5   | 22/24 | cube_40 dropped; flat_plate 10.1                          | 667     |
//! | 4        | 6   | 22/24 | cube_40 dropped; cube_80 19.1                             | 687     |
//! | 4        | 4   | 21/24 | stabilization 2: + sphere 12.5                            | 725     |
//! | 3        | 4   | 19/24 | cube_40, disc dropped; flat_plate, sphere, smartphone     | 569     |
//! | 3        | 5   | 22/24 | cube_40 dropped; flat_plate 10.2                          | 560     |
//! | **3**    | **6** | **23/24** | **flat_plate 10.1 (the defaults)**                | **483** |
//! | 3        | 7   | 21/24 | cube_40 dropped; cube_80 20.9, cup 11.9                   | 538     |
//! | 3        | 8   | 21/24 | cube_40 dropped; cube_80 19.1, cup 11.2                   | 644     |
//! | 2        | 6   | 22/24 | cube_40 dropped; flat_plate 10.1                          | 378     |
//! | 2        | 8   | 22/24 | cube_40, smartphone dropped                               | 473     |
//! | 2        | 12  | 21/24 | cube_40 dropped; cube_60 15.2, cup 10.1                   | 507     |
//!
//! Stop 14, one substep (same command, same report; us/step with the other core idle):
//!
//! | substeps | pgs | held  | failures (mm of creep, or dropped)                              | us/step |
//! |---------:|----:|------:|-----------------------------------------------------------------|--------:|
//! | 1        | 12  | 20/24 | cube_40, disc, smartphone dropped; flat_plate 45.3              | 146     |
//! | 1        | 18  | 19/24 | cube_40, smartphone dropped; flat_plate 46.5, can 12.8, remote 37.5 | 251 |
//! | 3        | 6   | 23/24 | flat_plate 10.1 (the defaults, same session)                    | 288     |
//!
//! One substep does not hold (the fingers' contacts are too soft at a 2 ms step whatever the
//! iterations), and it saves little: the cost follows the total of substeps x PGS iterations
//! more than the substeps (1 x 18 cost 251 us against 288 us for 3 x 6), because the
//! multibody constraint solve is paid in every iteration.
//!
//! Few substeps with more PGS iterations hold as well as many substeps with few (21-23 of
//! 24 either way; cube_40, 40 mm on a 0.2 m lift, is the marginal object everywhere) at half
//! the cost. 3 x 6 holds as many as 8 x 2 and also matched it on the bundled policy's
//! held-out evaluation (seed 0: 88 of 96 both) and on the arm and gripper validations (RMSE
//! in the field docs below); `trigrasp bench physics`, idle machine, two runs: grasp scene
//! 397 / 532 -> 272 / 303 us per step (kinematic arm), 743 / 780 -> 335 / 352 (dynamic).
//!
//! On bowl + sphere + cube_40 only, at 8 substeps and 60 Hz: pgs 2 held bowl (3.8 mm) and
//! sphere (1.0 mm); stabilization iterations 2 held the bowl but dropped the sphere (+35 %
//! cost); contact damping ratio 5 held neither; static contact frequency 120 Hz held cube_40
//! and the bowl (9.9 mm) but not the sphere.
//!
//! The price is the step cost: 8 substeps cost about twice 4 (467 -> 885 us per step of the
//! hold scene); an arm-only task may lower `substeps` (the `sim_arm` figures below).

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
    /// `pgs_iterations` (the stop-13 table in the module docs): 3 x 6 holds 23 of 24 like
    /// 8 x 2 did, at about half the cost per step; with 4 substeps and 1-2 PGS iterations the
    /// grasped objects creep in the fingers (slips of 10-28 mm). Also measured on the
    /// `sim_arm` validation (dynamic arm, largest joint RMSE grid / circle): 3 x 6 1.13e-3 /
    /// 1.16e-3 rad (position 5.9e-4 / 7.7e-4 m); with 1 PGS iteration: 1 substep 1.70e-3 /
    /// 1.73e-3 rad, 2: 1.27e-3 / 1.30e-3, 4: 1.06e-3 / 1.20e-3, 8: 0.96e-3 / 1.18e-3. The
    /// gripper's empty close against eq. 4.4.4: RMSE 0.27 / 0.29 / 0.14 deg at 3 x 6, 0.28 /
    /// 0.30 / 0.15 at 8 x 2.
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations inside each substep (Rapier default 1). 6 with 3
    /// substeps, measured by the `hold` report (module docs' tables): at 8 substeps 2
    /// iterations were what kept the 50 mm sphere out of the table under the fingers'
    /// squeeze and stopped the bowl's rim sliding; with fewer substeps more iterations do
    /// that job more cheaply (an iteration costs less than a substep).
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
    /// 60, measured by the `hold` report: stiffer finger contacts recovered the cylinder, the
    /// disc and the smartphone at 8 substeps (module docs' table), at no step cost.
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
    /// (serde names it and lists the known ones) or a value out of range.
    pub fn from_json(text: &str) -> Result<Self, SimError> {
        let config: PhysicsConfig = serde_json::from_str(text).map_err(|e| {
            SimError::invalid(
                "physics",
                text,
                format!("a JSON object of physics parameters ({e})"),
            )
        })?;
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
            ("substeps=4", "physics"),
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
