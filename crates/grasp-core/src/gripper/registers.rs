//! The gripper's control interface exactly as the real device exposes it (SPEC section 3):
//! 15 output (command) bytes, 15 input (status) bytes, their 16-bit big-endian Modbus
//! registers and the Modbus addressing.
//!
//! Decoding never panics: wrong lengths, set reserved bits and unknown codes are
//! [`RegisterError`]s.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Number of bytes of the command block and of the status block.
pub const BYTE_COUNT: usize = 15;
/// Number of 16-bit registers holding [`BYTE_COUNT`] bytes (the last low byte is padding).
pub const REGISTER_COUNT: usize = 8;

/// Modbus RTU slave id of the gripper.
pub const SLAVE_ID: u8 = 0x09;
/// Function code: read holding registers.
pub const FC_READ_HOLDING_REGISTERS: u8 = 0x03;
/// Function code: read input registers.
pub const FC_READ_INPUT_REGISTERS: u8 = 0x04;
/// Function code: write multiple registers.
pub const FC_WRITE_MULTIPLE_REGISTERS: u8 = 0x10;
/// First command (output) register of the Modbus RTU map.
pub const RTU_COMMAND_ADDRESS: u16 = 0x03E8;
/// First status (input) register of the Modbus RTU map.
pub const RTU_STATUS_ADDRESS: u16 = 0x07D0;

/// Why a byte or register block could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum RegisterError {
    /// The byte block does not have [`BYTE_COUNT`] bytes.
    #[error("expected {expected} bytes, got {found}")]
    WrongByteCount {
        /// Bytes required.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// The register block does not have [`REGISTER_COUNT`] registers.
    #[error("expected {expected} registers, got {found}")]
    WrongRegisterCount {
        /// Registers required.
        expected: usize,
        /// Registers given.
        found: usize,
    },
    /// Reserved bits are set in a byte.
    #[error("reserved bits {bits:#04x} set in byte {byte} (value {value:#04x})")]
    ReservedBits {
        /// Index of the byte.
        byte: usize,
        /// The reserved bits that were set.
        bits: u8,
        /// The whole byte.
        value: u8,
    },
    /// The fault byte holds a code the device does not define.
    #[error("unknown fault code {0:#04x}")]
    UnknownFault(u8),
    /// A Modbus frame is malformed.
    #[error("malformed Modbus frame: {0}")]
    Frame(String),
}

fn check_len(bytes: &[u8]) -> Result<&[u8; BYTE_COUNT], RegisterError> {
    bytes.try_into().map_err(|_| RegisterError::WrongByteCount {
        expected: BYTE_COUNT,
        found: bytes.len(),
    })
}

fn check_reserved(bytes: &[u8; BYTE_COUNT], byte: usize, used: u8) -> Result<(), RegisterError> {
    let value = bytes[byte];
    let bits = value & !used;
    if bits == 0 {
        Ok(())
    } else {
        Err(RegisterError::ReservedBits { byte, bits, value })
    }
}

/// Pack 15 bytes into 8 big-endian registers: register n = `byte[2n] << 8 | byte[2n+1]`, the
/// missing 16th byte is 0.
pub fn bytes_to_registers(bytes: &[u8; BYTE_COUNT]) -> [u16; REGISTER_COUNT] {
    let mut registers = [0u16; REGISTER_COUNT];
    for (n, register) in registers.iter_mut().enumerate() {
        let high = bytes[2 * n];
        let low = bytes.get(2 * n + 1).copied().unwrap_or(0);
        *register = u16::from_be_bytes([high, low]);
    }
    registers
}

/// Unpack registers into the 15 bytes. The padding byte (low byte of the last register) is
/// ignored: the device does not define it.
pub fn registers_to_bytes(registers: &[u16]) -> Result<[u8; BYTE_COUNT], RegisterError> {
    if registers.len() != REGISTER_COUNT {
        return Err(RegisterError::WrongRegisterCount {
            expected: REGISTER_COUNT,
            found: registers.len(),
        });
    }
    let mut bytes = [0u8; BYTE_COUNT];
    for (n, register) in registers.iter().enumerate() {
        let [high, low] = register.to_be_bytes();
        bytes[2 * n] = high;
        if let Some(slot) = bytes.get_mut(2 * n + 1) {
            *slot = low;
        }
    }
    Ok(bytes)
}

/// Grip mode (rMOD / gMOD, 2 bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum GripMode {
    /// Basic mode: scissor at 0, the general-purpose grip.
    #[default]
    Basic,
    /// Pinch mode: B and C turned towards each other, fingertip grasps.
    Pinch,
    /// Wide mode: B and C spread, for large objects.
    Wide,
    /// Scissor mode: B and C close on each other about the scissor axis.
    Scissor,
}

impl GripMode {
    /// All modes in register order.
    pub const ALL: [GripMode; 4] = [
        GripMode::Basic,
        GripMode::Pinch,
        GripMode::Wide,
        GripMode::Scissor,
    ];

    /// The mode's 2-bit code.
    pub fn bits(self) -> u8 {
        match self {
            GripMode::Basic => 0,
            GripMode::Pinch => 1,
            GripMode::Wide => 2,
            GripMode::Scissor => 3,
        }
    }

    /// The mode of a 2-bit code (higher bits are ignored: every code is defined).
    pub fn from_bits(bits: u8) -> Self {
        match bits & 0b11 {
            0 => GripMode::Basic,
            1 => GripMode::Pinch,
            2 => GripMode::Wide,
            _ => GripMode::Scissor,
        }
    }
}

/// Position, speed and force request of one axis (a finger or the scissor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct AxisRequest {
    /// Requested position, 0 open to 255 closed.
    pub position: u8,
    /// Speed, 0 slowest to 255 fastest.
    pub speed: u8,
    /// Force, 0 weakest to 255 strongest.
    pub force: u8,
}

impl AxisRequest {
    /// A request from its three bytes.
    pub const fn new(position: u8, speed: u8, force: u8) -> Self {
        AxisRequest {
            position,
            speed,
            force,
        }
    }
}

/// The command (output) block: what the controller writes to the gripper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct GripperCommand {
    /// rACT: 0 reset, 1 activate.
    pub activate: bool,
    /// rMOD: grip mode.
    pub mode: GripMode,
    /// rGTO: 0 stop, 1 go to the requested positions.
    pub go_to: bool,
    /// rATR: 1 starts the automatic (emergency) release.
    pub auto_release: bool,
    /// rICF: 1 controls fingers A, B and C individually; 0 makes B and C follow A's request.
    pub individual_fingers: bool,
    /// rICS: 1 controls the scissor axis individually; 0 lets the grip mode set it.
    pub individual_scissor: bool,
    /// rPR/rSP/rFR of fingers A, B, C (index 0, 1, 2).
    pub fingers: [AxisRequest; 3],
    /// rPRS/rSPS/rFRS of the scissor axis.
    pub scissor: AxisRequest,
}

const ACT_BIT: u8 = 1 << 0;
const MOD_SHIFT: u8 = 1;
const MOD_MASK: u8 = 0b11 << MOD_SHIFT;
const GTO_BIT: u8 = 1 << 3;
const ATR_BIT: u8 = 1 << 4;
const ICF_BIT: u8 = 1 << 2;
const ICS_BIT: u8 = 1 << 3;
const IMC_SHIFT: u8 = 4;
const STA_SHIFT: u8 = 6;
const FAULT_MASK: u8 = 0x0F;

fn flag(set: bool, bit: u8) -> u8 {
    if set {
        bit
    } else {
        0
    }
}

impl GripperCommand {
    /// An activated command in `mode` that sends all fingers (following A) to `position` with
    /// `speed` and `force`; the scissor is left to the mode.
    pub fn go(mode: GripMode, position: u8, speed: u8, force: u8) -> Self {
        let axis = AxisRequest::new(position, speed, force);
        GripperCommand {
            activate: true,
            mode,
            go_to: true,
            fingers: [axis; 3],
            scissor: AxisRequest::new(0, speed, force),
            ..GripperCommand::default()
        }
    }

    /// The 15 command bytes.
    pub fn to_bytes(&self) -> [u8; BYTE_COUNT] {
        let mut bytes = [0u8; BYTE_COUNT];
        bytes[0] = flag(self.activate, ACT_BIT)
            | (self.mode.bits() << MOD_SHIFT)
            | flag(self.go_to, GTO_BIT)
            | flag(self.auto_release, ATR_BIT);
        bytes[1] = flag(self.individual_fingers, ICF_BIT) | flag(self.individual_scissor, ICS_BIT);
        let axes = self.fingers.iter().chain(std::iter::once(&self.scissor));
        for (k, axis) in axes.enumerate() {
            bytes[3 + 3 * k] = axis.position;
            bytes[4 + 3 * k] = axis.speed;
            bytes[5 + 3 * k] = axis.force;
        }
        bytes
    }

    /// Decode the 15 command bytes; reserved bits (byte 0 bits 5-7, byte 1 bits 0-1 and 4-7,
    /// all of byte 2) must be clear.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RegisterError> {
        let bytes = check_len(bytes)?;
        check_reserved(bytes, 0, ACT_BIT | MOD_MASK | GTO_BIT | ATR_BIT)?;
        check_reserved(bytes, 1, ICF_BIT | ICS_BIT)?;
        check_reserved(bytes, 2, 0)?;
        let axis =
            |k: usize| AxisRequest::new(bytes[3 + 3 * k], bytes[4 + 3 * k], bytes[5 + 3 * k]);
        Ok(GripperCommand {
            activate: bytes[0] & ACT_BIT != 0,
            mode: GripMode::from_bits(bytes[0] >> MOD_SHIFT),
            go_to: bytes[0] & GTO_BIT != 0,
            auto_release: bytes[0] & ATR_BIT != 0,
            individual_fingers: bytes[1] & ICF_BIT != 0,
            individual_scissor: bytes[1] & ICS_BIT != 0,
            fingers: [axis(0), axis(1), axis(2)],
            scissor: axis(3),
        })
    }

    /// The 8 command registers.
    pub fn to_registers(&self) -> [u16; REGISTER_COUNT] {
        bytes_to_registers(&self.to_bytes())
    }

    /// Decode the 8 command registers.
    pub fn from_registers(registers: &[u16]) -> Result<Self, RegisterError> {
        Self::from_bytes(&registers_to_bytes(registers)?)
    }
}

/// Activation and mode-change status (gIMC).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum InitStatus {
    /// 0: gripper in reset (or automatic release).
    #[default]
    Reset,
    /// 1: activation in progress.
    Activating,
    /// 2: mode change in progress.
    ChangingMode,
    /// 3: activation and mode change completed.
    Done,
}

impl InitStatus {
    fn bits(self) -> u8 {
        match self {
            InitStatus::Reset => 0,
            InitStatus::Activating => 1,
            InitStatus::ChangingMode => 2,
            InitStatus::Done => 3,
        }
    }

    fn from_bits(bits: u8) -> Self {
        match bits & 0b11 {
            0 => InitStatus::Reset,
            1 => InitStatus::Activating,
            2 => InitStatus::ChangingMode,
            _ => InitStatus::Done,
        }
    }
}

/// Overall motion status (gSTA).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum MotionStatus {
    /// 0: gripper in motion towards the requested position (or not executing a request).
    #[default]
    Moving,
    /// 1: one or two fingers stopped before the requested position.
    SomeStoppedEarly,
    /// 2: all fingers stopped before the requested position.
    AllStoppedEarly,
    /// 3: all fingers at the requested position.
    AllAtRequest,
}

impl MotionStatus {
    fn bits(self) -> u8 {
        match self {
            MotionStatus::Moving => 0,
            MotionStatus::SomeStoppedEarly => 1,
            MotionStatus::AllStoppedEarly => 2,
            MotionStatus::AllAtRequest => 3,
        }
    }

    fn from_bits(bits: u8) -> Self {
        match bits & 0b11 {
            0 => MotionStatus::Moving,
            1 => MotionStatus::SomeStoppedEarly,
            2 => MotionStatus::AllStoppedEarly,
            _ => MotionStatus::AllAtRequest,
        }
    }
}

/// Object detection status of one axis (gDTA, gDTB, gDTC, gDTS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum ObjectDetection {
    /// 0: in motion towards the requested position.
    #[default]
    Moving,
    /// 1: stopped by a contact while opening.
    ContactOpening,
    /// 2: stopped by a contact while closing.
    ContactClosing,
    /// 3: at the requested position.
    AtRequest,
}

impl ObjectDetection {
    /// The 2-bit code.
    pub fn bits(self) -> u8 {
        match self {
            ObjectDetection::Moving => 0,
            ObjectDetection::ContactOpening => 1,
            ObjectDetection::ContactClosing => 2,
            ObjectDetection::AtRequest => 3,
        }
    }

    /// The status of a 2-bit code (higher bits ignored).
    pub fn from_bits(bits: u8) -> Self {
        match bits & 0b11 {
            0 => ObjectDetection::Moving,
            1 => ObjectDetection::ContactOpening,
            2 => ObjectDetection::ContactClosing,
            _ => ObjectDetection::AtRequest,
        }
    }
}

/// Fault status (gFLT), the codes of the Robotiq manual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Fault {
    /// 0x00: no fault.
    #[default]
    None,
    /// 0x05: action delayed, the activation must complete first.
    ActivationPending,
    /// 0x06: action delayed, the mode change must complete first.
    ModeChangePending,
    /// 0x07: the activation bit must be set before any action.
    NotActivated,
    /// 0x09: the communication chip is not ready (booting).
    CommsNotReady,
    /// 0x0A: mode change fault, scissor interference (for less than 20 s).
    ScissorInterference,
    /// 0x0B: automatic release in progress.
    AutoReleaseInProgress,
    /// 0x0D: activation fault (interference during activation); reset required.
    ActivationFault,
    /// 0x0E: mode change fault, scissor interference for more than 20 s; reset required.
    ScissorInterferenceMajor,
    /// 0x0F: automatic release completed; reset and activation required.
    AutoReleaseDone,
}

impl Fault {
    /// The fault code.
    pub fn code(self) -> u8 {
        match self {
            Fault::None => 0x00,
            Fault::ActivationPending => 0x05,
            Fault::ModeChangePending => 0x06,
            Fault::NotActivated => 0x07,
            Fault::CommsNotReady => 0x09,
            Fault::ScissorInterference => 0x0A,
            Fault::AutoReleaseInProgress => 0x0B,
            Fault::ActivationFault => 0x0D,
            Fault::ScissorInterferenceMajor => 0x0E,
            Fault::AutoReleaseDone => 0x0F,
        }
    }

    /// The fault of a code; codes the device does not define are an error.
    pub fn from_code(code: u8) -> Result<Self, RegisterError> {
        Ok(match code {
            0x00 => Fault::None,
            0x05 => Fault::ActivationPending,
            0x06 => Fault::ModeChangePending,
            0x07 => Fault::NotActivated,
            0x09 => Fault::CommsNotReady,
            0x0A => Fault::ScissorInterference,
            0x0B => Fault::AutoReleaseInProgress,
            0x0D => Fault::ActivationFault,
            0x0E => Fault::ScissorInterferenceMajor,
            0x0F => Fault::AutoReleaseDone,
            other => return Err(RegisterError::UnknownFault(other)),
        })
    }

    /// Whether the fault latches until a reset (rACT = 0): the manual's major faults.
    pub fn needs_reset(self) -> bool {
        matches!(
            self,
            Fault::ActivationFault | Fault::ScissorInterferenceMajor | Fault::AutoReleaseDone
        )
    }

    /// Every fault, in code order.
    pub const ALL: [Fault; 10] = [
        Fault::None,
        Fault::ActivationPending,
        Fault::ModeChangePending,
        Fault::NotActivated,
        Fault::CommsNotReady,
        Fault::ScissorInterference,
        Fault::AutoReleaseInProgress,
        Fault::ActivationFault,
        Fault::ScissorInterferenceMajor,
        Fault::AutoReleaseDone,
    ];
}

/// Echoed request, actual position and current of one axis (gPR, gPO, gCU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct AxisStatus {
    /// gPR: the position request the axis is executing.
    pub requested: u8,
    /// gPO: actual motor position, 0 open to 255 closed.
    pub position: u8,
    /// gCU: motor current, about 10 mA per count.
    pub current: u8,
}

/// The status (input) block: what the gripper reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct GripperStatus {
    /// gACT: activation accepted.
    pub activated: bool,
    /// gMOD: current grip mode.
    pub mode: GripMode,
    /// gGTO: executing a go-to request.
    pub go_to: bool,
    /// gIMC: activation and mode-change status.
    pub init: InitStatus,
    /// gSTA: overall motion status.
    pub motion: MotionStatus,
    /// gDTA, gDTB, gDTC: object detection of fingers A, B, C.
    pub detection: [ObjectDetection; 3],
    /// gDTS: object detection of the scissor axis.
    pub scissor_detection: ObjectDetection,
    /// gFLT: fault status.
    pub fault: Fault,
    /// gPR/gPO/gCU of fingers A, B, C.
    pub fingers: [AxisStatus; 3],
    /// gPRS/gPOS/gCUS of the scissor axis.
    pub scissor: AxisStatus,
}

impl GripperStatus {
    /// The 15 status bytes.
    pub fn to_bytes(&self) -> [u8; BYTE_COUNT] {
        let mut bytes = [0u8; BYTE_COUNT];
        bytes[0] = flag(self.activated, ACT_BIT)
            | (self.mode.bits() << MOD_SHIFT)
            | flag(self.go_to, GTO_BIT)
            | (self.init.bits() << IMC_SHIFT)
            | (self.motion.bits() << STA_SHIFT);
        bytes[1] = self.detection[0].bits()
            | (self.detection[1].bits() << 2)
            | (self.detection[2].bits() << 4)
            | (self.scissor_detection.bits() << 6);
        bytes[2] = self.fault.code();
        let axes = self.fingers.iter().chain(std::iter::once(&self.scissor));
        for (k, axis) in axes.enumerate() {
            bytes[3 + 3 * k] = axis.requested;
            bytes[4 + 3 * k] = axis.position;
            bytes[5 + 3 * k] = axis.current;
        }
        bytes
    }

    /// Decode the 15 status bytes; byte 2's high nibble is reserved and the fault code must be
    /// one the device defines.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RegisterError> {
        let bytes = check_len(bytes)?;
        check_reserved(bytes, 2, FAULT_MASK)?;
        let axis = |k: usize| AxisStatus {
            requested: bytes[3 + 3 * k],
            position: bytes[4 + 3 * k],
            current: bytes[5 + 3 * k],
        };
        let b0 = bytes[0];
        let b1 = bytes[1];
        Ok(GripperStatus {
            activated: b0 & ACT_BIT != 0,
            mode: GripMode::from_bits(b0 >> MOD_SHIFT),
            go_to: b0 & GTO_BIT != 0,
            init: InitStatus::from_bits(b0 >> IMC_SHIFT),
            motion: MotionStatus::from_bits(b0 >> STA_SHIFT),
            detection: [
                ObjectDetection::from_bits(b1),
                ObjectDetection::from_bits(b1 >> 2),
                ObjectDetection::from_bits(b1 >> 4),
            ],
            scissor_detection: ObjectDetection::from_bits(b1 >> 6),
            fault: Fault::from_code(bytes[2])?,
            fingers: [axis(0), axis(1), axis(2)],
            scissor: axis(3),
        })
    }

    /// The 8 status registers.
    pub fn to_registers(&self) -> [u16; REGISTER_COUNT] {
        bytes_to_registers(&self.to_bytes())
    }

    /// Decode the 8 status registers.
    pub fn from_registers(registers: &[u16]) -> Result<Self, RegisterError> {
        Self::from_bytes(&registers_to_bytes(registers)?)
    }
}

/// Modbus addressing of one gripper: slave id and the first command and status registers.
///
/// Modbus RTU uses 0x03E8 / 0x07D0; Modbus TCP examples use either those or address 0 for
/// both blocks, so the addresses are data, not constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ModbusMap {
    /// Slave (unit) id.
    pub slave: u8,
    /// First command register (written with FC16).
    pub command_address: u16,
    /// First status register (read with FC03 or FC04).
    pub status_address: u16,
}

impl Default for ModbusMap {
    fn default() -> Self {
        Self::RTU
    }
}

impl ModbusMap {
    /// The Modbus RTU map of the manual: slave 0x09, commands at 0x03E8, status at 0x07D0.
    pub const RTU: ModbusMap = ModbusMap {
        slave: SLAVE_ID,
        command_address: RTU_COMMAND_ADDRESS,
        status_address: RTU_STATUS_ADDRESS,
    };

    /// The zero-based map some Modbus TCP examples use: both blocks at address 0.
    pub const ZERO_BASED: ModbusMap = ModbusMap {
        slave: SLAVE_ID,
        command_address: 0,
        status_address: 0,
    };

    /// PDU (function code and data, no slave id or CRC) writing a whole command with FC16.
    pub fn write_command_pdu(&self, command: &GripperCommand) -> Vec<u8> {
        let mut pdu = Vec::with_capacity(6 + 2 * REGISTER_COUNT);
        pdu.push(FC_WRITE_MULTIPLE_REGISTERS);
        pdu.extend_from_slice(&self.command_address.to_be_bytes());
        pdu.extend_from_slice(&(REGISTER_COUNT as u16).to_be_bytes());
        pdu.push((2 * REGISTER_COUNT) as u8);
        for register in command.to_registers() {
            pdu.extend_from_slice(&register.to_be_bytes());
        }
        pdu
    }

    /// PDU reading the whole status block with `function` (FC03 or FC04).
    pub fn read_status_pdu(&self, function: u8) -> [u8; 5] {
        let [address_high, address_low] = self.status_address.to_be_bytes();
        [function, address_high, address_low, 0, REGISTER_COUNT as u8]
    }

    /// Decode the response PDU to [`ModbusMap::read_status_pdu`]: function code, byte count,
    /// then the registers.
    pub fn decode_status_response(&self, pdu: &[u8]) -> Result<GripperStatus, RegisterError> {
        let (function, byte_count, data) = match pdu {
            [function, count, data @ ..] => (*function, usize::from(*count), data),
            _ => return Err(RegisterError::Frame(format!("{} byte PDU", pdu.len()))),
        };
        if function != FC_READ_HOLDING_REGISTERS && function != FC_READ_INPUT_REGISTERS {
            return Err(RegisterError::Frame(format!(
                "function code {function:#04x} is not a register read"
            )));
        }
        if byte_count != data.len() || byte_count % 2 != 0 {
            return Err(RegisterError::Frame(format!(
                "byte count {byte_count} does not match {} data bytes",
                data.len()
            )));
        }
        let registers: Vec<u16> = data
            .chunks_exact(2)
            .map(|pair| u16::from_be_bytes([pair[0], pair[1]]))
            .collect();
        GripperStatus::from_registers(&registers)
    }

    /// A Modbus RTU frame: slave id, `pdu`, CRC-16/MODBUS (low byte first).
    pub fn rtu_frame(&self, pdu: &[u8]) -> Vec<u8> {
        let mut frame = Vec::with_capacity(pdu.len() + 3);
        frame.push(self.slave);
        frame.extend_from_slice(pdu);
        let crc = crc16_modbus(&frame);
        frame.extend_from_slice(&crc.to_le_bytes());
        frame
    }
}

/// CRC-16/MODBUS (polynomial 0xA001 reflected, initial 0xFFFF).
pub fn crc16_modbus(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &byte in data {
        crc ^= u16::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xA001
            } else {
                crc >> 1
            };
        }
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_axis(rng: &mut ChaCha8Rng) -> AxisRequest {
        AxisRequest::new(rng.random(), rng.random(), rng.random())
    }

    pub(crate) fn random_command(rng: &mut ChaCha8Rng) -> GripperCommand {
        GripperCommand {
            activate: rng.random(),
            mode: GripMode::from_bits(rng.random()),
            go_to: rng.random(),
            auto_release: rng.random(),
            individual_fingers: rng.random(),
            individual_scissor: rng.random(),
            fingers: [random_axis(rng), random_axis(rng), random_axis(rng)],
            scissor: random_axis(rng),
        }
    }

    pub(crate) fn random_status(rng: &mut ChaCha8Rng) -> GripperStatus {
        let axis = |rng: &mut ChaCha8Rng| AxisStatus {
            requested: rng.random(),
            position: rng.random(),
            current: rng.random(),
        };
        GripperStatus {
            activated: rng.random(),
            mode: GripMode::from_bits(rng.random()),
            go_to: rng.random(),
            init: InitStatus::from_bits(rng.random()),
            motion: MotionStatus::from_bits(rng.random()),
            detection: [
                ObjectDetection::from_bits(rng.random()),
                ObjectDetection::from_bits(rng.random()),
                ObjectDetection::from_bits(rng.random()),
            ],
            scissor_detection: ObjectDetection::from_bits(rng.random()),
            fault: Fault::ALL[rng.random_range(0..Fault::ALL.len())],
            fingers: [axis(rng), axis(rng), axis(rng)],
            scissor: axis(rng),
        }
    }

    #[test]
    fn random_round_trips() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let command = random_command(&mut rng);
            assert_eq!(GripperCommand::from_bytes(&command.to_bytes()), Ok(command));
            assert_eq!(
                GripperCommand::from_registers(&command.to_registers()),
                Ok(command)
            );
            let status = random_status(&mut rng);
            assert_eq!(GripperStatus::from_bytes(&status.to_bytes()), Ok(status));
            assert_eq!(
                GripperStatus::from_registers(&status.to_registers()),
                Ok(status)
            );
        }
    }

    #[test]
    fn command_bits_sit_where_the_manual_puts_them() {
        // rACT = 1, rMOD = pinch (01), rGTO = 1: 0b0000_1011.
        let command = GripperCommand {
            activate: true,
            mode: GripMode::Pinch,
            go_to: true,
            ..GripperCommand::default()
        };
        assert_eq!(command.to_bytes()[0], 0x0B);
        let command = GripperCommand {
            mode: GripMode::Scissor,
            auto_release: true,
            individual_fingers: true,
            individual_scissor: true,
            fingers: [
                AxisRequest::new(1, 2, 3),
                AxisRequest::new(4, 5, 6),
                AxisRequest::new(7, 8, 9),
            ],
            scissor: AxisRequest::new(10, 11, 12),
            ..GripperCommand::default()
        };
        assert_eq!(
            command.to_bytes(),
            [0x16, 0x0C, 0x00, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
        );
        assert_eq!(
            command.to_registers(),
            [0x160C, 0x0001, 0x0203, 0x0405, 0x0607, 0x0809, 0x0A0B, 0x0C00]
        );
    }

    #[test]
    fn status_bits_sit_where_the_manual_puts_them() {
        // The classic "activated, all at target" status: gACT 1, gGTO 1, gIMC 3, gSTA 3 = 0xF9.
        let bytes = [
            0xF9,
            0b10_01_11_10,
            0x0B,
            10,
            20,
            30,
            40,
            50,
            60,
            70,
            80,
            90,
            100,
            110,
            120,
        ];
        let status = GripperStatus::from_bytes(&bytes).expect("valid status");
        assert!(status.activated && status.go_to);
        assert_eq!(status.mode, GripMode::Basic);
        assert_eq!(status.init, InitStatus::Done);
        assert_eq!(status.motion, MotionStatus::AllAtRequest);
        assert_eq!(
            status.detection,
            [
                ObjectDetection::ContactClosing,
                ObjectDetection::AtRequest,
                ObjectDetection::ContactOpening
            ]
        );
        assert_eq!(status.scissor_detection, ObjectDetection::ContactClosing);
        assert_eq!(status.fault, Fault::AutoReleaseInProgress);
        assert_eq!(
            status.fingers[1],
            AxisStatus {
                requested: 40,
                position: 50,
                current: 60
            }
        );
        assert_eq!(status.scissor.current, 120);
        assert_eq!(status.to_bytes(), bytes);
        // gMOD wide (10) and gIMC changing mode (10), gSTA 1: 0b01_10_0_10_1.
        let status = GripperStatus {
            activated: true,
            mode: GripMode::Wide,
            init: InitStatus::ChangingMode,
            motion: MotionStatus::SomeStoppedEarly,
            ..GripperStatus::default()
        };
        assert_eq!(status.to_bytes()[0], 0b0110_0101);
    }

    #[test]
    fn bad_data_is_an_error_not_a_panic() {
        assert_eq!(
            GripperCommand::from_bytes(&[0; 14]),
            Err(RegisterError::WrongByteCount {
                expected: 15,
                found: 14
            })
        );
        assert!(GripperStatus::from_bytes(&[0; 16]).is_err());
        assert_eq!(
            GripperCommand::from_registers(&[0; 7]),
            Err(RegisterError::WrongRegisterCount {
                expected: 8,
                found: 7
            })
        );
        let mut bytes = [0u8; 15];
        bytes[0] = 0x20;
        assert_eq!(
            GripperCommand::from_bytes(&bytes),
            Err(RegisterError::ReservedBits {
                byte: 0,
                bits: 0x20,
                value: 0x20
            })
        );
        bytes[0] = 0;
        bytes[1] = 0x01;
        assert!(matches!(
            GripperCommand::from_bytes(&bytes),
            Err(RegisterError::ReservedBits { byte: 1, .. })
        ));
        bytes[1] = 0;
        bytes[2] = 0x80;
        assert!(matches!(
            GripperCommand::from_bytes(&bytes),
            Err(RegisterError::ReservedBits { byte: 2, .. })
        ));
        let mut status = [0u8; 15];
        status[2] = 0x08;
        assert_eq!(
            GripperStatus::from_bytes(&status),
            Err(RegisterError::UnknownFault(0x08))
        );
        status[2] = 0x15;
        assert!(matches!(
            GripperStatus::from_bytes(&status),
            Err(RegisterError::ReservedBits { byte: 2, .. })
        ));
        for code in 0..=0x0Fu8 {
            match Fault::from_code(code) {
                Ok(fault) => assert_eq!(fault.code(), code),
                Err(error) => assert_eq!(error, RegisterError::UnknownFault(code)),
            }
        }
        // The padding byte is ignored.
        let mut registers = GripperCommand::default().to_registers();
        registers[7] |= 0x00FF;
        assert_eq!(
            GripperCommand::from_registers(&registers),
            Ok(GripperCommand::default())
        );
    }

    #[test]
    fn modbus_frames() {
        // The textbook CRC check value: 01 03 00 00 00 0A -> C5 CD.
        assert_eq!(crc16_modbus(&[0x01, 0x03, 0x00, 0x00, 0x00, 0x0A]), 0xCDC5);
        // Robotiq manual: reading the first status register, 09 03 07 D0 00 01 85 CF.
        let map = ModbusMap::RTU;
        let frame = map.rtu_frame(&[FC_READ_HOLDING_REGISTERS, 0x07, 0xD0, 0x00, 0x01]);
        assert_eq!(frame, [0x09, 0x03, 0x07, 0xD0, 0x00, 0x01, 0x85, 0xCF]);
        assert_eq!(
            map.read_status_pdu(FC_READ_INPUT_REGISTERS),
            [0x04, 0x07, 0xD0, 0x00, 0x08]
        );
        assert_eq!(
            ModbusMap::ZERO_BASED.read_status_pdu(0x03),
            [0x03, 0, 0, 0, 8]
        );
        let command = GripperCommand::go(GripMode::Basic, 255, 255, 128);
        let pdu = map.write_command_pdu(&command);
        assert_eq!(&pdu[..6], &[0x10, 0x03, 0xE8, 0x00, 0x08, 0x10]);
        assert_eq!(pdu.len(), 6 + 16);
        assert_eq!(pdu[6], 0x09); // rACT + rGTO
        let status = GripperStatus {
            activated: true,
            fault: Fault::NotActivated,
            ..GripperStatus::default()
        };
        let mut response = vec![0x03, 16];
        for register in status.to_registers() {
            response.extend_from_slice(&register.to_be_bytes());
        }
        assert_eq!(map.decode_status_response(&response), Ok(status));
        assert!(map.decode_status_response(&response[..5]).is_err());
        assert!(map.decode_status_response(&[0x10, 0]).is_err());
        assert!(map.decode_status_response(&[]).is_err());
    }
}
