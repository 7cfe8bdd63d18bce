//! Binding of the episode re-runs ([`grasp_core::task::rerun`]): evaluated episodes re-run
//! with a shaded picture of their final scene and an MCAP log, for evaluation reports.

use grasp_core::policy::MlpPolicy;
use grasp_core::task::{
    rerun_episodes_with_progress, EpisodeView, RerunRequest, ScriptedPlanner, TaskConfig,
};
use pyo3::prelude::*;

use crate::errors::{policy_err, task_err, InvalidInputError};
use crate::interrupt::interruptible;
use crate::to_python::to_python;

/// Re-runs evaluated episodes of `policy` ("scripted" or the path of a native `.npz`
/// policy) under `config_json`, exactly as `evaluate_scripted` / `evaluate_policy` ran
/// them, in parallel.
///
/// `requests_json` is a JSON list of `{"seed", "object", "image", "mcap"}`: the record's
/// `seed` and `object`, and the PNG of the final scene (a `width` x `height` shaded view
/// from an oblique camera) and the MCAP log to write (`null`: none). Returns a list, in
/// order, of `{"record", "episode_seed", "image", "mcap"}` dicts - `record` is the re-run's
/// episode record, equal to the evaluated one. Every file is written whole or not at all.
/// `progress` and Ctrl-C as for `evaluate_scripted` (the re-runs finished keep their files).
#[pyfunction]
#[pyo3(signature = (config_json, policy, requests_json, width = 480, height = 360, progress = None))]
pub(crate) fn render_episodes<'py>(
    py: Python<'py>,
    config_json: &str,
    policy: &str,
    requests_json: &str,
    width: u32,
    height: u32,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let config = TaskConfig::from_json(config_json).map_err(task_err)?;
    let requests: Vec<RerunRequest> = serde_json::from_str(requests_json).map_err(|e| {
        InvalidInputError::new_err(format!(
            "invalid input: requests_json: {e}; expected a list of {{\"seed\", \"object\", \
             \"image\", \"mcap\"}}"
        ))
    })?;
    for (name, v) in [("width", width), ("height", height)] {
        if !(16..=4096).contains(&v) {
            return Err(InvalidInputError::new_err(format!(
                "invalid input: {name} = {v}; expected [16, 4096] pixels"
            )));
        }
    }
    let view = EpisodeView {
        width,
        height,
        ..EpisodeView::default()
    };
    let reports = if policy == "scripted" {
        interruptible(py, progress.as_ref(), move |progress| {
            let planner = ScriptedPlanner::default();
            let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
            rerun_episodes_with_progress(&config, &requests, &view, &act, progress)
                .map_err(task_err)
        })?
    } else {
        let actor = MlpPolicy::load(policy).map_err(policy_err)?;
        actor.check_task(&config).map_err(policy_err)?;
        interruptible(py, progress.as_ref(), move |progress| {
            // As `grasp_core::policy::evaluate_policy` runs it (the dimensions are checked
            // above, so `act` cannot fail).
            let zero = vec![0.0; actor.action_dim()];
            let act = |_c: &TaskConfig, o: &[f32]| actor.act(o).unwrap_or_else(|_| zero.clone());
            rerun_episodes_with_progress(&config, &requests, &view, &act, progress)
                .map_err(task_err)
        })?
    };
    to_python(py, &reports)
}
