//! The plot's fonts and colours, shared by `plot` and `plan`'s drawing.

use std::sync::OnceLock;

use plotters::style::{FontStyle, RGBColor};

/// The history's grey.
pub const GREY: RGBColor = RGBColor(90, 90, 90);
/// The true future's green.
pub const GREEN: RGBColor = RGBColor(0, 150, 60);

/// Register a system sans-serif font for labels, if one is installed. Once per process: plotters
/// keeps the font bytes for good (`&'static`), so each registration leaks one font file.
pub fn font() -> bool {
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

/// The plot's colour of mode `k`.
pub fn mode_colour(k: usize) -> RGBColor {
    let colours = super::view::MODE_COLOURS;
    let (r, g, b) = colours
        .get(k % colours.len())
        .copied()
        .unwrap_or((90, 90, 90));
    RGBColor(r, g, b)
}
