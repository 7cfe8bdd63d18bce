//! Native policies: trained actors run without torch.
//!
//! [`MlpPolicy`] is the deterministic actor of Stable-Baselines3's TD3 and DDPG (`actor.mu`:
//! linear layers with ReLU between them and a tanh on the output) and of SAC in deterministic
//! mode (`latent_pi` then `mu`, tanh of the mean) - the same computation, so one file format
//! serves all three. The weights come from a numpy `.npz` file ([`npz`]), never a pickle:
//!
//! | array | shape | meaning |
//! |---|---|---|
//! | `layers.{i}.weight` | \[out, in\] | weight of linear layer i (torch's `nn.Linear` layout) |
//! | `layers.{i}.bias` | \[out\] | its bias |
//! | `obs_mean`, `obs_scale` (optional) | \[observation dim\] | input normalisation: `(obs - mean) * scale` |
//! | `obs_clip` (optional) | \[\] or \[1\] | clip of the normalised input to +-clip |
//! | `activation` (optional) | \[\] or \[1\] | hidden activation: 0 ReLU (default), 1 tanh |
//!
//! The action is `tanh` of the last layer: already in the task's [-1, 1] action box.

pub mod npz;

use std::path::Path;

use thiserror::Error;

use crate::bounded_read::FileKind;
use crate::float_text::Compact;
use crate::progress::Progress;
use crate::task::{evaluate_subset_with_progress, EpisodeRecord, TaskConfig, TaskError};

/// Errors of loading or running a policy.
#[derive(Debug, Error)]
pub enum PolicyError {
    /// The file could not be read.
    #[error("policy file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The path names something other than a regular file (a FIFO, a device, a directory),
    /// refused before anything is read.
    #[error("policy file {path}: not a regular file ({kind})")]
    NotRegularFile {
        /// The file.
        path: String,
        /// What it is.
        kind: FileKind,
    },
    /// The file is larger than [`npz::MAX_FILE_BYTES`].
    #[error("policy file {path}: file is {bytes} bytes, above the limit of {limit} bytes")]
    TooLarge {
        /// The file.
        path: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// The file is not a readable zip (npz) archive.
    #[error("policy file {path}: not a readable .npz archive: {reason}")]
    Zip {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// An array of the archive is not a readable `.npy` array.
    #[error("policy file {path}, array {array:?}: {reason}")]
    Npy {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// What is wrong.
        reason: String,
    },
    /// A required array is missing.
    #[error("policy file {path}: no array {array:?} ({what})")]
    Missing {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// What it should hold.
        what: &'static str,
    },
    /// An array has the wrong shape or invalid values.
    #[error("policy file {path}, array {array:?}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// What is wrong (shape found and expected, or the bad value).
        reason: String,
    },
    /// The policy does not fit the input it was given.
    #[error("policy input: {0}")]
    Input(String),
    /// The task refused its configuration or failed.
    #[error(transparent)]
    Task(#[from] TaskError),
}

/// Hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// max(0, x) (SB3's default for TD3, DDPG and SAC).
    Relu,
    /// tanh(x).
    Tanh,
}

/// One linear layer, weight [out, in] row-major.
#[derive(Debug, Clone, PartialEq)]
struct Dense {
    weight: Vec<f32>,
    bias: Vec<f32>,
    inputs: usize,
    outputs: usize,
}

impl Dense {
    fn forward(&self, x: &[f32], y: &mut Vec<f32>) {
        y.clear();
        for (row, b) in self.weight.chunks_exact(self.inputs).zip(&self.bias) {
            // f32 accumulation in torch's order of terms is not guaranteed; f64 keeps the
            // native result within rounding of torch's whatever its summation order.
            let s: f64 = row
                .iter()
                .zip(x)
                .map(|(w, v)| f64::from(*w) * f64::from(*v))
                .sum();
            y.push((s + f64::from(*b)) as f32);
        }
    }
}

/// Input normalisation `clip((obs - mean) * scale, -clip, clip)`.
#[derive(Debug, Clone, PartialEq)]
struct Normalisation {
    mean: Vec<f32>,
    scale: Vec<f32>,
    clip: Option<f32>,
}

/// A deterministic MLP actor with a tanh output (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct MlpPolicy {
    layers: Vec<Dense>,
    activation: Activation,
    normalisation: Option<Normalisation>,
}

/// Most layers accepted (a hostile file cannot make the loader loop for long).
const MAX_LAYERS: usize = 64;

impl MlpPolicy {
    /// Loads an actor from a `.npz` file (layout in the module documentation).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let arrays = npz::read_npz(path)?;
        Self::from_arrays(arrays, path.display().to_string())
    }

    /// Loads an actor from `.npz` bytes held in memory; `label` names them in errors as the
    /// file name does for [`MlpPolicy::load`].
    pub fn from_npz_bytes(bytes: &[u8], label: impl Into<String>) -> Result<Self, PolicyError> {
        let file = label.into();
        let arrays = npz::read_npz_bytes(bytes, file.clone())?;
        Self::from_arrays(arrays, file)
    }

    fn from_arrays(
        mut arrays: std::collections::BTreeMap<String, npz::Array>,
        file: String,
    ) -> Result<Self, PolicyError> {
        let invalid = |array: &str, reason: String| PolicyError::Invalid {
            path: file.clone(),
            array: array.to_string(),
            reason,
        };
        let mut layers: Vec<Dense> = Vec::new();
        for i in 0..=MAX_LAYERS {
            let wname = format!("layers.{i}.weight");
            let bname = format!("layers.{i}.bias");
            let Some(w) = arrays.remove(&wname) else {
                break;
            };
            if i == MAX_LAYERS {
                return Err(invalid(&wname, format!("more than {MAX_LAYERS} layers")));
            }
            let b = arrays.remove(&bname).ok_or_else(|| PolicyError::Missing {
                path: file.clone(),
                array: bname.clone(),
                what: "the bias of a layer whose weight is present",
            })?;
            let &[outputs, inputs] = w.shape.as_slice() else {
                return Err(invalid(
                    &wname,
                    format!("shape {:?}; expected [out, in]", w.shape),
                ));
            };
            if outputs == 0 || inputs == 0 {
                return Err(invalid(&wname, format!("empty shape {:?}", w.shape)));
            }
            if let Some(prev) = layers.last() {
                if prev.outputs != inputs {
                    return Err(invalid(
                        &wname,
                        format!(
                            "shape {:?}; expected [_, {}] (the previous layer's outputs)",
                            w.shape, prev.outputs
                        ),
                    ));
                }
            }
            if b.shape != [outputs] {
                return Err(invalid(
                    &bname,
                    format!("shape {:?}; expected [{outputs}]", b.shape),
                ));
            }
            for (name, a) in [(&wname, &w), (&bname, &b)] {
                if let Some(v) = a.data.iter().find(|v| !v.is_finite()) {
                    return Err(invalid(name, format!("non-finite value {v}")));
                }
            }
            layers.push(Dense {
                weight: w.data,
                bias: b.data,
                inputs,
                outputs,
            });
        }
        // Layers are read up to the first missing number; one found beyond it would be
        // dropped without a word.
        let next = layers.len();
        let stray = arrays
            .keys()
            .filter(|k| k.starts_with("layers."))
            .min_by_key(|k| (!k.ends_with(".weight"), *k));
        if let Some(stray) = stray {
            let reason = if *stray == format!("layers.{next}.bias") {
                format!("no \"layers.{next}.weight\" for this bias")
            } else {
                format!(
                    "layer {next} is missing (no \"layers.{next}.weight\"); layers are \
                     numbered 0, 1, 2, ... without gaps"
                )
            };
            return Err(invalid(stray, reason));
        }
        let Some(first) = layers.first() else {
            return Err(PolicyError::Missing {
                path: file,
                array: "layers.0.weight".into(),
                what: "the first linear layer",
            });
        };
        let input_dim = first.inputs;
        let scalar = |arrays: &std::collections::BTreeMap<String, npz::Array>,
                      name: &str|
         -> Result<Option<f32>, PolicyError> {
            match arrays.get(name) {
                None => Ok(None),
                Some(a) if a.data.len() == 1 && a.shape.len() <= 1 => Ok(Some(a.data[0])),
                Some(a) => Err(invalid(
                    name,
                    format!("shape {:?}; expected a scalar", a.shape),
                )),
            }
        };
        let activation = match scalar(&arrays, "activation")? {
            None => Activation::Relu,
            Some(0.0) => Activation::Relu,
            Some(1.0) => Activation::Tanh,
            Some(v) => {
                return Err(invalid(
                    "activation",
                    format!("{}; expected 0 (ReLU) or 1 (tanh)", Compact::from(v)),
                ))
            }
        };
        let clip = scalar(&arrays, "obs_clip")?;
        if let Some(c) = clip {
            if !(c.is_finite() && c > 0.0) {
                return Err(invalid(
                    "obs_clip",
                    format!("{}; expected a positive number", Compact::from(c)),
                ));
            }
        }
        let normalisation = match (arrays.get("obs_mean"), arrays.get("obs_scale")) {
            (None, None) => None,
            (Some(m), Some(s)) => {
                for (name, a) in [("obs_mean", m), ("obs_scale", s)] {
                    if a.shape != [input_dim] {
                        return Err(invalid(
                            name,
                            format!("shape {:?}; expected [{input_dim}]", a.shape),
                        ));
                    }
                    if let Some(v) = a.data.iter().find(|v| !v.is_finite()) {
                        return Err(invalid(name, format!("non-finite value {v}")));
                    }
                }
                if s.data.iter().all(|&v| v == 0.0) {
                    return Err(invalid(
                        "obs_scale",
                        "every value is 0, which erases the observation; expected a non-zero \
                         scale"
                            .into(),
                    ));
                }
                Some(Normalisation {
                    mean: m.data.clone(),
                    scale: s.data.clone(),
                    clip,
                })
            }
            (Some(_), None) | (None, Some(_)) => {
                return Err(PolicyError::Missing {
                    path: file,
                    array: if arrays.contains_key("obs_mean") {
                        "obs_scale".into()
                    } else {
                        "obs_mean".into()
                    },
                    what: "obs_mean and obs_scale come together",
                })
            }
        };
        Ok(MlpPolicy {
            layers,
            activation,
            normalisation,
        })
    }

    /// Length of the observation the actor takes.
    pub fn observation_dim(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    /// Length of the action it gives.
    pub fn action_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// Layer widths, input first (e.g. [78, 400, 300, 4]).
    pub fn widths(&self) -> Vec<usize> {
        let mut w = vec![self.observation_dim()];
        w.extend(self.layers.iter().map(|l| l.outputs));
        w
    }

    /// Hidden activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Whether the actor normalises its input.
    pub fn normalises_input(&self) -> bool {
        self.normalisation.is_some()
    }

    /// The action for one observation.
    pub fn act(&self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        if obs.len() != self.observation_dim() {
            return Err(PolicyError::Input(format!(
                "observation of {} values; the policy takes {}",
                obs.len(),
                self.observation_dim()
            )));
        }
        // NaN passes through every layer (and the clip) unnoticed; refuse it by index instead.
        if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
            return Err(PolicyError::Input(format!(
                "observation value {i} is {}; expected a finite number",
                obs[i]
            )));
        }
        let mut x: Vec<f32> = match &self.normalisation {
            None => obs.to_vec(),
            Some(n) => obs
                .iter()
                .zip(n.mean.iter().zip(&n.scale))
                .map(|(o, (m, s))| {
                    let v = (o - m) * s;
                    n.clip.map_or(v, |c| v.clamp(-c, c))
                })
                .collect(),
        };
        let mut y = Vec::new();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward(&x, &mut y);
            if i < last {
                match self.activation {
                    Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(0.0)),
                    Activation::Tanh => y.iter_mut().for_each(|v| *v = v.tanh()),
                }
            } else {
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
            std::mem::swap(&mut x, &mut y);
        }
        // Finite weights can still overflow f32 in a hidden layer (1e38 * 1e38), and infinity
        // times a zero weight is NaN: say so rather than hand NaN to the task as an action.
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(PolicyError::Input(format!(
                "action value {i} is {} for this observation: the weights overflow f32",
                x[i]
            )));
        }
        Ok(x)
    }

    /// Actions for a batch of observations laid out row after row.
    pub fn act_batch(&self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let d = self.observation_dim();
        if !obs.len().is_multiple_of(d) {
            return Err(PolicyError::Input(format!(
                "{} values are not whole observations of {d}",
                obs.len()
            )));
        }
        let mut out = Vec::with_capacity(obs.len() / d * self.action_dim());
        for row in obs.chunks_exact(d) {
            out.extend(self.act(row)?);
        }
        Ok(out)
    }

    /// Checks that the actor fits `config`'s observation and action.
    pub fn check_task(&self, config: &TaskConfig) -> Result<(), PolicyError> {
        let (d, a) = (config.observation_dim(), config.action_dim());
        if self.observation_dim() != d || self.action_dim() != a {
            return Err(PolicyError::Input(format!(
                "the policy maps {} observation values to {} actions; the task has {d} and {a} \
                 (observation.perimeter_points must match the training configuration)",
                self.observation_dim(),
                self.action_dim()
            )));
        }
        Ok(())
    }
}

/// Evaluates `policy` like [`evaluate()`](crate::task::evaluate()) (every object of
/// `config`'s set `episodes` times, lift-verified, episodes in parallel).
pub fn evaluate_policy(
    config: &TaskConfig,
    policy: &MlpPolicy,
    episodes: usize,
    seed: u64,
) -> Result<Vec<EpisodeRecord>, PolicyError> {
    evaluate_policy_with_progress(config, policy, episodes, seed, &Progress::new())
}

/// [`evaluate_policy`], counting the episodes in `progress` and stopping when it is
/// cancelled, as [`evaluate_with_progress`](crate::task::evaluate_with_progress) does.
pub fn evaluate_policy_with_progress(
    config: &TaskConfig,
    policy: &MlpPolicy,
    episodes: usize,
    seed: u64,
    progress: &Progress,
) -> Result<Vec<EpisodeRecord>, PolicyError> {
    evaluate_policy_subset_with_progress(config, policy, episodes, seed, None, progress)
}

/// [`evaluate_policy_with_progress`] for the episodes at `indices` of the whole evaluation's
/// order, each seeded as there, as
/// [`evaluate_subset_with_progress`] does.
pub fn evaluate_policy_subset_with_progress(
    config: &TaskConfig,
    policy: &MlpPolicy,
    episodes: usize,
    seed: u64,
    indices: Option<&[usize]>,
    progress: &Progress,
) -> Result<Vec<EpisodeRecord>, PolicyError> {
    policy.check_task(config)?;
    let zero = vec![0.0; policy.action_dim()];
    // The dimensions are checked above, so `act` cannot fail inside the episodes.
    let act = |_c: &TaskConfig, obs: &[f32]| policy.act(obs).unwrap_or_else(|_| zero.clone());
    let records = evaluate_subset_with_progress(config, episodes, seed, indices, &act, progress)?;
    Ok(records)
}
