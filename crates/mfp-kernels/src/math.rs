//! Scalar activation math written so it vectorises (no branches, no libm calls), and the GRU
//! gate update over it: the portable gate kernel, compiled again per instruction set.

/// `exp(x)` to ~2 ulp, branch-free so it vectorises (Cody–Waite range reduction and a degree-6
/// polynomial); saturates outside ±87.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    // min/max rather than clamp, and the exponent taken from the rounding constant's bits
    // rather than an `as i32` cast: both keep the loop free of scalar fallbacks.
    #[allow(clippy::manual_clamp)] // clamp compiles to branches here; max/min vectorise.
    let x = x.max(-87.0).min(87.0);
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2²³: adding it rounds to an integer in the mantissa.
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67
                    + r * (0.041_666_41 + r * (0.008_333_452 + r * 0.001_394_275_3)))));
    let ni = t.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f32::from_bits(ni.wrapping_add(127) << 23);
    p * scale
}

#[inline(always)]
pub fn fast_sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + fast_exp(-x))
}

/// `tanh(x) = sign(x)·(1 − 2/(e^{2|x|} + 1))`, with the odd Taylor series near zero where the
/// subtraction would cancel.
#[inline(always)]
pub fn fast_tanh(x: f32) -> f32 {
    let a = x.abs();
    let big = 1.0 - 2.0 / (fast_exp(2.0 * a) + 1.0);
    let a2 = a * a;
    let small = a * (1.0 + a2 * (-1.0 / 3.0 + a2 * (2.0 / 15.0 - a2 * (17.0 / 315.0))));
    let t = if a < 0.0625 { small } else { big };
    t.copysign(x)
}

/// The operands of one GRU gate update ([`gru_gates`](crate::gru_gates)): `rows` rows of
/// input-side (`gi`, row stride `gis`) and hidden-side (`gh`, stride `ghs`) pre-activations
/// `[r | z | n]` of `hidden` units each, and the hidden state `h` (stride `hs`), updated in place.
pub(crate) struct Gates<'a> {
    pub gi: &'a [f32],
    pub gis: usize,
    pub gh: &'a [f32],
    pub ghs: usize,
    pub h: &'a mut [f32],
    pub hs: usize,
    pub rows: usize,
    pub hidden: usize,
}

/// One row of [`Gates`]: its six gate slices and its hidden state, each `hidden` long.
pub(crate) struct GateRow<'a> {
    pub ir: &'a [f32],
    pub iz: &'a [f32],
    pub inn: &'a [f32],
    pub hr: &'a [f32],
    pub hz: &'a [f32],
    pub hn: &'a [f32],
    pub h: &'a mut [f32],
}

impl Gates<'_> {
    /// `f` on every row, in order (each tier vectorises within a row).
    #[inline(always)]
    pub(crate) fn for_each_row(self, mut f: impl FnMut(GateRow<'_>)) {
        let hid = self.hidden;
        for r in 0..self.rows {
            let gi = &self.gi[r * self.gis..r * self.gis + 3 * hid];
            let gh = &self.gh[r * self.ghs..r * self.ghs + 3 * hid];
            let (ir, rest) = gi.split_at(hid);
            let (iz, inn) = rest.split_at(hid);
            let (hr, rest) = gh.split_at(hid);
            let (hz, hn) = rest.split_at(hid);
            let h = &mut self.h[r * self.hs..r * self.hs + hid];
            f(GateRow {
                ir,
                iz,
                inn,
                hr,
                hz,
                hn,
                h,
            });
        }
    }
}

impl GateRow<'_> {
    /// The scalar update of units `from..`: the source every vector tier matches bit for bit.
    #[inline(always)]
    pub(crate) fn update_scalar(&mut self, from: usize) {
        for j in from..self.h.len() {
            let rg = fast_sigmoid(self.ir[j] + self.hr[j]);
            let zg = fast_sigmoid(self.iz[j] + self.hz[j]);
            let ng = fast_tanh(self.inn[j] + rg * self.hn[j]);
            self.h[j] = (1.0 - zg) * ng + zg * self.h[j];
        }
    }
}

/// The GRU update of [`gru_gates`](crate::gru_gates), scalar source for every tier (the x86
/// tiers compile it again with their instruction sets enabled).
#[inline(always)]
pub(crate) fn gates_generic(g: Gates<'_>) {
    g.for_each_row(|mut row| row.update_scalar(0));
}
