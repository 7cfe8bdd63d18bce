//! An asynchronous pool of grasping environments (EnvPool's send / recv model).
//!
//! A synchronous batch step ([`GraspBatch::step`](super::GraspBatch::step)) ends when its
//! costliest environment has. One environment's grasp routine (close, lift, hold: thousands
//! of physics steps in one agent step) then leaves the other threads idle, which caps the
//! speed-up more threads can give (`trigrasp bench env` reports that bound). Here every environment advances on its own: [`GraspPool::send`] queues actions for
//! some environments, worker threads step them in the order they were queued, and
//! [`GraspPool::recv`] returns the first `batch_size` that finish, while the others keep
//! running. The agent acts on whichever environments are ready.
//!
//! - An environment's trajectory depends only on its seed and on its own actions, exactly as
//!   in a [`GraspBatch`](super::GraspBatch) of the same configuration (a test compares them);
//!   which environments one `recv` returns, and in which order, depends on timing.
//! - Autoreset is Gymnasium's next-step mode: the action sent to an environment whose episode
//!   ended is ignored, and the environment comes back reset (its `reset` flag), reward 0.
//! - An error (a malformed action, a failed reset) leaves the pool needing
//!   [`GraspPool::async_reset`]: the rows received with it were not handed out, so no episode
//!   in flight can be trusted to continue.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use super::config::TaskConfig;
use super::env::{GraspEnv, StepInfo, TaskModels};
use super::envs::{advance, check_action, check_envs, check_threads, EnvSet, StepRow};
use super::error::TaskError;
use crate::caught_panic::panic_text;

/// What one [`GraspPool::recv`] returns: `batch_size` rows (fewer only when fewer environments
/// were in flight), one per environment, in the order the environments finished.
#[derive(Debug, Clone, Default)]
pub struct PoolStep {
    /// Which environment each row belongs to.
    pub env_ids: Vec<usize>,
    /// Observations, batch_size x observation_dim, row-major.
    pub observations: Vec<f32>,
    /// Rewards (0 for a reset).
    pub rewards: Vec<f64>,
    /// Episode ended (success, collision, grasp attempted).
    pub terminated: Vec<bool>,
    /// Step limit reached or physics fault.
    pub truncated: Vec<bool>,
    /// Per-environment details.
    pub infos: Vec<StepInfo>,
    /// Whether the row is a reset (after `async_reset`, or the step after an episode ended).
    pub reset: Vec<bool>,
    /// Wall time each environment's step (or reset) took on its worker, s.
    pub step_seconds: Vec<f64>,
}

/// What a worker does with an environment.
enum Command {
    /// Reset, re-seeded when a seed is given.
    Reset(Option<u64>),
    /// Step with this action, or reset instead when `pending_reset` (next-step autoreset).
    Step {
        action: Vec<f32>,
        pending_reset: bool,
    },
}

/// An environment on its way to a worker. The environment itself travels with the job, so no
/// two threads can ever touch it at once and no lock guards it.
struct Job {
    env_id: usize,
    env: Box<GraspEnv>,
    command: Command,
}

/// An environment on its way back.
struct Finished {
    env_id: usize,
    env: Box<GraspEnv>,
    row: StepRow,
    observation: Vec<f32>,
    seconds: f64,
}

/// N environments of one configuration, stepped asynchronously by a pool of worker threads.
pub struct GraspPool {
    /// The environments not in flight (`None` while a worker has one); which of them ended
    /// their episode (their next step resets them).
    envs: EnvSet<Option<Box<GraspEnv>>>,
    batch_size: usize,
    in_flight: usize,
    /// Set by an error; cleared by `async_reset`.
    needs_full_reset: bool,
    jobs: Option<Sender<Job>>,
    finished: Receiver<Finished>,
    workers: Vec<JoinHandle<()>>,
}

impl GraspPool {
    /// `num_envs` environments seeded `seed + i`, handed back `batch_size` at a time, stepped
    /// by `threads` worker threads (0: one per core). Every environment starts pending a reset,
    /// so the first action sent to it is ignored and its first row is a reset, as after
    /// [`GraspPool::async_reset`].
    pub fn new(
        config: TaskConfig,
        num_envs: usize,
        batch_size: usize,
        seed: u64,
        threads: usize,
    ) -> Result<Self, TaskError> {
        check_envs(&config, num_envs)?;
        if !(1..=num_envs).contains(&batch_size) {
            return Err(TaskError::invalid(
                "batch_size",
                batch_size,
                format!("[1, num_envs = {num_envs}]"),
            ));
        }
        check_threads(threads)?;
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let envs = EnvSet::build(config, num_envs, seed, |env| Some(Box::new(env)))?;
        let (jobs, queue) = channel::<Job>();
        let (done, finished) = channel::<Finished>();
        let queue = Arc::new(Mutex::new(queue));
        let observation_dim = envs.observation_dim();
        let workers = (0..threads)
            .map(|k| {
                let (queue, done) = (queue.clone(), done.clone());
                std::thread::Builder::new()
                    .name(format!("grasp-pool-{k}"))
                    .spawn(move || work(&queue, &done, observation_dim))
                    .map_err(|e| TaskError::Internal(format!("starting worker thread {k}: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(GraspPool {
            envs,
            batch_size,
            in_flight: 0,
            needs_full_reset: false,
            jobs: Some(jobs),
            finished,
            workers,
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a pool holds at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Rows per [`GraspPool::recv`].
    pub fn batch_size(&self) -> usize {
        self.batch_size
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.workers.len()
    }

    /// Environments sent and not yet received.
    pub fn in_flight(&self) -> usize {
        self.in_flight
    }

    /// The resolved configuration.
    pub fn config(&self) -> &TaskConfig {
        self.envs.config()
    }

    /// The shared models (objects, arm).
    pub fn models(&self) -> &TaskModels {
        self.envs.models()
    }

    /// Length of one observation.
    pub fn observation_dim(&self) -> usize {
        self.envs.observation_dim()
    }

    /// Length of one action.
    pub fn action_dim(&self) -> usize {
        self.envs.action_dim()
    }

    /// Records every `every`-th episode of each environment to `dir` as MCAP
    /// (`env{i}_episode{n}.mcap`); `None` stops. Refused while environments are in flight
    /// (their episodes would be split between two settings).
    pub fn record_episodes(
        &mut self,
        dir: Option<std::path::PathBuf>,
        every: u64,
    ) -> Result<(), TaskError> {
        if self.in_flight > 0 {
            return Err(TaskError::invalid(
                "record",
                format!("{} environments in flight", self.in_flight),
                "none in flight (recv them first)",
            ));
        }
        self.envs.record_episodes(dir, every);
        Ok(())
    }

    /// Starts a new episode in every environment (environment i re-seeded `seed + i` when
    /// `seed` is given); the resets come back through [`GraspPool::recv`]. Environments still
    /// in flight are waited for first and their rows dropped. Clears an earlier error.
    pub fn async_reset(&mut self, seed: Option<u64>) -> Result<(), TaskError> {
        if let Some(seed) = seed {
            super::seeds::check_environment_seed(seed, self.len())?;
        }
        while self.in_flight > 0 {
            // The reset supersedes what they were doing: their rows are dropped.
            let _superseded = self.take_finished()?;
        }
        for env_id in 0..self.len() {
            let seed = seed.map(|s| s.wrapping_add(env_id as u64));
            self.dispatch(env_id, Command::Reset(seed))?;
        }
        self.needs_full_reset = false;
        Ok(())
    }

    /// Queues one action row (of `actions`, len(env_ids) x action_dim, row-major) for each
    /// environment of `env_ids`. The whole call is refused, and nothing is queued, if an id is
    /// out of range, repeated or already in flight, or an action is malformed.
    pub fn send(&mut self, env_ids: &[usize], actions: &[f32]) -> Result<(), TaskError> {
        self.check_usable()?;
        let adim = self.action_dim();
        if actions.len() != env_ids.len() * adim {
            return Err(TaskError::invalid(
                "actions",
                format!("{} values", actions.len()),
                format!("len(env_ids) x action_dim = {} x {adim}", env_ids.len()),
            ));
        }
        let mut queued = vec![false; self.len()];
        for (k, (&env_id, row)) in env_ids.iter().zip(actions.chunks(adim)).enumerate() {
            if env_id >= self.len() {
                return Err(TaskError::invalid(
                    format!("env_ids[{k}]"),
                    env_id,
                    format!("[0, {})", self.len()),
                ));
            }
            if queued[env_id] || self.envs.slots[env_id].is_none() {
                return Err(TaskError::invalid(
                    format!("env_ids[{k}]"),
                    env_id,
                    "an environment not in flight (each id at most once per send, and only \
                     after recv returned it)",
                ));
            }
            queued[env_id] = true;
            check_action(env_id, row)?;
        }
        for (&env_id, row) in env_ids.iter().zip(actions.chunks(adim)) {
            let command = Command::Step {
                action: row.to_vec(),
                pending_reset: self.envs.needs_reset[env_id],
            };
            self.dispatch(env_id, command)?;
        }
        Ok(())
    }

    /// Waits for the next `batch_size` environments to finish (all those in flight, when
    /// fewer are) and returns their rows. Refused when none is in flight (it would wait for
    /// ever).
    pub fn recv(&mut self) -> Result<PoolStep, TaskError> {
        self.check_usable()?;
        if self.in_flight == 0 {
            return Err(TaskError::invalid(
                "recv",
                "0 environments in flight",
                "at least one (send actions first)",
            ));
        }
        let (m, dim) = (self.batch_size.min(self.in_flight), self.observation_dim());
        let mut out = PoolStep {
            env_ids: Vec::with_capacity(m),
            observations: Vec::with_capacity(m * dim),
            rewards: Vec::with_capacity(m),
            terminated: Vec::with_capacity(m),
            truncated: Vec::with_capacity(m),
            infos: Vec::with_capacity(m),
            reset: Vec::with_capacity(m),
            step_seconds: Vec::with_capacity(m),
        };
        let mut first_error = None;
        for _ in 0..m {
            let (env_id, row, observation, seconds) = self.take_finished()?;
            match row {
                Ok((reward, terminated, truncated, info, _, was_reset)) => {
                    self.envs.needs_reset[env_id] = terminated || truncated;
                    out.env_ids.push(env_id);
                    out.observations.extend_from_slice(&observation);
                    out.rewards.push(reward);
                    out.terminated.push(terminated);
                    out.truncated.push(truncated);
                    out.infos.push(info);
                    out.reset.push(was_reset);
                    out.step_seconds.push(seconds);
                }
                Err(e) => {
                    self.envs.needs_reset[env_id] = true;
                    first_error.get_or_insert(e);
                }
            }
        }
        match first_error {
            Some(e) => {
                self.needs_full_reset = true;
                Err(e)
            }
            None => Ok(out),
        }
    }

    fn check_usable(&self) -> Result<(), TaskError> {
        if self.needs_full_reset {
            return Err(TaskError::invalid(
                "pool",
                "an earlier error",
                "async_reset before send or recv",
            ));
        }
        Ok(())
    }

    /// Hands environment `env_id` (which must be idle) to the workers.
    fn dispatch(&mut self, env_id: usize, command: Command) -> Result<(), TaskError> {
        let env = self.envs.slots[env_id]
            .take()
            .ok_or_else(|| TaskError::Internal(format!("environment {env_id} dispatched twice")))?;
        let jobs = self
            .jobs
            .as_ref()
            .ok_or_else(|| TaskError::Internal("the pool's job queue is closed".into()))?;
        jobs.send(Job {
            env_id,
            env,
            command,
        })
        .map_err(|_| TaskError::Internal("every worker thread of the pool has stopped".into()))?;
        self.in_flight += 1;
        Ok(())
    }

    /// Waits for one environment to come back and puts it back among the idle ones.
    fn take_finished(&mut self) -> Result<(usize, StepRow, Vec<f32>, f64), TaskError> {
        let done = self.finished.recv().map_err(|_| {
            TaskError::Internal("every worker thread of the pool has stopped".into())
        })?;
        self.in_flight -= 1;
        self.envs.slots[done.env_id] = Some(done.env);
        Ok((done.env_id, done.row, done.observation, done.seconds))
    }
}

impl Drop for GraspPool {
    fn drop(&mut self) {
        // Closing the queue ends each worker once it has finished its current environment.
        self.jobs = None;
        for worker in self.workers.drain(..) {
            // A worker cannot panic (its environment's work runs under catch_unwind); a join
            // error would only repeat what recv already reported.
            let _ = worker.join();
        }
    }
}

/// A worker thread: takes the next queued environment, resets or steps it, sends it back;
/// ends when the queue closes.
fn work(queue: &Mutex<Receiver<Job>>, done: &Sender<Finished>, observation_dim: usize) {
    loop {
        // The lock is held only while waiting for a job, never while stepping.
        let next = match queue.lock() {
            Ok(receiver) => receiver.recv(),
            Err(_) => return,
        };
        let Ok(Job {
            env_id,
            mut env,
            command,
        }) = next
        else {
            return;
        };
        let mut observation = vec![0.0f32; observation_dim];
        let started = Instant::now();
        let row = catch_unwind(AssertUnwindSafe(|| match &command {
            Command::Reset(seed) => env
                .reset(*seed, &mut observation)
                .map(|info| (0.0, false, false, info, false, true)),
            Command::Step {
                action,
                pending_reset,
            } => advance(
                &mut env,
                env_id,
                &mut observation,
                action,
                None,
                *pending_reset,
            ),
        }))
        .unwrap_or_else(|panic| {
            Err(TaskError::Internal(format!(
                "environment {env_id}: {}",
                panic_text(&panic)
            )))
        });
        let finished = Finished {
            env_id,
            env,
            row,
            observation,
            seconds: started.elapsed().as_secs_f64(),
        };
        if done.send(finished).is_err() {
            return;
        }
    }
}
