//! The simulated gripper served over Modbus TCP (`trigrasp gripper serve`): the server runs
//! on native threads of its own; Python starts it, reads its counters and stops it.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use grasp_core::objects::{
    builtin_objects, DecompositionCache, LoadOptions, Material, ObjectModel, ObjectSpec,
    VhacdParams,
};
use grasp_gripper_server::{GripperServer, Mode, ServerConfig, ServerError};
use pyo3::prelude::*;

use crate::errors::{compute, invalid, object_err, sim_err, GripperServerError, LogError};
use crate::to_python::to_python;

/// The object under the palm: a built-in by name, or a mesh file (decomposed through the
/// default cache).
fn object_model(object: Option<&str>, mesh: Option<&str>) -> PyResult<Option<ObjectModel>> {
    match (object, mesh) {
        (Some(_), Some(_)) => Err(invalid(
            "object",
            "both a name and a mesh",
            "one of object and object_mesh",
        )),
        (Some(name), None) => {
            let spec = builtin_objects()
                .into_iter()
                .find(|s| s.name == name)
                .ok_or_else(|| {
                    invalid(
                        "object",
                        format!("{name:?}"),
                        "a built-in object name (trigrasp objects list)",
                    )
                })?;
            spec.build(None).map(Some).map_err(object_err)
        }
        (None, Some(path)) => {
            let spec = ObjectSpec::from_mesh_file(
                Path::new(path),
                &LoadOptions::default(),
                Material::plastic(),
                VhacdParams::default(),
            )
            .map_err(object_err)?;
            let model = spec
                .build(Some(&DecompositionCache::default_location()))
                .map_err(object_err)?;
            model.check_envelope().map_err(object_err)?;
            Ok(Some(model))
        }
        (None, None) => Ok(None),
    }
}

fn server_err(error: ServerError) -> PyErr {
    match error {
        ServerError::Invalid { .. } => {
            crate::errors::InvalidInputError::new_err(format!("invalid input: {error}"))
        }
        ServerError::Sim(e) => sim_err(e),
        ServerError::Record(e) => LogError::new_err(e.to_string()),
        other => GripperServerError::new_err(other.to_string()),
    }
}

fn seconds(field: &str, value: f64) -> PyResult<Duration> {
    if value.is_finite() && value > 0.0 && value <= 86_400.0 {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(invalid(field, value, "more than 0 s, at most 86400 s"))
    }
}

/// A running Modbus TCP server of the simulated Robotiq 3F (see `trigrasp.gripper`).
#[pyclass(name = "GripperServer", module = "trigrasp._native")]
pub(crate) struct PyGripperServer {
    server: Mutex<Option<GripperServer>>,
    address: (String, u16),
}

impl PyGripperServer {
    fn with<T>(&self, f: impl FnOnce(&GripperServer) -> T) -> PyResult<T> {
        let guard = self
            .server
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        guard
            .as_ref()
            .map(f)
            .ok_or_else(|| GripperServerError::new_err("the gripper server is closed"))
    }
}

#[pymethods]
impl PyGripperServer {
    /// Builds the scene, binds `host:port` (port 0: a free port) and serves until `close()`.
    #[new]
    #[pyo3(signature = (
        host = "127.0.0.1",
        port = 5020,
        object = None,
        object_mesh = None,
        mode = "realtime",
        interval = 0.01,
        record = None,
        max_connections = 32,
        idle_timeout = 60.0,
        activation_time = None,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        host: &str,
        port: u16,
        object: Option<&str>,
        object_mesh: Option<&str>,
        mode: &str,
        interval: f64,
        record: Option<PathBuf>,
        max_connections: usize,
        idle_timeout: f64,
        activation_time: Option<f64>,
    ) -> PyResult<Self> {
        let mode = match mode {
            "realtime" => Mode::Realtime,
            "stepped" => Mode::Stepped { interval },
            other => {
                return Err(invalid(
                    "mode",
                    format!("{other:?}"),
                    "\"realtime\" or \"stepped\"",
                ))
            }
        };
        let mut config = ServerConfig {
            host: host.to_string(),
            port,
            mode,
            max_connections,
            record,
            ..ServerConfig::default()
        };
        config.timeouts.idle = seconds("idle_timeout", idle_timeout)?;
        if let Some(t) = activation_time {
            if !(t.is_finite() && (0.0..=60.0).contains(&t)) {
                return Err(invalid("activation_time", t, "0 to 60 s"));
            }
            config.rig.model.activation_time = t;
        }
        let object_mesh = object_mesh.map(str::to_string);
        let object = object.map(str::to_string);
        let server = compute(py, || {
            let model = object_model(object.as_deref(), object_mesh.as_deref())?;
            GripperServer::start(&config, model.as_ref()).map_err(server_err)
        })?;
        let bound = server.local_addr();
        Ok(PyGripperServer {
            server: Mutex::new(Some(server)),
            address: (bound.ip().to_string(), bound.port()),
        })
    }

    /// The bound address, `(host, port)`.
    #[getter]
    fn address(&self) -> (String, u16) {
        self.address.clone()
    }

    /// Whether `close()` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.server
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .is_none()
    }

    /// The server's counters (connections, requests, exceptions, closes, simulated and wall
    /// time) as a dict.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let stats = self.with(GripperServer::stats)?;
        to_python(py, &stats)
    }

    /// Why the simulation stopped (every request then gets exception 4), or None.
    fn fault(&self) -> PyResult<Option<String>> {
        self.with(GripperServer::fault)
    }

    /// Closes every connection, stops the simulation and finishes the recording; returns the
    /// final counters (None when already closed).
    fn close<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let server = self
            .server
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        let Some(server) = server else {
            return Ok(None);
        };
        let stats = compute(py, || server.stop().map_err(server_err))?;
        to_python(py, &stats).map(Some)
    }
}
