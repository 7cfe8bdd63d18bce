//! The gripper as a Modbus server sees it: which requests the device answers, which registers
//! an address reaches, and the exception every other request gets.
//!
//! The device holds two blocks of [`REGISTER_COUNT`] registers: the command (output) block it
//! is written and the status (input) block it reports. Clients in the field reach them at two
//! address bases (SPEC section 3):
//!
//! | function | address base | block |
//! | --- | --- | --- |
//! | FC16 write multiple registers | 0 or [`RTU_COMMAND_ADDRESS`] (0x03E8) | command |
//! | FC03 read holding / FC04 read input registers | 0 or [`RTU_STATUS_ADDRESS`] (0x07D0) | status |
//! | FC03 / FC04 | [`RTU_COMMAND_ADDRESS`] (0x03E8) | command, read back |
//!
//! A request may cover part of a block (the manual's own activation example writes three
//! registers at 0x03E8); a write changes only the registers it names, and the whole command
//! block then takes effect. The checks follow the order of the Modbus application protocol
//! (V1.1b3, section 6): function code, then quantity and byte count
//! ([`ModbusException::IllegalDataValue`]), then address range
//! ([`ModbusException::IllegalDataAddress`]), then the value written (a command with reserved
//! bits set is refused with [`ModbusException::IllegalDataValue`] and changes nothing).
//!
//! Nothing here knows of a transport: [`RegisterRequest::from_pdu`] reads a protocol data unit
//! (function code and data, the same in Modbus TCP and RTU), [`ModbusRegisters::handle`]
//! answers it.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::registers::{
    GripperCommand, GripperStatus, FC_READ_HOLDING_REGISTERS, FC_READ_INPUT_REGISTERS,
    FC_WRITE_MULTIPLE_REGISTERS, REGISTER_COUNT, RTU_COMMAND_ADDRESS, RTU_STATUS_ADDRESS,
};

/// Most registers one read may ask for (Modbus application protocol, FC03 and FC04).
pub const MAX_READ_QUANTITY: u16 = 125;
/// Most registers one write may carry (Modbus application protocol, FC16).
pub const MAX_WRITE_QUANTITY: u16 = 123;
/// Longest protocol data unit of Modbus: function code and 252 data bytes.
pub const MAX_PDU_LEN: usize = 253;

/// A Modbus exception the device answers with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Error, Serialize, Deserialize)]
pub enum ModbusException {
    /// 0x01: the function code is not one the device implements (FC03, FC04, FC16).
    #[error("illegal function (exception 0x01)")]
    IllegalFunction,
    /// 0x02: the registers asked for do not all lie in one block.
    #[error("illegal data address (exception 0x02)")]
    IllegalDataAddress,
    /// 0x03: a quantity or byte count out of range or inconsistent, or a command value the
    /// device does not define (reserved bits set).
    #[error("illegal data value (exception 0x03)")]
    IllegalDataValue,
    /// 0x04: the device failed while serving the request (the simulation stopped).
    #[error("server device failure (exception 0x04)")]
    ServerDeviceFailure,
    /// 0x06: the device cannot take the request now (too many requests queued).
    #[error("server device busy (exception 0x06)")]
    ServerDeviceBusy,
}

impl ModbusException {
    /// The exception code byte.
    pub fn code(self) -> u8 {
        match self {
            ModbusException::IllegalFunction => 0x01,
            ModbusException::IllegalDataAddress => 0x02,
            ModbusException::IllegalDataValue => 0x03,
            ModbusException::ServerDeviceFailure => 0x04,
            ModbusException::ServerDeviceBusy => 0x06,
        }
    }

    /// The exception response PDU to a request with function code `function`: the function
    /// code with its high bit set, then the exception code.
    pub fn response_pdu(self, function: u8) -> [u8; 2] {
        [function | 0x80, self.code()]
    }
}

/// Which register read a client used (the device answers both the same way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ReadFunction {
    /// FC03, read holding registers.
    Holding,
    /// FC04, read input registers.
    Input,
}

impl ReadFunction {
    /// The function code.
    pub fn code(self) -> u8 {
        match self {
            ReadFunction::Holding => FC_READ_HOLDING_REGISTERS,
            ReadFunction::Input => FC_READ_INPUT_REGISTERS,
        }
    }
}

/// A request the device implements, decoded but not yet checked against its register map.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RegisterRequest {
    /// FC03 or FC04: `quantity` registers from `address`.
    Read {
        /// FC03 or FC04.
        function: ReadFunction,
        /// First register.
        address: u16,
        /// Registers asked for.
        quantity: u16,
    },
    /// FC16: `values` written from `address`.
    Write {
        /// First register.
        address: u16,
        /// The registers written, in order.
        values: Vec<u16>,
    },
}

impl RegisterRequest {
    /// The function code of the request.
    pub fn function_code(&self) -> u8 {
        match self {
            RegisterRequest::Read { function, .. } => function.code(),
            RegisterRequest::Write { .. } => FC_WRITE_MULTIPLE_REGISTERS,
        }
    }

    /// Decodes a request PDU (function code and data). A function code other than FC03, FC04
    /// and FC16 is [`ModbusException::IllegalFunction`] (whatever follows it); a PDU of a
    /// wrong length, or an FC16 whose byte count is not its data length or not twice its
    /// quantity, is [`ModbusException::IllegalDataValue`]. The quantity's range and the
    /// addresses are checked by [`ModbusRegisters::handle`].
    pub fn from_pdu(pdu: &[u8]) -> Result<Self, ModbusException> {
        let word = |i: usize| u16::from_be_bytes([pdu[i], pdu[i + 1]]);
        match pdu.first().copied() {
            Some(FC_READ_HOLDING_REGISTERS | FC_READ_INPUT_REGISTERS) => {
                if pdu.len() != 5 {
                    return Err(ModbusException::IllegalDataValue);
                }
                let function = if pdu[0] == FC_READ_HOLDING_REGISTERS {
                    ReadFunction::Holding
                } else {
                    ReadFunction::Input
                };
                Ok(RegisterRequest::Read {
                    function,
                    address: word(1),
                    quantity: word(3),
                })
            }
            Some(FC_WRITE_MULTIPLE_REGISTERS) => {
                if pdu.len() < 6 || pdu.len() > MAX_PDU_LEN {
                    return Err(ModbusException::IllegalDataValue);
                }
                let (address, quantity) = (word(1), word(3));
                let byte_count = usize::from(pdu[5]);
                if byte_count != pdu.len() - 6 || byte_count != 2 * usize::from(quantity) {
                    return Err(ModbusException::IllegalDataValue);
                }
                let values = pdu[6..]
                    .chunks_exact(2)
                    .map(|pair| u16::from_be_bytes([pair[0], pair[1]]))
                    .collect();
                Ok(RegisterRequest::Write { address, values })
            }
            _ => Err(ModbusException::IllegalFunction),
        }
    }
}

/// What the device answers to a [`RegisterRequest`] it accepted.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RegisterResponse {
    /// The registers read.
    Read(Vec<u16>),
    /// The write was applied: its first register and quantity (the FC16 echo); `command` is the
    /// whole command block now in force.
    Written {
        /// First register written.
        address: u16,
        /// Registers written.
        quantity: u16,
        /// The command block after the write.
        command: GripperCommand,
    },
}

/// The two register blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Block {
    /// The command (output) registers.
    Command,
    /// The status (input) registers.
    Status,
}

/// Where `[address, address + quantity)` lies among `windows` (base, block): the block and
/// the offset of `address` in it.
fn locate(address: u16, quantity: u16, windows: &[(u16, Block)]) -> Option<(Block, usize)> {
    windows.iter().find_map(|&(base, block)| {
        let offset = usize::from(address.checked_sub(base)?);
        (offset + usize::from(quantity) <= REGISTER_COUNT).then_some((block, offset))
    })
}

/// Address windows of the reads: status at 0 and 0x07D0, the command read back at 0x03E8.
const READ_WINDOWS: [(u16, Block); 3] = [
    (0, Block::Status),
    (RTU_STATUS_ADDRESS, Block::Status),
    (RTU_COMMAND_ADDRESS, Block::Command),
];
/// Address windows of the writes: the command block at 0 and 0x03E8.
const WRITE_WINDOWS: [(u16, Block); 2] =
    [(0, Block::Command), (RTU_COMMAND_ADDRESS, Block::Command)];

/// The device's command registers as last written, and the register map that answers
/// requests (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct ModbusRegisters {
    command: [u16; REGISTER_COUNT],
}

impl ModbusRegisters {
    /// All command registers zero (the device after power-on: in reset).
    pub fn new() -> Self {
        Self::default()
    }

    /// The command registers as last written.
    pub fn command_registers(&self) -> [u16; REGISTER_COUNT] {
        self.command
    }

    /// The command block the registers hold.
    pub fn command(&self) -> Result<GripperCommand, ModbusException> {
        GripperCommand::from_registers(&self.command).map_err(|_| ModbusException::IllegalDataValue)
    }

    /// Answers `request` with `status` as the status block. A read returns the registers; an
    /// accepted write updates the registers it names and returns the command block then in
    /// force; a refused request changes nothing.
    pub fn handle(
        &mut self,
        request: &RegisterRequest,
        status: &GripperStatus,
    ) -> Result<RegisterResponse, ModbusException> {
        match request {
            RegisterRequest::Read {
                address, quantity, ..
            } => {
                if *quantity == 0 || *quantity > MAX_READ_QUANTITY {
                    return Err(ModbusException::IllegalDataValue);
                }
                let (block, offset) = locate(*address, *quantity, &READ_WINDOWS)
                    .ok_or(ModbusException::IllegalDataAddress)?;
                let registers = match block {
                    Block::Status => status.to_registers(),
                    Block::Command => self.command,
                };
                let end = offset + usize::from(*quantity);
                Ok(RegisterResponse::Read(registers[offset..end].to_vec()))
            }
            RegisterRequest::Write { address, values } => {
                let quantity = u16::try_from(values.len())
                    .ok()
                    .filter(|q| (1..=MAX_WRITE_QUANTITY).contains(q))
                    .ok_or(ModbusException::IllegalDataValue)?;
                let (_, offset) = locate(*address, quantity, &WRITE_WINDOWS)
                    .ok_or(ModbusException::IllegalDataAddress)?;
                let mut image = self.command;
                image[offset..offset + values.len()].copy_from_slice(values);
                let command = GripperCommand::from_registers(&image)
                    .map_err(|_| ModbusException::IllegalDataValue)?;
                self.command = image;
                Ok(RegisterResponse::Written {
                    address: *address,
                    quantity,
                    command,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gripper::registers::{Fault, GripMode, InitStatus};

    fn read(address: u16, quantity: u16) -> RegisterRequest {
        RegisterRequest::Read {
            function: ReadFunction::Input,
            address,
            quantity,
        }
    }

    fn write(address: u16, values: &[u16]) -> RegisterRequest {
        RegisterRequest::Write {
            address,
            values: values.to_vec(),
        }
    }

    #[test]
    fn pdus_decode_or_get_the_protocol_exception() {
        assert_eq!(
            RegisterRequest::from_pdu(&[0x04, 0x07, 0xD0, 0x00, 0x08]),
            Ok(read(0x07D0, 8))
        );
        assert_eq!(
            RegisterRequest::from_pdu(&[0x03, 0, 0, 0, 1]),
            Ok(RegisterRequest::Read {
                function: ReadFunction::Holding,
                address: 0,
                quantity: 1
            })
        );
        assert_eq!(
            RegisterRequest::from_pdu(&[0x10, 0x03, 0xE8, 0, 2, 4, 0x09, 0x00, 0x00, 0x00]),
            Ok(write(0x03E8, &[0x0900, 0x0000]))
        );
        let value = Err(ModbusException::IllegalDataValue);
        // Byte count not twice the quantity, not the data length; short reads; no data.
        assert_eq!(
            RegisterRequest::from_pdu(&[0x10, 0, 0, 0, 2, 2, 1, 2]),
            value
        );
        assert_eq!(
            RegisterRequest::from_pdu(&[0x10, 0, 0, 0, 1, 4, 1, 2]),
            value
        );
        assert_eq!(RegisterRequest::from_pdu(&[0x10, 0, 0, 0, 1, 2, 1]), value);
        assert_eq!(RegisterRequest::from_pdu(&[0x10, 0, 0, 0, 1]), value);
        assert_eq!(RegisterRequest::from_pdu(&[0x03, 0, 0, 0]), value);
        assert_eq!(RegisterRequest::from_pdu(&[0x04, 0, 0, 0, 8, 0]), value);
        // A quantity whose doubling overflows 16 bits is still just a mismatch.
        assert_eq!(RegisterRequest::from_pdu(&[0x10, 0, 0, 0x80, 0, 0]), value);
        let function = Err(ModbusException::IllegalFunction);
        for fc in [
            0x01, 0x02, 0x05, 0x06, 0x0F, 0x11, 0x17, 0x2B, 0x7F, 0x90, 0xFF,
        ] {
            assert_eq!(
                RegisterRequest::from_pdu(&[fc, 0, 0, 0, 1]),
                function,
                "{fc:#x}"
            );
        }
        assert_eq!(RegisterRequest::from_pdu(&[]), function);
        assert_eq!(
            ModbusException::IllegalDataAddress.response_pdu(0x03),
            [0x83, 0x02]
        );
        assert_eq!(
            ModbusException::IllegalFunction.response_pdu(0x2B),
            [0xAB, 0x01]
        );
    }

    #[test]
    fn both_address_bases_reach_the_blocks() {
        let mut regs = ModbusRegisters::new();
        let status = GripperStatus {
            activated: true,
            init: InitStatus::Done,
            fault: Fault::None,
            ..GripperStatus::default()
        };
        let all = status.to_registers().to_vec();
        for base in [0, 0x07D0] {
            assert_eq!(
                regs.handle(&read(base, 8), &status),
                Ok(RegisterResponse::Read(all.clone()))
            );
            assert_eq!(
                regs.handle(&read(base + 3, 2), &status),
                Ok(RegisterResponse::Read(all[3..5].to_vec()))
            );
        }
        let go = GripperCommand::go(GripMode::Pinch, 200, 255, 100);
        for base in [0, 0x03E8] {
            let mut regs = ModbusRegisters::new();
            let response = regs.handle(&write(base, &go.to_registers()), &status);
            assert_eq!(
                response,
                Ok(RegisterResponse::Written {
                    address: base,
                    quantity: 8,
                    command: go
                })
            );
            assert_eq!(regs.command(), Ok(go));
            assert_eq!(
                regs.handle(&read(0x03E8, 8), &status),
                Ok(RegisterResponse::Read(go.to_registers().to_vec()))
            );
        }
        // A partial write changes only its registers: rACT alone, then the finger A request.
        regs.handle(&write(0x03E8, &[0x0100, 0, 0]), &status)
            .expect("activation write");
        assert_eq!(regs.command().map(|c| c.activate), Ok(true));
        let response = regs
            .handle(&write(0x03E8 + 1, &[0x00FF, 0x8040]), &status)
            .expect("finger A write");
        let RegisterResponse::Written { command, .. } = response else {
            panic!("a write answers Written");
        };
        assert!(command.activate);
        assert_eq!(command.fingers[0].position, 0xFF);
        assert_eq!(
            (command.fingers[0].speed, command.fingers[0].force),
            (0x80, 0x40)
        );
    }

    #[test]
    fn out_of_map_requests_get_exceptions_and_change_nothing() {
        let mut regs = ModbusRegisters::new();
        let status = GripperStatus::default();
        let address = Err(ModbusException::IllegalDataAddress);
        let value = Err(ModbusException::IllegalDataValue);
        assert_eq!(regs.handle(&read(0, 9), &status), address);
        assert_eq!(regs.handle(&read(7, 2), &status), address);
        assert_eq!(regs.handle(&read(8, 1), &status), address);
        assert_eq!(regs.handle(&read(0x07CF, 1), &status), address);
        assert_eq!(regs.handle(&read(0x07D8, 1), &status), address);
        assert_eq!(regs.handle(&read(0xFFFF, 1), &status), address);
        assert_eq!(regs.handle(&read(0, 0), &status), value);
        assert_eq!(regs.handle(&read(0, 126), &status), value);
        assert_eq!(regs.handle(&write(0x07D0, &[0]), &status), address);
        assert_eq!(regs.handle(&write(6, &[0, 0, 0]), &status), address);
        assert_eq!(regs.handle(&write(0, &[]), &status), value);
        assert_eq!(regs.handle(&write(0, &[0; 124]), &status), value);
        // Reserved bits: byte 0 bit 5, byte 2.
        regs.handle(&write(0, &[0x0900]), &status)
            .expect("rACT + rGTO");
        let before = regs;
        assert_eq!(regs.handle(&write(0, &[0x2000]), &status), value);
        assert_eq!(regs.handle(&write(1, &[0x0100]), &status), value);
        assert_eq!(regs, before);
        // The padding byte (low byte of the last register) is not the device's.
        assert!(regs.handle(&write(7, &[0x00FF]), &status).is_ok());
    }
}
