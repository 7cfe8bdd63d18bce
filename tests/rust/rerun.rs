//! Evaluated episodes re-run with a picture and an episode log (`task::rerun`): the re-run
//! ends with the evaluated record bit for bit, its MCAP log re-simulates bit for bit to the
//! same outcome, and the picture is a real shaded view.

use std::collections::HashSet;
use std::sync::Arc;

use grasp_core::task::{
    evaluate, replay, rerun_episodes, EpisodeView, GraspEnv, RerunRequest, ScriptedPlanner,
    TaskConfig, TaskModels,
};

fn config() -> TaskConfig {
    TaskConfig {
        objects: vec!["mug".into(), "cube_40".into()],
        ..TaskConfig::default()
    }
}

/// Straight down wherever the hand starts: hits the table or closes beside the object.
fn descend(_c: &TaskConfig, _o: &[f32]) -> Vec<f32> {
    vec![0.0, 0.0, -1.0, 0.0]
}

#[test]
fn reruns_reproduce_the_evaluated_episodes_with_picture_and_log() {
    let dir = tempfile::tempdir().unwrap();
    let config = config();
    let planner = ScriptedPlanner::default();
    let scripted = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let mut outcomes = HashSet::new();
    for (name, records) in [
        ("scripted", evaluate(&config, 1, 3, &scripted).unwrap()),
        ("descend", evaluate(&config, 1, 3, &descend).unwrap()),
    ] {
        let requests: Vec<RerunRequest> = records
            .iter()
            .map(|r| RerunRequest {
                seed: r.seed,
                object: r.object.clone(),
                image: Some(dir.path().join(format!("{name}_{}.png", r.object))),
                mcap: Some(dir.path().join(format!("{name}_{}.mcap", r.object))),
            })
            .collect();
        let view = EpisodeView::default();
        let reports = if name == "scripted" {
            rerun_episodes(&config, &requests, &view, &scripted).unwrap()
        } else {
            rerun_episodes(&config, &requests, &view, &descend).unwrap()
        };
        assert_eq!(reports.len(), records.len());
        for (record, report) in records.iter().zip(&reports) {
            println!(
                "{name} {}: success {}, failure {:?}, return {}, {} steps",
                record.object, record.success, record.failure, record.episode_return, record.length
            );
            outcomes.insert(record.success);
            // Exactly the evaluated episode: every field, floats bit for bit.
            assert_eq!(&report.record, record);
            let log = report.mcap.as_ref().unwrap();
            let replayed = replay(log).unwrap();
            assert!(replayed.identical, "{:?}", replayed.first_mismatch);
            assert_eq!(replayed.episode_seed, report.episode_seed);
            assert_eq!(replayed.steps, record.length as usize);
            assert_eq!(
                (replayed.success, replayed.failure),
                (record.success, record.failure)
            );
            let picture = image::open(report.image.as_ref().unwrap())
                .unwrap()
                .to_rgb8();
            assert_eq!(picture.dimensions(), (view.width, view.height));
            let colours: HashSet<[u8; 3]> = picture.pixels().map(|p| p.0).collect();
            assert!(colours.len() > 50, "{} colours", colours.len());
        }
    }
    assert_eq!(outcomes.len(), 2, "both successes and failures re-run");
    // Nothing but the requested files is left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 8);
}

#[test]
fn rerun_refuses_an_object_outside_the_set() {
    let request = RerunRequest {
        seed: 0,
        object: "teapot".into(),
        image: None,
        mcap: None,
    };
    let err = rerun_episodes(&config(), &[request], &EpisodeView::default(), &descend)
        .unwrap_err()
        .to_string();
    assert!(err.contains("teapot") && err.contains("cube_40"), "{err}");
}

#[test]
fn the_scene_of_an_episode_in_flight_is_not_handed_out() {
    let config = Arc::new(config());
    let models = Arc::new(TaskModels::load(&config).unwrap());
    let mut env = GraspEnv::new(config.clone(), models, 1);
    assert!(env.finished_scene().unwrap().is_none());
    let mut obs = vec![0.0; config.observation_dim()];
    env.reset(Some(1), &mut obs).unwrap();
    assert!(env.finished_scene().unwrap().is_none());
    loop {
        let o = env.step(&[0.0, 0.0, -1.0, 0.0], 0, &mut obs).unwrap();
        if o.terminated || o.truncated {
            break;
        }
        assert!(env.finished_scene().unwrap().is_none());
    }
    let scene = env.finished_scene().unwrap().unwrap();
    assert!(scene.palm.z > scene.object_com.z);
}
