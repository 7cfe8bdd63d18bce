//! The Modbus TCP server of the simulated gripper, driven over loopback by a plain Modbus TCP
//! client, in stepped mode (every request advances the simulation by a fixed interval, so the
//! answers are the same on every run).

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::time::Duration;

use grasp_core::gripper::{
    Fault, GripMode, GripperCommand, GripperStatus, InitStatus, MotionStatus, ObjectDetection,
};
use grasp_core::log::{EpisodeLog, TOPIC_GRIPPER, TOPIC_GRIPPER_COMMAND, TOPIC_GRIPPER_JOINTS};
use grasp_core::objects::{builtin_objects, ObjectModel};
use grasp_gripper_server::{GripperServer, Mode, ServerConfig};

/// Simulated time per request.
const INTERVAL: f64 = 0.05;

fn cube() -> ObjectModel {
    builtin_objects()
        .into_iter()
        .find(|s| s.name == "cube_60")
        .and_then(|s| s.build(None).ok())
        .expect("cube_60 builds")
}

fn config() -> ServerConfig {
    ServerConfig {
        port: 0,
        mode: Mode::Stepped { interval: INTERVAL },
        ..ServerConfig::default()
    }
}

fn start(object: Option<&ObjectModel>) -> GripperServer {
    GripperServer::start(&config(), object).expect("the server starts")
}

/// A minimal Modbus TCP client: one request at a time, answers as PDUs.
struct Client {
    stream: TcpStream,
    transaction: u16,
    unit: u8,
}

impl Client {
    fn connect(address: SocketAddr) -> Self {
        let stream = TcpStream::connect(address).expect("connects");
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .expect("timeout");
        Client {
            stream,
            transaction: 0,
            unit: 9,
        }
    }

    /// Sends `pdu`, returns the response PDU.
    fn call(&mut self, pdu: &[u8]) -> Vec<u8> {
        self.transaction = self.transaction.wrapping_add(1);
        let mut frame = self.transaction.to_be_bytes().to_vec();
        frame.extend_from_slice(&[0, 0]);
        frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
        frame.push(self.unit);
        frame.extend_from_slice(pdu);
        self.stream.write_all(&frame).expect("sends");
        let mut header = [0u8; 7];
        self.stream
            .read_exact(&mut header)
            .expect("a response header");
        assert_eq!(
            &header[..2],
            &self.transaction.to_be_bytes(),
            "transaction id"
        );
        assert_eq!(&header[2..4], &[0, 0], "protocol id");
        assert_eq!(header[6], self.unit, "unit id echoed");
        let len = usize::from(u16::from_be_bytes([header[4], header[5]])) - 1;
        let mut pdu = vec![0u8; len];
        self.stream.read_exact(&mut pdu).expect("a response PDU");
        pdu
    }

    fn read(&mut self, function: u8, address: u16, quantity: u16) -> Result<Vec<u16>, u8> {
        let [ah, al] = address.to_be_bytes();
        let [qh, ql] = quantity.to_be_bytes();
        let pdu = self.call(&[function, ah, al, qh, ql]);
        if pdu[0] == function | 0x80 {
            return Err(pdu[1]);
        }
        assert_eq!(pdu[0], function);
        assert_eq!(usize::from(pdu[1]), pdu.len() - 2);
        Ok(pdu[2..]
            .chunks_exact(2)
            .map(|p| u16::from_be_bytes([p[0], p[1]]))
            .collect())
    }

    fn write(&mut self, address: u16, values: &[u16]) -> Result<(), u8> {
        let mut pdu = vec![0x10];
        pdu.extend_from_slice(&address.to_be_bytes());
        pdu.extend_from_slice(&(values.len() as u16).to_be_bytes());
        pdu.push((2 * values.len()) as u8);
        for v in values {
            pdu.extend_from_slice(&v.to_be_bytes());
        }
        let answer = self.call(&pdu);
        if answer[0] == 0x90 {
            return Err(answer[1]);
        }
        assert_eq!(
            answer,
            pdu[..5].to_vec(),
            "FC16 echoes address and quantity"
        );
        Ok(())
    }

    fn status(&mut self) -> GripperStatus {
        let registers = self.read(0x04, 0, 8).expect("status read");
        GripperStatus::from_registers(&registers).expect("a valid status")
    }

    fn command(&mut self, command: &GripperCommand) {
        self.write(0, &command.to_registers())
            .expect("command write");
    }

    /// Polls the status until `done` holds, at most `seconds` of simulated time.
    fn until(&mut self, seconds: f64, done: impl Fn(&GripperStatus) -> bool) -> GripperStatus {
        for _ in 0..(seconds / INTERVAL) as usize {
            let status = self.status();
            if done(&status) {
                return status;
            }
        }
        panic!("not reached in {seconds} s: {:?}", self.status());
    }
}

fn activate() -> GripperCommand {
    GripperCommand {
        activate: true,
        ..GripperCommand::default()
    }
}

fn activated(client: &mut Client) {
    client.command(&activate());
    client.until(6.0, |s| s.init == InitStatus::Done);
}

#[test]
fn activation_runs_in_the_device_time_and_faults_tell_early_actions() {
    let server = start(None);
    let mut client = Client::connect(server.local_addr());
    let status = client.status();
    assert!(!status.activated);
    assert_eq!(status.init, InitStatus::Reset);
    // A go-to before activation: fault 0x07, nothing moves.
    client.command(&GripperCommand {
        activate: false,
        ..GripperCommand::go(GripMode::Basic, 255, 255, 0)
    });
    client.status();
    let status = client.status();
    assert_eq!(status.fault, Fault::NotActivated);
    assert!(status.fingers.iter().all(|f| f.position == 0));
    // rACT with rGTO: activating (gIMC 1, gACT 1), the action delayed (0x05), for about the
    // model's 3 s, then done (gIMC 3) with the fault cleared.
    client.command(&GripperCommand::go(GripMode::Basic, 0, 255, 0));
    let status = client.until(1.0, |s| s.init == InitStatus::Activating);
    assert!(status.activated);
    assert_eq!(status.fault, Fault::ActivationPending);
    let status = client.until(6.0, |s| s.init == InitStatus::Done);
    assert_eq!(status.fault, Fault::None);
    // The go-to to 0 executes from the next step: gACT, gGTO, gIMC 3, gSTA 3.
    let status = client.until(0.2, |s| s.motion == MotionStatus::AllAtRequest);
    assert_eq!(status.to_bytes()[0], 0xF9);
    let stats = server.stop().expect("stops");
    assert!(
        (2.5..4.5).contains(&stats.sim_time_s),
        "activation took about 3 s: {}",
        stats.sim_time_s
    );
}

#[test]
fn fingers_close_on_the_cube_and_report_contact_and_current() {
    let server = start(Some(&cube()));
    let mut client = Client::connect(server.local_addr());
    activated(&mut client);
    client.command(&GripperCommand::go(GripMode::Basic, 255, 255, 200));
    // gPR echoes the request after one step; the fingers move towards it.
    let status = client.status();
    assert!(
        status.fingers.iter().all(|f| f.requested == 255),
        "{status:?}"
    );
    assert_eq!(status.motion, MotionStatus::Moving);
    let status = client.until(4.0, |s| s.motion != MotionStatus::Moving);
    assert_eq!(
        status.detection,
        [ObjectDetection::ContactClosing; 3],
        "{status:?}"
    );
    assert_eq!(status.motion, MotionStatus::AllStoppedEarly);
    assert!(
        status
            .fingers
            .iter()
            .all(|f| (30..200).contains(&f.position)),
        "{status:?}"
    );
    let strong = status.fingers[0].current;
    assert!(strong > 0, "holding current: {status:?}");
    // Less force, less current (the holding torque follows the force byte).
    client.command(&GripperCommand::go(GripMode::Basic, 255, 255, 0));
    let weak = client.status().fingers[0].current;
    assert!(weak < strong, "force 0: {weak}, force 200: {strong}");
    // Open: the fingers leave the cube and end open, at their request.
    client.command(&GripperCommand::go(GripMode::Basic, 0, 255, 0));
    let status = client.until(4.0, |s| s.motion == MotionStatus::AllAtRequest);
    assert_eq!(status.detection, [ObjectDetection::AtRequest; 3]);
    assert!(status
        .fingers
        .iter()
        .all(|f| f.position == 0 && f.requested == 0));
}

#[test]
fn speed_byte_sets_how_fast_g_po_moves_and_modes_change_through_g_imc_2() {
    let server = start(None);
    let mut client = Client::connect(server.local_addr());
    activated(&mut client);
    let position_after = |client: &mut Client, speed: u8| {
        client.command(&GripperCommand::go(GripMode::Basic, 0, 255, 0));
        client.until(4.0, |s| {
            s.fingers[0].position == 0 && s.motion == MotionStatus::AllAtRequest
        });
        client.command(&GripperCommand::go(GripMode::Basic, 255, speed, 0));
        for _ in 0..9 {
            client.status();
        }
        client.status().fingers[0].position
    };
    let slow = position_after(&mut client, 0);
    let fast = position_after(&mut client, 255);
    // 0.5 s at 22 against 108.7 mm/s fingertip speed (about 4.9 times faster).
    assert!(
        slow > 0 && fast > 4 * slow && fast < 6 * slow,
        "slow {slow}, fast {fast}"
    );
    // Mode change: the fingers open, gIMC 2 while the scissor turns, then 3 in the new mode.
    client.command(&GripperCommand {
        activate: true,
        mode: GripMode::Wide,
        ..GripperCommand::default()
    });
    let status = client.until(2.0, |s| s.init == InitStatus::ChangingMode);
    assert_eq!(status.mode, GripMode::Basic);
    let status = client.until(4.0, |s| s.init == InitStatus::Done);
    assert_eq!(status.mode, GripMode::Wide);
    // Individual control: finger B alone closes.
    let mut command = GripperCommand::go(GripMode::Wide, 0, 255, 0);
    command.individual_fingers = true;
    command.fingers[1].position = 100;
    client.command(&command);
    let status = client.until(3.0, |s| s.motion == MotionStatus::AllAtRequest);
    assert_eq!(
        status.fingers.map(|f| (f.requested, f.position)),
        [(0, 0), (100, 100), (0, 0)]
    );
}

#[test]
fn automatic_release_opens_and_latches_until_reset() {
    let server = start(Some(&cube()));
    let mut client = Client::connect(server.local_addr());
    activated(&mut client);
    client.command(&GripperCommand::go(GripMode::Basic, 255, 255, 100));
    client.until(4.0, |s| s.motion != MotionStatus::Moving);
    let mut release = GripperCommand::go(GripMode::Basic, 255, 255, 100);
    release.auto_release = true;
    client.command(&release);
    let status = client.until(1.0, |s| s.fault == Fault::AutoReleaseInProgress);
    assert!(status.fingers[0].position > 0);
    let status = client.until(30.0, |s| s.fault == Fault::AutoReleaseDone);
    assert!(status.fingers.iter().all(|f| f.position == 0), "{status:?}");
    client.command(&GripperCommand::default());
    let status = client.until(1.0, |s| s.init == InitStatus::Reset);
    assert_eq!(status.fault, Fault::None);
}

#[test]
fn both_address_bases_any_unit_and_partial_writes() {
    let server = start(None);
    let mut client = Client::connect(server.local_addr());
    for unit in [0, 1, 9, 255] {
        client.unit = unit;
        let zero = client.read(0x04, 0, 8).expect("FC04 at 0");
        let rtu = client.read(0x03, 0x07D0, 8).expect("FC03 at 0x07D0");
        // One request later the device is one interval older, but nothing changed.
        assert_eq!(zero, rtu);
        assert_eq!(client.read(0x03, 0x07D0 + 2, 3).map(|r| r.len()), Ok(3));
    }
    // The manual's activation: three registers at 0x03E8, rACT in byte 0 (the high byte).
    client
        .write(0x03E8, &[0x0100, 0, 0])
        .expect("partial write");
    let status = client.status();
    assert!(status.activated);
    assert_eq!(client.read(0x03, 0x03E8, 1), Ok(vec![0x0100]), "read back");
    // Finger A's request alone (register 1 low byte, rPRA), then byte order in the echo.
    client.write(0x0001, &[0x0042]).expect("rPRA");
    assert_eq!(client.read(0x04, 0x03E8 + 1, 1), Ok(vec![0x0042]));
    let status = client.status();
    // While activating no request executes: gPR stays 0.
    assert_eq!(status.fingers[0].requested, 0);
    drop(client);
    server.stop().expect("stops");
}

#[test]
fn bad_requests_get_exceptions_and_the_connection_stays() {
    let server = start(None);
    let mut client = Client::connect(server.local_addr());
    // Illegal function: coils, single register, diagnostics, report id, device id, 0x80+.
    for pdu in [
        &[0x01, 0, 0, 0, 1][..],
        &[0x06, 0, 0, 0, 1],
        &[0x08, 0, 0, 0, 0],
        &[0x11],
        &[0x2B, 0x0E, 0x01, 0x00],
        &[0x2B, 0x0D],
        &[0x05, 0, 0, 0x12, 0x34],
        &[0x81, 0, 0],
    ] {
        let answer = client.call(pdu);
        assert_eq!(answer, vec![pdu[0] | 0x80, 0x01], "{pdu:02x?}");
    }
    // Illegal data value: quantity 0, above 125, a byte count that is not twice the
    // quantity, a byte count longer than the data, a read of the wrong length.
    for pdu in [
        &[0x03, 0, 0, 0, 0][..],
        &[0x04, 0, 0, 0, 126],
        &[0x10, 0, 0, 0, 1, 4, 0, 0, 0, 0],
        &[0x10, 0, 0, 0, 2, 4, 0, 0],
        &[0x10, 0, 0, 0xFF, 0xFF, 0],
        &[0x03, 0, 0, 0],
    ] {
        let answer = client.call(pdu);
        assert_eq!(answer, vec![pdu[0] | 0x80, 0x03], "{pdu:02x?}");
    }
    // Illegal data address: past either block, writes to the status block.
    assert_eq!(client.read(0x04, 0, 9), Err(0x02));
    assert_eq!(client.read(0x03, 0x07D0 + 7, 2), Err(0x02));
    assert_eq!(client.read(0x03, 100, 1), Err(0x02));
    assert_eq!(client.write(0x07D0, &[0]), Err(0x02));
    assert_eq!(client.write(5, &[0, 0, 0, 0]), Err(0x02));
    // Reserved bits: illegal data value, nothing written.
    assert_eq!(client.write(0, &[0x8000]), Err(0x03));
    assert_eq!(client.read(0x03, 0x03E8, 1), Ok(vec![0]));
    // Still the same connection, serving.
    assert!(!client.status().activated);
    let stats = server.stop().expect("stops");
    assert_eq!(stats.connections_accepted, 1);
    assert_eq!(stats.answered_by_guard, 8 + 4);
    assert_eq!(stats.closed_malformed, 0);
}

#[test]
fn malformed_frames_and_stalled_clients_close_only_their_connection() {
    let mut config = config();
    config.timeouts.frame = Duration::from_millis(300);
    let server = GripperServer::start(&config, None).expect("starts");
    let mut good = Client::connect(server.local_addr());
    good.status();
    let send = |bytes: &[u8]| {
        let mut s = TcpStream::connect(server.local_addr()).expect("connects");
        s.set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        s.write_all(bytes).expect("sends");
        let mut rest = Vec::new();
        // The server closes: the read ends (EOF or reset), with nothing answered.
        let _ = s.read_to_end(&mut rest);
        rest
    };
    // Not Modbus TCP (protocol id 1), a length of 0, a length past 254, half a frame.
    assert!(send(&[0, 1, 0, 1, 0, 6, 9, 4, 0, 0, 0, 8]).is_empty());
    assert!(send(&[0, 1, 0, 0, 0, 0, 9]).is_empty());
    assert!(send(&[0, 1, 0, 0, 1, 0, 9, 4]).is_empty());
    assert!(send(&[0, 1, 0, 0, 0, 6, 9, 4, 0]).is_empty());
    // A client that leaves mid-request.
    let mut gone = TcpStream::connect(server.local_addr()).expect("connects");
    gone.write_all(&[0, 1, 0, 0, 0, 23, 9, 0x10, 0, 0, 0, 8])
        .expect("half a write");
    gone.shutdown(Shutdown::Both).expect("shutdown");
    drop(gone);
    // The first connection never noticed.
    good.status();
    std::thread::sleep(Duration::from_millis(200));
    let stats = server.stats();
    assert_eq!(stats.closed_malformed, 3);
    assert_eq!(stats.closed_timed_out, 1);
    assert_eq!(stats.connections_open, 1);
    drop(good);
    server.stop().expect("stops");
}

#[test]
fn the_connection_limit_refuses_one_more_and_slots_come_back() {
    let mut config = config();
    config.max_connections = 2;
    let server = GripperServer::start(&config, None).expect("starts");
    let mut a = Client::connect(server.local_addr());
    let mut b = Client::connect(server.local_addr());
    a.status();
    b.status();
    let mut c = TcpStream::connect(server.local_addr()).expect("the kernel accepts");
    c.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let mut byte = [0u8; 1];
    assert_eq!(c.read(&mut byte).unwrap_or(0), 0, "closed at once");
    drop((a, b));
    for _ in 0..100 {
        if server.stats().connections_open == 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let stats = server.stats();
    assert_eq!((stats.connections_open, stats.connections_refused), (0, 1));
    let mut d = Client::connect(server.local_addr());
    d.status();
}

#[test]
fn stepped_mode_answers_the_same_every_run() {
    let run = || {
        let server = start(Some(&cube()));
        let mut client = Client::connect(server.local_addr());
        activated(&mut client);
        client.command(&GripperCommand::go(GripMode::Basic, 255, 200, 50));
        (0..40).map(|_| client.read(0x04, 0, 8)).collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_recorded_session_has_commands_status_and_joints() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("session.mcap");
    let mut config = config();
    config.record = Some(path.clone());
    let server = GripperServer::start(&config, Some(&cube())).expect("starts");
    let mut client = Client::connect(server.local_addr());
    activated(&mut client);
    client.command(&GripperCommand::go(GripMode::Basic, 255, 255, 100));
    client.until(4.0, |s| s.motion != MotionStatus::Moving);
    drop(client);
    server.stop().expect("stops and finishes the log");
    let log = EpisodeLog::open(&path).expect("a complete MCAP log");
    let summary = log.summary();
    let count = |topic: &str| {
        summary
            .channels
            .iter()
            .find(|c| c.topic == topic)
            .map_or(0, |c| c.messages)
    };
    assert_eq!(count(TOPIC_GRIPPER_COMMAND), 2);
    assert!(count(TOPIC_GRIPPER) > 100, "{summary:?}");
    assert_eq!(count(TOPIC_GRIPPER), count(TOPIC_GRIPPER_JOINTS));
}
