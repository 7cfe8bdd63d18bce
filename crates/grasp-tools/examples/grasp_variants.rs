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
    let turned = |yaw_offset_deg: f64| ScriptedPlanner {
        yaw_offset_deg,
        ..p
    };
    let raised = |height_offset: f64| ScriptedPlanner { height_offset, ..p };
    let moved = |offset_across: f64, offset_along: f64| ScriptedPlanner {
        offset_across,
        offset_along,
        ..p
    };
    let basic = GripMode::Basic;
    let variants = [
        ("planner", p, basic),
        ("pinch mode", p, GripMode::Pinch),
        ("wide mode", p, GripMode::Wide),
        ("yaw +90", turned(90.0), basic),
        ("yaw +45", turned(45.0), basic),
        ("yaw -45", turned(-45.0), basic),
        ("yaw +20", turned(20.0), basic),
        ("trigger -20 mm", raised(-0.02), basic),
        ("trigger -40 mm", raised(-0.04), basic),
        ("trigger +20 mm", raised(0.02), basic),
        ("across +10 mm", moved(0.01, 0.0), basic),
        ("across -10 mm", moved(-0.01, 0.0), basic),
        ("along +15 mm", moved(0.0, 0.015), basic),
        ("along -15 mm", moved(0.0, -0.015), basic),
    ];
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
