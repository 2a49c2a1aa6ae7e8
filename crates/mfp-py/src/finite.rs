//! Which results are not finite: the maths is finite for every input the parsing accepts, so
//! a non-finite probability, mean, covariance or likelihood is f32 overflow in the network (a
//! model file with huge weights), never a result to hand out. The checks are the core's
//! (`Prediction::check_finite`, `Likelihood::check_finite`); this names the model.

use pyo3::prelude::*;

use mfp_core::{Likelihood, MfpError, Model};

use crate::errors::ModelError;
use crate::prediction::Computed;

/// The ModelError of a non-finite result.
fn non_finite_error(model: &Model, e: MfpError) -> PyErr {
    ModelError::new_err(format!("model {:?}: {e}", model.name()))
}

/// A ModelError if any probability, mean or covariance of `c` is not finite.
pub fn check_prediction(c: &Computed, model: &Model) -> PyResult<()> {
    c.pred
        .check_finite()
        .map_err(|e| non_finite_error(model, e))
}

/// As [`check_prediction`] for the likelihoods of the evaluated agents.
pub fn check_likelihood(model: &Model, l: &Likelihood) -> PyResult<()> {
    l.check_finite().map_err(|e| non_finite_error(model, e))
}
