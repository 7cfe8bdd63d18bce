//! [`World`]: the Rapier state of one simulated scene, stepped at a fixed timestep, with the
//! fault checks that keep a broken simulation from being mistaken for a result.

use std::panic::{catch_unwind, AssertUnwindSafe};

use rapier3d::prelude::{
    Group, InteractionGroups, InteractionTestMode, PhysicsWorld, SpringCoefficients,
};

use super::config::PhysicsConfig;
use super::convert::vector_to_rapier;
use super::error::SimError;
use crate::caught_panic::panic_text;

/// Collision groups of the scene and who collides with whom.
///
/// | collider of  | collides with                     |
/// |--------------|-----------------------------------|
/// | [`ROBOT`]    | objects, table                    |
/// | [`GRIPPER`]  | objects, table                    |
/// | [`OBJECT`]   | robot, gripper, objects, table    |
/// | [`TABLE`]    | robot, gripper, objects           |
///
/// Robot links never collide with each other: neighbouring links overlap at their joints by
/// construction, and overlapping colliders of one multibody drive Rapier 0.36 to NaN and a
/// panic in its motor constraint; the arm multibody also has its
/// self-contacts switched off. Robot and gripper do not collide either: the palm is mounted on
/// the flange and overlaps the last link, and arm-gripper clearance is the planner's business.
/// Gripper parts never collide with each other: the gripper is three multibodies (palm with
/// finger A, fingers B and C on their scissor bases) whose neighbouring links overlap at the
/// joints.
///
/// [`ROBOT`]: groups::ROBOT
/// [`GRIPPER`]: groups::GRIPPER
/// [`OBJECT`]: groups::OBJECT
/// [`TABLE`]: groups::TABLE
pub mod groups {
    use super::{Group, InteractionGroups, InteractionTestMode};

    const ROBOT_BIT: Group = Group::GROUP_1;
    const GRIPPER_BIT: Group = Group::GROUP_2;
    const OBJECT_BIT: Group = Group::GROUP_3;
    const TABLE_BIT: Group = Group::GROUP_4;

    const fn groups(member: Group, filter: u32) -> InteractionGroups {
        InteractionGroups::new(
            member,
            Group::from_bits_truncate(filter),
            InteractionTestMode::And,
        )
    }

    /// Arm links.
    pub const ROBOT: InteractionGroups = groups(ROBOT_BIT, OBJECT_BIT.bits() | TABLE_BIT.bits());
    /// Gripper palm and phalanges.
    pub const GRIPPER: InteractionGroups =
        groups(GRIPPER_BIT, OBJECT_BIT.bits() | TABLE_BIT.bits());
    /// Objects to grasp.
    pub const OBJECT: InteractionGroups = groups(
        OBJECT_BIT,
        ROBOT_BIT.bits() | GRIPPER_BIT.bits() | OBJECT_BIT.bits() | TABLE_BIT.bits(),
    );
    /// The table (static).
    pub const TABLE: InteractionGroups = groups(
        TABLE_BIT,
        ROBOT_BIT.bits() | GRIPPER_BIT.bits() | OBJECT_BIT.bits(),
    );
}

/// One simulated scene: Rapier's bodies, colliders, joints and pipeline, stepped at the
/// configured timestep.
///
/// Bodies are added through [`World::physics_mut`] (Rapier's own API) or by the model builders
/// of this module ([`SimArm`](super::SimArm)). Every Rapier call that advances or changes the
/// simulation from here is guarded: a panic inside the engine becomes [`SimError::Fault`], and
/// after a fault the world refuses to step (its state is no longer trustworthy).
pub struct World {
    config: PhysicsConfig,
    physics: PhysicsWorld,
    steps: u64,
    fault: Option<SimError>,
    /// The solver settings of the next step.
    next: StepPhase,
    /// Steps run in each phase ([`StepPhase::index`]).
    phase_steps: [u64; StepPhase::COUNT],
}

/// Which solver settings of the [`PhysicsConfig`] a step runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepPhase {
    /// `substeps` x `pgs_iterations`.
    #[default]
    Full,
    /// The gripper's fingers close in free air: `free_air_substeps` x
    /// `free_air_pgs_iterations`.
    FreeAir,
    /// The grasp's lift and hold, the fingers stopped on the object: `held_substeps` x
    /// `held_pgs_iterations`.
    Held,
}

impl StepPhase {
    /// Number of phases.
    pub const COUNT: usize = 3;

    /// Position of the phase in [`World::phase_steps`].
    pub fn index(self) -> usize {
        match self {
            StepPhase::Full => 0,
            StepPhase::FreeAir => 1,
            StepPhase::Held => 2,
        }
    }
}

impl World {
    /// An empty world with the parameters of `config` (validated first).
    pub fn new(config: &PhysicsConfig) -> Result<Self, SimError> {
        config.validate()?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = vector_to_rapier(&config.gravity.into());
        let p = &mut physics.integration_parameters;
        p.dt = config.timestep_s as f32;
        p.num_solver_iterations = config.substeps;
        p.num_internal_pgs_iterations = config.pgs_iterations;
        p.num_internal_stabilization_iterations = config.stabilization_iterations;
        p.max_ccd_substeps = config.max_ccd_substeps;
        p.contact_softness = SpringCoefficients::new(
            config.contact_frequency_hz as f32,
            config.contact_damping_ratio as f32,
        );
        p.static_contact_softness = SpringCoefficients::new(
            config.static_contact_frequency_hz as f32,
            config.contact_damping_ratio as f32,
        );
        Ok(World {
            config: config.clone(),
            physics,
            steps: 0,
            fault: None,
            next: StepPhase::Full,
            phase_steps: [0; StepPhase::COUNT],
        })
    }

    /// The parameters this world was built with.
    pub fn config(&self) -> &PhysicsConfig {
        &self.config
    }

    /// Rapier's state, to read bodies, colliders and contacts.
    pub fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }

    /// Rapier's state, to add or change bodies, colliders and joints. Colliders should carry
    /// one of the [`groups`] and the configured friction and restitution.
    pub fn physics_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.physics
    }

    /// Simulated time since the world was built, s (step count times the timestep, in f64 so
    /// it does not drift).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.config.timestep_s
    }

    /// Moves every attached collider to its body's current pose. Rapier does this inside
    /// [`World::step`]; queries and renders between steps after bodies were placed by hand
    /// (a teleported arm) need it done now.
    pub fn sync_collider_poses(&mut self) {
        let physics = &mut self.physics;
        for (_, collider) in physics.colliders.iter_mut() {
            let (Some(parent), Some(rel)) = (collider.parent(), collider.position_wrt_parent())
            else {
                continue;
            };
            let rel = *rel;
            if let Some(body) = physics.bodies.get(parent) {
                collider.set_position(*body.position() * rel);
            }
        }
    }

    /// Steps taken since the world was built.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Runs the next step with the solver settings of `phase` (every step after it with the
    /// full settings unless set anew): for a step in which nothing needs the full settings, as
    /// the gripper decides for its fingers closing in free air
    /// ([`GripperBody::control`](super::GripperBody::control)) and the grasp routine's hand
    /// carriers for the lift and the hold ([`HandCarrier::lift`](super::grasp::HandCarrier::lift)).
    /// A phase whose settings the configuration leaves at 0 runs with the full ones.
    pub fn set_next_phase(&mut self, phase: StepPhase) {
        self.next = phase;
    }

    /// Steps run with the settings of each phase since the world was built, by
    /// [`StepPhase::index`] (full, free air, held).
    pub fn phase_steps(&self) -> [u64; StepPhase::COUNT] {
        self.phase_steps
    }

    /// The fault that stopped this world, if any.
    pub fn fault(&self) -> Option<&SimError> {
        self.fault.as_ref()
    }

    /// Advances the simulation by one timestep, then checks it (see [`World::check`]).
    pub fn step(&mut self) -> Result<(), SimError> {
        if let Some(fault) = &self.fault {
            return Err(fault.clone());
        }
        let c = &self.config;
        let phase = match std::mem::take(&mut self.next) {
            StepPhase::FreeAir if c.free_air_substeps > 0 => StepPhase::FreeAir,
            StepPhase::Held if c.held_substeps > 0 => StepPhase::Held,
            _ => StepPhase::Full,
        };
        let (substeps, pgs) = match phase {
            StepPhase::Full => (c.substeps, c.pgs_iterations),
            StepPhase::FreeAir => (c.free_air_substeps, c.free_air_pgs_iterations),
            StepPhase::Held => (c.held_substeps, c.held_pgs_iterations),
        };
        let physics = &mut self.physics;
        let p = &mut physics.integration_parameters;
        p.num_solver_iterations = substeps;
        p.num_internal_pgs_iterations = pgs;
        let result = catch_unwind(AssertUnwindSafe(|| physics.step()));
        self.steps += 1;
        self.phase_steps[phase.index()] += 1;
        if let Err(payload) = result {
            return Err(self.record_fault(format!("Rapier panicked: {}", panic_text(&payload))));
        }
        self.check()
    }

    /// Runs `f` on Rapier's state with panics turned into [`SimError::Fault`] (which also stops
    /// the world): for model builders and controllers that call into Rapier between steps.
    pub fn guarded<T>(
        &mut self,
        what: &str,
        f: impl FnOnce(&mut PhysicsWorld) -> T,
    ) -> Result<T, SimError> {
        if let Some(fault) = &self.fault {
            return Err(fault.clone());
        }
        let physics = &mut self.physics;
        match catch_unwind(AssertUnwindSafe(|| f(physics))) {
            Ok(value) => Ok(value),
            Err(payload) => Err(self.record_fault(format!(
                "Rapier panicked in {what}: {}",
                panic_text(&payload)
            ))),
        }
    }

    /// Checks the state: no body quarantined by Rapier for non-finite values, every body pose
    /// and velocity finite and below the explosion speed of the configuration. A failed check
    /// stops the world.
    pub fn check(&mut self) -> Result<(), SimError> {
        if let Some(fault) = &self.fault {
            return Err(fault.clone());
        }
        let quarantined = self.physics.quarantine().bodies().len();
        if quarantined > 0 {
            return Err(self.record_fault(format!(
                "{quarantined} bodies went non-finite and were quarantined by Rapier"
            )));
        }
        let limit = self.config.explosion_speed_m_s as f32;
        let mut problem = None;
        for (handle, body) in self.physics.bodies.iter() {
            let pose = body.position();
            let finite = pose.translation.is_finite() && pose.rotation.is_finite();
            let (v, w) = (body.linvel().length(), body.angvel().length());
            if !finite || !v.is_finite() || !w.is_finite() {
                problem = Some(format!("body {handle:?} has a non-finite pose or velocity"));
                break;
            }
            if v > limit || w > 10.0 * limit {
                problem = Some(format!(
                    "body {handle:?} exploded: speed {v} m/s, spin {w} rad/s (limit {limit} m/s)"
                ));
                break;
            }
        }
        match problem {
            Some(reason) => Err(self.record_fault(reason)),
            None => Ok(()),
        }
    }

    /// The bit patterns of every body's position and orientation, in handle order: two worlds
    /// are in the same state exactly when these are equal.
    pub fn state_bits(&self) -> Vec<u32> {
        let mut bits = Vec::with_capacity(self.physics.bodies.len() * 7);
        for (_, body) in self.physics.bodies.iter() {
            let p = body.position();
            bits.extend(p.translation.to_array().map(f32::to_bits));
            bits.extend(p.rotation.to_array().map(f32::to_bits));
        }
        bits
    }

    fn record_fault(&mut self, reason: String) -> SimError {
        let fault = SimError::Fault {
            time_s: self.time(),
            reason,
        };
        self.fault = Some(fault.clone());
        fault
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("time_s", &self.time())
            .field("steps", &self.steps)
            .field("bodies", &self.physics.bodies.len())
            .field("colliders", &self.physics.colliders.len())
            .field("fault", &self.fault)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::prelude::{ColliderBuilder, RigidBodyBuilder, Vector};

    #[test]
    fn a_falling_ball_lands_on_the_table() {
        let mut world = World::new(&PhysicsConfig::default()).unwrap();
        let physics = world.physics_mut();
        let table = physics.bodies.insert(RigidBodyBuilder::fixed());
        let collider = ColliderBuilder::cuboid(0.5, 0.5, 0.05)
            .collision_groups(groups::TABLE)
            .build();
        physics
            .colliders
            .insert_with_parent(collider, table, &mut physics.bodies);
        let ball = physics
            .bodies
            .insert(RigidBodyBuilder::dynamic().translation(Vector::new(0.0, 0.0, 0.3)));
        let collider = ColliderBuilder::ball(0.03)
            .collision_groups(groups::OBJECT)
            .build();
        physics
            .colliders
            .insert_with_parent(collider, ball, &mut physics.bodies);
        for _ in 0..1000 {
            world.step().unwrap();
        }
        assert!((world.time() - 2.0).abs() < 1e-12);
        let z = world.physics().bodies[ball].translation().z;
        assert!((z - 0.08).abs() < 0.005, "ball rests at z = {z}");
    }

    #[test]
    fn groups_follow_the_table() {
        use groups::*;
        assert!(!ROBOT.test(ROBOT));
        assert!(!ROBOT.test(GRIPPER));
        assert!(ROBOT.test(OBJECT) && ROBOT.test(TABLE));
        assert!(GRIPPER.test(OBJECT) && GRIPPER.test(TABLE) && !GRIPPER.test(GRIPPER));
        assert!(OBJECT.test(OBJECT) && !TABLE.test(TABLE));
    }

    #[test]
    fn a_phase_step_runs_once_and_only_when_configured() {
        let defaults = PhysicsConfig {
            held_substeps: 2,
            held_pgs_iterations: 4,
            ..PhysicsConfig::default()
        };
        let mut world = World::new(&defaults).unwrap();
        world.set_next_phase(StepPhase::FreeAir);
        world.step().unwrap();
        assert_eq!(
            world.physics().integration_parameters.num_solver_iterations,
            defaults.free_air_substeps
        );
        world.set_next_phase(StepPhase::Held);
        world.step().unwrap();
        let p = &world.physics().integration_parameters;
        assert_eq!(
            (p.num_solver_iterations, p.num_internal_pgs_iterations),
            (defaults.held_substeps, defaults.held_pgs_iterations)
        );
        world.step().unwrap();
        assert_eq!(world.phase_steps(), [1, 1, 1]);
        let p = &world.physics().integration_parameters;
        assert_eq!(p.num_solver_iterations, defaults.substeps);
        let off = PhysicsConfig {
            free_air_substeps: 0,
            held_substeps: 0,
            ..PhysicsConfig::default()
        };
        let mut world = World::new(&off).unwrap();
        world.set_next_phase(StepPhase::FreeAir);
        world.step().unwrap();
        world.set_next_phase(StepPhase::Held);
        world.step().unwrap();
        assert_eq!(world.phase_steps(), [2, 0, 0]);
    }

    #[test]
    fn an_explosion_is_a_fault_and_stops_the_world() {
        let mut world = World::new(&PhysicsConfig::default()).unwrap();
        let physics = world.physics_mut();
        physics
            .bodies
            .insert(RigidBodyBuilder::dynamic().linvel(Vector::new(1000.0, 0.0, 0.0)));
        let e = world.step().unwrap_err();
        assert!(matches!(e, SimError::Fault { .. }), "{e}");
        assert!(world.step().is_err());
        let panicked = World::new(&PhysicsConfig::default())
            .unwrap()
            .guarded("test", |_| panic!("boom"))
            .unwrap_err();
        assert!(panicked.to_string().contains("boom"));
    }
}
