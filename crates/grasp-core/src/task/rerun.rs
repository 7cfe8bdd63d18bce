//! Evaluated episodes re-run with a picture and an episode log (`trigrasp evaluate --out`).
//!
//! The simulation is deterministic, so an episode of [`evaluate`](fn@super::evaluate) is
//! rebuilt from the configuration, the policy, its record's seed and its object alone: the
//! re-run goes through the same code as the evaluation and ends with the same
//! [`EpisodeRecord`], bit for bit. This time the episode is recorded to MCAP (`trigrasp
//! replay` re-simulates the file) and its final scene is rendered as a shaded view by a
//! camera looking at the hand and the object from an oblique angle: for a lift-verified
//! grasp the object held up at the end of the hold, for a failure the state it ended in
//! (the hand lifted empty, the object dropped, the arm stopped at the table).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::TaskConfig;
use super::env::{GraspEnv, TaskModels};
use super::error::TaskError;
use super::evaluate::{run_episode, EpisodeRecord};
use crate::camera::{
    look_at_pose, png, CameraConfig, CameraError, DepthCamera, DepthNoise, Threads,
};
use crate::log::LogError;
use crate::progress::Progress;

/// The camera of the pictures: image size, field of view and where it looks from.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeView {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub horizontal_fov_deg: f64,
    /// Direction of the camera seen from the scene, about the world z axis from +x, degrees
    /// (the arm stands at the origin, the table around x = 0.6 m: -50 looks from in front of
    /// the table and to the right, towards the arm).
    pub azimuth_deg: f64,
    /// Height of the camera above the horizontal through the scene, degrees.
    pub elevation_deg: f64,
    /// Half the height of the scene the picture shows at least, m (more when the hand is
    /// far above the object).
    pub min_half_extent_m: f64,
}

impl Default for EpisodeView {
    /// 480 x 360, 50 degrees, from azimuth -50 and 20 degrees up, at least 0.2 m each side.
    fn default() -> Self {
        EpisodeView {
            width: 480,
            height: 360,
            horizontal_fov_deg: 50.0,
            azimuth_deg: -50.0,
            elevation_deg: 20.0,
            min_half_extent_m: 0.2,
        }
    }
}

impl EpisodeView {
    /// The camera that frames `points` (world frame; the hand, the object, the table under
    /// it): aimed at the centre of their bounding box, far enough back that the box fits
    /// with a margin of 0.1 m.
    pub fn camera(&self, points: &[Point3<f64>]) -> Result<CameraConfig, CameraError> {
        let (lo, hi) = points.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
        );
        if points.is_empty() || !(lo.iter().chain(hi.iter()).all(|v| v.is_finite())) {
            return Err(CameraError::invalid(
                "episode view points",
                format!("{points:?}"),
                "at least one point, all finite",
            ));
        }
        let target = Point3::from((lo + hi) / 2.0);
        let half = (0.5 * (hi - lo).norm() + 0.1).max(self.min_half_extent_m);
        let aspect = f64::from(self.height) / f64::from(self.width.max(1));
        let half_fov = (self.horizontal_fov_deg.to_radians() / 2.0).tan();
        let distance = half / (half_fov * aspect.min(1.0)).max(1e-3);
        let (az, el) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        let direction = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let eye = target + direction * distance;
        let pose = look_at_pose(&eye, &target, &Vector3::z()).ok_or_else(|| {
            CameraError::invalid(
                "episode view",
                format!("eye {eye:?}, target {target:?}"),
                "an eye apart from the target, not straight above it",
            )
        })?;
        let config = CameraConfig {
            width: self.width,
            height: self.height,
            horizontal_fov_deg: self.horizontal_fov_deg,
            pose,
            near_m: 0.02,
            far_m: (distance * 4.0).clamp(1.0, 100.0),
            noise: DepthNoise::default(),
            visible: rapier3d::prelude::Group::ALL,
        };
        config.validate()?;
        Ok(config)
    }
}

/// One episode to re-run: the record's seed and object, and where its files go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RerunRequest {
    /// [`EpisodeRecord::seed`] (the seed of the episode's reset).
    pub seed: u64,
    /// [`EpisodeRecord::object`]: an object of the configuration's set.
    pub object: String,
    /// The shaded picture of the final scene (PNG); `None`: no picture.
    #[serde(default)]
    pub image: Option<PathBuf>,
    /// The episode log (MCAP); `None`: no log.
    #[serde(default)]
    pub mcap: Option<PathBuf>,
}

/// What a re-run gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RerunReport {
    /// The re-run episode's record (equal to the evaluated one).
    pub record: EpisodeRecord,
    /// The episode seed its reset drew (the seed in the log's header).
    pub episode_seed: u64,
    /// The picture written, if any.
    pub image: Option<String>,
    /// The episode log written, if any.
    pub mcap: Option<String>,
}

/// Re-runs one evaluated episode (see the module docs); `policy` as for
/// [`evaluate`](fn@super::evaluate).
pub fn rerun_episode<P>(
    config: &TaskConfig,
    request: &RerunRequest,
    view: &EpisodeView,
    policy: &P,
) -> Result<RerunReport, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    let mut reports = rerun_episodes(config, std::slice::from_ref(request), view, policy)?;
    reports
        .pop()
        .ok_or_else(|| TaskError::Config("re-run gave no report".into()))
}

/// Re-runs evaluated episodes in parallel, one report per request in order; `policy` as
/// for [`evaluate`](fn@super::evaluate).
pub fn rerun_episodes<P>(
    config: &TaskConfig,
    requests: &[RerunRequest],
    view: &EpisodeView,
    policy: &P,
) -> Result<Vec<RerunReport>, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    rerun_episodes_with_progress(config, requests, view, policy, &Progress::new())
}

/// [`rerun_episodes`], counting the re-runs in `progress` and checking it between the steps
/// of every episode, as [`evaluate_with_progress`](super::evaluate_with_progress) does: a
/// cancelled call returns [`TaskError::Cancelled`], and the files of the re-runs it stopped
/// are not written (those of the re-runs it finished are, each complete).
pub fn rerun_episodes_with_progress<P>(
    config: &TaskConfig,
    requests: &[RerunRequest],
    view: &EpisodeView,
    policy: &P,
    progress: &Progress,
) -> Result<Vec<RerunReport>, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    config.validate()?;
    let config = Arc::new(config.clone());
    let models = Arc::new(TaskModels::load(&config)?);
    let names = models.object_names();
    progress.add_total(requests.len() as u64);
    requests
        .par_iter()
        .map(|request| {
            progress.check()?;
            let slot = names
                .iter()
                .position(|n| *n == request.object)
                .ok_or_else(|| {
                    TaskError::invalid(
                        "object",
                        &request.object,
                        format!("an object of the set: {}", names.join(", ")),
                    )
                })?;
            let report = rerun_one(&config, &models, slot, request, view, policy, progress)?;
            progress.advance(1);
            Ok(report)
        })
        .collect()
}

fn rerun_one<P>(
    config: &Arc<TaskConfig>,
    models: &Arc<TaskModels>,
    slot: usize,
    request: &RerunRequest,
    view: &EpisodeView,
    policy: &P,
    progress: &Progress,
) -> Result<RerunReport, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    // The environment exactly as `evaluate` builds it.
    let mut env = GraspEnv::new(config.clone(), models.clone(), request.seed);
    env.set_cancel(Some(progress.clone()));
    let staging = match &request.mcap {
        Some(path) => {
            let dir = staging_dir(path);
            std::fs::create_dir_all(&dir).map_err(|source| io(&dir, source))?;
            env.record_episodes(Some(dir.clone()), 1, 0);
            Some(dir)
        }
        None => None,
    };
    let ran = run_episode(
        &mut env,
        &request.object,
        slot,
        request.seed,
        policy,
        progress,
    );
    env.record_episodes(None, 1, 0);
    let (record, episode_seed) = match ran {
        Ok(r) => r,
        Err(err) => {
            if let Some(dir) = &staging {
                let _ = std::fs::remove_dir_all(dir);
            }
            return Err(err);
        }
    };
    let mcap = match (&request.mcap, &staging) {
        (Some(path), Some(dir)) => {
            let written = dir.join("env000_episode000000.mcap");
            std::fs::rename(&written, path).map_err(|source| io(path, source))?;
            std::fs::remove_dir(dir).map_err(|source| io(dir, source))?;
            Some(path.display().to_string())
        }
        _ => None,
    };
    let image = match &request.image {
        Some(path) => {
            let scene = env
                .finished_scene()?
                .ok_or_else(|| TaskError::Config("the re-run episode did not end".to_string()))?;
            let com = scene.object_com;
            let below = Point3::new(com.x, com.y, config.scene.table_top_z);
            let camera = DepthCamera::new(view.camera(&[scene.palm, com, below])?)?;
            let shaded = camera.render_shaded(scene.world, Threads::One);
            png::save_shaded_png(&shaded, path)?;
            Some(path.display().to_string())
        }
        None => None,
    };
    Ok(RerunReport {
        record,
        episode_seed,
        image,
        mcap,
    })
}

/// The folder an episode log is recorded into before it is moved to `path`.
fn staging_dir(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "episode".into());
    path.with_file_name(format!(".{name}.recording"))
}

fn io(path: &Path, source: std::io::Error) -> TaskError {
    TaskError::Log(LogError::Io {
        file: path.display().to_string(),
        source,
    })
}
