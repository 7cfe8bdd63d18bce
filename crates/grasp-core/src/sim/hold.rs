//! Grasp validation in physics (issue 3): the `hold` report (every built-in object grasped
//! top-down, lifted and held) and the empty close against SPEC's reference curve.
//!
//! Both run the floating gripper of [`GripperBody::build_floating`] above a table whose top is
//! the world's z = 0 plane, driven by the [`Gripper`] controller exactly as a user would drive
//! the device: a go-to command block in, contact flags from the phalanx forces, joint commands
//! out.
//!
//! # Measured result (defaults; the parameter sweep is tabled in [`super::config`])
//!
//! 23 of 24 hold (3 substeps, 6 PGS iterations, 60 Hz contacts, pad friction 1.5, the
//! three-multibody gripper; about 0.3 ms per step of this scene, the test about 10 s on 2
//! cores); only `flat_plate` fails, by 0.1 mm. With one gripper multibody at 8 substeps and 2
//! PGS iterations (stop 11) 22 held, and the two failures were:
//!
//! - `cube_40`, dropped: the 40 mm cube is exactly as wide as the 40 mm gap between B's and
//!   C's inner pad edges (32 mm phalanges, see `PHALANX_WIDTH`), so A's push slides it between
//!   B and C with no contact on them (0 contacts at the end). A real basic-mode grasp of so
//!   small a part would use pinch mode; with static contacts at 120 Hz it happened to hold
//!   (not adopted: the sphere then fell through the table).
//! - `flat_plate`, 10.5 mm: the 10 mm plate is held by the fingertip edges only and creeps
//!   slowly in them through the 4 s lift and hold (0.5 mm past the tolerance; 7.4 mm at the
//!   old 4-substep defaults, which held it while dropping four other objects).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::PhysicsConfig;
use super::error::SimError;
use super::gripper_body::{
    top_down_rotation, GripperBody, GripperBodyConfig, FINGER_SPLAY_DEG, PHALANX_THICKNESS,
};
use super::scene::{resting_pose, SimObject, Table};
use super::world::World;
use crate::gripper::model::{empty_close_reference_deg, PALM_TO_JOINT1, PHALANX_LENGTHS};
use crate::gripper::{
    FingerState, GripMode, Gripper, GripperCommand, GripperModel, GripperOutputs, MotionStatus,
};
use crate::objects::{builtin_objects, ObjectModel};

/// Palm y of the finger bases (the palm face, where the palm proximity sensor looks out), m.
pub const PALM_FACE_Y: f64 = 0.0214;

/// What the hold script does; the defaults are issue 3's report 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HoldOptions {
    /// Force byte of the grasp (128: half force).
    pub force: u8,
    /// Speed byte of the grasp (255: full speed).
    pub speed: u8,
    /// Lift height, m.
    pub lift_height: f64,
    /// Lift speed, m/s.
    pub lift_speed: f64,
    /// Hold time after the lift, s.
    pub hold_time: f64,
    /// Largest displacement of the object's centre of mass relative to the palm, from its
    /// grasped pose, for a grasp to count as held, m.
    pub tolerance: f64,
    /// Time the object settles on the table before the grasp, s.
    pub settle_time: f64,
    /// Time the closed hand keeps squeezing before the lift, s (lets the contacts settle so
    /// the grasped pose is a rest pose).
    pub squeeze_time: f64,
    /// Longest closing phase before the grasp is given up, s.
    pub close_timeout: f64,
    /// Gripper physics parameters.
    pub gripper: GripperBodyConfig,
}

impl Default for HoldOptions {
    fn default() -> Self {
        HoldOptions {
            force: 128,
            speed: 255,
            lift_height: 0.20,
            lift_speed: 0.10,
            hold_time: 2.0,
            tolerance: 0.01,
            settle_time: 0.2,
            squeeze_time: 0.3,
            close_timeout: 4.0,
            gripper: GripperBodyConfig::default(),
        }
    }
}

/// One object's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HoldRow {
    /// Object name.
    pub name: String,
    /// Object mass, kg.
    pub mass: f64,
    /// Whether the object stayed within the tolerance of its grasped pose relative to the palm
    /// through the lift and the hold.
    pub held: bool,
    /// Largest displacement of the centre of mass relative to the palm during lift and hold, m.
    pub max_displacement: f64,
    /// Displacement at the end of the hold, m.
    pub slip: f64,
    /// Height the object was lifted by at the end (its centre of mass), m.
    pub lifted: f64,
    /// Phalanges in contact (force above the threshold) at the end.
    pub contacts_at_end: usize,
    /// Time from the close command until every finger stopped, s.
    pub closing_time: f64,
    /// Why it did not hold (`None` when held).
    pub failure: Option<String>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HoldReport {
    /// One row per object, in the built-in order.
    pub rows: Vec<HoldRow>,
    /// How many held.
    pub held: usize,
    /// The options used.
    pub options: HoldOptions,
    /// The physics parameters used.
    pub physics: PhysicsConfig,
    /// Wall-clock time per physics step, averaged over all runs, s.
    pub step_time_s: f64,
}

impl HoldReport {
    /// The report as a plain-text table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>6} {:>5} {:>9} {:>8} {:>8} {:>4} {:>7}  {}\n",
            "object", "kg", "held", "max mm", "slip mm", "lift mm", "cnt", "close s", "failure"
        );
        for r in &self.rows {
            s += &format!(
                "{:<16} {:>6.3} {:>5} {:>9.2} {:>8.2} {:>8.1} {:>4} {:>7.2}  {}\n",
                r.name,
                r.mass,
                if r.held { "yes" } else { "NO" },
                r.max_displacement * 1e3,
                r.slip * 1e3,
                r.lifted * 1e3,
                r.contacts_at_end,
                r.closing_time,
                r.failure.as_deref().unwrap_or("")
            );
        }
        s += &format!(
            "held {} of {}; {:.1} us per step\n",
            self.held,
            self.rows.len(),
            self.step_time_s * 1e6
        );
        s
    }
}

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

/// The palm height (above the table top) that keeps the deepest fingertip of `out`'s
/// current joint angles `clearance` above the table, but the palm face no lower than
/// `palm_floor`: how the scripted grasps follow the closing fingers down until the first
/// touch.
pub fn palm_height_following(out: &GripperOutputs, clearance: f64, palm_floor: f64) -> f64 {
    let deepest = out
        .fingers
        .iter()
        .map(|f| finger_depth(f.angles))
        .fold(0.0, f64::max);
    (clearance + deepest).max(palm_floor)
}

/// The scripted top-down grasp of one object: settle, close, squeeze, lift, hold.
pub fn run_hold(
    config: &PhysicsConfig,
    options: &HoldOptions,
    model: &ObjectModel,
) -> Result<(HoldRow, u64), SimError> {
    let mut world = World::new(config)?;
    let table = Table::add(&mut world, [0.0, 0.0], [1.0, 1.0, 0.05], 0.0)?;
    let object = SimObject::add(
        &mut world,
        model,
        &resting_pose(model, [0.0, 0.0], table.top_z),
    )?;
    let height = model.height();
    let dt = config.timestep_s;
    // Where the lowest finger point goes: into the object's lower half, 3 mm above the table
    // at least, and never so low that the palm face would touch the object's top.
    let clearance = (0.5 * height - 0.01).clamp(0.003, 0.04);
    let palm_floor = height + PALM_FACE_Y + 0.005;
    let palm_z_for = |angles: [f64; 3]| (clearance + finger_depth(angles)).max(palm_floor);
    let mut z = palm_z_for([0.0; 3]);
    let rotation = top_down_rotation();
    let palm_pose = Isometry3::from_parts(Vector3::new(0.0, 0.0, z).into(), rotation);
    let body = GripperBody::build_floating(&mut world, &palm_pose, &options.gripper)?;
    let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);

    let steps = |t: f64| (t / dt).round().max(0.0) as usize;
    let step = |world: &mut World,
                gripper: &mut Gripper,
                z: f64,
                vz: f64|
     -> Result<GripperOutputs, SimError> {
        body.set_palm_target(
            world,
            &Vector3::new(0.0, 0.0, z),
            &Vector3::new(0.0, 0.0, vz),
        )?;
        let (out, _) = body.control(world, gripper)?;
        world.step()?;
        Ok(out)
    };
    for _ in 0..steps(options.settle_time) {
        step(&mut world, &mut gripper, z, 0.0)?;
    }
    gripper.command(&GripperCommand::go(
        GripMode::Basic,
        255,
        options.speed,
        options.force,
    ));
    // Close: the palm follows the fingers down until the first finger touches.
    let mut closing_time = f64::NAN;
    let mut touched = false;
    // The status may read "stopped" before the go-to takes effect; only a stop after motion
    // ends the close.
    let mut was_moving = false;
    for i in 0..steps(options.close_timeout) {
        let out = step(&mut world, &mut gripper, z, 0.0)?;
        touched |= out
            .fingers
            .iter()
            .any(|f| f.latched_contacts.iter().any(|&c| c));
        if !touched {
            z = palm_height_following(&out, clearance, palm_floor);
        }
        let moving = out.status.motion == MotionStatus::Moving;
        if was_moving && !moving {
            closing_time = (i + 1) as f64 * dt;
            break;
        }
        was_moving |= moving;
    }
    for _ in 0..steps(options.squeeze_time) {
        step(&mut world, &mut gripper, z, 0.0)?;
    }
    let com_local = Point3::from(model.mass_properties.center_of_mass.coords);
    let rel = |world: &World| -> Result<Point3<f64>, SimError> {
        let palm = body.palm_pose(world)?;
        Ok(palm.inverse() * (object.pose(world)? * com_local))
    };
    let grasped = rel(&world)?;
    let com_start = (object.pose(&world)? * com_local).z;
    let mut max_disp: f64 = 0.0;
    let lift_time = options.lift_height / options.lift_speed.max(1e-6);
    let z0 = z;
    let mut last = None;
    for i in 0..steps(lift_time + options.hold_time) {
        let t = (i + 1) as f64 * dt;
        let (target, v) = if t < lift_time {
            (z0 + options.lift_speed * t, options.lift_speed)
        } else {
            (z0 + options.lift_height, 0.0)
        };
        last = Some(step(&mut world, &mut gripper, target, v)?);
        max_disp = max_disp.max((rel(&world)? - grasped).norm());
    }
    let slip = (rel(&world)? - grasped).norm();
    let lifted = (object.pose(&world)? * com_local).z - com_start;
    let contacts_at_end = body.sense(&world).count();
    let mut failure = None;
    if closing_time.is_nan() {
        failure = Some("fingers still moving at the close timeout".to_string());
    } else if lifted < 0.5 * options.lift_height {
        failure = Some(format!("dropped: lifted only {:.0} mm", lifted * 1e3));
    } else if max_disp > options.tolerance {
        failure = Some(format!(
            "moved {:.1} mm relative to the palm",
            max_disp * 1e3
        ));
    }
    if let (Some(reason), Some(out)) = (&mut failure, &last) {
        let states: Vec<&str> = out.fingers.iter().map(|f| state_name(f.state)).collect();
        reason.push_str(&format!(" (fingers {})", states.join("/")));
    }
    Ok((
        HoldRow {
            name: model.name.clone(),
            mass: model.mass_properties.mass,
            held: failure.is_none(),
            max_displacement: max_disp,
            slip,
            lifted,
            contacts_at_end,
            closing_time,
            failure,
        },
        world.steps(),
    ))
}

fn state_name(s: FingerState) -> &'static str {
    match s {
        FingerState::Holding => "holding",
        FingerState::Open => "open",
        _ => {
            if s.is_moving() {
                "moving"
            } else {
                "stopped"
            }
        }
    }
}

/// Issue 3's `hold` report: every built-in object through [`run_hold`] (in parallel on the
/// rayon pool). An object whose world faults gets a row with the fault as its failure.
pub fn run_hold_validation(config: &PhysicsConfig, options: &HoldOptions) -> HoldReport {
    let specs = builtin_objects();
    let start = std::time::Instant::now();
    let results: Vec<(HoldRow, u64)> = specs
        .par_iter()
        .map(|spec| {
            let fail = |reason: String| HoldRow {
                name: spec.name.clone(),
                mass: spec.mass.unwrap_or(f64::NAN),
                held: false,
                max_displacement: f64::NAN,
                slip: f64::NAN,
                lifted: f64::NAN,
                contacts_at_end: 0,
                closing_time: f64::NAN,
                failure: Some(reason),
            };
            match spec.build(None) {
                Ok(model) => match run_hold(config, options, &model) {
                    Ok(r) => r,
                    Err(e) => (fail(e.to_string()), 0),
                },
                Err(e) => (fail(e.to_string()), 0),
            }
        })
        .collect();
    let wall = start.elapsed().as_secs_f64();
    let steps: u64 = results.iter().map(|r| r.1).sum();
    let threads = rayon::current_num_threads().min(specs.len()).max(1) as f64;
    let rows: Vec<HoldRow> = results.into_iter().map(|r| r.0).collect();
    HoldReport {
        held: rows.iter().filter(|r| r.held).count(),
        rows,
        options: options.clone(),
        physics: config.clone(),
        step_time_s: if steps > 0 {
            wall * threads / steps as f64
        } else {
            f64::NAN
        },
    }
}

/// The empty close in physics against SPEC's eq. 4.4.4.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EmptyCloseReport {
    /// RMSE of the simulated link angles against the reference at the same motor position,
    /// links 1, 2, 3 over all three fingers and the whole close, degrees.
    pub rmse_deg: [f64; 3],
    /// Largest error per link, degrees.
    pub max_error_deg: [f64; 3],
    /// Time until the fingers stopped, s.
    pub closing_time: f64,
    /// Samples (steps) compared.
    pub samples: usize,
}

/// Closes the floating gripper with no object (basic mode, the given speed and force bytes)
/// and compares every step's simulated joint angles with the reference curve at the motor
/// position the controller reports.
pub fn run_empty_close(
    config: &PhysicsConfig,
    gripper_config: &GripperBodyConfig,
    speed: u8,
    force: u8,
) -> Result<EmptyCloseReport, SimError> {
    let mut world = World::new(config)?;
    let pose = Isometry3::from_parts(Vector3::new(0.0, 0.0, 0.5).into(), top_down_rotation());
    let body = GripperBody::build_floating(&mut world, &pose, gripper_config)?;
    let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, speed, force));
    let target = pose.translation.vector;
    let mut sq = [0.0; 3];
    let mut max_err: [f64; 3] = [0.0; 3];
    let mut n = 0usize;
    let mut closing_time = f64::NAN;
    let dt = config.timestep_s;
    let steps = (10.0 / dt) as usize;
    for i in 0..steps {
        body.set_palm_target(&mut world, &target, &Vector3::zeros())?;
        let (out, _) = body.control(&mut world, &mut gripper)?;
        world.step()?;
        let sim = body.joint_angles(&world)?;
        for (f, finger) in out.fingers.iter().enumerate() {
            let reference = empty_close_reference_deg(finger.motor);
            for k in 0..3 {
                let e = sim[f][k].to_degrees() - reference[k];
                sq[k] += e * e;
                max_err[k] = max_err[k].max(e.abs());
            }
        }
        n += 1;
        if out.status.motion != MotionStatus::Moving && i > 0 {
            closing_time = (i + 1) as f64 * dt;
            break;
        }
    }
    let count = (3 * n).max(1) as f64;
    Ok(EmptyCloseReport {
        rmse_deg: sq.map(|s| (s / count).sqrt()),
        max_error_deg: max_err,
        closing_time,
        samples: n,
    })
}

/// One closing of the gripper on an object (report 2 of issue 3, after the empty close).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosingReport {
    /// Which closing: object and orientation.
    pub case: String,
    /// Time from the close command until every finger stopped, s (NaN: still moving at the
    /// timeout).
    pub closing_time: f64,
    /// Phalanges in contact at the end.
    pub contacts_at_end: usize,
    /// When each link of fingers A, B, C first touched (the state machine's contact latch),
    /// s after the close command; `None`: it never touched.
    pub contact_times: [[Option<f64>; 3]; 3],
    /// The link sequence seen in the joint curves, per finger: e.g. `"1, then 2, 3"`.
    pub sequence: [String; 3],
    /// Whether some link kept closing after a more proximal link of its finger stopped on
    /// the object (the adaptive wrap of the state machine), in the simulated joint angles.
    pub distal_links_kept_closing: bool,
    /// Simulated joint angles every 10 ms: time (s) and fingers A, B, C by links 1..3 (rad).
    pub joint_curves: Vec<(f64, [[f64; 3]; 3])>,
}

/// The closings of the `validate gripper` report: the paperback book lying flat and standing
/// on its long edge, and the bottle upright.
pub fn closing_cases() -> Vec<(String, &'static str, UnitQuaternion<f64>)> {
    let on_edge = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    vec![
        (
            "book_paperback lying flat".into(),
            "book_paperback",
            UnitQuaternion::identity(),
        ),
        (
            "book_paperback on its long edge".into(),
            "book_paperback",
            on_edge,
        ),
        (
            "bottle upright".into(),
            "bottle",
            UnitQuaternion::identity(),
        ),
    ]
}

/// Closes the floating gripper (basic mode, `speed` and `force` bytes) top-down on `model`
/// turned by `rotation` and resting on the table; logs the joint curves and the contact
/// sequence.
pub fn run_closing(
    config: &PhysicsConfig,
    gripper_config: &GripperBodyConfig,
    case: &str,
    model: &ObjectModel,
    rotation: &UnitQuaternion<f64>,
    speed: u8,
    force: u8,
) -> Result<ClosingReport, SimError> {
    let mut world = World::new(config)?;
    let table = Table::add(&mut world, [0.0, 0.0], [1.0, 1.0, 0.05], 0.0)?;
    // Rest the turned object on the table, its narrow horizontal side across world x.
    let turned = Isometry3::from_parts(Translation3::identity(), *rotation);
    let points = crate::task::outline::surface_points(model);
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in &points {
        let w = turned * p;
        lo = lo.inf(&w.coords);
        hi = hi.sup(&w.coords);
    }
    let extent = hi - lo;
    let yaw = if extent.x > extent.y {
        std::f64::consts::FRAC_PI_2
    } else {
        0.0
    };
    let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    let centre = spin * ((lo + hi) / 2.0);
    let pose = Isometry3::from_parts(
        Translation3::new(-centre.x, -centre.y, table.top_z - lo.z),
        spin * rotation,
    );
    SimObject::add(&mut world, model, &pose)?;
    let height = extent.z;
    let clearance = (0.5 * height - 0.01).clamp(0.003, 0.04);
    let palm_floor = height + PALM_FACE_Y + 0.005;
    let mut z = (clearance + finger_depth([0.0; 3])).max(palm_floor);
    let palm_pose = Isometry3::from_parts(Vector3::new(0.0, 0.0, z).into(), top_down_rotation());
    let body = GripperBody::build_floating(&mut world, &palm_pose, gripper_config)?;
    let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
    let dt = config.timestep_s;
    let settle = (0.2 / dt) as usize;
    for _ in 0..settle {
        body.set_palm_target(&mut world, &Vector3::new(0.0, 0.0, z), &Vector3::zeros())?;
        body.control(&mut world, &mut gripper)?;
        world.step()?;
    }
    gripper.command(&GripperCommand::go(GripMode::Basic, 255, speed, force));
    let mut contact_times = [[None; 3]; 3];
    let mut curves = Vec::new();
    let mut closing_time = f64::NAN;
    let mut was_moving = false;
    let mut touched = false;
    let every = ((0.01 / dt).round() as usize).max(1);
    for i in 0..(6.0 / dt) as usize {
        body.set_palm_target(&mut world, &Vector3::new(0.0, 0.0, z), &Vector3::zeros())?;
        let (out, _) = body.control(&mut world, &mut gripper)?;
        world.step()?;
        let t = (i + 1) as f64 * dt;
        for (finger, times) in out.fingers.iter().zip(contact_times.iter_mut()) {
            for (latched, time) in finger.latched_contacts.iter().zip(times.iter_mut()) {
                if *latched && time.is_none() {
                    *time = Some(t);
                }
            }
        }
        touched |= out
            .fingers
            .iter()
            .any(|f| f.latched_contacts.iter().any(|&c| c));
        if !touched {
            z = palm_height_following(&out, clearance, palm_floor);
        }
        if i % every == 0 {
            curves.push((t, body.joint_angles(&world)?));
        }
        let moving = out.status.motion == MotionStatus::Moving;
        if was_moving && !moving {
            closing_time = t;
            curves.push((t, body.joint_angles(&world)?));
            break;
        }
        was_moving |= moving;
    }
    let contacts_at_end = body.sense(&world).count();
    let sequence = std::array::from_fn(|f| describe_sequence(&contact_times[f]));
    let distal_links_kept_closing = wrapped(&contact_times, &curves);
    Ok(ClosingReport {
        case: case.to_string(),
        closing_time,
        contacts_at_end,
        contact_times,
        sequence,
        distal_links_kept_closing,
        joint_curves: curves,
    })
}

/// "1, then 2, 3": links grouped by the time they touched, earliest first.
fn describe_sequence(times: &[Option<f64>; 3]) -> String {
    let mut touched: Vec<(f64, usize)> = times
        .iter()
        .enumerate()
        .filter_map(|(k, t)| t.map(|t| (t, k + 1)))
        .collect();
    if touched.is_empty() {
        return "no contact".into();
    }
    touched.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for (t, k) in touched {
        if t - last > 0.005 || groups.is_empty() {
            groups.push(vec![k]);
        } else if let Some(g) = groups.last_mut() {
            g.push(k);
        }
        last = t;
    }
    groups
        .iter()
        .map(|g| {
            g.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(" and ")
        })
        .collect::<Vec<_>>()
        .join(", then ")
}

/// Whether, in some finger, a link distal to one that touched kept closing afterwards by at
/// least 2 degrees in the simulated joint angles.
fn wrapped(times: &[[Option<f64>; 3]; 3], curves: &[(f64, [[f64; 3]; 3])]) -> bool {
    for (f, finger) in times.iter().enumerate() {
        for (k, t) in finger.iter().enumerate() {
            let Some(t) = t else { continue };
            let at = curves.iter().find(|(s, _)| *s >= *t);
            let (Some((_, a)), Some((_, b))) = (at, curves.last()) else {
                continue;
            };
            if (k + 1..3).any(|d| b[f][d] - a[f][d] > 2f64.to_radians()) {
                return true;
            }
        }
    }
    false
}
