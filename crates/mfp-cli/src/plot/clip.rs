//! Lines are clipped to a box around the view before plotters sees them: far-off or
//! non-finite points (the ellipse of a huge covariance) never reach its pixel arithmetic, which
//! is i32, nor its line rasterizer, which walks every pixel of a segment, on the image or not.
// Draws untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Box `(x0, x1, y0, y1)`.
pub type Clip = (f64, f64, f64, f64);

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

pub type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draw a polyline, clipped to `b`.
pub fn polyline(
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
}
