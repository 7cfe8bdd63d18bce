//! Depth camera and perception against analytic ground truth.
//!
//! `cargo test --release -p grasp-core --test camera -- --nocapture` prints the error
//! statistics.

use std::f64::consts::PI;

use grasp_core::camera::{
    png, CameraConfig, CameraError, DepthCamera, DepthNoise, Threads, DEFAULT_CAMERA_HEIGHT,
};
use grasp_core::objects::{builtin_objects, ConvexShape, ObjectModel, Primitive};
use grasp_core::perception::{perceive, Degeneracy, Perception, PerceptionConfig};
use grasp_core::sim::gripper_body::{top_down_rotation, GripperBodyConfig};
use grasp_core::sim::{GripperBody, PhysicsConfig, SimObject, Table, World};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model(name: &str) -> ObjectModel {
    builtin_objects()
        .into_iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no object {name}"))
        .build(None)
        .unwrap()
}

fn table_world() -> World {
    let mut world = World::new(&PhysicsConfig::default()).unwrap();
    Table::add(&mut world, [0.6, 0.0], [1.2, 1.0, 0.05], 0.0).unwrap();
    world
}

fn pose(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// The top view of one convex piece, world x-y.
enum Silhouette {
    Circle([f64; 2], f64),
    /// Counter-clockwise convex polygon.
    Polygon(Vec<[f64; 2]>),
}

impl Silhouette {
    /// Signed distance (negative inside), exact for circles and convex polygons.
    fn sdf(&self, p: [f64; 2]) -> f64 {
        match self {
            Silhouette::Circle(c, r) => (p[0] - c[0]).hypot(p[1] - c[1]) - r,
            Silhouette::Polygon(v) => {
                let n = v.len();
                let mut outside: f64 = f64::NEG_INFINITY;
                let mut edge = f64::INFINITY;
                for i in 0..n {
                    let (a, b) = (v[i], v[(i + 1) % n]);
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let len = ex.hypot(ey);
                    // Outward normal of a counter-clockwise polygon: (ey, -ex).
                    outside = outside.max(((p[0] - a[0]) * ey - (p[1] - a[1]) * ex) / len);
                    let t =
                        (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / (len * len)).clamp(0.0, 1.0);
                    edge = edge.min((p[0] - a[0] - t * ex).hypot(p[1] - a[1] - t * ey));
                }
                if outside <= 0.0 {
                    outside
                } else {
                    edge
                }
            }
        }
    }

    fn boundary(&self, step: f64) -> Vec<[f64; 2]> {
        match self {
            Silhouette::Circle(c, r) => {
                let n = ((2.0 * PI * r / step).ceil() as usize).max(8);
                (0..n)
                    .map(|i| {
                        let a = 2.0 * PI * i as f64 / n as f64;
                        [c[0] + r * a.cos(), c[1] + r * a.sin()]
                    })
                    .collect()
            }
            Silhouette::Polygon(v) => {
                let mut out = Vec::new();
                for i in 0..v.len() {
                    let (a, b) = (v[i], v[(i + 1) % v.len()]);
                    let n = (((b[0] - a[0]).hypot(b[1] - a[1]) / step).ceil() as usize).max(1);
                    for k in 0..n {
                        let t = k as f64 / n as f64;
                        out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
                    }
                }
                out
            }
        }
    }
}

fn hull_2d(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut lower: Vec<[f64; 2]> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<[f64; 2]> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// The analytic top view of `model` at `pose`: boxes as rectangles, vertical cylinders,
/// capsules and spheres as circles, hulls as the 2-D hull of their vertices.
fn silhouettes(model: &ObjectModel, pose: &Isometry3<f64>) -> Vec<Silhouette> {
    model
        .pieces
        .iter()
        .map(|piece| {
            let p = pose * piece.pose;
            let c = p.translation.vector;
            let vertical = (p.rotation * Vector3::z()).z.abs() > 1.0 - 1e-9;
            match &piece.shape {
                ConvexShape::Primitive(Primitive::Sphere { radius }) => {
                    Silhouette::Circle([c.x, c.y], *radius)
                }
                ConvexShape::Primitive(Primitive::Cylinder { radius, .. })
                | ConvexShape::Primitive(Primitive::Capsule { radius, .. })
                    if vertical =>
                {
                    Silhouette::Circle([c.x, c.y], *radius)
                }
                ConvexShape::Primitive(Primitive::Cuboid { half_extents: h }) => {
                    let mut pts = Vec::new();
                    for sx in [-1.0, 1.0] {
                        for sy in [-1.0, 1.0] {
                            for sz in [-1.0, 1.0] {
                                let q = p * nalgebra::Point3::new(sx * h.x, sy * h.y, sz * h.z);
                                pts.push([q.x, q.y]);
                            }
                        }
                    }
                    Silhouette::Polygon(hull_2d(pts))
                }
                ConvexShape::Hull(hull) => Silhouette::Polygon(hull_2d(
                    hull.vertices
                        .iter()
                        .map(|v| {
                            let q = p * v;
                            [q.x, q.y]
                        })
                        .collect(),
                )),
                other => panic!("no analytic silhouette for {other:?}"),
            }
        })
        .collect()
}

struct Truth {
    pieces: Vec<Silhouette>,
    boundary: Vec<[f64; 2]>,
}

impl Truth {
    fn new(model: &ObjectModel, pose: &Isometry3<f64>) -> Self {
        let pieces = silhouettes(model, pose);
        let boundary = if pieces.len() == 1 {
            Vec::new()
        } else {
            // The union's boundary: piece boundaries outside every other piece.
            let mut b = Vec::new();
            for (i, s) in pieces.iter().enumerate() {
                for p in s.boundary(0.0002) {
                    if pieces
                        .iter()
                        .enumerate()
                        .all(|(j, o)| j == i || o.sdf(p) >= -1e-9)
                    {
                        b.push(p);
                    }
                }
            }
            b
        };
        Truth { pieces, boundary }
    }

    /// Distance from `p` to the outline of the top view.
    fn distance(&self, p: [f64; 2]) -> f64 {
        let sdf = self
            .pieces
            .iter()
            .map(|s| s.sdf(p))
            .fold(f64::INFINITY, f64::min);
        if self.pieces.len() == 1 || sdf >= 0.0 {
            sdf.abs()
        } else {
            self.boundary
                .iter()
                .map(|b| (p[0] - b[0]).hypot(p[1] - b[1]))
                .fold(f64::INFINITY, f64::min)
        }
    }

    /// Centroid of the top view, by a 0.25 mm raster.
    fn centroid(&self) -> [f64; 2] {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for s in &self.pieces {
            for p in s.boundary(0.001) {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        let step = 0.00025;
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        let mut x = lo[0];
        while x <= hi[0] {
            let mut y = lo[1];
            while y <= hi[1] {
                if self.pieces.iter().any(|s| s.sdf([x, y]) < 0.0) {
                    sx += x;
                    sy += y;
                    n += 1.0;
                }
                y += step;
            }
            x += step;
        }
        [sx / n, sy / n]
    }
}

#[derive(Default)]
struct Stats {
    name: String,
    height: Vec<f64>,
    position: Vec<f64>,
    outline: Vec<f64>,
    yaw_deg: Vec<f64>,
}

impl Stats {
    fn line(&self) -> String {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        format!(
            "{:<16} height mean {:.2} max {:.2} mm | position mean {:.2} max {:.2} mm | outline mean {:.2} max {:.2} mm | yaw max {:.2} deg",
            self.name,
            1e3 * mean(&self.height),
            1e3 * max(&self.height),
            1e3 * mean(&self.position),
            1e3 * max(&self.position),
            1e3 * mean(&self.outline),
            1e3 * max(&self.outline),
            max(&self.yaw_deg),
        )
    }
}

/// Places `name` at `trials` random poses in the workspace, perceives it and measures the
/// errors; `noise` turns the Kinect-like sensor on.
fn measure(name: &str, trials: usize, seed: u64, noise: bool) -> (Stats, f64) {
    let model = model(name);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stats = Stats {
        name: name.into(),
        ..Default::default()
    };
    let mut config = CameraConfig::default();
    if noise {
        config.noise = DepthNoise::kinect_like(seed);
    }
    let mut camera = DepthCamera::new(config).unwrap();
    // One pixel of the image on the table plane, where the outline is given.
    let footprint = camera.pixel_footprint(DEFAULT_CAMERA_HEIGHT);
    let e = model.aabb.extents();
    // The yaw is only defined for clearly elongated top views (the mug, 1.375, is not).
    let elongated = e.x.max(e.y) > 1.4 * e.x.min(e.y);
    for _ in 0..trials {
        let (x, y, yaw) = (
            rng.random_range(0.50..0.70),
            rng.random_range(-0.20..0.20),
            rng.random_range(0.0..2.0 * PI),
        );
        let p = pose(x, y, yaw);
        let mut world = table_world();
        SimObject::add(&mut world, &model, &p).unwrap();
        let image = camera.capture(&world);
        let result = perceive(&camera, &image, &PerceptionConfig::default()).unwrap();
        let Perception::Object(est) = result else {
            panic!("{name} at ({x:.3}, {y:.3}, {yaw:.2}): {}", result.status());
        };
        let truth = Truth::new(&model, &p);
        let c = truth.centroid();
        stats.height.push((est.height_m - model.height()).abs());
        stats
            .position
            .push((est.position[0] - c[0]).hypot(est.position[1] - c[1]));
        assert_eq!(est.outline.len(), 32);
        // A pinhole cannot see a sphere's equator on the side facing away from the optical
        // axis: at an off-axis angle alpha its silhouette there lies r (1 - cos alpha) inside
        // the top view (1.3 mm for the tennis ball at the workspace corner). That much is
        // subtracted for spheres, nothing for upright prisms, whose walls are seen.
        let allowance = match &model.pieces[0].shape {
            ConvexShape::Primitive(Primitive::Sphere { radius }) if model.pieces.len() == 1 => {
                let cam = camera.config().pose.translation.vector;
                let alpha = ((x - cam.x).hypot(y - cam.y)).atan2(cam.z - radius);
                radius * (1.0 - alpha.cos())
            }
            _ => 0.0,
        };
        for q in &est.outline {
            stats
                .outline
                .push((truth.distance(*q) - allowance).max(0.0));
        }
        if elongated {
            let axis = if e.x >= e.y { yaw } else { yaw + PI / 2.0 };
            let d = (est.yaw_rad - axis).rem_euclid(PI);
            stats.yaw_deg.push(d.min(PI - d).to_degrees());
        }
    }
    (stats, footprint)
}

const SHAPES: [&str; 11] = [
    "cube_40",
    "cube_80",
    "flat_plate",
    "bar",
    "cylinder",
    "disc",
    "sphere",
    "tennis_ball",
    "book_hardcover",
    "mug",
    "bottle",
];

#[test]
fn perception_matches_analytic_ground_truth_without_noise() {
    for (i, name) in SHAPES.iter().enumerate() {
        let (s, footprint) = measure(name, 12, 100 + i as u64, false);
        println!("{}", s.line());
        let tol = footprint.max(0.002);
        for &h in &s.height {
            assert!(h <= 0.002, "{name}: height error {h}");
        }
        for &p in &s.position {
            assert!(p <= 0.003, "{name}: position error {p}");
        }
        for &d in &s.outline {
            assert!(
                d <= tol,
                "{name}: outline point {d} m off (tolerance {tol})"
            );
        }
        for &y in &s.yaw_deg {
            assert!(y <= 2.0, "{name}: yaw error {y} deg");
        }
    }
}

#[test]
fn perception_with_kinect_like_noise_stays_bounded() {
    println!("Kinect-like noise (sigma 1.8 mm at 1.02 m, 1 % missing, 1/8 px disparity):");
    // The 10 mm flat plate is reported, not bounded: its top is 3 noise sigmas plus one
    // quantisation step above the table, so segmentation fragments it.
    let (s, _) = measure("flat_plate", 10, 199, true);
    println!("{} (not bounded)", s.line());
    for (i, name) in ["cube_60", "cylinder", "sphere", "book_hardcover", "mug"]
        .iter()
        .enumerate()
    {
        let (s, _) = measure(name, 10, 200 + i as u64, true);
        println!("{}", s.line());
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        let mut outline = s.outline.clone();
        outline.sort_by(f64::total_cmp);
        let p95 = outline[outline.len() * 95 / 100];
        println!("{:<16} outline p95 {:.2} mm", "", 1e3 * p95);
        assert!(max(&s.height) <= 0.010, "{name}: height");
        assert!(max(&s.position) <= 0.006, "{name}: position");
        assert!(p95 <= 0.008, "{name}: outline p95 {p95}");
    }
}

#[test]
fn the_empty_table_is_at_camera_height_everywhere() {
    let world = table_world();
    let camera = DepthCamera::new(CameraConfig::default()).unwrap();
    let image = camera.render(&world, Threads::All);
    assert_eq!(image.valid_count(), 256 * 256);
    for &d in image.data() {
        assert!((f64::from(d) - DEFAULT_CAMERA_HEIGHT).abs() < 2e-6, "{d}");
    }
    let p = perceive(&camera, &image, &PerceptionConfig::default()).unwrap();
    assert!(
        matches!(
            p,
            Perception::Degenerate {
                reason: Degeneracy::NothingInView,
                ..
            }
        ),
        "{p:?}"
    );
    // The default view covers the workspace with margin (documented: x 0.229..0.971).
    let corner = camera.back_project(0.0, 0.0, DEFAULT_CAMERA_HEIGHT);
    assert!((corner.x - (0.6 - 0.371)).abs() < 1e-3 && (corner.y - 0.371).abs() < 1e-3);
}

#[test]
fn a_box_top_reads_d_minus_its_height_and_threads_agree() {
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_80"), &pose(0.6, 0.0, 0.3)).unwrap();
    let camera = DepthCamera::new(CameraConfig::default()).unwrap();
    let all = camera.render(&world, Threads::All);
    let one = camera.render(&world, Threads::One);
    let bits = |i: &grasp_core::camera::DepthImage| {
        i.data().iter().map(|d| d.to_bits()).collect::<Vec<_>>()
    };
    assert_eq!(bits(&all), bits(&one));
    // The cached static background (second frame) gives the uncached frame, bit for bit.
    let again = camera.render(&world, Threads::All);
    let uncached = camera.render_colliders(&world.physics().colliders, Threads::All);
    assert_eq!(bits(&again), bits(&uncached));
    assert_eq!(bits(&again), bits(&all));
    let centre = all.get(128, 128).unwrap();
    assert!((f64::from(centre) - (DEFAULT_CAMERA_HEIGHT - 0.08)).abs() < 2e-6);
    // The filter hides the object.
    let config = CameraConfig {
        visible: grasp_core::sim::groups::TABLE.memberships,
        ..Default::default()
    };
    let table_only = DepthCamera::new(config)
        .unwrap()
        .render(&world, Threads::One);
    assert!((f64::from(table_only.get(128, 128).unwrap()) - DEFAULT_CAMERA_HEIGHT).abs() < 2e-6);
}

#[test]
fn noise_is_seeded_and_has_the_configured_statistics() {
    let world = table_world();
    let config = CameraConfig {
        noise: DepthNoise {
            seed: 5,
            sigma_m: 0.002,
            missing_probability: 0.05,
            ..DepthNoise::off()
        },
        ..Default::default()
    };
    let mut a = DepthCamera::new(config.clone()).unwrap();
    let mut b = DepthCamera::new(config).unwrap();
    let (fa, fb) = (a.capture(&world), b.capture(&world));
    let bits = |i: &grasp_core::camera::DepthImage| {
        i.data().iter().map(|d| d.to_bits()).collect::<Vec<_>>()
    };
    assert_eq!(bits(&fa), bits(&fb));
    assert_ne!(bits(&fa), bits(&a.capture(&world)), "frames differ");
    let valid: Vec<f64> = fa
        .data()
        .iter()
        .filter(|d| d.is_finite())
        .map(|&d| f64::from(d))
        .collect();
    let missing = 1.0 - valid.len() as f64 / (256.0 * 256.0);
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let sd = (valid.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / valid.len() as f64).sqrt();
    println!(
        "noise: missing {missing:.4}, mean {mean:.5} m, sd {:.3} mm",
        1e3 * sd
    );
    assert!((missing - 0.05).abs() < 0.005);
    assert!((mean - DEFAULT_CAMERA_HEIGHT).abs() < 1e-4);
    assert!((sd - 0.002).abs() < 0.0001);

    // Quantisation: the table reads as one of the disparity levels.
    let mut config = CameraConfig::default();
    config.noise.quantisation = Some(Default::default());
    let mut q = DepthCamera::new(config).unwrap();
    let img = q.capture(&world);
    let step = img.data()[0];
    assert!(img.data().iter().all(|&d| d == step));
    let fb = 580.0 * 0.075;
    let disparity = fb / f64::from(step) / 0.125;
    assert!((disparity - disparity.round()).abs() < 1e-3);
    assert!((f64::from(step) - DEFAULT_CAMERA_HEIGHT).abs() < 0.0016);
}

#[test]
fn invalid_configuration_names_the_field() {
    let c = CameraConfig {
        horizontal_fov_deg: 0.0,
        ..Default::default()
    };
    match DepthCamera::new(c) {
        Err(CameraError::InvalidParameter { field, .. }) => assert_eq!(field, "horizontal_fov_deg"),
        other => panic!("{other:?}"),
    }
    let c = CameraConfig {
        far_m: 0.05,
        ..Default::default()
    };
    assert!(DepthCamera::new(c)
        .unwrap_err()
        .to_string()
        .contains("far_m"));
    let mut c = CameraConfig::default();
    c.noise.missing_probability = 1.5;
    assert!(DepthCamera::new(c)
        .unwrap_err()
        .to_string()
        .contains("noise.missing_probability"));
    let p = PerceptionConfig {
        points: 2,
        ..Default::default()
    };
    assert!(p.validate().unwrap_err().to_string().contains("points"));
}

fn status_of(world: &World) -> Perception {
    let camera = DepthCamera::new(CameraConfig::default()).unwrap();
    let image = camera.render(world, Threads::All);
    perceive(&camera, &image, &PerceptionConfig::default()).unwrap()
}

#[test]
fn degenerate_scenes_are_reported() {
    // Cut by the border: the view ends at x = 0.971.
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_80"), &pose(0.96, 0.0, 0.0)).unwrap();
    let p = status_of(&world);
    assert_eq!(p.status(), "cut_by_border", "{p:?}");

    // Two objects apart.
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_60"), &pose(0.55, -0.1, 0.0)).unwrap();
    SimObject::add(&mut world, &model("cylinder"), &pose(0.65, 0.1, 0.0)).unwrap();
    let p = status_of(&world);
    assert_eq!(p.status(), "multiple_objects", "{p:?}");
    if let Perception::Degenerate { blobs, .. } = p {
        assert_eq!(blobs, 2);
    }

    // The gripper hanging over the object, hiding all of it or part of it.
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_60"), &pose(0.6, 0.0, 0.0)).unwrap();
    let palm = Isometry3::from_parts(Translation3::new(0.6, 0.0, 0.40), top_down_rotation());
    GripperBody::build_floating(&mut world, &palm, &GripperBodyConfig::default()).unwrap();
    let p = status_of(&world);
    assert_eq!(p.status(), "nothing_in_view", "{p:?}");
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_60"), &pose(0.6, 0.08, 0.0)).unwrap();
    let palm = Isometry3::from_parts(Translation3::new(0.6, 0.0, 0.40), top_down_rotation());
    GripperBody::build_floating(&mut world, &palm, &GripperBodyConfig::default()).unwrap();
    let p = status_of(&world);
    assert_eq!(p.status(), "touching_gripper_shadow", "{p:?}");

    // ... and well away from it and above the object band (0.25 m), the object is seen;
    // fingers hanging into the band would count as objects.
    let mut world = table_world();
    SimObject::add(&mut world, &model("cube_60"), &pose(0.55, 0.2, 0.0)).unwrap();
    let palm = Isometry3::from_parts(Translation3::new(0.6, -0.15, 0.60), top_down_rotation());
    GripperBody::build_floating(&mut world, &palm, &GripperBodyConfig::default()).unwrap();
    let p = status_of(&world);
    assert_eq!(p.status(), "ok", "{p:?}");
}

#[test]
fn png_export_round_trips() {
    let mut world = table_world();
    SimObject::add(&mut world, &model("mug"), &pose(0.6, 0.0, 0.5)).unwrap();
    let camera = DepthCamera::new(CameraConfig::default()).unwrap();
    let depth = camera.render(&world, Threads::All);
    let bytes = png::depth_png16(&depth).unwrap();
    let decoded = image::load_from_memory(&bytes).unwrap().to_luma16();
    assert_eq!(decoded.dimensions(), (256, 256));
    let c = decoded.get_pixel(0, 0).0[0];
    assert_eq!(f64::from(c), (DEFAULT_CAMERA_HEIGHT * 1e4).round());
    let shaded = camera.render_shaded(&world, Threads::All);
    let bytes = png::shaded_png(&shaded).unwrap();
    let decoded = image::load_from_memory(&bytes).unwrap().to_rgb8();
    // The mug is orange-ish in the middle, the table beige at the corner.
    let m = decoded.get_pixel(128, 128).0;
    assert!(m[0] > m[2], "{m:?}");
    assert_ne!(decoded.get_pixel(0, 0).0, m);
    assert!(png::depth_preview_png(&depth).unwrap().len() > 100);
    let dir = tempfile::tempdir().unwrap();
    png::save_shaded_png(&shaded, &dir.path().join("s.png")).unwrap();
    assert!(png::save_depth_png16(&depth, &dir.path().join("no/such/dir.png")).is_err());
}

/// Scene `i`'s camera: the default one; lower, tilted, turned and wider; anywhere among the
/// arm's links looking anywhere (links reach past its image plane); inside the table.
fn random_camera(rng: &mut ChaCha8Rng, i: usize, world: &World) -> DepthCamera {
    let mut config = CameraConfig::default();
    let random_optics = |config: &mut CameraConfig, rng: &mut ChaCha8Rng| {
        config.horizontal_fov_deg = rng.random_range(30.0..120.0);
        config.width = rng.random_range(64..=256);
        config.height = rng.random_range(64..=256);
        config.near_m = rng.random_range(0.01..0.3);
    };
    match i % 5 {
        0 => {}
        1 => {
            let centre = [rng.random_range(0.3..0.9), rng.random_range(-0.3..0.3)];
            let z = rng.random_range(0.15..1.4);
            let tilt = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-PI..PI),
            );
            config.pose = grasp_core::camera::top_down_pose(centre, z);
            config.pose.rotation = tilt * config.pose.rotation;
            random_optics(&mut config, rng);
        }
        2 => {
            // Within 0.15 m of a random collider (an arm link where there is an arm).
            let colliders: Vec<_> = world.physics().colliders.iter().collect();
            let (_, c) = colliders[rng.random_range(0..colliders.len())];
            let at = c.position().translation;
            config.pose = Isometry3::from_parts(
                Translation3::new(
                    f64::from(at.x) + rng.random_range(-0.15..0.15),
                    f64::from(at.y) + rng.random_range(-0.15..0.15),
                    f64::from(at.z) + rng.random_range(-0.15..0.15),
                ),
                UnitQuaternion::from_euler_angles(
                    rng.random_range(-PI..PI),
                    rng.random_range(-PI..PI),
                    rng.random_range(-PI..PI),
                ),
            );
            random_optics(&mut config, rng);
        }
        3 => {
            // Inside the table top (every ray starts in it) or just above it.
            config.pose =
                grasp_core::camera::top_down_pose([0.6, 0.0], rng.random_range(-0.03..0.02));
        }
        _ => {
            // Inside the table, looking up through its top less than a millimetre away:
            // the rays leave the table before the footprint's clipping depth, and the table
            // must still hide everything above it.
            config.pose = Isometry3::translation(0.6, 0.0, -rng.random_range(0.0001..0.0009));
            config.near_m = 0.01;
        }
    }
    DepthCamera::new(config).unwrap()
}

#[test]
fn culled_renderer_equals_the_brute_force_reference() {
    use grasp_core::arm::ArmModel;
    use grasp_core::sim::gripper_body::palm_in_mount;
    use grasp_core::sim::{ArmMode, SimArm};
    let objects = builtin_objects();
    let limits = *ArmModel::iiwa14().joint_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    // Bit for bit, reported by the first differing pixel and the count.
    let same =
        |a: &grasp_core::camera::DepthImage, b: &grasp_core::camera::DepthImage, what: &str| {
            let differ: Vec<usize> = (0..a.data().len())
                .filter(|&k| a.data()[k].to_bits() != b.data()[k].to_bits())
                .collect();
            if let Some(&k) = differ.first() {
                let w = a.width() as usize;
                panic!(
                    "{what}: {} pixels differ, first ({}, {}): {} vs reference {}",
                    differ.len(),
                    k % w,
                    k / w,
                    a.data()[k],
                    b.data()[k]
                );
            }
        };
    let (mut pixels, mut seen) = (0usize, 0usize);
    for i in 0..60 {
        let mut world = table_world();
        if i % 2 == 0 {
            // The arm at random joints with the gripper on its flange (42 colliders).
            let joints = limits.map(|l| rng.random_range(0.9 * l.lower..0.9 * l.upper));
            let arm = SimArm::build(
                &mut world,
                ArmMode::Kinematic,
                &Isometry3::identity(),
                &joints,
            )
            .unwrap();
            GripperBody::build_on_arm(
                &mut world,
                &arm,
                &palm_in_mount(),
                &GripperBodyConfig::default(),
            )
            .unwrap();
        } else {
            let palm = Isometry3::from_parts(
                Translation3::new(
                    rng.random_range(0.4..0.8),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(0.1..0.8),
                ),
                UnitQuaternion::from_euler_angles(
                    rng.random_range(-PI..PI),
                    rng.random_range(-PI..PI),
                    rng.random_range(-PI..PI),
                ) * top_down_rotation(),
            );
            GripperBody::build_floating(&mut world, &palm, &GripperBodyConfig::default()).unwrap();
        }
        for _ in 0..rng.random_range(1..=3) {
            let spec = &objects[rng.random_range(0..objects.len())];
            let m = spec.build(None).unwrap();
            let mut p = pose(
                rng.random_range(0.35..0.85),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.0..2.0 * PI),
            );
            p.translation.vector.z = rng.random_range(0.0..0.3);
            p.rotation = UnitQuaternion::from_euler_angles(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                0.0,
            ) * p.rotation;
            SimObject::add(&mut world, &m, &p).unwrap();
        }
        let camera = random_camera(&mut rng, i, &world);
        let colliders = &world.physics().colliders;
        let reference = camera.render_reference(colliders, Threads::All);
        for threads in [Threads::One, Threads::All] {
            let culled = camera.render_colliders(colliders, threads);
            same(&culled, &reference, &format!("scene {i}, {threads:?}"));
            // Twice through the world: the static background computed, then cached.
            for pass in 0..2 {
                let framed = camera.render(&world, threads);
                same(
                    &framed,
                    &reference,
                    &format!("scene {i}, world pass {pass}"),
                );
            }
        }
        pixels += reference.data().len();
        seen += reference.valid_count();
    }
    println!("culled = brute force on 60 scenes, {pixels} pixels, {seen} with a depth");
}

/// An upright box (`[x, y, z]` sizes) or cylinder (`[radius, height]`) resting on z = 0.
fn prism(size: &[f64]) -> ObjectModel {
    use grasp_core::objects::{Compound, Family, Material, ObjectGeometry, ObjectSpec, Piece};
    let (primitive, h) = match *size {
        [x, y, z] => (Primitive::cuboid(x, y, z).unwrap(), z),
        [r, z] => (Primitive::cylinder(r, z).unwrap(), z),
        _ => panic!("box or cylinder sizes"),
    };
    ObjectSpec {
        name: "prism".into(),
        family: Family::Primitive,
        description: "test prism".into(),
        material: Material::wood(),
        mass: None,
        geometry: ObjectGeometry::Compound(
            Compound::new(vec![Piece::primitive_at(
                primitive,
                Vector3::new(0.0, 0.0, h / 2.0),
            )])
            .unwrap(),
        ),
    }
    .build(None)
    .unwrap()
}

fn perceive_with(world: &World, noise: Option<u64>) -> Perception {
    let mut config = CameraConfig::default();
    if let Some(seed) = noise {
        config.noise = DepthNoise::kinect_like(seed);
    }
    let mut camera = DepthCamera::new(config).unwrap();
    let image = camera.capture(world);
    perceive(&camera, &image, &PerceptionConfig::default()).unwrap()
}

/// What, first object and pose, second object and pose.
type TouchingPair<'a> = (
    &'a str,
    &'a ObjectModel,
    Isometry3<f64>,
    &'a ObjectModel,
    Isometry3<f64>,
);

#[test]
fn touching_objects_are_reported() {
    // (what, first object and pose, second object and pose); the objects touch exactly.
    let cube60 = prism(&[0.06, 0.06, 0.06]);
    let cube40 = prism(&[0.04, 0.04, 0.04]);
    let cube80 = prism(&[0.08, 0.08, 0.08]);
    let cylinder = prism(&[0.03, 0.10]);
    let low_box = prism(&[0.10, 0.07, 0.03]);
    let d45 = 0.03 * std::f64::consts::SQRT_2;
    let scenes: Vec<TouchingPair> = vec![
        // Equal heights: side by side, the second moved half a side along the contact face.
        (
            "two 60 mm cubes, offset",
            &cube60,
            pose(0.58, 0.05, 0.0),
            &cube60,
            pose(0.64, 0.08, 0.0),
        ),
        // Equal heights: the second turned 45 degrees, an edge against the first's face.
        (
            "two 60 mm cubes, one turned",
            &cube60,
            pose(0.55, -0.1, 0.0),
            &cube60,
            pose(0.58 + d45, -0.1, PI / 4.0),
        ),
        // Different heights, centred face to face.
        (
            "40 mm cube against 80 mm cube",
            &cube80,
            pose(0.62, 0.12, 0.0),
            &cube40,
            pose(0.68, 0.12, 0.0),
        ),
        // Different heights, flush on one side.
        (
            "low box against 60 mm cube",
            &low_box,
            pose(0.60, -0.05, 0.0),
            &cube60,
            pose(0.60, 0.015, 0.0),
        ),
        // A cylinder tangent to a box's face.
        (
            "cylinder against 60 mm cube",
            &cube60,
            pose(0.57, 0.0, 0.3),
            &cylinder,
            pose(0.57 + 0.06 * 0.3f64.cos(), 0.06 * 0.3f64.sin(), 0.0),
        ),
        (
            "cylinder against 80 mm cube",
            &cube80,
            pose(0.65, -0.15, 0.0),
            &cylinder,
            pose(0.58, -0.15, 0.0),
        ),
    ];
    for (what, a, pa, b, pb) in &scenes {
        let mut world = table_world();
        SimObject::add(&mut world, a, pa).unwrap();
        SimObject::add(&mut world, b, pb).unwrap();
        for noise in [None, Some(3)] {
            let p = perceive_with(&world, noise);
            println!("{what:<32} noise {:<5} {}", noise.is_some(), p.status());
            assert_eq!(
                p.status(),
                "objects_touching",
                "{what}, noise {noise:?}: {p:?}"
            );
            if let Perception::Degenerate { blobs, partial, .. } = &p {
                assert_eq!(*blobs, 1);
                assert!(partial.is_some());
            }
        }
        // Apart by 3 cm they are two blobs, as before.
        let mut world = table_world();
        let mut away = *pb;
        let dir = (pb.translation.vector - pa.translation.vector).normalize();
        away.translation.vector += 0.03 * dir;
        SimObject::add(&mut world, a, pa).unwrap();
        SimObject::add(&mut world, b, &away).unwrap();
        assert_eq!(
            perceive_with(&world, None).status(),
            "multiple_objects",
            "{what} apart"
        );
    }
}

#[test]
fn single_objects_are_never_reported_as_touching() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    let mut check = |name: &str, model: &ObjectModel, rng: &mut ChaCha8Rng, seed: u64| {
        let p = pose(
            rng.random_range(0.50..0.70),
            rng.random_range(-0.20..0.20),
            rng.random_range(0.0..2.0 * PI),
        );
        let mut world = table_world();
        SimObject::add(&mut world, model, &p).unwrap();
        for noise in [None, Some(seed)] {
            let status = perceive_with(&world, noise).status();
            assert_ne!(
                status, "objects_touching",
                "{name} alone at {p:?}, noise {noise:?}"
            );
            *seen.entry(status.to_string()).or_default() += 1;
        }
    };
    // Every built-in object at 8 poses, noise off and on.
    for spec in builtin_objects() {
        let model = spec.build(None).unwrap();
        for k in 0..8 {
            check(&spec.name, &model, &mut rng, k);
        }
    }
    // The procedural training family (L shapes, lidded cylinders, dumbbells, ...).
    for k in 0..150 {
        let model = grasp_core::objects::procedural::random_object(&mut rng).unwrap();
        let name = format!("procedural #{k} ({} pieces)", model.pieces.len());
        check(&name, &model, &mut rng, 100 + k);
    }
    // The held-out meshes (a star prism, a crescent, ...) and the held-out family (T shapes,
    // crosses, step blocks, ...), which the task evaluates under perception.
    for spec in grasp_core::objects::heldout::heldout_mesh_specs().unwrap() {
        let model = spec.build(None).unwrap();
        for k in 0..8 {
            check(&spec.name, &model, &mut rng, 300 + k);
        }
    }
    for k in 0..150 {
        let model = grasp_core::objects::heldout::random_heldout_object(&mut rng).unwrap();
        let name = format!("held-out procedural #{k} ({} pieces)", model.pieces.len());
        check(&name, &model, &mut rng, 400 + k);
    }
    println!("single objects, statuses: {seen:?}");
}

/// The top view of an upright box or cylinder model at `pose`, for placing pairs in contact.
fn footprint(size: &[f64], p: &Isometry3<f64>) -> Silhouette {
    let c = p.translation.vector;
    match *size {
        [x, y, _] => Silhouette::Polygon(hull_2d(
            [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .map(|(sx, sy)| {
                    let q = p * nalgebra::Point3::new(sx * x / 2.0, sy * y / 2.0, 0.0);
                    [q.x, q.y]
                })
                .collect(),
        )),
        [r, _] => Silhouette::Circle([c.x, c.y], r),
        _ => panic!("box or cylinder sizes"),
    }
}

#[test]
fn random_touching_pairs_are_mostly_reported() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut statuses = std::collections::BTreeMap::<&'static str, usize>::new();
    let trials = 150;
    for k in 0..trials {
        let random_size = |rng: &mut ChaCha8Rng| -> Vec<f64> {
            let h = rng.random_range(0.02..0.15);
            if rng.random_bool(0.5) {
                vec![
                    rng.random_range(0.03..0.12),
                    rng.random_range(0.03..0.12),
                    h,
                ]
            } else {
                vec![rng.random_range(0.015..0.045), h]
            }
        };
        let (sa, sb) = (random_size(&mut rng), random_size(&mut rng));
        let pa = pose(
            rng.random_range(0.5..0.7),
            rng.random_range(-0.15..0.15),
            rng.random_range(0.0..PI),
        );
        let (yaw_b, dir) = (rng.random_range(0.0..PI), rng.random_range(0.0..2.0 * PI));
        let a = footprint(&sa, &pa);
        let at = |t: f64| {
            pose(
                pa.translation.x + t * f64::cos(dir),
                pa.translation.y + t * f64::sin(dir),
                yaw_b,
            )
        };
        // Bisection on the gap between the footprints along `dir`.
        let gap = |t: f64| {
            footprint(&sb, &at(t))
                .boundary(0.0005)
                .iter()
                .map(|&q| a.sdf(q))
                .fold(f64::INFINITY, f64::min)
        };
        let (mut lo, mut hi) = (0.0, 0.3);
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            if gap(m) > 0.0 {
                hi = m;
            } else {
                lo = m;
            }
        }
        let mut world = table_world();
        SimObject::add(&mut world, &prism(&sa), &pa).unwrap();
        SimObject::add(&mut world, &prism(&sb), &at(lo)).unwrap();
        for noise in [None, Some(k)] {
            *statuses
                .entry(perceive_with(&world, noise).status())
                .or_default() += 1;
        }
    }
    let flagged = statuses.get("objects_touching").copied().unwrap_or(0)
        + statuses.get("multiple_objects").copied().unwrap_or(0);
    let share = flagged as f64 / (2 * trials) as f64;
    println!(
        "random touching box/cylinder pairs, noise off and on: {statuses:?}; flagged {:.1} %",
        100.0 * share
    );
    // Measured 81-83 % while choosing the constants; the pairs missed have no waist (a small
    // object pressed against a large one's face) and no height step the test can use.
    assert!(share >= 0.7, "{statuses:?}");
}
