//! Object sources: a user's mesh files, folders (dataset layouts), manifests and object URDFs
//! as task objects; names, digests, splits and the safety rules of the URDF reader. Every
//! test writes its own files.

use std::path::{Path, PathBuf};

use grasp_core::arm::urdf::{MAX_URDF_BYTES, MAX_URDF_DEPTH};
use grasp_core::objects::source::{check_split, resolve_entries, scan_folder, MAX_FOLDER_OBJECTS};
use grasp_core::objects::{
    DecompositionCache, ObjectEntry, ObjectGeometry, ResolvedEntry, SourceError, SourceObject,
    TriangleMesh, VhacdParams,
};
use grasp_core::task::{TaskConfig, TaskModels};
use nalgebra::Vector3;

fn write(dir: &Path, rel: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A closed box as OBJ text, edges in file units.
fn box_obj(x: f64, y: f64, z: f64) -> String {
    TriangleMesh::cuboid(Vector3::new(x, y, z)).to_obj_string()
}

fn entries(json: &str) -> Vec<ObjectEntry> {
    serde_json::from_str(json).unwrap()
}

fn resolve(json: &str) -> Result<Vec<ResolvedEntry>, SourceError> {
    resolve_entries(&entries(json), Path::new(""), "objects")
}

fn objects(resolved: &[ResolvedEntry]) -> Vec<&SourceObject> {
    resolved
        .iter()
        .filter_map(|r| match r {
            ResolvedEntry::Object(o) => Some(&**o),
            ResolvedEntry::Name { .. } => None,
        })
        .collect()
}

fn extents(o: &SourceObject) -> [f64; 3] {
    match o.spec(&VhacdParams::default()).unwrap().geometry {
        ObjectGeometry::Mesh { mesh, .. } => {
            let e = mesh.aabb().extents();
            [e.x, e.y, e.z]
        }
        ObjectGeometry::Compound(_) => panic!("a file object has a mesh"),
    }
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

fn json_path(p: &Path) -> String {
    serde_json::to_string(&p.display().to_string()).unwrap()
}

#[test]
fn a_dataset_shaped_folder_gives_one_object_per_folder_in_sorted_order() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cube = box_obj(0.05, 0.05, 0.05);
    // YCB: several variants per object, google_16k preferred.
    write(
        d,
        "002_master_chef_can/google_16k/textured.obj",
        cube.as_bytes(),
    );
    write(
        d,
        "002_master_chef_can/poisson/textured.obj",
        cube.as_bytes(),
    );
    write(d, "002_master_chef_can/tsdf/textured.obj", cube.as_bytes());
    write(d, "003_cracker_box/poisson/textured.obj", cube.as_bytes());
    // Google Scanned Objects.
    write(d, "gso_mug/meshes/model.obj", cube.as_bytes());
    write(d, "gso_mug/materials/textures/texture.png", b"not a mesh");
    // A folder with a single mesh file, wherever it lies in it.
    write(
        d,
        "duck/parts/duck.stl",
        &TriangleMesh::cuboid(Vector3::new(0.04, 0.03, 0.02)).to_binary_stl(),
    );
    // Plain files: one object each, named by their path.
    write(d, "loose.obj", cube.as_bytes());
    write(d, "shelf/a.obj", cube.as_bytes());
    write(d, "shelf/B.OBJ", cube.as_bytes());
    write(d, ".hidden/c.obj", cube.as_bytes());
    write(d, "notes.txt", b"ignored");
    let found = scan_folder(d, "test").unwrap();
    let names: Vec<&str> = found.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "loose",
            "002_master_chef_can",
            "003_cracker_box",
            "duck",
            "gso_mug",
            "shelf/B",
            "shelf/a"
        ]
    );
    assert!(found[1].1.ends_with("google_16k/textured.obj"));
    assert!(found[2].1.ends_with("poisson/textured.obj"));
    // Through an entry, with a name prefix, every file hashed and the order kept.
    let r = resolve(&format!(
        r#"["cube_40", {{"dir": {}, "name": "ycb", "fit_extent": 0.08}}, "procedural"]"#,
        json_path(d)
    ))
    .unwrap();
    assert_eq!(r.len(), 9);
    assert!(matches!(&r[0], ResolvedEntry::Name { name, entry: 0 } if name == "cube_40"));
    assert!(matches!(&r[8], ResolvedEntry::Name { name, entry: 2 } if name == "procedural"));
    let objs = objects(&r);
    assert_eq!(objs[1].name, "ycb/002_master_chef_can");
    assert!(objs
        .iter()
        .all(|o| o.entry == 1 && o.digest.starts_with("sha256:")));
    // The same bytes give the same digest, whatever the path.
    assert_eq!(objs[0].mesh_digest, objs[1].mesh_digest);
}

#[test]
fn a_collection_of_one_dataset_object_names_the_object_not_the_collection() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "ycb/003_cracker_box/google_16k/textured.obj",
        box_obj(0.05, 0.05, 0.05).as_bytes(),
    );
    let found = scan_folder(d, "test").unwrap();
    let names: Vec<&str> = found.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["ycb/003_cracker_box"]);
}

#[test]
fn y_up_files_are_turned_and_millimetre_files_fitted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 20 x 60 x 40 mm, tall along y (a y-up export), in millimetres.
    let mm = write(d, "tall_y.obj", box_obj(20.0, 60.0, 40.0).as_bytes());
    let r = resolve(&format!(
        r#"[{{"mesh": {p}, "fit_extent": 0.06}}, {{"mesh": {p}, "name": "up", "fit_extent": 0.06, "up": "y"}},
           {{"mesh": {p}, "name": "scaled", "scale": 0.001}}, {{"mesh": {p}, "name": "stretched", "scale": [0.001, 0.002, 0.001]}}]"#,
        p = json_path(&mm)
    ))
    .unwrap();
    let o = objects(&r);
    assert!(
        close(extents(o[0]), [0.02, 0.06, 0.04]),
        "{:?}",
        extents(o[0])
    );
    // +90 degrees about x: y becomes z, z becomes -y.
    assert!(
        close(extents(o[1]), [0.02, 0.04, 0.06]),
        "{:?}",
        extents(o[1])
    );
    assert!(
        close(extents(o[2]), [0.02, 0.06, 0.04]),
        "{:?}",
        extents(o[2])
    );
    assert!(
        close(extents(o[3]), [0.02, 0.12, 0.04]),
        "{:?}",
        extents(o[3])
    );
    // Millimetres read as metres are 60 m: refused, naming the file and the unit.
    let r = resolve(&format!(r#"[{{"mesh": {}}}]"#, json_path(&mm))).unwrap();
    let e = objects(&r)[0]
        .spec(&VhacdParams::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tall_y.obj") && e.contains("check the unit scale"),
        "{e}"
    );
}

#[test]
fn an_object_urdf_gives_its_mesh_scale_mass_and_friction() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "mug/meshes/mug.obj",
        box_obj(80.0, 80.0, 95.0).as_bytes(),
    );
    let urdf = write(
        d,
        "mug/mug.urdf",
        br#"<?xml version="1.0"?>
<robot name="my_mug">
  <link name="base_link">
    <contact><lateral_friction value="0.7"/></contact>
    <inertial><mass value="0.3"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><mesh filename="meshes/mug.obj" scale="0.001 0.001 0.001"/></geometry></visual>
    <collision><geometry><mesh filename="package://mug/meshes/mug.obj" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
</robot>"#,
    );
    let r = resolve(&format!(r#"[{{"urdf": {}}}]"#, json_path(&urdf))).unwrap();
    let o = objects(&r)[0];
    assert_eq!(o.name, "my_mug");
    assert!(o.mesh.ends_with("mug/meshes/mug.obj"));
    let spec = o.spec(&VhacdParams::default()).unwrap();
    assert_eq!(spec.mass, Some(0.3));
    assert_eq!(spec.material.friction, 0.7);
    let model = spec.build(None).unwrap();
    assert!((model.mass_properties.mass - 0.3).abs() < 1e-12);
    let e = model.aabb.extents();
    assert!(
        (e.z - 0.095).abs() < 0.005 && (e.x - 0.08).abs() < 0.005,
        "{e}"
    );
    // The entry's own values win over the URDF's.
    let r = resolve(&format!(
        r#"[{{"urdf": {}, "name": "heavy_mug", "mass": 0.9, "friction": 0.2}}]"#,
        json_path(&urdf)
    ))
    .unwrap();
    let spec = objects(&r)[0].spec(&VhacdParams::default()).unwrap();
    assert_eq!(
        (spec.name.as_str(), spec.mass, spec.material.friction),
        ("heavy_mug", Some(0.9), 0.2)
    );
}

#[test]
fn hostile_object_urdfs_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "secret.obj", box_obj(0.05, 0.05, 0.05).as_bytes());
    let urdf_with = |mesh: &str| {
        format!(
            r#"<robot name="r"><link name="l"><collision><geometry><mesh filename="{mesh}"/></geometry></collision></link></robot>"#
        )
    };
    let escaping = write(d, "objs/escape.urdf", urdf_with("../secret.obj").as_bytes());
    let packaged = write(
        d,
        "objs/package.urdf",
        urdf_with("package://objs/../../secret.obj").as_bytes(),
    );
    let absolute = write(
        d,
        "objs/absolute.urdf",
        urdf_with(&d.join("secret.obj").display().to_string()).as_bytes(),
    );
    for (path, why) in [
        (&escaping, "climbs out of the folder"),
        (&packaged, "climbs out of the folder"),
        (&absolute, "absolute path"),
    ] {
        let e = resolve(&format!(r#"[{{"urdf": {}}}]"#, json_path(path)))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&path.display().to_string()) && e.contains(why),
            "{e}"
        );
        assert!(e.contains("must lie inside its folder"), "{e}");
    }
    let deep = write(
        d,
        "objs/deep.urdf",
        format!(
            "<robot name=\"r\">{}{}</robot>",
            "<link>".repeat(MAX_URDF_DEPTH + 2),
            "</link>".repeat(MAX_URDF_DEPTH + 2)
        )
        .as_bytes(),
    );
    let e = resolve(&format!(r#"[{{"urdf": {}}}]"#, json_path(&deep)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("deep.urdf") && e.contains("nested more than"),
        "{e}"
    );
    // Oversize: refused from its size alone (a sparse file: nothing is written or read).
    let huge = d.join("objs/huge.urdf");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(MAX_URDF_BYTES + 1)
        .unwrap();
    let e = resolve(&format!(r#"[{{"urdf": {}}}]"#, json_path(&huge)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("huge.urdf") && e.contains("above the limit"),
        "{e}"
    );
}

#[test]
fn the_same_mesh_through_two_paths_is_one_decomposition_and_cannot_be_in_both_sets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = box_obj(0.05, 0.03, 0.04);
    let a = write(d, "train/box.obj", text.as_bytes());
    let b = write(d, "eval/renamed_box.obj", text.as_bytes());
    write(d, "eval/other.obj", box_obj(0.04, 0.04, 0.04).as_bytes());
    let r = resolve(&format!(
        r#"[{{"mesh": {}}}, {{"mesh": {}}}]"#,
        json_path(&a),
        json_path(&b)
    ))
    .unwrap();
    let o = objects(&r);
    let mesh_of = |o: &SourceObject| match o.spec(&VhacdParams::default()).unwrap().geometry {
        ObjectGeometry::Mesh { mesh, .. } => mesh,
        ObjectGeometry::Compound(_) => unreachable!(),
    };
    let params = VhacdParams::default();
    assert_eq!(
        DecompositionCache::key(&mesh_of(o[0]), &params),
        DecompositionCache::key(&mesh_of(o[1]), &params)
    );
    let train = resolve(&format!(r#"[{{"dir": {}}}]"#, json_path(&d.join("train")))).unwrap();
    let eval = resolve(&format!(r#"[{{"dir": {}}}]"#, json_path(&d.join("eval")))).unwrap();
    let e = check_split(&train, &eval).unwrap_err().to_string();
    assert!(
        e.contains(&b.display().to_string()) && e.contains(&a.display().to_string()),
        "{e}"
    );
    assert!(e.contains("in both the training set"), "{e}");
    let other = resolve(&format!(
        r#"[{{"mesh": {}}}]"#,
        json_path(&d.join("eval/other.obj"))
    ))
    .unwrap();
    check_split(&train, &other).unwrap();
}

#[test]
fn names_must_be_unique_and_bad_fields_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = write(d, "a/mug.obj", box_obj(0.05, 0.05, 0.05).as_bytes());
    let b = write(
        d,
        "b/mug.stl",
        &TriangleMesh::cuboid(Vector3::new(0.05, 0.05, 0.05)).to_binary_stl(),
    );
    let e = resolve(&format!(
        r#"[{{"mesh": {}}}, {{"mesh": {}}}]"#,
        json_path(&a),
        json_path(&b)
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("\"mug\" is given twice")
            && e.contains(&a.display().to_string())
            && e.contains(&b.display().to_string()),
        "{e}"
    );
    let e = resolve(&format!(r#"["mug", {{"mesh": {}}}]"#, json_path(&a)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("objects[0] and by objects[1]"), "{e}");
    resolve(&format!(
        r#"["mug", {{"mesh": {}, "name": "my_mug"}}]"#,
        json_path(&a)
    ))
    .unwrap();
    let e = resolve(r#"[{"mesh": "/no/such/file.obj"}]"#)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("objects[0] (mesh /no/such/file.obj): cannot read"),
        "{e}"
    );
    let e = resolve(r#"[{"dir": "/no/such/folder"}]"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such/folder"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    let e = resolve(&format!(r#"[{{"dir": {}}}]"#, json_path(empty.path())))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("objects[0].dir") && e.contains("it has none"),
        "{e}"
    );
    let e = TaskConfig::from_json(r#"{"objects": [{"mesh": "a.obj", "mass": 1, "density": 10}]}"#)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("objects[0].density = 10; allowed: not together with objects[0].mass"),
        "{e}"
    );
}

#[test]
fn a_manifest_lists_tables_relative_to_itself_and_fills_in_the_entrys_options() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "set/meshes/box_mm.obj",
        box_obj(80.0, 40.0, 20.0).as_bytes(),
    );
    write(d, "set/more/one.obj", box_obj(0.03, 0.05, 0.07).as_bytes());
    let manifest = write(
        d,
        "set/objects.toml",
        br#"
[[objects]]
mesh = "meshes/box_mm.obj"
name = "box"
scale = 0.001

[[objects]]
dir = "more"
"#,
    );
    let r = resolve(&format!(
        r#"[{{"dir": {}, "name": "mine", "fit_extent": 0.1}}]"#,
        json_path(&manifest)
    ))
    .unwrap();
    let o = objects(&r);
    assert_eq!(
        o.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(),
        ["mine/box", "mine/one"]
    );
    // The table's own scale wins; the other table takes the entry's fit_extent.
    assert!(
        close(extents(o[0]), [0.08, 0.04, 0.02]),
        "{:?}",
        extents(o[0])
    );
    assert!(
        close(extents(o[1]), [0.1 * 3.0 / 7.0, 0.1 * 5.0 / 7.0, 0.1]),
        "{:?}",
        extents(o[1])
    );
    let bad = write(d, "bad.toml", b"[[objects]]\nmesh = \"x.obj\"\nscael = 2\n");
    let e = resolve(&format!(r#"[{{"dir": {}}}]"#, json_path(&bad)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml") && e.contains("scael"), "{e}");
    let looping = write(d, "loop.toml", b"[[objects]]\ndir = \"loop.toml\"\n");
    let e = resolve(&format!(r#"[{{"dir": {}}}]"#, json_path(&looping)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than 8 deep"), "{e}");
}

#[test]
fn a_very_large_folder_is_refused_with_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    for i in 0..=MAX_FOLDER_OBJECTS {
        std::fs::write(dir.path().join(format!("m{i:05}.stl")), b"").unwrap();
    }
    let e = scan_folder(dir.path(), "objects[0] (folder x)")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "{} objects, above the limit of {MAX_FOLDER_OBJECTS}",
            MAX_FOLDER_OBJECTS + 1
        )),
        "{e}"
    );
}

#[test]
fn task_models_load_file_objects_in_order_and_pin_their_digests() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The decomposition cache of this test only (the default location reads this variable).
    std::env::set_var("TRIGRASP_CACHE_DIR", d.join("cache"));
    write(d, "objs/b_wide.obj", box_obj(300.0, 200.0, 50.0).as_bytes());
    write(
        d,
        "objs/a_small_box.obj",
        box_obj(60.0, 50.0, 40.0).as_bytes(),
    );
    let config = TaskConfig::from_json(&format!(
        r#"{{"objects": [{{"dir": {}, "scale": 0.001}}, "cube_40"]}}"#,
        json_path(&d.join("objs"))
    ))
    .unwrap();
    let models = TaskModels::load(&config).unwrap();
    assert_eq!(models.object_names(), ["a_small_box", "b_wide", "cube_40"]);
    assert!(models.graspability[0].graspable);
    assert!(!models.graspability[1].graspable);
    assert!(
        models.graspability[1]
            .verdict()
            .starts_with("ungraspable: wider than the open hand"),
        "{}",
        models.graspability[1].verdict()
    );
    // The pinned configuration loads the same objects ...
    let pinned = models.pinned_config(&config);
    let text = serde_json::to_string(&pinned).unwrap();
    assert!(text.contains("sha256:"), "{text}");
    let again = TaskModels::load(&TaskConfig::from_json(&text).unwrap()).unwrap();
    assert_eq!(again.object_names(), models.object_names());
    let pieces = |m: &TaskModels| {
        m.objects
            .iter()
            .map(|o| o.pieces.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(pieces(&again), pieces(&models));
    // ... and refuses a file that changed since, naming it.
    write(d, "objs/b_wide.obj", box_obj(310.0, 200.0, 50.0).as_bytes());
    let e = TaskModels::load(&TaskConfig::from_json(&text).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("b_wide.obj changed since it was recorded"),
        "{e}"
    );
}
