//! How far a different grasp would get: the scripted planner (with its own trigger) on one
//! object set, once as it is and once per variant of its grasp (grip mode, a turn of the
//! hand, the trigger height, offsets across and along the outline), and the episodes that
//! some variant lifts: the ceiling of a grasp choice among these variants.
//!
//! ```sh
//! cargo run --release -p grasp-tools --example grasp_variants -- irregular_validation 4 100000
//! ```

use grasp_core::gripper::GripMode;
use grasp_core::task::{evaluate, ScriptedPlanner, TaskConfig, TaskError};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let set = args.get(1).map_or("irregular_validation", String::as_str);
    let episodes: usize = args.get(2).map_or(Ok(4), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(100_000), |s| s.parse())?;
    let base: TaskConfig = serde_json::from_value(serde_json::json!({
        "max_steps": 50,
        "action": {"grasp_now": true},
        "objects": [set],
    }))?;
    base.validate()?;
    let p = ScriptedPlanner::default();
    let mut variants = vec![
        ("planner", p, GripMode::Basic),
        ("pinch mode", p, GripMode::Pinch),
        ("wide mode", p, GripMode::Wide),
    ];
    for (name, yaw) in [
        ("yaw +90", 90.0),
        ("yaw +45", 45.0),
        ("yaw -45", -45.0),
        ("yaw +20", 20.0),
    ] {
        let v = ScriptedPlanner {
            yaw_offset_deg: yaw,
            ..p
        };
        variants.push((name, v, GripMode::Basic));
    }
    for (name, h) in [
        ("trigger -20 mm", -0.02),
        ("trigger -40 mm", -0.04),
        ("trigger +20 mm", 0.02),
    ] {
        let v = ScriptedPlanner {
            height_offset: h,
            ..p
        };
        variants.push((name, v, GripMode::Basic));
    }
    for (name, across, along) in [
        ("across +10 mm", 0.01, 0.0),
        ("across -10 mm", -0.01, 0.0),
        ("along +15 mm", 0.0, 0.015),
        ("along -15 mm", 0.0, -0.015),
    ] {
        let v = ScriptedPlanner {
            offset_across: across,
            offset_along: along,
            ..p
        };
        variants.push((name, v, GripMode::Basic));
    }
    let mut some_variant: Vec<bool> = Vec::new();
    let mut names: Vec<String> = Vec::new();
    println!("| variant | lifted | lifted by some variant so far |\n| --- | ---: | ---: |");
    for (name, planner, mode) in &variants {
        let mut config = base.clone();
        config.grasp.mode = *mode;
        let records = evaluate(&config, episodes, seed, &|c: &TaskConfig, o: &[f32]| {
            planner.absolute_action(c, o)
        })
        .map_err(|e: TaskError| e.to_string())?;
        if some_variant.is_empty() {
            some_variant = vec![false; records.len()];
            names = records.iter().map(|r| r.object.clone()).collect();
        }
        for (any, r) in some_variant.iter_mut().zip(&records) {
            *any |= r.success;
        }
        let lifted = records.iter().filter(|r| r.success).count();
        let so_far = some_variant.iter().filter(|s| **s).count();
        println!(
            "| {name} | {lifted}/{} | {so_far}/{} |",
            records.len(),
            records.len()
        );
    }
    let never: Vec<&str> = names
        .iter()
        .zip(&some_variant)
        .filter(|(_, s)| !**s)
        .map(|(n, _)| n.as_str())
        .collect();
    println!("\nlifted by no variant: {never:?}");
    Ok(())
}
