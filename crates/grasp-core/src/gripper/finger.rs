//! One finger: the closing state machine of SPEC section 3 and thesis Fig. 4.10.
//!
//! A single motor drives the three links of a finger through an underactuated linkage. The
//! model follows the motor position `g` (a continuous value in counts, 0 open to 255 closed):
//! the motor turns at the speed the speed byte sets, and the linkage distributes its travel to
//! the links stage by stage.
//!
//! | stage | links moving (per motor count) | ends by |
//! | --- | --- | --- |
//! | [`FingerState::Links1And3`] | theta1 `+V1`, theta3 `-V1` | L3 (link 3 lower stop), C1, C2, C3 |
//! | [`FingerState::Link1`] | theta1 `+V1` | L1, C1, C2, C3 |
//! | [`FingerState::Link2`] | theta2 `+V2` | L2, C2, C3 |
//! | [`FingerState::Overtravel`] | none (no object, link 2 at its limit) | C1/C2, C3 |
//! | [`FingerState::Link3`] | theta3 `+V3` | C3, L4 (link 3 upper limit) |
//!
//! A contact on link k (Ck) stops link k and keeps the links nearer the palm where they are;
//! the next stage moves the links beyond k. C3 (the fingertip link) ends all motion: the
//! finger holds the object ([`FingerState::Holding`]). Without any contact the stages give
//! exactly the empty-closing curve of eq. 4.4.4 (L3 at g = 110, L1 at 140, L2 at 240).
//!
//! The finger records the motor positions where its stages changed; opening runs back along
//! that recorded path, which is what the linkage does when the motor reverses, and a later
//! close from part way resumes the stage recorded there.
//!
//! Contact flags are level signals supplied by the caller each step (for example a force
//! threshold on each phalanx); they take effect at the start of the step.

use serde::{Deserialize, Serialize};

use super::model::{
    grip_force, GripperModel, JOINT_RANGES, LINK1_DEG_PER_COUNT, LINK2_DEG_PER_COUNT,
    LINK3_DEG_PER_COUNT, LINK3_STOP_DEG, MOTOR_MAX,
};
use super::registers::ObjectDetection;

/// Motor positions closer than this (counts) are the same position.
const EPS: f64 = 1e-9;

/// State of one finger's closing state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FingerState {
    /// Fully open (motor at 0) and at rest.
    Open,
    /// Closing: links 1 and 3 move at the same speed in opposite directions.
    Links1And3,
    /// Closing: link 1 alone, link 3 at its lower stop.
    Link1,
    /// Closing: link 2, link 1 at its limit or on the object.
    Link2,
    /// Closing without an object after link 2 reached its limit: no link moves while the motor
    /// runs out its travel (the end of the eq. 4.4.4 curve, g from 240 to 255).
    Overtravel,
    /// Closing: link 3, links 1 and 2 stopped.
    Link3,
    /// At rest at the requested motor position (gDT = 3).
    AtPosition,
    /// Stopped on an object while closing; the motor applies the holding torque (gDT = 2).
    Holding,
    /// Opening back along the recorded closing path.
    Opening,
    /// Stopped by a contact while opening (gDT = 1).
    OpeningBlocked,
}

impl FingerState {
    /// Every state.
    pub const ALL: [FingerState; 10] = [
        FingerState::Open,
        FingerState::Links1And3,
        FingerState::Link1,
        FingerState::Link2,
        FingerState::Overtravel,
        FingerState::Link3,
        FingerState::AtPosition,
        FingerState::Holding,
        FingerState::Opening,
        FingerState::OpeningBlocked,
    ];

    /// Whether this is one of the closing stages.
    pub fn is_closing(self) -> bool {
        matches!(
            self,
            FingerState::Links1And3
                | FingerState::Link1
                | FingerState::Link2
                | FingerState::Overtravel
                | FingerState::Link3
        )
    }

    /// Whether the motor is turning.
    pub fn is_moving(self) -> bool {
        self.is_closing() || self == FingerState::Opening
    }

    /// Whether the finger stopped before its requested position (gSTA counts these).
    pub fn stopped_early(self) -> bool {
        matches!(self, FingerState::Holding | FingerState::OpeningBlocked)
    }

    /// The object-detection status (gDT) the device reports in this state.
    pub fn detection(self) -> ObjectDetection {
        match self {
            FingerState::OpeningBlocked => ObjectDetection::ContactOpening,
            FingerState::Holding => ObjectDetection::ContactClosing,
            FingerState::Open | FingerState::AtPosition => ObjectDetection::AtRequest,
            _ => ObjectDetection::Moving,
        }
    }

    /// Order of the closing stages; the stage sequence only ever moves forward.
    fn stage_rank(self) -> u8 {
        match self {
            FingerState::Links1And3 => 0,
            FingerState::Link1 => 1,
            FingerState::Link2 => 2,
            FingerState::Overtravel => 3,
            FingerState::Link3 => 4,
            _ => 5,
        }
    }
}

/// What made a finger change state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TransitionCause {
    /// A position request above the motor position.
    CloseRequest,
    /// A position request below the motor position.
    OpenRequest,
    /// The motor reached the requested position.
    ReachedRequest,
    /// The go-to bit was cleared (or the gripper reset): motion stops where it is.
    Halt,
    /// L3: link 3 reached its lower stop.
    Link3LowerStop,
    /// L1: link 1 reached its upper limit.
    Link1Limit,
    /// L2: link 2 reached its upper limit.
    Link2Limit,
    /// L4: link 3 reached its upper limit.
    Link3UpperLimit,
    /// C1: contact on link 1 while closing.
    Contact1,
    /// C2: contact on link 2 while closing.
    Contact2,
    /// C3: contact on link 3 while closing.
    Contact3,
    /// A new contact while opening.
    ContactWhileOpening,
}

/// One state change of a finger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// State before.
    pub from: FingerState,
    /// State after.
    pub to: FingerState,
    /// Why.
    pub cause: TransitionCause,
    /// Motor position where it happened, counts.
    pub motor: f64,
}

/// What drives a finger during one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct FingerInput {
    /// Whether to move towards the requested position (rGTO, activation, release); when false
    /// the finger stops where it is and keeps its torque.
    pub go: bool,
    /// Requested motor position byte.
    pub position: u8,
    /// Speed byte.
    pub speed: u8,
    /// Force byte.
    pub force: u8,
    /// Contact flags of links 1, 2, 3 (proximal, middle, distal).
    pub contacts: [bool; 3],
}

/// What a physics joint motor of one finger joint should do.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointCommand {
    /// Position target, radians. For a link pressed on an object this is the joint's limit in
    /// the closing direction, so that a position motor capped at `max_torque` squeezes with
    /// exactly that torque.
    pub target: f64,
    /// Angular velocity the model moved the joint at during the step, rad/s (for velocity
    /// control or feed-forward).
    pub velocity: f64,
    /// Largest torque the joint motor may apply, N m: grip force times lever arm.
    pub max_torque: f64,
}

/// A finger's outputs after a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FingerOutput {
    /// State after the step.
    pub state: FingerState,
    /// Model joint angles theta1..3, radians (links stopped by contact stay at the contact).
    pub angles: [f64; 3],
    /// Joint motor commands for the three joints.
    pub joints: [JointCommand; 3],
    /// Motor position, counts (continuous).
    pub motor: f64,
    /// gPO: motor position byte.
    pub position_byte: u8,
    /// gCU: current estimate, about 10 mA per count.
    pub current_byte: u8,
    /// gDT: object-detection status.
    pub detection: ObjectDetection,
    /// Contacts latched while closing (links stopped by the object), links 1..3.
    pub latched_contacts: [bool; 3],
    /// State changes during the step, in order.
    pub transitions: Vec<Transition>,
}

/// A point of the recorded closing path: where a closing stage began.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct PathPoint {
    motor: f64,
    angles: [f64; 3],
    stage: FingerState,
}

const ORIGIN: PathPoint = PathPoint {
    motor: 0.0,
    angles: [0.0; 3],
    stage: FingerState::Links1And3,
};

/// One finger of the gripper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finger {
    state: FingerState,
    motor: f64,
    angles: [f64; 3],
    request: Option<u8>,
    latched: [bool; 3],
    /// Links in contact when opening began: a finger releasing an object starts out touching
    /// it, and those links do not block this opening. Not only until their contact clears:
    /// the contact force of a link leaving the object fades over several physics steps and
    /// crosses a force threshold back and forth on the way, which is no new obstacle.
    ignored_while_opening: [bool; 3],
    path: Vec<PathPoint>,
    speed: u8,
    force: u8,
}

impl Default for Finger {
    fn default() -> Self {
        Self::new()
    }
}

impl Finger {
    /// A finger fully open and at rest.
    pub fn new() -> Self {
        Finger {
            state: FingerState::Open,
            motor: 0.0,
            angles: [0.0; 3],
            request: None,
            latched: [false; 3],
            ignored_while_opening: [false; 3],
            path: vec![ORIGIN],
            speed: 0,
            force: 0,
        }
    }

    /// Current state.
    pub fn state(&self) -> FingerState {
        self.state
    }

    /// Model joint angles theta1..3, radians.
    pub fn angles(&self) -> [f64; 3] {
        self.angles
    }

    /// Motor position, counts.
    pub fn motor(&self) -> f64 {
        self.motor
    }

    /// Contacts latched while closing.
    pub fn latched_contacts(&self) -> [bool; 3] {
        self.latched
    }

    /// Advance the finger by `dt` seconds. A non-finite or negative `dt` is taken as 0.
    pub fn step(&mut self, model: &GripperModel, dt: f64, input: &FingerInput) -> FingerOutput {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let before = self.angles;
        let mut log = Vec::new();
        self.speed = input.speed;
        self.force = input.force;
        if input.go {
            let request = f64::from(input.position);
            self.react_to_request(input.position, request, input.contacts, &mut log);
            let travel = model.motor_rate(input.speed) * dt;
            if self.state.is_closing() {
                self.apply_closing_contacts(input.contacts, &mut log);
                self.advance_closing(request, travel, &mut log);
            } else if self.state == FingerState::Opening {
                self.advance_opening(request, travel, input.contacts, &mut log);
            }
        } else if self.state.is_moving() {
            self.set_state(FingerState::AtPosition, TransitionCause::Halt, &mut log);
        }
        self.output(model, dt, before, log)
    }

    fn set_state(&mut self, to: FingerState, cause: TransitionCause, log: &mut Vec<Transition>) {
        log.push(Transition {
            from: self.state,
            to,
            cause,
            motor: self.motor,
        });
        self.state = to;
    }

    /// Start, reverse or keep the motion for the requested position.
    fn react_to_request(
        &mut self,
        byte: u8,
        request: f64,
        contacts: [bool; 3],
        log: &mut Vec<Transition>,
    ) {
        let changed = self.request != Some(byte);
        self.request = Some(byte);
        let above = request > self.motor + EPS;
        let below = request < self.motor - EPS;
        match self.state {
            FingerState::Open | FingerState::AtPosition | FingerState::Opening => {
                if above {
                    self.start_closing(log);
                } else if below && self.state != FingerState::Opening {
                    self.start_opening(contacts, log);
                }
            }
            FingerState::OpeningBlocked => {
                if above {
                    self.start_closing(log);
                } else if below && changed {
                    // A new, different open request tries again past the blocking contact.
                    self.start_opening(contacts, log);
                }
            }
            // A finger on the object cannot close further; only opening releases it.
            FingerState::Holding if below => self.start_opening(contacts, log),
            _ if self.state.is_closing() && below => self.start_opening(contacts, log),
            _ => {}
        }
    }

    /// Resume closing at the stage recorded for the current motor position.
    fn start_closing(&mut self, log: &mut Vec<Transition>) {
        let motor = self.motor;
        self.path.retain(|p| p.motor <= motor + EPS);
        let stage = self
            .path
            .last()
            .map_or(FingerState::Links1And3, |p| p.stage);
        if self.path.is_empty() {
            self.path.push(ORIGIN);
        }
        self.record(stage);
        self.set_state(stage, TransitionCause::CloseRequest, log);
    }

    fn start_opening(&mut self, contacts: [bool; 3], log: &mut Vec<Transition>) {
        // Close the recorded path at the current pose so that opening retraces it exactly.
        let stage = self
            .path
            .last()
            .map_or(FingerState::Links1And3, |p| p.stage);
        self.record(stage);
        self.latched = [false; 3];
        self.ignored_while_opening = contacts;
        self.set_state(FingerState::Opening, TransitionCause::OpenRequest, log);
    }

    /// Record that `stage` begins at the current motor position.
    fn record(&mut self, stage: FingerState) {
        let point = PathPoint {
            motor: self.motor,
            angles: self.angles,
            stage,
        };
        match self.path.last_mut() {
            Some(last) if (last.motor - self.motor).abs() <= EPS => *last = point,
            _ => self.path.push(point),
        }
    }

    /// Contact transitions of the closing stages: the most distal contact decides.
    fn apply_closing_contacts(&mut self, contacts: [bool; 3], log: &mut Vec<Transition>) {
        for (latched, contact) in self.latched.iter_mut().zip(contacts) {
            *latched |= contact;
        }
        let rank = self.state.stage_rank();
        let next = if contacts[2] {
            Some((FingerState::Holding, TransitionCause::Contact3))
        } else if contacts[1] && rank < FingerState::Link3.stage_rank() {
            Some((FingerState::Link3, TransitionCause::Contact2))
        } else if contacts[0] && rank < FingerState::Link2.stage_rank() {
            Some((FingerState::Link2, TransitionCause::Contact1))
        } else if contacts[0] && self.state == FingerState::Overtravel {
            Some((FingerState::Link3, TransitionCause::Contact1))
        } else {
            None
        };
        if let Some((to, cause)) = next {
            if to != FingerState::Holding {
                self.record(to);
            }
            self.set_state(to, cause, log);
        }
    }

    /// Per-count link rates (radians) of a closing stage, the motor travel (counts) until the
    /// stage's limit event, that event and the stage after it.
    fn stage_motion(&self) -> ([f64; 3], f64, TransitionCause, FingerState) {
        let v1 = LINK1_DEG_PER_COUNT.to_radians();
        let v2 = LINK2_DEG_PER_COUNT.to_radians();
        let v3 = LINK3_DEG_PER_COUNT.to_radians();
        let [t1, t2, t3] = self.angles;
        match self.state {
            FingerState::Links1And3 => (
                [v1, 0.0, -v1],
                (t3 - LINK3_STOP_DEG.to_radians()) / v1,
                TransitionCause::Link3LowerStop,
                FingerState::Link1,
            ),
            FingerState::Link1 => (
                [v1, 0.0, 0.0],
                (JOINT_RANGES[0][1] - t1) / v1,
                TransitionCause::Link1Limit,
                FingerState::Link2,
            ),
            FingerState::Link2 => {
                // Without an object the finger stops moving once link 2 is at its limit
                // (thesis 4.4); with one, link 3 then closes on it.
                let next = if self.latched.iter().any(|&c| c) {
                    FingerState::Link3
                } else {
                    FingerState::Overtravel
                };
                (
                    [0.0, v2, 0.0],
                    (JOINT_RANGES[1][1] - t2) / v2,
                    TransitionCause::Link2Limit,
                    next,
                )
            }
            FingerState::Link3 => (
                [0.0, 0.0, v3],
                (JOINT_RANGES[2][1] - t3) / v3,
                TransitionCause::Link3UpperLimit,
                FingerState::Holding,
            ),
            _ => (
                [0.0; 3],
                f64::INFINITY,
                TransitionCause::ReachedRequest,
                self.state,
            ),
        }
    }

    fn advance_closing(&mut self, request: f64, mut travel: f64, log: &mut Vec<Transition>) {
        // Each pass ends a stage or the step; stages only move forward, so a handful suffice.
        for _ in 0..8 {
            if !self.state.is_closing() {
                return;
            }
            let (rates, to_limit, cause, next) = self.stage_motion();
            let to_limit = to_limit.max(0.0);
            let to_request = (request - self.motor).max(0.0);
            let s = travel.min(to_limit).min(to_request);
            self.motor += s;
            for (angle, rate) in self.angles.iter_mut().zip(rates) {
                *angle += rate * s;
            }
            travel -= s;
            if to_limit <= s {
                self.snap_to_limit();
                if next != FingerState::Holding {
                    self.record(next);
                }
                self.set_state(next, cause, log);
                continue;
            }
            if to_request <= s {
                self.motor = request;
                self.set_state(
                    FingerState::AtPosition,
                    TransitionCause::ReachedRequest,
                    log,
                );
            }
            return;
        }
    }

    /// Put the link whose limit ended the stage exactly on that limit (no drift from rounding).
    fn snap_to_limit(&mut self) {
        match self.state {
            FingerState::Links1And3 => self.angles[2] = LINK3_STOP_DEG.to_radians(),
            FingerState::Link1 => self.angles[0] = JOINT_RANGES[0][1],
            FingerState::Link2 => self.angles[1] = JOINT_RANGES[1][1],
            FingerState::Link3 => self.angles[2] = JOINT_RANGES[2][1],
            _ => {}
        }
    }

    fn advance_opening(
        &mut self,
        request: f64,
        travel: f64,
        contacts: [bool; 3],
        log: &mut Vec<Transition>,
    ) {
        let blocked = contacts
            .iter()
            .zip(self.ignored_while_opening)
            .any(|(&contact, ignored)| contact && !ignored);
        if blocked {
            self.set_state(
                FingerState::OpeningBlocked,
                TransitionCause::ContactWhileOpening,
                log,
            );
            return;
        }
        self.motor = (self.motor - travel).max(request);
        self.angles = self.path_angles(self.motor);
        if self.motor <= request + EPS {
            self.motor = request;
            if request <= EPS {
                self.angles = [0.0; 3];
                self.path = vec![ORIGIN];
                self.set_state(FingerState::Open, TransitionCause::ReachedRequest, log);
            } else {
                self.set_state(
                    FingerState::AtPosition,
                    TransitionCause::ReachedRequest,
                    log,
                );
            }
        }
    }

    /// Angles on the recorded path at motor position `g` (linear within each stage, which is
    /// exact because every stage moves its links at constant rates per count).
    fn path_angles(&self, g: f64) -> [f64; 3] {
        let Some(first) = self.path.first() else {
            return [0.0; 3];
        };
        if g <= first.motor {
            return first.angles;
        }
        for pair in self.path.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if g <= b.motor {
                let span = b.motor - a.motor;
                let t = if span > EPS {
                    (g - a.motor) / span
                } else {
                    1.0
                };
                return std::array::from_fn(|i| a.angles[i] + t * (b.angles[i] - a.angles[i]));
            }
        }
        self.path.last().map_or([0.0; 3], |p| p.angles)
    }

    fn output(
        &self,
        model: &GripperModel,
        dt: f64,
        before: [f64; 3],
        transitions: Vec<Transition>,
    ) -> FingerOutput {
        let torques = model.joint_torques(self.force);
        let pressing = self.latched.iter().any(|&c| c) && self.state != FingerState::Opening;
        let joints = std::array::from_fn(|i| JointCommand {
            target: if pressing && self.latched[i] {
                JOINT_RANGES[i][1]
            } else {
                self.angles[i]
            },
            velocity: if dt > 0.0 {
                (self.angles[i] - before[i]) / dt
            } else {
                0.0
            },
            max_torque: torques[i],
        });
        let moving_current = if self.state.is_moving() {
            model.free_motion_current
        } else {
            0.0
        };
        let holding_current = if pressing {
            model.current_per_newton * grip_force(self.force)
        } else {
            0.0
        };
        let current = (moving_current + holding_current) * 100.0;
        FingerOutput {
            state: self.state,
            angles: self.angles,
            joints,
            motor: self.motor,
            position_byte: byte_of(self.motor),
            current_byte: byte_of(current),
            detection: self.state.detection(),
            latched_contacts: self.latched,
            transitions,
        }
    }
}

/// Round a non-negative quantity to a register byte, saturating.
pub(crate) fn byte_of(value: f64) -> u8 {
    if value.is_nan() {
        0
    } else {
        // Clamped first, so the cast cannot truncate.
        value.round().clamp(0.0, MOTOR_MAX) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    const DT: f64 = 0.002;
    const NONE: [bool; 3] = [false; 3];

    /// One scripted phase: hold the inputs for `seconds`.
    #[derive(Clone, Copy)]
    struct Phase {
        position: u8,
        contacts: [bool; 3],
        seconds: f64,
        go: bool,
    }

    const fn to(position: u8, contacts: [bool; 3], seconds: f64) -> Phase {
        Phase {
            position,
            contacts,
            seconds,
            go: true,
        }
    }

    const fn halt(seconds: f64) -> Phase {
        Phase {
            position: 0,
            contacts: NONE,
            seconds,
            go: false,
        }
    }

    /// Contacts that switch on once the motor passes `at` (a stand-in for the physics).
    #[derive(Clone, Copy)]
    struct ContactAt {
        link: usize,
        at: f64,
    }

    fn run(phases: &[Phase], extra: Option<ContactAt>) -> (Finger, Vec<Transition>) {
        let model = GripperModel::default();
        let mut finger = Finger::new();
        let mut log = Vec::new();
        for phase in phases {
            let steps = (phase.seconds / DT).round() as usize;
            for _ in 0..steps {
                let mut contacts = phase.contacts;
                if let Some(c) = extra {
                    if finger.motor() >= c.at && finger.state().is_closing() {
                        contacts[c.link] = true;
                    }
                }
                let input = FingerInput {
                    go: phase.go,
                    position: phase.position,
                    speed: 255,
                    force: 128,
                    contacts,
                };
                log.extend(finger.step(&model, DT, &input).transitions);
            }
        }
        (finger, log)
    }

    type Edge = (FingerState, TransitionCause, FingerState);

    /// One row of the transition table: a scripted run and the transitions it must show.
    struct Scenario {
        name: &'static str,
        phases: Vec<Phase>,
        contact: Option<ContactAt>,
        expected: Vec<Edge>,
    }

    fn scenario(
        name: &'static str,
        phases: Vec<Phase>,
        contact: Option<ContactAt>,
        expected: Vec<Edge>,
    ) -> Scenario {
        Scenario {
            name,
            phases,
            contact,
            expected,
        }
    }

    /// The transitions the state machine is allowed to make (Fig. 4.10 plus the device's
    /// request handling); anything else seen in a run is a bug.
    fn is_legal(t: &Transition) -> bool {
        use FingerState as S;
        use TransitionCause as T;
        let closing = t.from.is_closing();
        match t.cause {
            T::CloseRequest => !t.from.is_closing() && t.from != S::Holding && t.to.is_closing(),
            T::OpenRequest => {
                (closing || matches!(t.from, S::Holding | S::AtPosition | S::OpeningBlocked))
                    && t.to == S::Opening
            }
            T::ReachedRequest => {
                (closing && t.to == S::AtPosition)
                    || (t.from == S::Opening && matches!(t.to, S::AtPosition | S::Open))
            }
            T::Halt => t.from.is_moving() && t.to == S::AtPosition,
            T::Link3LowerStop => t.from == S::Links1And3 && t.to == S::Link1,
            T::Link1Limit => t.from == S::Link1 && t.to == S::Link2,
            T::Link2Limit => t.from == S::Link2 && matches!(t.to, S::Link3 | S::Overtravel),
            T::Link3UpperLimit => t.from == S::Link3 && t.to == S::Holding,
            T::Contact1 => {
                (matches!(t.from, S::Links1And3 | S::Link1) && t.to == S::Link2)
                    || (t.from == S::Overtravel && t.to == S::Link3)
            }
            T::Contact2 => {
                matches!(t.from, S::Links1And3 | S::Link1 | S::Link2 | S::Overtravel)
                    && t.to == S::Link3
            }
            T::Contact3 => closing && t.to == S::Holding,
            T::ContactWhileOpening => t.from == S::Opening && t.to == S::OpeningBlocked,
        }
    }

    fn edges(log: &[Transition]) -> BTreeSet<String> {
        log.iter()
            .map(|t| format!("{:?} -{:?}-> {:?}", t.from, t.cause, t.to))
            .collect()
    }

    fn edge_name(e: &Edge) -> String {
        format!("{:?} -{:?}-> {:?}", e.0, e.1, e.2)
    }

    #[test]
    fn every_transition_is_reached_table_driven() {
        use FingerState as S;
        use TransitionCause as T;
        const C1: [bool; 3] = [true, false, false];
        const C2: [bool; 3] = [false, true, false];
        const C3: [bool; 3] = [false, false, true];
        // (scenario name, phases, contact switched on by motor position, transitions expected)
        let table = vec![
            scenario(
                "empty close then open",
                vec![to(255, NONE, 3.0), to(0, NONE, 3.0)],
                None,
                vec![
                    (S::Open, T::CloseRequest, S::Links1And3),
                    (S::Links1And3, T::Link3LowerStop, S::Link1),
                    (S::Link1, T::Link1Limit, S::Link2),
                    (S::Link2, T::Link2Limit, S::Overtravel),
                    (S::Overtravel, T::ReachedRequest, S::AtPosition),
                    (S::AtPosition, T::OpenRequest, S::Opening),
                    (S::Opening, T::ReachedRequest, S::Open),
                ],
            ),
            scenario(
                "C1 during links 1 and 3",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 0, at: 50.0 }),
                vec![
                    (S::Links1And3, T::Contact1, S::Link2),
                    (S::Link2, T::Link2Limit, S::Link3),
                    (S::Link3, T::Link3UpperLimit, S::Holding),
                ],
            ),
            scenario(
                "C1 late in links 1 and 3: the motor runs out while link 3 closes",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 0, at: 100.0 }),
                vec![
                    (S::Links1And3, T::Contact1, S::Link2),
                    (S::Link2, T::Link2Limit, S::Link3),
                    (S::Link3, T::ReachedRequest, S::AtPosition),
                ],
            ),
            scenario(
                "C2 during links 1 and 3",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 1, at: 50.0 }),
                vec![
                    (S::Links1And3, T::Contact2, S::Link3),
                    (S::Link3, T::Link3UpperLimit, S::Holding),
                ],
            ),
            scenario(
                "C3 during links 1 and 3",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 2, at: 50.0 }),
                vec![(S::Links1And3, T::Contact3, S::Holding)],
            ),
            scenario(
                "C1 during link 1",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 0, at: 120.0 }),
                vec![(S::Link1, T::Contact1, S::Link2)],
            ),
            scenario(
                "C2 during link 1",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 1, at: 120.0 }),
                vec![(S::Link1, T::Contact2, S::Link3)],
            ),
            scenario(
                "C3 during link 1",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 2, at: 120.0 }),
                vec![(S::Link1, T::Contact3, S::Holding)],
            ),
            scenario(
                "C2 during link 2, then C3 during link 3",
                vec![
                    to(255, NONE, 1.4),
                    to(255, C2, 0.3),
                    to(255, [false, true, true], 1.0),
                ],
                None,
                vec![
                    (S::Link2, T::Contact2, S::Link3),
                    (S::Link3, T::Contact3, S::Holding),
                ],
            ),
            scenario(
                "C3 during link 2",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 2, at: 180.0 }),
                vec![(S::Link2, T::Contact3, S::Holding)],
            ),
            scenario(
                "C1 during overtravel",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 0, at: 245.0 }),
                vec![(S::Overtravel, T::Contact1, S::Link3)],
            ),
            scenario(
                "C2 during overtravel",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 1, at: 245.0 }),
                vec![(S::Overtravel, T::Contact2, S::Link3)],
            ),
            scenario(
                "C3 during overtravel",
                vec![to(255, NONE, 3.0)],
                Some(ContactAt { link: 2, at: 245.0 }),
                vec![(S::Overtravel, T::Contact3, S::Holding)],
            ),
            scenario(
                "release from holding, blocked while opening, retry, re-close",
                vec![
                    to(255, NONE, 0.5),
                    to(0, C3, 0.05),
                    to(0, NONE, 0.05),
                    to(0, C1, 0.05),
                    to(1, C1, 0.05),
                    to(0, NONE, 1.0),
                    to(30, NONE, 1.0),
                ],
                Some(ContactAt { link: 2, at: 30.0 }),
                vec![
                    (S::Open, T::CloseRequest, S::Links1And3),
                    (S::Links1And3, T::Contact3, S::Holding),
                    (S::Holding, T::OpenRequest, S::Opening),
                    (S::Opening, T::ContactWhileOpening, S::OpeningBlocked),
                    (S::OpeningBlocked, T::OpenRequest, S::Opening),
                ],
            ),
            scenario(
                "partial close, resume, reverse, halt",
                vec![
                    to(60, NONE, 1.0),
                    to(200, NONE, 0.8),
                    to(100, NONE, 0.2),
                    to(220, NONE, 0.2),
                    halt(0.1),
                    to(150, NONE, 1.0),
                    to(255, NONE, 0.1),
                    to(20, NONE, 0.1),
                    to(255, NONE, 0.1),
                ],
                None,
                vec![
                    (S::Links1And3, T::ReachedRequest, S::AtPosition),
                    (S::AtPosition, T::CloseRequest, S::Links1And3),
                    (S::Link2, T::OpenRequest, S::Opening),
                    (S::Opening, T::CloseRequest, S::Link1),
                    (S::Link2, T::Halt, S::AtPosition),
                    (S::Opening, T::ReachedRequest, S::AtPosition),
                    (S::AtPosition, T::CloseRequest, S::Link2),
                ],
            ),
            scenario(
                "open requests and halts in every moving state",
                vec![
                    to(50, NONE, 0.3),
                    to(0, NONE, 0.1),
                    halt(0.05),
                    to(125, NONE, 1.5),
                    to(130, NONE, 0.02),
                    to(0, NONE, 0.05),
                    to(255, C2, 0.3),
                    to(0, NONE, 0.05),
                    to(0, NONE, 3.0),
                    to(250, NONE, 2.5),
                    to(255, NONE, 0.02),
                    to(0, NONE, 0.05),
                ],
                None,
                vec![
                    (S::Links1And3, T::OpenRequest, S::Opening),
                    (S::Opening, T::Halt, S::AtPosition),
                    (S::Link1, T::OpenRequest, S::Opening),
                    (S::Link3, T::OpenRequest, S::Opening),
                    (S::Overtravel, T::OpenRequest, S::Opening),
                ],
            ),
            scenario(
                "re-close after being blocked while opening",
                vec![
                    to(120, NONE, 1.0),
                    to(0, NONE, 0.05),
                    to(0, C2, 0.05),
                    to(255, NONE, 0.1),
                ],
                None,
                vec![
                    (S::Opening, T::ContactWhileOpening, S::OpeningBlocked),
                    (S::OpeningBlocked, T::CloseRequest, S::Link1),
                ],
            ),
            scenario(
                "C3 at the stop of link 3's closing",
                vec![to(255, C1, 3.0)],
                Some(ContactAt { link: 2, at: 120.0 }),
                vec![(S::Link3, T::Contact3, S::Holding)],
            ),
        ];

        let mut seen: BTreeSet<String> = BTreeSet::new();
        let mut states_entered: BTreeSet<String> = BTreeSet::new();
        let mut states_left: BTreeSet<String> = BTreeSet::new();
        for Scenario {
            name,
            phases,
            contact,
            expected,
        } in &table
        {
            let (_, log) = run(phases, *contact);
            for t in &log {
                assert!(is_legal(t), "scenario '{name}': illegal transition {t:?}");
            }
            let got = edges(&log);
            for edge in expected {
                assert!(
                    got.contains(&edge_name(edge)),
                    "scenario '{name}': missing {}; got {got:#?}",
                    edge_name(edge)
                );
            }
            for t in &log {
                states_entered.insert(format!("{:?}", t.to));
                states_left.insert(format!("{:?}", t.from));
            }
            seen.extend(got);
        }
        for state in FingerState::ALL {
            let name = format!("{state:?}");
            assert!(states_entered.contains(&name), "{name} never entered");
            assert!(states_left.contains(&name), "{name} never left");
        }
        println!("{} distinct transitions exercised:", seen.len());
        for edge in &seen {
            println!("  {edge}");
        }
    }

    #[test]
    fn a_fading_contact_of_the_released_object_does_not_block_the_opening() {
        let model = GripperModel::default();
        let mut finger = Finger::new();
        let step = |finger: &mut Finger, position: u8, contacts: [bool; 3]| {
            let input = FingerInput {
                go: true,
                position,
                speed: 255,
                force: 0,
                contacts,
            };
            finger.step(&model, DT, &input).state
        };
        let tip = [false, false, true];
        for _ in 0..500 {
            let contacts = if finger.motor() >= 30.0 { tip } else { NONE };
            step(&mut finger, 255, contacts);
        }
        assert_eq!(finger.state(), FingerState::Holding);
        // Letting go: the fingertip's contact crosses the threshold back and forth.
        for contacts in [tip, NONE, tip, NONE, tip] {
            assert_eq!(step(&mut finger, 0, contacts), FingerState::Opening);
        }
        // A contact on another link is an obstacle.
        assert_eq!(
            step(&mut finger, 0, [true, false, false]),
            FingerState::OpeningBlocked
        );
    }

    #[test]
    fn contact_on_link1_freezes_it_while_links_2_and_3_continue() {
        let (finger, log) = run(&[to(255, NONE, 3.0)], Some(ContactAt { link: 0, at: 40.0 }));
        let frozen = (LINK1_DEG_PER_COUNT * 40.0).to_radians();
        let angles = finger.angles();
        // The contact is seen at the first step at or after g = 80.
        assert!((angles[0] - frozen).abs() < 0.02, "theta1 {}", angles[0]);
        assert!((angles[1] - JOINT_RANGES[1][1]).abs() < 1e-12);
        assert!((angles[2] - JOINT_RANGES[2][1]).abs() < 1e-12);
        assert_eq!(finger.state(), FingerState::Holding);
        let causes: Vec<_> = log.iter().map(|t| t.cause).collect();
        assert_eq!(
            causes,
            [
                TransitionCause::CloseRequest,
                TransitionCause::Contact1,
                TransitionCause::Link2Limit,
                TransitionCause::Link3UpperLimit
            ]
        );
    }

    #[test]
    fn holding_targets_push_into_the_object() {
        let model = GripperModel::default();
        let mut finger = Finger::new();
        let mut input = FingerInput {
            go: true,
            position: 255,
            speed: 255,
            force: 255,
            contacts: NONE,
        };
        for _ in 0..200 {
            finger.step(&model, DT, &input);
        }
        input.contacts = [false, true, true];
        let out = finger.step(&model, DT, &input);
        assert_eq!(out.state, FingerState::Holding);
        assert_eq!(out.detection, ObjectDetection::ContactClosing);
        assert_eq!(out.joints[0].target, out.angles[0]);
        assert_eq!(out.joints[1].target, JOINT_RANGES[1][1]);
        assert_eq!(out.joints[2].target, JOINT_RANGES[2][1]);
        assert!(
            out.current_byte > 50,
            "holding current {}",
            out.current_byte
        );
        assert!(out.joints.iter().all(|j| j.velocity == 0.0));
    }

    #[test]
    fn bad_dt_does_not_move_or_panic() {
        let model = GripperModel::default();
        let mut finger = Finger::new();
        let input = FingerInput {
            go: true,
            position: 255,
            speed: 255,
            force: 0,
            contacts: NONE,
        };
        for dt in [f64::NAN, -1.0, f64::INFINITY, 0.0] {
            let out = finger.step(&model, dt, &input);
            assert_eq!(out.motor, 0.0);
            assert!(out.joints.iter().all(|j| j.velocity == 0.0));
        }
        // A single huge step runs the whole empty close through every stage.
        let out = finger.step(&model, 100.0, &input);
        assert_eq!(out.state, FingerState::AtPosition);
        assert_eq!(out.position_byte, 255);
        assert_eq!(out.transitions.len(), 4);
    }
}
