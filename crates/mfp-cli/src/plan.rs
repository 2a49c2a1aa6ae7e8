//! `mfp-cli plan`: score candidate ego plans by hypothetical rollouts
//! ([`mfp_core::Model::score_plans`]) and print them ranked — risk first (the probability that
//! another agent comes within the safety radius), then how normal the plan looks to the model.
//!
//! PLANS.json: `{"ego": ID, "plans": [{"name": "yield", "path": [[x, y], ...]}, ...]}`, `ID` the
//! ego's id in SCENE.json, each path `fut_steps` world positions (the first one step after now).
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use mfp_core::planning::{ranking, PlanOptions, PlanScore};
use mfp_core::{MfpError, Model, Path2, Prediction, Rollout};
use serde::Serialize;
use serde_json::Value;

use crate::error::{CliError, CliResult, Context};
use crate::fail;
use crate::messages::agent_id;
use crate::output::{self, PredictionDoc};
use crate::scene_json::{path, read_json, SceneFile};

/// A candidate plan as read from PLANS.json.
pub struct NamedPlan {
    pub name: String,
    pub path: Path2,
}

/// PLANS.json, resolved against the scene.
pub struct PlanFile {
    pub ego: usize,
    pub plans: Vec<NamedPlan>,
}

impl PlanFile {
    pub fn read(file: &str, scene: &SceneFile) -> CliResult<Self> {
        let v = read_json(file)?;
        let Some(top) = v.as_object() else {
            fail!("{file}: expected an object {{\"ego\": ID, \"plans\": [...]}}");
        };
        if let Some(k) = top.keys().find(|k| *k != "ego" && *k != "plans") {
            fail!("{file}: unknown key `{k}` (expected `ego`, `plans`)");
        }
        let Some(ev) = top.get("ego") else {
            fail!(
                "{file}: no `ego` (the id of the planning agent in {})",
                scene.path
            );
        };
        let Ok(id) = agent_id::parse(ev) else {
            fail!("{file}: `ego` is {ev}, expected an agent id (an integer or a string)");
        };
        let Some(ego) = scene.lookup_key(&agent_id::key(&id)) else {
            fail!("{file}: ego {ev} is not an agent of {}", scene.path);
        };
        let Some(list) = top.get("plans").and_then(Value::as_array) else {
            fail!("{file}: no `plans` list");
        };
        if list.is_empty() {
            fail!("{file}: `plans` is empty");
        }
        let mut plans = Vec::with_capacity(list.len());
        for (i, p) in list.iter().enumerate() {
            let Some(obj) = p.as_object() else {
                fail!("{file}: plan {i}: expected {{\"name\": ..., \"path\": [[x, y], ...]}}");
            };
            if let Some(k) = obj.keys().find(|k| *k != "name" && *k != "path") {
                fail!("{file}: plan {i}: unknown key `{k}` (expected `name`, `path`)");
            }
            let name = match obj.get("name") {
                None | Some(Value::Null) => format!("plan {i}"),
                Some(Value::String(s)) if !s.trim().is_empty() => s.clone(),
                Some(other) => fail!("{file}: plan {i}: `name` is {other}, expected a string"),
            };
            if plans.iter().any(|q: &NamedPlan| q.name == name) {
                fail!("{file}: plan {i}: the name {name:?} is used twice");
            }
            let Some(pv) = obj.get("path") else {
                fail!("{file}: plan {i} ({name:?}): no `path`");
            };
            let path = path(pv, "position")
                .map_err(|e| CliError(format!("{file}: plan {i} ({name:?}): {e}")))?;
            plans.push(NamedPlan { name, path });
        }
        Ok(PlanFile { ego, plans })
    }
}

/// What `plan` reads and writes.
pub struct PlanArgs<'a> {
    pub scene: &'a str,
    pub plans: &'a str,
    pub options: PlanOptions,
    /// PLAN.json with every plan's figures and the others' reactions.
    pub out: Option<&'a str>,
    /// A PNG of the plans and the reactions, one panel per plan.
    pub png: Option<&'a str>,
    pub size: (u32, u32),
}

#[derive(Serialize)]
struct AgentRisk {
    id: Value,
    p_within: f64,
}

#[derive(Serialize)]
struct PlanOut<'a> {
    rank: usize,
    name: &'a str,
    log_likelihood: f64,
    p_within: f64,
    p_within_lower: f64,
    p_within_upper: f64,
    riskiest_agent: Option<Value>,
    expected_min_distance: Option<f64>,
    expected_min_distance_se: Option<f64>,
    /// P(< radius) under the model's own joint (paths drawn whole), from the same draws.
    p_within_sampled: Option<f64>,
    p_within_sampled_se: Option<f64>,
    /// Largest shift of any other agent's mode mean from its prediction without the plan.
    reaction: f64,
    agents: Vec<AgentRisk>,
    /// The hypothetical rollout: the ego fixed to the plan, the others' reactions.
    prediction: PredictionDoc<'a>,
}

#[derive(Serialize)]
struct PlanDoc<'a> {
    ego: Value,
    radius: f64,
    distance_samples: usize,
    seed: u64,
    units: &'a str,
    /// Best first.
    plans: Vec<PlanOut<'a>>,
}

/// Score the plans; returns the table to print.
pub fn run(model: &Model, args: &PlanArgs<'_>) -> CliResult<String> {
    let sf = SceneFile::read_for_model(args.scene, model)?;
    let pf = PlanFile::read(args.plans, &sf)?;
    let paths: Vec<Path2> = pf.plans.iter().map(|p| p.path.clone()).collect();
    let ids = sf.id_names();
    let ctx = Context {
        scene: args.scene,
        futures: None,
        given: None,
        ids: &ids,
    };
    let scores = model
        .score_plans(&sf.scene, pf.ego, &paths, &args.options)
        .map_err(|e| match e {
            MfpError::Plan { plan, reason } => {
                let name = pf.plans.get(plan).map_or("?", |p| p.name.as_str());
                CliError(format!("{}: plan {plan} ({name:?}): {reason}", args.plans))
            }
            MfpError::Argument { argument, reason } if argument == "radius" => {
                CliError(format!("--radius: {reason}"))
            }
            MfpError::Argument { argument, reason } if argument == "distance_samples" => {
                CliError(format!("--samples: {reason}"))
            }
            other => ctx.core(other),
        })?;
    let order = ranking(&scores);
    let free = model
        .predict(&sf.scene, Rollout::Interactive)
        .map_err(|e| ctx.core(e))?;
    let reactions: Vec<f64> = scores
        .iter()
        .map(|s| reaction(&s.prediction, &free, pf.ego))
        .collect();
    let units = model.config().units.as_str();
    let name_of = |i: usize| pf.plans.get(i).map_or("?", |p| p.name.as_str());
    let id_of = |n: usize| sf.ids.get(n).map(agent_id::to_value);
    if let Some(out) = args.out {
        let plans = order
            .iter()
            .enumerate()
            .filter_map(|(rank, &i)| {
                let s = scores.get(i)?;
                Some(PlanOut {
                    rank: rank + 1,
                    name: name_of(i),
                    log_likelihood: s.log_likelihood,
                    p_within: s.p_within,
                    p_within_lower: s.p_within_lower,
                    p_within_upper: s.p_within_upper,
                    riskiest_agent: s.riskiest_agent.and_then(id_of),
                    expected_min_distance: s.expected_min_distance,
                    expected_min_distance_se: s.expected_min_distance_se,
                    p_within_sampled: s.p_within_sampled,
                    p_within_sampled_se: s.p_within_sampled_se,
                    reaction: reactions.get(i).copied().unwrap_or(f64::NAN),
                    agents: s
                        .p_within_agent
                        .iter()
                        .enumerate()
                        .filter(|(n, _)| *n != pf.ego)
                        .filter_map(|(n, &p)| {
                            Some(AgentRisk {
                                id: id_of(n)?,
                                p_within: p,
                            })
                        })
                        .collect(),
                    prediction: output::prediction(
                        model,
                        &sf,
                        &s.prediction,
                        "hypothetical",
                        &[pf.ego],
                    ),
                })
            })
            .collect();
        let doc = PlanDoc {
            ego: id_of(pf.ego).unwrap_or(Value::Null),
            radius: args.options.radius,
            distance_samples: args.options.distance_samples,
            seed: args.options.seed,
            units,
            plans,
        };
        output::emit(&doc, Some(out), true)?;
    }
    if let Some(png) = args.png {
        let names: Vec<&str> = pf.plans.iter().map(|p| p.name.as_str()).collect();
        crate::plan_plot::draw(
            png,
            args.size,
            &sf,
            pf.ego,
            &names,
            &scores,
            &order,
            &args.options,
            &reactions,
        )?;
    }
    Ok(table(
        &sf,
        pf.ego,
        &pf.plans,
        &scores,
        &order,
        &reactions,
        &args.options,
        units,
    ))
}

/// How far the others' predictions move because of the plan: the largest distance between an
/// agent's mode mean under the plan and without it (the plain interactive rollout).
fn reaction(with_plan: &Prediction, free: &Prediction, ego: usize) -> f64 {
    let mut most = 0.0f64;
    for j in (0..free.n_agents()).filter(|&j| j != ego) {
        for k in 0..free.modes() {
            for t in 0..free.fut_steps() {
                most = most.max((with_plan.mean(j, k, t) - free.mean(j, k, t)).norm());
            }
        }
    }
    most
}

#[allow(clippy::too_many_arguments)]
fn table(
    sf: &SceneFile,
    ego: usize,
    plans: &[NamedPlan],
    scores: &[PlanScore],
    order: &[usize],
    reactions: &[f64],
    options: &PlanOptions,
    units: &str,
) -> String {
    let r = options.radius;
    let others = sf.len().saturating_sub(1);
    let mut s = format!(
        "ego {} in {}: {} plans, {others} other agents, safety radius {r} {units}\n",
        sf.who(ego),
        sf.path,
        plans.len(),
    );
    let width = plans
        .iter()
        .map(|p| p.name.chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    s.push_str(&format!(
        "{:>4}  {:<width$}  {:>12}  {:>17}  {:>15}  {:>14}  {:>14}  {:>14}  {:>12}\n",
        "rank",
        "plan",
        format!("P(< {r} {units})"),
        "bounds",
        "sampled",
        "closest agent",
        format!("E[min dist] {units}"),
        "log-lik (nats)",
        format!("reaction {units}"),
    ));
    for (rank, &i) in order.iter().enumerate() {
        let (Some(p), Some(x)) = (plans.get(i), scores.get(i)) else {
            continue;
        };
        let closest = x
            .riskiest_agent
            .and_then(|n| sf.ids.get(n))
            .map_or("-".to_string(), |id| {
                format!("id {}", agent_id::display(id))
            });
        let dist = match (x.expected_min_distance, x.expected_min_distance_se) {
            (Some(m), Some(se)) => format!("{m:.2} ± {se:.2}"),
            _ => "-".to_string(),
        };
        let sampled = match (x.p_within_sampled, x.p_within_sampled_se) {
            (Some(p), Some(se)) => format!("{p:.3} ± {se:.3}"),
            _ => "-".to_string(),
        };
        s.push_str(&format!(
            "{:>4}  {:<width$}  {:>12.4}  {:>17}  {:>15}  {:>14}  {:>14}  {:>14.1}  {:>12.1e}\n",
            rank + 1,
            p.name,
            x.p_within,
            format!("[{:.4}, {:.4}]", x.p_within_lower, x.p_within_upper),
            sampled,
            closest,
            dist,
            x.log_likelihood,
            reactions.get(i).copied().unwrap_or(f64::NAN),
        ));
    }
    s.push_str(
        "ranked by P (some other agent within the radius at some step; a mode per agent, the \
         steps independent), then log-lik (the plan as the ego's own future); bounds \
         hold for any joint with the same per-step marginals; sampled: the same probability \
         from the E[min dist] draws, whole paths as the model's joint has them (steps \
         correlated by its time_correlation); reaction: the largest shift of \
         another agent's predicted mode mean caused by the plan",
    );
    s
}
