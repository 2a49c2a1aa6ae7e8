//! `plot`'s steps: check the options, choose the tick, read the true futures, check every point
//! is drawable, choose the legend's agent and the view, draw, write the PNG atomically.
// Draws untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use super::clip::Clip;
use super::frame::{self, Frame};
use super::style::font;
use super::tick::{self, TickAgent};
use super::view::{self as pv, View, MAX_COORD, MAX_SIDE, MIN_SIDE};
use crate::error::{CliError, CliResult};
use crate::fail;
use crate::files::write_png_atomic;
use crate::messages::{agent_id, PredictedAgent};

/// What to draw: the tick (`time`), the image size (`height` `None`: chosen from the view),
/// the agent the view and legend centre on (`agent`), and an explicit view (`bbox`).
#[derive(Debug, Clone, Default)]
pub struct PlotOptions {
    pub time: Option<f64>,
    pub width: u32,
    pub height: Option<u32>,
    pub agent: Option<String>,
    pub bbox: Option<View>,
}

/// [`run_with`] at a fixed image size, whole scene, legend for the most moving agent.
pub fn run(
    input: &str,
    out: &str,
    time: Option<f64>,
    width: u32,
    height: u32,
) -> CliResult<String> {
    let opts = PlotOptions {
        time,
        width,
        height: Some(height),
        agent: None,
        bbox: None,
    };
    run_with(input, out, &opts).map(|(line, _)| line)
}

/// A drawable point, or an error naming the agent and what the point is.
fn drawable(
    input: &str,
    tick_time: u64,
    a: &PredictedAgent,
    what: &str,
    p: (f64, f64),
) -> CliResult<(f64, f64)> {
    if p.0.abs() <= MAX_COORD && p.1.abs() <= MAX_COORD {
        return Ok(p);
    }
    let mut id =
        a.id.as_ref()
            .map_or_else(|| "null".to_string(), agent_id::display);
    if id.len() > 40 {
        id = format!("{}…", id.chars().take(40).collect::<String>());
    }
    fail!(
        "{input}: tick at {tick_time} ns: agent {id}: {what} point ({}, {}) is more than {MAX_COORD:e} m from the origin; cannot draw it",
        p.0,
        p.1
    )
}

/// Every point drawn for one agent (history, mode means, true future), checked drawable.
fn points(
    input: &str,
    tick_time: u64,
    a: &PredictedAgent,
    truth: &[(f64, f64)],
) -> CliResult<Vec<(f64, f64)>> {
    let mut pts = Vec::new();
    for p in &a.history {
        pts.push(drawable(input, tick_time, a, "history", (p[0], p[1]))?);
    }
    for (k, m) in a.modes.iter().enumerate() {
        for p in &m.mean {
            let what = format!("mode {k} mean");
            pts.push(drawable(input, tick_time, a, &what, (p[0], p[1]))?);
        }
    }
    for &p in truth {
        pts.push(drawable(input, tick_time, a, "true future", p)?);
    }
    Ok(pts)
}

/// How far an agent's most likely mode travels from its current position (m).
fn likely_travel(a: &PredictedAgent) -> f64 {
    let probs = &a.mode_probs;
    let Some(k) = (0..probs.len()).max_by(|&i, &j| {
        let (pi, pj) = (probs.get(i).copied(), probs.get(j).copied());
        pi.partial_cmp(&pj).unwrap_or(std::cmp::Ordering::Equal)
    }) else {
        return 0.0;
    };
    let now = a.history.last();
    let end = a.modes.get(k).and_then(|m| m.mean.last());
    match (now, end) {
        (Some(n), Some(e)) => {
            let d = ((e[0] - n[0]).powi(2) + (e[1] - n[1]).powi(2)).sqrt();
            if d.is_finite() {
                d
            } else {
                0.0
            }
        }
        _ => 0.0,
    }
}

/// The legend's agent: `--agent`, else the one whose most likely mode travels farthest.
fn focus(agents: &[TickAgent], wanted: Option<&str>) -> Option<usize> {
    match wanted {
        Some(id) => agents.iter().position(|a| tick::names(&a.agent, id)),
        None => agents
            .iter()
            .enumerate()
            .map(|(i, a)| (i, likely_travel(&a.agent)))
            .fold(None, |best: Option<(usize, f64)>, (i, d)| match best {
                Some((_, bd)) if bd >= d => best,
                _ => Some((i, d)),
            })
            .map(|(i, _)| i),
    }
}

/// Every model that predicted the drawn agents, in order of appearance.
fn model_names(agents: &[TickAgent]) -> String {
    let mut names: Vec<&str> = Vec::new();
    for a in agents {
        let n = a.model.as_str();
        if !n.is_empty() && !names.contains(&n) {
            names.push(n);
        }
    }
    if names.is_empty() {
        "model".to_string()
    } else {
        names.join(" + ")
    }
}

fn check(opts: &PlotOptions) -> CliResult<()> {
    let (time, width) = (opts.time, opts.width);
    let height_ok = opts
        .height
        .is_none_or(|h| (MIN_SIDE..=MAX_SIDE).contains(&h));
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !height_ok {
        let height = opts.height.unwrap_or(0);
        fail!(
            "--width and --height must be {MIN_SIDE} to {MAX_SIDE} pixels (got {width} × {height})"
        );
    }
    if time.is_some_and(|t| !t.is_finite()) {
        fail!("--time must be a finite number of seconds");
    }
    Ok(())
}

/// The chosen view and image height, and the caption's note on a stretched axis.
struct Layout {
    view: View,
    height: u32,
    note: String,
}

fn layout(opts: &PlotOptions, all_box: View, focus_box: Option<View>, has_font: bool) -> Layout {
    let (width, wanted) = (opts.width, opts.agent.as_deref());
    let mut note = String::new();
    // A long thin strip (a highway) is drawn whole with its short axis stretched, unless the
    // user asked for an agent or a box (equal scale then).
    let strip =
        opts.bbox.is_none() && wanted.is_none() && pv::is_strip(all_box, width as f64 / 800.0);
    let raw = match (opts.bbox, wanted, focus_box) {
        (Some(b), _, _) => b,
        (None, Some(_), Some(fb)) => fb,
        _ => all_box,
    };
    let height = opts.height.unwrap_or_else(|| pv::auto_height(width, raw));
    // The plotting area inside the margins, label areas and caption (see `frame::draw`).
    let (pw, ph) = if has_font {
        (
            width as f64 - 24.0 - 40.0,
            height as f64 - 24.0 - 30.0 - 30.0,
        )
    } else {
        (width as f64 - 24.0, height as f64 - 24.0)
    };
    let aspect = (pw.max(1.0)) / (ph.max(1.0));
    let min_side = if opts.bbox.is_some() { 0.0 } else { 10.0 };
    let view = if strip {
        let v = pv::grow(raw, min_side);
        let (sx, sy) = (pw / (v.1 - v.0), ph / (v.3 - v.2));
        let (axis, factor) = if sy > sx {
            ("y", sy / sx)
        } else {
            ("x", sx / sy)
        };
        note = format!(" · {axis} stretched ×{factor:.0} (--agent ID or --bbox for equal scale)");
        v
    } else {
        pv::fit(raw, aspect, min_side)
    };
    Layout { view, height, note }
}

/// Draw one tick; returns the summary line and warnings (e.g. `--time` outside the log).
pub fn run_with(input: &str, out: &str, opts: &PlotOptions) -> CliResult<(String, Vec<String>)> {
    check(opts)?;
    let (time, width) = (opts.time, opts.width);
    let wanted = opts.agent.as_deref();
    // Pass 1: the predictions to draw, each agent keeping its model's `dt` for the window of
    // its true future.
    let chosen = tick::choose(input, time, wanted)?;
    let (t0, tick_time) = (chosen.first_time, chosen.tick.time_ns);
    let mut warnings = Vec::new();
    let drawn_s = tick_time.saturating_sub(t0) as f64 * 1e-9;
    if let Some(t) = time {
        let end_s = chosen.last_time.saturating_sub(t0) as f64 * 1e-9;
        warnings.extend(pv::time_warning(t, end_s, drawn_s));
    }
    let positive = |d: f64| Some(d).filter(|d| d.is_finite() && *d > 0.0);
    let dt = positive(chosen.tick.dt).unwrap_or(0.1);
    let agents = chosen.tick.agents;
    let steps_of = |a: &TickAgent| a.agent.modes.first().map_or(0, |m| m.mean.len());
    let fut_steps = agents.first().map_or(0, steps_of);
    // Pass 2: the true future of the drawn agents.
    // Saturating: a huge `dt` (or step count) in the message must not wrap the window around.
    let horizon_s = agents
        .iter()
        .map(|a| steps_of(a) as f64 * positive(a.dt).unwrap_or(dt))
        .fold(fut_steps as f64 * dt, f64::max);
    let horizon_end = tick_time.saturating_add((horizon_s * 1e9) as u64);
    let truth = tick::true_futures(input, tick_time, horizon_end, &agents)?;
    let per_agent = agents
        .iter()
        .zip(&truth)
        .map(|(a, tr)| points(input, tick_time, &a.agent, tr))
        .collect::<CliResult<Vec<_>>>()?;
    let all: Vec<(f64, f64)> = per_agent.iter().flatten().copied().collect();
    let Some(all_box) = pv::bounds(&all) else {
        fail!("{input}: the chosen tick has no agents");
    };
    let focus = focus(&agents, wanted);
    let focus_box = focus
        .and_then(|i| per_agent.get(i))
        .and_then(|p| pv::bounds(p));
    let has_font = font();
    let Layout { view, height, note } = layout(opts, all_box, focus_box, has_font);
    let (x0, x1, y0, y1) = view;
    let (w, h) = (x1 - x0, y1 - y0);
    // Lines are clipped to the view widened by its own size on each side.
    let clip: Clip = (x0 - w, x1 + w, y0 - h, y1 + h);
    let caption = format!(
        "{} · t = {drawn_s:.1} s · {} agents{note}",
        model_names(&agents),
        agents.len()
    );
    // Drawn into memory, written once complete: plotters' file backend writes whatever it
    // holds when dropped, so a failed drawing would leave a partial PNG at `out`.
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    let f = Frame {
        size: (width, height),
        view,
        clip,
        has_font,
        caption,
        agents: &agents,
        truth: &truth,
        points: &per_agent,
        focus,
        fut_steps,
        dt,
    };
    frame::draw(&mut pixels, &f).map_err(|e| CliError(format!("{out}: cannot draw: {e}")))?;
    write_png_atomic(out, (width, height), &pixels)?;
    let line = format!(
        "{out}: {} agents at t = {drawn_s:.3} s (tick time {tick_time} ns), view x {x0:.1}..{x1:.1} m, y {y0:.1}..{y1:.1} m",
        agents.len(),
    );
    Ok((line, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_times_are_checked_before_reading() {
        // 65536 × 65536 × 3 bytes would overflow plotters' u32 pixel count (then index past
        // the buffer); 0 leaves no chart.
        for (w, h) in [(0, 800), (1000, 0), (65_536, 65_536), (8193, 100), (15, 15)] {
            let e = run("missing.mcap", "out.png", None, w, h).err().unwrap().0;
            assert!(e.starts_with("--width and --height"), "{e}");
        }
        for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = run("missing.mcap", "out.png", Some(t), 100, 100)
                .err()
                .unwrap()
                .0;
            assert!(e.starts_with("--time"), "{e}");
        }
    }
}
