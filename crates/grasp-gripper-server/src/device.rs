//! The device thread: the only owner of the simulated rig, stepping it on the wall clock
//! (real-time mode) or one fixed interval per request (stepped mode), and the register state
//! the connections share with it.
//!
//! Real time: the connections answer from the shared state at once (a read gets the status
//! of the last physics step, a write stores the command block the next step takes), as the
//! device's own register interface does between two of its control cycles; the thread steps
//! the rig at its timestep against the wall clock. When it falls more than [`MAX_LAG`] behind
//! (the machine is busy) it does not race to catch up but sets its clock to the wall clock,
//! and counts that.
//!
//! Stepped: every request is a job for the thread, in arrival order: the request is answered
//! from the state at that moment, then the rig advances the interval (the command a write
//! left in force taking effect at its first step), and only then does the reply go out, so
//! that a client's next request sees the advanced device. The same requests give the same
//! answers on every run.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

use grasp_core::gripper::{
    GripperCommand, GripperStatus, ModbusException, ModbusRegisters, RegisterRequest,
    RegisterResponse,
};
use grasp_core::sim::GripperRig;
use tokio::sync::oneshot;

use crate::record::SessionRecorder;
use crate::stats::Counters;

/// Largest lag behind the wall clock that the real-time loop makes up by stepping without
/// pause, s; past it the clock is reset.
pub const MAX_LAG: f64 = 0.25;
/// Most command writes waiting for the recorder.
const MAX_EVENTS: usize = 4096;
/// How often the stepped loop looks at the stop flag while no job comes.
const STOP_POLL: Duration = Duration::from_millis(50);

/// One command write, as the recording keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandEvent {
    /// Simulated time of the write, s.
    pub time: f64,
    /// The command block in force after it.
    pub command: GripperCommand,
    /// First register written.
    pub address: u16,
    /// The registers written.
    pub written: Vec<u16>,
    /// Unit id of the request.
    pub unit: u8,
    /// The connection that wrote it.
    pub connection: u64,
}

/// Who sent a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origin {
    /// Unit id of the request.
    pub unit: u8,
    /// The connection's number.
    pub connection: u64,
}

/// The register state the connections and the device thread share.
#[derive(Debug)]
pub struct DeviceState {
    registers: ModbusRegisters,
    status: GripperStatus,
    time: f64,
    pending: Option<GripperCommand>,
    events: Option<VecDeque<CommandEvent>>,
    fault: Option<String>,
}

impl DeviceState {
    /// Answers `request` (see [`ModbusRegisters::handle`]); an accepted write becomes the
    /// command the next step takes. A device whose simulation stopped answers
    /// [`ModbusException::ServerDeviceFailure`].
    pub fn handle(
        &mut self,
        request: &RegisterRequest,
        origin: Origin,
        counters: &Counters,
    ) -> Result<RegisterResponse, ModbusException> {
        if self.fault.is_some() {
            return Err(ModbusException::ServerDeviceFailure);
        }
        let result = self.registers.handle(request, &self.status);
        if let (
            Ok(RegisterResponse::Written { command, .. }),
            RegisterRequest::Write { address, values },
        ) = (&result, request)
        {
            self.pending = Some(*command);
            if let Some(events) = &mut self.events {
                if events.len() < MAX_EVENTS {
                    events.push_back(CommandEvent {
                        time: self.time,
                        command: *command,
                        address: *address,
                        written: values.clone(),
                        unit: origin.unit,
                        connection: origin.connection,
                    });
                } else {
                    counters.record_dropped();
                }
            }
        }
        result
    }
}

/// A request for the stepped device thread, with where its answer goes.
#[derive(Debug)]
pub struct Job {
    /// The request.
    pub request: RegisterRequest,
    /// Who sent it.
    pub origin: Origin,
    /// Where the answer goes once the interval is simulated.
    pub reply: oneshot::Sender<Result<RegisterResponse, ModbusException>>,
}

/// What the connections and the device thread share.
#[derive(Debug)]
pub struct Shared {
    state: Mutex<DeviceState>,
    /// The server's counters.
    pub counters: Arc<Counters>,
    stop: AtomicBool,
}

impl Shared {
    /// The state of a rig whose status is `status` at time `time`; `recording` keeps the
    /// command writes for the recorder.
    pub fn new(status: GripperStatus, time: f64, recording: bool, counters: Arc<Counters>) -> Self {
        Shared {
            state: Mutex::new(DeviceState {
                registers: ModbusRegisters::new(),
                status,
                time,
                pending: None,
                events: recording.then(VecDeque::new),
                fault: None,
            }),
            counters,
            stop: AtomicBool::new(false),
        }
    }

    /// The state, locked. A panic elsewhere while it was locked leaves plain data behind (no
    /// invariant spans several fields), so a poisoned lock is taken as it is.
    pub fn lock(&self) -> MutexGuard<'_, DeviceState> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Asks the device thread to stop.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Why the simulation stopped, if it did.
    pub fn fault(&self) -> Option<String> {
        self.lock().fault.clone()
    }
}

/// How the device thread keeps time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Against the wall clock.
    Realtime,
    /// `steps` physics steps per request, taken from `jobs`.
    Stepped {
        /// Physics steps per request.
        steps: usize,
    },
}

/// The device thread's body: runs until the stop request (or, stepped, until every sender of
/// `jobs` is gone), then hands back the recorder to be finished.
pub fn run(
    mut rig: GripperRig,
    shared: Arc<Shared>,
    clock: Clock,
    jobs: Option<Receiver<Job>>,
    mut recorder: Option<SessionRecorder>,
) -> Option<SessionRecorder> {
    let mut device = Device {
        rig: &mut rig,
        shared: &shared,
        recorder: &mut recorder,
        started: Instant::now(),
    };
    match (clock, jobs) {
        (Clock::Stepped { steps }, Some(jobs)) => device.stepped(steps, &jobs),
        _ => device.realtime(),
    }
    recorder
}

struct Device<'a> {
    rig: &'a mut GripperRig,
    shared: &'a Shared,
    recorder: &'a mut Option<SessionRecorder>,
    started: Instant,
}

impl Device<'_> {
    /// One physics step with the pending command applied first; publishes the status and
    /// records. `false` once the simulation has stopped on a fault.
    fn step(&mut self) -> bool {
        let pending = self.shared.lock().pending.take();
        if let Some(command) = pending {
            self.rig.command(&command);
        }
        let work = Instant::now();
        let stepped = self.rig.step().map(|_| ());
        let work = work.elapsed().as_secs_f64();
        let events = {
            let mut state = self.shared.lock();
            if let Err(e) = &stepped {
                state.fault = Some(e.to_string());
            }
            state.status = self.rig.status();
            state.time = self.rig.time();
            state.events.as_mut().map(std::mem::take)
        };
        self.shared
            .counters
            .stepped(self.rig.time(), self.started.elapsed().as_secs_f64(), work);
        if let Some(recorder) = self.recorder.as_mut() {
            recorder.commands(events.unwrap_or_default());
            recorder.sample(self.rig);
        }
        stepped.is_ok()
    }

    fn realtime(&mut self) {
        let dt = self.rig.timestep();
        let mut base_wall = Instant::now();
        let mut base_sim = self.rig.time();
        self.started = base_wall;
        while !self.shared.stopping() {
            if !self.step() {
                self.idle();
                return;
            }
            let due = base_wall + Duration::from_secs_f64((self.rig.time() - base_sim).max(0.0));
            let now = Instant::now();
            if due > now {
                // A park may end early (a stop request, or spuriously): wait out the rest.
                while let Some(wait) = due.checked_duration_since(Instant::now()) {
                    if self.shared.stopping() {
                        return;
                    }
                    thread::park_timeout(wait);
                }
            } else {
                let lag = now.duration_since(due).as_secs_f64();
                self.shared.counters.lagged(lag.min(MAX_LAG));
                if lag > MAX_LAG + dt {
                    self.shared.counters.clock_reset();
                    base_wall = now;
                    base_sim = self.rig.time();
                }
            }
        }
    }

    fn stepped(&mut self, steps: usize, jobs: &Receiver<Job>) {
        let mut healthy = true;
        while !self.shared.stopping() {
            let job = match jobs.recv_timeout(STOP_POLL) {
                Ok(job) => job,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => return,
            };
            let answer = self
                .shared
                .lock()
                .handle(&job.request, job.origin, &self.shared.counters);
            for _ in 0..steps {
                if !healthy {
                    break;
                }
                healthy = self.step();
            }
            // The client may have gone; its answer is then nobody's.
            let _ = job.reply.send(answer);
        }
    }

    /// After a fault: wait for the stop request (the connections answer device failure).
    fn idle(&mut self) {
        while !self.shared.stopping() {
            thread::park_timeout(STOP_POLL);
        }
    }
}
