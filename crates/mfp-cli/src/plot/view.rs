//! What `mfp-cli plot` shows, decided before anything is drawn: the view (`--bbox`, `--agent`,
//! or the agents with a zoom when they form a long thin strip such as a highway), the agent the
//! legend describes, where labels go so they do not cover dots or each other, and whether
//! `--time` lies inside the log.
// Works on untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use crate::error::{CliError, CliResult};

/// Drawn points must lie within this distance of the origin (metres, each axis). Farther, an
/// f64 chart range loses the precision plotters needs, and at ±1e308 its width overflows to
/// infinity, on which plotters' tick search never ends. UTM coordinates stay below 1e7.
pub const MAX_COORD: f64 = 1e9;
/// Image sides (pixels): smaller leaves no room for a chart inside the margins; larger makes the
/// RGB buffer (3 bytes a pixel) grow past 200 MB.
pub const MIN_SIDE: u32 = 16;
pub const MAX_SIDE: u32 = 8192;

/// Mode colours of the plot: strong, told apart at a glance, none of them the green of the true
/// future or the grey of the history.
pub const MODE_COLOURS: [(u8, u8, u8); 7] = [
    (31, 119, 180),  // blue
    (255, 127, 14),  // orange
    (148, 103, 189), // purple
    (214, 39, 40),   // red
    (23, 190, 207),  // cyan
    (140, 86, 75),   // brown
    (227, 119, 194), // pink
];

/// A view box `(x0, x1, y0, y1)` in metres.
pub type View = (f64, f64, f64, f64);

/// `X0,Y0,X1,Y1` → a view box (any corner order, non-empty, finite).
pub fn parse_bbox(s: &str) -> CliResult<View> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| CliError(format!("--bbox {s}: expected four numbers X0,Y0,X1,Y1 (m)")))?;
    let &[a, b, c, d] = v.as_slice() else {
        return Err(CliError(format!(
            "--bbox {s}: expected four numbers X0,Y0,X1,Y1 (m)"
        )));
    };
    if ![a, b, c, d]
        .iter()
        .all(|x| x.is_finite() && x.abs() <= MAX_COORD)
    {
        return Err(CliError(format!(
            "--bbox {s}: coordinates must be finite and within {:e} m",
            MAX_COORD
        )));
    }
    if a == c || b == d {
        return Err(CliError(format!("--bbox {s}: the box has no area")));
    }
    Ok((a.min(c), a.max(c), b.min(d), b.max(d)))
}

/// The bounding box of points (`None` for none).
pub fn bounds(points: &[(f64, f64)]) -> Option<View> {
    let first = points.first()?;
    Some(points.iter().fold(
        (first.0, first.0, first.1, first.1),
        |(x0, x1, y0, y1), p| (x0.min(p.0), x1.max(p.0), y0.min(p.1), y1.max(p.1)),
    ))
}

/// A box grown by 15 % on each axis (at least `min_side` metres a side), keeping its centre.
pub fn grow(b: View, min_side: f64) -> View {
    let (cx, cy) = ((b.0 + b.1) / 2.0, (b.2 + b.3) / 2.0);
    let w = ((b.1 - b.0) * 1.15).max(min_side).max(1e-6);
    let h = ((b.3 - b.2) * 1.15).max(min_side).max(1e-6);
    (cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0)
}

/// [`grow`], then widened to the image's aspect (`width / height`): equal scale on both axes.
pub fn fit(b: View, aspect: f64, min_side: f64) -> View {
    let g = grow(b, min_side);
    let (cx, cy) = ((g.0 + g.1) / 2.0, (g.2 + g.3) / 2.0);
    let (mut w, mut h) = (g.1 - g.0, g.3 - g.2);
    if w / h > aspect {
        h = w / aspect;
    } else {
        w = h * aspect;
    }
    (cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0)
}

/// True when the agents' box is a strip much longer than the image (a highway: hundreds of
/// metres by a few lanes), which at equal scale would leave the agents a smear.
pub fn is_strip(b: View, aspect: f64) -> bool {
    let (w, h) = ((b.1 - b.0).max(1.0), (b.3 - b.2).max(1.0));
    w / h > 8.0 * aspect || h / w > 8.0 / aspect
}

/// The image height when the user gave none: 800 px for a view about as wide as 1.25 : 1 or
/// taller, less (down to 400 px) for a wide one, so a highway fills the picture.
pub fn auto_height(width: u32, b: View) -> u32 {
    let (w, h) = ((b.1 - b.0).max(1.0), (b.3 - b.2).max(1.0));
    let aspect = (w / h).clamp(1.25, 2.5);
    ((width as f64 / aspect).round() as u32).clamp(400, 800)
}

/// `--time` against the log: `None` when inside it, else the warning to print.
pub fn time_warning(requested: f64, log_end_s: f64, drawn_s: f64) -> Option<String> {
    let inside = (0.0..=log_end_s).contains(&requested);
    (!inside).then(|| {
        format!(
            "--time {requested} is outside the log (0 to {log_end_s:.1} s from its first message); drawing the nearest predicted tick, at {drawn_s:.1} s"
        )
    })
}

/// A label's box in pixels `(x0, y0, x1, y1)`.
pub type PixelBox = (i32, i32, i32, i32);

fn overlaps(a: PixelBox, b: PixelBox) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

/// Place a `w × h` px label beside the dot at `(x, y)`: right, left, above, below, then the
/// diagonals, the first spot that covers no dot in `dots` (px), no label already placed and
/// stays inside `area`; `None` when every spot is taken (the label is left out rather than
/// drawn over another). The chosen box is added to `placed`.
pub fn place_label(
    (x, y): (i32, i32),
    (w, h): (i32, i32),
    dots: &[(i32, i32)],
    placed: &mut Vec<PixelBox>,
    area: PixelBox,
) -> Option<(i32, i32)> {
    const GAP: i32 = 10;
    let candidates = [
        (x + GAP, y - h / 2),
        (x - GAP - w, y - h / 2),
        (x - w / 2, y - GAP - h),
        (x - w / 2, y + GAP),
        (x + GAP, y - GAP - h),
        (x - GAP - w, y - GAP - h),
        (x + GAP, y + GAP),
        (x - GAP - w, y + GAP),
    ];
    for (lx, ly) in candidates {
        let b = (lx, ly, lx + w, ly + h);
        let inside = b.0 >= area.0 && b.1 >= area.1 && b.2 <= area.2 && b.3 <= area.3;
        let covers_dot = dots
            .iter()
            .any(|&(dx, dy)| overlaps(b, (dx - 4, dy - 4, dx + 4, dy + 4)));
        if inside && !covers_dot && !placed.iter().any(|&p| overlaps(b, p)) {
            placed.push(b);
            return Some((lx, ly));
        }
    }
    None
}

/// Where the `w × h` px legend goes: the corner of `area` (top right, top left, bottom right,
/// bottom left) covering the fewest of the drawn points `dots` (px).
pub fn legend_corner(area: PixelBox, (w, h): (i32, i32), dots: &[(i32, i32)]) -> PixelBox {
    const PAD: i32 = 8;
    let (l, t, r, b) = (area.0 + PAD, area.1 + PAD, area.2 - PAD, area.3 - PAD);
    let corners = [
        (r - w, t, r, t + h),
        (l, t, l + w, t + h),
        (r - w, b - h, r, b),
        (l, b - h, l + w, b),
    ];
    let covered = |c: &PixelBox| {
        dots.iter()
            .filter(|&&(x, y)| x >= c.0 - 6 && x <= c.2 + 6 && y >= c.1 - 6 && y <= c.3 + 6)
            .count()
    };
    corners
        .iter()
        .copied()
        .min_by_key(covered)
        .unwrap_or((r - w, t, r, t + h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bboxes_parse_in_any_corner_order() {
        assert_eq!(parse_bbox("0,1,10,-5").unwrap(), (0.0, 10.0, -5.0, 1.0));
        for bad in ["1,2,3", "a,b,c,d", "0,0,0,5", "0,0,nan,1", "0,0,1e300,1"] {
            assert!(parse_bbox(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn views_keep_equal_scale_and_highways_are_strips() {
        let v = fit((0.0, 100.0, 0.0, 10.0), 1.25, 1.0);
        let (w, h) = (v.1 - v.0, v.3 - v.2);
        assert!((w / h - 1.25).abs() < 1e-9 && (w - 115.0).abs() < 1e-9);
        assert!(((v.0 + v.1) / 2.0 - 50.0).abs() < 1e-9);
        // A 650 m × 8 m highway is a strip; a 40 × 30 m square or a 5 × 24 m walkway is not.
        assert!(is_strip((0.0, 650.0, 0.0, 8.0), 1.25));
        assert!(!is_strip((0.0, 40.0, 0.0, 30.0), 1.25));
        assert!(!is_strip((0.0, 5.0, -20.0, 4.0), 1.25));
        assert_eq!(auto_height(1000, (0.0, 40.0, 0.0, 40.0)), 800);
        assert_eq!(auto_height(1000, (0.0, 40.0, 0.0, 30.0)), 750);
        assert_eq!(auto_height(1000, (0.0, 650.0, 0.0, 8.0)), 400);
    }

    #[test]
    fn times_outside_the_log_warn() {
        assert_eq!(time_warning(5.0, 20.0, 5.0), None);
        let w = time_warning(900.0, 612.4, 607.6).unwrap();
        assert!(
            w.contains("--time 900") && w.contains("612.4 s") && w.contains("607.6 s"),
            "{w}"
        );
        assert!(time_warning(-1.0, 20.0, 0.0).is_some());
    }

    #[test]
    fn the_legend_takes_the_emptiest_corner() {
        let area = (0, 0, 1000, 800);
        assert_eq!(legend_corner(area, (200, 100), &[]), (792, 8, 992, 108));
        // Dots under the top right: the top left is free.
        assert_eq!(
            legend_corner(area, (200, 100), &[(900, 50)]),
            (8, 8, 208, 108)
        );
    }

    #[test]
    fn labels_avoid_dots_and_each_other() {
        let area = (0, 0, 1000, 800);
        let mut placed = Vec::new();
        let dots = [(100, 100), (115, 100)];
        // Right of the first dot is the second one: the label goes left.
        let a = place_label((100, 100), (30, 12), &dots, &mut placed, area).unwrap();
        assert!(a.0 + 30 <= 100, "{a:?}");
        // A second label at the same dot takes another free spot, not the same box.
        let b = place_label((100, 100), (30, 12), &dots, &mut placed, area).unwrap();
        assert_ne!(a, b);
        assert!(!overlaps(placed[0], placed[1]));
        // At the image's corner the label stays inside.
        let c = place_label((995, 5), (30, 12), &[], &mut placed, area).unwrap();
        assert!(c.0 + 30 <= 1000 && c.1 >= 0, "{c:?}");
    }
}
