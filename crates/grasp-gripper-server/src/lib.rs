//! The simulated Robotiq 3-Finger gripper on the wire: a Modbus TCP server that the control
//! code written for the real device (the industrial ROS driver's TCP node, a pymodbus script,
//! a PLC) drives unchanged.
//!
//! The device is grasp-core's: [`GripperRig`] (the gripper on a fixed mount above the table,
//! an object under it, real contacts) behind [`ModbusRegisters`] (which requests the device
//! answers, the register map of both address bases, the exceptions). This crate only carries
//! it to the network and keeps its time:
//!
//! - transport: tokio-modbus's TCP server (MBAP codec, the request loop of each connection,
//!   response encoding), with the [`guard`] in front of its codec so that a malformed request
//!   or a function the device lacks gets its Modbus exception instead of a closed connection,
//!   frames stay within the Modbus size limit and no client can hold a connection with half a
//!   frame or an unread response;
//! - sessions: at most [`ServerConfig::max_connections`] at once (one more is closed at
//!   accept), any number of them reading and writing, any unit id;
//! - timing: the [`device`] thread, in [`Mode::Realtime`] against the wall clock or in
//!   [`Mode::Stepped`] one fixed simulated interval per request;
//! - the session's recording ([`record`]).
//!
//! [`GripperServer::start`] binds and serves on threads of its own (a tokio runtime and the
//! device thread) and returns at once with the bound address; [`GripperServer::stop`] closes
//! every connection, stops the simulation and finishes the recording.
//!
//! Why tokio-modbus and the guard: tokio-modbus's server is the maintained async Modbus server
//! in Rust and does the protocol's encoding right, but it ends a connection on any request it
//! cannot decode and waits on a client for as long as the client likes; a device keeps the
//! connection and answers with an exception, and a server many clients share must bound what
//! each one holds. The guard adds exactly that. One limitation stays: an error in accepting a
//! connection (the process out of file descriptors) ends tokio-modbus's accept loop and with it
//! the connections it serves; the server then accepts again. The connection limit keeps the
//! server's own descriptors far below the process's.

pub mod device;
pub mod guard;
pub mod record;
pub mod service;
pub mod stats;

use std::collections::BTreeMap;
use std::io;
use std::net::{SocketAddr, TcpListener as StdListener, ToSocketAddrs};
use std::path::PathBuf;
use std::sync::mpsc::sync_channel;
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::Duration;

use grasp_core::log::LogError;
use grasp_core::objects::ObjectModel;
use grasp_core::sim::{GripperRig, RigConfig, SimError};
use thiserror::Error;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::oneshot;
use tokio_modbus::server::tcp::Server;

pub use grasp_core::gripper::ModbusRegisters;
pub use guard::Timeouts;
pub use stats::ServerStats;

use device::{Clock, Job, Shared};
use guard::FrameGuard;
use record::SessionRecorder;
use service::GripperService;
use stats::Counters;

/// Longest stepped interval, s.
pub const MAX_INTERVAL: f64 = 10.0;
/// Most connections a server may be configured to hold.
pub const MAX_CONNECTIONS: usize = 1024;
/// Requests the stepped device thread may have queued (one per connection is all a client
/// that waits for its answers can have).
const JOB_QUEUE: usize = MAX_CONNECTIONS;
/// Worker threads of the server's tokio runtime.
const WORKERS: usize = 2;

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// With the wall clock: the simulation keeps real time while it serves.
    Realtime,
    /// A fixed simulated interval per request, whatever the wall clock: the same requests
    /// give the same answers on every run.
    Stepped {
        /// Simulated time per request, s (a whole number of physics timesteps).
        interval: f64,
    },
}

impl Mode {
    /// `realtime` or `stepped`.
    pub fn name(&self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Stepped { .. } => "stepped",
        }
    }
}

/// Everything a server is started with.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    /// Host name or address to listen on.
    pub host: String,
    /// TCP port; 0 lets the system pick a free one ([`GripperServer::local_addr`] tells it).
    pub port: u16,
    /// How simulated time advances.
    pub mode: Mode,
    /// Most connections open at once, 1..=[`MAX_CONNECTIONS`].
    pub max_connections: usize,
    /// How long a connection may wait on its client.
    pub timeouts: Timeouts,
    /// MCAP file to record the session to.
    pub record: Option<PathBuf>,
    /// Simulated time between two status and joint samples of the recording, s.
    pub record_interval: f64,
    /// The simulated device.
    pub rig: RigConfig,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            host: "127.0.0.1".into(),
            port: 5020,
            mode: Mode::Realtime,
            max_connections: 32,
            timeouts: Timeouts {
                idle: Duration::from_secs(60),
                frame: Duration::from_secs(2),
                write: Duration::from_secs(5),
            },
            record: None,
            record_interval: 0.01,
            rig: RigConfig::default(),
        }
    }
}

/// Why a server did not start or did not stop cleanly.
#[derive(Debug, Error)]
pub enum ServerError {
    /// A setting out of its range.
    #[error("{field} = {value}: allowed {allowed}")]
    Invalid {
        /// The setting.
        field: String,
        /// Its value.
        value: String,
        /// What it may be.
        allowed: String,
    },
    /// The host and port do not name an address.
    #[error("address {address}: {reason}")]
    Address {
        /// `host:port` as given.
        address: String,
        /// What the resolver said.
        reason: String,
    },
    /// The address could not be listened on (in use, not this machine's, no permission).
    #[error("cannot listen on {address}: {source}")]
    Bind {
        /// The address.
        address: SocketAddr,
        /// The system's reason.
        source: io::Error,
    },
    /// The simulated rig could not be built or stepped.
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// The recording could not be written.
    #[error("recording: {0}")]
    Record(#[from] LogError),
    /// A thread of the server could not be started or ended by a panic.
    #[error("server thread: {0}")]
    Thread(String),
}

fn invalid(field: &str, value: impl ToString, allowed: &str) -> ServerError {
    ServerError::Invalid {
        field: field.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

impl ServerConfig {
    /// Checks every setting; the error names it, its value and its range. Returns the physics
    /// steps per stepped request (0 in real time).
    pub fn validate(&self) -> Result<usize, ServerError> {
        if !(1..=MAX_CONNECTIONS).contains(&self.max_connections) {
            return Err(invalid(
                "max_connections",
                self.max_connections,
                &format!("1..={MAX_CONNECTIONS}"),
            ));
        }
        let t = &self.timeouts;
        for (name, value) in [
            ("timeouts.idle", t.idle),
            ("timeouts.frame", t.frame),
            ("timeouts.write", t.write),
        ] {
            if value.is_zero() {
                return Err(invalid(name, format!("{value:?}"), "more than 0 s"));
            }
        }
        let dt = self.rig.physics.timestep_s;
        let interval_ok = |v: f64| v.is_finite() && v > 0.0 && v <= MAX_INTERVAL;
        if !interval_ok(self.record_interval) {
            return Err(invalid(
                "record_interval",
                self.record_interval,
                &format!("more than 0 s, at most {MAX_INTERVAL} s"),
            ));
        }
        match self.mode {
            Mode::Realtime => Ok(0),
            Mode::Stepped { interval } => {
                let steps = (interval / dt).round();
                if !interval_ok(interval) || steps < 1.0 || (steps * dt - interval).abs() > 1e-9 {
                    return Err(invalid(
                        "interval",
                        interval,
                        &format!(
                            "a whole number of {dt} s physics steps, at most {MAX_INTERVAL} s"
                        ),
                    ));
                }
                Ok(steps as usize)
            }
        }
    }

    /// The listening address, resolved.
    fn address(&self) -> Result<SocketAddr, ServerError> {
        let text = format!("{}:{}", self.host, self.port);
        let mut found = (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map_err(|e| ServerError::Address {
                address: text.clone(),
                reason: e.to_string(),
            })?;
        found.next().ok_or_else(|| ServerError::Address {
            address: text,
            reason: "the name has no address".into(),
        })
    }
}

/// What a running server shares with its connection handler.
#[derive(Debug)]
struct Context {
    shared: Arc<Shared>,
    jobs: Option<std::sync::mpsc::SyncSender<Job>>,
    max_connections: usize,
    timeouts: Timeouts,
}

/// A running server (module docs). Dropping it stops it as [`GripperServer::stop`] does, the
/// errors left unreported.
#[derive(Debug)]
pub struct GripperServer {
    address: SocketAddr,
    shared: Arc<Shared>,
    stop: Option<oneshot::Sender<()>>,
    network: Option<JoinHandle<()>>,
    device: Option<JoinHandle<Option<SessionRecorder>>>,
}

impl GripperServer {
    /// Builds the rig of `config` with `object` under the palm, binds the address, starts the
    /// recording and serves; returns once the server accepts connections.
    pub fn start(config: &ServerConfig, object: Option<&ObjectModel>) -> Result<Self, ServerError> {
        let steps = config.validate()?;
        let rig = GripperRig::new(&config.rig, object)?;
        let address = config.address()?;
        let listener = StdListener::bind(address)
            .and_then(|l| l.set_nonblocking(true).map(|()| l))
            .map_err(|source| ServerError::Bind { address, source })?;
        let address = listener
            .local_addr()
            .map_err(|source| ServerError::Bind { address, source })?;
        let recorder = match &config.record {
            Some(path) => {
                let every = (config.record_interval / rig.timestep()).round().max(1.0) as u64;
                let settings = BTreeMap::from([
                    ("address".to_string(), address.to_string()),
                    ("mode".to_string(), config.mode.name().to_string()),
                    (
                        "object".to_string(),
                        object.map_or("none".to_string(), |o| o.name.clone()),
                    ),
                    (
                        "trigrasp_version".to_string(),
                        env!("CARGO_PKG_VERSION").to_string(),
                    ),
                ]);
                Some(SessionRecorder::create(path, settings, every)?)
            }
            None => None,
        };
        let counters = Arc::new(Counters::default());
        let shared = Arc::new(Shared::new(
            rig.status(),
            rig.time(),
            recorder.is_some(),
            counters,
        ));
        let (clock, jobs, queue) = match config.mode {
            Mode::Realtime => (Clock::Realtime, None, None),
            Mode::Stepped { .. } => {
                let (tx, rx) = sync_channel(JOB_QUEUE);
                (Clock::Stepped { steps }, Some(tx), Some(rx))
            }
        };
        let device = {
            let shared = Arc::clone(&shared);
            thread::Builder::new()
                .name("gripper-device".into())
                .spawn(move || device::run(rig, shared, clock, queue, recorder))
                .map_err(|e| ServerError::Thread(e.to_string()))?
        };
        let context = Arc::new(Context {
            shared: Arc::clone(&shared),
            jobs,
            max_connections: config.max_connections,
            timeouts: config.timeouts,
        });
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(WORKERS)
            .thread_name("gripper-modbus")
            .enable_all()
            .build()
            .map_err(|e| ServerError::Thread(e.to_string()));
        let runtime = match runtime {
            Ok(r) => r,
            Err(e) => {
                shared.request_stop();
                device.thread().unpark();
                let _ = device.join();
                return Err(e);
            }
        };
        let (stop, stopped) = oneshot::channel();
        let network = thread::Builder::new()
            .name("gripper-network".into())
            .spawn(move || {
                runtime.block_on(serve(listener, context, stopped));
                // Connections still being torn down get a moment; then the runtime goes.
                runtime.shutdown_timeout(Duration::from_secs(1));
            })
            .map_err(|e| ServerError::Thread(e.to_string()));
        let mut server = GripperServer {
            address,
            shared,
            stop: Some(stop),
            network: None,
            device: Some(device),
        };
        server.network = Some(network?);
        Ok(server)
    }

    /// The address the server listens on (with the port the system picked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.address
    }

    /// The counters now.
    pub fn stats(&self) -> ServerStats {
        self.shared.counters.snapshot()
    }

    /// Why the simulation stopped, if it did (every request then gets exception 0x04).
    pub fn fault(&self) -> Option<String> {
        self.shared.fault()
    }

    /// Closes every connection, stops the simulation, finishes the recording; returns the
    /// final counters.
    pub fn stop(mut self) -> Result<ServerStats, ServerError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<ServerStats, ServerError> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let mut result = Ok(());
        if let Some(network) = self.network.take() {
            if network.join().is_err() {
                result = Err(ServerError::Thread("the network thread panicked".into()));
            }
        }
        self.shared.request_stop();
        if let Some(device) = self.device.take() {
            device.thread().unpark();
            match device.join() {
                Ok(Some(recorder)) => {
                    if let Err(e) = recorder.finish() {
                        result = result.and(Err(e.into()));
                    }
                }
                Ok(None) => {}
                Err(_) => {
                    result = result.and(Err(ServerError::Thread(
                        "the device thread panicked".into(),
                    )));
                }
            }
        }
        result.map(|()| self.stats())
    }
}

impl Drop for GripperServer {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// The network thread's body: tokio-modbus's server on `listener` until `stopped`.
async fn serve(listener: StdListener, context: Arc<Context>, mut stopped: oneshot::Receiver<()>) {
    let listener = match TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(_) => return,
    };
    let server = Server::new(listener);
    let on_connected = |stream: TcpStream, _peer: SocketAddr| {
        let context = Arc::clone(&context);
        async move { Ok(connect(stream, &context)) }
    };
    loop {
        tokio::select! {
            result = server.serve(&on_connected, |_error: io::Error| {}) => {
                if result.is_err() {
                    // Out of descriptors or a network error: accept again shortly.
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
                return;
            }
            _ = &mut stopped => return,
        }
    }
}

/// The service and the guarded transport of a new connection; `None` (the connection closed
/// at once) when the connection limit is reached.
fn connect(
    stream: TcpStream,
    context: &Context,
) -> Option<(GripperService, FrameGuard<TcpStream>)> {
    let counters = &context.shared.counters;
    let connection = counters.open(context.max_connections)?;
    // Requests and responses are single small segments: send each at once.
    let _ = stream.set_nodelay(true);
    let guard = FrameGuard::new(stream, context.timeouts, Arc::clone(counters)).holding_slot();
    let service = GripperService::new(
        connection,
        Arc::clone(&context.shared),
        context.jobs.clone(),
    );
    Some((service, guard))
}
