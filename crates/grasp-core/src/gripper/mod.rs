//! The Robotiq 3-Finger Adaptive Gripper: its control interface and finger state machine.
//!
//! - [`registers`]: the Modbus command and status blocks, bit for bit as the real device.
//! - [`model`]: dimensions, masses, joint ranges, byte-to-physics mappings, grip-mode scissor
//!   angles and the empty-closing reference curve (thesis eq. 4.4.4).
//! - [`finger`]: the per-finger closing state machine (thesis Fig. 4.10).
//! - [`controller`]: the whole device ([`Gripper`]): activation, modes, go-to, individual
//!   control, overall status and faults.
//! - [`modbus`]: the device as a Modbus server: the requests it answers, the register map of
//!   both address bases and the exceptions ([`ModbusRegisters`]).
//!
//! Nothing here depends on a physics engine. A simulation writes a [`GripperCommand`], calls
//! [`Gripper::step`] each control step with per-phalanx contact flags and applies the joint
//! targets and torque limits of the returned [`GripperOutputs`] to its joints.

pub mod controller;
pub mod finger;
pub mod modbus;
pub mod model;
pub mod registers;

pub use controller::{
    FingerId, Gripper, GripperContacts, GripperOutputs, Lifecycle, ScissorOutput,
};
pub use finger::{
    Finger, FingerInput, FingerOutput, FingerState, JointCommand, Transition, TransitionCause,
};
pub use modbus::{
    ModbusException, ModbusRegisters, ReadFunction, RegisterRequest, RegisterResponse,
};
pub use model::{empty_close_reference, empty_close_reference_deg, GripperModel};
pub use registers::{
    AxisRequest, AxisStatus, Fault, GripMode, GripperCommand, GripperStatus, InitStatus, ModbusMap,
    MotionStatus, ObjectDetection, RegisterError,
};
