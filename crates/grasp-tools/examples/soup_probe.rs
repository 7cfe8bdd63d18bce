use grasp_core::objects::{
    decompose_within, estimate_cost, DecompositionBudget, TriangleMesh, VhacdParams, VoxelFill,
};
use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use std::time::Instant;

fn hwm_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    for l in s.lines() {
        if l.starts_with("VmHWM:") {
            let kb: f64 = l.split_whitespace().nth(1).unwrap().parse().unwrap();
            return kb / 1024.0;
        }
    }
    0.0
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = args[1].as_str();
    let n: usize = args[2].parse().unwrap();
    let fill = args.get(3).map(|s| s.as_str()).unwrap_or("flood");
    let exact = args.get(4).map(|s| s == "exact").unwrap_or(true);
    let res: u32 = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(64);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mesh = match kind {
        "soup" => {
            let mut v = Vec::new();
            let mut t = Vec::new();
            for i in 0..n {
                for _ in 0..3 {
                    v.push(Point3::new(
                        rng.random::<f64>() * 0.1,
                        rng.random::<f64>() * 0.1,
                        rng.random::<f64>() * 0.1,
                    ));
                }
                t.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
            }
            TriangleMesh {
                vertices: v,
                triangles: t,
            }
        }
        "small" => {
            let mut v = Vec::new();
            let mut t = Vec::new();
            for i in 0..n {
                let c = Point3::new(
                    rng.random::<f64>() * 0.1,
                    rng.random::<f64>() * 0.1,
                    rng.random::<f64>() * 0.1,
                );
                for _ in 0..3 {
                    v.push(
                        c + nalgebra::Vector3::new(
                            rng.random::<f64>() - 0.5,
                            rng.random::<f64>() - 0.5,
                            rng.random::<f64>() - 0.5,
                        ) * 0.01,
                    );
                }
                t.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
            }
            TriangleMesh {
                vertices: v,
                triangles: t,
            }
        }
        "cube" => TriangleMesh::cuboid(nalgebra::Vector3::new(0.1, 0.1, 0.1)),
        "bowl" => {
            let s = grasp_core::objects::builtin_objects()
                .into_iter()
                .find(|s| s.name == "bowl")
                .unwrap();
            match s.geometry {
                grasp_core::objects::ObjectGeometry::Mesh { mesh, .. } => mesh,
                _ => unreachable!(),
            }
        }
        _ => {
            let seg = ((n / 2) as f64).sqrt() as usize;
            TriangleMesh::uv_sphere(0.05, seg, seg)
        }
    };
    let p = VhacdParams {
        resolution: res,
        exact_hulls: exact,
        fill: match fill {
            "surface" => VoxelFill::SurfaceOnly,
            _ => VoxelFill::FloodFill,
        },
        ..VhacdParams::default()
    };
    let e = estimate_cost(&mesh, &p);
    println!("estimate: {e:?}");
    let budget = DecompositionBudget {
        max_seconds: 3000.0,
        max_memory_mb: 100000.0,
    };
    let t0 = Instant::now();
    let r = decompose_within("x", &mesh, &p, &budget, None);
    println!(
        "{kind} n={} fill={fill} exact={exact} res={res}: {:.2} s, peak {:.0} MB, {:?}",
        mesh.triangles.len(),
        t0.elapsed().as_secs_f64(),
        hwm_mb(),
        r.map(|d| d.hulls.len()).map_err(|e| e.to_string())
    );
}
