//! The `hold` report: every built-in object grasped top-down, lifted and held by the floating
//! gripper in physics.
//!
//! The gripper of [`GripperBody::build_floating`] hangs above a table whose top is the world's
//! z = 0 plane and is driven by the [`Gripper`] controller exactly as a user would drive the
//! device: a go-to command block in, contact flags from the phalanx forces, joint commands
//! out. The grasp is the task's routine ([`run_grasp`]) carried by a [`FloatingHand`].
//!
//! Two objects sit at the edge of what this grasp can hold, for reasons of geometry rather
//! than of the physics parameters:
//!
//! - `cube_40`: the 40 mm cube is exactly as wide as the 40 mm gap between fingers B's and
//!   C's inner pad edges (32 mm phalanges, see `PHALANX_WIDTH`), so finger A's push can slide
//!   it between B and C with no contact on them. A real basic-mode grasp of so small a part
//!   would use pinch mode.
//! - `flat_plate`: the 10 mm plate is held by the fingertip edges only and creeps slowly in
//!   them through the lift and hold, ending near the 10 mm tolerance.

use grasp_core::gripper::{FingerState, GripMode, Gripper, GripperCommand, GripperModel};
use grasp_core::objects::{builtin_objects, ObjectModel};
use grasp_core::progress::{Cancelled, Progress};
use grasp_core::sim::grasp::{
    held_clear, run_grasp, FloatingHand, GraspHeights, GraspPlan, GraspWatch, HoldDrift,
    LiftProfile, LiftStep, ObjectInHand, QuasiStatic,
};
use grasp_core::sim::gripper_body::top_down_rotation;
use grasp_core::sim::scene::resting_pose;
use grasp_core::sim::{
    GripperBody, GripperBodyConfig, PhysicsConfig, SimError, SimObject, Table, World,
};
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What the hold script does.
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
    /// When the hold may end early, the object at rest in the hand. Off by default: the
    /// report measures the whole hold (the settled hold's verdicts are compared with it by
    /// `tests/rust/sim_hold.rs`).
    pub quasi_static: QuasiStatic,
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
            quasi_static: QuasiStatic {
                enabled: false,
                ..QuasiStatic::default()
            },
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
    /// Physics steps run.
    pub physics_steps: u64,
    /// Time into the lift and hold at which the hold ended early, the object at rest in the
    /// hand (`None`: the whole hold ran); `max_displacement` and `slip` then include the drift
    /// extrapolated over the rest of the hold.
    pub settled_at: Option<f64>,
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

/// What the hold report measures during the grasp: the object's centre of mass relative to
/// the palm, from the end of the squeeze on.
struct HoldWatch<'a> {
    object: &'a SimObject,
    com_local: Point3<f64>,
    /// The centre of mass in the palm frame at the end of the squeeze.
    grasped: Point3<f64>,
    /// Height of the centre of mass at the end of the squeeze, m.
    com_start: f64,
    max_displacement: f64,
    tolerance: f64,
    drift: HoldDrift,
    profile_steps: usize,
    dt: f64,
    /// The displacement expected at the end of the hold, once the hold ended early, m.
    expected_slip: Option<f64>,
    settled_at: Option<f64>,
}

impl HoldWatch<'_> {
    /// The object's centre of mass in the palm frame.
    fn in_palm(&self, hand: &FloatingHand) -> Result<Point3<f64>, SimError> {
        let palm = hand.body.palm_pose(&hand.world)?;
        Ok(palm.inverse() * (self.object.pose(&hand.world)? * self.com_local))
    }
}

impl GraspWatch<FloatingHand> for HoldWatch<'_> {
    fn lift_skipped(&mut self, drift: f64) {
        self.max_displacement += drift;
    }

    fn object_in_hand(
        &mut self,
        hand: &mut FloatingHand,
    ) -> Result<Option<ObjectInHand>, SimError> {
        Ok(Some(ObjectInHand {
            com_in_palm: self.in_palm(hand)?,
            hand_only: held_clear(&hand.world, &hand.body, self.object),
        }))
    }

    fn squeezed(&mut self, hand: &mut FloatingHand) -> Result<bool, SimError> {
        self.grasped = self.in_palm(hand)?;
        self.com_start = (self.object.pose(&hand.world)? * self.com_local).z;
        Ok(true)
    }

    fn lifted(&mut self, hand: &mut FloatingHand, step: &LiftStep) -> Result<bool, SimError> {
        let in_palm = self.in_palm(hand)?;
        let moved = (in_palm - self.grasped).norm();
        self.max_displacement = self.max_displacement.max(moved);
        if step.holding {
            self.drift.sample(in_palm);
            let left = self.profile_steps.saturating_sub(step.index + 1);
            if let Some(drift) = self.drift.expected_drift(left as f64 * self.dt) {
                // The drift carried on over the rest of the hold keeps the object within the
                // tolerance: the full hold's verdict is known.
                if left > 0 && self.max_displacement.max(moved + drift) <= self.tolerance {
                    self.max_displacement = self.max_displacement.max(moved + drift);
                    self.expected_slip = Some(moved + drift);
                    self.settled_at = Some((step.index + 1) as f64 * self.dt);
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }
}

/// The scripted top-down grasp of one object: settle, close, squeeze, lift, hold.
pub fn run_hold(
    config: &PhysicsConfig,
    options: &HoldOptions,
    model: &ObjectModel,
) -> Result<(HoldRow, u64), SimError> {
    options.quasi_static.validate("quasi_static")?;
    let mut world = World::new(config)?;
    let table = Table::add(&mut world, [0.0, 0.0], [1.0, 1.0, 0.05], 0.0)?;
    let object = SimObject::add(
        &mut world,
        model,
        &resting_pose(model, [0.0, 0.0], table.top_z),
    )?;
    let dt = config.timestep_s;
    let heights = GraspHeights::over(0.0, model.height());
    let z = heights.palm_open();
    let palm_pose = Isometry3::from_parts(Vector3::new(0.0, 0.0, z).into(), top_down_rotation());
    let body = GripperBody::build_floating(&mut world, &palm_pose, &options.gripper)?;
    let gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
    let mut hand = FloatingHand::new(world, body, gripper, z);

    let steps = |t: f64| (t / dt).round().max(0.0) as usize;
    let lift_time = options.lift_height / options.lift_speed.max(1e-6);
    let plan = GraspPlan {
        close: GripperCommand::go(GripMode::Basic, 255, options.speed, options.force),
        settle_steps: steps(options.settle_time),
        close_steps: steps(options.close_timeout),
        squeeze_steps: steps(options.squeeze_time),
        lift: LiftProfile::Timed {
            height: options.lift_height,
            speed: options.lift_speed,
            steps: steps(lift_time + options.hold_time),
            dt,
        },
        dt,
        quasi_static: options.quasi_static,
    };
    let mut watch = HoldWatch {
        object: &object,
        com_local: Point3::from(model.mass_properties.center_of_mass.coords),
        grasped: Point3::origin(),
        com_start: 0.0,
        max_displacement: 0.0,
        tolerance: options.tolerance,
        drift: HoldDrift::new(options.quasi_static, dt),
        profile_steps: plan.lift.steps(),
        dt,
        expected_slip: None,
        settled_at: None,
    };
    let run = run_grasp(&mut hand, &plan, &heights, &mut watch)?;
    let closing_time = run.closing_steps.map_or(f64::NAN, |n| n as f64 * dt);
    let max_disp = watch.max_displacement;
    let slip = match watch.expected_slip {
        Some(s) => s,
        None => (watch.in_palm(&hand)? - watch.grasped).norm(),
    };
    let lifted = (object.pose(&hand.world)? * watch.com_local).z - watch.com_start;
    let contacts_at_end = hand.body.sense(&hand.world).count();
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
    if let (Some(reason), Some(out)) = (&mut failure, &run.last_lift) {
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
            physics_steps: hand.world.steps(),
            settled_at: watch.settled_at,
        },
        hand.world.steps(),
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

/// The `hold` report: every built-in object through [`run_hold`] (in parallel on the rayon
/// pool). An object whose world faults gets a row with the fault as its failure.
pub fn run_hold_validation(config: &PhysicsConfig, options: &HoldOptions) -> HoldReport {
    let report = run_hold_validation_with_progress(config, options, &Progress::new());
    // Nothing can cancel the progress made here.
    report.unwrap_or_else(|cancelled| unreachable!("{cancelled}"))
}

/// [`run_hold_validation`], counting the objects in `progress` and checking it before each:
/// once it is cancelled the objects in flight finish and the run returns [`Cancelled`].
pub fn run_hold_validation_with_progress(
    config: &PhysicsConfig,
    options: &HoldOptions,
    progress: &Progress,
) -> Result<HoldReport, Cancelled> {
    let specs = builtin_objects();
    progress.add_total(specs.len() as u64);
    let start = std::time::Instant::now();
    let results: Vec<(HoldRow, u64)> = specs
        .par_iter()
        .map(|spec| {
            progress.check()?;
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
                physics_steps: 0,
                settled_at: None,
            };
            let row = match spec.build(None) {
                Ok(model) => match run_hold(config, options, &model) {
                    Ok(r) => r,
                    Err(e) => (fail(e.to_string()), 0),
                },
                Err(e) => (fail(e.to_string()), 0),
            };
            progress.advance(1);
            Ok(row)
        })
        .collect::<Result<_, Cancelled>>()?;
    let wall = start.elapsed().as_secs_f64();
    let steps: u64 = results.iter().map(|r| r.1).sum();
    let threads = rayon::current_num_threads().min(specs.len()).max(1) as f64;
    let rows: Vec<HoldRow> = results.into_iter().map(|r| r.0).collect();
    Ok(HoldReport {
        held: rows.iter().filter(|r| r.held).count(),
        rows,
        options: options.clone(),
        physics: config.clone(),
        step_time_s: if steps > 0 {
            wall * threads / steps as f64
        } else {
            f64::NAN
        },
    })
}
