//! Camera benchmark: the 256 x 256 depth frame of the grasp scene (table, arm, gripper, mug)
//! on one thread and on all cores, perception on the frame, and both together.
//!
//! `cargo bench -p grasp-tools --bench camera` runs the criterion benchmarks, then prints the
//! summary of `trigrasp bench camera` from plain timed runs in the same process, with the
//! one-thread over all-core ratio. Under `cargo test --benches` each runs once and the
//! summary uses 20 frames.

use std::hint::black_box;
use std::time::Duration;

use criterion::Criterion;
use grasp_core::camera::{CameraConfig, DepthCamera, Threads};
use grasp_core::perception::{perceive, PerceptionConfig};
use grasp_tools::benchmark::camera::{grasp_scene, run_camera_benchmark};

fn main() {
    let quick = std::env::args().any(|a| a == "--test");
    let world = grasp_scene().expect("grasp scene");
    let camera = DepthCamera::new(CameraConfig::default()).expect("camera");
    let config = PerceptionConfig::default();
    let image = camera.render(&world, Threads::All);
    let mut c = Criterion::default().configure_from_args();
    {
        let mut group = c.benchmark_group("camera");
        group
            .sample_size(30)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(3));
        group.bench_function("render_one_thread", |b| {
            b.iter(|| black_box(camera.render(&world, Threads::One)))
        });
        group.bench_function("render_all_cores", |b| {
            b.iter(|| black_box(camera.render(&world, Threads::All)))
        });
        group.bench_function("perception", |b| {
            b.iter(|| black_box(perceive(&camera, &image, &config).ok()))
        });
        group.bench_function("frame_and_perception", |b| {
            b.iter(|| {
                let image = camera.render(&world, Threads::All);
                black_box(perceive(&camera, &image, &config).ok())
            })
        });
        group.finish();
    }
    c.final_summary();
    let frames = if quick { 20 } else { 500 };
    match run_camera_benchmark(frames) {
        Ok(r) => {
            println!(
                "\ncamera summary ({} x {}, {} colliders, {frames} frames, {} threads):",
                r.width, r.height, r.colliders, r.threads
            );
            println!(
                "  depth frame, one thread: {:.3} ms",
                r.render_one_thread_ms
            );
            println!(
                "  depth frame, all cores:  {:.3} ms (one thread / all cores = {:.2})",
                r.render_all_cores_ms, r.speedup
            );
            println!(
                "  perception:              {:.3} ms ({})",
                r.perception_ms, r.perception_status
            );
            println!(
                "  frame + perception:      {:.3} ms",
                r.frame_and_perception_ms
            );
            println!(
                "  perception, mug alone:   {:.3} ms ({})",
                r.perception_single_object_ms, r.perception_single_object_status
            );
            println!(
                "  Otsu: hand-written masked {:.1} us, imageproc otsu_level {:.1} us",
                r.otsu_hand_us, r.otsu_imageproc_us
            );
        }
        Err(e) => eprintln!("camera summary failed: {e}"),
    }
}
