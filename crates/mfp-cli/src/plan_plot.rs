//! The PNG of `mfp-cli plan --png`: one panel per candidate plan (input order), each with the
//! ego's history and plan, and every other agent's predicted modes under that plan, so that
//! panels side by side show how the others' reactions change with the plan.
// Draws untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use mfp_core::planning::{PlanOptions, PlanScore};
use plotters::prelude::*;

use crate::error::{CliError, CliResult};
use crate::plot::{font, polyline, Clip, MAX_COORD, MAX_SIDE, MIN_SIDE};
use crate::scene_json::SceneFile;
use crate::viz::{ellipse, PALETTE};

/// Agents farther than this from the ego's history and plans (model units) are drawn but do
/// not widen the view.
const VIEW_RADIUS: f64 = 25.0;
/// Agents whose history spans less than this (model units) are drawn as parked: a grey dot.
const PARKED: f64 = 0.5;

fn rgb(c: [f64; 3]) -> RGBColor {
    RGBColor(
        (c[0] * 255.0) as u8,
        (c[1] * 255.0) as u8,
        (c[2] * 255.0) as u8,
    )
}

/// Draw `scores` (input order, `order` best first) into `out`.
#[allow(clippy::too_many_arguments)]
pub fn draw(
    out: &str,
    (width, height): (u32, u32),
    sf: &SceneFile,
    ego: usize,
    names: &[&str],
    scores: &[PlanScore],
    order: &[usize],
    options: &PlanOptions,
    reactions: &[f64],
) -> CliResult<()> {
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(CliError(format!(
            "--width and --height must be {MIN_SIDE} ..= {MAX_SIDE} pixels"
        )));
    }
    let Some(first) = scores.first() else {
        return Ok(());
    };
    let n_a = first.prediction.n_agents();
    let (k_n, t_n) = (first.prediction.modes(), first.prediction.fut_steps());
    let xy = |v: nalgebra::Vector2<f64>| (v.x, v.y);
    // What must be in view: the ego's history and every plan, then the agents near them.
    let mut anchor: Vec<(f64, f64)> = Vec::new();
    if let Some(a) = sf.scene.agents.get(ego) {
        anchor.extend(a.history.iter().map(|p| xy(*p)));
    }
    for s in scores {
        anchor.extend((0..t_n).map(|t| xy(s.prediction.mean(ego, 0, t))));
    }
    let near = |p: (f64, f64)| {
        anchor
            .iter()
            .any(|q| (p.0 - q.0).hypot(p.1 - q.1) < VIEW_RADIUS)
    };
    let mut pts = anchor.clone();
    for (j, a) in sf.scene.agents.iter().enumerate() {
        if j == ego || !near(xy(a.position())) {
            continue;
        }
        pts.extend(a.history.iter().map(|p| xy(*p)));
        for s in scores {
            for k in 0..k_n {
                if s.prediction.mode_prob(j, k) >= 0.05 {
                    pts.extend((0..t_n).map(|t| xy(s.prediction.mean(j, k, t))));
                }
            }
        }
    }
    if let Some(bad) = pts
        .iter()
        .find(|p| !(p.0.abs() <= MAX_COORD && p.1.abs() <= MAX_COORD))
    {
        return Err(CliError(format!(
            "{out}: a point ({}, {}) lies beyond ±{MAX_COORD:e}: not drawable",
            bad.0, bad.1
        )));
    }
    let (mut x0, mut x1, mut y0, mut y1) = pts.iter().fold(
        (f64::MAX, f64::MIN, f64::MAX, f64::MIN),
        |(a, b, c, d), p| (a.min(p.0), b.max(p.0), c.min(p.1), d.max(p.1)),
    );
    let panels = scores.len().max(1) as u32;
    let has_font = font();
    let top = if has_font { 60 } else { 12 };
    let aspect =
        (width / panels).saturating_sub(60) as f64 / height.saturating_sub(top + 70) as f64;
    let aspect = if aspect.is_finite() && aspect > 0.0 {
        aspect
    } else {
        1.0
    };
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut w = (x1 - x0).max(1.0) * 1.1 + 4.0;
    let mut h = (y1 - y0).max(1.0) * 1.1 + 4.0;
    if w / h > aspect {
        h = w / aspect;
    } else {
        w = h * aspect;
    }
    (x0, x1, y0, y1) = (cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0);
    let clip: Clip = (x0 - w, x1 + w, y0 - h, y1 + h);
    let rank_of = |i: usize| order.iter().position(|&o| o == i).map_or(0, |r| r + 1);

    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    let paint = |pixels: &mut [u8]| -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::with_buffer(pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (main, foot) =
            root.split_vertically(height.saturating_sub(if has_font { 28 } else { 0 }));
        let areas = main.split_evenly((1, panels as usize));
        for (i, (area, s)) in areas.iter().zip(scores).enumerate() {
            let pred = &s.prediction;
            let mut builder = ChartBuilder::on(area);
            builder.margin(10);
            if has_font {
                let name = names.get(i).copied().unwrap_or("?");
                let dist = s
                    .expected_min_distance
                    .map_or("-".to_string(), |d| format!("{d:.1}"));
                builder
                    .caption(
                        format!(
                            "#{} {name}: P(<{} m) {:.3} · E[min d] {dist} m · log-lik {:.0} · \
                             reaction {:.0e} m",
                            rank_of(i),
                            options.radius,
                            s.p_within,
                            s.log_likelihood,
                            reactions.get(i).copied().unwrap_or(f64::NAN),
                        ),
                        ("sans-serif", 15),
                    )
                    .x_label_area_size(28)
                    .y_label_area_size(36);
            }
            let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
            let mut mesh = chart.configure_mesh();
            mesh.light_line_style(RGBColor(235, 235, 235));
            if !has_font {
                mesh.x_labels(0).y_labels(0);
            }
            mesh.draw()?;
            // Colours go to moving agents in scene order, the same in every panel.
            let mut moving = 0usize;
            for j in (0..n_a).filter(|&j| j != ego) {
                let Some(a) = sf.scene.agents.get(j) else {
                    continue;
                };
                let now = xy(a.position());
                let span = a.history.first().map_or(0.0, |p| (a.position() - p).norm());
                if span < PARKED {
                    chart.draw_series(std::iter::once(Circle::new(
                        now,
                        4,
                        RGBColor(160, 160, 160).filled(),
                    )))?;
                    continue;
                }
                // The palette without its red (the ego's colour).
                let c = rgb(PALETTE
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != 3)
                    .map(|(_, c)| *c)
                    .cycle()
                    .nth(moving)
                    .unwrap_or([0.5; 3]));
                moving += 1;
                for k in 0..k_n {
                    let p = pred.mode_prob(j, k).clamp(0.0, 1.0);
                    let mut path = vec![now];
                    path.extend((0..t_n).map(|t| xy(pred.mean(j, k, t))));
                    let alpha = 0.15 + 0.85 * p;
                    polyline(&mut chart, &path, clip, c.mix(alpha).stroke_width(2))?;
                    if p >= 0.2 {
                        for t in [t_n / 2, t_n].into_iter().filter(|&t| t >= 1) {
                            let (m, cv) = (pred.mean(j, k, t - 1), pred.cov(j, k, t - 1));
                            let mut e: Vec<(f64, f64)> =
                                ellipse(m.x, m.y, [cv.m11, cv.m12, cv.m22], 32)
                                    .into_iter()
                                    .map(|q| (q[0], q[1]))
                                    .collect();
                            if let Some(&f) = e.first() {
                                e.push(f);
                            }
                            polyline(&mut chart, &e, clip, c.mix(0.5 * alpha).stroke_width(1))?;
                        }
                    }
                }
                let hist: Vec<(f64, f64)> = a.history.iter().map(|p| xy(*p)).collect();
                polyline(
                    &mut chart,
                    &hist,
                    clip,
                    RGBColor(150, 150, 150).stroke_width(2),
                )?;
                chart.draw_series(std::iter::once(Circle::new(now, 4, c.filled())))?;
            }
            // The ego: history, plan with a dot per second, the safety disc where risk peaks.
            if let Some(a) = sf.scene.agents.get(ego) {
                let hist: Vec<(f64, f64)> = a.history.iter().map(|p| xy(*p)).collect();
                polyline(
                    &mut chart,
                    &hist,
                    clip,
                    RGBColor(60, 60, 60).stroke_width(3),
                )?;
                let now = xy(a.position());
                let mut plan = vec![now];
                plan.extend((0..t_n).map(|t| xy(pred.mean(ego, 0, t))));
                let red = RGBColor(200, 0, 0);
                polyline(&mut chart, &plan, clip, red.stroke_width(4))?;
                chart.draw_series(
                    plan.iter()
                        .step_by(5)
                        .map(|&p| Circle::new(p, 4, red.filled())),
                )?;
                // The closest approach of the riskiest agent's most likely mode.
                if let Some(j) = s.riskiest_agent {
                    let k = (0..k_n)
                        .max_by(|&a, &b| pred.mode_prob(j, a).total_cmp(&pred.mode_prob(j, b)))
                        .unwrap_or(0);
                    let gap = |t: usize| (pred.mean(j, k, t) - pred.mean(ego, 0, t)).norm();
                    if let Some(t) = (0..t_n).min_by(|&a, &b| gap(a).total_cmp(&gap(b))) {
                        let (e, o) = (xy(pred.mean(ego, 0, t)), xy(pred.mean(j, k, t)));
                        let r = options.radius;
                        let disc: Vec<(f64, f64)> = (0..=48)
                            .map(|i| {
                                let a = i as f64 / 48.0 * std::f64::consts::TAU;
                                (e.0 + r * a.cos(), e.1 + r * a.sin())
                            })
                            .collect();
                        polyline(&mut chart, &disc, clip, red.mix(0.7).stroke_width(2))?;
                        chart.draw_series(std::iter::once(Circle::new(
                            o,
                            5,
                            BLACK.stroke_width(2),
                        )))?;
                    }
                }
                chart.draw_series(std::iter::once(Circle::new(now, 6, BLACK.filled())))?;
                if has_font {
                    chart.draw_series(std::iter::once(Text::new(
                        "ego",
                        (now.0, now.1),
                        ("sans-serif", 14),
                    )))?;
                }
            }
        }
        if has_font {
            let note = "red: the ego's plan, a dot a second; circle: the safety radius where the \
                        riskiest agent's likeliest mode (ringed) comes closest · colour: the others' \
                        modes under the plan (alpha = probability) · grey dots: parked";
            foot.draw(&Text::new(note, (12, 6), ("sans-serif", 14)))?;
        }
        root.present()?;
        Ok(())
    };
    paint(&mut pixels).map_err(|e| CliError(format!("{out}: cannot draw: {e}")))?;
    write_png(out, (width, height), &pixels)
}

/// The image as a PNG, compressed hard (mostly flat colour: ~10x smaller than the default
/// settings), written atomically.
fn write_png(out: &str, (width, height): (u32, u32), rgb: &[u8]) -> CliResult<()> {
    let mut bytes = Vec::new();
    let encode = |bytes: &mut Vec<u8>| -> Result<(), png::EncodingError> {
        let mut enc = png::Encoder::new(bytes, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_filter(png::FilterType::Paeth);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()
    };
    encode(&mut bytes).map_err(|e| CliError(format!("{out}: cannot encode the PNG: {e}")))?;
    crate::files::write_atomic(out, &bytes)
}
