//! Objects: primitive and mesh mass properties against closed forms, OBJ/STL round trips,
//! hostile mesh files, V-HACD on concave meshes, the decomposition cache and the built-in set.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::time::Instant;

use grasp_core::objects::builtin::{LOW_HEIGHT, MAX_GRASP_WIDTH, MAX_MASS};
use grasp_core::objects::*;
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "support/fifo.rs"]
mod fifo;
use fifo::{mkfifo, within_deadline};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write test file");
    p
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// A closed prism over a counter-clockwise polygon that is star-shaped from vertex `apex`.
fn extrude(polygon: &[(f64, f64)], apex: usize, height: f64) -> TriangleMesh {
    let n = polygon.len() as u32;
    let mut vertices = Vec::new();
    for z in [0.0, height] {
        vertices.extend(polygon.iter().map(|&(x, y)| Point3::new(x, y, z)));
    }
    let mut triangles = Vec::new();
    let a = apex as u32;
    for k in 0..n {
        let (i, j) = ((a + k) % n, (a + k + 1) % n);
        if i != a && j != a {
            triangles.push([a, j, i]); // bottom faces down
            triangles.push([a + n, i + n, j + n]); // top faces up
        }
        let (p, q) = (k, (k + 1) % n);
        triangles.push([p, q, q + n]);
        triangles.push([p, q + n, p + n]);
    }
    TriangleMesh {
        vertices,
        triangles,
    }
}

fn l_shape() -> TriangleMesh {
    let s = 0.04;
    let poly = [
        (0.0, 0.0),
        (2.0 * s, 0.0),
        (2.0 * s, s),
        (s, s),
        (s, 2.0 * s),
        (0.0, 2.0 * s),
    ];
    extrude(&poly, 3, 0.03)
}

fn coarse() -> VhacdParams {
    VhacdParams {
        resolution: 32,
        concavity: 0.01,
        max_convex_hulls: 16,
        ..VhacdParams::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Closed forms

#[test]
fn primitive_mass_properties_match_closed_forms() {
    let rho = 700.0;
    let b = Primitive::cuboid(0.04, 0.06, 0.08).unwrap();
    let mp = b.unit_mass_properties().scaled(rho);
    let m = rho * 0.04 * 0.06 * 0.08;
    assert!(rel(mp.mass, m) < 1e-14);
    assert!(
        rel(
            mp.inertia[(2, 2)],
            m * (0.04f64.powi(2) + 0.06f64.powi(2)) / 12.0
        ) < 1e-13
    );

    let c = Primitive::cylinder(0.03, 0.1)
        .unwrap()
        .unit_mass_properties();
    assert!(rel(c.mass, PI * 0.0009 * 0.1) < 1e-14);
    assert!(rel(c.inertia[(0, 0)], c.mass * (3.0 * 0.0009 + 0.01) / 12.0) < 1e-13);

    let s = Primitive::sphere(0.05).unwrap().unit_mass_properties();
    assert!(rel(s.inertia[(0, 0)], 0.4 * s.mass * 0.0025) < 1e-13);

    // Capsule = cylinder + sphere split in two hemispheres moved to the ends.
    let (r, len) = (0.02, 0.06);
    let k = Primitive::capsule(r, len).unwrap().unit_mass_properties();
    let cyl = Primitive::cylinder(r, len).unwrap().unit_mass_properties();
    let sph = Primitive::sphere(r).unwrap().unit_mass_properties();
    assert!(rel(k.mass, cyl.mass + sph.mass) < 1e-14);
    assert!(rel(k.inertia[(2, 2)], cyl.inertia[(2, 2)] + sph.inertia[(2, 2)]) < 1e-13);
    let hemi_com = len / 2.0 + 3.0 * r / 8.0;
    let hemi_own = 83.0 / 320.0 * (sph.mass / 2.0) * r * r;
    let side = cyl.inertia[(0, 0)] + 2.0 * (hemi_own + sph.mass / 2.0 * hemi_com * hemi_com);
    assert!(rel(k.inertia[(0, 0)], side) < 1e-13);
}

#[test]
fn tessellated_box_and_sphere_match_analytic_volume_and_inertia() {
    let size = Vector3::new(0.05, 0.07, 0.11);
    let mut mesh = TriangleMesh::cuboid(size);
    mesh.translate(Vector3::new(0.3, -0.2, 0.1));
    assert!(mesh.is_watertight());
    let exact = Primitive::cuboid(size.x, size.y, size.z)
        .unwrap()
        .unit_mass_properties();
    let mp = mesh.unit_mass_properties();
    assert!(rel(mesh.signed_volume(), exact.mass) < 1e-12);
    assert!((mp.center_of_mass - Point3::new(0.3, -0.2, 0.1)).norm() < 1e-15);
    assert!((mp.inertia - exact.inertia).abs().max() < 1e-12 * exact.inertia.max());

    let r = 0.04;
    let sphere = Primitive::sphere(r).unwrap().unit_mass_properties();
    let mut last_err = f64::INFINITY;
    for (seg, rings) in [(16, 8), (64, 32), (256, 128)] {
        let m = TriangleMesh::uv_sphere(r, seg, rings);
        assert!(m.is_watertight(), "{:?}", m.topology());
        let err = rel(m.signed_volume(), sphere.mass);
        assert!(err < last_err, "error shrinks with resolution");
        last_err = err;
        let mp = m.unit_mass_properties();
        let ierr = rel(mp.inertia[(0, 0)], sphere.inertia[(0, 0)]);
        assert!(ierr < 4.0 * err + 1e-12, "inertia {ierr} vs volume {err}");
    }
    assert!(last_err < 5e-4, "256 x 128 sphere volume error {last_err}");
}

// ---------------------------------------------------------------------------------------------
// Round trips

#[test]
fn obj_and_stl_round_trips_through_files() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = TriangleMesh::uv_sphere(0.03, 24, 12);
    let volume = mesh.signed_volume();
    let opts = LoadOptions::default();

    let obj = write(dir.path(), "sphere.obj", mesh.to_obj_string().as_bytes());
    let back = load_mesh(&obj, &opts).unwrap();
    assert_eq!(back.vertices.len(), mesh.vertices.len());
    assert_eq!(back.triangles.len(), mesh.triangles.len());
    assert!(back.is_watertight());
    assert!(rel(back.signed_volume(), volume) < 1e-14);

    let stl = write(dir.path(), "SPHERE.STL", &mesh.to_binary_stl());
    let back = load_mesh(&stl, &opts).unwrap();
    assert_eq!(back.vertices.len(), mesh.vertices.len(), "welded");
    assert!(back.is_watertight());
    assert!(rel(back.signed_volume(), volume) < 1e-6, "f32 storage");

    // ASCII STL written by hand, in millimetres, read with a unit scale.
    let cube = TriangleMesh::cuboid(Vector3::new(20.0, 10.0, 5.0));
    let mut text = String::from("solid cube\n");
    for t in &cube.triangles {
        text.push_str("  facet normal 0 0 0\n    outer loop\n");
        for &i in t {
            let v = cube.vertices[i as usize];
            text.push_str(&format!("      vertex {} {} {}\n", v.x, v.y, v.z));
        }
        text.push_str("    endloop\n  endfacet\n");
    }
    text.push_str("endsolid cube\n");
    let ascii = write(dir.path(), "cube_mm.stl", text.as_bytes());
    let mm = LoadOptions {
        unit_scale: 0.001,
        ..LoadOptions::default()
    };
    let back = load_mesh(&ascii, &mm).unwrap();
    assert_eq!(back.vertices.len(), 8);
    assert!(rel(back.signed_volume(), 1e-6) < 1e-12);

    // Quads and an inside-out OBJ are triangulated and re-oriented.
    let quads = "v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0.1 0.1 0.1\nv 0 0.1 0.1\n\
                 f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n";
    let q = write(dir.path(), "inside_out.obj", quads.as_bytes());
    let back = load_mesh(&q, &opts).unwrap();
    assert_eq!(back.triangles.len(), 12);
    assert!(
        rel(back.signed_volume(), 1e-3) < 1e-12,
        "{}",
        back.signed_volume()
    );
}

// ---------------------------------------------------------------------------------------------
// Hostile input

fn load_err(dir: &Path, name: &str, bytes: &[u8], opts: &LoadOptions) -> MeshError {
    let p = write(dir, name, bytes);
    match load_mesh(&p, opts) {
        Ok(m) => panic!("{name} loaded ({} triangles)", m.triangles.len()),
        Err(e) => {
            assert!(e.to_string().contains(name), "message names the file: {e}");
            e
        }
    }
}

#[test]
fn hostile_files_give_typed_errors_naming_file_line_or_triangle() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let opts = LoadOptions::default();
    // The defects a repair mends are refused by name when it is off.
    let strict = LoadOptions {
        repair: false,
        ..LoadOptions::default()
    };
    let tri = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n";

    assert!(matches!(
        load_err(d, "empty.obj", b"", &opts),
        MeshError::Empty { .. }
    ));
    assert!(matches!(
        load_err(d, "empty.stl", b"", &opts),
        MeshError::Empty { .. }
    ));
    assert!(matches!(
        load_err(d, "comments.obj", b"# nothing\nv 0 0 0\n", &opts),
        MeshError::Empty { .. }
    ));

    let e = load_err(
        d,
        "nan.obj",
        format!("{tri}v nan 0 1\nf 1 2 3\n").as_bytes(),
        &opts,
    );
    assert!(
        matches!(e, MeshError::NonFiniteVertex { line: Some(4), .. }),
        "{e}"
    );
    assert!(e.to_string().contains("line 4"), "{e}");
    let e = load_err(
        d,
        "inf.obj",
        format!("v 0 0 inf\n{tri}f 2 3 4\n").as_bytes(),
        &opts,
    );
    assert!(
        matches!(e, MeshError::NonFiniteVertex { line: Some(1), .. }),
        "{e}"
    );
    // 1e39 is finite in f64, so it passes the scan but the size check catches it.
    let e = load_err(
        d,
        "huge_coord.obj",
        format!("{tri}v 1e300 0 0\nf 1 2 4\n").as_bytes(),
        &opts,
    );
    assert!(matches!(e, MeshError::AbsurdSize { .. }), "{e}");

    let e = load_err(
        d,
        "badface.obj",
        format!("{tri}f 1 2 9\n").as_bytes(),
        &opts,
    );
    assert!(matches!(e, MeshError::Parse { line: Some(4), .. }), "{e}");
    let e = load_err(
        d,
        "zeroface.obj",
        format!("{tri}f 0 1 2\n").as_bytes(),
        &opts,
    );
    assert!(matches!(e, MeshError::Parse { line: Some(4), .. }), "{e}");
    let e = load_err(
        d,
        "garbage.obj",
        format!("{tri}v 1 two 3\nf 1 2 3\n").as_bytes(),
        &opts,
    );
    assert!(matches!(e, MeshError::Parse { line: Some(4), .. }), "{e}");
    assert!(e.to_string().contains("line 4"), "{e}");

    let e = load_err(
        d,
        "degenerate.obj",
        format!("{tri}v 0.2 0 0\nf 1 2 3\nf 1 2 4\n").as_bytes(),
        &strict,
    );
    assert!(
        matches!(e, MeshError::DegenerateTriangle { triangle: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("triangle 1"), "{e}");
    let lenient = LoadOptions {
        drop_degenerate: true,
        ..strict.clone()
    };
    let p = write(
        d,
        "degenerate2.obj",
        format!("{tri}v 0.2 0 0\nf 1 2 3\nf 1 2 4\n").as_bytes(),
    );
    assert_eq!(load_mesh(&p, &lenient).unwrap().triangles.len(), 1);

    let fan = format!("{tri}v 0 0 0.1\nv 0 0 -0.1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n");
    let e = load_err(d, "fan.obj", fan.as_bytes(), &strict);
    assert!(
        matches!(e, MeshError::NonManifoldEdge { triangle: 2, .. }),
        "{e}"
    );

    let watertight = LoadOptions {
        require_watertight: true,
        ..strict.clone()
    };
    let e = load_err(
        d,
        "open.obj",
        format!("{tri}f 1 2 3\n").as_bytes(),
        &watertight,
    );
    assert!(
        matches!(e, MeshError::NotWatertight { open_edges: 3, .. }),
        "{e}"
    );

    // A 100 mm cube exported in millimetres and read as metres.
    let big = TriangleMesh::cuboid(Vector3::new(100.0, 100.0, 100.0)).to_obj_string();
    let e = load_err(d, "millimetres.obj", big.as_bytes(), &opts);
    assert!(matches!(e, MeshError::AbsurdSize { .. }), "{e}");
    assert!(e.to_string().contains("unit scale"), "{e}");
    let tiny = LoadOptions {
        unit_scale: 1e-6,
        ..LoadOptions::default()
    };
    let e = load_err(
        d,
        "micro.obj",
        TriangleMesh::cuboid(Vector3::repeat(0.1))
            .to_obj_string()
            .as_bytes(),
        &tiny,
    );
    assert!(matches!(e, MeshError::AbsurdSize { .. }), "{e}");
    let zero_scale = LoadOptions {
        unit_scale: 0.0,
        ..LoadOptions::default()
    };
    let e = load_err(d, "scale.obj", big.as_bytes(), &zero_scale);
    assert!(matches!(e, MeshError::InvalidScale { .. }), "{e}");

    // Caps.
    let cube = TriangleMesh::cuboid(Vector3::repeat(0.05));
    let small = LoadOptions {
        max_file_bytes: 64,
        ..LoadOptions::default()
    };
    let e = load_err(d, "toolarge.obj", cube.to_obj_string().as_bytes(), &small);
    assert!(
        matches!(e, MeshError::FileTooLarge { limit: 64, .. }),
        "{e}"
    );
    let few = LoadOptions {
        max_vertices: 5,
        max_triangles: 10,
        ..LoadOptions::default()
    };
    let e = load_err(d, "manyverts.obj", cube.to_obj_string().as_bytes(), &few);
    assert!(
        matches!(e, MeshError::TooManyVertices { limit: 5, .. }),
        "{e}"
    );
    let e = load_err(d, "manyverts.stl", &cube.to_binary_stl(), &few);
    assert!(
        matches!(e, MeshError::TooManyTriangles { limit: 10, .. }),
        "{e}"
    );

    // Binary STL headers that lie.
    let mut liar = cube.to_binary_stl();
    liar[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = load_err(d, "liar.stl", &liar, &opts);
    assert!(matches!(e, MeshError::TooManyTriangles { .. }), "{e}");
    let mut short = cube.to_binary_stl();
    short.truncate(84 + 50 * 7 + 20);
    let e = load_err(d, "truncated.stl", &short, &opts);
    assert!(
        matches!(e, MeshError::Truncated { triangles: 12, .. }),
        "{e}"
    );
    let e = load_err(d, "stub.stl", b"\x01\x02\x03", &opts);
    assert!(matches!(e, MeshError::Truncated { .. }), "{e}");

    // NaN in a binary STL is located by triangle.
    let mut nan = cube.to_binary_stl();
    let off = 84 + 50 * 5 + 12 + 4;
    nan[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = load_err(d, "nan.stl", &nan, &opts);
    assert!(
        matches!(
            e,
            MeshError::NonFiniteVertex {
                triangle: Some(5),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("triangle 5"), "{e}");

    // Broken ASCII STL.
    let e = load_err(
        d,
        "broken_ascii.stl",
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n",
        &opts,
    );
    assert!(matches!(e, MeshError::Parse { .. }), "{e}");

    let e = load_err(d, "mesh.3ds", b"3DS", &opts);
    assert!(matches!(e, MeshError::UnsupportedFormat { .. }), "{e}");
    assert!(
        e.to_string().ends_with("(expected .obj, .stl or .ply)"),
        "{e}"
    );
    let missing = d.join("missing.obj");
    assert!(matches!(
        load_mesh(&missing, &opts),
        Err(MeshError::Io { .. })
    ));
}

#[test]
fn random_and_mutated_files_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cube = TriangleMesh::uv_sphere(0.03, 8, 4);
    let seeds: [(&str, Vec<u8>); 2] = [
        ("m.obj", cube.to_obj_string().into_bytes()),
        ("m.stl", cube.to_binary_stl()),
    ];
    let mut outcomes = [0usize; 2];
    for round in 0..300 {
        for (name, base) in &seeds {
            let mut bytes = base.clone();
            match round % 3 {
                0 => bytes.truncate(rng.random_range(0..bytes.len())),
                1 => {
                    for _ in 0..8 {
                        let i = rng.random_range(0..bytes.len());
                        bytes[i] = rng.random();
                    }
                }
                _ => {
                    let n = rng.random_range(0..400);
                    bytes = (0..n).map(|_| rng.random()).collect();
                }
            }
            let p = write(dir.path(), name, &bytes);
            let r = std::panic::catch_unwind(|| load_mesh(&p, &LoadOptions::default()));
            let r = r.unwrap_or_else(|_| panic!("{name} round {round} panicked"));
            outcomes[usize::from(r.is_err())] += 1;
        }
    }
    assert!(
        outcomes[1] > 0,
        "some inputs must be rejected: {outcomes:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Decomposition and cache

#[test]
fn vhacd_splits_an_l_shape_and_a_hollow_bowl() {
    let l = l_shape();
    assert!(l.is_watertight(), "{:?}", l.topology());
    let t = Instant::now();
    let d = decompose("l_shape", &l, &coarse()).unwrap();
    let l_time = t.elapsed();
    assert!(d.hulls.len() >= 2, "{} hulls", d.hulls.len());
    assert!(d.volume_error < 0.10, "volume error {}", d.volume_error);
    println!(
        "L-shape: {} hulls, volume error {:.4}, {:.1} ms",
        d.hulls.len(),
        d.volume_error,
        l_time.as_secs_f64() * 1e3
    );

    let bowl = builtin_objects()
        .into_iter()
        .find(|s| s.name == "bowl")
        .unwrap();
    let ObjectGeometry::Mesh { mesh, params } = &bowl.geometry else {
        panic!("bowl is a mesh object");
    };
    assert!(mesh.is_watertight(), "{:?}", mesh.topology());
    let t = Instant::now();
    let d = decompose("bowl", mesh, params).unwrap();
    let bowl_time = t.elapsed();
    println!(
        "bowl: {} hulls, volume error {:.4}, {:.1} ms (resolution {})",
        d.hulls.len(),
        d.volume_error,
        bowl_time.as_secs_f64() * 1e3,
        params.resolution
    );
    assert!(d.hulls.len() >= 4, "{} hulls", d.hulls.len());
    assert!(d.volume_error < 0.5, "volume error {}", d.volume_error);
    // The cavity stays empty: a single hull would be the filled bowl.
    let filled = ConvexHull::from_points(&mesh.vertices).unwrap().volume();
    println!(
        "bowl: filled hull {filled:.3e} m^3, wall {:.3e}, pieces {:.3e}",
        d.mesh_volume, d.hull_volume
    );
    assert!(d.hull_volume < 0.5 * filled, "pieces fill the cavity");
}

#[test]
fn cache_hits_identically_and_recomputes_corrupted_entries() {
    let dir = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::new(dir.path().join("vhacd"));
    let mesh = l_shape();
    let params = coarse();

    let (first, o1) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert_eq!(o1, CacheOutcome::Miss);
    let t = Instant::now();
    let (second, o2) = cache.get_or_compute("l", &mesh, &params).unwrap();
    let hit_time = t.elapsed();
    assert_eq!(o2, CacheOutcome::Hit);
    assert_eq!(first, second, "bit-identical hulls from the cache");
    println!("cache hit: {:.2} ms", hit_time.as_secs_f64() * 1e3);

    let path = cache.entry_path(&DecompositionCache::key(&mesh, &params));
    let good = std::fs::read(&path).unwrap();

    // Truncated file.
    std::fs::write(&path, &good[..good.len() / 2]).unwrap();
    let (third, o3) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert!(
        matches!(o3, CacheOutcome::Recomputed(ref r) if r.contains("parse")),
        "{o3:?}"
    );
    assert_eq!(third, first);
    assert_eq!(std::fs::read(&path).unwrap(), good, "entry rewritten");

    // Valid JSON with a tampered coordinate: the digest catches it.
    let text = String::from_utf8(good.clone()).unwrap();
    let at = text.find("\"vertices\":[[").unwrap() + 13;
    let mut tampered = text.clone();
    let digit = if &text[at..at + 1] == "1" { "2" } else { "1" };
    tampered.replace_range(at..at + 1, digit);
    std::fs::write(&path, tampered).unwrap();
    let (fourth, o4) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert!(
        matches!(o4, CacheOutcome::Recomputed(ref r) if r.contains("digest")),
        "{o4:?}"
    );
    assert_eq!(fourth, first);

    // Another parameter set is another entry.
    let other = VhacdParams {
        concavity: 0.05,
        ..params.clone()
    };
    let (_, o5) = cache.get_or_compute("l", &mesh, &other).unwrap();
    assert_eq!(o5, CacheOutcome::Miss);
    let leftovers: Vec<_> = std::fs::read_dir(cache.dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "no temp files left behind");

    // Invalid parameters never reach V-HACD or the disk.
    let bad = VhacdParams {
        resolution: 2,
        ..params
    };
    assert!(matches!(
        cache.get_or_compute("l", &mesh, &bad),
        Err(DecompositionError::InvalidParameter {
            name: "resolution",
            ..
        })
    ));
}

// ---------------------------------------------------------------------------------------------
// Built-in set

#[test]
fn all_builtins_build_fit_the_envelope_and_are_unique() {
    let dir = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::new(dir.path());
    let specs = builtin_objects();
    assert_eq!(specs.len(), 24);
    let mut names = std::collections::HashSet::new();
    let mut low = 0;
    println!("| # | name | family | size x × y × z (m) | mass (kg) | pieces |");
    for (i, s) in specs.iter().enumerate() {
        assert!(names.insert(s.name.clone()), "duplicate name {}", s.name);
        let m = s
            .build(Some(&cache))
            .unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let e = m.aabb.extents();
        println!(
            "| {} | {} | {} | {:.3} × {:.3} × {:.3} | {:.3} | {} |",
            i + 1,
            m.name,
            m.family.tag(),
            e.x,
            e.y,
            e.z,
            m.mass_properties.mass,
            m.pieces.len()
        );
        assert!(
            m.mass_properties.mass > 0.0 && m.mass_properties.mass <= MAX_MASS,
            "{}",
            s.name
        );
        assert!(
            m.mass_properties.is_physical(),
            "{}: {:?}",
            s.name,
            m.mass_properties
        );
        assert!(
            m.grasp_width() <= MAX_GRASP_WIDTH,
            "{}: {}",
            s.name,
            m.grasp_width()
        );
        m.check_envelope().unwrap();
        assert!(m.aabb.min.z.abs() < 1e-12, "{} rests on z = 0", s.name);
        assert!(m.aabb.center().x.abs() < 1e-12 && m.aabb.center().y.abs() < 1e-12);
        // The centre of mass lies inside the bounding box, above the table.
        let c = m.mass_properties.center_of_mass;
        assert!(c.z > 0.0 && c.z < m.aabb.max.z, "{}", s.name);
        let density = m.material.density;
        assert!(
            (50.0..=3000.0).contains(&density),
            "{}: density {density}",
            s.name
        );
        if let Some(d) = &m.decomposition {
            assert_eq!(d.cache, Some(CacheOutcome::Miss));
        }
        if m.is_low() {
            low += 1;
        }
    }
    assert!(low >= 4, "only {low} low objects (<= {LOW_HEIGHT} m)");
    assert_eq!(
        specs
            .iter()
            .filter(|s| s.family == Family::Primitive)
            .count(),
        10
    );
    // A second build of the bowl comes from the cache.
    let bowl = specs.iter().find(|s| s.name == "bowl").unwrap();
    let again = bowl.build(Some(&cache)).unwrap();
    assert_eq!(again.decomposition.unwrap().cache, Some(CacheOutcome::Hit));
}

#[test]
fn imported_mesh_objects_take_mass_from_density() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "l_part.obj",
        l_shape().to_obj_string().as_bytes(),
    );
    let spec = ObjectSpec::from_mesh_file(&p, &LoadOptions::default(), Material::wood(), coarse())
        .unwrap();
    assert_eq!(spec.name, "l_part");
    let model = spec.build(None).unwrap();
    let exact = 3.0 * 0.04 * 0.04 * 0.03 * 700.0;
    assert!(
        rel(model.mass_properties.mass, exact) < 0.10,
        "{}",
        model.mass_properties.mass
    );
    assert!(model.decomposition.unwrap().pieces >= 2);
}

// ---------------------------------------------------------------------------------------------
// Special files, lying headers, misnamed files

#[test]
fn fifos_directories_and_devices_are_refused_at_once_naming_the_kind() {
    let dir = tempfile::tempdir().unwrap();
    let opts = LoadOptions::default();
    for name in ["p.obj", "p.stl"] {
        let fifo = dir.path().join(name);
        mkfifo(&fifo);
        let (path, o) = (fifo.clone(), opts.clone());
        let e = within_deadline(
            &format!("loading the FIFO {name}"),
            Some(&fifo),
            move || load_mesh(&path, &o).map(|m| m.triangles.len()),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{}: not a regular file (a FIFO)", fifo.display())
        );
    }
    let folder = dir.path().join("folder.obj");
    std::fs::create_dir(&folder).unwrap();
    let e = load_mesh(&folder, &opts).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("folder.obj: not a regular file (a directory)"),
        "{e}"
    );
    let zero = dir.path().join("z.stl");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let e = within_deadline("loading a link to /dev/zero", None, move || {
        load_mesh(&zero, &LoadOptions::default()).map(|m| m.triangles.len())
    })
    .unwrap_err();
    assert!(
        e.to_string()
            .ends_with("z.stl: not a regular file (a character device)"),
        "{e}"
    );
}

#[test]
fn a_fifo_in_the_decomposition_cache_is_replaced_not_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::new(dir.path().join("vhacd"));
    std::fs::create_dir_all(cache.dir()).unwrap();
    let (mesh, params) = (l_shape(), coarse());
    let entry = cache.entry_path(&DecompositionCache::key(&mesh, &params));
    mkfifo(&entry);
    let (c, m, p) = (cache.clone(), mesh.clone(), params.clone());
    let (_, outcome) = within_deadline("a cache lookup over a FIFO", Some(&entry), move || {
        c.get_or_compute("l", &m, &p)
    })
    .unwrap();
    assert!(
        matches!(outcome, CacheOutcome::Recomputed(ref why) if why.contains("not a regular file (a FIFO)")),
        "{outcome:?}"
    );
    assert!(
        std::fs::metadata(&entry).unwrap().is_file(),
        "the FIFO was replaced by an entry"
    );
    let (_, again) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert_eq!(again, CacheOutcome::Hit);
}

#[test]
fn binary_stl_whose_header_miscounts_its_triangles_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let opts = LoadOptions::default();
    let cube = TriangleMesh::cuboid(Vector3::repeat(0.05)).to_binary_stl();
    assert_eq!(cube.len(), 84 + 50 * 12);
    for (name, count) in [("under.stl", 2u32), ("over.stl", 13)] {
        let mut bytes = cube.clone();
        bytes[80..84].copy_from_slice(&count.to_le_bytes());
        let e = load_err(dir.path(), name, &bytes, &opts);
        let text = e.to_string();
        assert!(
            text.contains(&format!(
                "header announces {count} triangles ({} bytes)",
                84 + 50 * count
            )) && text.contains("file has 684 bytes"),
            "{text}"
        );
    }
    // Trailing bytes that are not a whole triangle are just as wrong.
    let mut tail = cube.clone();
    tail.extend_from_slice(b"xx");
    let e = load_err(dir.path(), "tail.stl", &tail, &opts);
    assert!(e.to_string().contains("file has 686 bytes"), "{e}");
}

#[test]
fn obj_text_saved_as_stl_is_refused_as_obj_text() {
    let dir = tempfile::tempdir().unwrap();
    let cube = TriangleMesh::cuboid(Vector3::repeat(0.05)).to_obj_string();
    let e = load_err(
        dir.path(),
        "cube.stl",
        cube.as_bytes(),
        &LoadOptions::default(),
    );
    assert!(matches!(e, MeshError::MisnamedText { .. }), "{e}");
    assert!(
        e.to_string().ends_with(
            "cube.stl: Wavefront OBJ text, not STL (an ASCII STL starts with \"solid\"); \
             rename it to .obj"
        ),
        "{e}"
    );
    let e = load_err(
        dir.path(),
        "notes.stl",
        &b"hello, this is a text file\n".repeat(8),
        &LoadOptions::default(),
    );
    assert!(
        e.to_string()
            .ends_with("notes.stl: text that is not STL (an ASCII STL starts with \"solid\")"),
        "{e}"
    );
}

#[test]
fn huge_and_tiny_floats_in_mesh_errors_print_compactly() {
    let dir = tempfile::tempdir().unwrap();
    let tri = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n";
    let e = load_err(
        dir.path(),
        "far.obj",
        format!("{tri}v 1e300 0 0\nf 1 2 4\n").as_bytes(),
        &LoadOptions::default(),
    );
    assert!(
        e.to_string().ends_with(
            "far.obj: largest extent 1e300 m is outside [0.001, 2] m (check the unit scale)"
        ),
        "{e}"
    );
    let e = load_err(
        dir.path(),
        "scale.obj",
        tri.as_bytes(),
        &LoadOptions {
            unit_scale: -1e-300,
            ..LoadOptions::default()
        },
    );
    assert!(
        e.to_string()
            .ends_with("scale.obj: invalid unit scale -1e-300"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------------
// Meshes as real exports come: repair on load

fn strict() -> LoadOptions {
    LoadOptions {
        repair: false,
        ..LoadOptions::default()
    }
}

/// Prints what the repair of a fixture did (`--nocapture`: the figures of docs/benchmarks.md).
fn show(name: &str, r: &RepairReport) {
    let what = r.describe();
    let what = if what.is_empty() {
        "none".to_string()
    } else {
        what.join(", ")
    };
    println!("repairs of {name}: {what}");
}

/// Loads `p` with the repairs and prints what they did.
fn load_shown(p: &Path, options: &LoadOptions) -> (TriangleMesh, RepairReport) {
    let (m, r) =
        load_mesh_with_repairs(p, options).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    show(&p.file_name().unwrap().to_string_lossy(), &r);
    (m, r)
}

/// Writes `mesh` as OBJ text under `name` and loads it with the repairs.
fn load_repaired(dir: &Path, name: &str, mesh: &TriangleMesh) -> (TriangleMesh, RepairReport) {
    let p = write(dir, name, mesh.to_obj_string().as_bytes());
    load_shown(&p, &LoadOptions::default())
}

/// Every triangle given its own three corners, as exporters that split vertices write it.
fn unshared(mesh: &TriangleMesh) -> TriangleMesh {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for t in &mesh.triangles {
        let base = vertices.len() as u32;
        vertices.extend(t.iter().map(|&i| mesh.vertices[i as usize]));
        triangles.push([base, base + 1, base + 2]);
    }
    TriangleMesh {
        vertices,
        triangles,
    }
}

#[test]
fn inconsistent_winding_is_flipped_where_the_strict_loader_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let cube = TriangleMesh::cuboid(Vector3::repeat(0.05));
    let mut bad = cube.clone();
    bad.triangles[2].swap(0, 1);
    bad.triangles[3].swap(0, 1);
    let p = write(dir.path(), "winding.obj", bad.to_obj_string().as_bytes());
    let e = load_mesh(&p, &strict()).unwrap_err();
    assert!(
        e.to_string()
            .contains("traversed twice in the same direction (inconsistent orientation)"),
        "{e}"
    );
    let (m, r) = load_repaired(dir.path(), "winding.obj", &bad);
    assert_eq!(r.flipped, 2, "{r:?}");
    assert!(r.watertight && m.is_watertight());
    assert!(rel(m.signed_volume(), 1.25e-4) < 1e-12);
    // Most triangles wrong: the part is made consistent, then turned outward as a whole.
    let mut inside_out = bad.clone();
    for t in &mut inside_out.triangles {
        t.swap(1, 2);
    }
    let (m, r) = load_repaired(dir.path(), "inside_out.obj", &inside_out);
    assert_eq!(r.flipped, 10, "{r:?}");
    assert!(rel(m.signed_volume(), 1.25e-4) < 1e-12);
}

#[test]
fn duplicate_vertices_zero_area_and_duplicate_triangles_are_welded_and_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = TriangleMesh::uv_sphere(0.03, 16, 8);
    let mut soup = unshared(&sphere);
    // One corner copied a nanometre away (welded: within 1e-6 of the size); a later copy, so
    // that the earlier one is the one kept.
    let later = (1..soup.vertices.len())
        .rev()
        .find(|&i| soup.vertices[..i].contains(&soup.vertices[i]))
        .unwrap();
    soup.vertices[later].x += 1e-9;
    // Two zero-area triangles: a repeated corner and three collinear points.
    let (a, b) = (soup.vertices[0], soup.vertices[1]);
    let n = soup.vertices.len() as u32;
    soup.vertices
        .push(Point3::from((a.coords + b.coords) / 2.0));
    soup.triangles.push([0, 0, 1]);
    soup.triangles.push([0, 1, n]);
    // The same triangle again, once rotated and once reversed.
    let t = soup.triangles[5];
    soup.triangles.push([t[1], t[2], t[0]]);
    soup.triangles.push([t[0], t[2], t[1]]);
    let (m, r) = load_repaired(dir.path(), "soup.obj", &soup);
    assert_eq!(
        r.welded_vertices,
        3 * sphere.triangles.len() - sphere.vertices.len(),
        "{r:?}"
    );
    assert_eq!(r.dropped_degenerate, 2);
    assert_eq!(r.dropped_duplicate, 2);
    assert_eq!(
        r.unused_vertices, 1,
        "the collinear midpoint is left unused"
    );
    assert_eq!(r.flipped, 0);
    assert!(r.watertight, "{r:?}");
    assert_eq!(m.vertices.len(), sphere.vertices.len());
    assert_eq!(m.triangles.len(), sphere.triangles.len());
    assert!(rel(m.signed_volume(), sphere.signed_volume()) < 1e-12);
    let text = r.describe().join(", ");
    assert!(
        text.starts_with(&format!(
            "welded {} vertices, dropped 1 unused vertex, dropped 2 degenerate triangles, \
             dropped 2 duplicate triangles",
            r.welded_vertices
        )),
        "{text}"
    );
    // The strict loader refuses the same file at its first defect.
    let p = write(dir.path(), "soup2.obj", soup.to_obj_string().as_bytes());
    assert!(matches!(
        load_mesh(&p, &strict()),
        Err(MeshError::DegenerateTriangle { .. })
    ));
}

#[test]
fn a_small_hole_is_closed_and_a_large_one_left_open_but_decomposed() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = TriangleMesh::uv_sphere(0.03, 24, 12);
    // Two neighbouring triangles of one band make a four-edge hole.
    let mut holed = sphere.clone();
    let band = holed.triangles.len() / 2;
    holed.triangles.drain(band..band + 2);
    let (m, r) = load_repaired(dir.path(), "holed.obj", &holed);
    assert_eq!((r.holes, r.filled_holes), (1, 1), "{r:?}");
    assert!(r.added_triangles >= 2);
    assert!(r.watertight && m.is_watertight());
    assert!(rel(m.signed_volume(), sphere.signed_volume()) < 0.01);
    assert!(r.describe().contains(&"1 hole, 1 filled".to_string()));
    // With hole filling off the hole stays, counted.
    let p = write(dir.path(), "holed2.obj", holed.to_obj_string().as_bytes());
    let keep = LoadOptions {
        max_hole_fraction: 0.0,
        ..LoadOptions::default()
    };
    let (_, r) = load_shown(&p, &keep);
    assert_eq!((r.holes, r.filled_holes, r.boundary_edges), (1, 0, 4));

    // A box without its top: the hole is the size of the box, so it is not guessed closed, and
    // the open mesh is decomposed all the same.
    let mut open = TriangleMesh::cuboid(Vector3::new(0.06, 0.05, 0.04));
    open.triangles.retain(|t| t.iter().any(|&i| i & 4 == 0));
    assert_eq!(open.triangles.len(), 10);
    let (m, r) = load_repaired(dir.path(), "open_box.obj", &open);
    assert_eq!(
        (r.holes, r.filled_holes, r.boundary_edges),
        (1, 0, 4),
        "{r:?}"
    );
    assert!(!r.watertight);
    let d = decompose("open_box", &m, &coarse()).unwrap();
    assert!(!d.hulls.is_empty());
}

#[test]
fn disconnected_parts_are_kept_and_each_closed_part_turned_outward() {
    let dir = tempfile::tempdir().unwrap();
    let a = TriangleMesh::cuboid(Vector3::repeat(0.04));
    let mut both = a.clone();
    let offset = both.vertices.len() as u32;
    both.vertices
        .extend(a.vertices.iter().map(|p| p + Vector3::new(0.1, 0.0, 0.0)));
    // The second box inside out.
    both.triangles.extend(
        a.triangles
            .iter()
            .map(|t| [t[0] + offset, t[2] + offset, t[1] + offset]),
    );
    let (m, r) = load_repaired(dir.path(), "two.obj", &both);
    assert_eq!((r.parts, r.closed_parts, r.flipped), (2, 2, 12), "{r:?}");
    assert!(rel(m.signed_volume(), 2.0 * 6.4e-5) < 1e-12);

    // A hollow box: the inner shell faces inward (a cavity) and is left so.
    let mut hollow = TriangleMesh::cuboid(Vector3::repeat(0.06));
    let inner = TriangleMesh::cuboid(Vector3::repeat(0.04));
    let offset = hollow.vertices.len() as u32;
    hollow.vertices.extend(inner.vertices.iter().copied());
    hollow.triangles.extend(
        inner
            .triangles
            .iter()
            .map(|t| [t[0] + offset, t[2] + offset, t[1] + offset]),
    );
    let (m, r) = load_repaired(dir.path(), "hollow.obj", &hollow);
    assert!(r.is_unchanged(), "{r:?}");
    let as_read = load_mesh(&dir.path().join("hollow.obj"), &strict()).unwrap();
    assert!(m == as_read, "a clean hollow mesh comes out as it went in");
    assert!(rel(m.signed_volume(), 2.16e-4 - 6.4e-5) < 1e-12);
    // The same with the cavity wound outward: it is turned inward.
    let mut wrong = hollow.clone();
    for t in &mut wrong.triangles[12..] {
        t.swap(1, 2);
    }
    let p = write(dir.path(), "hollow_wrong.ply", &wrong.to_binary_ply(false));
    let (m, r) = load_shown(&p, &LoadOptions::default());
    assert_eq!(r.flipped, 12, "{r:?}");
    assert!(m == hollow, "the cavity faces inward again");

    // Two boxes sharing an edge: four triangles on one edge. The strict loader refuses it;
    // the repair keeps both closed boxes.
    // Box a spans [-0.02, 0.02]^3; the other is shifted by +0.04 in x and y and shares a's
    // vertical edge at x = y = 0.02 (a's vertices 3 and 7, its own 0 and 4).
    let mut touching = a.clone();
    let mut index = [0u32; 8];
    for (i, p) in a.vertices.iter().enumerate() {
        index[i] = match i {
            0 => 3,
            4 => 7,
            _ => {
                touching.vertices.push(p + Vector3::new(0.04, 0.04, 0.0));
                touching.vertices.len() as u32 - 1
            }
        };
    }
    touching
        .triangles
        .extend(a.triangles.iter().map(|t| t.map(|i| index[i as usize])));
    let p = write(
        dir.path(),
        "touching.obj",
        touching.to_obj_string().as_bytes(),
    );
    let e = load_mesh(&p, &strict()).unwrap_err();
    assert!(
        e.to_string().contains("shared by more than two triangles"),
        "{e}"
    );
    let (m, r) = load_shown(&p, &LoadOptions::default());
    assert_eq!(
        (
            r.parts,
            r.closed_parts,
            r.non_manifold_edges,
            r.welded_vertices
        ),
        (2, 2, 1, 0),
        "{r:?}"
    );
    assert!(rel(m.signed_volume(), 2.0 * 6.4e-5) < 1e-12);
    let spec = ObjectSpec::from_mesh_file(&p, &LoadOptions::default(), Material::wood(), coarse())
        .unwrap();
    let model = spec.build(None).unwrap();
    assert!(model.decomposition.unwrap().pieces >= 2);
}

#[test]
fn a_flat_surface_is_refused_naming_the_file_and_the_defect() {
    let dir = tempfile::tempdir().unwrap();
    // A square sheet, tilted so that no bounding-box edge is zero.
    let r = nalgebra::Rotation3::from_euler_angles(0.3, 0.5, 0.1);
    let sheet = TriangleMesh {
        vertices: [(0.0, 0.0), (0.1, 0.0), (0.1, 0.1), (0.0, 0.1)]
            .iter()
            .map(|&(x, y)| r * Point3::new(x, y, 0.0))
            .collect(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    let e = load_err(
        dir.path(),
        "sheet.obj",
        sheet.to_obj_string().as_bytes(),
        &LoadOptions::default(),
    );
    assert!(matches!(e, MeshError::Flat { .. }), "{e}");
    assert!(e.to_string().contains("the surface is flat"), "{e}");
    assert!(e.to_string().contains("encloses no volume"), "{e}");
}

#[test]
fn a_file_in_millimetres_loads_like_the_same_file_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = TriangleMesh::uv_sphere(0.03, 16, 8);
    let mut mm = unshared(&sphere);
    mm.scale(1000.0);
    let p = write(dir.path(), "sphere_mm.stl", &mm.to_binary_stl());
    let e = load_mesh(&p, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, MeshError::AbsurdSize { .. }), "{e}");
    let opts = LoadOptions {
        unit_scale: 0.001,
        ..LoadOptions::default()
    };
    let (m, r) = load_shown(&p, &opts);
    assert!(r.watertight, "{r:?}");
    assert_eq!(m.vertices.len(), sphere.vertices.len());
    assert!(
        rel(m.signed_volume(), sphere.signed_volume()) < 1e-5,
        "f32 storage"
    );
    let extent = m.aabb().extents().max();
    assert!((extent - 0.06).abs() < 1e-6, "{extent}");
}

// ---------------------------------------------------------------------------------------------
// PLY

/// A 40 mm cube as ASCII PLY the way scanners write it: float coordinates with normals and
/// colours, quads, comments, and an edge element after the faces.
fn cube_ascii_ply() -> String {
    let s = 0.04;
    let mut text = String::from(
        "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 8\nproperty float x\n\
         property float y\nproperty float z\nproperty float nx\nproperty float ny\n\
         property float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face 6\nproperty list uchar int vertex_indices\nelement edge 1\n\
         property int vertex1\nproperty int vertex2\nend_header\n",
    );
    for i in 0..8 {
        let (x, y, z) = (
            (i & 1) as f64 * s,
            ((i >> 1) & 1) as f64 * s,
            (i >> 2) as f64 * s,
        );
        text.push_str(&format!("{x} {y} {z} 0 0 1 255 128 0\n"));
    }
    for q in [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [1, 3, 7, 5],
        [3, 2, 6, 7],
        [2, 0, 4, 6],
    ] {
        text.push_str(&format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]));
    }
    text.push_str("0 1\n");
    text
}

#[test]
fn ply_ascii_and_binary_of_both_byte_orders_read_like_obj() {
    let dir = tempfile::tempdir().unwrap();
    let opts = LoadOptions::default();
    let p = write(dir.path(), "cube.ply", cube_ascii_ply().as_bytes());
    let (m, r) = load_shown(&p, &opts);
    assert_eq!((m.vertices.len(), m.triangles.len()), (8, 12));
    assert!(r.watertight && r.is_unchanged(), "{r:?}");
    assert!(rel(m.signed_volume(), 6.4e-5) < 1e-6);

    let sphere = TriangleMesh::uv_sphere(0.03, 24, 12);
    for (name, bytes) in [
        ("le.ply", sphere.to_binary_ply(false)),
        ("be.PLY", sphere.to_binary_ply(true)),
        ("text.ply", sphere.to_ascii_ply().into_bytes()),
    ] {
        let p = write(dir.path(), name, &bytes);
        assert_eq!(
            load_mesh(&p, &opts).unwrap(),
            sphere,
            "{name} reads back exactly"
        );
    }

    // Hostile PLY: typed errors naming the file (and the line or vertex where known).
    let d = dir.path();
    let e = load_err(d, "notply.ply", b"solid x\n", &opts);
    assert!(matches!(e, MeshError::Parse { line: Some(1), .. }), "{e}");
    // 1e39 overflows a PLY float to infinity (the text grammar has no "nan").
    let nan = cube_ascii_ply().replacen("0.04 0 0 0 0 1", "1e39 0 0 0 0 1", 1);
    let e = load_err(d, "nan.ply", nan.as_bytes(), &opts);
    assert!(
        matches!(
            e,
            MeshError::NonFiniteVertex {
                line: Some(21),
                vertex: Some(1),
                ..
            }
        ),
        "{e}"
    );
    let mut binary_nan = sphere.to_binary_ply(false);
    let header = binary_nan
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let at = header + 24 * 5 + 8;
    binary_nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = load_err(d, "nan_binary.ply", &binary_nan, &opts);
    assert!(
        matches!(
            e,
            MeshError::NonFiniteVertex {
                vertex: Some(5),
                line: None,
                ..
            }
        ),
        "{e}"
    );
    let huge = cube_ascii_ply().replace("element vertex 8", "element vertex 999999999");
    let e = load_err(d, "huge.ply", huge.as_bytes(), &opts);
    assert!(matches!(e, MeshError::TooManyVertices { .. }), "{e}");
    let many_edges = cube_ascii_ply().replace("element edge 1", "element edge 99999999999");
    let e = load_err(d, "edges.ply", many_edges.as_bytes(), &opts);
    assert!(matches!(e, MeshError::Parse { .. }), "{e}");
    let mut short = sphere.to_binary_ply(true);
    short.truncate(short.len() - 7);
    let e = load_err(d, "short.ply", &short, &opts);
    assert!(matches!(e, MeshError::Parse { .. }), "{e}");
    let no_z = cube_ascii_ply().replace("property float z\n", "");
    let e = load_err(d, "no_z.ply", no_z.as_bytes(), &opts);
    assert!(e.to_string().contains("no property z"), "{e}");
    let bad_index = cube_ascii_ply().replacen("4 0 2 3 1", "4 0 2 3 99", 1);
    let e = load_err(d, "index.ply", bad_index.as_bytes(), &opts);
    assert!(
        matches!(e, MeshError::IndexOutOfRange { index: 99, .. }),
        "{e}"
    );
    let negative = cube_ascii_ply().replacen("4 0 2 3 1", "4 0 2 3 -1", 1);
    let e = load_err(d, "negative.ply", negative.as_bytes(), &opts);
    assert!(e.to_string().contains("refers to vertex -1"), "{e}");
    let no_end = "ply\nformat ascii 1.0\nelement vertex 1\n".repeat(40_000);
    let e = load_err(d, "no_end.ply", no_end.as_bytes(), &opts);
    assert!(matches!(e, MeshError::Parse { .. }), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Clean meshes are left alone

#[test]
fn clean_meshes_come_out_bit_identical_so_their_cache_keys_do_not_change() {
    let dir = tempfile::tempdir().unwrap();
    let params = VhacdParams::default();
    // The held-out meshes as parsed by the set (repairing) and by the strict loader.
    let heldout = grasp_core::objects::heldout::heldout_mesh_specs().unwrap();
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/objects/heldout");
    let mut files: Vec<_> = std::fs::read_dir(&assets)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .collect();
    files.sort();
    assert_eq!(files.len(), heldout.len());
    for spec in &heldout {
        let ObjectGeometry::Mesh { mesh, .. } = &spec.geometry else {
            panic!("{} is a mesh object", spec.name);
        };
        let file = files
            .iter()
            .find(|f| {
                spec.name
                    .ends_with(f.file_stem().unwrap().to_str().unwrap())
            })
            .unwrap_or_else(|| panic!("no file for {}", spec.name));
        let unrepaired = load_mesh(file, &strict()).unwrap();
        let (repaired, r) = load_mesh_with_repairs(file, &LoadOptions::default()).unwrap();
        assert!(r.is_unchanged() && r.watertight, "{}: {r:?}", spec.name);
        assert!(&repaired == mesh, "{}: the set's mesh changed", spec.name);
        assert!(
            repaired == unrepaired,
            "{}: the repair changed it",
            spec.name
        );
        assert_eq!(
            DecompositionCache::key(&repaired, &params),
            DecompositionCache::key(&unrepaired, &params),
            "{}",
            spec.name
        );
    }
    // The bowl and generated meshes, through every format.
    let bowl = builtin_objects()
        .into_iter()
        .find(|s| s.name == "bowl")
        .unwrap();
    let ObjectGeometry::Mesh { mesh: bowl, .. } = bowl.geometry else {
        panic!("bowl is a mesh object");
    };
    for (name, mesh) in [
        ("bowl", bowl),
        ("sphere", TriangleMesh::uv_sphere(0.03, 24, 12)),
        ("l_shape", l_shape()),
        ("box", TriangleMesh::cuboid(Vector3::new(0.1, 0.05, 0.02))),
    ] {
        for (ext, bytes) in [
            ("obj", mesh.to_obj_string().into_bytes()),
            ("ply", mesh.to_binary_ply(false)),
            ("stl", mesh.to_binary_stl()),
        ] {
            let p = write(dir.path(), &format!("{name}.{ext}"), &bytes);
            let (repaired, r) = load_shown(&p, &LoadOptions::default());
            assert!(r.is_unchanged(), "{name}.{ext}: {r:?}");
            assert!(
                repaired == load_mesh(&p, &strict()).unwrap(),
                "{name}.{ext}: the repair changed a clean mesh"
            );
            // PLY keeps the vertex order (tobj renumbers OBJ vertices by first use).
            if ext == "ply" {
                assert!(repaired == mesh, "{name}.{ext} reads back exactly");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Budget, fallbacks, cancellation

/// Held by the tests whose plans depend on the memory that abandoned V-HACD runs still hold
/// (a process-wide figure), so that one test's cancelled run does not shrink another's budget.
static BUDGET_TESTS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Waits (a few seconds at most) until no abandoned V-HACD run holds memory any more.
fn no_abandoned_runs() {
    let t = Instant::now();
    while grasp_core::objects::decompose::abandoned_memory_mb() > 0.0 {
        assert!(
            t.elapsed().as_secs() < 120,
            "an abandoned V-HACD run never ended"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

#[test]
fn a_soup_over_the_memory_budget_is_planned_cheaper_and_cached_under_what_was_used() {
    let _serial = BUDGET_TESTS.lock().unwrap_or_else(|e| e.into_inner());
    no_abandoned_runs();
    let dir = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::new(dir.path().join("vhacd"));
    let soup = TriangleMesh::random_triangle_soup(300, 0.1, 1);
    let params = VhacdParams::default();
    let full = estimate_cost(&soup, &params);
    let budget = DecompositionBudget {
        max_memory_mb: (full.memory_mb / 2.0).max(16.0),
        ..DecompositionBudget::default()
    };
    assert!(full.memory_mb > budget.max_memory_mb, "{full:?}");
    let t = Instant::now();
    let (d, outcome) = cache
        .get_or_compute_within("soup", &soup, &params, &budget, None)
        .unwrap();
    println!("soup of 300, planned within {budget:?}: {:?}", t.elapsed());
    assert_eq!(outcome, CacheOutcome::Miss);
    let f = d.fallback.clone().expect("a planned fallback");
    assert!(f.planned);
    assert_eq!(f.kind, FallbackKind::VoxelHulls, "{}", f.note);
    assert!(!d.params.exact_hulls);
    assert!(!d.hulls.is_empty());
    // Not under the key of what was asked: a run with a larger budget computes that.
    assert!(!cache
        .entry_path(&DecompositionCache::key(&soup, &params))
        .exists());
    assert!(cache
        .entry_path(&DecompositionCache::key(&soup, &d.params))
        .exists());
    let (again, outcome) = cache
        .get_or_compute_within("soup", &soup, &params, &budget, None)
        .unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(again, d);
}

#[test]
fn a_cancelled_build_stops_within_a_poll_and_raises_nothing_else() {
    let _serial = BUDGET_TESTS.lock().unwrap_or_else(|e| e.into_inner());
    let soup = TriangleMesh::random_triangle_soup(150, 0.1, 2);
    let spec = ObjectSpec {
        name: "soup".into(),
        family: Family::Everyday,
        description: "triangle soup".into(),
        material: Material::plastic(),
        mass: None,
        geometry: ObjectGeometry::Mesh {
            mesh: soup,
            params: VhacdParams::default(),
        },
    };
    let progress = grasp_core::progress::Progress::new();
    let p = progress.clone();
    let canceller = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(30));
        p.cancel();
    });
    let t = Instant::now();
    let budget = DecompositionBudget {
        max_seconds: 3600.0,
        max_memory_mb: 1_048_576.0,
    };
    let e = spec.build_with(None, &budget, Some(&progress)).unwrap_err();
    let waited = t.elapsed();
    canceller.join().unwrap();
    assert!(
        matches!(
            e,
            ObjectError::Decomposition(DecompositionError::Cancelled { .. })
        ),
        "{e}"
    );
    assert!(waited.as_secs_f64() < 1.0, "waited {waited:?}");
    // The worker left behind ends on its own, and gives its memory back.
    no_abandoned_runs();
}

// ---------------------------------------------------------------------------------------------
// The cache under concurrent builders

/// The hulls as text, to compare results across threads and processes.
fn hull_text(d: &Decomposition) -> String {
    d.hulls
        .iter()
        .map(|h| {
            h.vertices
                .iter()
                .map(|p| {
                    format!(
                        "{:x}/{:x}/{:x}",
                        p.x.to_bits(),
                        p.y.to_bits(),
                        p.z.to_bits()
                    )
                })
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join(";")
}

fn no_temporaries(cache: &DecompositionCache) {
    let left: Vec<_> = std::fs::read_dir(cache.dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

#[test]
fn threads_building_the_same_entry_at_once_all_get_the_same_valid_result() {
    let _serial = BUDGET_TESTS.lock().unwrap_or_else(|e| e.into_inner());
    no_abandoned_runs();
    let dir = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::new(dir.path().join("vhacd"));
    let mesh = l_shape();
    let params = coarse();
    let threads = 6;
    let barrier = std::sync::Barrier::new(threads);
    let results: Vec<(Decomposition, CacheOutcome)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    cache.get_or_compute("l", &mesh, &params).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let first = hull_text(&results[0].0);
    for (d, outcome) in &results {
        assert_eq!(hull_text(d), first);
        assert!(
            matches!(outcome, CacheOutcome::Miss | CacheOutcome::Hit),
            "no builder ever read a partial entry: {outcome:?}"
        );
    }
    let (d, outcome) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit, "the entry left is valid");
    assert_eq!(hull_text(&d), first);

    // The same race for a decomposition the budget plans coarser: every builder gets the same
    // planned fallback, stored under the parameters it used and never under those asked.
    let fine = VhacdParams {
        resolution: 256,
        ..params.clone()
    };
    let tight = DecompositionBudget {
        max_memory_mb: 16.0,
        ..DecompositionBudget::default()
    };
    let results: Vec<Decomposition> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    cache
                        .get_or_compute_within("l", &mesh, &fine, &tight, None)
                        .unwrap()
                        .0
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let f = results[0].fallback.clone().expect("a planned fallback");
    assert!(f.planned && f.kind == FallbackKind::CoarserVoxels, "{f:?}");
    for d in &results {
        assert_eq!(d, &results[0]);
    }
    assert!(!cache
        .entry_path(&DecompositionCache::key(&mesh, &fine))
        .exists());
    let used = cache.entry_path(&DecompositionCache::key(&mesh, &results[0].params));
    assert!(used.exists());
    let (d, outcome) = cache
        .get_or_compute_within("l", &mesh, &fine, &tight, None)
        .unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(d, results[0]);
    no_temporaries(&cache);
}

/// Set in the child processes of the next test: the cache folder they share.
const RACE_DIR: &str = "TRIGRASP_TEST_CACHE_RACE_DIR";

#[test]
fn processes_building_the_same_entry_at_once_all_get_the_same_valid_result() {
    let mesh = l_shape();
    let params = coarse();
    if let Some(dir) = std::env::var_os(RACE_DIR) {
        // A child: build the entry and print what it got.
        let cache = DecompositionCache::new(PathBuf::from(dir));
        let (d, outcome) = cache.get_or_compute("l", &mesh, &params).unwrap();
        println!("RESULT {:?} {}", outcome, hull_text(&d));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cache_dir = dir.path().join("vhacd");
    let exe = std::env::current_exe().unwrap();
    let children: Vec<_> = (0..4)
        .map(|_| {
            std::process::Command::new(&exe)
                .args([
                    "--exact",
                    "processes_building_the_same_entry_at_once_all_get_the_same_valid_result",
                    "--nocapture",
                    "--test-threads=1",
                ])
                .env(RACE_DIR, &cache_dir)
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let mut texts = Vec::new();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success());
        let stdout = String::from_utf8(out.stdout).unwrap();
        let line = stdout
            .lines()
            .find_map(|l| l.find("RESULT ").map(|at| &l[at + 7..]))
            .unwrap_or_else(|| panic!("no result in {stdout}"));
        let (outcome, text) = line.split_once(' ').unwrap();
        assert!(outcome == "Miss" || outcome == "Hit", "{outcome}");
        texts.push(text.to_owned());
    }
    assert!(texts.iter().all(|t| *t == texts[0]));
    let cache = DecompositionCache::new(&cache_dir);
    let (d, outcome) = cache.get_or_compute("l", &mesh, &params).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit, "the entry left is valid");
    assert_eq!(hull_text(&d), texts[0]);
    no_temporaries(&cache);
}
