//! The grasping task: episodes run end to end, a scripted top-down policy lifts
//! objects, bad actions are refused with the field named, and environments are deterministic
//! and independent of the batch size. `cargo test --release --test task -- --nocapture`
//! prints the figures.

use grasp_core::task::{
    AutoresetMode, Failure, GraspBatch, GraspEnv, RandomizationConfig, StepInfo, TaskConfig,
    TaskModels,
};
use std::sync::Arc;

/// A perception-free scripted policy on the observation: centre the tool over the object,
/// then go down until the palm sensor triggers the grasp.
fn scripted(obs: &[f32], step: f64) -> [f32; 4] {
    let (dx, dy) = (f64::from(obs[7]), f64::from(obs[8]));
    let clip = |v: f64| (v / step).clamp(-1.0, 1.0) as f32;
    let aligned = dx.hypot(dy) < 0.01;
    [clip(dx), clip(dy), if aligned { -1.0 } else { 0.0 }, 0.0]
}

fn run_episode(env: &mut GraspEnv, seed: u64) -> (Vec<StepInfo>, Vec<Vec<f32>>, f64) {
    let dim = env.config().observation_dim();
    let mut obs = vec![0.0f32; dim];
    env.reset(Some(seed), &mut obs).expect("reset");
    let mut infos = Vec::new();
    let mut trace = vec![obs.clone()];
    let mut total = 0.0;
    loop {
        let a = scripted(&obs, env.config().action.translation_step);
        let o = env.step(&a, 0, &mut obs).expect("step");
        total += o.reward;
        trace.push(obs.clone());
        infos.push(o.info);
        if o.terminated || o.truncated {
            break;
        }
    }
    (infos, trace, total)
}

fn config_with(objects: &[&str]) -> TaskConfig {
    TaskConfig {
        objects: objects.iter().map(|s| (*s).into()).collect(),
        ..TaskConfig::default()
    }
}

#[test]
fn scripted_grasp_lifts_a_cube() {
    let config = Arc::new(config_with(&["cube_60"]));
    let models = Arc::new(TaskModels::load(&config).unwrap());
    let mut env = GraspEnv::new(config.clone(), models, 7);
    let mut successes = 0;
    let episodes = 4;
    for seed in 0..episodes {
        let start = std::time::Instant::now();
        let (infos, _, total) = run_episode(&mut env, seed);
        let last = infos.last().unwrap();
        println!(
            "seed {seed}: {} steps, success {}, failure {:?}, lifted {:.3} m, contacts {}, quality {:.2}, epsilon {:.4}, reward {total:.1}, sim {:.2} s, wall {:.2} s, physics steps {}",
            infos.len(),
            last.success,
            last.failure,
            last.lifted,
            last.contacts,
            last.quality,
            last.epsilon,
            last.sim_time,
            start.elapsed().as_secs_f64(),
            infos.iter().map(|i| i.physics_steps).sum::<u64>(),
        );
        successes += usize::from(last.success);
    }
    assert!(successes >= 3, "{successes} of {episodes}");
}

/// A hand that closes high above the object and rises empty ends its routine at the first lift
/// step (nothing can lift the object any more), instead of lifting and holding for 3.5 s of
/// physics; a real grasp still runs the whole lift and hold.
#[test]
fn an_empty_lift_ends_the_grasp_routine_early() {
    let mut config = config_with(&["cube_60"]);
    config.action.grasp_now = true;
    // Every step of a real grasp runs (without the quasi-static shortcuts).
    config.grasp.quasi_static.enabled = false;
    let config = Arc::new(config);
    let models = Arc::new(TaskModels::load(&config).unwrap());
    let mut env = GraspEnv::new(config.clone(), models, 3);
    let mut obs = vec![0.0f32; config.observation_dim()];
    env.reset(Some(0), &mut obs).unwrap();
    // The hand at home, well above the cube: close now.
    let o = env.step(&[0.0, 0.0, 0.0, 0.0, 1.0], 0, &mut obs).unwrap();
    let g = &config.grasp;
    let dt = config.physics.timestep_s;
    let lift_and_hold = ((g.lift_travel / g.lift_speed + g.hold_time) / dt).round() as u64;
    let close_and_squeeze = ((g.close_timeout + g.squeeze_time) / dt).round() as u64;
    println!(
        "empty grasp: {} physics steps (close and squeeze at most {close_and_squeeze}, lift and hold {lift_and_hold}), lifted {:.4} m",
        o.info.physics_steps, o.info.lifted
    );
    assert!(o.terminated && o.info.grasp_attempted);
    assert!(!o.info.success);
    assert_eq!(o.info.failure, Failure::Missed);
    assert_eq!(o.info.contacts, 0);
    assert!(
        o.info.physics_steps <= close_and_squeeze + 1,
        "{}",
        o.info.physics_steps
    );
    assert!(o.info.lifted.abs() < 0.005, "{}", o.info.lifted);

    // The scripted grasp of the same cube (the palm sensor triggers it): lifted, so every lift
    // and hold step ran.
    env.reset(Some(1), &mut obs).unwrap();
    let last = loop {
        let [x, y, z, yaw] = scripted(&obs, config.action.translation_step);
        let o = env.step(&[x, y, z, yaw, -1.0], 0, &mut obs).unwrap();
        if o.terminated || o.truncated {
            break o.info;
        }
    };
    assert!(last.success, "{:?}", last.failure);
    assert!(
        last.physics_steps >= lift_and_hold,
        "{}",
        last.physics_steps
    );
}

/// The scripted planner (observation only) on every built-in object; prints the per-object
/// table and asserts at least 90 % lift-verified success.
#[test]
fn scripted_planner_over_the_builtin_objects() {
    let config = TaskConfig::default();
    let planner = grasp_core::task::ScriptedPlanner::default();
    let episodes = 2;
    let start = std::time::Instant::now();
    let records =
        grasp_core::task::evaluate(&config, episodes, 100, &|c: &TaskConfig, o: &[f32]| {
            planner.act(c, o)
        })
        .unwrap();
    let successes = records.iter().filter(|r| r.success).count();
    for r in &records {
        println!(
            "{:<18} seed {:>5} success {:<5} {:<13} len {:>2} lifted {:>6.3} contacts {} q {:.2} eps {:.3}",
            r.object,
            r.seed,
            r.success,
            r.failure.name(),
            r.length,
            r.lifted,
            r.contacts,
            r.quality,
            r.epsilon
        );
    }
    println!(
        "scripted: {successes} / {} in {:.1} s wall",
        records.len(),
        start.elapsed().as_secs_f64()
    );
    assert_eq!(records.len(), 24 * episodes);
    // Measured 48 of 48 when written (seed 100).
    assert!(
        successes * 10 >= records.len() * 9,
        "{successes} of {}",
        records.len()
    );
}

/// The procedural training family: fresh random objects each episode, within the envelope;
/// the scripted planner lifts most of them.
#[test]
fn scripted_planner_on_procedural_objects() {
    let config = config_with(&["procedural"]);
    let planner = grasp_core::task::ScriptedPlanner::default();
    let records = grasp_core::task::evaluate(&config, 24, 500, &|c: &TaskConfig, o: &[f32]| {
        planner.act(c, o)
    })
    .unwrap();
    let successes = records.iter().filter(|r| r.success).count();
    let mut failures: Vec<&str> = records
        .iter()
        .filter(|r| !r.success)
        .map(|r| r.failure.name())
        .collect();
    failures.sort();
    println!("procedural: {successes} / {} ({failures:?})", records.len());
    assert!(records.iter().all(|r| r.object == "procedural"));
    assert!(
        successes * 10 >= records.len() * 7,
        "{successes} of {}",
        records.len()
    );
}

/// The held-out sets: the disjoint procedural family and the four OBJ meshes (V-HACD), each
/// a valid object slot that the scripted planner mostly lifts (they are graspable, so a
/// policy's failures on them are its own).
#[test]
fn scripted_planner_on_heldout_family_and_meshes() {
    let names = [
        "procedural_heldout",
        "mesh_vase",
        "mesh_pear",
        "mesh_star_prism",
        "mesh_crescent",
    ];
    let config = config_with(&names);
    let models = TaskModels::load(&config).unwrap();
    assert_eq!(models.object_names(), {
        let mut n: Vec<String> = names[1..].iter().map(|s| s.to_string()).collect();
        n.push("procedural_heldout".into());
        n
    });
    let planner = grasp_core::task::ScriptedPlanner::default();
    let records = grasp_core::task::evaluate(&config, 4, 700, &|c: &TaskConfig, o: &[f32]| {
        planner.act(c, o)
    })
    .unwrap();
    let mut by_object = std::collections::BTreeMap::<&str, (usize, usize)>::new();
    for r in &records {
        let e = by_object.entry(r.object.as_str()).or_default();
        e.0 += usize::from(r.success);
        e.1 += 1;
    }
    let successes = records.iter().filter(|r| r.success).count();
    println!(
        "held-out sets, scripted: {successes} / {} {by_object:?}",
        records.len()
    );
    assert_eq!(by_object.len(), names.len());
    assert!(
        successes * 10 >= records.len() * 6,
        "{successes} of {}",
        records.len()
    );
}

/// The planner with a grasp trigger of its own grasps over the object's observed top where
/// the palm sensor's ray, through the gap of a lying horseshoe (`irregular_validation_05`),
/// sees only the table: the sensor-only planner goes on down into the object.
#[test]
fn the_planners_own_trigger_grasps_over_a_gap() {
    use grasp_core::task::ActionConfig;
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    use grasp_core::objects::irregular::{spec, Collection};
    let horseshoe = spec(Collection::Validation, 5).unwrap();
    assert!(
        horseshoe.description.contains("horseshoe"),
        "{}",
        horseshoe.description
    );
    let sensor_only = config_with(&["irregular_validation_05"]);
    let own_trigger = TaskConfig {
        action: ActionConfig {
            grasp_now: true,
            ..ActionConfig::default()
        },
        ..sensor_only.clone()
    };
    let collided = |records: &[grasp_core::task::EpisodeRecord]| {
        records
            .iter()
            .filter(|r| r.failure == Failure::Collision)
            .count()
    };
    let sensed = grasp_core::task::evaluate(&sensor_only, 3, 0, &act).unwrap();
    let own = grasp_core::task::evaluate(&own_trigger, 3, 0, &act).unwrap();
    println!(
        "horseshoe, sensor only: {} lifted, {} collisions; own trigger: {} lifted, {} collisions",
        sensed.iter().filter(|r| r.success).count(),
        collided(&sensed),
        own.iter().filter(|r| r.success).count(),
        collided(&own)
    );
    assert_eq!(collided(&sensed), 3);
    assert_eq!(collided(&own), 0);
    assert!(own.iter().filter(|r| r.success).count() >= 2);
}

/// The held-out collection of irregular meshes: one name stands for its 24 members, in order,
/// each graspable by the hand's geometry, and the scripted planner lifts most of them.
#[test]
fn scripted_planner_on_the_irregular_heldout_collection() {
    let config = config_with(&["irregular_heldout"]);
    let models = TaskModels::load(&config).unwrap();
    let members = grasp_core::objects::irregular::Collection::HeldOut.member_names();
    assert_eq!(models.object_names(), members);
    for (name, g) in members.iter().zip(&models.graspability) {
        assert!(g.graspable, "{name}: {}", g.verdict());
    }
    let planner = grasp_core::task::ScriptedPlanner::default();
    let records = grasp_core::task::evaluate(&config, 1, 900, &|c: &TaskConfig, o: &[f32]| {
        planner.act(c, o)
    })
    .unwrap();
    let successes = records.iter().filter(|r| r.success).count();
    let failed: Vec<(&str, String)> = records
        .iter()
        .filter(|r| !r.success)
        .map(|r| (r.object.as_str(), format!("{:?}", r.failure)))
        .collect();
    println!(
        "irregular_heldout, scripted: {successes} / {} (failed: {failed:?})",
        records.len()
    );
    assert_eq!(records.len(), members.len());
    assert!(
        successes * 10 >= records.len() * 6,
        "{successes} of {}",
        records.len()
    );
}

/// A collection and one of its members together name that member twice; a member past the
/// collection's end is not an object, and the error shows each collection's range.
#[test]
fn irregular_names_are_checked() {
    let clash = TaskModels::load(&config_with(&["irregular_heldout", "irregular_heldout_03"]))
        .unwrap_err()
        .to_string();
    assert!(clash.contains("irregular_heldout_03"), "{clash}");
    let past = config_with(&["irregular_heldout_24"])
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        past.contains("objects[0]") && past.contains("irregular_heldout_00..irregular_heldout_23"),
        "{past}"
    );
    let one = TaskModels::load(&config_with(&["irregular_07"])).unwrap();
    assert_eq!(one.object_names(), vec!["irregular_07".to_string()]);
}

/// The scripted planner's episodes of `config` (`episodes` per object from `seed`) with the
/// grasp's quasi-static shortcuts on and off: the two record lists.
fn with_and_without_shortcuts(
    config: &TaskConfig,
    episodes: usize,
    seed: u64,
) -> (
    Vec<grasp_core::task::EpisodeRecord>,
    Vec<grasp_core::task::EpisodeRecord>,
) {
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let mut full = config.clone();
    full.grasp.quasi_static.enabled = false;
    assert!(config.grasp.quasi_static.enabled);
    let short = grasp_core::task::evaluate(config, episodes, seed, &act).unwrap();
    let long = grasp_core::task::evaluate(&full, episodes, seed, &act).unwrap();
    (short, long)
}

/// Asserts that every episode ended with the same verdict with and without the shortcuts, the
/// same simulated time, and fewer physics steps in all with them; prints the figures.
fn assert_same_verdicts(
    what: &str,
    short: &[grasp_core::task::EpisodeRecord],
    long: &[grasp_core::task::EpisodeRecord],
) {
    assert_eq!(short.len(), long.len());
    let mut differ = Vec::new();
    for (s, l) in short.iter().zip(long) {
        assert_eq!((&s.object, s.seed), (&l.object, l.seed));
        if (s.success, s.failure) != (l.success, l.failure) {
            differ.push(format!(
                "{} seed {}: {:?}/{:?} with shortcuts, {:?}/{:?} without",
                s.object, s.seed, s.success, s.failure, l.success, l.failure
            ));
        }
        // The episode's clock counts the steps left out.
        assert!(
            (s.sim_time - l.sim_time).abs() < 1e-6,
            "{} {} {}",
            s.object,
            s.sim_time,
            l.sim_time
        );
    }
    let steps =
        |r: &[grasp_core::task::EpisodeRecord]| r.iter().map(|e| e.physics_steps).sum::<u64>();
    let successes = |r: &[grasp_core::task::EpisodeRecord]| r.iter().filter(|e| e.success).count();
    println!(
        "{what}: {} episodes, successes {} / {} (shortcuts / full), physics steps {} / {}",
        short.len(),
        successes(short),
        successes(long),
        steps(short),
        steps(long)
    );
    assert!(differ.is_empty(), "{what}: {differ:#?}");
    assert!(steps(short) < steps(long));
}

/// The quasi-static shortcuts of the grasp (the squeeze ended once the object is at rest, the
/// middle of the lift left out, the hold ended once its verdict is known) give every episode
/// the verdict of the full script: eight built-ins of different shapes, one episode each.
/// The full comparison (all built-ins and both procedural families) is
/// `quasi_static_shortcuts_keep_every_verdict_of_the_full_script`.
#[test]
fn quasi_static_shortcuts_keep_the_full_scripts_verdicts() {
    let config = config_with(&[
        "cube_60",
        "sphere",
        "bottle",
        "flat_plate",
        "mug",
        "banana",
        "remote_control",
        "bowl",
    ]);
    let (short, long) = with_and_without_shortcuts(&config, 1, 100);
    assert_same_verdicts("eight built-ins", &short, &long);
}

/// The full comparison behind `quasi_static_shortcuts_keep_the_full_scripts_verdicts`: the 24
/// built-ins twice, and 24 episodes of each procedural family (several minutes on 2 cores;
/// `cargo test --release -p grasp-core --test task -- --ignored --nocapture`).
#[test]
#[ignore = "slow: the full verdict comparison, run by hand"]
fn quasi_static_shortcuts_keep_every_verdict_of_the_full_script() {
    let (short, long) = with_and_without_shortcuts(&TaskConfig::default(), 2, 100);
    assert_same_verdicts("built-ins", &short, &long);
    for (family, seed) in [("procedural", 500), ("procedural_heldout", 700)] {
        let (short, long) = with_and_without_shortcuts(&config_with(&[family]), 24, seed);
        assert_same_verdicts(family, &short, &long);
    }
}

/// An episode whose grasp takes the shortcuts runs the same way every time, to the bit.
#[test]
fn shortcut_grasps_are_deterministic() {
    let config = Arc::new(config_with(&["cube_60", "bottle"]));
    let models = Arc::new(TaskModels::load(&config).unwrap());
    let run = |seed| {
        let mut env = GraspEnv::new(config.clone(), models.clone(), 5);
        run_episode(&mut env, seed)
    };
    let g = &config.grasp;
    let dt = config.physics.timestep_s;
    let lift_and_hold = ((g.lift_travel / g.lift_speed + g.hold_time) / dt).round() as u64;
    let mut fewest = u64::MAX;
    for seed in [3, 4, 5] {
        let (infos, trace, total) = run(seed);
        let last = infos.last().unwrap();
        assert!(last.grasp_attempted);
        fewest = fewest.min(last.physics_steps);
        let (infos2, trace2, total2) = run(seed);
        assert_eq!(infos, infos2);
        assert_eq!(trace, trace2);
        assert_eq!(total.to_bits(), total2.to_bits());
    }
    // The shortcuts ran: some grasp took fewer steps than its lift and hold alone.
    assert!(fewest < lift_and_hold, "{fewest}");
}

/// Domain randomisation reaches the physics and the motions, is the same on every run, and
/// leaves the episode's other draws alone: a heavy, slippery object slips out of grasps the
/// nominal world holds; the per-move error moves the tool on a zero action; two runs of a
/// randomised evaluation give the same records; objects and poses are those of the nominal
/// episodes.
#[test]
fn domain_randomisation_changes_the_world_reproducibly() {
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let nominal = config_with(&["cube_60", "can", "tennis_ball"]);
    let slippery = TaskConfig {
        randomization: RandomizationConfig {
            object_mass_scale: [8.0, 10.0],
            object_friction_scale: [0.1, 0.15],
            pad_friction_scale: [0.1, 0.15],
            ..RandomizationConfig::default()
        },
        ..nominal.clone()
    };
    let held = |c: &TaskConfig| {
        let r = grasp_core::task::evaluate(c, 2, 40, &act).unwrap();
        (r.iter().filter(|r| r.success).count(), r)
    };
    // The draws are reported from the reset on; without randomisation they are all 1.
    let drawn_at_reset = |c: &TaskConfig| {
        let models = Arc::new(TaskModels::load(c).unwrap());
        let mut env = GraspEnv::new(Arc::new(c.clone()), models, 0);
        let mut obs = vec![0.0f32; env.config().observation_dim()];
        let reset = env.reset(Some(3), &mut obs).unwrap().drawn;
        let stepped = env.step(&[0.0; 4], 0, &mut obs).unwrap().info.drawn;
        assert_eq!(reset, stepped);
        reset
    };
    assert_eq!(
        drawn_at_reset(&nominal),
        grasp_core::task::DrawnWorld::default()
    );
    let drawn = drawn_at_reset(&slippery);
    assert!((8.0..=10.0).contains(&drawn.object_mass_scale), "{drawn:?}");
    assert!(
        (0.1..=0.15).contains(&drawn.object_friction_scale),
        "{drawn:?}"
    );
    assert!(
        (0.1..=0.15).contains(&drawn.pad_friction_scale),
        "{drawn:?}"
    );
    let (nominal_held, nominal_records) = held(&nominal);
    let (slippery_held, slippery_records) = held(&slippery);
    println!(
        "scripted, 6 episodes: nominal {nominal_held} held, heavy and slippery {slippery_held}"
    );
    assert!(
        nominal_held >= 5 && slippery_held <= 2,
        "{nominal_held} vs {slippery_held}"
    );
    let objects = |r: &[grasp_core::task::EpisodeRecord]| -> Vec<(String, u64)> {
        r.iter().map(|r| (r.object.clone(), r.seed)).collect()
    };
    assert_eq!(objects(&nominal_records), objects(&slippery_records));
    assert_eq!(held(&slippery).1, slippery_records);

    // A zero action moves the tool only with a move error configured.
    let tool_after_zero_moves = |c: TaskConfig| -> Vec<f32> {
        let models = Arc::new(TaskModels::load(&c).unwrap());
        let mut env = GraspEnv::new(Arc::new(c), models, 0);
        let mut obs = vec![0.0f32; env.config().observation_dim()];
        env.reset(Some(3), &mut obs).unwrap();
        let before = obs.clone();
        for _ in 0..3 {
            env.step(&[0.0; 4], 0, &mut obs).unwrap();
        }
        before.iter().zip(&obs).map(|(a, b)| b - a).collect()
    };
    let still = tool_after_zero_moves(nominal.clone());
    let shaken = tool_after_zero_moves(TaskConfig {
        randomization: RandomizationConfig {
            move_error_m: 0.005,
            ..RandomizationConfig::default()
        },
        ..nominal.clone()
    });
    assert!(still[..3].iter().all(|d| *d == 0.0), "{still:?}");
    assert!(shaken[..3].iter().any(|d| d.abs() > 1e-4), "{shaken:?}");

    // Lost pictures: the reset's estimate is empty and says so.
    let dropouts = |p: f64| -> usize {
        let c = TaskConfig {
            randomization: RandomizationConfig {
                perception_dropout: p,
                ..RandomizationConfig::default()
            },
            ..nominal.clone()
        };
        let models = Arc::new(TaskModels::load(&c).unwrap());
        let mut env = GraspEnv::new(Arc::new(c), models, 0);
        let mut obs = vec![0.0f32; env.config().observation_dim()];
        (0..8)
            .filter(|&seed| {
                let info = env.reset(Some(seed), &mut obs).unwrap();
                let lost = info.perception == "dropout";
                // The object's height (observation 13) is unknown after a lost first picture.
                assert!(!lost || obs[13] == 0.0, "{obs:?}");
                lost
            })
            .count()
    };
    let (none, most) = (dropouts(0.0), dropouts(0.9));
    println!("lost first pictures of 8: {none} without dropouts, {most} at 0.9");
    assert!(none == 0 && most >= 4, "{none}, {most}");

    let bad = TaskConfig {
        randomization: RandomizationConfig {
            object_mass_scale: [2.0, 1.0],
            ..RandomizationConfig::default()
        },
        ..nominal.clone()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("randomization.object_mass_scale"), "{e}");
    let bad = TaskConfig {
        randomization: RandomizationConfig {
            move_error_m: 0.5,
            ..RandomizationConfig::default()
        },
        ..nominal
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("randomization.move_error_m") && e.contains("0.02"),
        "{e}"
    );
}

/// Same-step autoreset keeps the final observation, and environment i of a batch runs the
/// same episodes whatever the batch size and thread count (env 0's steps compared bit for bit
/// between a batch of 1 on 1 thread and a batch of 4 on 2 threads: 800 steps, or
/// `TRIGRASP_DETERMINISM_STEPS`, e.g. 10,000 for a longer check by hand).
#[test]
fn batch_autoreset_and_determinism() {
    let config = TaskConfig {
        max_steps: 3,
        ..config_with(&["can", "procedural"])
    };
    let mut batch = GraspBatch::new(config.clone(), 2, 9, AutoresetMode::SameStep, 0).unwrap();
    let (first, _) = batch.reset(Some(9)).unwrap();
    let zeros = vec![0.0f32; 2 * 4];
    let mut out = batch.step(&zeros).unwrap();
    for _ in 0..2 {
        out = batch.step(&zeros).unwrap();
    }
    assert!(out.truncated.iter().all(|&t| t));
    assert!(out.has_final.iter().all(|&f| f));
    assert!(out.infos.iter().all(|i| i.failure == Failure::Timeout));
    assert_ne!(out.final_observations, out.observations);
    assert_eq!(out.final_observations.len(), first.len());

    let config = TaskConfig {
        max_steps: 20,
        ..config_with(&["cube_60", "bottle", "procedural"])
    };
    let mut one = GraspBatch::new(config.clone(), 1, 3, AutoresetMode::NextStep, 1).unwrap();
    let mut four = GraspBatch::new(config, 4, 3, AutoresetMode::NextStep, 2).unwrap();
    let (mut obs, _) = one.reset(Some(3)).unwrap();
    let (o4, _) = four.reset(Some(3)).unwrap();
    let dim = one.observation_dim();
    assert_eq!(obs[..], o4[..dim]);
    let planner = grasp_core::task::ScriptedPlanner::default();
    let mut grasps = 0;
    let steps: u32 = std::env::var("TRIGRASP_DETERMINISM_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(800);
    for k in 0..steps {
        // Observation-driven actions (the scripted planner, with a yaw wobble so episodes vary);
        // the other three environments get a constant action.
        let mut a = planner.act(one.config(), &obs);
        a[3] = ((k % 7) as f32 - 3.0) / 3.0;
        let mut a4 = a.clone();
        a4.extend(std::iter::repeat_n(0.3f32, 12));
        let s1 = one.step(&a).unwrap();
        let s4 = four.step(&a4).unwrap();
        assert_eq!(s1.observations[..], s4.observations[..dim], "step {k}");
        assert_eq!(s1.rewards[0].to_bits(), s4.rewards[0].to_bits());
        assert_eq!(s1.infos[0], s4.infos[0]);
        grasps += usize::from(s1.infos[0].grasp_attempted);
        obs = s1.observations;
    }
    println!("determinism: {steps} steps identical, {grasps} grasps");
    assert!(grasps * 40 > steps as usize, "{grasps}");
}

/// Episodes recorded to MCAP re-simulate bit for bit from their header's seed and the recorded
/// actions (grasp episodes with physics, one of them of a procedural object).
#[test]
fn recorded_episodes_replay_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_with(&["mug", "procedural"]);
    let mut batch = GraspBatch::new(config, 2, 41, AutoresetMode::NextStep, 0).unwrap();
    batch.record_episodes(Some(dir.path().to_path_buf()), 1);
    let (mut obs, _) = batch.reset(Some(41)).unwrap();
    let planner = grasp_core::task::ScriptedPlanner::default();
    let dim = batch.observation_dim();
    let mut finished = [false; 2];
    for _ in 0..60 {
        let mut actions = Vec::new();
        for i in 0..2 {
            actions.extend(planner.act(batch.config(), &obs[i * dim..(i + 1) * dim]));
        }
        let out = batch.step(&actions).unwrap();
        for (i, f) in finished.iter_mut().enumerate() {
            *f |= out.terminated[i] || out.truncated[i];
        }
        obs = out.observations;
        if finished.iter().all(|&f| f) {
            break;
        }
    }
    let mut files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .ends_with("episode000000.mcap")
        })
        .collect();
    files.sort();
    assert_eq!(files.len(), 2, "{files:?}");
    for f in &files {
        let report = grasp_core::task::replay(f).unwrap();
        println!(
            "{}: {} steps, {} observations compared, identical {}, success {}, {} messages",
            f.display(),
            report.steps,
            report.observations_compared,
            report.identical,
            report.success,
            report.summary.messages
        );
        assert!(report.identical, "{:?}", report.first_mismatch);
        assert!(report.steps >= 2);
        assert_eq!(report.observations_compared, report.steps + 1);
    }
}

/// A snapshot taken mid-run and restored into a fresh batch (through JSON, as a checkpoint
/// stores it) continues bit for bit like the batch it was taken from, in both autoreset
/// modes, with episodes in flight, just finished and awaiting their reset; mismatched
/// snapshots are refused with the reason.
#[test]
fn batch_snapshot_restores_episodes_in_flight_exactly() {
    // With domain randomisation on: its draws and per-move errors are restored too.
    let config = TaskConfig {
        max_steps: 12,
        randomization: RandomizationConfig {
            object_mass_scale: [0.7, 1.5],
            object_friction_scale: [0.8, 1.2],
            pad_friction_scale: [0.8, 1.2],
            move_error_m: 0.002,
            move_error_yaw_deg: 1.0,
            perception_dropout: 0.2,
        },
        ..config_with(&["cube_60", "can", "procedural"])
    };
    let planner = grasp_core::task::ScriptedPlanner::default();
    for mode in [AutoresetMode::SameStep, AutoresetMode::NextStep] {
        let n = 3;
        let mut live = GraspBatch::new(config.clone(), n, 21, mode, 0).unwrap();
        let (mut obs, _) = live.reset(Some(21)).unwrap();
        let dim = live.observation_dim();
        // Environment 0 follows the scripted planner (grasps), the others wander.
        let act = |obs: &[f32], k: usize| -> Vec<f32> {
            let mut a = planner.act(&config, &obs[..dim]);
            for i in 1..n {
                let w = ((k * (i + 2)) % 9) as f32 / 4.0 - 1.0;
                a.extend([w, -w, -0.5, 0.2 * w]);
            }
            a
        };
        let mut k = 0;
        let mut grasps = 0;
        for _ in 0..12 {
            let out = live.step(&act(&obs, k)).unwrap();
            grasps += out.infos.iter().filter(|i| i.grasp_attempted).count();
            obs = out.observations;
            k += 1;
        }
        let json = serde_json::to_string(&live.snapshot().unwrap()).unwrap();
        let snapshot: grasp_core::task::BatchSnapshot = serde_json::from_str(&json).unwrap();
        let mut restored = GraspBatch::new(config.clone(), n, 999, mode, 1).unwrap();
        let back = restored.restore(&snapshot).unwrap();
        assert_eq!(back, obs, "{mode:?}: restored observations");
        let mut ended = 0;
        for _ in 0..16 {
            let a = act(&obs, k);
            let x = live.step(&a).unwrap();
            let y = restored.step(&a).unwrap();
            assert_eq!(x.observations, y.observations, "{mode:?} step {k}");
            assert_eq!(x.final_observations, y.final_observations);
            let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x.rewards), bits(&y.rewards));
            assert_eq!(x.infos, y.infos);
            assert_eq!(x.reset, y.reset);
            ended += x
                .terminated
                .iter()
                .chain(&x.truncated)
                .filter(|&&d| d)
                .count();
            grasps += x.infos.iter().filter(|i| i.grasp_attempted).count();
            obs = x.observations;
            k += 1;
        }
        println!("snapshot {mode:?}: 16 steps identical after restore, {ended} episode ends, {grasps} grasps");
        assert!(ended >= 2 && grasps >= 1, "{ended} ends, {grasps} grasps");

        let mut other = GraspBatch::new(config.clone(), n + 1, 21, mode, 1).unwrap();
        let err = other.restore(&snapshot).unwrap_err().to_string();
        assert!(err.contains("snapshot.envs"), "{err}");
        let changed = TaskConfig {
            max_steps: 13,
            ..config.clone()
        };
        let mut other = GraspBatch::new(changed, n, 21, mode, 1).unwrap();
        let err = other.restore(&snapshot).unwrap_err().to_string();
        assert!(err.contains("another task configuration"), "{err}");
        assert!(
            err.contains("snapshot.config.max_steps = 12 here 13"),
            "{err}"
        );
        let mut tampered = snapshot.clone();
        if let Some(e) = tampered.envs[1].episode.as_mut() {
            // One value too many: no longer steps x action_dim.
            e.actions.push(0.5);
        }
        tampered.envs[1]
            .episode
            .get_or_insert_with(|| grasp_core::task::EpisodeSnapshot {
                episode_seed: 1,
                object: None,
                actions: vec![0.0; 3],
                steps: 1,
                done: false,
            });
        let err = restored.restore(&tampered).unwrap_err().to_string();
        assert!(err.contains("envs[1].episode.actions"), "{err}");
    }
}

/// The asynchronous pool steps each environment exactly as the synchronous batch does: the
/// same seeds and each environment's own observation-driven actions give bit-identical rows,
/// whatever order the pool's two worker threads finish in (grasps, episode ends and
/// next-step resets included).
#[test]
fn pool_trajectories_equal_the_batch() {
    use grasp_core::task::GraspPool;
    let config = TaskConfig {
        max_steps: 30,
        ..config_with(&["cube_60", "procedural"])
    };
    let (n, seed, steps) = (4usize, 5u64, 60usize);
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |obs: &[f32], k: usize| {
        // A small yaw wobble, so that the row index matters too.
        let mut a = planner.act(&config, obs);
        a[3] = ((k % 3) as f32 - 1.0) * 0.1;
        a
    };
    type Row = (Vec<f32>, u64, bool, bool, bool);
    let mut reference: Vec<Vec<Row>> = vec![Vec::new(); n];
    let mut batch = GraspBatch::new(config.clone(), n, seed, AutoresetMode::NextStep, 1).unwrap();
    let dim = batch.observation_dim();
    let (mut obs, _) = batch.reset(Some(seed)).unwrap();
    let mut grasps = 0;
    for (i, rows) in reference.iter_mut().enumerate() {
        rows.push((obs[i * dim..(i + 1) * dim].to_vec(), 0, false, false, true));
    }
    for k in 0..steps {
        let actions: Vec<f32> = (0..n)
            .flat_map(|i| act(&obs[i * dim..(i + 1) * dim], k))
            .collect();
        let out = batch.step(&actions).unwrap();
        grasps += out.infos.iter().filter(|i| i.grasp_attempted).count();
        for (i, rows) in reference.iter_mut().enumerate() {
            rows.push((
                out.observations[i * dim..(i + 1) * dim].to_vec(),
                out.rewards[i].to_bits(),
                out.terminated[i],
                out.truncated[i],
                out.reset[i],
            ));
        }
        obs = out.observations;
    }

    let mut pool = GraspPool::new(config.clone(), n, 2, seed, 2).unwrap();
    assert_eq!((pool.len(), pool.batch_size(), pool.threads()), (n, 2, 2));
    let mut rows: Vec<Vec<Row>> = vec![Vec::new(); n];
    pool.async_reset(Some(seed)).unwrap();
    let mut order = Vec::new();
    // How many rows the most advanced environment got ahead of the least: a synchronous
    // batch keeps them within one, the pool lets the others run on during a grasp.
    let mut lead = 0;
    while rows.iter().any(|r| r.len() <= steps) {
        let got = pool.recv().unwrap();
        assert_eq!(got.env_ids.len(), 2);
        let mut ids = Vec::new();
        let mut actions = Vec::new();
        for (j, &i) in got.env_ids.iter().enumerate() {
            let o = got.observations[j * dim..(j + 1) * dim].to_vec();
            let k = rows[i].len();
            actions.extend(act(&o, k));
            rows[i].push((
                o,
                got.rewards[j].to_bits(),
                got.terminated[j],
                got.truncated[j],
                got.reset[j],
            ));
            ids.push(i);
        }
        order.extend(ids.iter().copied());
        let lengths = rows.iter().map(Vec::len);
        lead = lead.max(lengths.clone().max().unwrap_or(0) - lengths.min().unwrap_or(0));
        pool.send(&ids, &actions).unwrap();
    }
    let mut episodes = 0;
    for i in 0..n {
        let first_difference = (0..=steps).find(|&k| rows[i][k] != reference[i][k]);
        assert_eq!(
            first_difference, None,
            "environment {i}: first differing row"
        );
        episodes += reference[i].iter().filter(|r| r.4).count();
    }
    println!(
        "pool: {n} environments x {steps} steps identical to the batch, {episodes} episodes, \
         {grasps} grasps, lead up to {lead} rows, first ids received {:?}",
        &order[..8]
    );
    assert!(
        lead > 2,
        "{lead}: environments must run on while another grasps"
    );
    assert!(
        episodes > n,
        "{episodes}: episodes must end and reset within the test"
    );
    assert!(
        grasps >= n,
        "{grasps}: the grasp routine must run within the test"
    );
}

/// The pool refuses what would corrupt or hang it, naming the field and the value.
#[test]
fn pool_refuses_bad_calls() {
    use grasp_core::task::GraspPool;
    let config = config_with(&["cube_60"]);
    for (n, m, t) in [(0, 1, 1), (2, 0, 1), (2, 3, 1), (2, 1, 2000)] {
        let err = GraspPool::new(config.clone(), n, m, 0, t)
            .err()
            .expect("refused");
        assert!(
            matches!(err, grasp_core::task::TaskError::InvalidParameter { .. }),
            "{err}"
        );
    }
    let mut pool = GraspPool::new(config, 2, 1, 0, 1).unwrap();
    let message = |e: grasp_core::task::TaskError| e.to_string();
    assert!(message(pool.recv().unwrap_err()).contains("0 environments in flight"));
    let zero = [0.0f32; 4];
    assert!(message(pool.send(&[2], &zero).unwrap_err()).contains("env_ids[0] = 2"));
    assert!(message(pool.send(&[0, 0], &[0.0; 8]).unwrap_err()).contains("env_ids[1] = 0"));
    assert!(message(pool.send(&[0], &[0.0; 3]).unwrap_err()).contains("actions = 3 values"));
    let bad = [0.0, f32::NAN, 0.0, 0.0];
    assert!(message(pool.send(&[1], &bad).unwrap_err()).contains("env[1].action[1]"));
    assert_eq!(pool.in_flight(), 0, "a refused send queues nothing");
    pool.send(&[1], &zero).unwrap();
    assert!(message(pool.send(&[1], &zero).unwrap_err()).contains("env_ids[0] = 1"));
    let first = pool.recv().unwrap();
    assert_eq!(
        (first.env_ids.clone(), first.reset.clone()),
        (vec![1], vec![true])
    );
    pool.send(&[1], &zero).unwrap();
    let second = pool.recv().unwrap();
    assert_eq!((second.env_ids, second.reset), (vec![1], vec![false]));
    assert_eq!(pool.in_flight(), 0);
}

/// A step whose observation buffer has the wrong length is refused, and the episode it was
/// called on goes on exactly as if the call had not been made (it used to be dropped when
/// the observation could not be written, so the next step found no episode).
#[test]
fn a_step_refused_for_its_observation_buffer_keeps_the_episode() {
    let config = Arc::new(config_with(&["cube_60"]));
    let models = Arc::new(TaskModels::load(&config).unwrap());
    let dim = config.observation_dim();
    let mut refused = GraspEnv::new(config.clone(), models.clone(), 5);
    let mut reference = GraspEnv::new(config.clone(), models, 5);
    let (mut obs, mut obs_ref) = (vec![0.0f32; dim], vec![0.0f32; dim]);
    refused.reset(Some(0), &mut obs).unwrap();
    reference.reset(Some(0), &mut obs_ref).unwrap();
    let action = [0.3f32, -0.2, 0.0, 0.1];
    refused.step(&action, 0, &mut obs).unwrap();
    reference.step(&action, 0, &mut obs_ref).unwrap();

    let mut short = vec![0.0f32; dim - 1];
    assert!(refused.step(&action, 0, &mut short).is_err());

    for k in 2..=4 {
        let o = refused
            .step(&action, 0, &mut obs)
            .expect("the episode goes on");
        let o_ref = reference.step(&action, 0, &mut obs_ref).unwrap();
        assert_eq!(o.info.steps, k);
        assert_eq!(o, o_ref, "step {k}");
        assert_eq!(obs, obs_ref, "step {k}");
    }
}

/// Residual actions: an agent that outputs zeros is the scripted planner, episode for episode
/// (with the agent's own grasp trigger and grip mode in the action, whose zero residual keeps
/// the planner's: its own trigger, basic mode); a residual moves the hand and its trigger
/// grasps at once; the planner's own residual is zeros; the scale is checked.
#[test]
fn residual_actions_start_at_the_planner() {
    use grasp_core::task::ActionConfig;
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let plain = TaskConfig {
        action: ActionConfig {
            grasp_now: true,
            grip_mode_choice: true,
            ..ActionConfig::default()
        },
        ..config_with(&["cube_60", "can", "banana"])
    };
    let residual = TaskConfig {
        action: ActionConfig {
            residual_scale: 0.5,
            ..plain.action.clone()
        },
        ..plain.clone()
    };
    let zeros = |c: &TaskConfig, _: &[f32]| vec![0.0f32; c.action_dim()];
    let planned = grasp_core::task::evaluate(&plain, 2, 60, &act).unwrap();
    let zero_residual = grasp_core::task::evaluate(&residual, 2, 60, &zeros).unwrap();
    assert_eq!(planned, zero_residual);
    assert!(planned.iter().filter(|r| r.success).count() >= 4);
    assert_eq!(
        planner.act(&residual, &vec![0.0; residual.observation_dim()]),
        vec![0.0f32; 6]
    );

    let models = Arc::new(TaskModels::load(&residual).unwrap());
    let step_once = |a: &[f32]| {
        let mut env = GraspEnv::new(Arc::new(residual.clone()), models.clone(), 0);
        let mut obs = vec![0.0f32; env.config().observation_dim()];
        env.reset(Some(5), &mut obs).unwrap();
        let before = obs.clone();
        let o = env.step(a, 0, &mut obs).unwrap();
        (before, obs, o)
    };
    let (before, zero_obs, _) = step_once(&[0.0; 6]);
    // A full residual along x moves the tool by up to half a translation step (25 mm) from
    // the planner's move, less where the planner's own value leaves less room before the
    // clip: in one of the two directions at least half of that.
    let moved = [1.0f32, -1.0].map(|x| {
        let (_, pushed_obs, _) = step_once(&[x, 0.0, 0.0, 0.0, 0.0, 0.0]);
        f64::from(pushed_obs[0] - zero_obs[0]) * f64::from(x)
    });
    assert!(
        moved.iter().all(|&d| d > -1e-6) && moved.iter().any(|&d| d > 0.012),
        "residual x moved the tool {moved:?} m beyond the planner's"
    );
    assert!(zero_obs != before);
    let (_, _, grasped) = step_once(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    assert!(
        grasped.terminated && grasped.info.physics_steps > 0,
        "the residual trigger grasps at once: {:?}",
        grasped.info
    );

    let too_big = TaskConfig {
        action: ActionConfig {
            residual_scale: 2.5,
            ..ActionConfig::default()
        },
        ..plain
    };
    let e = too_big.validate().unwrap_err().to_string();
    assert!(
        e.contains("action.residual_scale") && e.contains("2.5") && e.contains("[0, 2]"),
        "{e}"
    );
}

/// The grasp choice (`action.kind = "grasp"`): one agent step runs the whole episode; the
/// zero choice is the planner with its own trigger, record for record; a turn of the choice
/// turns the hand; the episode's log replays bit for bit and a snapshot of it restores; the
/// settings that cannot go with it are refused by name.
#[test]
fn grasp_choice_runs_the_planners_grasp_in_one_step() {
    use grasp_core::task::{ActionConfig, ActionKind};
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let own_trigger = TaskConfig {
        action: ActionConfig {
            grasp_now: true,
            grip_mode_choice: true,
            ..ActionConfig::default()
        },
        ..config_with(&["cube_60", "can", "banana"])
    };
    let choice = TaskConfig {
        action: ActionConfig {
            kind: ActionKind::Grasp,
            grasp_now: false,
            ..own_trigger.action.clone()
        },
        ..own_trigger.clone()
    };
    choice.validate().unwrap();
    assert_eq!(choice.action_dim(), 5);
    assert_eq!(
        planner.act(&choice, &vec![0.0; choice.observation_dim()]),
        vec![0.0f32; 5]
    );
    let zeros = |c: &TaskConfig, _: &[f32]| vec![0.0f32; c.action_dim()];
    let planned = grasp_core::task::evaluate(&own_trigger, 2, 70, &act).unwrap();
    let chosen = grasp_core::task::evaluate(&choice, 2, 70, &zeros).unwrap();
    assert_eq!(planned, chosen);
    assert!(
        chosen.iter().filter(|r| r.success).count() >= 4,
        "{chosen:?}"
    );

    let models = Arc::new(TaskModels::load(&choice).unwrap());
    let one_step = |a: &[f32]| {
        let mut env = GraspEnv::new(Arc::new(choice.clone()), models.clone(), 0);
        let mut obs = vec![0.0f32; env.config().observation_dim()];
        env.reset_with(Some(3), Some(0), &mut obs).unwrap();
        let o = env.step(a, 0, &mut obs).unwrap();
        assert!(
            o.terminated || o.truncated,
            "one step ends the episode: {:?}",
            o.info
        );
        assert!(
            env.step(a, 0, &mut obs).is_err(),
            "a finished episode refuses a step"
        );
        (obs, o)
    };
    let (straight, o) = one_step(&[0.0; 5]);
    assert!(o.info.steps > 1 && o.info.physics_steps > 0, "{:?}", o.info);
    let (turned, _) = one_step(&[0.0, 0.0, 1.0, 0.0, 0.0]);
    let turn = (f64::from(turned[3] - straight[3]).abs()) % std::f64::consts::PI;
    assert!(
        (turn - std::f64::consts::FRAC_PI_2).abs() < 5f64.to_radians(),
        "a full yaw choice turns the hand by 90 degrees: {} degrees",
        turn.to_degrees()
    );

    let dir = tempfile::tempdir().unwrap();
    let mut batch = GraspBatch::new(choice.clone(), 2, 43, AutoresetMode::NextStep, 1).unwrap();
    batch.record_episodes(Some(dir.path().to_path_buf()), 1);
    batch.reset(Some(43)).unwrap();
    let out = batch
        .step(&[0.3, -0.2, 0.4, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert!(out
        .terminated
        .iter()
        .zip(&out.truncated)
        .all(|(t, u)| *t || *u));
    let snapshot = batch.snapshot().unwrap();
    let mut restored = GraspBatch::new(choice.clone(), 2, 0, AutoresetMode::NextStep, 1).unwrap();
    restored.restore(&snapshot).unwrap();
    let files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    for f in &files {
        let report = grasp_core::task::replay(f).unwrap();
        assert!(report.identical, "{:?}", report.first_mismatch);
        assert_eq!((report.steps, report.observations_compared), (1, 2));
        assert!(
            report.summary.messages > 20,
            "every motion's poses: {:?}",
            report.summary
        );
    }

    for (action, field) in [
        (
            ActionConfig {
                grasp_now: true,
                ..choice.action.clone()
            },
            "action.grasp_now",
        ),
        (
            ActionConfig {
                residual_scale: 0.5,
                ..choice.action.clone()
            },
            "action.residual_scale",
        ),
        (
            ActionConfig {
                choice_yaw_deg: 120.0,
                ..choice.action.clone()
            },
            "action.choice_yaw_deg",
        ),
    ] {
        let bad = TaskConfig {
            action,
            ..choice.clone()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

/// Shape features (`observation.shape_features`) follow the outline in the observation, and
/// the scripted planner reads the outline alone: its episodes are the same with them.
#[test]
fn shape_features_leave_the_planner_as_it_is() {
    use grasp_core::task::ObservationConfig;
    let planner = grasp_core::task::ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let plain = config_with(&["cube_60", "banana"]);
    let shaped = TaskConfig {
        observation: ObservationConfig {
            shape_features: true,
            ..ObservationConfig::default()
        },
        ..plain.clone()
    };
    assert_eq!(shaped.observation_dim(), plain.observation_dim() + 64);
    let a = grasp_core::task::evaluate(&plain, 2, 80, &act).unwrap();
    let b = grasp_core::task::evaluate(&shaped, 2, 80, &act).unwrap();
    assert_eq!(a, b);
    assert!(a.iter().filter(|r| r.success).count() >= 3, "{a:?}");
}
