//! Reward: the weighted terms of one step (distance, time, collision, success, grasp
//! quality; the weights are [`crate::task::RewardConfig`]'s).

use nalgebra::{Point3, Vector3};

use super::episode::Episode;
use super::info::{Failure, RewardTerms, StepInfo, StepOutcome};
use super::Setup;
use crate::task::config::{DistanceKernel, QualityMeasure};

impl Episode {
    /// Scores a step into `outcome` (a step the physics faulted in is left unscored).
    pub(super) fn score(&self, setup: &Setup, outcome: &mut StepOutcome) {
        if outcome.info.failure != Failure::SimFault {
            let terms = self.reward(setup, &outcome.info);
            outcome.info.reward = terms;
            outcome.reward = terms.total;
        }
    }

    /// The reward terms of the step that `info` describes.
    fn reward(&self, setup: &Setup, info: &StepInfo) -> RewardTerms {
        let r = &setup.config.reward;
        let tool = setup
            .models
            .arm
            .tool_pose(&self.q)
            .map(|p| p.translation.vector)
            .unwrap_or_else(|_| Vector3::from(self.target[..3].try_into().unwrap_or([0.0; 3])));
        let com = self.object_pose * Point3::from(self.model.mass_properties.center_of_mass.coords);
        let d = (com.coords - tool).norm();
        let r_d = match r.distance_kernel {
            DistanceKernel::Tanh => 1.0 - (r.distance_gain * d).tanh(),
            DistanceKernel::Sigmoid => 1.0 - 1.0 / (1.0 + (-r.distance_gain * d).exp()),
        };
        let r_t = if self.steps > r.time_limit_steps {
            -1.0
        } else {
            0.0
        };
        let r_c = if info.failure == Failure::Collision {
            -1.0
        } else {
            0.0
        };
        let r_s = if info.success { 1.0 } else { 0.0 };
        let r_q = match r.quality {
            QualityMeasure::CentroidScore => info.quality,
            QualityMeasure::Epsilon => (info.epsilon / r.epsilon_scale).min(1.0),
        };
        let mut t = RewardTerms {
            distance: r.distance_weight * r_d,
            time: r.time_weight * r_t,
            collision: r.collision_weight * r_c,
            success: r.success_reward * r_s,
            quality: r.quality_weight * r_s * r_q,
            total: 0.0,
        };
        t.total = t.distance + t.time + t.collision + t.success + t.quality;
        t
    }
}
