//! Validation reports: the models of the core compared with the thesis's reference figures.
//!
//! - [`arm`]: the two Cartesian validation paths planned and replayed by a second model of the
//!   arm, compared as RMSE (thesis Table 4.7).

pub mod arm;
