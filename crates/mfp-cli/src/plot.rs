//! `mfp-cli plot`: one tick of a replay output as a PNG — agents, histories, predicted modes
//! (alpha by probability), 2-sigma ellipses, and the true future when the log has it.

use std::collections::HashMap;

use plotters::prelude::*;
use plotters::style::FontStyle;
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::mcap_in::McapInput;
use crate::replay::{AGENT_SCHEMA, PRED_TOPIC};
use crate::viz::{ellipse, PALETTE};

/// Register a system sans-serif font for labels, if one is installed.
fn font() -> bool {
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
}

fn pt(v: &Value) -> Option<(f64, f64)> {
    Some((v.get(0)?.as_f64()?, v.get(1)?.as_f64()?))
}

pub fn run(
    input: &str,
    out: &str,
    time: Option<f64>,
    width: u32,
    height: u32,
) -> CliResult<String> {
    // Pass 1: the predictions message to draw.
    let mut first_time: Option<u64> = None;
    let mut best: Option<(u64, Value)> = None;
    let mut best_key = f64::NEG_INFINITY;
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        first_time = Some(first_time.map_or(m.log_time, |t| t.min(m.log_time)));
        if m.channel.topic != PRED_TOPIC {
            continue;
        }
        let Ok(v) = serde_json::from_slice::<Value>(&m.data) else {
            continue;
        };
        let n = v["agents"].as_array().map_or(0, |a| a.len()) as f64;
        let key = match time {
            // Closest to the requested time (seconds since the log's first message).
            Some(t) => {
                let t0 = first_time.unwrap_or(0);
                -((m.log_time.saturating_sub(t0)) as f64 * 1e-9 - t).abs()
            }
            None => n,
        };
        if key > best_key {
            best_key = key;
            best = Some((m.log_time, v));
        }
    }
    let Some((tick_time, pred)) = best else {
        fail!("{input}: no {PRED_TOPIC} messages (is this a `mfp-cli replay` output?)");
    };
    let dt = pred["dt"].as_f64().unwrap_or(0.1);
    let agents = pred["agents"].as_array().cloned().unwrap_or_default();
    let fut_steps = agents
        .first()
        .and_then(|a| a["modes"][0]["mean"].as_array())
        .map_or(0, |m| m.len());
    // Pass 2: the true future of the drawn agents.
    let horizon_ns = (fut_steps as f64 * dt * 1e9) as u64;
    let ids: HashMap<String, usize> = agents
        .iter()
        .enumerate()
        .map(|(i, a)| (a["id"].to_string(), i))
        .collect();
    let mut truth: Vec<Vec<(f64, f64)>> = vec![Vec::new(); agents.len()];
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        if m.log_time <= tick_time || m.log_time > tick_time + horizon_ns {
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
        for a in v["agents"].as_array().into_iter().flatten() {
            if let (Some(&i), Some(x), Some(y)) = (
                ids.get(&a["id"].to_string()),
                a["x"].as_f64(),
                a["y"].as_f64(),
            ) {
                truth[i].push((x, y));
            }
        }
    }
    // Bounds over everything drawn.
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (i, a) in agents.iter().enumerate() {
        for p in a["history"].as_array().into_iter().flatten().filter_map(pt) {
            xs.push(p.0);
            ys.push(p.1);
        }
        for m in a["modes"].as_array().into_iter().flatten() {
            for p in m["mean"].as_array().into_iter().flatten().filter_map(pt) {
                xs.push(p.0);
                ys.push(p.1);
            }
        }
        for p in &truth[i] {
            xs.push(p.0);
            ys.push(p.1);
        }
    }
    if xs.is_empty() {
        fail!("{input}: the chosen tick has no agents");
    }
    let (mut x0, mut x1) = xs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let (mut y0, mut y1) = ys
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    // Equal scale on both axes, with a margin.
    let aspect = width as f64 / height as f64;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut w = (x1 - x0).max(1.0) * 1.15;
    let mut h = (y1 - y0).max(1.0) * 1.15;
    if w / h > aspect {
        h = w / aspect;
    } else {
        w = h * aspect;
    }
    (x0, x1, y0, y1) = (cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0);

    let has_font = font();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(out, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(&root);
        builder.margin(12);
        if has_font {
            let t = (tick_time.saturating_sub(first_time.unwrap_or(0))) as f64 * 1e-9;
            builder
                .caption(
                    format!(
                        "{} · t = {t:.1} s · {} agents · grey: history · green: what happened · colour: modes, 2σ",
                        pred["model"]["name"].as_str().unwrap_or("model"),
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
        for (i, a) in agents.iter().enumerate() {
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
            for (k, m) in a["modes"].as_array().into_iter().flatten().enumerate() {
                let p = probs.get(k).copied().unwrap_or(0.0);
                let c = PALETTE[k % PALETTE.len()];
                let rgb = RGBColor(
                    (c[0] * 255.0) as u8,
                    (c[1] * 255.0) as u8,
                    (c[2] * 255.0) as u8,
                );
                let alpha = 0.15 + 0.85 * p;
                let mean: Vec<(f64, f64)> = m["mean"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(pt)
                    .collect();
                let mut path = vec![now];
                path.extend(&mean);
                chart.draw_series(LineSeries::new(path, rgb.mix(alpha).stroke_width(2)))?;
                if p >= 0.2 {
                    let covs = m["cov"].as_array().cloned().unwrap_or_default();
                    for &t in &steps {
                        let (Some(&(mx, my)), Some(cv)) = (mean.get(t), covs.get(t)) else {
                            continue;
                        };
                        let c3: Vec<f64> = cv
                            .as_array()
                            .into_iter()
                            .flatten()
                            .filter_map(Value::as_f64)
                            .collect();
                        if c3.len() != 3 {
                            continue;
                        }
                        let mut e: Vec<(f64, f64)> = ellipse(mx, my, [c3[0], c3[1], c3[2]], 32)
                            .into_iter()
                            .map(|q| (q[0], q[1]))
                            .collect();
                        if let Some(&f) = e.first() {
                            e.push(f);
                        }
                        chart.draw_series(LineSeries::new(
                            e,
                            rgb.mix(0.5 * alpha).stroke_width(1),
                        ))?;
                    }
                }
            }
            if !truth[i].is_empty() {
                let mut path = vec![now];
                path.extend(&truth[i]);
                let green = RGBColor(0, 150, 60);
                chart.draw_series(LineSeries::new(path.clone(), green.stroke_width(2)))?;
                chart.draw_series(
                    path.iter()
                        .skip(1)
                        .map(|&p| Circle::new(p, 3, green.stroke_width(1))),
                )?;
            }
            chart.draw_series(LineSeries::new(
                hist.clone(),
                RGBColor(90, 90, 90).stroke_width(2),
            ))?;
            chart.draw_series(
                hist.iter()
                    .map(|&p| Circle::new(p, 2, RGBColor(90, 90, 90).filled())),
            )?;
            chart.draw_series(std::iter::once(Circle::new(now, 5, BLACK.filled())))?;
            if has_font {
                let label = a["id"].to_string().trim_matches('"').to_string();
                chart.draw_series(std::iter::once(Text::new(label, now, ("sans-serif", 13))))?;
            }
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| CliError(format!("{out}: cannot draw: {e}")))?;
    Ok(format!(
        "{out}: {} agents at t = {:.3} s (tick time {} ns)",
        agents.len(),
        (tick_time.saturating_sub(first_time.unwrap_or(0))) as f64 * 1e-9,
        tick_time
    ))
}
