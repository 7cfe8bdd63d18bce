//! The `gripper` validation: the simulated gripper's empty close against the reference curve
//! of SPEC's eq. 4.4.4, and its closings on objects (the link sequence of the adaptive wrap).
//!
//! Both run the floating gripper of [`GripperBody::build_floating`], top-down, in basic mode.

use grasp_core::gripper::model::empty_close_reference_deg;
use grasp_core::gripper::{GripMode, Gripper, GripperCommand, GripperModel, MotionStatus};
use grasp_core::objects::ObjectModel;
use grasp_core::sim::grasp::GraspHeights;
use grasp_core::sim::gripper_body::top_down_rotation;
use grasp_core::sim::{
    GripperBody, GripperBodyConfig, PhysicsConfig, SimError, SimObject, Table, World,
};
use grasp_core::task::outline::surface_points;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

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

/// One closing of the gripper on an object.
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
    let points = surface_points(model);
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
    let heights = GraspHeights::over(0.0, extent.z);
    let mut z = heights.palm_open();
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
            z = heights.palm_following(&out);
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
