//! Long task work reports its progress and stops when cancelled: evaluations count their
//! episodes and return `TaskError::Cancelled` within a physics step of a cancel, even in the
//! middle of a long grasp; cancelled re-runs leave no picture and no log behind.

use std::sync::{Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

use grasp_core::progress::Progress;
use grasp_core::task::{
    evaluate, evaluate_subset_with_progress, evaluate_with_progress, rerun_episodes_with_progress,
    EpisodeView, GraspConfig, RerunRequest, ScriptedPlanner, TaskConfig, TaskError,
};

/// One test at a time: the tests share rayon's pool, and a cancelled evaluation would wait
/// for the episodes of the others on it, which is not what its timing measures.
fn alone() -> MutexGuard<'static, ()> {
    static POOL: Mutex<()> = Mutex::new(());
    POOL.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn config(hold_time: f64) -> TaskConfig {
    // Every step of the hold runs: a long hold must stay long for the cancel to land in it
    // (the quasi-static shortcuts would end a settled hold early).
    let mut grasp = GraspConfig {
        hold_time,
        ..GraspConfig::default()
    };
    grasp.quasi_static.enabled = false;
    TaskConfig {
        objects: vec!["mug".into(), "cube_40".into()],
        grasp,
        ..TaskConfig::default()
    }
}

/// Runs `work` with a [`Progress`] that another thread cancels `delay` after the work
/// announced its total; the result, the seconds from the cancel to the end, the progress.
fn cancelled_after<T: Send>(
    delay: Duration,
    work: impl FnOnce(&Progress) -> T + Send,
) -> (T, f64, Progress) {
    let progress = Progress::new();
    let watcher = progress.clone();
    thread::scope(|scope| {
        let canceller = scope.spawn(move || {
            while watcher.total() == 0 {
                thread::sleep(Duration::from_millis(5));
            }
            thread::sleep(delay);
            watcher.cancel();
            Instant::now()
        });
        let result = work(&progress);
        let ended = Instant::now();
        let cancelled_at = canceller.join().unwrap();
        let seconds = ended.saturating_duration_since(cancelled_at).as_secs_f64();
        (result, seconds, progress)
    })
}

#[test]
fn an_evaluation_counts_its_episodes_and_gives_the_same_records() {
    let _alone = alone();
    let config = config(2.0);
    let planner = ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let progress = Progress::new();
    let counted = evaluate_with_progress(&config, 2, 7, &act, &progress).unwrap();
    assert_eq!((progress.done(), progress.total()), (4, 4));
    assert_eq!(counted, evaluate(&config, 2, 7, &act).unwrap());
}

#[test]
fn a_subset_of_the_episodes_gives_the_whole_evaluations_records_for_them() {
    let _alone = alone();
    let config = config(0.5);
    let planner = ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let whole = evaluate(&config, 3, 11, &act).unwrap();
    // Out of order, across both objects, one episode twice.
    let indices = [5, 0, 3, 5];
    let progress = Progress::new();
    let part =
        evaluate_subset_with_progress(&config, 3, 11, Some(&indices), &act, &progress).unwrap();
    let expected: Vec<_> = indices.iter().map(|&i| whole[i].clone()).collect();
    assert_eq!(part, expected);
    assert_eq!((progress.done(), progress.total()), (4, 4));
    assert_eq!(part[2].object, "cube_40");
    assert_eq!(part[2].seed, 11 + 1000);
    let e = evaluate_subset_with_progress(&config, 3, 11, Some(&[6]), &act, &Progress::new())
        .unwrap_err()
        .to_string();
    assert!(e.contains("episode index = 6") && e.contains("0..6"), "{e}");
}

#[test]
fn a_cancelled_evaluation_stops_inside_a_long_grasp() {
    let _alone = alone();
    // A 60 s hold: the grasp step of an episode runs tens of thousands of physics steps
    // (over ten seconds); the cancel comes while the first ones are in it.
    let config = config(60.0);
    let planner = ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let started = Instant::now();
    let (result, seconds, progress) = cancelled_after(Duration::from_millis(1500), |progress| {
        evaluate_with_progress(&config, 1000, 0, &act, progress)
    });
    match result {
        Err(TaskError::Cancelled(c)) => {
            assert_eq!((c.done, c.total), (0, 2000), "{c}");
        }
        other => panic!("expected Cancelled, got {other:?}"),
    }
    println!(
        "stopped {seconds:.3} s after the cancel, {:.2} s after the start, {} episodes done",
        started.elapsed().as_secs_f64(),
        progress.done()
    );
    assert!(seconds < 1.0, "took {seconds:.2} s to stop");
}

#[test]
fn cancelled_reruns_write_no_files() {
    let _alone = alone();
    let dir = tempfile::tempdir().unwrap();
    let config = config(60.0);
    let planner = ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let requests: Vec<RerunRequest> = ["mug", "cube_40"]
        .iter()
        .map(|name| RerunRequest {
            seed: 0,
            object: name.to_string(),
            image: Some(dir.path().join(format!("{name}.png"))),
            mcap: Some(dir.path().join(format!("{name}.mcap"))),
        })
        .collect();
    let view = EpisodeView::default();
    let (result, seconds, _) = cancelled_after(Duration::from_millis(1500), |progress| {
        rerun_episodes_with_progress(&config, &requests, &view, &act, progress)
    });
    assert!(matches!(result, Err(TaskError::Cancelled(_))), "{result:?}");
    assert!(seconds < 1.0, "took {seconds:.2} s to stop");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}
