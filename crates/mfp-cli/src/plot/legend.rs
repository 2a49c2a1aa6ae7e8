//! The plot's legend: the focus agent's modes with their probabilities, and what each mark
//! means.

use plotters::prelude::*;

use super::style::{mode_colour, GREEN, GREY};
use super::view::PixelBox;
use crate::messages::agent_id;
use crate::messages::PredictedAgent;

/// An agent's id as `--agent` names it (`7`, `car-3`); `?` without a valid one.
pub fn id_text(a: &PredictedAgent) -> String {
    a.id.as_ref().map_or_else(|| "?".to_string(), agent_id::key)
}

/// One legend line: a sample (a mode's colour, grey history, green truth, black dot, or none)
/// and its text.
pub enum Sample {
    Mode(usize, f64),
    History,
    Truth,
    Now,
    Text,
}

/// The legend's lines: the focus agent's modes, if any, then what the marks mean.
pub fn lines(focus: Option<&PredictedAgent>, fut_steps: usize, dt: f64) -> Vec<(Sample, String)> {
    let mut lines = Vec::new();
    if let Some(a) = focus {
        lines.push((
            Sample::Text,
            format!("agent {} (ringed): modes", id_text(a)),
        ));
        for (k, p) in a.mode_probs.iter().enumerate() {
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

/// The legend box's size in pixels.
pub fn size(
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

/// Draw the legend into its box.
pub fn draw(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    lines: &[(Sample, String)],
    (x0, y0, x1, y1): PixelBox,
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
                let grey = GREY;
                root.draw(&PathElement::new(
                    vec![(sx0, mid), (sx1, mid)],
                    grey.stroke_width(2),
                ))?;
                root.draw(&Circle::new((sx0 + 4, mid), 2, grey.filled()))?;
                root.draw(&Circle::new((sx1 - 4, mid), 2, grey.filled()))?;
            }
            Sample::Truth => {
                let green = GREEN;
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
