//! The Robotiq 3-Finger gripper logic driven through its public interface, the way the physics
//! and a user will: commands in, contact flags in, joint commands and the status block out.

use grasp_core::gripper::model::{
    scissor_angle_deg, scissor_position_for_deg, GRIP_FORCE_MAX, JOINT_RANGES, LINK3_STOP_DEG,
    PINCH_CLOSURE_CAP, SCISSOR_PINCH_DEG, SCISSOR_WIDE_DEG,
};
use grasp_core::gripper::registers::ModbusMap;
use grasp_core::gripper::{
    empty_close_reference_deg, AxisRequest, Fault, FingerState, GripMode, Gripper, GripperCommand,
    GripperContacts, GripperModel, GripperOutputs, InitStatus, MotionStatus, ObjectDetection,
    TransitionCause,
};

/// The real device updates its registers at 200 Hz; the physics steps at 2 ms.
const DT: f64 = 0.002;

fn ready(mode: GripMode) -> Gripper {
    Gripper::activated(GripperModel::default(), mode)
}

/// Step until `done` holds (or `max_seconds` pass); returns the outputs of every step.
fn run_until(
    gripper: &mut Gripper,
    max_seconds: f64,
    mut contacts: impl FnMut(&Gripper) -> GripperContacts,
    mut done: impl FnMut(&GripperOutputs) -> bool,
) -> Vec<GripperOutputs> {
    let mut log = Vec::new();
    let steps = (max_seconds / DT).round() as usize;
    for _ in 0..steps {
        let c = contacts(gripper);
        let out = gripper.step(DT, &c);
        let stop = done(&out);
        log.push(out);
        if stop {
            break;
        }
    }
    log
}

fn no_contacts(_: &Gripper) -> GripperContacts {
    GripperContacts::default()
}

fn settled(out: &GripperOutputs) -> bool {
    out.status.motion != MotionStatus::Moving
}

fn deg(angles: [f64; 3]) -> [f64; 3] {
    angles.map(f64::to_degrees)
}

#[test]
fn empty_close_follows_the_reference_curve() {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, 128));
    let log = run_until(&mut gripper, 5.0, no_contacts, settled);
    let rate = gripper.model().motor_rate(255);

    // Against the motor schedule: g(t) = rate * t, the motor the speed byte asks for.
    let mut schedule_sq = [0.0; 3];
    // Against the reported motor byte gPO, as one would compare with the real device's log.
    let mut byte_sq = [0.0; 3];
    for (k, out) in log.iter().enumerate() {
        let t = (k + 1) as f64 * DT;
        let actual = deg(out.fingers[0].angles);
        let by_schedule = empty_close_reference_deg(rate * t);
        let by_byte = empty_close_reference_deg(f64::from(out.status.fingers[0].position));
        for i in 0..3 {
            schedule_sq[i] += (actual[i] - by_schedule[i]).powi(2);
            byte_sq[i] += (actual[i] - by_byte[i]).powi(2);
        }
        // Basic mode: B and C follow A exactly.
        assert_eq!(out.fingers[1].angles, out.fingers[0].angles);
        assert_eq!(out.fingers[2].angles, out.fingers[0].angles);
    }
    let n = log.len() as f64;
    let schedule_rmse = schedule_sq.map(|s| (s / n).sqrt());
    let byte_rmse = byte_sq.map(|s| (s / n).sqrt());
    let close_time = log.len() as f64 * DT;
    println!(
        "empty close at speed 255: {close_time:.3} s, {} steps",
        log.len()
    );
    println!(
        "RMSE vs eq. 4.4.4 on the motor schedule (deg): link1 {:.2e} link2 {:.2e} link3 {:.2e}",
        schedule_rmse[0], schedule_rmse[1], schedule_rmse[2]
    );
    println!(
        "RMSE vs eq. 4.4.4 on the reported gPO byte (deg): link1 {:.3} link2 {:.3} link3 {:.3}",
        byte_rmse[0], byte_rmse[1], byte_rmse[2]
    );
    for i in 0..3 {
        assert!(
            schedule_rmse[i] < 3.0,
            "link {} RMSE {}",
            i + 1,
            schedule_rmse[i]
        );
        assert!(byte_rmse[i] < 3.0, "link {} RMSE {}", i + 1, byte_rmse[i]);
    }
    // The stages end where the curve says.
    let last = log
        .last()
        .map(|o| &o.fingers[0])
        .filter(|f| f.state == FingerState::AtPosition)
        .map_or([f64::NAN; 3], |f| deg(f.angles));
    assert!((last[0] - 67.0).abs() < 1e-9);
    assert!((last[1] - 90.0).abs() < 1e-9);
    assert!((last[2] - LINK3_STOP_DEG).abs() < 1e-9);
    let status = gripper.status();
    assert_eq!(status.motion, MotionStatus::AllAtRequest);
    assert_eq!(status.detection, [ObjectDetection::AtRequest; 3]);
    assert_eq!(status.fingers[0].position, 255);
    assert!((close_time - gripper.model().full_close_time(255)).abs() < 2.0 * DT);
    let stages: Vec<TransitionCause> = log
        .iter()
        .flat_map(|o| o.fingers[0].transitions.iter().map(|t| t.cause))
        .collect();
    assert_eq!(
        stages,
        [
            TransitionCause::CloseRequest,
            TransitionCause::Link3LowerStop,
            TransitionCause::Link1Limit,
            TransitionCause::Link2Limit,
            TransitionCause::ReachedRequest
        ]
    );
}

/// Contacts of finger A only, from a predicate on its model angles (degrees): a stand-in for
/// an object the physics would report.
fn contact_on_a(
    link: usize,
    touch: impl Fn([f64; 3]) -> bool,
) -> impl FnMut(&Gripper) -> GripperContacts {
    move |g: &Gripper| {
        let angles = deg(g.finger(grasp_core::gripper::FingerId::A).angles());
        let mut contacts = GripperContacts::default();
        contacts.fingers[0][link] = touch(angles);
        contacts
    }
}

fn close_finger_a_with(
    link: usize,
    touch: impl Fn([f64; 3]) -> bool,
) -> (Gripper, Vec<GripperOutputs>) {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, 128));
    let log = run_until(&mut gripper, 5.0, contact_on_a(link, touch), settled);
    (gripper, log)
}

fn angle_series(log: &[GripperOutputs]) -> Vec<[f64; 3]> {
    log.iter().map(|o| deg(o.fingers[0].angles)).collect()
}

#[test]
fn contact_on_link1_freezes_it_and_links_2_then_3_close() {
    let (gripper, log) = close_finger_a_with(0, |a| a[0] >= 30.0);
    let series = angle_series(&log);
    let touch = series
        .iter()
        .position(|a| a[0] >= 30.0)
        .unwrap_or(usize::MAX);
    assert!(touch < series.len());
    let frozen = series[touch][0];
    // Link 1 never moves again; link 2 moves first, link 3 only once link 2 is done.
    assert!(series[touch..].iter().all(|a| a[0] == frozen));
    let link2_done = series
        .iter()
        .position(|a| (a[1] - 90.0).abs() < 1e-9)
        .unwrap_or(usize::MAX);
    assert!(link2_done > touch && link2_done < series.len());
    let link3_at_touch = series[touch][2];
    assert!(series[touch..link2_done]
        .iter()
        .all(|a| a[2] == link3_at_touch));
    let end = deg(gripper.finger(grasp_core::gripper::FingerId::A).angles());
    assert!((end[2] - 43.0).abs() < 1e-9, "link 3 closes to L4: {end:?}");
    let status = gripper.status();
    assert_eq!(status.detection[0], ObjectDetection::ContactClosing);
    assert_eq!(status.detection[1], ObjectDetection::AtRequest);
    assert_eq!(status.motion, MotionStatus::SomeStoppedEarly);
    // The motor stopped before 255: gPO is where the linkage ran out of travel.
    assert!(status.fingers[0].position < 255);
    let out = &log[log.len() - 1].fingers[0];
    assert_eq!(
        out.joints[0].target, JOINT_RANGES[0][1],
        "link 1 presses on the object"
    );
}

#[test]
fn contact_on_link2_freezes_links_1_and_2_and_link3_closes() {
    // Link 2 touches at 30 degrees; link 3 then closes until it touches too at 0 degrees.
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, 128));
    let contacts = |g: &Gripper| {
        let a = deg(g.finger(grasp_core::gripper::FingerId::A).angles());
        let mut c = GripperContacts::default();
        c.fingers[0] = [false, a[1] >= 30.0, a[1] > 0.0 && a[2] >= 0.0];
        c
    };
    let log = run_until(&mut gripper, 5.0, contacts, settled);
    let series = angle_series(&log);
    let touch = series
        .iter()
        .position(|a| a[1] >= 30.0)
        .unwrap_or(usize::MAX);
    assert!(touch + 1 < series.len());
    assert!(series[touch..]
        .iter()
        .all(|a| a[0] == 67.0 && a[1] == series[touch][1]));
    assert!(series[touch..].windows(2).all(|w| w[1][2] >= w[0][2]));
    assert!(series[touch + 1][2] > series[touch][2], "link 3 moves on");
    let end = deg(gripper.finger(grasp_core::gripper::FingerId::A).angles());
    assert!(
        (0.0..0.5).contains(&end[2]),
        "link 3 stops on contact: {end:?}"
    );
    assert_eq!(
        gripper.finger(grasp_core::gripper::FingerId::A).state(),
        FingerState::Holding
    );
    assert_eq!(
        gripper.status().detection[0],
        ObjectDetection::ContactClosing
    );
    let out = &log[log.len() - 1].fingers[0];
    assert_eq!(out.joints[0].target, out.angles[0], "link 1 only holds");
    assert_eq!(out.joints[1].target, JOINT_RANGES[1][1], "link 2 presses");
    assert_eq!(out.joints[2].target, JOINT_RANGES[2][1], "link 3 presses");
}

#[test]
fn contact_on_link2_late_leaves_link3_short_of_its_limit() {
    // With no contact on link 3 the motor's travel runs out while link 3 closes (V3 = V2).
    let (gripper, _) = close_finger_a_with(1, |a| a[1] >= 30.0);
    let a = gripper.finger(grasp_core::gripper::FingerId::A);
    assert_eq!(a.state(), FingerState::AtPosition);
    assert_eq!(a.motor(), 255.0);
    let end = deg(a.angles());
    assert!(end[2] > 0.0 && end[2] < 43.0, "{end:?}");
}

#[test]
fn contact_on_link3_stops_the_whole_finger() {
    // The fingertip touches during the first stage, while links 1 and 3 move together.
    let (gripper, log) = close_finger_a_with(2, |a| a[0] >= 40.0);
    let series = angle_series(&log);
    let touch = series
        .iter()
        .position(|a| a[0] >= 40.0)
        .unwrap_or(usize::MAX);
    assert!(touch < series.len());
    assert!(series[touch..].iter().all(|a| *a == series[touch]));
    assert!(
        (series[touch][0] + series[touch][2]).abs() < 1e-9,
        "links 1 and 3 moved together"
    );
    let a = gripper.finger(grasp_core::gripper::FingerId::A);
    assert_eq!(a.state(), FingerState::Holding);
    let status = gripper.status();
    assert_eq!(status.detection[0], ObjectDetection::ContactClosing);
    assert!(status.fingers[0].position < 90);
    assert!(status.fingers[0].current > status.fingers[1].current);
}

#[test]
fn all_fingers_on_the_object_report_all_stopped_early_and_open_again() {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 200, 100));
    let contacts = |g: &Gripper| {
        let mut c = GripperContacts::default();
        for id in grasp_core::gripper::FingerId::ALL {
            let a = deg(g.finger(id).angles());
            c.fingers[id.index()] = [a[0] >= 35.0, a[1] >= 20.0, false];
        }
        c
    };
    run_until(&mut gripper, 6.0, contacts, settled);
    let status = gripper.status();
    assert_eq!(status.motion, MotionStatus::AllStoppedEarly);
    assert_eq!(status.detection, [ObjectDetection::ContactClosing; 3]);

    // Open: the contacts present at the start do not block the release.
    gripper.command(&GripperCommand::go(GripMode::Basic, 0, 255, 100));
    let log = run_until(&mut gripper, 6.0, contacts, settled);
    let status = gripper.status();
    assert_eq!(status.motion, MotionStatus::AllAtRequest);
    assert_eq!(status.fingers.map(|f| f.position), [0; 3]);
    for id in grasp_core::gripper::FingerId::ALL {
        assert_eq!(gripper.finger(id).state(), FingerState::Open);
        assert_eq!(gripper.finger(id).angles(), [0.0; 3]);
    }
    // The links retraced their closing path: link 1 only moved once link 2 was back at 0.
    let series = angle_series(&log);
    let link2_open = series
        .iter()
        .position(|a| a[1] == 0.0)
        .unwrap_or(usize::MAX);
    let first_link1 = series[0][0];
    assert!(series[..link2_open].iter().all(|a| a[0] == first_link1));
}

#[test]
fn contact_while_opening_stops_the_finger() {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 150, 255, 100));
    run_until(&mut gripper, 3.0, no_contacts, settled);
    gripper.command(&GripperCommand::go(GripMode::Basic, 0, 255, 100));
    // Something touches the back of finger B's middle phalanx part way open.
    let contacts = |g: &Gripper| {
        let mut c = GripperContacts::default();
        c.fingers[1][1] = g.finger(grasp_core::gripper::FingerId::B).motor() < 80.0;
        c
    };
    run_until(&mut gripper, 3.0, contacts, settled);
    let status = gripper.status();
    assert_eq!(status.detection[1], ObjectDetection::ContactOpening);
    assert_eq!(status.detection[0], ObjectDetection::AtRequest);
    assert_eq!(status.motion, MotionStatus::SomeStoppedEarly);
    assert!((75..=80).contains(&status.fingers[1].position));
}

fn close_time(speed: u8) -> f64 {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, speed, 0));
    run_until(&mut gripper, 20.0, no_contacts, settled).len() as f64 * DT
}

#[test]
fn speed_byte_sets_the_closing_time() {
    let fast = close_time(255);
    let middle = close_time(128);
    let slow = close_time(0);
    println!("full empty close: {fast:.3} s at speed 255, {middle:.3} s at 128, {slow:.3} s at 0");
    assert!(fast < middle && middle < slow);
    // Fingertip speeds 108.7 and 22 mm/s: the times scale inversely.
    let ratio = slow / fast;
    assert!(
        (ratio - (22.0 + 255.0 / 2.94) / 22.0).abs() < 0.02,
        "ratio {ratio}"
    );
}

fn holding(force: u8) -> GripperOutputs {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, force));
    let log = run_until(&mut gripper, 5.0, contact_on_a(2, |a| a[0] >= 30.0), |o| {
        o.fingers[0].state == FingerState::Holding
    });
    log.last()
        .cloned()
        .unwrap_or_else(|| gripper.step(0.0, &GripperContacts::default()))
}

#[test]
fn force_byte_sets_the_holding_torque() {
    let weak = holding(0);
    let strong = holding(255);
    assert_eq!(weak.fingers[0].state, FingerState::Holding);
    assert_eq!(strong.fingers[0].state, FingerState::Holding);
    let ratio = strong.fingers[0].joints[2].max_torque / weak.fingers[0].joints[2].max_torque;
    assert!(
        (ratio - (15.0 + 255.0 / 5.7) / 15.0).abs() < 1e-9,
        "ratio {ratio}"
    );
    let model = GripperModel::default();
    let expected = GRIP_FORCE_MAX.min(15.0 + 255.0 / 5.7) * model.lever_arms[2];
    assert!((strong.fingers[0].joints[2].max_torque - expected).abs() < 1e-12);
    println!(
        "holding torque on joint 3: {:.3} N m at force 0, {:.3} N m at force 255",
        weak.fingers[0].joints[2].max_torque, strong.fingers[0].joints[2].max_torque
    );
    assert!(strong.status.fingers[0].current > weak.status.fingers[0].current);
}

#[test]
fn activation_takes_its_time_and_delays_actions() {
    let mut gripper = Gripper::new(GripperModel::default());
    let status = gripper.status();
    assert!(!status.activated);
    assert_eq!(status.init, InitStatus::Reset);
    assert_eq!(status.fault, Fault::None);

    // A go-to before activation: fault 0x07, nothing moves.
    gripper.command(&GripperCommand {
        activate: false,
        ..GripperCommand::go(GripMode::Basic, 255, 255, 0)
    });
    run_until(&mut gripper, 0.1, no_contacts, |_| false);
    assert_eq!(gripper.status().fault, Fault::NotActivated);
    assert_eq!(gripper.status().fault.code(), 0x07);
    assert_eq!(gripper.status().fingers[0].position, 0);

    // Activate with the go-to already set: 0x05 while activating, then the close runs.
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, 0));
    let log = run_until(&mut gripper, 10.0, no_contacts, |o| {
        o.status.init == InitStatus::Done
    });
    let activation_time = log.len() as f64 * DT;
    assert!(log[..log.len() - 1].iter().all(|o| {
        o.status.init == InitStatus::Activating
            && o.status.fault == Fault::ActivationPending
            && o.status.activated
    }));
    println!("activation: {activation_time:.3} s");
    assert!((activation_time - GripperModel::default().activation_time).abs() < 1.5 * DT);
    let status = gripper.status();
    assert_eq!(status.fault, Fault::None);
    assert!(status.go_to);
    run_until(&mut gripper, 5.0, no_contacts, settled);
    assert_eq!(gripper.status().motion, MotionStatus::AllAtRequest);
    assert_eq!(gripper.status().to_bytes()[0], 0xF9);

    // Reset stops everything and clears the status.
    gripper.command(&GripperCommand::default());
    gripper.step(DT, &GripperContacts::default());
    let status = gripper.status();
    assert!(!status.activated && !status.go_to);
    assert_eq!(status.init, InitStatus::Reset);
}

#[test]
fn booting_reports_comms_not_ready() {
    let model = GripperModel {
        boot_time: 0.5,
        ..GripperModel::default()
    };
    let mut gripper = Gripper::new(model);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, 255, 0));
    assert_eq!(gripper.status().fault.code(), 0x09);
    let log = run_until(&mut gripper, 2.0, no_contacts, |o| {
        o.status.fault != Fault::CommsNotReady
    });
    let boot = log.len() as f64 * DT;
    assert!((boot - 0.5).abs() < 2.0 * DT, "boot {boot}");
    assert_eq!(gripper.status().init, InitStatus::Activating);
}

#[test]
fn mode_change_opens_the_fingers_then_turns_the_scissor() {
    let mut gripper = ready(GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 100, 255, 0));
    run_until(&mut gripper, 3.0, no_contacts, settled);
    assert_eq!(gripper.status().fingers[0].position, 100);

    gripper.command(&GripperCommand::go(GripMode::Pinch, 255, 255, 0));
    let log = run_until(&mut gripper, 5.0, no_contacts, |o| {
        o.status.init == InitStatus::Done
    });
    let changing = &log[..log.len() - 1];
    assert!(changing
        .iter()
        .all(|o| o.status.init == InitStatus::ChangingMode
            && o.status.fault == Fault::ModeChangePending
            && o.status.mode == GripMode::Basic));
    // The scissor waits for the fingers to be open.
    let opened = changing
        .iter()
        .position(|o| o.fingers.iter().all(|f| f.state == FingerState::Open))
        .unwrap_or(usize::MAX);
    assert!(opened < changing.len());
    let basic = scissor_angle_deg(153.0).to_radians();
    assert!(changing[..opened].iter().all(|o| o.scissor.angle == basic));
    let change_time = log.len() as f64 * DT;
    println!("basic -> pinch from g = 100: {change_time:.3} s");
    let status = gripper.status();
    assert_eq!(status.mode, GripMode::Pinch);
    assert!((gripper.scissor_angle().to_degrees() - SCISSOR_PINCH_DEG).abs() < 1e-9);

    // Pinch caps the closure.
    run_until(&mut gripper, 5.0, no_contacts, settled);
    let status = gripper.status();
    assert_eq!(status.motion, MotionStatus::AllAtRequest);
    assert_eq!(status.fingers.map(|f| f.position), [PINCH_CLOSURE_CAP; 3]);
    assert_eq!(status.fingers[0].requested, PINCH_CLOSURE_CAP);

    // Wide spreads B and C.
    gripper.command(&GripperCommand::go(GripMode::Wide, 0, 255, 0));
    run_until(&mut gripper, 5.0, no_contacts, |o| {
        o.status.init == InitStatus::Done && o.status.mode == GripMode::Wide
    });
    assert!((gripper.scissor_angle().to_degrees() - SCISSOR_WIDE_DEG).abs() < 1e-9);
    assert_eq!(gripper.status().scissor.position, 0);
}

#[test]
fn scissor_mode_drives_the_scissor_from_finger_a() {
    let mut gripper = ready(GripMode::Scissor);
    gripper.command(&GripperCommand::go(GripMode::Scissor, 255, 255, 0));
    run_until(&mut gripper, 3.0, no_contacts, settled);
    assert!((gripper.scissor_angle().to_degrees() - 11.0).abs() < 1e-9);
    let status = gripper.status();
    assert_eq!(
        status.fingers.map(|f| f.position),
        [0; 3],
        "fingers stay open"
    );
    assert_eq!(status.scissor_detection, ObjectDetection::AtRequest);
    gripper.command(&GripperCommand::go(GripMode::Scissor, 0, 255, 0));
    run_until(&mut gripper, 3.0, no_contacts, settled);
    assert!((gripper.scissor_angle().to_degrees() + 11.0).abs() < 1e-9);
}

#[test]
fn individual_control_of_fingers_and_scissor() {
    let mut gripper = ready(GripMode::Basic);
    let mut command = GripperCommand::go(GripMode::Basic, 100, 255, 0);
    command.fingers[1] = AxisRequest::new(200, 255, 0);
    command.fingers[2] = AxisRequest::new(50, 255, 0);
    command.scissor = AxisRequest::new(220, 255, 0);

    // rICF = 0, rICS = 0: B and C follow A, the scissor stays at the mode angle.
    gripper.command(&command);
    run_until(&mut gripper, 3.0, no_contacts, settled);
    let status = gripper.status();
    assert_eq!(status.fingers.map(|f| f.position), [100; 3]);
    assert_eq!(status.scissor.position, 153);

    // rICF = 1, rICS = 1: each axis its own request.
    command.individual_fingers = true;
    command.individual_scissor = true;
    gripper.command(&command);
    run_until(&mut gripper, 3.0, no_contacts, settled);
    let status = gripper.status();
    assert_eq!(status.fingers.map(|f| f.position), [100, 200, 50]);
    assert_eq!(status.fingers.map(|f| f.requested), [100, 200, 50]);
    assert_eq!(status.scissor.position, 220);
    assert_eq!(status.scissor.requested, 220);
    assert!((gripper.scissor_angle().to_degrees() - scissor_angle_deg(220.0)).abs() < 1e-9);
}

#[test]
fn clearing_go_to_stops_the_fingers_where_they_are() {
    let mut gripper = ready(GripMode::Basic);
    let command = GripperCommand::go(GripMode::Basic, 255, 255, 0);
    gripper.command(&command);
    run_until(&mut gripper, 0.5, no_contacts, |_| false);
    let stopped_at = gripper.status().fingers[0].position;
    gripper.command(&GripperCommand {
        go_to: false,
        ..command
    });
    run_until(&mut gripper, 0.5, no_contacts, |_| false);
    let status = gripper.status();
    assert!(!status.go_to);
    assert_eq!(status.fingers[0].position, stopped_at);
    assert_eq!(
        status.motion,
        MotionStatus::Moving,
        "gSTA is 0 without a go-to"
    );
    // Setting it again continues.
    gripper.command(&command);
    run_until(&mut gripper, 5.0, no_contacts, settled);
    assert_eq!(gripper.status().fingers[0].position, 255);
}

#[test]
fn scissor_interference_faults() {
    let model = GripperModel {
        scissor_interference_limit: 1.0,
        ..GripperModel::default()
    };
    let mut gripper = Gripper::activated(model.clone(), GripMode::Basic);
    gripper.command(&GripperCommand {
        go_to: false,
        ..GripperCommand::go(GripMode::Wide, 0, 255, 0)
    });
    let blocked = |_: &Gripper| GripperContacts {
        scissor_blocked: true,
        ..GripperContacts::default()
    };
    run_until(&mut gripper, 0.5, blocked, |_| false);
    assert_eq!(gripper.status().fault.code(), 0x0A);
    assert_eq!(gripper.status().init, InitStatus::ChangingMode);
    run_until(&mut gripper, 1.0, blocked, |_| false);
    assert_eq!(gripper.status().fault.code(), 0x0E);
    // Major fault: stays after the interference is gone, until a reset.
    run_until(&mut gripper, 0.5, no_contacts, |_| false);
    assert_eq!(gripper.status().fault, Fault::ScissorInterferenceMajor);
    gripper.command(&GripperCommand::default());
    gripper.step(DT, &GripperContacts::default());
    assert_eq!(gripper.status().fault, Fault::None);

    // Activation into wide mode with the scissor blocked: activation fault 0x0D.
    let mut gripper = Gripper::new(model);
    gripper.command(&GripperCommand {
        go_to: false,
        ..GripperCommand::go(GripMode::Wide, 0, 255, 0)
    });
    run_until(&mut gripper, 0.1, blocked, |_| false);
    assert_eq!(gripper.status().fault.code(), 0x0D);
    assert_eq!(gripper.status().init, InitStatus::Activating);
}

#[test]
fn automatic_release_opens_slowly_and_needs_a_reset() {
    let mut gripper = ready(GripMode::Basic);
    let close = GripperCommand::go(GripMode::Basic, 255, 255, 255);
    gripper.command(&close);
    run_until(
        &mut gripper,
        5.0,
        contact_on_a(2, |a| a[0] >= 30.0),
        settled,
    );
    assert_eq!(
        gripper.status().detection[0],
        ObjectDetection::ContactClosing
    );

    gripper.command(&GripperCommand {
        auto_release: true,
        ..close
    });
    let log = run_until(&mut gripper, 20.0, no_contacts, |o| {
        o.status.fault == Fault::AutoReleaseDone
    });
    assert!(log[..log.len() - 1]
        .iter()
        .all(|o| o.status.fault == Fault::AutoReleaseInProgress));
    let release_time = log.len() as f64 * DT;
    // The release runs at the lowest speed: slower than a full-speed open would be.
    assert!(release_time > 2.0 * gripper.model().full_close_time(255) * 0.5);
    assert_eq!(gripper.status().fingers.map(|f| f.position), [0; 3]);
    // Commands are ignored until a reset.
    gripper.command(&close);
    run_until(&mut gripper, 0.5, no_contacts, |_| false);
    assert_eq!(gripper.status().fault.code(), 0x0F);
    assert_eq!(gripper.status().fingers[0].position, 0);
    gripper.command(&GripperCommand::default());
    gripper.step(DT, &GripperContacts::default());
    assert_eq!(gripper.status().fault, Fault::None);
    gripper.command(&close);
    run_until(&mut gripper, 10.0, no_contacts, |o| {
        o.status.init == InitStatus::Done
    });
    assert_eq!(gripper.status().init, InitStatus::Done);
}

#[test]
fn driven_through_modbus_registers() {
    let map = ModbusMap::RTU;
    let mut gripper = Gripper::new(GripperModel {
        activation_time: 0.2,
        ..GripperModel::default()
    });
    let command = GripperCommand::go(GripMode::Basic, 180, 255, 50);
    let pdu = map.write_command_pdu(&command);
    // The write request carries the registers after its 6-byte header.
    let registers: Vec<u16> = pdu[6..]
        .chunks_exact(2)
        .map(|p| u16::from_be_bytes([p[0], p[1]]))
        .collect();
    assert!(gripper.command_registers(&registers).is_ok());
    assert!(gripper.command_registers(&registers[..7]).is_err());
    assert!(gripper.command_bytes(&[0xFF; 15]).is_err());
    assert_eq!(
        gripper.last_command(),
        &command,
        "a rejected write changes nothing"
    );
    run_until(&mut gripper, 5.0, no_contacts, settled);
    let mut response = vec![0x04, 16];
    for register in gripper.status_registers() {
        response.extend_from_slice(&register.to_be_bytes());
    }
    let status = map.decode_status_response(&response);
    assert_eq!(status, Ok(gripper.status()));
    let status = gripper.status();
    assert_eq!(status.fingers.map(|f| f.position), [180; 3]);
    assert_eq!(status.fingers.map(|f| f.requested), [180; 3]);
    assert_eq!(
        gripper.status_bytes()[0],
        0xF9,
        "activated, basic, go-to, init done, all at request"
    );
    assert_eq!(
        scissor_position_for_deg(gripper.scissor_angle().to_degrees()).round(),
        153.0
    );
}

#[test]
fn identical_inputs_give_identical_outputs() {
    let run = || {
        let mut gripper = ready(GripMode::Basic);
        gripper.command(&GripperCommand::go(GripMode::Basic, 255, 173, 91));
        let mut trace = Vec::new();
        for k in 0..3000 {
            let mut contacts = GripperContacts::default();
            contacts.fingers[k % 3][(k / 400) % 3] = k > 900 && k % 7 == 0;
            let out = gripper.step(DT, &contacts);
            trace.push(out.fingers.map(|f| f.angles.map(f64::to_bits)));
        }
        trace
    };
    assert_eq!(run(), run());
}
