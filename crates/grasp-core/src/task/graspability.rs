//! Whether the hand can grasp an object at all, said plainly before episodes fail on it.
//!
//! The verdict holds an object against three figures of the gripper model (SPEC section 3
//! and the hand's geometry in [`crate::sim::gripper_body`]), for the top-down grasp of the
//! task (the hand closes across the object's narrower horizontal extent):
//!
//! - **the open hand**: the span between the inner faces of the fingertips at `theta = 0`
//!   (finger bases 91 mm apart, the fingers splayed [`FINGER_SPLAY_DEG`] outwards, 136 mm
//!   long, 18 mm thick): about 158 mm. A wider object does not fit between the fingers;
//! - **the grip**: finger A presses on one side with the grip force of the configured force
//!   byte (`15 + byte / 5.7` N, times the gripper's `torque_scale`), B and C together on the
//!   other, so the contacts can carry `2 mu F` of friction, `mu` the pad's and the object's
//!   coefficients combined as the physics combines them (their mean). The lift needs
//!   `m (g + a)`, `a` the lift's start: the hand reaches `grasp.lift_speed` at once, and the
//!   object follows through the contacts within about one control period, so
//!   `a = lift_speed / control_period`. A heavier object slips out;
//! - **the smallest object**: finger A closes between fingers B and C, whose inner edges are
//!   40 mm apart ([`FINGER_BASES`](crate::gripper::model::FINGER_BASES) at z = +-36 mm, [`PHALANX_WIDTH`] 32 mm). Closing, the
//!   curled fingers catch objects somewhat narrower than that gap, but not those narrower than
//!   one phalanx ([`smallest_graspable_extent`]): by the scripted planner, four episodes per
//!   size, cubes and 60 mm tall square posts of 8, 12, 16, 20, 25, 30 and 31 mm across were
//!   held in none, 32-34 mm in some (cubes 2-3 of 4, posts 0-1 of 4) and 35 mm in all. An
//!   object whose longer horizontal extent is below one phalanx width is pushed through the
//!   gap rather than held.
//!
//! An ungraspable object still runs (it was asked for); the verdict is shown beside it in
//! import reports, listings and evaluation tables.

use serde::{Deserialize, Serialize};

use super::config::TaskConfig;
use crate::float_text::Compact;
use crate::gripper::model::{grip_force, FINGER_BASE_A, PHALANX_LENGTHS};
use crate::objects::ObjectModel;
use crate::sim::gripper_body::{FINGER_SPLAY_DEG, PHALANX_THICKNESS, PHALANX_WIDTH};

/// The span between the inner faces of the open fingertips, m (module docs).
pub fn open_hand_width() -> f64 {
    let length: f64 = PHALANX_LENGTHS.iter().sum();
    let splay = FINGER_SPLAY_DEG.to_radians();
    let inner = FINGER_BASE_A[0] + length * splay.sin() - 0.5 * PHALANX_THICKNESS * splay.cos();
    2.0 * inner
}

/// The narrowest longer horizontal extent an object may have and still be caught between
/// finger A and the B-C pair: one phalanx width, m (module docs, with the measurement).
pub fn smallest_graspable_extent() -> f64 {
    PHALANX_WIDTH
}

/// What the hand makes of an object (module docs): graspable or not, why, and the figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Graspability {
    /// No reason against it.
    pub graspable: bool,
    /// Why not, one plain phrase each ("wider than the open hand (...)").
    pub reasons: Vec<String>,
    /// The width the hand closes across (narrower horizontal extent), m.
    pub grasp_width_m: f64,
    /// The open hand's span, m.
    pub open_hand_m: f64,
    /// Friction the grip can carry at the configured force, N.
    pub grip_holds_n: f64,
    /// What the lift needs, N.
    pub lift_needs_n: f64,
}

impl Graspability {
    /// The verdict in one line: `graspable`, or `ungraspable: ` and the reasons.
    pub fn verdict(&self) -> String {
        if self.graspable {
            "graspable".to_string()
        } else {
            format!("ungraspable: {}", self.reasons.join("; "))
        }
    }
}

/// The verdict on `model` under `config`'s grasp settings (force byte, lift speed), gripper
/// settings (pad friction, torque scale) and gravity.
pub fn graspability(model: &ObjectModel, config: &TaskConfig) -> Graspability {
    let e = model.aabb.extents();
    let (narrow, wide) = (e.x.min(e.y), e.x.max(e.y));
    let open = open_hand_width();
    let smallest = smallest_graspable_extent();
    let force = grip_force(config.grasp.force) * config.gripper.torque_scale;
    let mu = 0.5 * (config.gripper.pad_friction + model.material.friction);
    let holds = 2.0 * mu * force;
    let g = nalgebra::Vector3::from(config.physics.gravity).norm();
    let a = config.grasp.lift_speed / config.control_period.max(1e-3);
    let mass = model.mass_properties.mass;
    let needs = mass * (g + a);
    let mm = |v: f64| format!("{} mm", Compact((v * 1000.0 * 10.0).round() / 10.0));
    let mut reasons = Vec::new();
    if narrow > open {
        reasons.push(format!(
            "wider than the open hand ({} across, the hand opens to {})",
            mm(narrow),
            mm(open)
        ));
    }
    if needs > holds {
        reasons.push(format!(
            "heavier than the grip can hold at the configured force ({} kg needs {} N to \
             lift, the grip holds {} N at force byte {} with friction {})",
            Compact((mass * 1000.0).round() / 1000.0),
            Compact(needs.round()),
            Compact(holds.round()),
            config.grasp.force,
            Compact((mu * 100.0).round() / 100.0)
        ));
    }
    if wide < smallest {
        reasons.push(format!(
            "too small for the fingers ({} at most across; objects under {} slip between \
             fingers B and C)",
            mm(wide),
            mm(smallest)
        ));
    }
    Graspability {
        graspable: reasons.is_empty(),
        reasons,
        grasp_width_m: narrow,
        open_hand_m: open,
        grip_holds_n: holds,
        lift_needs_n: needs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::{builtin_objects, ConvexShape, Piece, Primitive};

    fn model(size: [f64; 3], mass: f64) -> ObjectModel {
        let mut spec = builtin_objects().remove(0);
        spec.mass = Some(mass);
        spec.geometry = crate::objects::ObjectGeometry::Compound(
            crate::objects::Compound::new(vec![Piece::new(
                nalgebra::Isometry3::translation(0.0, 0.0, size[2] / 2.0),
                ConvexShape::Primitive(Primitive::cuboid(size[0], size[1], size[2]).unwrap()),
            )])
            .unwrap(),
        );
        spec.build(None).unwrap()
    }

    #[test]
    fn the_figures_come_from_the_hand_geometry() {
        // 158 mm is what the splay was chosen for (gripper_body docs).
        assert!(
            (open_hand_width() - 0.158).abs() < 0.001,
            "{}",
            open_hand_width()
        );
        assert!((smallest_graspable_extent() - 0.032).abs() < 1e-12);
    }

    #[test]
    fn every_builtin_object_is_graspable_with_the_defaults() {
        let config = TaskConfig::default();
        for spec in builtin_objects() {
            if matches!(spec.geometry, crate::objects::ObjectGeometry::Mesh { .. }) {
                continue;
            }
            let g = graspability(&spec.build(None).unwrap(), &config);
            assert!(g.graspable, "{}: {}", spec.name, g.verdict());
        }
    }

    #[test]
    fn says_why_not() {
        let config = TaskConfig::default();
        let wide = graspability(&model([0.30, 0.20, 0.05], 0.2), &config);
        assert!(
            wide.verdict()
                .starts_with("ungraspable: wider than the open hand (200 mm across"),
            "{}",
            wide.verdict()
        );
        let heavy = graspability(&model([0.08, 0.08, 0.08], 30.0), &config);
        assert!(
            heavy
                .verdict()
                .contains("heavier than the grip can hold at the configured force"),
            "{}",
            heavy.verdict()
        );
        // A weaker grip makes a moderately heavy object ungraspable.
        let mut weak = config.clone();
        weak.grasp.force = 0;
        let m = model([0.08, 0.08, 0.08], 3.0);
        assert!(graspability(&m, &config).graspable);
        assert!(!graspability(&m, &weak).graspable);
        let tiny = graspability(&model([0.02, 0.03, 0.02], 0.01), &config);
        assert!(
            tiny.verdict().contains("too small for the fingers (30 mm"),
            "{}",
            tiny.verdict()
        );
    }
}
