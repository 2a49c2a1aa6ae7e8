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

/// The GRU update of [`gru_gates`](crate::gru_gates), scalar source for every tier.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn gates_generic(
    gi: &[f32],
    gis: usize,
    gh: &[f32],
    ghs: usize,
    h: &mut [f32],
    hs: usize,
    rows: usize,
    hidden: usize,
) {
    for r in 0..rows {
        let gi = &gi[r * gis..r * gis + 3 * hidden];
        let gh = &gh[r * ghs..r * ghs + 3 * hidden];
        let h = &mut h[r * hs..r * hs + hidden];
        let (gir, rest) = gi.split_at(hidden);
        let (giz, gin) = rest.split_at(hidden);
        let (ghr, rest) = gh.split_at(hidden);
        let (ghz, ghn) = rest.split_at(hidden);
        for j in 0..hidden {
            let rg = fast_sigmoid(gir[j] + ghr[j]);
            let zg = fast_sigmoid(giz[j] + ghz[j]);
            let ng = fast_tanh(gin[j] + rg * ghn[j]);
            h[j] = (1.0 - zg) * ng + zg * h[j];
        }
    }
}
