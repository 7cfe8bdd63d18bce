//! The thesis's arm validation (sections 4.8.2 and 5.1): two Cartesian paths, a grid through
//! the action space and a planar circle, are planned through the redundancy-resolved IK and
//! cubic PTP motions, then replayed by a second model of the arm; the 13 quantities of
//! Table 4.7 (7 joints, x, y, z, roll, pitch, yaw) are compared sample by sample as RMSE.
//!
//! The replay is the runtime's [`ArmReplay`] trait, so the same report runs against the
//! kinematic replay here and against the simulated arm of the physics engine
//! ([`SimulatedArmReplay`](grasp_core::sim::SimulatedArmReplay)).

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use grasp_core::arm::urdf::UrdfChain;
use grasp_core::arm::{
    roll_pitch_yaw, tool_down_pose, wrap_angle, ArmModel, ArmReplay, ConfigurationSet,
    JointTrajectory, Joints, KinematicsError, PtpPath, ReplaySample, SolveOptions,
    TrajectoryLimits, JOINT_COUNT,
};

/// Box of tool-point positions above the table, in the robot base frame (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// X range (away from the robot).
    pub x: [f64; 2],
    /// Y range.
    pub y: [f64; 2],
    /// Z range (height of the tool point above the robot base plane).
    pub z: [f64; 2],
}

impl Default for Workspace {
    fn default() -> Self {
        Workspace {
            x: [0.50, 0.70],
            y: [-0.20, 0.20],
            z: [0.10, 0.40],
        }
    }
}

impl Workspace {
    /// Centre of the box.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(
            0.5 * (self.x[0] + self.x[1]),
            0.5 * (self.y[0] + self.y[1]),
            0.5 * (self.z[0] + self.z[1]),
        )
    }

    fn validate(&self) -> Result<(), KinematicsError> {
        for (name, range) in [("x", self.x), ("y", self.y), ("z", self.z)] {
            if !(range[0].is_finite() && range[1].is_finite() && range[0] <= range[1]) {
                return Err(KinematicsError::InvalidInput {
                    field: format!("workspace.{name}"),
                    value: format!("{range:?}"),
                    expected: "finite [min, max] with min <= max (m)".into(),
                });
            }
        }
        Ok(())
    }
}

/// A named sequence of tool poses to visit.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationPath {
    /// Path name used in reports.
    pub name: String,
    /// Tool poses in order.
    pub waypoints: Vec<Isometry3<f64>>,
}

fn count_at_least(field: &str, value: usize, min: usize) -> Result<(), KinematicsError> {
    if value < min || value > 10_000 {
        return Err(KinematicsError::InvalidInput {
            field: field.into(),
            value: value.to_string(),
            expected: format!("a count in [{min}, 10000]"),
        });
    }
    Ok(())
}

/// The "action space" path: a serpentine through a `counts[0] x counts[1] x counts[2]` grid of
/// the workspace, tool pointing down, so that every grid point is visited once and consecutive
/// points are neighbours.
pub fn action_space_grid(
    workspace: &Workspace,
    counts: [usize; 3],
    yaw: f64,
) -> Result<ValidationPath, KinematicsError> {
    workspace.validate()?;
    for (axis, n) in ["x", "y", "z"].iter().zip(counts) {
        count_at_least(&format!("grid.{axis}"), n, 1)?;
    }
    let axis_value = |range: [f64; 2], n: usize, k: usize| {
        if n == 1 {
            0.5 * (range[0] + range[1])
        } else {
            range[0] + (range[1] - range[0]) * k as f64 / (n - 1) as f64
        }
    };
    let mut waypoints = Vec::with_capacity(counts.iter().product());
    for iz in 0..counts[2] {
        // Top layer first; the serpentine reverses its direction on every row and layer.
        let z = axis_value(workspace.z, counts[2], counts[2] - 1 - iz);
        for row in 0..counts[1] {
            let iy = if iz % 2 == 0 {
                row
            } else {
                counts[1] - 1 - row
            };
            let y = axis_value(workspace.y, counts[1], iy);
            for col in 0..counts[0] {
                let forward = (iz * counts[1] + row).is_multiple_of(2);
                let ix = if forward { col } else { counts[0] - 1 - col };
                let x = axis_value(workspace.x, counts[0], ix);
                waypoints.push(tool_down_pose(Vector3::new(x, y, z), yaw));
            }
        }
    }
    Ok(ValidationPath {
        name: "action_space_grid".into(),
        waypoints,
    })
}

/// The planar circle path: `points` poses on a horizontal circle, tool pointing down, closed
/// back to its start.
pub fn planar_circle(
    centre: Vector3<f64>,
    radius: f64,
    points: usize,
    yaw: f64,
) -> Result<ValidationPath, KinematicsError> {
    count_at_least("circle.points", points, 3)?;
    if !(radius.is_finite() && radius > 0.0 && radius < 1.0) {
        return Err(KinematicsError::InvalidInput {
            field: "circle.radius".into(),
            value: format!("{radius}"),
            expected: "a radius in (0, 1) m".into(),
        });
    }
    let waypoints = (0..=points)
        .map(|k| {
            let angle = std::f64::consts::TAU * k as f64 / points as f64;
            let p = centre + Vector3::new(radius * angle.cos(), radius * angle.sin(), 0.0);
            tool_down_pose(p, yaw)
        })
        .collect();
    Ok(ValidationPath {
        name: "planar_circle".into(),
        waypoints,
    })
}

/// Replays the plan through forward kinematics and reads the joints back through the
/// analytic IK at the plan's configuration set and arm angle - the round trip a controller
/// commanding Cartesian poses with an arm angle (as the iiwa's Sunrise controller does) goes
/// through. `forward` computes the tool pose from the joints; the default is the DH model.
pub struct KinematicReplay<'a> {
    arm: &'a ArmModel,
    name: String,
    forward: Box<ForwardModel<'a>>,
}

/// A forward-kinematics function from joints to the tool pose.
pub type ForwardModel<'a> = dyn Fn(&Joints) -> Result<Isometry3<f64>, KinematicsError> + 'a;

impl<'a> KinematicReplay<'a> {
    /// Replay through the DH model's own forward kinematics.
    pub fn dh(arm: &'a ArmModel) -> Self {
        KinematicReplay {
            arm,
            name: "kinematic replay (DH forward kinematics, analytic IK read-back)".into(),
            forward: Box::new(move |q| arm.tool_pose(q)),
        }
    }

    /// Replay through the bundled URDF of the arm (an independent description of the same
    /// chain, loaded with urdf-rs), with the arm's tool on its flange.
    pub fn urdf(arm: &'a ArmModel) -> Result<Self, KinematicsError> {
        let chain = UrdfChain::iiwa14().map_err(|e| KinematicsError::Model(e.to_string()))?;
        let tool = *arm.tool();
        Ok(KinematicReplay {
            arm,
            name: "kinematic replay (URDF forward kinematics, analytic IK read-back)".into(),
            forward: Box::new(move |q| {
                chain
                    .forward(q)
                    .map(|flange| flange * tool)
                    .map_err(|e| KinematicsError::Model(e.to_string()))
            }),
        })
    }

    /// Replay through another forward model.
    pub fn with_forward(
        arm: &'a ArmModel,
        name: impl Into<String>,
        forward: impl Fn(&Joints) -> Result<Isometry3<f64>, KinematicsError> + 'a,
    ) -> Self {
        KinematicReplay {
            arm,
            name: name.into(),
            forward: Box::new(forward),
        }
    }
}

impl ArmReplay for KinematicReplay<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn reset(&mut self, _joints: &Joints) -> Result<(), KinematicsError> {
        Ok(())
    }

    fn sample(&mut self, _t: f64, planned: &Joints) -> Result<ReplaySample, KinematicsError> {
        let tool_pose = (self.forward)(planned)?;
        let (cs, psi): (ConfigurationSet, f64) = self.arm.arm_angle(planned)?;
        let joints = self.arm.ik_unbounded(&tool_pose, cs, psi)?;
        Ok(ReplaySample { joints, tool_pose })
    }
}

/// Settings of the arm validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationConfig {
    /// Joints at the start of every path.
    pub home: Joints,
    /// IK and redundancy options used to plan every waypoint.
    pub solve: SolveOptions,
    /// PTP speed settings.
    pub trajectory: TrajectoryLimits,
    /// Rate at which plan and replay are compared, Hz.
    pub sample_rate_hz: f64,
    /// Workspace of the grid path.
    pub workspace: Workspace,
    /// Grid points along x, y and z.
    pub grid: [usize; 3],
    /// Circle centre (m).
    pub circle_centre: [f64; 3],
    /// Circle radius (m).
    pub circle_radius: f64,
    /// Points on the circle.
    pub circle_points: usize,
    /// Tool yaw on both paths (rad).
    pub yaw: f64,
}

impl ValidationConfig {
    /// Defaults for `arm`: home above the workspace centre, 4 x 3 x 3 grid, a 0.10 m circle
    /// of 36 points, 100 Hz comparison, full speed.
    pub fn for_arm(arm: &ArmModel) -> Result<Self, KinematicsError> {
        let workspace = Workspace::default();
        Ok(ValidationConfig {
            home: arm.home()?,
            solve: SolveOptions::default(),
            trajectory: TrajectoryLimits::default(),
            sample_rate_hz: 100.0,
            workspace,
            grid: [4, 3, 3],
            circle_centre: [0.60, 0.0, 0.30],
            circle_radius: 0.10,
            circle_points: 36,
            yaw: 0.0,
        })
    }
}

/// RMSE and largest error of one compared quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantityError {
    /// Quantity name (q1..q7, x, y, z, roll, pitch, yaw).
    pub name: String,
    /// Unit (rad or m).
    pub unit: String,
    /// Root mean squared error over the samples (thesis eq. 4.8.2).
    pub rmse: f64,
    /// Largest absolute error.
    pub max_abs: f64,
}

/// Result of one path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathReport {
    /// Path name.
    pub path: String,
    /// Replay name.
    pub replay: String,
    /// Waypoints of the path.
    pub waypoints: usize,
    /// Waypoints the planner could not solve (their index and the reason).
    pub unsolved: Vec<(usize, String)>,
    /// Samples compared.
    pub samples: usize,
    /// Duration of the planned motion, s.
    pub duration_s: f64,
    /// The 13 quantities of thesis Table 4.7.
    pub quantities: Vec<QuantityError>,
    /// Share of waypoints whose arm angle differs from the previous one.
    pub psi_change_share: f64,
    /// Share of waypoints that needed a configuration-set switch.
    pub cs_switch_share: f64,
    /// Largest position error of the plan at its waypoints against the commanded poses, m.
    pub waypoint_position_error_m: f64,
    /// Largest orientation error of the plan at its waypoints, rad.
    pub waypoint_rotation_error_rad: f64,
    /// Largest distance of the PTP tool path from the straight line between waypoints, m
    /// (a property of joint-space motion, not an error).
    pub max_deviation_from_line_m: f64,
}

impl PathReport {
    /// Largest RMSE over the joint and orientation quantities (rad).
    pub fn max_angle_rmse(&self) -> f64 {
        self.quantities
            .iter()
            .filter(|q| q.unit == "rad")
            .map(|q| q.rmse)
            .fold(0.0, f64::max)
    }

    /// Largest RMSE over the position quantities (m).
    pub fn max_position_rmse(&self) -> f64 {
        self.quantities
            .iter()
            .filter(|q| q.unit == "m")
            .map(|q| q.rmse)
            .fold(0.0, f64::max)
    }
}

/// Both paths of the arm validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmValidationReport {
    /// The settings used.
    pub config: ValidationConfig,
    /// One report per path.
    pub paths: Vec<PathReport>,
}

const QUANTITIES: [(&str, &str); 13] = [
    ("q1", "rad"),
    ("q2", "rad"),
    ("q3", "rad"),
    ("q4", "rad"),
    ("q5", "rad"),
    ("q6", "rad"),
    ("q7", "rad"),
    ("x", "m"),
    ("y", "m"),
    ("z", "m"),
    ("roll", "rad"),
    ("pitch", "rad"),
    ("yaw", "rad"),
];

/// The 13 compared values of one state: joints, position, roll-pitch-yaw.
fn quantities(joints: &Joints, pose: &Isometry3<f64>) -> [f64; 13] {
    let rpy = roll_pitch_yaw(pose);
    let p = pose.translation.vector;
    let mut values = [0.0; 13];
    values[..JOINT_COUNT].copy_from_slice(joints);
    values[7..10].copy_from_slice(p.as_slice());
    values[10..].copy_from_slice(&rpy);
    values
}

/// Distance from `p` to the segment `a`-`b`.
fn distance_to_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let length2 = ab.norm_squared();
    let s = if length2 > 0.0 {
        ((p - a).dot(&ab) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * s)).norm()
}

/// Plans `path` from `config.home` and compares the plan with `replay`.
pub fn validate_path(
    arm: &ArmModel,
    path: &ValidationPath,
    config: &ValidationConfig,
    replay: &mut dyn ArmReplay,
) -> Result<PathReport, KinematicsError> {
    arm.check_joints(&config.home, 0.0)?;
    let mut current = config.home;
    let mut segments = Vec::with_capacity(path.waypoints.len());
    let mut targets = Vec::with_capacity(path.waypoints.len());
    let mut unsolved = Vec::new();
    let (mut psi_changes, mut cs_switches) = (0usize, 0usize);
    for (index, waypoint) in path.waypoints.iter().enumerate() {
        match arm.solve(waypoint, &current, &config.solve) {
            Ok(solution) => {
                psi_changes += usize::from(solution.psi_changed);
                cs_switches += usize::from(solution.cs_switched);
                segments.push(JointTrajectory::ptp(
                    arm,
                    &current,
                    &solution.joints,
                    &config.trajectory,
                )?);
                targets.push(*waypoint);
                current = solution.joints;
            }
            Err(e) => unsolved.push((index, e.to_string())),
        }
    }
    let plan = PtpPath { segments };
    let solved = plan.segments.len().max(1) as f64;

    let mut waypoint_position_error_m = 0.0f64;
    let mut waypoint_rotation_error_rad = 0.0f64;
    let mut max_deviation_from_line_m = 0.0f64;
    for (segment, target) in plan.segments.iter().zip(&targets) {
        let reached = arm.tool_pose(&segment.end)?;
        waypoint_position_error_m = waypoint_position_error_m
            .max((reached.translation.vector - target.translation.vector).norm());
        waypoint_rotation_error_rad =
            waypoint_rotation_error_rad.max(reached.rotation.angle_to(&target.rotation));
    }

    replay.reset(&config.home)?;
    let times = plan.sample_times(config.sample_rate_hz)?;
    let mut squared = [0.0f64; 13];
    let mut max_abs = [0.0f64; 13];
    let mut samples = 0usize;
    for &t in &times {
        let Some((index, local)) = plan.segment_at(t) else {
            break;
        };
        let segment = &plan.segments[index];
        let planned_joints = segment.position(local);
        let planned_pose = arm.tool_pose(&planned_joints)?;
        let start = arm.tool_pose(&segment.start)?.translation.vector;
        let end = arm.tool_pose(&segment.end)?.translation.vector;
        max_deviation_from_line_m = max_deviation_from_line_m.max(distance_to_segment(
            &planned_pose.translation.vector,
            &start,
            &end,
        ));
        let replayed = replay.sample(t, &planned_joints)?;
        let a = quantities(&planned_joints, &planned_pose);
        let b = quantities(&replayed.joints, &replayed.tool_pose);
        for k in 0..13 {
            let mut e = a[k] - b[k];
            if QUANTITIES[k].1 == "rad" {
                e = wrap_angle(e);
            }
            squared[k] += e * e;
            max_abs[k] = max_abs[k].max(e.abs());
        }
        samples += 1;
    }
    let n = samples.max(1) as f64;
    let quantities = QUANTITIES
        .iter()
        .enumerate()
        .map(|(k, (name, unit))| QuantityError {
            name: (*name).into(),
            unit: (*unit).into(),
            rmse: (squared[k] / n).sqrt(),
            max_abs: max_abs[k],
        })
        .collect();
    Ok(PathReport {
        path: path.name.clone(),
        replay: replay.name(),
        waypoints: path.waypoints.len(),
        unsolved,
        samples,
        duration_s: plan.duration(),
        quantities,
        psi_change_share: psi_changes as f64 / solved,
        cs_switch_share: cs_switches as f64 / solved,
        waypoint_position_error_m,
        waypoint_rotation_error_rad,
        max_deviation_from_line_m,
    })
}

/// Runs both validation paths of `config` against `replay`.
pub fn validate_arm(
    arm: &ArmModel,
    config: &ValidationConfig,
    replay: &mut dyn ArmReplay,
) -> Result<ArmValidationReport, KinematicsError> {
    let grid = action_space_grid(&config.workspace, config.grid, config.yaw)?;
    let centre = Vector3::from(config.circle_centre);
    let circle = planar_circle(
        centre,
        config.circle_radius,
        config.circle_points,
        config.yaw,
    )?;
    let paths = [grid, circle]
        .iter()
        .map(|path| validate_path(arm, path, config, replay))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ArmValidationReport {
        config: config.clone(),
        paths,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_a_serpentine_over_every_point() {
        let ws = Workspace::default();
        let path = action_space_grid(&ws, [4, 3, 2], 0.0).unwrap();
        assert_eq!(path.waypoints.len(), 24);
        let step = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
            (a.translation.vector - b.translation.vector).norm()
        };
        // Consecutive points are grid neighbours: one step along exactly one axis.
        let spacing = [
            (ws.x[1] - ws.x[0]) / 3.0,
            (ws.y[1] - ws.y[0]) / 2.0,
            ws.z[1] - ws.z[0],
        ];
        for pair in path.waypoints.windows(2) {
            let d = step(&pair[0], &pair[1]);
            assert!(spacing.iter().any(|s| (d - s).abs() < 1e-12), "step {d}");
        }
        assert!(action_space_grid(&ws, [0, 3, 2], 0.0).is_err());
    }

    #[test]
    fn circle_closes() {
        let path = planar_circle(Vector3::new(0.6, 0.0, 0.3), 0.1, 12, 0.0).unwrap();
        assert_eq!(path.waypoints.len(), 13);
        let first = path.waypoints[0].translation.vector;
        let last = path.waypoints[12].translation.vector;
        assert!((first - last).norm() < 1e-12);
        assert!(planar_circle(Vector3::zeros(), -1.0, 12, 0.0).is_err());
    }

    #[test]
    fn kinematic_validation_has_round_off_errors_only() {
        let arm = ArmModel::iiwa14();
        let config = ValidationConfig::for_arm(&arm).unwrap();
        let mut replay = KinematicReplay::urdf(&arm).unwrap();
        let report = validate_arm(&arm, &config, &mut replay).unwrap();
        assert_eq!(report.paths.len(), 2);
        assert!(report.paths[0].replay.contains("URDF"));
        for path in &report.paths {
            assert!(path.unsolved.is_empty(), "{:?}", path.unsolved);
            assert!(path.samples > 100);
            assert_eq!(path.quantities.len(), 13);
            assert!(path.max_angle_rmse() < 1e-9, "{path:?}");
            assert!(path.max_position_rmse() < 1e-10, "{path:?}");
            assert!(path.waypoint_position_error_m < 1e-10);
            assert!(path.max_deviation_from_line_m > 0.0);
        }
    }

    #[test]
    fn a_replay_that_lags_shows_up_in_the_report() {
        struct Lagging<'a>(&'a ArmModel);
        impl ArmReplay for Lagging<'_> {
            fn name(&self) -> String {
                "lagging".into()
            }
            fn reset(&mut self, _: &Joints) -> Result<(), KinematicsError> {
                Ok(())
            }
            fn sample(
                &mut self,
                _: f64,
                planned: &Joints,
            ) -> Result<ReplaySample, KinematicsError> {
                let mut q = *planned;
                q[0] += 0.01;
                Ok(ReplaySample {
                    joints: q,
                    tool_pose: self.0.tool_pose(&q)?,
                })
            }
        }
        let arm = ArmModel::iiwa14();
        let config = ValidationConfig::for_arm(&arm).unwrap();
        let report = validate_arm(&arm, &config, &mut Lagging(&arm)).unwrap();
        let q1 = &report.paths[0].quantities[0];
        assert!((q1.rmse - 0.01).abs() < 1e-9, "{q1:?}");
        assert!(report.paths[0].max_position_rmse() > 1e-3);
    }
}
