//! Native policies: loading `.npz` actors, inference against a hand computation, and hostile
//! files (truncated, garbage, wrong shapes) that must give typed errors, never panics.

#[path = "support/npy.rs"]
mod npy;
use npy::npy_f4;
#[path = "support/fifo.rs"]
mod fifo;
use fifo::{mkfifo, within_deadline};
use std::io::Write;

use grasp_core::policy::{evaluate_policy, MlpPolicy, PolicyError};
use grasp_core::task::TaskConfig;

fn write_npz(path: &std::path::Path, arrays: &[(&'static str, Vec<u8>)], deflate: bool) {
    let file = std::fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    let options = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, bytes) in arrays {
        zip.start_file(format!("{name}.npy"), options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// Named `.npy` members of an archive.
type Arrays = Vec<(&'static str, Vec<u8>)>;

/// A 3 -> 2 -> 2 actor with known weights.
fn small_actor() -> Arrays {
    vec![
        (
            "layers.0.weight",
            npy_f4(&[2, 3], &[1.0, -1.0, 0.5, 0.0, 2.0, -0.5]),
        ),
        ("layers.0.bias", npy_f4(&[2], &[0.1, -0.2])),
        ("layers.1.weight", npy_f4(&[2, 2], &[0.3, -0.7, 1.1, 0.2])),
        ("layers.1.bias", npy_f4(&[2], &[0.05, 0.0])),
    ]
}

fn reference(x: [f32; 3]) -> [f32; 2] {
    let h0 = (x[0] - x[1] + 0.5 * x[2] + 0.1).max(0.0);
    let h1 = (2.0 * x[1] - 0.5 * x[2] - 0.2).max(0.0);
    [
        (0.3 * h0 - 0.7 * h1 + 0.05).tanh(),
        (1.1 * h0 + 0.2 * h1).tanh(),
    ]
}

#[test]
fn actor_matches_hand_computation_stored_and_deflated() {
    let dir = tempfile::tempdir().unwrap();
    for deflate in [false, true] {
        let path = dir.path().join(format!("a{deflate}.npz"));
        write_npz(&path, &small_actor(), deflate);
        let p = MlpPolicy::load(&path).unwrap();
        assert_eq!(p.widths(), vec![3, 2, 2]);
        for x in [[0.3f32, -0.2, 0.9], [-1.0, 1.0, 0.0], [2.0, 0.5, -3.0]] {
            let a = p.act(&x).unwrap();
            let r = reference(x);
            for k in 0..2 {
                assert!((a[k] - r[k]).abs() < 1e-6, "{a:?} vs {r:?}");
            }
        }
        let batch = p.act_batch(&[0.3, -0.2, 0.9, -1.0, 1.0, 0.0]).unwrap();
        assert_eq!(batch.len(), 4);
        assert!(matches!(p.act(&[1.0, 2.0]), Err(PolicyError::Input(_))));
    }
}

#[test]
fn normalisation_is_applied() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("n.npz");
    let mut arrays = small_actor();
    arrays.push(("obs_mean", npy_f4(&[3], &[1.0, 0.0, -1.0])));
    arrays.push(("obs_scale", npy_f4(&[3], &[2.0, 1.0, 0.5])));
    arrays.push(("obs_clip", npy_f4(&[], &[1.5])));
    write_npz(&path, &arrays, false);
    let p = MlpPolicy::load(&path).unwrap();
    assert!(p.normalises_input());
    // (2 - 1) * 2 = 2 clipped to 1.5; 0.4; (1 + 1) * 0.5 = 1.
    let a = p.act(&[2.0, 0.4, 1.0]).unwrap();
    let r = reference([1.5, 0.4, 1.0]);
    assert!((a[0] - r[0]).abs() < 1e-6 && (a[1] - r[1]).abs() < 1e-6);
}

#[test]
fn hostile_files_give_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.npz");
    write_npz(&good, &small_actor(), true);
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.npz");
    for n in (0..bytes.len()).step_by(7) {
        std::fs::write(&cut, &bytes[..n]).unwrap();
        assert!(MlpPolicy::load(&cut).is_err(), "truncated at {n} loaded");
    }
    let garbage = dir.path().join("garbage.npz");
    std::fs::write(&garbage, b"PK\x03\x04 this is not a zip at all").unwrap();
    let e = MlpPolicy::load(&garbage).unwrap_err();
    assert!(e.to_string().contains("garbage.npz"), "{e}");
    // Flipped bytes anywhere: an error or a valid policy, never a panic.
    for i in (0..bytes.len()).step_by(13) {
        let mut b = bytes.clone();
        b[i] ^= 0x5a;
        std::fs::write(&cut, &b).unwrap();
        let _ = MlpPolicy::load(&cut);
    }
    assert!(matches!(
        MlpPolicy::load(dir.path().join("missing.npz")),
        Err(PolicyError::Io { .. })
    ));

    let cases: Vec<(&str, Arrays)> = vec![
        ("layers.0.bias", {
            let mut a = small_actor();
            a.remove(1);
            a
        }),
        ("layers.1.weight", {
            let mut a = small_actor();
            a[2] = ("layers.1.weight", npy_f4(&[2, 3], &[0.0; 6]));
            a
        }),
        ("layers.0.bias", {
            let mut a = small_actor();
            a[1] = ("layers.0.bias", npy_f4(&[3], &[0.0; 3]));
            a
        }),
        ("layers.0.weight", {
            let mut a = small_actor();
            a[0] = ("layers.0.weight", npy_f4(&[2, 3], &[f32::NAN; 6]));
            a
        }),
        ("layers.0.weight", vec![("other", npy_f4(&[1], &[0.0]))]),
        ("obs_scale", {
            let mut a = small_actor();
            a.push(("obs_mean", npy_f4(&[3], &[0.0; 3])));
            a
        }),
    ];
    for (i, (array, arrays)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("case{i}.npz"));
        write_npz(&path, &arrays, false);
        let e = MlpPolicy::load(&path).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(array), "case {i}: {text}");
        assert!(text.contains(&format!("case{i}.npz")), "case {i}: {text}");
    }
}

#[test]
fn evaluation_refuses_a_policy_of_the_wrong_size() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.npz");
    write_npz(&path, &small_actor(), false);
    let p = MlpPolicy::load(&path).unwrap();
    let config = TaskConfig::default();
    let e = evaluate_policy(&config, &p, 1, 0).unwrap_err();
    assert!(matches!(e, PolicyError::Input(_)), "{e}");
}

#[test]
fn in_memory_archives_non_finite_input_and_f32_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.npz");
    write_npz(&path, &small_actor(), true);
    let bytes = std::fs::read(&path).unwrap();
    let p = MlpPolicy::from_npz_bytes(&bytes, "in-memory.npz").unwrap();
    assert_eq!(p, MlpPolicy::load(&path).unwrap());
    let err = MlpPolicy::from_npz_bytes(&bytes[..bytes.len() / 2], "cut.npz").unwrap_err();
    assert!(err.to_string().contains("cut.npz"), "{err}");

    // NaN would pass through every layer unnoticed: refused by index.
    let err = p.act(&[0.0, f32::NAN, 0.0]).unwrap_err().to_string();
    assert!(err.contains("observation value 1 is NaN"), "{err}");
    // Finite weights whose products overflow f32: infinity times a zero weight is NaN.
    let overflow: Arrays = vec![
        ("layers.0.weight", npy_f4(&[1, 1], &[3e38])),
        ("layers.0.bias", npy_f4(&[1], &[0.0])),
        ("layers.1.weight", npy_f4(&[1, 1], &[0.0])),
        ("layers.1.bias", npy_f4(&[1], &[0.0])),
    ];
    let path = dir.path().join("overflow.npz");
    write_npz(&path, &overflow, false);
    let p = MlpPolicy::load(&path).unwrap();
    assert_eq!(p.act(&[0.5]).unwrap(), vec![0.0]);
    let err = p.act(&[3e38]).unwrap_err().to_string();
    assert!(err.contains("overflow"), "{err}");
}

#[test]
fn fifos_and_devices_are_refused_at_once_naming_the_kind() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("p.npz");
    mkfifo(&fifo);
    let path = fifo.clone();
    let err = within_deadline("loading the FIFO p.npz", Some(&fifo), move || {
        MlpPolicy::load(&path).map(|p| p.widths())
    })
    .unwrap_err();
    assert!(matches!(err, PolicyError::NotRegularFile { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        format!(
            "policy file {}: not a regular file (a FIFO)",
            fifo.display()
        )
    );
    let err = within_deadline("loading /dev/null as a policy", None, || {
        MlpPolicy::load("/dev/null").map(|p| p.widths())
    })
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "policy file /dev/null: not a regular file (a character device)"
    );
    let err = MlpPolicy::load(dir.path()).unwrap_err();
    assert!(
        err.to_string()
            .ends_with("not a regular file (a directory)"),
        "{err}"
    );
}

#[test]
fn layers_after_a_gap_and_a_dead_input_scale_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let load = |name: &str, arrays: &Arrays| {
        let path = dir.path().join(name);
        write_npz(&path, arrays, false);
        MlpPolicy::load(&path).unwrap_err().to_string()
    };
    // Layers 0, 1 and 3: layer 3 would be silently dropped.
    let mut gap = small_actor();
    gap.push(("layers.3.weight", npy_f4(&[2, 2], &[1.0; 4])));
    gap.push(("layers.3.bias", npy_f4(&[2], &[0.0; 2])));
    let err = load("gap.npz", &gap);
    assert!(
        err.ends_with(
            "gap.npz, array \"layers.3.weight\": layer 2 is missing (no \"layers.2.weight\"); \
             layers are numbered 0, 1, 2, ... without gaps"
        ),
        "{err}"
    );
    // A stray bias past the last layer is as suspicious as a stray weight.
    let mut stray = small_actor();
    stray.push(("layers.2.bias", npy_f4(&[2], &[0.0; 2])));
    let err = load("stray.npz", &stray);
    assert!(
        err.contains("\"layers.2.bias\": no \"layers.2.weight\""),
        "{err}"
    );

    let with_scale = |scale: &[f32]| {
        let mut a = small_actor();
        a.push(("obs_mean", npy_f4(&[3], &[0.0; 3])));
        a.push(("obs_scale", npy_f4(&[3], scale)));
        a
    };
    let err = load("zero_scale.npz", &with_scale(&[0.0; 3]));
    assert!(
        err.ends_with(
            "zero_scale.npz, array \"obs_scale\": every value is 0, which erases the \
             observation; expected a non-zero scale"
        ),
        "{err}"
    );
    let err = load("inf_scale.npz", &with_scale(&[1.0, f32::INFINITY, 1.0]));
    assert!(
        err.ends_with("array \"obs_scale\": non-finite value inf"),
        "{err}"
    );
    // One zero entry is a feature that never varied in training: accepted.
    let path = dir.path().join("one_zero.npz");
    write_npz(&path, &with_scale(&[1.0, 0.0, 2.0]), false);
    assert!(MlpPolicy::load(&path).is_ok());
}
