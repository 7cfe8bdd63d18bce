//! `--record`: a serving session written to MCAP for Foxglove, on the episode log's channels.
//!
//! | topic | message | when |
//! | --- | --- | --- |
//! | `/gripper/command` | [`GripperCommandMsg`] | every command write a client made |
//! | `/gripper/status` | [`GripperStatusMsg`] | every sample interval |
//! | `/gripper/joints` | [`JointState`] (phalanges of A, B, C, scissor of B and C) | every sample interval |
//!
//! Log times are the simulated time. The session's settings are the Metadata record
//! [`SESSION_METADATA`]. A write error stops the recording (the server keeps serving) and is
//! reported when the server stops; the file then does not appear (the recorder writes a
//! temporary file that only a complete log replaces it with).

use std::collections::BTreeMap;
use std::path::Path;

use grasp_core::log::{
    EpisodeRecorder, GripperCommandMsg, GripperStatusMsg, JointState, LogError, TOPIC_GRIPPER,
    TOPIC_GRIPPER_COMMAND, TOPIC_GRIPPER_JOINTS,
};
use grasp_core::sim::rig::JOINT_NAMES;
use grasp_core::sim::GripperRig;

use crate::device::CommandEvent;

/// Name of the Metadata record holding the session's settings.
pub const SESSION_METADATA: &str = "trigrasp.gripper_session";

/// The recording of one session.
pub struct SessionRecorder {
    recorder: Option<EpisodeRecorder>,
    error: Option<LogError>,
    /// Physics steps between two samples.
    every: u64,
    steps: u64,
    last: Option<(f64, [f64; 11])>,
}

impl std::fmt::Debug for SessionRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionRecorder")
            .field("file", &self.recorder.as_ref().map(EpisodeRecorder::file))
            .field("every", &self.every)
            .finish_non_exhaustive()
    }
}

impl SessionRecorder {
    /// Starts the log at `path` with `settings` as its metadata, sampling every `every`
    /// physics steps.
    pub fn create(
        path: &Path,
        settings: BTreeMap<String, String>,
        every: u64,
    ) -> Result<Self, LogError> {
        let mut recorder = EpisodeRecorder::create(path)?;
        recorder.metadata(SESSION_METADATA, settings)?;
        Ok(SessionRecorder {
            recorder: Some(recorder),
            error: None,
            every: every.max(1),
            steps: 0,
            last: None,
        })
    }

    /// Runs `write` on the recorder; the first error ends the recording.
    fn write(&mut self, write: impl FnOnce(&mut EpisodeRecorder) -> Result<(), LogError>) {
        if let Some(recorder) = self.recorder.as_mut() {
            if let Err(e) = write(recorder) {
                self.error = Some(e);
                // Dropped unfinished: the temporary file goes, no partial log is left.
                self.recorder = None;
            }
        }
    }

    /// Records command writes.
    pub fn commands(&mut self, events: impl IntoIterator<Item = CommandEvent>) {
        for e in events {
            let message =
                GripperCommandMsg::new(&e.command, e.address, e.written, e.unit, e.connection);
            self.write(|r| r.message(TOPIC_GRIPPER_COMMAND, e.time, &message));
        }
    }

    /// Records the status and the joints after a physics step, every `every` steps.
    pub fn sample(&mut self, rig: &GripperRig) {
        self.steps += 1;
        if !(self.steps - 1).is_multiple_of(self.every) {
            return;
        }
        let t = rig.time();
        let positions = match rig.joint_positions() {
            Ok(p) => p,
            Err(e) => {
                self.error = Some(LogError::InvalidValue {
                    file: self.file(),
                    topic: TOPIC_GRIPPER_JOINTS.into(),
                    reason: e.to_string(),
                });
                self.recorder = None;
                return;
            }
        };
        let velocity = match self.last {
            Some((t0, q0)) if t > t0 => positions
                .iter()
                .zip(q0)
                .map(|(q, q0)| (q - q0) / (t - t0))
                .collect(),
            _ => vec![0.0; positions.len()],
        };
        self.last = Some((t, positions));
        let status = GripperStatusMsg::new(&rig.status(), positions[..9].to_vec());
        let joints = JointState {
            names: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
            position: positions.to_vec(),
            velocity,
        };
        self.write(|r| {
            r.message(TOPIC_GRIPPER, t, &status)?;
            r.message(TOPIC_GRIPPER_JOINTS, t, &joints)
        });
    }

    fn file(&self) -> String {
        self.recorder
            .as_ref()
            .map(|r| r.file().to_string())
            .unwrap_or_default()
    }

    /// Finishes the log: the file is complete at its name, or the first error is returned.
    pub fn finish(self) -> Result<(), LogError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        match self.recorder {
            Some(recorder) => recorder.finish().map(|_| ()),
            None => Ok(()),
        }
    }
}
