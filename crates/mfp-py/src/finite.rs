//! Which results are not finite: the maths is finite for every input the parsing accepts, so
//! a non-finite probability, mean, covariance or likelihood is f32 overflow in the network (a
//! model file with huge weights), never a result to hand out.

use pyo3::prelude::*;

use mfp_core::{Likelihood, Model};

use crate::errors::ModelError;
use crate::prediction::Computed;

/// The ModelError of a non-finite result: agent n, `what` of mode k (at step t).
fn non_finite_error(model: &Model, n: usize, what: &str, k: usize, t: Option<usize>) -> PyErr {
    let step = t.map(|t| format!(", step {t}")).unwrap_or_default();
    ModelError::new_err(format!(
        "model {:?}: agent {n}: the {what} of mode {k}{step} is not finite: the network \
         overflows f32 arithmetic on this input (are the model's weights sane?)",
        model.name()
    ))
}

/// A ModelError if any probability, mean or covariance of `c` is not finite.
pub fn check_prediction(c: &Computed, model: &Model) -> PyResult<()> {
    let (k_n, t_n) = (c.pred.modes(), c.pred.fut_steps());
    let bad = |v: &[f64], per: usize| v.iter().position(|x| !x.is_finite()).map(|i| i / per);
    // (what, agent, mode, step): means and covariances are [N, K, T, ...].
    let per_step = |what, i: usize| (what, i / (k_n * t_n), (i / t_n) % k_n, Some(i % t_n));
    let at = bad(&c.mode_probs, 1)
        .map(|i| ("mode probability", i / k_n, i % k_n, None))
        .or_else(|| bad(&c.means, 2).map(|i| per_step("mean", i)))
        .or_else(|| bad(&c.covs, 4).map(|i| per_step("covariance", i)));
    match at {
        None => Ok(()),
        Some((what, n, k, t)) => Err(non_finite_error(model, n, what, k, t)),
    }
}

/// As [`check_prediction`] for the likelihoods of the evaluated agents.
pub fn check_likelihood(model: &Model, l: &Likelihood) -> PyResult<()> {
    let t_n = model.fut_steps();
    let k_n = model.modes();
    for (n, _) in l.evaluated.iter().enumerate().filter(|(_, e)| **e) {
        let bad = |v: &[f64]| v.iter().position(|x| !x.is_finite());
        let at = if !l.trajectory[n].is_finite() {
            Some(("trajectory log-likelihood", None))
        } else if let Some(t) = bad(&l.marginal[n * t_n..(n + 1) * t_n]) {
            Some(("marginal log-density", Some(t)))
        } else {
            bad(&l.posterior[n * k_n..(n + 1) * k_n]).map(|_| ("mode posterior", None))
        };
        if let Some((what, t)) = at {
            let step = t.map(|t| format!(" at step {t}")).unwrap_or_default();
            return Err(ModelError::new_err(format!(
                "model {:?}: agent {n}: the {what}{step} is not finite: the network overflows \
                 f32 arithmetic on this input (are the model's weights sane?)",
                model.name()
            )));
        }
    }
    Ok(())
}
