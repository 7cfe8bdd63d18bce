//! The arm: the `Arm` class (forward and inverse kinematics, arm angles, redundancy-resolved
//! solves and PTP motion, each over a batch of poses or joints) and `tool_down_pose`.

use grasp_core::arm::{
    self, ArmModel, Joints, Margins, PsiPolicy, SolveOptions, ToolTransform, TrajectoryLimits,
};
use numpy::ndarray::{Array1, Array2, Array3, ArrayViewD};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{batch_len, cs_row, joints_row, pose_and_cs, pose_at, same_batch};
use crate::errors::{compute, invalid, kinematics_err};

/// The redundancy-resolution policy named `name` (`midpoint` or `nearest`).
pub(crate) fn policy_from(name: &str) -> PyResult<PsiPolicy> {
    match name {
        "midpoint" => Ok(PsiPolicy::Midpoint),
        "nearest" => Ok(PsiPolicy::NearestFeasible),
        other => Err(invalid(
            "policy",
            format!("{other:?}"),
            "\"midpoint\" or \"nearest\"",
        )),
    }
}

/// A (N, k) array with a (N,) array.
type MatrixAndVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);
/// A (M,) array with a (M, k) array.
type VectorAndMatrix<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The iiwa 14 R820 with a tool on its flange: forward and inverse kinematics, batched.
#[pyclass(frozen, module = "trigrasp._native")]
pub(crate) struct Arm {
    model: ArmModel,
}

#[pymethods]
impl Arm {
    /// Builds the arm with the flange-to-tool transform of thesis eq. 4.8.1.
    #[new]
    #[pyo3(signature = (tool_offset = ToolTransform::THESIS_TOOL_POINT.offset_z, tool_rotation = 0.0))]
    fn new(tool_offset: f64, tool_rotation: f64) -> PyResult<Self> {
        let model = ArmModel::iiwa14()
            .with_tool(ToolTransform {
                rotation_about_x: tool_rotation,
                offset_z: tool_offset,
            })
            .map_err(|e| kinematics_err(e, ""))?;
        Ok(Arm { model })
    }

    /// Joint limits as an array of shape (7, 2), radians.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let limits = self.model.joint_limits();
        Array2::from_shape_fn((7, 2), |(i, k)| {
            if k == 0 {
                limits[i].lower
            } else {
                limits[i].upper
            }
        })
        .into_pyarray(py)
    }

    /// Maximum joint speeds, rad/s.
    #[getter]
    fn max_joint_speed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.model.max_joint_speed().to_vec()).into_pyarray(py)
    }

    /// Tool poses (N, 4, 4) of joint vectors (N, 7).
    fn fk<'py>(
        &self,
        py: Python<'py>,
        joints: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let q = joints.as_array();
        let n = batch_len("joints", &q, &[7])?;
        let out = compute(py, || {
            let mut out = Array3::<f64>::zeros((n, 4, 4));
            for i in 0..n {
                let pose = self
                    .model
                    .tool_pose(&joints_row(&q, i))
                    .map_err(|e| kinematics_err(e, &format!("item {i}")))?;
                let m = pose.to_homogeneous();
                for r in 0..4 {
                    for c in 0..4 {
                        out[[i, r, c]] = m[(r, c)];
                    }
                }
            }
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Configuration sets (N, 3) of signs and arm angles (N,) of joint vectors (N, 7).
    fn arm_angle<'py>(
        &self,
        py: Python<'py>,
        joints: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<MatrixAndVector<'py>> {
        let q = joints.as_array();
        let n = batch_len("joints", &q, &[7])?;
        let (cs, psi) = compute(py, || {
            let mut cs = Array2::<f64>::zeros((n, 3));
            let mut psi = Array1::<f64>::zeros(n);
            for i in 0..n {
                let (set, angle) = self
                    .model
                    .arm_angle(&joints_row(&q, i))
                    .map_err(|e| kinematics_err(e, &format!("item {i}")))?;
                for (k, s) in cs_row(&set).into_iter().enumerate() {
                    cs[[i, k]] = s;
                }
                psi[i] = angle;
            }
            Ok((cs, psi))
        })?;
        Ok((cs.into_pyarray(py), psi.into_pyarray(py)))
    }

    /// Joints (N, 7) for tool poses (N, 4, 4), configuration sets (N, 3) and arm angles (N,).
    #[pyo3(signature = (poses, cs, psi, check_limits = true))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        cs: PyReadonlyArrayDyn<'py, f64>,
        psi: PyReadonlyArrayDyn<'py, f64>,
        check_limits: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let poses = poses.as_array();
        let cs = cs.as_array();
        let psi = psi.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("cs", &cs, &[3], n)?;
        if psi.shape() != [n] {
            return Err(invalid(
                "psi.shape",
                format!("{:?}", psi.shape()),
                &format!("({n},)"),
            ));
        }
        let out = compute(py, || {
            let mut out = Array2::<f64>::zeros((n, 7));
            for i in 0..n {
                let (pose, set, context) = pose_and_cs(&poses, &cs, i)?;
                let q = if check_limits {
                    self.model.ik(&pose, set, psi[[i]])
                } else {
                    self.model.ik_unbounded(&pose, set, psi[[i]])
                }
                .map_err(|e| kinematics_err(e, &context))?;
                for (j, v) in q.into_iter().enumerate() {
                    out[[i, j]] = v;
                }
            }
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Feasible arm-angle arcs for each tool pose (N, 4, 4) and configuration set (N, 3):
    /// a list of (K, 2) arrays of [lower, upper] (upper may exceed pi for an arc across pi).
    #[pyo3(signature = (poses, cs, joint_limit_margin = 0.0, singularity_margin = Margins::DEFAULT_SINGULARITY))]
    fn feasible_psi<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        cs: PyReadonlyArrayDyn<'py, f64>,
        joint_limit_margin: f64,
        singularity_margin: f64,
    ) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        let poses = poses.as_array();
        let cs = cs.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("cs", &cs, &[3], n)?;
        let margins = Margins {
            joint_limit: joint_limit_margin,
            singularity: singularity_margin,
        };
        let arcs = compute(py, || {
            (0..n)
                .map(|i| {
                    let (pose, set, context) = pose_and_cs(&poses, &cs, i)?;
                    let feasible = self
                        .model
                        .feasible_psi(&pose, set, &margins)
                        .map_err(|e| kinematics_err(e, &context))?;
                    Ok(Array2::from_shape_fn(
                        (feasible.intervals.len(), 2),
                        |(k, e)| {
                            let arc = feasible.intervals[k];
                            if e == 0 {
                                arc.lower
                            } else {
                                arc.upper
                            }
                        },
                    ))
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        Ok(arcs.into_iter().map(|a| a.into_pyarray(py)).collect())
    }

    /// Redundancy-resolved IK: for each tool pose (N, 4, 4) and the joints it starts from
    /// (N, 7), the joints to command. Returns a dict of arrays: joints (N, 7), psi (N,),
    /// cs (N, 3), previous_psi (N,), psi_changed (N,), cs_switched (N,).
    #[pyo3(signature = (poses, previous, policy = "midpoint", allow_cs_switch = true, joint_limit_margin = 0.0, singularity_margin = Margins::DEFAULT_SINGULARITY))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        previous: PyReadonlyArrayDyn<'py, f64>,
        policy: &str,
        allow_cs_switch: bool,
        joint_limit_margin: f64,
        singularity_margin: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let poses = poses.as_array();
        let previous = previous.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("previous", &previous, &[7], n)?;
        let options = SolveOptions {
            policy: policy_from(policy)?,
            margins: Margins {
                joint_limit: joint_limit_margin,
                singularity: singularity_margin,
            },
            allow_cs_switch,
        };
        let solutions = compute(py, || {
            (0..n)
                .map(|i| {
                    let context = format!("item {i}");
                    let pose = pose_at(&poses, i).map_err(|e| kinematics_err(e, &context))?;
                    self.model
                        .solve(&pose, &joints_row(&previous, i), &options)
                        .map_err(|e| kinematics_err(e, &context))
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        let joints = Array2::from_shape_fn((n, 7), |(i, j)| solutions[i].joints[j]);
        let cs = Array2::from_shape_fn((n, 3), |(i, k)| cs_row(&solutions[i].cs)[k]);
        let out = PyDict::new(py);
        out.set_item("joints", joints.into_pyarray(py))?;
        out.set_item(
            "psi",
            Array1::from_iter(solutions.iter().map(|s| s.psi)).into_pyarray(py),
        )?;
        out.set_item("cs", cs.into_pyarray(py))?;
        out.set_item(
            "previous_psi",
            Array1::from_iter(solutions.iter().map(|s| s.previous_psi)).into_pyarray(py),
        )?;
        out.set_item(
            "psi_changed",
            Array1::from_iter(solutions.iter().map(|s| s.psi_changed)).into_pyarray(py),
        )?;
        out.set_item(
            "cs_switched",
            Array1::from_iter(solutions.iter().map(|s| s.cs_switched)).into_pyarray(py),
        )?;
        Ok(out)
    }

    /// Cubic PTP motion from `start` (7,) to `end` (7,) within the joint speed limits scaled by
    /// `speed_scale`, sampled at `rate_hz`: returns times (M,) and joints (M, 7).
    #[pyo3(signature = (start, end, rate_hz, speed_scale = 1.0))]
    fn ptp<'py>(
        &self,
        py: Python<'py>,
        start: PyReadonlyArrayDyn<'py, f64>,
        end: PyReadonlyArrayDyn<'py, f64>,
        rate_hz: f64,
        speed_scale: f64,
    ) -> PyResult<VectorAndMatrix<'py>> {
        let read = |name: &str, a: &ArrayViewD<'_, f64>| -> PyResult<Joints> {
            if a.shape() != [7] {
                return Err(invalid(
                    &format!("{name}.shape"),
                    format!("{:?}", a.shape()),
                    "(7,)",
                ));
            }
            Ok(std::array::from_fn(|j| a[[j]]))
        };
        let start = read("start", &start.as_array())?;
        let end = read("end", &end.as_array())?;
        let limits = TrajectoryLimits {
            speed_scale,
            ..TrajectoryLimits::default()
        };
        let samples = compute(py, || {
            let segment = arm::JointTrajectory::ptp(&self.model, &start, &end, &limits)
                .map_err(|e| kinematics_err(e, ""))?;
            arm::PtpPath {
                segments: vec![segment],
            }
            .sample(rate_hz)
            .map_err(|e| kinematics_err(e, ""))
        })?;
        let times = Array1::from_iter(samples.iter().map(|s| s.0));
        let joints = Array2::from_shape_fn((samples.len(), 7), |(i, j)| samples[i].1[j]);
        Ok((times.into_pyarray(py), joints.into_pyarray(py)))
    }

    /// The home joints of the arm model: the tool pointing straight down 0.30 m above the base
    /// plane, 0.60 m in front of the base.
    fn home<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.model.home().map_err(|e| kinematics_err(e, "home"))?;
        Ok(Array1::from(q.to_vec()).into_pyarray(py))
    }
}

/// A tool pose (4, 4) pointing straight down at (x, y, z), turned by `yaw` about base Z.
#[pyfunction]
#[pyo3(signature = (x, y, z, yaw = 0.0))]
pub(crate) fn tool_down_pose<'py>(
    py: Python<'py>,
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    for (name, v) in [("x", x), ("y", y), ("z", z), ("yaw", yaw)] {
        if !v.is_finite() {
            return Err(invalid(name, v, "a finite number"));
        }
    }
    let m = arm::tool_down_pose(nalgebra::Vector3::new(x, y, z), yaw).to_homogeneous();
    Ok(Array2::from_shape_fn((4, 4), |(r, c)| m[(r, c)]).into_pyarray(py))
}
