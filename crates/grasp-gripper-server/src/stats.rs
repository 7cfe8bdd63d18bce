//! What the server counts while it serves: connections, requests, exceptions, closes, and the
//! simulation's clock against the wall clock.

use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;

/// The counters, shared by the connections and the device thread.
#[derive(Debug, Default)]
pub struct Counters {
    open: AtomicU64,
    accepted: AtomicU64,
    refused: AtomicU64,
    requests: AtomicU64,
    exceptions: AtomicU64,
    answered_by_guard: AtomicU64,
    malformed: AtomicU64,
    timed_out: AtomicU64,
    steps: AtomicU64,
    sim_time_ns: AtomicU64,
    wall_time_ns: AtomicU64,
    step_work_ns: AtomicU64,
    max_lag_ns: AtomicU64,
    clock_resets: AtomicU64,
    record_dropped: AtomicU64,
}

fn ns(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9) as u64
}

fn seconds(ns: &AtomicU64) -> f64 {
    ns.load(Ordering::Relaxed) as f64 * 1e-9
}

impl Counters {
    /// Takes a connection slot unless `limit` are open; numbers the connection from 1.
    pub fn open(&self, limit: usize) -> Option<u64> {
        let open = self.open.fetch_add(1, Ordering::SeqCst);
        if open >= limit as u64 {
            self.open.fetch_sub(1, Ordering::SeqCst);
            self.refused.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        Some(self.accepted.fetch_add(1, Ordering::Relaxed) + 1)
    }

    /// Gives a connection slot back.
    pub fn close(&self) {
        self.open.fetch_sub(1, Ordering::SeqCst);
    }

    /// One request reached the device.
    pub fn request(&self) {
        self.requests.fetch_add(1, Ordering::Relaxed);
    }

    /// The device answered a request with an exception.
    pub fn exception(&self) {
        self.exceptions.fetch_add(1, Ordering::Relaxed);
    }

    /// The frame guard answered a request the device does not implement or a malformed one.
    pub fn answered_by_guard(&self) {
        self.answered_by_guard.fetch_add(1, Ordering::Relaxed);
    }

    /// A connection was closed for a frame that is not Modbus TCP.
    pub fn malformed(&self) {
        self.malformed.fetch_add(1, Ordering::Relaxed);
    }

    /// A connection was closed for a client that kept it waiting.
    pub fn timed_out(&self) {
        self.timed_out.fetch_add(1, Ordering::Relaxed);
    }

    /// The device stepped: `sim` seconds of simulated time in all after `wall` seconds of
    /// wall-clock time, `work` seconds spent computing this step.
    pub fn stepped(&self, sim: f64, wall: f64, work: f64) {
        self.steps.fetch_add(1, Ordering::Relaxed);
        self.sim_time_ns.store(ns(sim), Ordering::Relaxed);
        self.wall_time_ns.store(ns(wall), Ordering::Relaxed);
        self.step_work_ns.fetch_add(ns(work), Ordering::Relaxed);
    }

    /// The simulation fell `lag` seconds behind the wall clock.
    pub fn lagged(&self, lag: f64) {
        self.max_lag_ns.fetch_max(ns(lag), Ordering::Relaxed);
    }

    /// The simulation fell too far behind and its clock was set to the wall clock.
    pub fn clock_reset(&self) {
        self.clock_resets.fetch_add(1, Ordering::Relaxed);
    }

    /// A recording event was dropped because the device thread could not keep up.
    pub fn record_dropped(&self) {
        self.record_dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// The counters now.
    pub fn snapshot(&self) -> ServerStats {
        let steps = self.steps.load(Ordering::Relaxed);
        let sim = seconds(&self.sim_time_ns);
        let wall = seconds(&self.wall_time_ns);
        let work = seconds(&self.step_work_ns);
        ServerStats {
            connections_open: self.open.load(Ordering::SeqCst),
            connections_accepted: self.accepted.load(Ordering::Relaxed),
            connections_refused: self.refused.load(Ordering::Relaxed),
            requests: self.requests.load(Ordering::Relaxed),
            exceptions: self.exceptions.load(Ordering::Relaxed),
            answered_by_guard: self.answered_by_guard.load(Ordering::Relaxed),
            closed_malformed: self.malformed.load(Ordering::Relaxed),
            closed_timed_out: self.timed_out.load(Ordering::Relaxed),
            steps,
            sim_time_s: sim,
            wall_time_s: wall,
            realtime_factor: if wall > 0.0 { sim / wall } else { f64::NAN },
            step_work_s: if steps > 0 {
                work / steps as f64
            } else {
                f64::NAN
            },
            max_lag_s: seconds(&self.max_lag_ns),
            clock_resets: self.clock_resets.load(Ordering::Relaxed),
            record_dropped: self.record_dropped.load(Ordering::Relaxed),
        }
    }
}

/// A snapshot of the server's counters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServerStats {
    /// Connections open now.
    pub connections_open: u64,
    /// Connections accepted since the start.
    pub connections_accepted: u64,
    /// Connections closed at once because the connection limit was reached.
    pub connections_refused: u64,
    /// Requests that reached the device (FC03, FC04, FC16 well formed).
    pub requests: u64,
    /// Of those, the ones answered with an exception (address, value, device failure).
    pub exceptions: u64,
    /// Requests answered with an exception before the device (unknown function codes,
    /// malformed PDUs).
    pub answered_by_guard: u64,
    /// Connections closed for a frame that is not Modbus TCP.
    pub closed_malformed: u64,
    /// Connections closed for a client that kept them waiting (idle, half a frame, a response
    /// not taken).
    pub closed_timed_out: u64,
    /// Physics steps run.
    pub steps: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time the device has run, s.
    pub wall_time_s: f64,
    /// Simulated time over wall-clock time (1 when a real-time server keeps up).
    pub realtime_factor: f64,
    /// Mean compute time of a physics step, s (the timestep over this is the fastest the
    /// simulation could run).
    pub step_work_s: f64,
    /// Largest lag of the simulation behind the wall clock, s (real-time mode).
    pub max_lag_s: f64,
    /// Times the simulation fell so far behind that its clock was set to the wall clock.
    pub clock_resets: u64,
    /// Command writes left out of the recording because the device thread fell behind.
    pub record_dropped: u64,
}
