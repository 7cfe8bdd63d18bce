//! The gripper on a fixed mount above the table, as a device on a bench: what a Modbus client
//! drives when it talks to the simulated gripper.
//!
//! The hand is the floating gripper of [`GripperBody::build_floating`] held still (its palm
//! drives keep their build pose), top-down over the world's x = y = 0, with a table whose top
//! is the z = 0 plane and, optionally, one object resting under the palm with its grasp width
//! across the fingers. The palm is mounted where the scripted grasp starts its close
//! ([`GraspHeights::palm_open`]): the open fingertips hang into the object's lower half, so that
//! the closing fingers meet its sides through real contacts. Without an object the fingertips
//! hang [`EMPTY_CLEARANCE`] above the table.
//!
//! The controller starts as the device does after power-on: in reset, fingers open. A client
//! activates it (rACT), waits for gIMC = 3 and then commands go-to requests; every
//! [`GripperRig::step`] runs one control step (contacts in, joint commands out) and one physics
//! step.

use nalgebra::{Isometry3, Vector3};

use super::grasp::GraspHeights;
use super::gripper_body::top_down_rotation;
use super::scene::resting_pose;
use super::{GripperBody, GripperBodyConfig, PhalanxContacts, PhysicsConfig, SimError};
use super::{SimObject, Table, World};
use crate::gripper::{Gripper, GripperCommand, GripperModel, GripperOutputs, GripperStatus};
use crate::objects::ObjectModel;

/// Height of the open fingertips above the table when no object is on it, m.
pub const EMPTY_CLEARANCE: f64 = 0.10;
/// Edge lengths of the table (x, y, thickness), m.
const TABLE_SIZE: [f64; 3] = [1.0, 1.0, 0.05];

/// Names of the rig's joints in [`GripperRig::joint_positions`] order: the three phalanx
/// joints of fingers A, B and C, then the scissor joints of B and C.
pub const JOINT_NAMES: [&str; 11] = [
    "finger_a_joint_1",
    "finger_a_joint_2",
    "finger_a_joint_3",
    "finger_b_joint_1",
    "finger_b_joint_2",
    "finger_b_joint_3",
    "finger_c_joint_1",
    "finger_c_joint_2",
    "finger_c_joint_3",
    "scissor_b",
    "scissor_c",
];

/// What a rig is built from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RigConfig {
    /// Physics parameters (timestep, solver).
    pub physics: PhysicsConfig,
    /// Gripper physics parameters (motor gains, contact threshold, pad friction).
    pub body: GripperBodyConfig,
    /// The device model (activation time, speeds, currents).
    pub model: GripperModel,
}

/// The gripper on its mount, the table and the object (module docs).
pub struct GripperRig {
    world: World,
    body: GripperBody,
    gripper: Gripper,
    object: Option<SimObject>,
    palm_pose: Isometry3<f64>,
    outputs: Option<GripperOutputs>,
    contacts: PhalanxContacts,
}

impl std::fmt::Debug for GripperRig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GripperRig")
            .field("world", &self.world)
            .field("object", &self.object.as_ref().map(|o| o.name.as_str()))
            .field("status", &self.gripper.status())
            .finish_non_exhaustive()
    }
}

impl GripperRig {
    /// The rig of `config` with `object` (if any) resting under the palm.
    pub fn new(config: &RigConfig, object: Option<&ObjectModel>) -> Result<Self, SimError> {
        let mut world = World::new(&config.physics)?;
        let table = Table::add(&mut world, [0.0, 0.0], TABLE_SIZE, 0.0)?;
        let (object, palm_z) = match object {
            Some(model) => {
                let pose = resting_pose(model, [0.0, 0.0], table.top_z);
                let object = SimObject::add(&mut world, model, &pose)?;
                let heights = GraspHeights::over(table.top_z, table.top_z + model.height());
                (Some(object), heights.palm_open())
            }
            None => {
                let heights = GraspHeights {
                    table_z: table.top_z,
                    clearance: EMPTY_CLEARANCE,
                    palm_floor: f64::NEG_INFINITY,
                };
                (None, heights.palm_open())
            }
        };
        let palm_pose =
            Isometry3::from_parts(Vector3::new(0.0, 0.0, palm_z).into(), top_down_rotation());
        let body = GripperBody::build_floating(&mut world, &palm_pose, &config.body)?;
        Ok(GripperRig {
            world,
            body,
            gripper: Gripper::new(config.model.clone()),
            object,
            palm_pose,
            outputs: None,
            contacts: PhalanxContacts::default(),
        })
    }

    /// Writes a command block; it takes effect at the next [`GripperRig::step`].
    pub fn command(&mut self, command: &GripperCommand) {
        self.gripper.command(command);
    }

    /// One control step and one physics step. After a fault the world refuses to step
    /// ([`World::step`]) and so does the rig.
    pub fn step(&mut self) -> Result<&GripperOutputs, SimError> {
        let (outputs, contacts) = self.body.control(&mut self.world, &mut self.gripper)?;
        self.world.step()?;
        self.contacts = contacts;
        Ok(self.outputs.insert(outputs))
    }

    /// The status block as of the last step.
    pub fn status(&self) -> GripperStatus {
        self.gripper.status()
    }

    /// The controller.
    pub fn gripper(&self) -> &Gripper {
        &self.gripper
    }

    /// The controller's outputs of the last step (`None` before the first).
    pub fn outputs(&self) -> Option<&GripperOutputs> {
        self.outputs.as_ref()
    }

    /// The phalanx contact forces and flags the last step's control read.
    pub fn contacts(&self) -> &PhalanxContacts {
        &self.contacts
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.world.time()
    }

    /// The physics timestep, s.
    pub fn timestep(&self) -> f64 {
        self.world.config().timestep_s
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The gripper's bodies.
    pub fn body(&self) -> &GripperBody {
        &self.body
    }

    /// The object, if the rig has one.
    pub fn object(&self) -> Option<&SimObject> {
        self.object.as_ref()
    }

    /// The pose the palm is mounted at (world frame).
    pub fn palm_mount(&self) -> Isometry3<f64> {
        self.palm_pose
    }

    /// Simulated joint positions in [`JOINT_NAMES`] order, radians.
    pub fn joint_positions(&self) -> Result<[f64; 11], SimError> {
        let fingers = self.body.joint_angles(&self.world)?;
        let scissor = self.body.scissor_angles(&self.world)?;
        let mut out = [0.0; 11];
        for (slot, value) in out
            .iter_mut()
            .zip(fingers.iter().flatten().chain(scissor.iter()))
        {
            *slot = *value;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gripper::{GripMode, InitStatus, ObjectDetection};
    use crate::objects::builtin_objects;

    fn cube() -> ObjectModel {
        let spec = builtin_objects()
            .into_iter()
            .find(|s| s.name == "cube_60")
            .expect("cube_60 is built in");
        spec.build(None).expect("cube_60 builds")
    }

    fn run(rig: &mut GripperRig, seconds: f64) {
        let steps = (seconds / rig.timestep()).round() as usize;
        for _ in 0..steps {
            rig.step().expect("the rig steps");
        }
    }

    #[test]
    fn a_client_activates_and_closes_on_the_cube() {
        let config = RigConfig {
            model: GripperModel {
                activation_time: 0.2,
                ..GripperModel::default()
            },
            ..RigConfig::default()
        };
        let mut rig = GripperRig::new(&config, Some(&cube())).expect("rig");
        assert!(!rig.status().activated);
        rig.command(&GripperCommand {
            activate: true,
            ..GripperCommand::default()
        });
        run(&mut rig, 0.5);
        assert_eq!(rig.status().init, InitStatus::Done);
        rig.command(&GripperCommand::go(GripMode::Basic, 255, 255, 128));
        run(&mut rig, 3.0);
        let status = rig.status();
        assert_eq!(
            status.detection,
            [ObjectDetection::ContactClosing; 3],
            "{status:?}"
        );
        let positions = rig.joint_positions().expect("joints");
        assert!(positions[..9].iter().all(|q| q.is_finite()));
        // Stopped on the cube, well short of the empty close's 255.
        assert!(
            status.fingers.iter().all(|f| f.position < 200),
            "{status:?}"
        );
    }
}
