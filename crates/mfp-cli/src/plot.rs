//! `mfp-cli plot`: one tick of a replay output as a PNG — agents, histories, predicted modes
//! (alpha by probability), 2-sigma ellipses, and the true future when the log has it.
// Draws untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::HashMap;
use std::io::Write as _;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::mcap_in::McapInput;
use crate::replay::{AGENT_SCHEMA, PRED_TOPIC};
use crate::viz::ellipse;

/// Drawn points must lie within this distance of the origin (metres, each axis). Farther, an
/// f64 chart range loses the precision plotters needs, and at ±1e308 its width overflows to
/// infinity, on which plotters' tick search never ends. UTM coordinates stay below 1e7.
pub const MAX_COORD: f64 = 1e9;
/// Image sides (pixels): smaller leaves no room for a chart inside the margins; larger makes the
/// RGB buffer (3 bytes a pixel) grow past 200 MB.
pub const MIN_SIDE: u32 = 16;
pub const MAX_SIDE: u32 = 8192;

/// Register a system sans-serif font for labels, if one is installed. Once per process: plotters
/// keeps the font bytes for good (`&'static`), so each registration leaks one font file.
pub(crate) fn font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        const CANDIDATES: [&str; 4] = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ];
        for c in CANDIDATES {
            if let Ok(bytes) = std::fs::read(c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

fn pt(v: &Value) -> Option<(f64, f64)> {
    Some((v.get(0)?.as_f64()?, v.get(1)?.as_f64()?))
}

/// A drawable point, or an error naming the agent and what the point is.
fn drawable(
    input: &str,
    tick_time: u64,
    id: &Value,
    what: &str,
    p: (f64, f64),
) -> CliResult<(f64, f64)> {
    if p.0.abs() <= MAX_COORD && p.1.abs() <= MAX_COORD {
        return Ok(p);
    }
    let mut id = id.to_string();
    if id.len() > 40 {
        id = format!("{}…", id.chars().take(40).collect::<String>());
    }
    fail!(
        "{input}: tick at {tick_time} ns: agent {id}: {what} point ({}, {}) is more than {MAX_COORD:e} m from the origin; cannot draw it",
        p.0,
        p.1
    )
}

/// Box `(x0, x1, y0, y1)`.
pub(crate) type Clip = (f64, f64, f64, f64);

/// The part of segment `p`–`q` inside the box (Liang–Barsky), if any; `None` for a non-finite end.
fn clip_segment(p: (f64, f64), q: (f64, f64), b: Clip) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    if ![p.0, p.1, dx, dy].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (pk, qk) in [
        (-dx, p.0 - b.0),
        (dx, b.1 - p.0),
        (-dy, p.1 - b.2),
        (dy, b.3 - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                if r > t1 {
                    return None;
                }
                t0 = t0.max(r);
            } else {
                if r < t0 {
                    return None;
                }
                t1 = t1.min(r);
            }
        }
    }
    let a = if t0 > 0.0 {
        (p.0 + t0 * dx, p.1 + t0 * dy)
    } else {
        p
    };
    let z = if t1 < 1.0 {
        (p.0 + t1 * dx, p.1 + t1 * dy)
    } else {
        q
    };
    Some((a, z))
}

/// The runs of a polyline inside the box: far-off or non-finite points (the ellipse of a huge
/// covariance) never reach plotters, whose pixel arithmetic is i32 and whose line rasterizer
/// walks every pixel of a segment, on the image or not.
fn clip_polyline(points: &[(f64, f64)], b: Clip) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (&p, &q) in points.iter().zip(points.iter().skip(1)) {
        match clip_segment(p, q, b) {
            Some((a, z)) => {
                if cur.last() != Some(&a) {
                    if cur.len() >= 2 {
                        runs.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(a);
                }
                cur.push(z);
            }
            None => {
                if cur.len() >= 2 {
                    runs.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() >= 2 {
        runs.push(cur);
    }
    runs
}

pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draw a polyline, clipped to `b`.
pub(crate) fn polyline(
    chart: &mut Chart<'_, '_>,
    points: &[(f64, f64)],
    b: Clip,
    style: ShapeStyle,
) -> Result<(), Box<dyn std::error::Error>> {
    for run in clip_polyline(points, b) {
        chart.draw_series(LineSeries::new(run, style))?;
    }
    Ok(())
}

/// Write the image as a PNG beside `out` under a temporary name, then rename it into place: a
/// failure leaves nothing behind (and never a half-written `out`).
fn write_png(out: &str, (width, height): (u32, u32), rgb: &[u8]) -> CliResult<()> {
    let dest = Path::new(out);
    let tmp = crate::mcap_out::temp_beside(dest, "plot.png");
    let write = || -> Result<(), Box<dyn std::error::Error>> {
        let mut png_bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut png_bytes, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Flat colours with thin lines: adaptive filtering at full compression keeps a frame
        // around 100-200 kB instead of several times that.
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()?;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&png_bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, dest)?;
        Ok(())
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CliError(format!("{out}: cannot write: {e}"))
    })
}

/// What to draw: the tick (`time`), the image size (`height` `None`: chosen from the view),
/// the agent the view and legend centre on (`agent`), and an explicit view (`bbox`).
#[derive(Debug, Clone, Default)]
pub struct PlotOptions {
    pub time: Option<f64>,
    pub width: u32,
    pub height: Option<u32>,
    pub agent: Option<String>,
    pub bbox: Option<crate::plot_view::View>,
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

/// Draw one tick; returns the summary line and warnings (e.g. `--time` outside the log).
pub fn run_with(input: &str, out: &str, opts: &PlotOptions) -> CliResult<(String, Vec<String>)> {
    use crate::plot_view as pv;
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
    // Pass 1: the predictions to draw. Several models predict at one time in separate
    // messages (adjacent in log-time order): they are drawn together, each agent keeping its
    // model's `dt` (`_dt`) for the window of its true future.
    let mut first_time: Option<u64> = None;
    let mut last_time: u64 = 0;
    let wanted = opts.agent.as_deref();
    let mut best: Option<(u64, Value)> = None;
    let mut best_key = f64::NEG_INFINITY;
    let mut group: Option<(u64, Value)> = None;
    let mut consider = |g: Option<(u64, Value)>, first_time: Option<u64>| {
        let Some((t_ns, v)) = g else { return };
        // With `--agent`, only ticks that predict it.
        if let Some(id) = wanted {
            let has = v
                .get("agents")
                .and_then(Value::as_array)
                .is_some_and(|a| a.iter().any(|a| pv::id_text(&a["id"]) == id));
            if !has {
                return;
            }
        }
        let n = v
            .get("agents")
            .and_then(Value::as_array)
            .map_or(0, Vec::len) as f64;
        let key = match time {
            // Closest to the requested time (seconds since the log's first message).
            Some(t) => {
                let t0 = first_time.unwrap_or(0);
                -((t_ns.saturating_sub(t0)) as f64 * 1e-9 - t).abs()
            }
            None => n,
        };
        if key > best_key {
            best_key = key;
            best = Some((t_ns, v));
        }
    };
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        first_time = Some(first_time.map_or(m.log_time, |t| t.min(m.log_time)));
        last_time = last_time.max(m.log_time);
        if m.channel.topic != PRED_TOPIC {
            continue;
        }
        let Ok(mut v) = serde_json::from_slice::<Value>(&m.data) else {
            continue;
        };
        let msg_dt = v.get("dt").cloned().unwrap_or(Value::Null);
        let msg_model = v
            .get("model")
            .and_then(|m| m.get("name"))
            .cloned()
            .unwrap_or(Value::Null);
        if let Some(agents) = v.get_mut("agents").and_then(Value::as_array_mut) {
            for a in agents.iter_mut().filter(|a| a.is_object()) {
                a["_dt"] = msg_dt.clone();
                a["_model"] = msg_model.clone();
            }
        }
        match &mut group {
            Some((t, g)) if *t == m.log_time => {
                let more = v
                    .get_mut("agents")
                    .and_then(Value::as_array_mut)
                    .map(std::mem::take)
                    .unwrap_or_default();
                if let Some(agents) = g.get_mut("agents").and_then(Value::as_array_mut) {
                    agents.extend(more);
                }
            }
            _ => consider(group.replace((m.log_time, v)), first_time),
        }
    }
    consider(group.take(), first_time);
    let Some((tick_time, pred)) = best else {
        if let Some(id) = wanted {
            fail!("{input}: agent {id} is never predicted (no {PRED_TOPIC} message holds it)");
        }
        fail!("{input}: no {PRED_TOPIC} messages (is this a `mfp-cli replay` output?)");
    };
    let mut warnings = Vec::new();
    let t0 = first_time.unwrap_or(0);
    let drawn_s = tick_time.saturating_sub(t0) as f64 * 1e-9;
    if let Some(t) = time {
        let end_s = last_time.saturating_sub(t0) as f64 * 1e-9;
        warnings.extend(pv::time_warning(t, end_s, drawn_s));
    }
    let positive = |d: Option<f64>| d.filter(|d| d.is_finite() && *d > 0.0);
    let dt = positive(pred.get("dt").and_then(Value::as_f64)).unwrap_or(0.1);
    let agents = pred
        .get("agents")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let fut_steps = agents
        .first()
        .and_then(|a| a.get("modes")?.get(0)?.get("mean")?.as_array())
        .map_or(0, |m| m.len());
    // Pass 2: the true future of the drawn agents.
    // Saturating: a huge `dt` (or step count) in the message must not wrap the window around.
    let horizon_s = agents
        .iter()
        .map(|a| {
            let steps = a
                .get("modes")
                .and_then(|m| m.get(0)?.get("mean")?.as_array())
                .map_or(0, Vec::len);
            steps as f64 * positive(a.get("_dt").and_then(Value::as_f64)).unwrap_or(dt)
        })
        .fold(fut_steps as f64 * dt, f64::max);
    let horizon_ns = (horizon_s * 1e9) as u64;
    let horizon_end = tick_time.saturating_add(horizon_ns);
    let ids: HashMap<String, usize> = agents
        .iter()
        .enumerate()
        .map(|(i, a)| (a["id"].to_string(), i))
        .collect();
    let mut truth: Vec<Vec<(f64, f64)>> = vec![Vec::new(); agents.len()];
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        if m.log_time <= tick_time || m.log_time > horizon_end {
            continue;
        }
        if m.channel
            .schema
            .as_ref()
            .is_none_or(|s| s.name != AGENT_SCHEMA)
        {
            continue;
        }
        let Ok(v) = serde_json::from_slice::<Value>(&m.data) else {
            continue;
        };
        for a in v
            .get("agents")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if let (Some(t), Some(x), Some(y)) = (
                ids.get(&a["id"].to_string())
                    .and_then(|&i| truth.get_mut(i)),
                a["x"].as_f64(),
                a["y"].as_f64(),
            ) {
                t.push((x, y));
            }
        }
    }
    // Points per agent (everything drawn), checked drawable.
    let mut per_agent: Vec<Vec<(f64, f64)>> = Vec::with_capacity(agents.len());
    for (a, tr) in agents.iter().zip(&truth) {
        let id = &a["id"];
        let mut pts = Vec::new();
        for p in a["history"].as_array().into_iter().flatten().filter_map(pt) {
            pts.push(drawable(input, tick_time, id, "history", p)?);
        }
        for (k, m) in a["modes"].as_array().into_iter().flatten().enumerate() {
            for p in m["mean"].as_array().into_iter().flatten().filter_map(pt) {
                pts.push(drawable(
                    input,
                    tick_time,
                    id,
                    &format!("mode {k} mean"),
                    p,
                )?);
            }
        }
        for &p in tr {
            pts.push(drawable(input, tick_time, id, "true future", p)?);
        }
        per_agent.push(pts);
    }
    let all: Vec<(f64, f64)> = per_agent.iter().flatten().copied().collect();
    let Some(all_box) = pv::bounds(&all) else {
        fail!("{input}: the chosen tick has no agents");
    };
    // The legend's agent: `--agent`, else the one whose most likely mode travels farthest.
    let focus = match wanted {
        Some(id) => agents.iter().position(|a| pv::id_text(&a["id"]) == id),
        None => agents
            .iter()
            .enumerate()
            .map(|(i, a)| (i, likely_travel(a)))
            .fold(None, |best: Option<(usize, f64)>, (i, d)| match best {
                Some((_, bd)) if bd >= d => best,
                _ => Some((i, d)),
            })
            .map(|(i, _)| i),
    };
    let focus_box = focus
        .and_then(|i| per_agent.get(i))
        .and_then(|p| pv::bounds(p));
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
    // The plotting area inside the margins, label areas and caption (see `draw`).
    let has_font = font();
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
    let (x0, x1, y0, y1) = if strip {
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
    let (w, h) = (x1 - x0, y1 - y0);
    // Lines are clipped to the view widened by its own size on each side.
    let clip: Clip = (x0 - w, x1 + w, y0 - h, y1 + h);

    // Every model that predicted the drawn agents, in order of appearance.
    let mut names: Vec<&str> = Vec::new();
    for a in &agents {
        if let Some(n) = a.get("_model").and_then(Value::as_str) {
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    let model_names = if names.is_empty() {
        "model".to_string()
    } else {
        names.join(" + ")
    };
    // Drawn into memory, written once complete (`write_png`): plotters' file backend writes
    // whatever it holds when dropped, so a failed drawing would leave a partial PNG at `out`.
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    let draw = |pixels: &mut [u8]| -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::with_buffer(pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(&root);
        builder.margin(12);
        if has_font {
            let t = (tick_time.saturating_sub(first_time.unwrap_or(0))) as f64 * 1e-9;
            builder
                .caption(
                    format!(
                        "{model_names} · t = {t:.1} s · {} agents{note}",
                        agents.len()
                    ),
                    ("sans-serif", 17),
                )
                .x_label_area_size(30)
                .y_label_area_size(40);
        }
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235));
        if has_font {
            mesh.x_desc("x (m)").y_desc("y (m)");
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw()?;
        // Ellipses at half the horizon and at its end.
        let steps: Vec<usize> = [fut_steps / 2, fut_steps]
            .iter()
            .filter(|&&t| t >= 1)
            .map(|t| t - 1)
            .collect();
        let mut dots: Vec<(i32, i32)> = Vec::new();
        let mut labels: Vec<(usize, (i32, i32))> = Vec::new();
        for (i, (a, tr)) in agents.iter().zip(&truth).enumerate() {
            let hist: Vec<(f64, f64)> = a["history"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(pt)
                .collect();
            let Some(&now) = hist.last() else { continue };
            let probs: Vec<f64> = a["mode_probs"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_f64)
                .collect();
            // Ellipses: every likely mode of the legend's agent, the most likely one of the
            // others (at the horizon only), so that crowds stay readable.
            let likely =
                (0..probs.len()).fold(0, |b, k| if probs.get(k) > probs.get(b) { k } else { b });
            for (k, m) in a["modes"].as_array().into_iter().flatten().enumerate() {
                let p = probs.get(k).copied().unwrap_or(0.0).clamp(0.0, 1.0);
                let rgb = mode_colour(k);
                // Opacity and width by probability, never so pale that colours blur together.
                let alpha = 0.35 + 0.65 * p;
                let stroke = 1 + (3.0 * p).round() as u32;
                let mean: Vec<(f64, f64)> = m["mean"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(pt)
                    .collect();
                let mut path = vec![now];
                path.extend(&mean);
                polyline(&mut chart, &path, clip, rgb.mix(alpha).stroke_width(stroke))?;
                let is_focus = focus == Some(i);
                if (is_focus && p >= 0.2) || (!is_focus && k == likely) {
                    let covs = m["cov"].as_array().cloned().unwrap_or_default();
                    let last = steps.last().copied();
                    for &t in steps.iter().filter(|&&t| is_focus || Some(t) == last) {
                        let (Some(&(mx, my)), Some(cv)) = (mean.get(t), covs.get(t)) else {
                            continue;
                        };
                        let c3: Vec<f64> = cv
                            .as_array()
                            .into_iter()
                            .flatten()
                            .filter_map(Value::as_f64)
                            .collect();
                        let &[sxx, sxy, syy] = c3.as_slice() else {
                            continue;
                        };
                        let mut e: Vec<(f64, f64)> = ellipse(mx, my, [sxx, sxy, syy], 32)
                            .into_iter()
                            .map(|q| (q[0], q[1]))
                            .collect();
                        if let Some(&f) = e.first() {
                            e.push(f);
                        }
                        polyline(&mut chart, &e, clip, rgb.mix(0.5 * alpha).stroke_width(1))?;
                    }
                }
            }
            if !tr.is_empty() {
                let mut path = vec![now];
                path.extend(tr);
                let green = RGBColor(0, 150, 60);
                polyline(&mut chart, &path, clip, green.stroke_width(2))?;
                chart.draw_series(
                    path.iter()
                        .skip(1)
                        .map(|&p| Circle::new(p, 2, green.stroke_width(1))),
                )?;
            }
            polyline(
                &mut chart,
                &hist,
                clip,
                RGBColor(90, 90, 90).stroke_width(2),
            )?;
            chart.draw_series(
                hist.iter()
                    .map(|&p| Circle::new(p, 2, RGBColor(90, 90, 90).filled())),
            )?;
            chart.draw_series(std::iter::once(Circle::new(now, 5, BLACK.filled())))?;
            if focus == Some(i) {
                chart.draw_series(std::iter::once(Circle::new(now, 9, BLACK.stroke_width(2))))?;
            }
            let px = chart.backend_coord(&now);
            dots.push(px);
            labels.push((i, px));
        }
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let area = (xr.start, yr.start, xr.end, yr.end);
        if has_font {
            // Labels beside their dots, the legend's agent first; none over a dot or a label.
            let style = TextStyle::from(("sans-serif", 13).into_font()).color(&BLACK);
            let mut placed: Vec<pv::PixelBox> = Vec::new();
            let legend = legend_lines(focus.and_then(|f| agents.get(f)), fut_steps, dt);
            let (lw, lh) = legend_size(&root, &legend)?;
            // The corner over the fewest drawn points (dots, histories, modes, true futures).
            let drawn: Vec<(i32, i32)> = per_agent
                .iter()
                .flatten()
                .map(|p| chart.backend_coord(p))
                .collect();
            let legend_box = pv::legend_corner(area, (lw, lh), &drawn);
            placed.push(legend_box);
            labels.sort_by_key(|&(i, _)| focus != Some(i));
            for (i, px) in labels {
                let inside = px.0 >= area.0 && px.0 < area.2 && px.1 >= area.1 && px.1 < area.3;
                let Some(a) = agents.get(i).filter(|_| inside) else {
                    continue;
                };
                let label = pv::id_text(&a["id"]);
                let (tw, th) = root.estimate_text_size(&label, &style)?;
                let size = (tw as i32, th as i32);
                if let Some(at) = pv::place_label(px, size, &dots, &mut placed, area) {
                    root.draw(&Text::new(label, at, style.clone()))?;
                }
            }
            draw_legend(&root, &legend, legend_box)?;
        }
        root.present()?;
        Ok(())
    };
    draw(&mut pixels).map_err(|e| CliError(format!("{out}: cannot draw: {e}")))?;
    write_png(out, (width, height), &pixels)?;
    let line = format!(
        "{out}: {} agents at t = {drawn_s:.3} s (tick time {tick_time} ns), view x {x0:.1}..{x1:.1} m, y {y0:.1}..{y1:.1} m",
        agents.len(),
    );
    Ok((line, warnings))
}

/// The plot's colour of mode `k`.
fn mode_colour(k: usize) -> RGBColor {
    let colours = crate::plot_view::MODE_COLOURS;
    let (r, g, b) = colours
        .get(k % colours.len())
        .copied()
        .unwrap_or((90, 90, 90));
    RGBColor(r, g, b)
}

/// How far an agent's most likely mode travels from its current position (m).
fn likely_travel(a: &Value) -> f64 {
    let probs: Vec<f64> = a["mode_probs"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_f64)
        .collect();
    let Some(k) = (0..probs.len()).max_by(|&i, &j| {
        let (pi, pj) = (probs.get(i).copied(), probs.get(j).copied());
        pi.partial_cmp(&pj).unwrap_or(std::cmp::Ordering::Equal)
    }) else {
        return 0.0;
    };
    let now = a["history"].as_array().and_then(|h| h.last()).and_then(pt);
    let end = a["modes"]
        .get(k)
        .and_then(|m| m["mean"].as_array()?.last().and_then(pt));
    match (now, end) {
        (Some(n), Some(e)) => {
            let d = ((e.0 - n.0).powi(2) + (e.1 - n.1).powi(2)).sqrt();
            if d.is_finite() {
                d
            } else {
                0.0
            }
        }
        _ => 0.0,
    }
}

/// One legend line: a sample (a mode's colour, grey history, green truth, black dot, or none)
/// and its text.
enum Sample {
    Mode(usize, f64),
    History,
    Truth,
    Now,
    Text,
}

fn legend_lines(focus: Option<&Value>, fut_steps: usize, dt: f64) -> Vec<(Sample, String)> {
    let mut lines = Vec::new();
    if let Some(a) = focus {
        lines.push((
            Sample::Text,
            format!(
                "agent {} (ringed): modes",
                crate::plot_view::id_text(&a["id"])
            ),
        ));
        let probs: Vec<f64> = a["mode_probs"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_f64)
            .collect();
        for (k, p) in probs.iter().enumerate() {
            lines.push((Sample::Mode(k, *p), format!("mode {}: p = {p:.2}", k + 1)));
        }
    }
    lines.push((Sample::History, "history (observed ticks)".to_string()));
    lines.push((Sample::Truth, "what happened".to_string()));
    lines.push((Sample::Now, "now".to_string()));
    let half = (fut_steps / 2) as f64 * dt;
    let end = fut_steps as f64 * dt;
    lines.push((
        Sample::Text,
        format!("modes: width and opacity by p; 2σ at {half:.1} s, {end:.1} s (others: likeliest, {end:.1} s)"),
    ));
    lines
}

const LEGEND_ROW: i32 = 17;
const LEGEND_SAMPLE: i32 = 26;

fn legend_size(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    lines: &[(Sample, String)],
) -> Result<(i32, i32), Box<dyn std::error::Error>> {
    let style = TextStyle::from(("sans-serif", 12).into_font());
    let mut w = 0;
    for (_, text) in lines {
        w = w.max(root.estimate_text_size(text, &style)?.0 as i32);
    }
    Ok((w + LEGEND_SAMPLE + 20, lines.len() as i32 * LEGEND_ROW + 10))
}

fn draw_legend(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    lines: &[(Sample, String)],
    (x0, y0, x1, y1): crate::plot_view::PixelBox,
) -> Result<(), Box<dyn std::error::Error>> {
    root.draw(&Rectangle::new(
        [(x0, y0), (x1, y1)],
        WHITE.mix(0.9).filled(),
    ))?;
    root.draw(&Rectangle::new(
        [(x0, y0), (x1, y1)],
        RGBColor(180, 180, 180),
    ))?;
    let style = TextStyle::from(("sans-serif", 12).into_font()).color(&BLACK);
    for (row, (sample, text)) in lines.iter().enumerate() {
        let y = y0 + 6 + row as i32 * LEGEND_ROW;
        let mid = y + LEGEND_ROW / 2 - 2;
        let (sx0, sx1) = (x0 + 8, x0 + 8 + LEGEND_SAMPLE - 6);
        match sample {
            Sample::Mode(k, p) => {
                let stroke = 1 + (3.0 * p.clamp(0.0, 1.0)).round() as u32;
                let c = mode_colour(*k).mix(0.35 + 0.65 * p.clamp(0.0, 1.0));
                root.draw(&PathElement::new(
                    vec![(sx0, mid), (sx1, mid)],
                    c.stroke_width(stroke),
                ))?;
            }
            Sample::History => {
                let grey = RGBColor(90, 90, 90);
                root.draw(&PathElement::new(
                    vec![(sx0, mid), (sx1, mid)],
                    grey.stroke_width(2),
                ))?;
                root.draw(&Circle::new((sx0 + 4, mid), 2, grey.filled()))?;
                root.draw(&Circle::new((sx1 - 4, mid), 2, grey.filled()))?;
            }
            Sample::Truth => {
                let green = RGBColor(0, 150, 60);
                root.draw(&PathElement::new(
                    vec![(sx0, mid), (sx1, mid)],
                    green.stroke_width(2),
                ))?;
                root.draw(&Circle::new(
                    ((sx0 + sx1) / 2, mid),
                    3,
                    green.stroke_width(1),
                ))?;
            }
            Sample::Now => {
                root.draw(&Circle::new(((sx0 + sx1) / 2, mid), 5, BLACK.filled()))?;
            }
            Sample::Text => {}
        }
        let tx = match sample {
            Sample::Text => x0 + 8,
            _ => x0 + 8 + LEGEND_SAMPLE,
        };
        root.draw(&Text::new(text.clone(), (tx, y), style.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOX: Clip = (0.0, 10.0, 0.0, 10.0);

    #[test]
    fn segments_are_clipped_to_the_box() {
        assert_eq!(
            clip_segment((1.0, 1.0), (2.0, 3.0), BOX),
            Some(((1.0, 1.0), (2.0, 3.0)))
        );
        assert_eq!(
            clip_segment((-10.0, 5.0), (20.0, 5.0), BOX),
            Some(((0.0, 5.0), (10.0, 5.0)))
        );
        assert_eq!(clip_segment((-1.0, -1.0), (-5.0, 20.0), BOX), None);
        assert_eq!(clip_segment((5.0, 5.0), (f64::NAN, 5.0), BOX), None);
        assert_eq!(clip_segment((5.0, 5.0), (f64::INFINITY, 5.0), BOX), None);
        let (a, z) = clip_segment((5.0, 5.0), (1e154, 1e154), BOX).unwrap();
        assert_eq!(a, (5.0, 5.0));
        assert!(
            (z.0 - 10.0).abs() < 1e-9 && (z.1 - 10.0).abs() < 1e-9,
            "{z:?}"
        );
    }

    #[test]
    fn polylines_split_where_they_leave_the_box() {
        let pts = [(1.0, 1.0), (2.0, 2.0), (50.0, 2.0), (3.0, 3.0), (4.0, 4.0)];
        let runs = clip_polyline(&pts, BOX);
        assert_eq!(runs.len(), 2, "{runs:?}");
        assert_eq!(runs[0], vec![(1.0, 1.0), (2.0, 2.0), (10.0, 2.0)]);
        assert_eq!(runs[1].last(), Some(&(4.0, 4.0)));
        let gap = [(1.0, 1.0), (f64::NAN, 0.0), (2.0, 2.0), (3.0, 3.0)];
        assert_eq!(clip_polyline(&gap, BOX), vec![vec![(2.0, 2.0), (3.0, 3.0)]]);
        assert!(clip_polyline(&[(1.0, 1.0)], BOX).is_empty());
    }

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
