//! Drawing one tick into an RGB buffer: the chart and its mesh, per agent its history, modes
//! (width and opacity by probability), 2σ ellipses and true future, then the labels and the
//! legend where they cover the least.
// Draws untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use plotters::prelude::*;

use super::clip::{polyline, Chart, Clip};
use super::legend::{self, id_text};
use super::style::{mode_colour, GREEN, GREY};
use super::tick::TickAgent;
use super::view::{self as pv, PixelBox};
use crate::viz::ellipse;

type DrawResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

/// Everything a frame shows, decided before drawing.
pub struct Frame<'a> {
    pub size: (u32, u32),
    /// `(x0, x1, y0, y1)` in metres.
    pub view: (f64, f64, f64, f64),
    pub clip: Clip,
    /// Labels, caption and legend need a font; without one only the marks are drawn.
    pub has_font: bool,
    pub caption: String,
    pub agents: &'a [TickAgent],
    /// Per agent, its observed future.
    pub truth: &'a [Vec<(f64, f64)>],
    /// Per agent, every point drawn for it (the legend avoids them).
    pub points: &'a [Vec<(f64, f64)>],
    /// The legend's agent.
    pub focus: Option<usize>,
    pub fut_steps: usize,
    pub dt: f64,
}

fn pt(p: &[f64; 2]) -> (f64, f64) {
    (p[0], p[1])
}

/// Draw `frame` into `pixels` (RGB, `size`).
pub fn draw(pixels: &mut [u8], f: &Frame<'_>) -> DrawResult {
    let root = BitMapBackend::with_buffer(pixels, f.size).into_drawing_area();
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(12);
    if f.has_font {
        builder
            .caption(&f.caption, ("sans-serif", 17))
            .x_label_area_size(30)
            .y_label_area_size(40);
    }
    let (x0, x1, y0, y1) = f.view;
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(RGBColor(235, 235, 235));
    if f.has_font {
        mesh.x_desc("x (m)").y_desc("y (m)");
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw()?;
    // Ellipses at half the horizon and at its end.
    let steps: Vec<usize> = [f.fut_steps / 2, f.fut_steps]
        .iter()
        .filter(|&&t| t >= 1)
        .map(|t| t - 1)
        .collect();
    let mut dots: Vec<(i32, i32)> = Vec::new();
    let mut labels: Vec<(usize, (i32, i32))> = Vec::new();
    for (i, (a, tr)) in f.agents.iter().zip(f.truth).enumerate() {
        let Some(now) = agent(&mut chart, f, &steps, i, a, tr)? else {
            continue;
        };
        let px = chart.backend_coord(&now);
        dots.push(px);
        labels.push((i, px));
    }
    if f.has_font {
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let area = (xr.start, yr.start, xr.end, yr.end);
        let drawn: Vec<(i32, i32)> = f
            .points
            .iter()
            .flatten()
            .map(|p| chart.backend_coord(p))
            .collect();
        annotate(&root, f, area, &drawn, &dots, labels)?;
    }
    root.present()?;
    Ok(())
}

/// One agent's marks; its current position (`None`: no history, nothing drawn).
fn agent(
    chart: &mut Chart<'_, '_>,
    f: &Frame<'_>,
    steps: &[usize],
    i: usize,
    a: &TickAgent,
    tr: &[(f64, f64)],
) -> DrawResult<Option<(f64, f64)>> {
    let clip = f.clip;
    let a = &a.agent;
    let hist: Vec<(f64, f64)> = a.history.iter().map(pt).collect();
    let Some(&now) = hist.last() else {
        return Ok(None);
    };
    let probs = &a.mode_probs;
    // Ellipses: every likely mode of the legend's agent, the most likely one of the others (at
    // the horizon only), so that crowds stay readable.
    let likely = (0..probs.len()).fold(0, |b, k| if probs.get(k) > probs.get(b) { k } else { b });
    let is_focus = f.focus == Some(i);
    for (k, m) in a.modes.iter().enumerate() {
        let p = probs.get(k).copied().unwrap_or(0.0).clamp(0.0, 1.0);
        let rgb = mode_colour(k);
        // Opacity and width by probability, never so pale that colours blur together.
        let alpha = 0.35 + 0.65 * p;
        let stroke = 1 + (3.0 * p).round() as u32;
        let mean: Vec<(f64, f64)> = m.mean.iter().map(pt).collect();
        let mut path = vec![now];
        path.extend(&mean);
        polyline(chart, &path, clip, rgb.mix(alpha).stroke_width(stroke))?;
        if (is_focus && p >= 0.2) || (!is_focus && k == likely) {
            let last = steps.last().copied();
            for &t in steps.iter().filter(|&&t| is_focus || Some(t) == last) {
                let (Some(&(mx, my)), Some(&c)) = (mean.get(t), m.cov.get(t)) else {
                    continue;
                };
                let mut e: Vec<(f64, f64)> = ellipse(mx, my, c, 32)
                    .into_iter()
                    .map(|q| (q[0], q[1]))
                    .collect();
                if let Some(&first) = e.first() {
                    e.push(first);
                }
                polyline(chart, &e, clip, rgb.mix(0.5 * alpha).stroke_width(1))?;
            }
        }
    }
    if !tr.is_empty() {
        let mut path = vec![now];
        path.extend(tr);
        polyline(chart, &path, clip, GREEN.stroke_width(2))?;
        chart.draw_series(
            path.iter()
                .skip(1)
                .map(|&p| Circle::new(p, 2, GREEN.stroke_width(1))),
        )?;
    }
    polyline(chart, &hist, clip, GREY.stroke_width(2))?;
    chart.draw_series(hist.iter().map(|&p| Circle::new(p, 2, GREY.filled())))?;
    chart.draw_series(std::iter::once(Circle::new(now, 5, BLACK.filled())))?;
    if is_focus {
        chart.draw_series(std::iter::once(Circle::new(now, 9, BLACK.stroke_width(2))))?;
    }
    Ok(Some(now))
}

/// Labels beside their dots, the legend's agent first, none over a dot or a label; the legend in
/// the corner over the fewest drawn points (dots, histories, modes, true futures).
fn annotate(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    f: &Frame<'_>,
    area: PixelBox,
    drawn: &[(i32, i32)],
    dots: &[(i32, i32)],
    mut labels: Vec<(usize, (i32, i32))>,
) -> DrawResult {
    let style = TextStyle::from(("sans-serif", 13).into_font()).color(&BLACK);
    let mut placed: Vec<PixelBox> = Vec::new();
    let lines = legend::lines(
        f.focus.and_then(|i| f.agents.get(i)).map(|a| &a.agent),
        f.fut_steps,
        f.dt,
    );
    let (lw, lh) = legend::size(root, &lines)?;
    let legend_box = pv::legend_corner(area, (lw, lh), drawn);
    placed.push(legend_box);
    labels.sort_by_key(|&(i, _)| f.focus != Some(i));
    for (i, px) in labels {
        let inside = px.0 >= area.0 && px.0 < area.2 && px.1 >= area.1 && px.1 < area.3;
        let Some(a) = f.agents.get(i).filter(|_| inside) else {
            continue;
        };
        let label = id_text(&a.agent);
        let (tw, th) = root.estimate_text_size(&label, &style)?;
        let size = (tw as i32, th as i32);
        if let Some(at) = pv::place_label(px, size, dots, &mut placed, area) {
            root.draw(&Text::new(label, at, style.clone()))?;
        }
    }
    legend::draw(root, &lines, legend_box)
}
