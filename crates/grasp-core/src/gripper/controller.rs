//! The whole gripper: three fingers, the scissor axis and the device logic around them
//! (activation, grip modes, go-to, individual control, overall status and faults).
//!
//! The controller is written the way the real device behaves from the outside: a command block
//! is written ([`Gripper::command`]), time passes ([`Gripper::step`]), a status block is read
//! ([`Gripper::status`]). Commands take effect at the next step.

use serde::{Deserialize, Serialize};

use super::finger::{byte_of, Finger, FingerInput, FingerOutput, FingerState};
use super::model::{
    mode_scissor_deg, scissor_angle_deg, scissor_mode_angle_deg, scissor_position_for_deg,
    GripperModel, PINCH_CLOSURE_CAP,
};
use super::registers::{
    AxisRequest, AxisStatus, Fault, GripMode, GripperCommand, GripperStatus, InitStatus,
    MotionStatus, ObjectDetection, RegisterError, BYTE_COUNT, REGISTER_COUNT,
};

/// Scissor positions closer than this (counts) are the same position.
const SCISSOR_EPS: f64 = 1e-9;

/// The three fingers, in register order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FingerId {
    /// Finger A, the "thumb" facing B and C.
    A,
    /// Finger B, on the scissor axis.
    B,
    /// Finger C, on the scissor axis.
    C,
}

impl FingerId {
    /// All fingers in register order.
    pub const ALL: [FingerId; 3] = [FingerId::A, FingerId::B, FingerId::C];

    /// Index 0, 1, 2.
    pub fn index(self) -> usize {
        match self {
            FingerId::A => 0,
            FingerId::B => 1,
            FingerId::C => 2,
        }
    }
}

/// Contact signals for one step, supplied by the caller (the physics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct GripperContacts {
    /// Per finger A, B, C: contact on links 1, 2, 3 (for example contact force above a
    /// threshold).
    pub fingers: [[bool; 3]; 3],
    /// Whether the scissor axis is blocked (B and C cannot turn).
    pub scissor_blocked: bool,
}

/// What the scissor joints should do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScissorOutput {
    /// Scissor angle, radians; positive turns B and C towards each other. Finger B turns by
    /// `+angle` about the palm normal and finger C by `-angle` (see [`ScissorOutput::rotation`]).
    pub angle: f64,
    /// Angular velocity of the scissor during the step, rad/s.
    pub velocity: f64,
    /// Largest scissor torque, N m.
    pub max_torque: f64,
    /// gPOS: scissor position byte.
    pub position_byte: u8,
    /// gDTS: scissor detection status.
    pub detection: ObjectDetection,
}

impl ScissorOutput {
    /// Rotation of a finger's base about the palm normal, radians: 0 for A, `+angle` for B,
    /// `-angle` for C.
    pub fn rotation(&self, finger: FingerId) -> f64 {
        match finger {
            FingerId::A => 0.0,
            FingerId::B => self.angle,
            FingerId::C => -self.angle,
        }
    }
}

/// Everything the gripper produces in one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperOutputs {
    /// Fingers A, B, C.
    pub fingers: [FingerOutput; 3],
    /// The scissor axis.
    pub scissor: ScissorOutput,
    /// The status block after the step.
    pub status: GripperStatus,
}

/// The device's life cycle (what gIMC and the major faults describe).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Lifecycle {
    /// Powering up: the communication chip is not ready (fault 0x09).
    Booting {
        /// Seconds until ready.
        remaining: f64,
    },
    /// Reset (rACT = 0): nothing moves (gIMC = 0).
    Reset,
    /// Activation routine: fingers open, scissor to the mode (gIMC = 1).
    Activating {
        /// Seconds since activation began.
        elapsed: f64,
    },
    /// Mode change: fingers open, then the scissor turns to the new mode (gIMC = 2).
    ChangingMode {
        /// The mode being changed to.
        target: GripMode,
        /// Seconds the scissor has been blocked during this change.
        blocked_for: f64,
    },
    /// Ready: executes go-to requests (gIMC = 3).
    Ready,
    /// Automatic release: fingers open slowly (fault 0x0B).
    AutoReleasing,
    /// Stopped by a fault that needs a reset (0x0D, 0x0E, 0x0F).
    Faulted {
        /// The fault.
        fault: Fault,
        /// gIMC reported while faulted.
        init: InitStatus,
    },
}

/// The scissor axis: one motor turning fingers B and C about the palm normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct ScissorAxis {
    position: f64,
    request: f64,
    moving: bool,
    blocked: bool,
}

impl ScissorAxis {
    fn at(position: f64) -> Self {
        ScissorAxis {
            position,
            request: position,
            moving: false,
            blocked: false,
        }
    }

    fn at_target(&self) -> bool {
        (self.position - self.request).abs() <= SCISSOR_EPS
    }

    /// Move towards `request` (counts) at `rate` (counts/s) unless `blocked`.
    fn step(&mut self, request: Option<f64>, rate: f64, blocked: bool, dt: f64) -> f64 {
        if let Some(request) = request {
            self.request = request;
        } else {
            self.request = self.position;
        }
        let before = self.position;
        let gap = self.request - self.position;
        self.blocked = blocked && gap.abs() > SCISSOR_EPS;
        if !self.blocked {
            let travel = (rate * dt).min(gap.abs());
            self.position += travel.copysign(gap);
            if (self.request - self.position).abs() <= SCISSOR_EPS {
                self.position = self.request;
            }
        }
        self.moving = !self.at_target();
        self.position - before
    }

    fn detection(&self) -> ObjectDetection {
        if self.blocked {
            if self.request > self.position {
                ObjectDetection::ContactClosing
            } else {
                ObjectDetection::ContactOpening
            }
        } else if self.moving {
            ObjectDetection::Moving
        } else {
            ObjectDetection::AtRequest
        }
    }
}

/// The Robotiq 3-Finger gripper: fingers A, B, C and the scissor axis behind the device's
/// command and status registers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gripper {
    model: GripperModel,
    command: GripperCommand,
    lifecycle: Lifecycle,
    mode: GripMode,
    fingers: [Finger; 3],
    scissor: ScissorAxis,
    previous_auto_release: bool,
    requests: [u8; 4],
    /// Whether the last step drove the axes with the go-to requests: only then can gSTA say
    /// they are at (or short of) them.
    go_to_applied: bool,
    status: GripperStatus,
}

impl Gripper {
    /// A gripper just powered on: booting for `model.boot_time`, then in reset, fingers open,
    /// scissor in the basic position.
    pub fn new(model: GripperModel) -> Self {
        let lifecycle = if model.boot_time > 0.0 {
            Lifecycle::Booting {
                remaining: model.boot_time,
            }
        } else {
            Lifecycle::Reset
        };
        let scissor = ScissorAxis::at(scissor_position_for_deg(mode_scissor_deg(GripMode::Basic)));
        let mut gripper = Gripper {
            model,
            command: GripperCommand::default(),
            lifecycle,
            mode: GripMode::Basic,
            fingers: [Finger::new(), Finger::new(), Finger::new()],
            scissor,
            previous_auto_release: false,
            requests: [0; 4],
            go_to_applied: false,
            status: GripperStatus::default(),
        };
        gripper.status = gripper.compute_status();
        gripper
    }

    /// A gripper already activated in `mode` (fingers open, scissor at the mode's angle, go-to
    /// not set): skips the activation routine where a simulation does not need it.
    pub fn activated(model: GripperModel, mode: GripMode) -> Self {
        let mut gripper = Self::new(model);
        gripper.lifecycle = Lifecycle::Ready;
        gripper.mode = mode;
        gripper.scissor = ScissorAxis::at(scissor_position_for_deg(mode_scissor_deg(mode)));
        gripper.command = GripperCommand {
            activate: true,
            mode,
            ..GripperCommand::default()
        };
        gripper.status = gripper.compute_status();
        gripper
    }

    /// The model parameters.
    pub fn model(&self) -> &GripperModel {
        &self.model
    }

    /// Write a command block; it takes effect at the next [`Gripper::step`].
    pub fn command(&mut self, command: &GripperCommand) {
        self.command = *command;
    }

    /// Write the command block as 15 bytes.
    pub fn command_bytes(&mut self, bytes: &[u8]) -> Result<(), RegisterError> {
        self.command = GripperCommand::from_bytes(bytes)?;
        Ok(())
    }

    /// Write the command block as 8 registers.
    pub fn command_registers(&mut self, registers: &[u16]) -> Result<(), RegisterError> {
        self.command = GripperCommand::from_registers(registers)?;
        Ok(())
    }

    /// The last command written.
    pub fn last_command(&self) -> &GripperCommand {
        &self.command
    }

    /// The status block as of the last step.
    pub fn status(&self) -> GripperStatus {
        self.status
    }

    /// The status block as 15 bytes.
    pub fn status_bytes(&self) -> [u8; BYTE_COUNT] {
        self.status.to_bytes()
    }

    /// The status block as 8 registers.
    pub fn status_registers(&self) -> [u16; REGISTER_COUNT] {
        self.status.to_registers()
    }

    /// The device's life cycle.
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    /// One finger.
    pub fn finger(&self, id: FingerId) -> &Finger {
        &self.fingers[id.index()]
    }

    /// Scissor angle, radians.
    pub fn scissor_angle(&self) -> f64 {
        scissor_angle_deg(self.scissor.position).to_radians()
    }

    /// Advance the gripper by `dt` seconds with the contact signals of the step. A non-finite
    /// or negative `dt` is taken as 0.
    pub fn step(&mut self, dt: f64, contacts: &GripperContacts) -> GripperOutputs {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        self.update_lifecycle(dt, contacts);
        let plan = self.plan();

        let echo = self.lifecycle == Lifecycle::Ready && self.command.go_to;
        self.go_to_applied = echo;
        let model = &self.model;
        let fingers = &mut self.fingers;
        let requests = &mut self.requests;
        let finger_outputs: [FingerOutput; 3] = std::array::from_fn(|k| {
            let (go, request) = plan.fingers[k];
            if echo {
                requests[k] = request.position;
            }
            let input = FingerInput {
                go,
                position: request.position,
                speed: request.speed,
                force: request.force,
                contacts: contacts.fingers[k],
            };
            fingers[k].step(model, dt, &input)
        });

        let (scissor_request, scissor_axis) = plan.scissor;
        if let (true, Some(position)) = (echo, scissor_request) {
            self.requests[3] = byte_of(position);
        }
        let rate = self.model.scissor_rate(scissor_axis.speed);
        let moved = self
            .scissor
            .step(scissor_request, rate, contacts.scissor_blocked, dt);
        let angle_rate = moved * scissor_degrees_per_count().to_radians();
        let scissor = ScissorOutput {
            angle: self.scissor_angle(),
            velocity: if dt > 0.0 { angle_rate / dt } else { 0.0 },
            max_torque: self.model.scissor_torque(scissor_axis.force),
            position_byte: byte_of(self.scissor.position),
            detection: self.scissor.detection(),
        };

        self.finish_lifecycle();
        self.status = self.compute_status_with(&finger_outputs, &scissor);
        GripperOutputs {
            fingers: finger_outputs,
            scissor,
            status: self.status,
        }
    }

    /// Life-cycle changes the command and the contacts cause at the start of a step.
    fn update_lifecycle(&mut self, dt: f64, contacts: &GripperContacts) {
        let command = self.command;
        let release_edge = command.auto_release && !self.previous_auto_release;
        self.previous_auto_release = command.auto_release;
        if let Lifecycle::Booting { remaining } = self.lifecycle {
            let remaining = remaining - dt;
            if remaining > 0.0 {
                self.lifecycle = Lifecycle::Booting { remaining };
                return;
            }
            // Booted during this step: the command is read from now on.
            self.lifecycle = Lifecycle::Reset;
        }
        // The emergency release overrides everything but a reset, which is how it is left.
        if release_edge && !matches!(self.lifecycle, Lifecycle::Faulted { .. }) {
            self.lifecycle = Lifecycle::AutoReleasing;
        }
        if !command.activate {
            self.lifecycle = Lifecycle::Reset;
            return;
        }
        self.lifecycle = match self.lifecycle {
            // The activation routine runs from this step on, so this step counts.
            Lifecycle::Reset => Lifecycle::Activating { elapsed: dt },
            Lifecycle::Activating { elapsed } => {
                if contacts.scissor_blocked && !self.scissor.at_target() {
                    Lifecycle::Faulted {
                        fault: Fault::ActivationFault,
                        init: InitStatus::Activating,
                    }
                } else {
                    Lifecycle::Activating {
                        elapsed: elapsed + dt,
                    }
                }
            }
            Lifecycle::Ready if command.mode != self.mode => Lifecycle::ChangingMode {
                target: command.mode,
                blocked_for: 0.0,
            },
            Lifecycle::ChangingMode { blocked_for, .. } => {
                let blocked = contacts.scissor_blocked && self.fingers_open();
                let blocked_for = if blocked { blocked_for + dt } else { 0.0 };
                if blocked_for > self.model.scissor_interference_limit {
                    Lifecycle::Faulted {
                        fault: Fault::ScissorInterferenceMajor,
                        init: InitStatus::ChangingMode,
                    }
                } else {
                    // A mode written during the change redirects it.
                    Lifecycle::ChangingMode {
                        target: command.mode,
                        blocked_for,
                    }
                }
            }
            other => other,
        };
    }

    /// Life-cycle changes that follow from the motion of the step.
    fn finish_lifecycle(&mut self) {
        match self.lifecycle {
            Lifecycle::Activating { elapsed }
                if elapsed >= self.model.activation_time
                    && self.fingers_open()
                    && self.scissor.at_target() =>
            {
                self.mode = self.command.mode;
                self.lifecycle = Lifecycle::Ready;
            }
            Lifecycle::ChangingMode { target, .. }
                if self.fingers_open()
                    && self.scissor.at_target()
                    && (self.scissor_target_of_mode(target) - self.scissor.position).abs()
                        <= SCISSOR_EPS =>
            {
                self.mode = target;
                self.lifecycle = Lifecycle::Ready;
            }
            Lifecycle::AutoReleasing if self.fingers_open() => {
                self.lifecycle = Lifecycle::Faulted {
                    fault: Fault::AutoReleaseDone,
                    init: self.init_status(),
                };
            }
            _ => {}
        }
    }

    fn fingers_open(&self) -> bool {
        self.fingers.iter().all(|f| f.state() == FingerState::Open)
    }

    fn scissor_target_of_mode(&self, mode: GripMode) -> f64 {
        scissor_position_for_deg(mode_scissor_deg(mode))
    }

    /// What each axis is asked to do this step.
    fn plan(&self) -> Plan {
        let command = &self.command;
        let open_fast = AxisRequest::new(0, u8::MAX, command.fingers[0].force);
        let own = |k: usize| {
            if command.individual_fingers {
                command.fingers[k]
            } else {
                command.fingers[0]
            }
        };
        let hold = [(false, own(0)), (false, own(1)), (false, own(2))];
        match self.lifecycle {
            Lifecycle::Activating { .. } => Plan {
                fingers: [(true, open_fast); 3],
                scissor: (
                    Some(self.scissor_target_of_mode(command.mode)),
                    AxisRequest::new(0, u8::MAX, command.scissor.force),
                ),
            },
            Lifecycle::ChangingMode { target, .. } => {
                // The fingers open before the scissor turns, so that they cannot strike an
                // object or each other on the way.
                let scissor = if self.fingers_open() {
                    Some(self.scissor_target_of_mode(target))
                } else {
                    None
                };
                Plan {
                    fingers: [(true, open_fast); 3],
                    scissor: (scissor, AxisRequest::new(0, u8::MAX, command.scissor.force)),
                }
            }
            Lifecycle::AutoReleasing => Plan {
                fingers: [(true, AxisRequest::new(0, 0, command.fingers[0].force)); 3],
                scissor: (None, command.scissor),
            },
            Lifecycle::Ready if command.go_to => self.go_to_plan(),
            _ => Plan {
                fingers: hold,
                scissor: (None, command.scissor),
            },
        }
    }

    /// Requests of a go-to in the ready state: rICF, rICS and the grip mode decide which bytes
    /// drive which axis.
    fn go_to_plan(&self) -> Plan {
        let command = &self.command;
        let scissor_mode = self.mode == GripMode::Scissor;
        let fingers = std::array::from_fn(|k| {
            let mut request = if command.individual_fingers {
                command.fingers[k]
            } else {
                command.fingers[0]
            };
            if scissor_mode && !command.individual_fingers {
                // In scissor mode finger A's request drives the scissor; the fingers stay open.
                request.position = 0;
            }
            if self.mode == GripMode::Pinch {
                request.position = request.position.min(PINCH_CLOSURE_CAP);
            }
            (true, request)
        });
        let scissor = if command.individual_scissor {
            (Some(f64::from(command.scissor.position)), command.scissor)
        } else if scissor_mode {
            let a = command.fingers[0];
            (
                Some(scissor_position_for_deg(scissor_mode_angle_deg(a.position))),
                a,
            )
        } else {
            (
                Some(self.scissor_target_of_mode(self.mode)),
                command.scissor,
            )
        };
        Plan { fingers, scissor }
    }

    fn init_status(&self) -> InitStatus {
        match self.lifecycle {
            Lifecycle::Booting { .. } | Lifecycle::Reset => InitStatus::Reset,
            Lifecycle::Activating { .. } => InitStatus::Activating,
            Lifecycle::ChangingMode { .. } => InitStatus::ChangingMode,
            Lifecycle::Ready | Lifecycle::AutoReleasing => InitStatus::Done,
            Lifecycle::Faulted { init, .. } => init,
        }
    }

    fn fault(&self) -> Fault {
        let command = &self.command;
        match self.lifecycle {
            Lifecycle::Booting { .. } => Fault::CommsNotReady,
            Lifecycle::Faulted { fault, .. } => fault,
            Lifecycle::AutoReleasing => Fault::AutoReleaseInProgress,
            Lifecycle::Reset if command.go_to => Fault::NotActivated,
            Lifecycle::Activating { .. } if command.go_to => Fault::ActivationPending,
            Lifecycle::ChangingMode { blocked_for, .. } if blocked_for > 0.0 => {
                Fault::ScissorInterference
            }
            Lifecycle::ChangingMode { .. } if command.go_to => Fault::ModeChangePending,
            _ => Fault::None,
        }
    }

    fn compute_status(&self) -> GripperStatus {
        let fingers: Vec<FingerOutput> = self
            .fingers
            .iter()
            .map(|f| {
                let mut probe = f.clone();
                probe.step(&self.model, 0.0, &FingerInput::default())
            })
            .collect();
        let scissor = ScissorOutput {
            angle: self.scissor_angle(),
            velocity: 0.0,
            max_torque: 0.0,
            position_byte: byte_of(self.scissor.position),
            detection: self.scissor.detection(),
        };
        self.compute_status_with(&fingers, &scissor)
    }

    fn compute_status_with(
        &self,
        fingers: &[FingerOutput],
        scissor: &ScissorOutput,
    ) -> GripperStatus {
        let ready = self.lifecycle == Lifecycle::Ready;
        let executing = ready && self.command.go_to;
        let motion = if !executing
            || !self.go_to_applied
            || fingers.iter().any(|f| f.state.is_moving())
            || self.scissor.moving
        {
            MotionStatus::Moving
        } else {
            match fingers.iter().filter(|f| f.state.stopped_early()).count() {
                0 => MotionStatus::AllAtRequest,
                n if n == fingers.len() => MotionStatus::AllStoppedEarly,
                _ => MotionStatus::SomeStoppedEarly,
            }
        };
        let detection = |k: usize| {
            fingers
                .get(k)
                .filter(|_| ready)
                .map_or(ObjectDetection::Moving, |f| f.detection)
        };
        let axis = |k: usize| AxisStatus {
            requested: self.requests[k],
            position: fingers.get(k).map_or(0, |f| f.position_byte),
            current: fingers.get(k).map_or(0, |f| f.current_byte),
        };
        let scissor_current = if self.scissor.moving {
            byte_of(self.model.free_motion_current * 100.0)
        } else {
            0
        };
        GripperStatus {
            activated: !matches!(self.lifecycle, Lifecycle::Reset | Lifecycle::Booting { .. }),
            mode: self.mode,
            go_to: executing,
            init: self.init_status(),
            motion,
            detection: [detection(0), detection(1), detection(2)],
            scissor_detection: if ready {
                scissor.detection
            } else {
                ObjectDetection::Moving
            },
            fault: self.fault(),
            fingers: [axis(0), axis(1), axis(2)],
            scissor: AxisStatus {
                requested: self.requests[3],
                position: scissor.position_byte,
                current: scissor_current,
            },
        }
    }
}

/// Per-step requests: `(go, request)` per finger, and the scissor's target (counts; `None`
/// holds it) with the request whose speed and force apply.
struct Plan {
    fingers: [(bool, AxisRequest); 3],
    scissor: (Option<f64>, AxisRequest),
}

/// Degrees of scissor angle per scissor position count.
fn scissor_degrees_per_count() -> f64 {
    scissor_angle_deg(1.0) - scissor_angle_deg(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    fn steps(gripper: &mut Gripper, seconds: f64, contacts: &GripperContacts) {
        for _ in 0..(seconds / DT).round() as usize {
            gripper.step(DT, contacts);
        }
    }

    #[test]
    fn lifecycle_walks_reset_activating_ready_changing_ready() {
        let model = GripperModel {
            activation_time: 0.5,
            ..GripperModel::default()
        };
        let mut gripper = Gripper::new(model);
        let none = GripperContacts::default();
        assert_eq!(gripper.lifecycle(), Lifecycle::Reset);
        gripper.command(&GripperCommand {
            activate: true,
            ..GripperCommand::default()
        });
        gripper.step(DT, &none);
        assert!(matches!(gripper.lifecycle(), Lifecycle::Activating { .. }));
        assert_eq!(gripper.status().init, InitStatus::Activating);
        steps(&mut gripper, 0.5, &none);
        assert_eq!(gripper.lifecycle(), Lifecycle::Ready);
        assert_eq!(gripper.status().init, InitStatus::Done);
        gripper.command(&GripperCommand {
            activate: true,
            mode: GripMode::Wide,
            ..GripperCommand::default()
        });
        gripper.step(DT, &none);
        assert!(matches!(
            gripper.lifecycle(),
            Lifecycle::ChangingMode {
                target: GripMode::Wide,
                ..
            }
        ));
        // No go-to pending: a mode change alone is not a fault.
        assert_eq!(gripper.status().fault, Fault::None);
        steps(&mut gripper, 1.0, &none);
        assert_eq!(gripper.lifecycle(), Lifecycle::Ready);
        assert_eq!(gripper.status().mode, GripMode::Wide);
    }

    #[test]
    fn mode_written_during_a_change_redirects_it() {
        let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
        let none = GripperContacts::default();
        let wide = GripperCommand {
            activate: true,
            mode: GripMode::Wide,
            ..GripperCommand::default()
        };
        gripper.command(&wide);
        steps(&mut gripper, 0.1, &none);
        gripper.command(&GripperCommand {
            mode: GripMode::Pinch,
            ..wide
        });
        steps(&mut gripper, 2.0, &none);
        assert_eq!(gripper.status().mode, GripMode::Pinch);
        assert!((gripper.scissor_angle().to_degrees() - 11.0).abs() < 1e-9);
    }

    #[test]
    fn scissor_rotations_are_opposite_for_b_and_c() {
        let out = ScissorOutput {
            angle: 0.2,
            velocity: 0.0,
            max_torque: 0.0,
            position_byte: 0,
            detection: ObjectDetection::AtRequest,
        };
        assert_eq!(out.rotation(FingerId::A), 0.0);
        assert_eq!(out.rotation(FingerId::B), 0.2);
        assert_eq!(out.rotation(FingerId::C), -0.2);
        assert_eq!(FingerId::ALL.map(FingerId::index), [0, 1, 2]);
    }

    #[test]
    fn blocked_scissor_reports_its_direction() {
        let mut axis = ScissorAxis::at(100.0);
        axis.step(Some(200.0), 100.0, true, DT);
        assert_eq!(axis.detection(), ObjectDetection::ContactClosing);
        axis.step(Some(0.0), 100.0, true, DT);
        assert_eq!(axis.detection(), ObjectDetection::ContactOpening);
        assert_eq!(axis.position, 100.0);
        axis.step(Some(0.0), 100.0, false, 0.5);
        assert_eq!(axis.detection(), ObjectDetection::Moving);
        axis.step(Some(0.0), 100.0, false, 0.5);
        assert_eq!(axis.detection(), ObjectDetection::AtRequest);
        assert_eq!(axis.position, 0.0);
    }

    #[test]
    fn gripper_state_round_trips_through_serde() {
        let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
        gripper.command(&GripperCommand::go(GripMode::Basic, 200, 255, 0));
        steps(&mut gripper, 0.7, &GripperContacts::default());
        let json = serde_json::to_string(&gripper).unwrap_or_default();
        let back: Result<Gripper, _> = serde_json::from_str(&json);
        assert_eq!(back.ok().as_ref(), Some(&gripper));
    }
}
