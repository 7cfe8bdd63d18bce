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
//! Once the object is at rest in the hand ([`QuasiStatic`]), the squeeze ends, the middle of
//! the lift is left out and the hold ends as soon as its verdict is known (the watch's
//! decision): the physics would only carry a quasi-static state on.
//!
//! How the hand is carried is the [`HandCarrier`]'s part (an arm tracks its targets by inverse
//! kinematics at a limited descent speed; a floating palm's drive is set to each target at
//! once), and what the caller measures along the way is its [`GraspWatch`]'s part (which may
//! end the routine after the squeeze or during the lift, once the outcome is decided).

use super::gripper_body::{FINGER_SPLAY_DEG, PHALANX_THICKNESS};
use super::{GripperBody, SimError, SimObject, StepPhase, World};
use crate::gripper::model::{FINGER_BASE_A, PALM_TO_JOINT1, PHALANX_LENGTHS};
use crate::gripper::{Gripper, GripperCommand, GripperOutputs, MotionStatus};
use nalgebra::{Point3, Vector3};
use rapier3d::prelude::ColliderHandle;
use serde::{Deserialize, Serialize};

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

    /// Physics steps of the lift alone (the first hold step's index).
    pub fn lift_steps(&self) -> usize {
        match *self {
            LiftProfile::Stepped { lift_steps, .. } => lift_steps,
            LiftProfile::Timed { steps, .. } => {
                (0..steps).find(|&i| self.step(i).holding).unwrap_or(steps)
            }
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
    /// Physics timestep, s.
    pub dt: f64,
    /// When the squeeze and the lift may leave out steps, the object at rest in the hand
    /// (the hold's early end is the watch's decision, with the same settings).
    pub quasi_static: QuasiStatic,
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
    /// One physics step with the hand `rise` above the lift's base, rising at `speed`, with
    /// the world's solver settings of the lift and the hold ([`StepPhase::Held`]; the
    /// gripper's free-air settings where nothing is near it).
    fn lift(&mut self, rise: f64, speed: f64) -> Result<GripperOutputs, Self::Error>;
    /// Moves the hand, and the object it holds, up without stepping the physics until the
    /// hand stands `rise` above the lift's base, every velocity kept: what the constant-speed
    /// lift would do to an object at rest in the hand that touches nothing else (the physics
    /// does not change under a translation). Returns whether the carrier did it (a carrier
    /// that cannot returns false and the lift runs every step).
    fn skip_lift(&mut self, rise: f64) -> Result<bool, Self::Error>;
}

/// The object in the hand, as the watch sees it: what the routine's shortcuts look at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectInHand {
    /// The object's centre of mass in the palm frame, m.
    pub com_in_palm: Point3<f64>,
    /// Whether the object touches nothing but the hand.
    pub hand_only: bool,
}

/// What the caller of a grasp measures along the way.
pub trait GraspWatch<H: HandCarrier> {
    /// After the squeeze: whether to go on to the lift.
    fn squeezed(&mut self, hand: &mut H) -> Result<bool, H::Error>;
    /// After each step of the lift or the hold: whether the outcome is decided (the routine
    /// ends there).
    fn lifted(&mut self, hand: &mut H, step: &LiftStep) -> Result<bool, H::Error>;
    /// Where the object is in the hand after the last step (`None`: the watch does not say,
    /// and the squeeze and the lift run every step).
    fn object_in_hand(&mut self, hand: &mut H) -> Result<Option<ObjectInHand>, H::Error>;
    /// The lift has left out steps over which the object could have drifted in the hand by
    /// up to `drift` (m, the measured drift speed times the time left out, times the
    /// settings' safety factor): a watch whose verdict depends on the object's place in the
    /// hand counts it against the object.
    fn lift_skipped(&mut self, drift: f64);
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
    /// Squeeze steps left out, the object at rest in the hand.
    pub squeeze_skipped: usize,
    /// Lift steps left out, the object riding at rest in the hand.
    pub lift_skipped: usize,
}

/// Whether `object` touches nothing but the hand of `body` and the hand nothing but the
/// object (by the active contacts of the last step): the hand carries the object clear of
/// everything else.
pub fn held_clear(world: &World, body: &GripperBody, object: &SimObject) -> bool {
    let physics = world.physics();
    let active_with = |c: ColliderHandle, ok: &dyn Fn(ColliderHandle) -> bool| {
        physics.narrow_phase.contact_pairs_with(c).all(|pair| {
            let other = if pair.collider1 == c {
                pair.collider2
            } else {
                pair.collider1
            };
            ok(other) || !pair.has_any_active_contact()
        })
    };
    let object_ok = object
        .colliders
        .iter()
        .all(|&c| active_with(c, &|o| body.is_own_collider(o)));
    let hand_ok = std::iter::once(body.palm_collider())
        .chain(body.phalanx_colliders().iter().flatten().copied())
        .all(|c| {
            active_with(c, &|o| {
                object.colliders.contains(&o) || body.is_own_collider(o)
            })
        });
    object_ok && hand_ok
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
        squeeze_skipped: 0,
        lift_skipped: 0,
    };
    let dt = plan.dt;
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
    // The squeeze is there for the contacts to settle: once the object has come to rest in
    // the still hand and every finger has stopped, its remaining steps would change nothing.
    let mut drift = HoldDrift::new(plan.quasi_static, dt);
    for i in 0..plan.squeeze_steps {
        let out = hand.step()?;
        run.physics_steps += 1;
        if let Some(o) = watch.object_in_hand(hand)? {
            drift.sample(o.com_in_palm);
            if out.status.motion != MotionStatus::Moving && drift.at_rest() {
                run.squeeze_skipped = plan.squeeze_steps - (i + 1);
                break;
            }
        }
    }
    if !watch.squeezed(hand)? {
        return Ok(run);
    }
    run.lifted = true;
    hand.begin_lift();
    // While the hand rises at constant speed with the object at rest in it and touching
    // nothing else, the physics is the same at every height: the middle of the lift is left
    // out, its start (the object leaving the table) and its end (the hand stopping) run.
    let mut drift = HoldDrift::new(plan.quasi_static, dt);
    let last_lift_step = plan.lift.lift_steps();
    let end_steps = ((plan.quasi_static.lift_end_s / dt).round() as usize).max(1);
    let mut i = 0;
    while i < plan.lift.steps() {
        let step = plan.lift.step(i);
        let out = hand.lift(step.rise, step.speed)?;
        run.physics_steps += 1;
        run.last_lift = Some(out);
        if watch.lifted(hand, &step)? {
            break;
        }
        i += 1;
        if step.holding || i + end_steps >= last_lift_step {
            continue;
        }
        if let Some(o) = watch.object_in_hand(hand)? {
            if !o.hand_only {
                drift = HoldDrift::new(plan.quasi_static, dt);
                continue;
            }
            drift.sample(o.com_in_palm);
            // Resume with the step that follows the last one left out.
            let resume = last_lift_step - end_steps;
            if let Some(drift) = drift.expected_drift((resume - i) as f64 * dt) {
                if hand.skip_lift(plan.lift.step(resume - 1).rise)? {
                    run.lift_skipped = resume - i;
                    watch.lift_skipped(drift);
                    i = resume;
                }
            }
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
        self.world.set_next_phase(StepPhase::Held);
        self.step_at(self.lift_base + rise, speed)
    }

    fn skip_lift(&mut self, _rise: f64) -> Result<bool, SimError> {
        // The palm rides on prismatic drives from a fixed anchor: no translation of the
        // multibody keeps its drives' state, so every lift step runs.
        Ok(false)
    }
}

/// When the grasp leaves out steps because the object is at rest in the hand (a
/// quasi-static state: the physics would only carry it on). The object's centre of mass in the
/// palm frame is sampled every step; over each window of `window_s` its largest distance from
/// where the window began is its drift, and the object is at rest once the drift of two
/// windows in a row stays below `max_drift_m_s` times the window. Then:
///
/// - the **squeeze** ends (every finger stopped): the contacts have settled;
/// - the **lift**, while the object touches nothing but the hand, jumps to `lift_end_s` before
///   its end (a translation at constant speed changes nothing in the physics; the hand's stop
///   is simulated), and the drift the object could have had over the steps left out (its
///   drift speed times their time, times `safety`) is counted against it;
/// - the **hold** ends once the faster of the two windows' drift speeds, times `safety`,
///   carried on over the rest of the hold leaves the watch's verdict unchanged.
///
/// The comparison against the full simulation is in `tests/rust/task.rs` and
/// `tests/rust/sim_hold.rs`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuasiStatic {
    /// Whether steps may be left out (false: every step of the script runs).
    pub enabled: bool,
    /// Length of a drift window, s.
    pub window_s: f64,
    /// Drift speed below which the object counts as at rest, m/s.
    pub max_drift_m_s: f64,
    /// Factor on the measured drift speed when it is extrapolated.
    pub safety: f64,
    /// Time before the end of the lift from which every lift step runs, s.
    pub lift_end_s: f64,
}

impl Default for QuasiStatic {
    fn default() -> Self {
        QuasiStatic {
            enabled: true,
            window_s: 0.1,
            max_drift_m_s: 0.002,
            safety: 3.0,
            lift_end_s: 0.05,
        }
    }
}

impl QuasiStatic {
    /// Checks every field; the error names the field, its value and the allowed range.
    pub fn validate(&self, prefix: &str) -> Result<(), SimError> {
        for (name, value, lo, hi) in [
            ("window_s", self.window_s, 1e-3, 10.0),
            ("max_drift_m_s", self.max_drift_m_s, 0.0, 1.0),
            ("safety", self.safety, 1.0, 1e3),
            ("lift_end_s", self.lift_end_s, 0.0, 10.0),
        ] {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(SimError::invalid(
                    format!("{prefix}.{name}"),
                    value,
                    format!("[{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

/// The drift of the object in the hand, window by window (see [`QuasiStatic`]).
#[derive(Debug, Clone)]
pub struct HoldDrift {
    settings: QuasiStatic,
    window_steps: usize,
    /// Length of a window, s (whole steps).
    window: f64,
    /// Where the current window began, and its step count so far.
    start: Option<Point3<f64>>,
    steps: usize,
    /// Largest distance from `start` in the current window, m.
    current: f64,
    /// Drift of the last two complete windows, m (newest last).
    last: [Option<f64>; 2],
}

impl HoldDrift {
    /// A tracker for holds at timestep `dt`.
    pub fn new(settings: QuasiStatic, dt: f64) -> Self {
        let window_steps = ((settings.window_s / dt).round() as usize).max(1);
        HoldDrift {
            settings,
            window_steps,
            window: window_steps as f64 * dt,
            start: None,
            steps: 0,
            current: 0.0,
            last: [None; 2],
        }
    }

    /// Adds a sample of the object's centre of mass in the palm frame (one per step).
    pub fn sample(&mut self, in_palm: Point3<f64>) {
        let start = *self.start.get_or_insert(in_palm);
        self.current = self.current.max((in_palm - start).norm());
        self.steps += 1;
        if self.steps >= self.window_steps {
            self.last = [self.last[1], Some(self.current)];
            self.start = Some(in_palm);
            self.steps = 0;
            self.current = 0.0;
        }
    }

    /// Whether the object is at rest in the hand (and shortcuts are on).
    pub fn at_rest(&self) -> bool {
        self.drift_speed().is_some()
    }

    /// The faster of the last two windows' drift speeds, m/s, once the object is at rest
    /// (`None`: not at rest, fewer than two windows yet, or shortcuts off).
    pub fn drift_speed(&self) -> Option<f64> {
        let (Some(a), Some(b)) = (self.last[0], self.last[1]) else {
            return None;
        };
        let bound = self.settings.max_drift_m_s * self.window;
        (self.settings.enabled && a <= bound && b <= bound).then(|| a.max(b) / self.window)
    }

    /// The drift expected over `remaining_s` more seconds, m, once the object is at rest: the
    /// drift speed carried on, times the settings' safety factor (`None`: not at rest).
    pub fn expected_drift(&self, remaining_s: f64) -> Option<f64> {
        self.drift_speed()
            .map(|v| v * remaining_s.max(0.0) * self.settings.safety)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    /// A tracker fed `steps` samples moving at `speed` (m/s) along x.
    fn fed(settings: QuasiStatic, speed: f64, steps: usize) -> HoldDrift {
        let mut d = HoldDrift::new(settings, DT);
        for i in 0..steps {
            d.sample(Point3::new(speed * i as f64 * DT, 0.1, 0.0));
        }
        d
    }

    #[test]
    fn an_object_at_rest_for_two_windows_is_at_rest_and_its_drift_extrapolated() {
        let s = QuasiStatic::default();
        let window = (s.window_s / DT).round() as usize;
        // One window is not enough to judge.
        assert!(!fed(s, 0.0, window).at_rest());
        let still = fed(s, 0.0, 2 * window);
        assert!(still.at_rest());
        assert_eq!(still.expected_drift(1.0), Some(0.0));
        // Creeping below the limit: at rest, its creep carried on with the safety factor.
        let creep = fed(s, 0.5 * s.max_drift_m_s, 2 * window);
        let expected = creep.expected_drift(2.0).unwrap();
        let carried = 0.5 * s.max_drift_m_s * 2.0 * s.safety;
        assert!((expected - carried).abs() < 1e-9, "{expected} vs {carried}");
        // Faster than the limit: not at rest; nor with the shortcuts off.
        assert!(!fed(s, 2.0 * s.max_drift_m_s, 4 * window).at_rest());
        let off = QuasiStatic {
            enabled: false,
            ..s
        };
        assert!(fed(off, 0.0, 4 * window).expected_drift(1.0).is_none());
    }

    #[test]
    fn a_jump_inside_a_window_counts_as_drift() {
        let s = QuasiStatic::default();
        let window = (s.window_s / DT).round() as usize;
        let mut d = HoldDrift::new(s, DT);
        for i in 0..2 * window {
            // Away and back within the second window: the ends agree, the drift does not.
            let x = if i == window + window / 2 { 0.01 } else { 0.0 };
            d.sample(Point3::new(x, 0.0, 0.0));
        }
        assert!(!d.at_rest());
    }

    #[test]
    fn quasi_static_settings_name_the_bad_field() {
        let bad = QuasiStatic {
            window_s: 0.0,
            ..QuasiStatic::default()
        };
        let e = bad.validate("grasp.quasi_static").unwrap_err().to_string();
        assert!(
            e.contains("grasp.quasi_static.window_s") && e.contains("0"),
            "{e}"
        );
        let bad = QuasiStatic {
            safety: f64::NAN,
            ..QuasiStatic::default()
        };
        assert!(bad
            .validate("q")
            .unwrap_err()
            .to_string()
            .contains("q.safety"));
        QuasiStatic::default().validate("q").unwrap();
    }

    #[test]
    fn lift_steps_are_where_the_hold_begins() {
        let stepped = LiftProfile::Stepped {
            travel: 0.15,
            speed: 0.2,
            lift_steps: 375,
            hold_steps: 1000,
        };
        assert_eq!(stepped.lift_steps(), 375);
        assert!(!stepped.step(374).holding && stepped.step(375).holding);
        let timed = LiftProfile::Timed {
            height: 0.2,
            speed: 0.1,
            steps: 2000,
            dt: DT,
        };
        let first_hold = timed.lift_steps();
        assert!(!timed.step(first_hold - 1).holding && timed.step(first_hold).holding);
        assert!(
            (first_hold as f64 * DT - 2.0).abs() < 2.0 * DT,
            "{first_hold}"
        );
    }
}
