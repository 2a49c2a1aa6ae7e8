//! `Model.score_plans`: planning by hypothetical rollouts (`mfp_core::planning`) for Python.
//! Inputs are validated into Rust values first (ValueError naming the argument, the plan and
//! the step), then all plans are scored in parallel with the GIL released.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use mfp_core::planning::{ranking, PlanOptions};
use mfp_core::{MfpError, Model, Path2};

use crate::errors::{input_error, value_error};
use crate::finite::check_prediction;
use crate::input::{float_array, shape_str, Kind};
use crate::job::Job;
use crate::output::array;
use crate::prediction::Computed;

/// `plans` `[P, fut_steps, 2]`, finite.
fn parse_plans(obj: &Bound<'_, PyAny>, fut_steps: usize) -> PyResult<Vec<Path2>> {
    let expected = format!("[P, {fut_steps}, 2] (P plans, fut_steps={fut_steps}, x/y)");
    let a = float_array(obj, "plans", &expected)?;
    let shape = a.shape().to_vec();
    if shape.len() != 3 || shape[0] == 0 || shape[1] != fut_steps || shape[2] != 2 {
        return Err(value_error(format!(
            "plans: expected an array of shape {expected} with P >= 1, got shape {}",
            shape_str(&shape)
        )));
    }
    let mut out = Vec::with_capacity(shape[0]);
    for i in 0..shape[0] {
        let mut path = Vec::with_capacity(fut_steps);
        for t in 0..fut_steps {
            let p = [a[[i, t, 0]], a[[i, t, 1]]];
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(value_error(format!(
                    "plans: plan {i}, step {t} is not finite ({}, {}); NaN and inf are refused",
                    p[0], p[1]
                )));
            }
            path.push(p);
        }
        out.push(path);
    }
    Ok(out)
}

fn plan_error(e: MfpError) -> PyErr {
    match e {
        MfpError::Plan { plan, reason } => value_error(format!("plans: plan {plan}: {reason}")),
        MfpError::Argument { argument, reason } => value_error(format!("{argument}: {reason}")),
        MfpError::AgentArgument {
            argument,
            agent,
            reason,
        } => value_error(format!("{argument}: agent {agent}: {reason}")),
        other => input_error(other),
    }
}

/// See `PyModel::score_plans`.
#[allow(clippy::too_many_arguments)]
pub fn score_plans<'py>(
    model: &Model,
    py: Python<'py>,
    histories: &Bound<'py, PyAny>,
    ego: i64,
    plans: &Bound<'py, PyAny>,
    neighbors: Option<&Bound<'py, PyAny>>,
    headings: Option<&Bound<'py, PyAny>>,
    context: Option<&Bound<'py, PyAny>>,
    options: PlanOptions,
) -> PyResult<Bound<'py, PyList>> {
    let job = Job::parse(
        model,
        histories,
        neighbors,
        headings,
        None,
        Kind::Interactive,
    )?
    .with_context(model, context)?;
    let rows = job.scene.len();
    let ego = usize::try_from(ego)
        .ok()
        .filter(|&e| e < rows)
        .ok_or_else(|| {
            value_error(format!(
                "ego: agent index {ego} is out of range (the scene has {rows} agents)"
            ))
        })?;
    let paths = parse_plans(plans, model.fut_steps())?;
    let scores = py
        .detach(|| model.score_plans(&job.scene, ego, &paths, &options))
        .map_err(plan_error)?;
    let order = ranking(&scores);
    let out = PyList::empty(py);
    for s in scores {
        let d = PyDict::new(py);
        let rank = order.iter().position(|&o| o == s.plan).map_or(0, |r| r + 1);
        d.set_item("plan", s.plan)?;
        d.set_item("rank", rank)?;
        d.set_item("log_likelihood", s.log_likelihood)?;
        d.set_item("p_within", s.p_within)?;
        d.set_item("p_within_lower", s.p_within_lower)?;
        d.set_item("p_within_upper", s.p_within_upper)?;
        let n = s.p_within_agent.len();
        d.set_item("p_within_agent", array(py, &[n], s.p_within_agent)?)?;
        d.set_item("riskiest_agent", s.riskiest_agent)?;
        d.set_item("expected_min_distance", s.expected_min_distance)?;
        d.set_item("expected_min_distance_se", s.expected_min_distance_se)?;
        d.set_item("p_within_sampled", s.p_within_sampled)?;
        d.set_item("p_within_sampled_se", s.p_within_sampled_se)?;
        let k = s.mode_posterior.len();
        d.set_item("mode_posterior", array(py, &[k], s.mode_posterior)?)?;
        let c = Computed::new(s.prediction);
        check_prediction(&c, model)?;
        d.set_item("prediction", c.into_py(py, Kind::Interactive)?)?;
        out.append(d)?;
    }
    Ok(out)
}
