//! Mesh import figures for docs/benchmarks.md.
//!
//! ```sh
//! # Cold- and warm-cache load + repair + decompose of 100 generated meshes of ~500 triangles
//! # (OBJ, STL and PLY in turn, two thirds of them with export defects), written to DIR:
//! cargo run --release -p grasp-tools --example mesh_import_bench -- folder 100 DIR
//! # V-HACD on a soup of N large triangles, as it ran before the budget (exact hulls at
//! # resolution 64, unbounded) and as it runs now (the default budget); one per process, so
//! # that the peak resident memory printed is that run's:
//! cargo run --release -p grasp-tools --example mesh_import_bench -- soup 10000 unbounded
//! cargo run --release -p grasp-tools --example mesh_import_bench -- soup 10000 default
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use grasp_core::objects::{
    decompose_within, estimate_cost, DecompositionBudget, DecompositionCache, LoadOptions,
    Material, ObjectGeometry, ObjectSpec, RepairReport, TriangleMesh, VhacdParams,
};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Peak resident memory of this process so far, MB (Linux; 0 elsewhere).
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

/// A lumpy closed blob of 480 triangles: a 16 x 16 UV sphere with random radial bumps and a
/// random stretch.
fn blob(rng: &mut ChaCha8Rng) -> TriangleMesh {
    let radius = rng.random_range(0.02..0.04);
    let mut mesh = TriangleMesh::uv_sphere(radius, 16, 16);
    let bumps: Vec<(Vector3<f64>, f64)> = (0..4)
        .map(|_| {
            let d = Vector3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            )
            .normalize();
            (d, rng.random_range(-0.35..0.35))
        })
        .collect();
    let stretch = Vector3::new(
        rng.random_range(0.7..1.4),
        rng.random_range(0.7..1.4),
        rng.random_range(0.7..1.4),
    );
    for v in &mut mesh.vertices {
        let u = v.coords / radius;
        let mut f = 1.0;
        for (d, a) in &bumps {
            f += a * (-(4.0 * (1.0 - u.dot(d))).powi(2)).exp();
        }
        v.coords = (v.coords * f).component_mul(&stretch);
    }
    mesh
}

/// Defects exporters leave, one kind per mesh in turn: none, the winding of a patch
/// reversed, a missing pair of triangles (a small hole).
fn with_defect(mut mesh: TriangleMesh, k: usize) -> TriangleMesh {
    match k % 3 {
        1 => {
            for t in mesh.triangles.iter_mut().skip(40).take(30) {
                t.swap(1, 2);
            }
        }
        2 => {
            mesh.triangles.drain(200..202);
        }
        _ => {}
    }
    mesh
}

fn write_folder(n: usize, dir: &Path) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).expect("create the mesh folder");
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    (0..n)
        .map(|i| {
            let mesh = with_defect(blob(&mut rng), i / 3);
            let (ext, bytes) = match i % 3 {
                0 => ("obj", mesh.to_obj_string().into_bytes()),
                1 => ("stl", mesh.to_binary_stl()),
                _ => ("ply", mesh.to_binary_ply(false)),
            };
            let path = dir.join(format!("blob_{i:03}.{ext}"));
            std::fs::write(&path, bytes).expect("write a mesh");
            path
        })
        .collect()
}

fn add(total: &mut RepairReport, r: &RepairReport) {
    total.welded_vertices += r.welded_vertices;
    total.dropped_degenerate += r.dropped_degenerate;
    total.dropped_duplicate += r.dropped_duplicate;
    total.flipped += r.flipped;
    total.holes += r.holes;
    total.filled_holes += r.filled_holes;
}

fn folder(n: usize, dir: &Path) {
    let files = write_folder(n, dir);
    let cache = DecompositionCache::new(dir.join(".vhacd-cache"));
    let _ = std::fs::remove_dir_all(cache.dir());
    let params = VhacdParams::default();
    for pass in ["cold", "warm"] {
        let mut times = Vec::with_capacity(files.len());
        let mut total = RepairReport::default();
        let mut triangles = 0;
        let mut repaired = 0;
        let started = Instant::now();
        for f in &files {
            let t = Instant::now();
            let (spec, report) = ObjectSpec::from_mesh_file_with_repairs(
                f,
                &LoadOptions::default(),
                Material::plastic(),
                params.clone(),
            )
            .unwrap_or_else(|e| panic!("{e}"));
            if let ObjectGeometry::Mesh { mesh, .. } = &spec.geometry {
                triangles += mesh.triangles.len();
            }
            spec.build(Some(&cache)).unwrap_or_else(|e| panic!("{e}"));
            times.push(t.elapsed().as_secs_f64());
            repaired += usize::from(!report.is_unchanged());
            add(&mut total, &report);
        }
        let wall = started.elapsed().as_secs_f64();
        times.sort_by(f64::total_cmp);
        println!(
            "{pass}: {} meshes ({:.0} triangles each on average, {repaired} repaired): \
             {wall:.2} s in all, {:.1} ms per mesh (median {:.1} ms, slowest {:.1} ms); \
             repairs: {}",
            files.len(),
            triangles as f64 / files.len() as f64,
            1e3 * wall / files.len() as f64,
            1e3 * times[times.len() / 2],
            1e3 * times[times.len() - 1],
            total.describe().join(", ")
        );
    }
}

fn soup(n: usize, mode: &str) {
    let mesh = TriangleMesh::random_triangle_soup(n, 0.1, 1);
    let params = VhacdParams::default();
    let budget = match mode {
        "unbounded" => DecompositionBudget {
            max_seconds: 86_400.0,
            max_memory_mb: 1_048_576.0,
        },
        _ => DecompositionBudget::default(),
    };
    let estimate = estimate_cost(&mesh, &params);
    let before = peak_rss_mb();
    let t = Instant::now();
    let d =
        decompose_within("soup", &mesh, &params, &budget, None).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "soup of {n} triangles, {mode} budget: {:.2} s, peak RSS {:.0} MB (before V-HACD \
         {before:.0} MB), {} hulls, resolution {} exact hulls {}; estimate of the full run \
         {:.0} MB / {:.1} s; {}",
        t.elapsed().as_secs_f64(),
        peak_rss_mb(),
        d.hulls.len(),
        d.params.resolution,
        d.params.exact_hulls,
        estimate.memory_mb,
        estimate.seconds,
        d.fallback.map_or("no fallback".to_string(), |f| f.note)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: mesh_import_bench folder N DIR | soup N unbounded|default";
    match args.get(1).map(String::as_str) {
        Some("folder") => match (args.get(2).and_then(|s| s.parse().ok()), args.get(3)) {
            (Some(n), Some(dir)) => folder(n, Path::new(dir)),
            _ => eprintln!("{usage}"),
        },
        Some("soup") => match args.get(2).and_then(|s| s.parse().ok()) {
            Some(n) => soup(n, args.get(3).map_or("default", String::as_str)),
            None => eprintln!("{usage}"),
        },
        _ => eprintln!("{usage}"),
    }
}
