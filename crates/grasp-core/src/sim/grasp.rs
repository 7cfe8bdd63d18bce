//! The scripted top-down grasp, one phase sequence for every hand that runs it: the task's
//! hand on the arm and the floating hand of the validation reports.
//!
//! 1. **Settle**: the hand waits above the object (the object comes to rest on the table).
//! 2. **Close**: the go-to command closes the fingers while the hand follows them down, so
//!    that the deepest fingertip stays [`GraspHeights::clearance`] above the table and the palm
//!    face never comes nearer than 5 mm to the object's top; the following stops at the first
//!    touch. The close ends when the fingers, having moved, stop (or at the timeout).
//! 3. **Squeeze**: the hand stays where it is commanded while the contacts settle.
//! 4. **Lift** and **hold**: the hand rises along a [`LiftProfile`] and holds still.
//!
//! How the hand is carried is the [`HandCarrier`]'s part (an arm tracks its targets by inverse
//! kinematics at a limited descent speed; a floating palm's drive is set to each target at
//! once), and what the caller measures along the way is its [`GraspWatch`]'s part (which may
//! end the routine after the squeeze or during the lift, once the outcome is decided).

use super::gripper_body::{FINGER_SPLAY_DEG, PHALANX_THICKNESS};
use super::{GripperBody, SimError, World};
use crate::gripper::model::{FINGER_BASE_A, PALM_TO_JOINT1, PHALANX_LENGTHS};
use crate::gripper::{Gripper, GripperCommand, GripperOutputs, MotionStatus};
use nalgebra::Vector3;

/// Palm y of the finger bases (the palm face, where the palm proximity sensor looks out), m.
pub const PALM_FACE_Y: f64 = FINGER_BASE_A[1];

/// Depth of the lowest finger point below the palm origin along the approach axis, m, for
/// model joint angles (the phalanx boxes' corners in the finger plane).
pub fn finger_depth(angles: [f64; 3]) -> f64 {
    let half = PHALANX_THICKNESS / 2.0;
    let mut heading = FINGER_SPLAY_DEG.to_radians();
    let mut y = PALM_FACE_Y + PALM_TO_JOINT1;
    let mut deepest = y;
    for (angle, length) in angles.iter().zip(PHALANX_LENGTHS) {
        // Heading measured from the approach axis, outwards positive; closing turns inwards.
        heading -= angle;
        let (s, c) = heading.sin_cos();
        y += length * c;
        // The deeper corner of the box's far end lies half a thickness across the centre line.
        deepest = deepest.max(y + half * s.abs());
    }
    deepest
}

/// The palm height that keeps the deepest fingertip of `out`'s current joint angles at the
/// height `clearance`, but the palm no lower than `palm_floor`: how the scripted grasps follow
/// the closing fingers down until the first touch.
pub fn palm_height_following(out: &GripperOutputs, clearance: f64, palm_floor: f64) -> f64 {
    let deepest = out
        .fingers
        .iter()
        .map(|f| finger_depth(f.angles))
        .fold(0.0, f64::max);
    (clearance + deepest).max(palm_floor)
}

/// Where a top-down grasp puts the hand, from the table top and the object's top (world z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspHeights {
    /// Height of the table top, m.
    pub table_z: f64,
    /// Height of the lowest finger point above the table during the close, m: into the
    /// object's lower half, at least 3 mm, at most 40 mm.
    pub clearance: f64,
    /// Lowest palm height, m: the palm face 5 mm above the object's top.
    pub palm_floor: f64,
}

impl GraspHeights {
    /// The heights over an object whose top is at `object_top` on a table at `table_z`.
    pub fn over(table_z: f64, object_top: f64) -> Self {
        let height = (object_top - table_z).max(0.0);
        GraspHeights {
            table_z,
            clearance: (0.5 * height - 0.01).clamp(0.003, 0.04),
            palm_floor: object_top + PALM_FACE_Y + 0.005,
        }
    }

    /// The palm height with the fingers open.
    pub fn palm_open(&self) -> f64 {
        (self.table_z + self.clearance + finger_depth([0.0; 3])).max(self.palm_floor)
    }

    /// The palm height that follows the fingers of `out` (see [`palm_height_following`]).
    pub fn palm_following(&self, out: &GripperOutputs) -> f64 {
        palm_height_following(out, self.table_z + self.clearance, self.palm_floor)
    }
}

/// How the hand rises after the squeeze. The task and the hold report ramp the same lift by
/// different arithmetic; both are kept, as each decides its results to the last bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LiftProfile {
    /// `travel` in `lift_steps` equal fractions (the last reaching it exactly), then
    /// `hold_steps` in place; `speed` is the nominal lift speed reported to the carrier.
    Stepped {
        /// Lift height, m.
        travel: f64,
        /// Lift speed, m/s.
        speed: f64,
        /// Physics steps of the lift.
        lift_steps: usize,
        /// Physics steps of the hold.
        hold_steps: usize,
    },
    /// At `speed` for `height / speed` (the rise by the elapsed time), then at `height`, for
    /// `steps` physics steps of `dt` in all.
    Timed {
        /// Lift height, m.
        height: f64,
        /// Lift speed, m/s.
        speed: f64,
        /// Physics steps of lift and hold together.
        steps: usize,
        /// Physics timestep, s.
        dt: f64,
    },
}

/// One physics step of the lift or the hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftStep {
    /// Index of the step from the start of the lift.
    pub index: usize,
    /// Commanded rise above where the lift began, m.
    pub rise: f64,
    /// Commanded vertical speed, m/s (0 in the hold).
    pub speed: f64,
    /// Whether the lift is over and the hand holds.
    pub holding: bool,
}

impl LiftProfile {
    /// Physics steps of lift and hold together.
    pub fn steps(&self) -> usize {
        match *self {
            LiftProfile::Stepped {
                lift_steps,
                hold_steps,
                ..
            } => lift_steps + hold_steps,
            LiftProfile::Timed { steps, .. } => steps,
        }
    }

    /// Step `index` of the profile.
    pub fn step(&self, index: usize) -> LiftStep {
        match *self {
            LiftProfile::Stepped {
                travel,
                speed,
                lift_steps,
                ..
            } => {
                let holding = index >= lift_steps;
                LiftStep {
                    index,
                    rise: travel * ((index + 1).min(lift_steps) as f64 / lift_steps.max(1) as f64),
                    speed: if holding { 0.0 } else { speed },
                    holding,
                }
            }
            LiftProfile::Timed {
                height, speed, dt, ..
            } => {
                let t = (index + 1) as f64 * dt;
                let lift_time = height / speed.max(1e-6);
                if t < lift_time {
                    LiftStep {
                        index,
                        rise: speed * t,
                        speed,
                        holding: false,
                    }
                } else {
                    LiftStep {
                        index,
                        rise: height,
                        speed: 0.0,
                        holding: true,
                    }
                }
            }
        }
    }
}

/// The phases of one grasp: the close command and how long each phase lasts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspPlan {
    /// The go-to command that closes the hand.
    pub close: GripperCommand,
    /// Physics steps the hand waits before the close.
    pub settle_steps: usize,
    /// Longest close, physics steps.
    pub close_steps: usize,
    /// Physics steps of the squeeze.
    pub squeeze_steps: usize,
    /// The lift and the hold.
    pub lift: LiftProfile,
}

/// How the hand is carried through a grasp. Every step method runs one physics step (the
/// hand's controller included) and returns the controller's outputs.
pub trait HandCarrier {
    /// What a step can fail with.
    type Error;
    /// Sends a command block to the hand's controller.
    fn command(&mut self, command: &GripperCommand);
    /// Sets the palm height (world z, m) the hand is carried towards.
    fn aim(&mut self, palm_z: f64);
    /// Makes the hand stay at the height it is commanded to now (where a carrier reaches its
    /// aim gradually, short of the aim).
    fn stop(&mut self);
    /// One physics step towards the aim.
    fn step(&mut self) -> Result<GripperOutputs, Self::Error>;
    /// Marks the commanded height as the base of the lift.
    fn begin_lift(&mut self);
    /// One physics step with the hand `rise` above the lift's base, rising at `speed`.
    fn lift(&mut self, rise: f64, speed: f64) -> Result<GripperOutputs, Self::Error>;
}

/// What the caller of a grasp measures along the way.
pub trait GraspWatch<H: HandCarrier> {
    /// After the squeeze: whether to go on to the lift.
    fn squeezed(&mut self, hand: &mut H) -> Result<bool, H::Error>;
    /// After each step of the lift or the hold: whether the outcome is decided (the routine
    /// ends there).
    fn lifted(&mut self, hand: &mut H, step: &LiftStep) -> Result<bool, H::Error>;
}

/// What a grasp did.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspRun {
    /// Physics steps from the close command until the fingers, having moved, stopped (`None`:
    /// still moving at the timeout).
    pub closing_steps: Option<usize>,
    /// Physics steps run, all phases together.
    pub physics_steps: u64,
    /// Whether the lift ran (the watch may end the routine after the squeeze).
    pub lifted: bool,
    /// The controller's outputs of the last step of the lift or the hold.
    pub last_lift: Option<GripperOutputs>,
}

/// Runs the grasp of `plan` with `hand` over an object at `heights` (module docs).
pub fn run_grasp<H: HandCarrier, W: GraspWatch<H>>(
    hand: &mut H,
    plan: &GraspPlan,
    heights: &GraspHeights,
    watch: &mut W,
) -> Result<GraspRun, H::Error> {
    let mut run = GraspRun {
        closing_steps: None,
        physics_steps: 0,
        lifted: false,
        last_lift: None,
    };
    hand.aim(heights.palm_open());
    for _ in 0..plan.settle_steps {
        hand.step()?;
        run.physics_steps += 1;
    }
    hand.command(&plan.close);
    let mut touched = false;
    // The status may read "stopped" before the go-to takes effect; only a stop after motion
    // ends the close.
    let mut was_moving = false;
    for i in 0..plan.close_steps {
        let out = hand.step()?;
        run.physics_steps += 1;
        touched |= out
            .fingers
            .iter()
            .any(|f| f.latched_contacts.iter().any(|&c| c));
        if !touched {
            hand.aim(heights.palm_following(&out));
        }
        let moving = out.status.motion == MotionStatus::Moving;
        if was_moving && !moving {
            run.closing_steps = Some(i + 1);
            break;
        }
        was_moving |= moving;
    }
    hand.stop();
    for _ in 0..plan.squeeze_steps {
        hand.step()?;
        run.physics_steps += 1;
    }
    if !watch.squeezed(hand)? {
        return Ok(run);
    }
    run.lifted = true;
    hand.begin_lift();
    for i in 0..plan.lift.steps() {
        let step = plan.lift.step(i);
        let out = hand.lift(step.rise, step.speed)?;
        run.physics_steps += 1;
        run.last_lift = Some(out);
        if watch.lifted(hand, &step)? {
            break;
        }
    }
    Ok(run)
}

/// A floating hand (see [`GripperBody::build_floating`]) carried top-down over the world's
/// x = y = 0: its palm drive is set to each target at once.
pub struct FloatingHand {
    /// The world the hand is in.
    pub world: World,
    /// The hand's bodies.
    pub body: GripperBody,
    /// The hand's controller.
    pub gripper: Gripper,
    palm_z: f64,
    lift_base: f64,
}

impl FloatingHand {
    /// The hand of `body` in `world`, commanded to the palm height `palm_z`.
    pub fn new(world: World, body: GripperBody, gripper: Gripper, palm_z: f64) -> Self {
        FloatingHand {
            world,
            body,
            gripper,
            palm_z,
            lift_base: palm_z,
        }
    }

    /// One physics step with the palm driven to height `z` at vertical speed `vz`.
    fn step_at(&mut self, z: f64, vz: f64) -> Result<GripperOutputs, SimError> {
        self.body.set_palm_target(
            &mut self.world,
            &Vector3::new(0.0, 0.0, z),
            &Vector3::new(0.0, 0.0, vz),
        )?;
        let (out, _) = self.body.control(&mut self.world, &mut self.gripper)?;
        self.world.step()?;
        Ok(out)
    }
}

impl HandCarrier for FloatingHand {
    type Error = SimError;

    fn command(&mut self, command: &GripperCommand) {
        self.gripper.command(command);
    }

    fn aim(&mut self, palm_z: f64) {
        self.palm_z = palm_z;
    }

    fn stop(&mut self) {
        // The drive's target is the aim already.
    }

    fn step(&mut self) -> Result<GripperOutputs, SimError> {
        self.step_at(self.palm_z, 0.0)
    }

    fn begin_lift(&mut self) {
        self.lift_base = self.palm_z;
    }

    fn lift(&mut self, rise: f64, speed: f64) -> Result<GripperOutputs, SimError> {
        self.step_at(self.lift_base + rise, speed)
    }
}
