//! The bodies of the cargo-fuzz targets in `fuzz/`: one function per reader of `grasp-core`
//! (and one for the IK) that takes arbitrary bytes, feeds them to the library and checks what
//! comes back.
//!
//! They live in this crate rather than in `fuzz/` so that the same checks run in two ways:
//! under libFuzzer (`fuzz/fuzz_targets/*.rs`, nightly, `cargo fuzz run`) and on stable in
//! the smoke test `tests/rust/fuzz_smoke.rs`, which replays the checked-in corpus plus
//! deterministic mutations on every `make test`.
//!
//! Each check returns `Err(Violation)` when the library broke a promise without panicking:
//! an error that does not name its file, a non-finite number in an `Ok` result, an IK answer
//! whose forward kinematics misses the pose. A panic inside the library is the other kind of
//! failure; libFuzzer's panic hook aborts on it, even where the library catches it itself
//! (the third-party parsers run under `catch_unwind`), so a caught panic is reported too, and
//! the smoke test installs a hook that does the same.
//!
//! Nothing here touches the file system: the readers are called through their in-memory entry
//! points with a label standing in for the file name.
//!
//! Not published and not part of the wheel.

#![warn(missing_docs)]

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use grasp_core::arm::urdf::UrdfChain;
use grasp_core::arm::{
    pose_from_matrix, ArmModel, ArmParameters, ConfigurationSet, JointRange, Joints, Margins,
    PsiParametrisation, PsiPolicy, SolveOptions, ToolTransform, JOINT_COUNT,
};
use grasp_core::log::EpisodeLog;
use grasp_core::objects::urdf_object::{parse_object_urdf, ObjectUrdf, MAX_FRICTION};
use grasp_core::objects::{
    decompose, parse_with_repairs, LoadOptions, MeshError, MeshFormat, RepairReport, TriangleMesh,
    VhacdParams, VoxelFill,
};
use grasp_core::policy::{npz, MlpPolicy};

/// A promise the library broke on one input (a panic is reported by the panic hook instead).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{0}")]
pub struct Violation(pub String);

/// The signature every check has.
pub type Check = fn(&[u8]) -> Result<(), Violation>;

/// Every check by its cargo-fuzz target name, in the order of `fuzz/Cargo.toml`.
pub const TARGETS: [(&str, Check); 8] = [
    ("fuzz_urdf", urdf),
    ("fuzz_urdf_object", urdf_object),
    ("fuzz_mesh_obj", mesh_obj),
    ("fuzz_mesh_stl", mesh_stl),
    ("fuzz_mesh_ply", mesh_ply),
    ("fuzz_mcap", mcap),
    ("fuzz_policy_npz", policy_npz),
    ("fuzz_ik", ik),
];

/// Label the URDF check gives its input, so error messages can be checked for it.
pub const URDF_LABEL: &str = "fuzz-input.urdf";
/// Label the object URDF check gives its input.
pub const URDF_OBJECT_LABEL: &str = "fuzz-input-object.urdf";
/// Label of the OBJ input.
pub const OBJ_LABEL: &str = "fuzz-input.obj";
/// Label of the STL input.
pub const STL_LABEL: &str = "fuzz-input.stl";
/// Label of the PLY input.
pub const PLY_LABEL: &str = "fuzz-input.ply";
/// Label of the MCAP input.
pub const MCAP_LABEL: &str = "fuzz-input.mcap";
/// Label of the policy input.
pub const NPZ_LABEL: &str = "fuzz-input.npz";

/// Tolerance of the FK(IK(pose)) round trip, metres and radians.
pub const IK_ROUND_TRIP_TOLERANCE: f64 = 1e-6;

fn violation(message: String) -> Result<(), Violation> {
    Err(Violation(message))
}

fn ensure(ok: bool, message: impl FnOnce() -> String) -> Result<(), Violation> {
    if ok {
        Ok(())
    } else {
        violation(message())
    }
}

fn names_file(error: &impl std::fmt::Display, label: &str) -> Result<(), Violation> {
    let text = error.to_string();
    ensure(text.contains(label), || {
        format!("error does not name the file {label:?}: {text}")
    })
}

// ---------------------------------------------------------------------------------------------
// URDF

/// The values of `name="..."` on `<link` elements, as far as a lexical scan finds them (the
/// check must not parse with urdf-rs itself: that would bypass the loader's own guards).
fn link_names(text: &str) -> Vec<&str> {
    let mut names = Vec::new();
    for part in text.split("<link").skip(1).take(64) {
        let head = &part[..part.find('>').unwrap_or(part.len())];
        if let Some(start) = head.find("name=\"") {
            let rest = &head[start + 6..];
            if let Some(end) = rest.find('"') {
                names.push(&rest[..end]);
            }
        }
    }
    names
}

/// URDF text (UTF-8, lossy) through [`UrdfChain::from_named_str`] for a few base/tip pairs;
/// an `Ok` chain must evaluate to finite poses and refuse bad joint vectors.
pub fn urdf(data: &[u8]) -> Result<(), Violation> {
    let text = String::from_utf8_lossy(data);
    let names = link_names(&text);
    let mut pairs: Vec<(&str, &str)> = vec![("iiwa_link_0", "iiwa_link_flange")];
    if let (Some(first), Some(last)) = (names.first(), names.last()) {
        pairs.push((first, last));
        pairs.push((first, names[names.len() / 2]));
    }
    for (base, tip) in pairs {
        match UrdfChain::from_named_str(&text, URDF_LABEL, base, tip) {
            Err(e) => names_file(&e, URDF_LABEL)?,
            Ok(chain) => check_chain(&chain)?,
        }
    }
    Ok(())
}

fn check_chain(chain: &UrdfChain) -> Result<(), Violation> {
    let n = chain.dof();
    ensure(
        chain.joints().len() == n && chain.joint_limits().len() == n,
        || "joint lists disagree with dof()".into(),
    )?;
    for j in chain.joints() {
        ensure(
            j.axis.iter().all(|v| v.is_finite()) && (j.axis.norm() - 1.0).abs() < 1e-9,
            || format!("joint {} has a non-unit axis {:?}", j.name, j.axis),
        )?;
        ensure(
            // NaN fails the comparison too, as it must: the loader refuses NaN limits.
            j.range.lower <= j.range.upper,
            || format!("joint {} has reversed or NaN limits {:?}", j.name, j.range),
        )?;
    }
    // Zero, the middle of each finite range, and the ends of the finite ranges.
    let mid: Vec<f64> = chain
        .joint_limits()
        .iter()
        .map(|r| {
            let m = 0.5 * (r.lower + r.upper);
            if m.is_finite() {
                m
            } else {
                0.0
            }
        })
        .collect();
    let ends: Vec<f64> = chain
        .joint_limits()
        .iter()
        .map(|r| if r.upper.is_finite() { r.upper } else { 1.0 })
        .collect();
    for q in [vec![0.0; n], mid, ends] {
        match chain.forward(&q) {
            Ok(pose) => ensure(
                pose.translation.vector.iter().all(|v| v.is_finite())
                    && pose.rotation.coords.iter().all(|v| v.is_finite()),
                || format!("forward({q:?}) is not finite: {pose:?}"),
            )?,
            // Only overflow of huge (finite) limits may fail here.
            Err(e) => ensure(e.to_string().contains("finite"), || {
                format!("forward({q:?}) failed: {e}")
            })?,
        }
    }
    ensure(chain.forward(&vec![0.0; n + 1]).is_err(), || {
        "forward accepted a joint vector of the wrong length".into()
    })?;
    if n > 0 {
        let mut q = vec![0.0; n];
        q[n - 1] = f64::NAN;
        ensure(chain.forward(&q).is_err(), || "forward accepted NaN".into())?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Object URDFs

/// Object URDF text (UTF-8, lossy) through [`parse_object_urdf`]: every error names the file;
/// an `Ok` object has a plain relative mesh path, positive finite scale factors, a finite
/// origin, a positive finite mass and a friction in [0, 10] where it has them, and its mesh
/// file (for a URDF at `/fuzz/pkg/urdf/object.urdf`) lies under `/fuzz` without `..`.
pub fn urdf_object(data: &[u8]) -> Result<(), Violation> {
    let text = String::from_utf8_lossy(data);
    match parse_object_urdf(&text, URDF_OBJECT_LABEL) {
        Err(e) => names_file(&e, URDF_OBJECT_LABEL),
        Ok(object) => check_object_urdf(&object),
    }
}

fn check_object_urdf(u: &ObjectUrdf) -> Result<(), Violation> {
    use std::path::{Component, Path};
    let plain = |p: &Path| p.components().all(|c| matches!(c, Component::Normal(_)));
    ensure(
        plain(&u.mesh_path) && u.mesh_path.components().next().is_some(),
        || format!("mesh path {:?} is not a plain relative path", u.mesh_path),
    )?;
    ensure(u.scale.iter().all(|s| s.is_finite() && *s > 0.0), || {
        format!("scale {:?} is not positive and finite", u.scale)
    })?;
    ensure(
        u.origin.translation.vector.iter().all(|v| v.is_finite())
            && u.origin.rotation.coords.iter().all(|v| v.is_finite()),
        || format!("origin {:?} is not finite", u.origin),
    )?;
    ensure(u.mass.is_none_or(|m| m.is_finite() && m > 0.0), || {
        format!("mass {:?} is not positive and finite", u.mass)
    })?;
    ensure(
        u.friction
            .is_none_or(|f| f.is_finite() && (0.0..=MAX_FRICTION).contains(&f)),
        || format!("friction {:?} is outside [0, {MAX_FRICTION}]", u.friction),
    )?;
    let file = u.mesh_file(Path::new("/fuzz/pkg/urdf/object.urdf"));
    ensure(
        file.starts_with("/fuzz") && plain(file.strip_prefix("/").unwrap_or(&file)),
        || format!("mesh file {} leaves the model's folder", file.display()),
    )
}

// ---------------------------------------------------------------------------------------------
// Meshes

/// Limits small enough that no input of a fuzzer's size can ask for much memory: the repairing
/// loader at two scales (once requiring a closed result), and the strict one.
fn fuzz_options() -> [LoadOptions; 3] {
    let base = LoadOptions {
        max_file_bytes: 1 << 20,
        max_vertices: 100_000,
        max_triangles: 100_000,
        ..LoadOptions::default()
    };
    [
        base.clone(),
        LoadOptions {
            unit_scale: 0.001,
            require_watertight: true,
            ..base.clone()
        },
        LoadOptions {
            repair: false,
            drop_degenerate: true,
            ..base
        },
    ]
}

/// Largest mesh handed on to V-HACD (the decomposition costs orders of magnitude more per call
/// than the parsers, even at the smallest resolution).
const MAX_DECOMPOSED_TRIANGLES: usize = 64;

/// What a repaired mesh promises: no repeated corner, no triangle twice, every vertex used,
/// and a report that agrees with the mesh.
fn check_repaired(mesh: &TriangleMesh, report: &RepairReport) -> Result<(), Violation> {
    let mut seen = std::collections::HashSet::new();
    let mut used = vec![false; mesh.vertices.len()];
    for t in &mesh.triangles {
        ensure(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], || {
            format!("repaired mesh keeps a triangle with a repeated corner {t:?}")
        })?;
        let mut key = *t;
        key.sort_unstable();
        ensure(seen.insert(key), || {
            format!("repaired mesh keeps the triangle {t:?} twice")
        })?;
        for &i in t {
            used[i as usize] = true;
        }
    }
    ensure(used.iter().all(|&u| u), || {
        "repaired mesh keeps an unused vertex".into()
    })?;
    ensure(report.repaired, || {
        "repair report says it did not run".into()
    })?;
    ensure(report.watertight == mesh.is_watertight(), || {
        format!(
            "repair report says watertight = {}, the mesh's topology {:?}",
            report.watertight,
            mesh.topology()
        )
    })?;
    ensure(
        report.closed_parts <= report.parts && report.filled_holes <= report.holes,
        || format!("inconsistent repair report {report:?}"),
    )?;
    Ok(())
}

/// What to re-read a written mesh with: the same checks at scale 1, no holes closed (so that a
/// repaired mesh, re-read, must come back unchanged).
fn reread_options(options: &LoadOptions) -> LoadOptions {
    LoadOptions {
        unit_scale: 1.0,
        drop_degenerate: false,
        max_hole_fraction: 0.0,
        ..options.clone()
    }
}

fn check_mesh(
    label: &str,
    result: Result<(TriangleMesh, RepairReport), MeshError>,
    options: &LoadOptions,
    reparse: impl Fn(
        &TriangleMesh,
        &RepairReport,
    ) -> Option<Result<(TriangleMesh, RepairReport), MeshError>>,
    decompose_it: bool,
) -> Result<(), Violation> {
    let (mesh, report) = match result {
        Err(e) => {
            // A caught parser panic is a panic all the same (the hook reports it first).
            ensure(!matches!(e, MeshError::ParserPanic { .. }), || {
                format!("parser panic reported as an error: {e}")
            })?;
            return names_file(&e, label);
        }
        Ok(mesh) => mesh,
    };
    ensure(!mesh.triangles.is_empty(), || {
        "Ok mesh without triangles".into()
    })?;
    ensure(
        mesh.vertices
            .iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite())),
        || "Ok mesh with a non-finite vertex".into(),
    )?;
    let n = mesh.vertices.len();
    ensure(
        mesh.triangles
            .iter()
            .all(|t| t.iter().all(|&i| (i as usize) < n)),
        || "Ok mesh with an index out of range".into(),
    )?;
    let extent = mesh.aabb().extents().max();
    ensure(
        extent >= options.min_extent && extent <= options.max_extent,
        || format!("Ok mesh with extent {extent} outside the options"),
    )?;
    ensure(mesh.signed_volume().is_finite(), || {
        "Ok mesh with a non-finite volume".into()
    })?;
    let mass = mesh.unit_mass_properties();
    ensure(
        mass.mass.is_finite()
            && mass.center_of_mass.coords.iter().all(|c| c.is_finite())
            && mass.inertia.iter().all(|c| c.is_finite()),
        || format!("Ok mesh with non-finite mass properties {mass:?}"),
    )?;
    if options.repair {
        check_repaired(&mesh, &report)?;
    }
    if options.require_watertight {
        ensure(mesh.is_watertight(), || {
            "Ok mesh that was required closed is not".into()
        })?;
    }
    // What the library writes it must read back, and a repaired mesh must need no repair.
    match reparse(&mesh, &report) {
        None => {}
        Some(Ok((back, again))) => {
            ensure(back.triangles.len() == mesh.triangles.len(), || {
                format!(
                    "re-reading the written mesh gave {} triangles instead of {}",
                    back.triangles.len(),
                    mesh.triangles.len()
                )
            })?;
            if options.repair {
                ensure(again.is_unchanged(), || {
                    format!(
                        "a repaired mesh, written and read again, was repaired again: {again:?}"
                    )
                })?;
            }
        }
        Some(Err(e)) => return violation(format!("the written mesh does not read back: {e}")),
    }
    if decompose_it && mesh.triangles.len() <= MAX_DECOMPOSED_TRIANGLES {
        let params = VhacdParams {
            resolution: 8,
            max_convex_hulls: 4,
            plane_downsampling: 2,
            convex_hull_downsampling: 2,
            fill: if mesh.is_watertight() {
                VoxelFill::FloodFill
            } else {
                VoxelFill::SurfaceOnly
            },
            ..VhacdParams::default()
        };
        // V-HACD panics on some valid meshes; `decompose` contains that (quietly) and falls
        // back, or fails with an error that names the mesh like every other error.
        match decompose(label, &mesh, &params) {
            Ok(d) => {
                ensure(!d.hulls.is_empty(), || {
                    "Ok decomposition without hulls".into()
                })?;
                for h in &d.hulls {
                    ensure(h.volume().is_finite() && h.volume() >= 0.0, || {
                        format!("hull with volume {}", h.volume())
                    })?;
                }
            }
            Err(e) => names_file(&e, label)?,
        }
    }
    Ok(())
}

/// OBJ bytes through [`parse_with_repairs`] with three option sets; an `Ok` mesh must be
/// finite, indexable, within the options, repaired as promised, write back as OBJ that needs
/// no further repair, and decompose or fail by name.
pub fn mesh_obj(data: &[u8]) -> Result<(), Violation> {
    for (i, options) in fuzz_options().into_iter().enumerate() {
        let exact = reread_options(&options);
        check_mesh(
            OBJ_LABEL,
            parse_with_repairs(OBJ_LABEL, data, MeshFormat::Obj, &options),
            &options,
            |m, _| {
                Some(parse_with_repairs(
                    OBJ_LABEL,
                    m.to_obj_string().as_bytes(),
                    MeshFormat::Obj,
                    &exact,
                ))
            },
            // V-HACD costs a hundred times the parse: once per input is enough.
            i == 0,
        )?;
    }
    Ok(())
}

/// STL bytes (ASCII or binary) through [`parse_with_repairs`], checked like [`mesh_obj`]; the
/// written binary STL must read back when the input was read at scale 1 and nothing was added
/// (f32 coordinates, exact).
pub fn mesh_stl(data: &[u8]) -> Result<(), Violation> {
    for (i, options) in fuzz_options().into_iter().enumerate() {
        let exact = reread_options(&options);
        let scaled = options.unit_scale != 1.0;
        check_mesh(
            STL_LABEL,
            parse_with_repairs(STL_LABEL, data, MeshFormat::Stl, &options),
            &options,
            |m, report| {
                // Scaled coordinates, and the centres of closed holes, are no longer f32-exact;
                // writing rounds them, which may legitimately merge vertices.
                (!scaled && report.added_triangles == 0).then(|| {
                    parse_with_repairs(STL_LABEL, &m.to_binary_stl(), MeshFormat::Stl, &exact)
                })
            },
            i == 0,
        )?;
    }
    Ok(())
}

/// PLY bytes (ASCII or binary of either byte order) through [`parse_with_repairs`], checked
/// like [`mesh_obj`]; the written PLY (binary little- or big-endian or ASCII, by option set:
/// doubles, so exact) must read back.
pub fn mesh_ply(data: &[u8]) -> Result<(), Violation> {
    for (i, options) in fuzz_options().into_iter().enumerate() {
        let exact = reread_options(&options);
        check_mesh(
            PLY_LABEL,
            parse_with_repairs(PLY_LABEL, data, MeshFormat::Ply, &options),
            &options,
            |m, _| {
                let bytes = match i {
                    0 => m.to_binary_ply(false),
                    1 => m.to_binary_ply(true),
                    _ => m.to_ascii_ply().into_bytes(),
                };
                Some(parse_with_repairs(
                    PLY_LABEL,
                    &bytes,
                    MeshFormat::Ply,
                    &exact,
                ))
            },
            i == 0,
        )?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// MCAP

/// MCAP bytes through [`EpisodeLog::from_bytes`]; an `Ok` log is summarised, printed and
/// every accessor run, and every error must name the file.
pub fn mcap(data: &[u8]) -> Result<(), Violation> {
    let log = match EpisodeLog::from_bytes(data, MCAP_LABEL) {
        Err(e) => return names_file(&e, MCAP_LABEL),
        Ok(log) => log,
    };
    let summary = log.summary();
    let _ = summary.to_string();
    ensure(
        summary.duration_s.is_finite() && summary.duration_s >= 0.0,
        || format!("duration {}", summary.duration_s),
    )?;
    let counted: u64 = summary.channels.iter().map(|c| c.messages).sum();
    ensure(counted == summary.messages, || {
        format!(
            "{} messages in the channels, {} in all",
            counted, summary.messages
        )
    })?;
    if let Err(e) = log.episode_header() {
        names_file(&e, MCAP_LABEL)?;
    }
    for topic in log.topics() {
        for m in log.messages(topic) {
            ensure(m.topic == topic, || "message on the wrong topic".into())?;
        }
        if let Err(e) = log.decode::<serde_json::Value>(topic) {
            names_file(&e, MCAP_LABEL)?;
        }
    }
    for result in [
        log.actions().map(|_| ()),
        log.observations().map(|_| ()),
        log.body_poses().map(|_| ()),
    ] {
        if let Err(e) = result {
            names_file(&e, MCAP_LABEL)?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Native policies

/// `.npz` bytes through [`MlpPolicy::from_npz_bytes`] (and the bare array reader); an `Ok`
/// policy must act on finite observations with finite actions in [-1, 1] or a typed error.
pub fn policy_npz(data: &[u8]) -> Result<(), Violation> {
    if let Err(e) = npz::read_npz_bytes(data, NPZ_LABEL) {
        names_file(&e, NPZ_LABEL)?;
    }
    // The member parser on its own too: the raw bytes are often close to a .npy array.
    let _ = npz::parse_npy(data);
    let policy = match MlpPolicy::from_npz_bytes(data, NPZ_LABEL) {
        Err(e) => return names_file(&e, NPZ_LABEL),
        Ok(p) => p,
    };
    let d = policy.observation_dim();
    let widths = policy.widths();
    ensure(
        widths.first() == Some(&d) && widths.last() == Some(&policy.action_dim()),
        || format!("widths {widths:?} disagree with the dimensions"),
    )?;
    // Zeros, a ramp from the input bytes, and large values.
    let ramp: Vec<f32> = (0..d)
        .map(|i| f32::from(data.get(i).copied().unwrap_or(0)) / 16.0 - 8.0)
        .collect();
    for obs in [vec![0.0f32; d], ramp, vec![1e30f32; d]] {
        match policy.act(&obs) {
            Ok(a) => ensure(
                a.len() == policy.action_dim() && a.iter().all(|v| v.is_finite() && v.abs() <= 1.0),
                || format!("act gave {a:?}"),
            )?,
            // The only acceptable refusal of a finite observation: an overflow, named so.
            Err(e) => ensure(e.to_string().contains("overflow"), || {
                format!("act refused a finite observation: {e}")
            })?,
        }
    }
    let mut nan = vec![0.0f32; d];
    if let Some(v) = nan.last_mut() {
        *v = f32::NAN;
    }
    ensure(policy.act(&nan).is_err(), || "act accepted NaN".into())?;
    ensure(policy.act(&vec![0.0; d + 1]).is_err(), || {
        "act accepted an observation of the wrong length".into()
    })?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Inverse kinematics

/// Reads numbers from fuzzer bytes: now raw bit patterns (NaN, infinities, subnormals,
/// 1e308), now special values, mostly values in a plausible range, so that most inputs reach
/// the interesting parts of the IK rather than its finiteness checks.
struct Numbers<'a> {
    data: &'a [u8],
    pos: usize,
}

const SPECIAL: [f64; 16] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    1e-12,
    -1e-12,
    PI,
    -PI,
    PI / 2.0,
    1e300,
    1.0 + f64::EPSILON,
];

impl Numbers<'_> {
    fn byte(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }

    fn raw(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for v in &mut b {
            *v = self.byte();
        }
        f64::from_le_bytes(b)
    }

    /// A value near `[-scale, scale]`, or now and then a raw or special one.
    fn value(&mut self, scale: f64) -> f64 {
        let tag = self.byte();
        match tag % 16 {
            0 => self.raw(),
            1 => SPECIAL[usize::from(self.byte()) % SPECIAL.len()],
            _ => {
                let v = i16::from_le_bytes([self.byte(), self.byte()]);
                f64::from(v) / 32768.0 * scale
            }
        }
    }

    fn joints(&mut self, scale: f64) -> Joints {
        let mut q = [0.0; JOINT_COUNT];
        for v in &mut q {
            *v = self.value(scale);
        }
        q
    }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// The arm the IK check uses: the iiwa 14, or (by the input's choice) one built from fuzzed
/// parameters, which must be refused or behave.
fn fuzz_arm(n: &mut Numbers) -> Result<Option<ArmModel>, Violation> {
    let choice = n.byte() % 4;
    let arm = match choice {
        0 | 1 => ArmModel::iiwa14(),
        2 => {
            let tool = ToolTransform {
                rotation_about_x: n.value(PI),
                offset_z: n.value(0.5),
            };
            match ArmModel::iiwa14().with_tool(tool) {
                Ok(arm) => arm,
                Err(_) => return Ok(None),
            }
        }
        _ => {
            let mut p = ArmParameters::iiwa14();
            p.base_to_shoulder += n.value(0.2);
            p.shoulder_to_elbow += n.value(0.2);
            p.elbow_to_wrist += n.value(0.2);
            p.wrist_to_flange += n.value(0.1);
            let k = usize::from(n.byte()) % JOINT_COUNT;
            p.joint_limits[k] = JointRange {
                lower: n.value(PI),
                upper: n.value(PI),
            };
            match ArmModel::new(p) {
                Ok(arm) => arm,
                Err(_) => return Ok(None),
            }
        }
    };
    Ok(Some(arm))
}

/// Compares the tool pose of `q` with `pose`.
fn round_trip(
    arm: &ArmModel,
    q: &Joints,
    pose: &Isometry3<f64>,
    what: &str,
) -> Result<(), Violation> {
    ensure(finite(q), || format!("{what} gave non-finite joints {q:?}"))?;
    let fk = match arm.tool_pose(q) {
        Ok(p) => p,
        Err(e) => return violation(format!("{what}: FK of its own joints {q:?} failed: {e}")),
    };
    let dp = (fk.translation.vector - pose.translation.vector).norm();
    let dr = fk.rotation.angle_to(&pose.rotation);
    ensure(
        dp <= IK_ROUND_TRIP_TOLERANCE && dr <= IK_ROUND_TRIP_TOLERANCE,
        || {
            format!(
                "{what}: FK(IK(pose)) misses the pose by {dp:.3e} m / {dr:.3e} rad \
                 (joints {q:?}, pose {pose:?})"
            )
        },
    )
}

fn within_limits(arm: &ArmModel, q: &Joints) -> bool {
    q.iter()
        .zip(arm.joint_limits())
        .all(|(v, r)| *v >= r.lower && *v <= r.upper)
}

/// The target pose of the IK check, built one of three ways (or `None` when the input asks
/// for a pose the API cannot even be given, such as a rotation matrix `pose_from_matrix`
/// refuses, which is itself checked).
fn fuzz_pose(arm: &ArmModel, n: &mut Numbers) -> Result<Option<Isometry3<f64>>, Violation> {
    match n.byte() % 3 {
        // Translation and quaternion.
        0 => {
            let t = Vector3::new(n.value(1.0), n.value(1.0), n.value(1.0) + 0.4);
            let q = Quaternion::new(n.value(1.0), n.value(1.0), n.value(1.0), n.value(1.0));
            let rotation = if finite(q.coords.as_slice()) {
                match UnitQuaternion::try_new(q, 1e-9) {
                    Some(r) => r,
                    None => return Ok(None),
                }
            } else {
                // A non-finite rotation must be refused by every entry point below.
                UnitQuaternion::new_unchecked(q)
            };
            Ok(Some(Isometry3::from_parts(Translation3::from(t), rotation)))
        }
        // A homogeneous matrix through the checked converter, slightly perturbed.
        1 => {
            let axis = Vector3::new(n.value(1.0), n.value(1.0), n.value(1.0));
            let angle = n.value(PI);
            let r = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
            let mut m: Matrix4<f64> = Isometry3::from_parts(
                Translation3::new(n.value(1.0), n.value(1.0), n.value(1.0)),
                r,
            )
            .to_homogeneous();
            let (i, j) = (usize::from(n.byte()) % 4, usize::from(n.byte()) % 4);
            m[(i, j)] += n.value(2e-6);
            match pose_from_matrix(&m) {
                Ok(pose) => {
                    ensure(
                        finite(pose.translation.vector.as_slice())
                            && finite(pose.rotation.coords.as_slice()),
                        || format!("pose_from_matrix accepted {m:?} as {pose:?}"),
                    )?;
                    Ok(Some(pose))
                }
                Err(_) => Ok(None),
            }
        }
        // The tool pose of a joint vector (reachable by construction when finite).
        _ => {
            let q = n.joints(3.2);
            match arm.tool_pose(&q) {
                Ok(pose) => Ok(Some(pose)),
                Err(_) => {
                    ensure(!finite(&q), || {
                        format!("tool_pose refused finite joints {q:?}")
                    })?;
                    Ok(None)
                }
            }
        }
    }
}

/// Arbitrary bytes as an arm, a pose, joints, a configuration set, an arm angle, margins
/// and options, through `arm_angle`, `ik_unbounded`, `ik`, `feasible_psi` and `solve`: no
/// panic, finite results or typed errors, and every `Ok` result within
/// [`IK_ROUND_TRIP_TOLERANCE`] of its pose under forward kinematics.
pub fn ik(data: &[u8]) -> Result<(), Violation> {
    let mut n = Numbers { data, pos: 0 };
    let Some(arm) = fuzz_arm(&mut n)? else {
        return Ok(());
    };

    // Joints -> (CS, psi) -> pose -> IK must come back to the same joints away from the
    // singularities.
    let q = n.joints(3.2);
    if let Ok((cs, psi)) = arm.arm_angle(&q) {
        ensure(psi.is_finite() && finite(&q), || {
            format!("arm_angle({q:?}) = {psi} for non-finite input or output")
        })?;
        if let Ok(pose) = arm.tool_pose(&q) {
            match arm.ik_unbounded(&pose, cs, psi) {
                Ok(back) => {
                    round_trip(
                        &arm,
                        &back,
                        &pose,
                        "ik_unbounded(tool_pose(q), arm_angle(q))",
                    )?;
                }
                Err(e) => {
                    // Only a (near-)singular configuration may fail to come back.
                    let singular = [q[1], q[3], q[5]].iter().any(|v| v.sin().abs() < 1e-3);
                    ensure(singular, || {
                        format!("IK of the pose of {q:?} (cs {cs}, psi {psi}) failed: {e}")
                    })?;
                }
            }
        }
    }

    let Some(pose) = fuzz_pose(&arm, &mut n)? else {
        return Ok(());
    };
    let cs = ConfigurationSet::all()[usize::from(n.byte()) % 8];
    let psi = n.value(1.5 * PI);
    let pose_finite =
        finite(pose.translation.vector.as_slice()) && finite(pose.rotation.coords.as_slice());

    if let Ok(q) = arm.ik_unbounded(&pose, cs, psi) {
        round_trip(&arm, &q, &pose, "ik_unbounded")?;
    }
    if let Ok(q) = arm.ik(&pose, cs, psi) {
        round_trip(&arm, &q, &pose, "ik")?;
        ensure(within_limits(&arm, &q), || {
            format!("ik gave {q:?} outside the limits")
        })?;
    }
    if !pose_finite {
        ensure(arm.ik_unbounded(&pose, cs, 0.0).is_err(), || {
            "ik accepted a non-finite pose".into()
        })?;
    }

    let margins = Margins {
        joint_limit: n.value(0.3).abs(),
        singularity: n.value(0.3).abs(),
    };
    if let Ok(feasible) = arm.feasible_psi(&pose, cs, &margins) {
        for arc in &feasible.intervals {
            ensure(
                arc.lower.is_finite()
                    && arc.upper.is_finite()
                    && arc.lower <= arc.upper
                    && arc.upper - arc.lower <= 2.0 * PI + 1e-9,
                || format!("feasible arc {arc:?}"),
            )?;
        }
        // The middle of every arc wide enough to be robust must give feasible joints.
        for arc in feasible.intervals.iter().filter(|a| a.width() > 1e-6) {
            let mid = arc.midpoint();
            match arm.ik_unbounded(&pose, cs, mid) {
                Ok(q) => {
                    round_trip(&arm, &q, &pose, "ik at a feasible arm angle")?;
                    let relaxed = Margins {
                        joint_limit: (margins.joint_limit - 1e-9).max(0.0),
                        singularity: (margins.singularity - 1e-9).max(0.0),
                    };
                    ensure(
                        PsiParametrisation::joints_feasible(&arm, &q, &relaxed),
                        || {
                            format!(
                                "psi {mid} of feasible arc {arc:?} gives joints {q:?} \
                                     outside the margins {margins:?}"
                            )
                        },
                    )?;
                }
                Err(e) => {
                    return violation(format!(
                        "psi {mid} of feasible arc {arc:?} has no IK solution: {e}"
                    ))
                }
            }
        }
    }

    let previous = if n.byte().is_multiple_of(2) {
        [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
    } else {
        n.joints(3.2)
    };
    let options = SolveOptions {
        policy: if n.byte().is_multiple_of(2) {
            PsiPolicy::Midpoint
        } else {
            PsiPolicy::NearestFeasible
        },
        margins,
        allow_cs_switch: n.byte().is_multiple_of(2),
    };
    if let Ok(solution) = arm.solve(&pose, &previous, &options) {
        round_trip(&arm, &solution.joints, &pose, "solve")?;
        ensure(within_limits(&arm, &solution.joints), || {
            format!("solve gave {:?} outside the limits", solution.joints)
        })?;
        ensure(
            solution.psi.is_finite() && solution.previous_psi.is_finite(),
            || {
                format!(
                    "solve gave psi {} / {}",
                    solution.psi, solution.previous_psi
                )
            },
        )?;
    }
    if !pose_finite {
        ensure(arm.solve(&pose, &previous, &options).is_err(), || {
            "solve accepted a non-finite pose".into()
        })?;
    }
    Ok(())
}
