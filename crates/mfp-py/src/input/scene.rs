//! A scene's arguments: histories, futures, neighbour lists, headings and `given` plans,
//! checked against the model (steps, agents, the edge budget) and built into a core `Scene`.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString};

use mfp_core::{Agent, Model, NeighborPolicy, Path2, Scene};

use super::arrays::{check_rank3, float_array, paths, shape_str, type_name};
use super::scalars::{index, Kind};
use crate::errors::value_error;

pub fn parse_histories(obj: &Bound<'_, PyAny>, hist_steps: usize) -> PyResult<Vec<Path2>> {
    parse_histories_of(obj, hist_steps, false)
}

/// `histories`, with `allow_empty` also `[0, hist_steps, 2]` (a scene nobody is in).
pub fn parse_histories_of(
    obj: &Bound<'_, PyAny>,
    hist_steps: usize,
    allow_empty: bool,
) -> PyResult<Vec<Path2>> {
    let expected = format!("[N, {hist_steps}, 2] (N agents, hist_steps={hist_steps}, x/y)");
    let a = float_array(obj, "histories", &expected)?;
    let rows = (allow_empty && a.ndim() == 3 && a.shape()[0] == 0).then_some(0);
    let (n, t) = check_rank3(&a, "histories", &expected, rows, hist_steps, "hist_steps")?;
    paths(&a, "histories", n, t, |_| false)
}

/// `rasterize`'s `histories`: `[N, T, 2]` with N, T >= 1 (any T), finite.
pub fn parse_raster_histories(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Path2>> {
    let a = float_array(obj, "histories", "[N, T, 2]")?;
    let shape = a.shape();
    if shape.len() != 3 || shape[0] == 0 || shape[1] == 0 || shape[2] != 2 {
        return Err(value_error(format!(
            "histories: expected an array of shape [N, T, 2] with N, T >= 1, got shape {}",
            shape_str(shape)
        )));
    }
    paths(&a, "histories", shape[0], shape[1], |_| false)
}

/// `futures` `[N, fut_steps, 2]`; rows of `skip` agents are not checked (they get replaced).
pub fn parse_futures(
    obj: &Bound<'_, PyAny>,
    rows: usize,
    fut_steps: usize,
    skip: &[usize],
) -> PyResult<Vec<Path2>> {
    let expected = format!("[N={rows}, {fut_steps}, 2] (N agents, fut_steps={fut_steps}, x/y)");
    let a = float_array(obj, "futures", &expected)?;
    let (n, t) = check_rank3(&a, "futures", &expected, Some(rows), fut_steps, "fut_steps")?;
    paths(&a, "futures", n, t, |i| skip.contains(&i))
}

pub fn parse_neighbors(
    obj: Option<&Bound<'_, PyAny>>,
    rows: usize,
) -> PyResult<Option<Vec<Vec<usize>>>> {
    let Some(obj) = obj else {
        return Ok(None);
    };
    let expected = format!("None or a list of N={rows} lists of agent indices (one per agent)");
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Err(value_error(format!(
            "neighbors: expected {expected}, got {}",
            type_name(obj)
        )));
    }
    let iter = obj.try_iter().map_err(|_| {
        value_error(format!(
            "neighbors: expected {expected}, got {}",
            type_name(obj)
        ))
    })?;
    let items: Vec<Bound<'_, PyAny>> = iter.collect::<PyResult<_>>()?;
    if items.len() != rows {
        return Err(value_error(format!(
            "neighbors: expected {expected}, got {} lists",
            items.len()
        )));
    }
    let mut lists = Vec::with_capacity(rows);
    let mut seen = vec![false; rows];
    for (a, item) in items.into_iter().enumerate() {
        let name = format!("neighbors[{a}]");
        if item.is_instance_of::<PyString>() || item.is_instance_of::<PyBytes>() {
            return Err(value_error(format!(
                "{name}: expected a list of agent indices, got {}",
                type_name(&item)
            )));
        }
        let inner = item.try_iter().map_err(|_| {
            value_error(format!(
                "{name}: expected a list of agent indices, got {}",
                type_name(&item)
            ))
        })?;
        let mut list = Vec::new();
        for m in inner {
            let m = index(&m?, &name)?;
            if m < 0 || m as u64 >= rows as u64 {
                return Err(value_error(format!(
                    "{name}: neighbour index {m} is out of range for a scene of {rows} agents \
                     (expected 0..={})",
                    rows - 1
                )));
            }
            let m = m as usize;
            if m == a {
                return Err(value_error(format!(
                    "{name}: agent {a} cannot be its own neighbour"
                )));
            }
            if seen[m] {
                return Err(value_error(format!("{name}: agent {m} is listed twice")));
            }
            seen[m] = true;
            list.push(m);
        }
        for &m in &list {
            seen[m] = false;
        }
        lists.push(list);
    }
    Ok(Some(lists))
}

pub fn parse_headings(obj: Option<&Bound<'_, PyAny>>, rows: usize) -> PyResult<Option<Vec<f64>>> {
    let Some(obj) = obj else {
        return Ok(None);
    };
    let expected = format!("[N={rows}] (radians, world frame)");
    let a = float_array(obj, "headings", &expected)?;
    if a.shape() != [rows] {
        return Err(value_error(format!(
            "headings: expected None or an array of shape {expected}, got shape {}",
            shape_str(a.shape())
        )));
    }
    let h: Vec<f64> = a.iter().copied().collect();
    if let Some(i) = h.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "headings: agent {i} heading is not finite ({})",
            h[i]
        )));
    }
    Ok(Some(h))
}

/// `given` `{agent_index: [fut_steps, 2]}`, sorted by agent.
pub fn parse_given(
    obj: Option<&Bound<'_, PyAny>>,
    rows: usize,
    fut_steps: usize,
    kind: Kind,
) -> PyResult<Vec<(usize, Path2)>> {
    let Some(obj) = obj else {
        return Ok(Vec::new());
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        value_error(format!(
            "given: expected None or a dict {{agent_index: array [{fut_steps}, 2]}}, got {}",
            type_name(obj)
        ))
    })?;
    if dict.is_empty() {
        return Ok(Vec::new());
    }
    if kind != Kind::Interactive {
        return Err(value_error(format!(
            "given: plans (a hypothetical rollout) need rollout='interactive', got rollout='{}'",
            kind.name()
        )));
    }
    let mut out = Vec::with_capacity(dict.len());
    for (k, v) in dict.iter() {
        let n = index(&k, "given")?;
        if rows == 0 {
            return Err(value_error(format!(
                "given: agent index {n} is out of range: the scene has no agents"
            )));
        }
        if n < 0 || n as u64 >= rows as u64 {
            return Err(value_error(format!(
                "given: agent index {n} is out of range for a scene of {rows} agents (expected 0..={})",
                rows - 1
            )));
        }
        let name = format!("given[{n}]");
        let expected = format!("[{fut_steps}, 2] (fut_steps={fut_steps}, x/y)");
        let a = float_array(&v, &name, &expected)?;
        if a.shape() != [fut_steps, 2] {
            return Err(value_error(format!(
                "{name}: expected a plan of shape {expected}, got shape {}",
                shape_str(a.shape())
            )));
        }
        let mut path = Vec::with_capacity(fut_steps);
        for s in 0..fut_steps {
            let p = [a[[s, 0]], a[[s, 1]]];
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(value_error(format!(
                    "{name}: step {s} is not finite ({}, {}); NaN and inf are refused",
                    p[0], p[1]
                )));
            }
            path.push(p);
        }
        out.push((n as usize, path));
    }
    out.sort_by_key(|(n, _)| *n);
    Ok(out)
}

/// Most attention edges (agent, neighbour) a scene may have: the core's limit (far above real
/// traffic scenes, low enough that the per-edge buffers cannot exhaust memory, which would
/// abort), checked here before any work so the error names the cause.
pub const MAX_EDGES: usize = mfp_core::model::MAX_EDGES;

/// Number of attention edges the scene will have under the model's policy, refused over
/// [`MAX_EDGES`].
fn check_edges(model: &Model, hist: &[Path2], neighbors: &Option<Vec<Vec<usize>>>) -> PyResult<()> {
    let n = hist.len();
    let edges = match neighbors {
        Some(lists) => lists.iter().map(Vec::len).sum(),
        None => match &model.config().neighbors {
            NeighborPolicy::None => 0,
            NeighborPolicy::All => n.saturating_mul(n.saturating_sub(1)),
            // The core's own search (a cell grid above 512 agents, not O(N²)) stops as soon
            // as the edge budget is passed; its only error here is that budget.
            policy @ NeighborPolicy::Radius { .. } => {
                let scene = Scene::new(hist.iter().map(|h| Agent::new(h)).collect());
                scene
                    .neighbor_lists(policy)
                    .map_or(usize::MAX, |l| l.edges())
            }
        },
    };
    if edges > MAX_EDGES {
        return Err(value_error(format!(
            "histories: a scene of {n} agents with {} neighbour edges under the model's neighbour \
             policy exceeds the limit of {MAX_EDGES} edges per scene; pass sparser `neighbors` lists",
            if edges == usize::MAX { "too many".to_string() } else { edges.to_string() }
        )));
    }
    Ok(())
}

pub fn build_scene(
    model: &Model,
    histories: &[Path2],
    neighbors: Option<Vec<Vec<usize>>>,
    headings: Option<Vec<f64>>,
) -> PyResult<Scene> {
    check_edges(model, histories, &neighbors)?;
    let agents = histories
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let a = Agent::new(h);
            match &headings {
                Some(hs) => a.with_heading(hs[i]),
                None => a,
            }
        })
        .collect();
    let scene = Scene::new(agents);
    Ok(match neighbors {
        Some(lists) => scene.with_neighbors(lists),
        None => scene,
    })
}
