//! Frame and perception timing: the grasp scene (table, arm at its home joints with the
//! gripper on its flange, one object beside the gripper's shadow) rendered at the default
//! 256 x 256 on one thread and on all cores, and the perception pipeline on the frame (and on
//! the frame of the object alone, where perception runs to its end), each timed in the same
//! run. Shared by the criterion benchmark (`benches/camera.rs`) and
//! `trigrasp bench camera`.

use std::time::Instant;

use serde::Serialize;

use grasp_core::arm::ArmModel;
use grasp_core::camera::{CameraConfig, DepthCamera, Threads};
use grasp_core::objects::builtin_objects;
use grasp_core::perception::{otsu_bin, perceive, PerceptionConfig};
use grasp_core::progress::{Cancelled, Progress};
use grasp_core::sim::gripper_body::{palm_in_mount, GripperBodyConfig};
use grasp_core::sim::scene::resting_pose;
use grasp_core::sim::{
    ArmMode, GripperBody, PhysicsConfig, SimArm, SimError, SimObject, Table, World,
};

use crate::Stopped;

/// The benchmark scene.
pub fn grasp_scene() -> Result<World, SimError> {
    let mut world = World::new(&PhysicsConfig::default())?;
    Table::add(&mut world, [0.6, 0.0], [1.2, 1.0, 0.05], 0.0)?;
    let home = ArmModel::iiwa14()
        .home()
        .map_err(|e| SimError::Model(format!("home joints: {e}")))?;
    let arm = SimArm::build(
        &mut world,
        ArmMode::Kinematic,
        &nalgebra::Isometry3::identity(),
        &home,
    )?;
    GripperBody::build_on_arm(
        &mut world,
        &arm,
        &palm_in_mount(),
        &GripperBodyConfig::default(),
    )?;
    add_mug(&mut world)?;
    Ok(world)
}

/// The built-in mug resting at the benchmark's place on the table.
fn add_mug(world: &mut World) -> Result<(), SimError> {
    let spec = builtin_objects()
        .into_iter()
        .find(|s| s.name == "mug")
        .ok_or_else(|| SimError::Model("no built-in mug".into()))?;
    let model = spec
        .build(None)
        .map_err(|e| SimError::Model(e.to_string()))?;
    SimObject::add(world, &model, &resting_pose(&model, [0.55, 0.15], 0.0))?;
    Ok(())
}

/// The benchmark's mug alone on the table: the scene in which perception runs to its end
/// (the grasp scene stops at the gripper's shadow, before the touching test).
pub fn mug_scene() -> Result<World, SimError> {
    let mut world = World::new(&PhysicsConfig::default())?;
    Table::add(&mut world, [0.6, 0.0], [1.2, 1.0, 0.05], 0.0)?;
    add_mug(&mut world)?;
    Ok(world)
}

/// Result of [`run_camera_benchmark`]; times in milliseconds per frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraBenchReport {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Frames timed per figure.
    pub frames: usize,
    /// Threads of rayon's global pool.
    pub threads: usize,
    /// Colliders in the scene.
    pub colliders: usize,
    /// Depth frame on one thread.
    pub render_one_thread_ms: f64,
    /// Depth frame on all cores.
    pub render_all_cores_ms: f64,
    /// One-thread time over all-core time.
    pub speedup: f64,
    /// Depth frame on all cores without the static-background cache (the table cast again).
    pub render_uncached_all_cores_ms: f64,
    /// Perception on one frame (one thread).
    pub perception_ms: f64,
    /// Frame on all cores plus perception: the per-step cost of real-time vision.
    pub frame_and_perception_ms: f64,
    /// Perception on the frame of the mug alone ([`mug_scene`]), which runs every step of the
    /// pipeline including the touching test (one thread).
    pub perception_single_object_ms: f64,
    /// What perception reported on that frame.
    pub perception_single_object_status: String,
    /// Shaded view on all cores (reports only).
    pub shaded_all_cores_ms: f64,
    /// The hand-written masked Otsu threshold on the frame's height histogram, microseconds.
    pub otsu_hand_us: f64,
    /// imageproc's `otsu_level` on the frame quantised to 8 bits (whole image, no mask),
    /// microseconds.
    pub otsu_imageproc_us: f64,
    /// What perception reported on the frame.
    pub perception_status: String,
}

/// Figures timed by [`run_camera_benchmark`], each the fastest of [`PASSES`] passes.
const FIGURES: u64 = 9;

/// Timed passes per figure.
const PASSES: usize = 3;

/// Mean time of `frames` calls of `f` after one warm-up call, ms; each call counted in
/// `progress`, which is checked before it.
fn time_ms(frames: usize, progress: &Progress, mut f: impl FnMut()) -> Result<f64, Cancelled> {
    f();
    let start = Instant::now();
    for _ in 0..frames {
        progress.check()?;
        f();
        progress.advance(1);
    }
    Ok(start.elapsed().as_secs_f64() * 1e3 / frames as f64)
}

/// Times `frames` frames of each figure (fastest of three passes each).
pub fn run_camera_benchmark(frames: usize) -> Result<CameraBenchReport, SimError> {
    match run_camera_benchmark_with_progress(frames, &Progress::new()) {
        Ok(report) => Ok(report),
        Err(Stopped::Failed(e)) => Err(e),
        Err(Stopped::Cancelled(c)) => unreachable!("nothing cancels this progress: {c}"),
    }
}

/// [`run_camera_benchmark`], counting the timed frames in `progress` and checking it before
/// each.
pub fn run_camera_benchmark_with_progress(
    frames: usize,
    progress: &Progress,
) -> Result<CameraBenchReport, Stopped<SimError>> {
    if !(1..=100_000).contains(&frames) {
        return Err(Stopped::Failed(SimError::InvalidParameter {
            field: "frames".into(),
            value: frames.to_string(),
            allowed: "1..=100000".into(),
        }));
    }
    progress.add_total(FIGURES * PASSES as u64 * frames as u64);
    let world = grasp_scene()?;
    let camera =
        DepthCamera::new(CameraConfig::default()).map_err(|e| SimError::Model(e.to_string()))?;
    let config = PerceptionConfig::default();
    let best = |f: &mut dyn FnMut() -> Result<f64, Cancelled>| {
        (0..PASSES).try_fold(f64::INFINITY, |best, _| Ok::<_, Cancelled>(best.min(f()?)))
    };
    let one = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(camera.render(&world, Threads::One));
        })
    })?;
    let all = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(camera.render(&world, Threads::All));
        })
    })?;
    let uncached = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(camera.render_colliders(&world.physics().colliders, Threads::All));
        })
    })?;
    let image = camera.render(&world, Threads::All);
    let status = perceive(&camera, &image, &config)
        .map_err(|e| SimError::Model(e.to_string()))?
        .status()
        .to_string();
    let perception = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(perceive(&camera, &image, &config).ok());
        })
    })?;
    let both = best(&mut || {
        time_ms(frames, progress, || {
            let image = camera.render(&world, Threads::All);
            std::hint::black_box(perceive(&camera, &image, &config).ok());
        })
    })?;
    let mug = mug_scene()?;
    let mug_image = camera.render(&mug, Threads::All);
    let single_status = perceive(&camera, &mug_image, &config)
        .map_err(|e| SimError::Model(e.to_string()))?
        .status()
        .to_string();
    let single = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(perceive(&camera, &mug_image, &config).ok());
        })
    })?;
    let shaded = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(camera.render_shaded(&world, Threads::All));
        })
    })?;
    // Otsu: ours on a 0.5 mm histogram of the valid pixels, imageproc's on the 8-bit image.
    let top = camera.config().pose.translation.vector.z as f32;
    let mut hist = vec![0u32; 512];
    let gray = image::GrayImage::from_fn(image.width(), image.height(), |u, v| {
        let d = image.get(u, v).unwrap_or(f32::NAN);
        image::Luma([if d.is_finite() {
            ((top - d) * 1000.0).clamp(0.0, 255.0) as u8
        } else {
            0
        }])
    });
    let otsu_hand = best(&mut || {
        time_ms(frames, progress, || {
            hist.iter_mut().for_each(|c| *c = 0);
            for &d in image.data() {
                if d.is_finite() {
                    hist[(((top - d) / 0.0005) as usize).min(511)] += 1;
                }
            }
            std::hint::black_box(otsu_bin(&hist));
        })
        .map(|ms| 1e3 * ms)
    })?;
    let otsu_imageproc = best(&mut || {
        time_ms(frames, progress, || {
            std::hint::black_box(imageproc::contrast::otsu_level(&gray));
        })
        .map(|ms| 1e3 * ms)
    })?;
    Ok(CameraBenchReport {
        width: camera.config().width,
        height: camera.config().height,
        frames,
        threads: rayon::current_num_threads(),
        colliders: world.physics().colliders.len(),
        render_one_thread_ms: one,
        render_all_cores_ms: all,
        speedup: one / all,
        render_uncached_all_cores_ms: uncached,
        perception_ms: perception,
        frame_and_perception_ms: both,
        perception_single_object_ms: single,
        perception_single_object_status: single_status,
        shaded_all_cores_ms: shaded,
        otsu_hand_us: otsu_hand,
        otsu_imageproc_us: otsu_imageproc,
        perception_status: status,
    })
}
