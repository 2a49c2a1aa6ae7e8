//! NEON kernels for aarch64: the packed GEMM and the GRU gate math on 128-bit vectors.
//!
//! NEON (Advanced SIMD) is part of the aarch64 baseline — every `aarch64-*` Rust target enables
//! it, asserted at compile time below — so no run-time detection is needed: the functions are
//! `#[target_feature(enable = "neon")]` (which makes the arithmetic intrinsics safe to call
//! inside them), and calling one is sound on any aarch64 CPU. The other `unsafe` blocks are the
//! raw reads and vector loads/stores, with the same bounds argument as the x86 kernels:
//! - `x`: [`assert_rows_fit`] checks at the top of [`gemm`] that `(rows − 1)·xs + k ≤ x.len()`
//!   (no overflow); every row pointer is `xp + q·xs` with `q < rows` and every read
//!   `xp + q·xs + kk` with `kk < k` is inside `x`.
//! - weights: `panel = w.panel(p)` is a bounds-checked slice of exactly `k·NR` floats; the four
//!   4-float loads of step `kk` read `panel[kk·NR .. kk·NR + 16]` with `kk < k`.
//! - stores go into local `[f32; NR]` arrays; `y` and `bias` only through bounds-checked slices.
//!
//! Arithmetic mirrors the other tiers: each output element is a fused multiply-add chain over
//! `k` in order (four interleaved chains, summed `(c0 + c1) + (c2 + c3)`, for the rows left over
//! from the 4-row tiles), so NEON agrees with AVX2/AVX-512 and a row's bits do not depend on how
//! rows are split. The gate math evaluates exactly the portable [`fast_exp`](super::fast_exp)
//! operation sequence lane-wise (unfused multiplies and adds), so it is bitwise equal to it.

use std::arch::aarch64::*;

use super::{assert_rows_fit, fast_sigmoid, fast_tanh, write_row, PackedMatrix, MR, NR};

const _: () = assert!(NR == 16, "four float32x4_t per panel row");
// The dispatch's safety argument: NEON is in the target's baseline, so every CPU this binary
// runs on has it.
const _: () = assert!(cfg!(target_feature = "neon"), "aarch64 targets enable NEON");

/// The 16 lanes of `v[0..4]`.
#[target_feature(enable = "neon")]
#[inline]
fn lanes(v: &[float32x4_t; 4]) -> [f32; NR] {
    let mut out = [0.0f32; NR];
    for (i, q) in v.iter().enumerate() {
        // SAFETY: `i < 4`, so the 4-float store covers `out[4i .. 4i + 4]`, inside the 16
        // floats of `out`.
        unsafe { vst1q_f32(out.as_mut_ptr().add(4 * i), *q) };
    }
    out
}

/// The packed GEMM of [`gemm`](super::gemm) on NEON: 4-row × 16-column register tiles (16
/// accumulators and 4 weight vectors of the 32 registers), a single-row tile for the rest.
#[target_feature(enable = "neon")]
#[allow(clippy::too_many_arguments)]
pub(super) fn gemm(
    x: &[f32],
    xs: usize,
    rows: usize,
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    y: &mut [f32],
    ys: usize,
    accumulate: bool,
) {
    let k = w.k;
    assert_rows_fit(x, xs, rows, k);
    let full = rows - rows % MR;
    let xp = x.as_ptr();
    for p in 0..w.n.div_ceil(NR) {
        let panel = w.panel(p);
        let wp = panel.as_ptr();
        let c0 = p * NR;
        let width = NR.min(w.n - c0);
        let mut r = 0;
        while r < full {
            let mut a = [[vdupq_n_f32(0.0); 4]; MR];
            for kk in 0..k {
                // SAFETY: `kk < k` and `panel.len() == k·NR`: the four 4-float loads cover
                // `kk·NR .. kk·NR + 16`, inside `panel`.
                let wv: [float32x4_t; 4] =
                    std::array::from_fn(|q| unsafe { vld1q_f32(wp.add(kk * NR + 4 * q)) });
                for i in 0..MR {
                    // SAFETY: row `r + i < rows`, column `kk < k`: offset
                    // `(r + i)·xs + kk < (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
                    let xv = unsafe { *xp.add((r + i) * xs + kk) };
                    for q in 0..4 {
                        a[i][q] = vfmaq_n_f32(a[i][q], wv[q], xv);
                    }
                }
            }
            for (i, v) in a.iter().enumerate() {
                let o = (r + i) * ys + c0;
                write_row(&lanes(v), bias, c0, &mut y[o..o + width], accumulate);
            }
            r += MR;
        }
        while r < rows {
            let mut c = [[vdupq_n_f32(0.0); 4]; 4];
            for kk in 0..k {
                // SAFETY: `kk < k` and `panel.len() == k·NR`: the four 4-float loads cover
                // `kk·NR .. kk·NR + 16`, inside `panel`.
                let wv: [float32x4_t; 4] =
                    std::array::from_fn(|q| unsafe { vld1q_f32(wp.add(kk * NR + 4 * q)) });
                // SAFETY: `r < rows`, `kk < k`: offset `r·xs + kk < (rows − 1)·xs + k ≤
                // x.len()` (`assert_rows_fit`).
                let xv = unsafe { *xp.add(r * xs + kk) };
                for q in 0..4 {
                    c[kk % 4][q] = vfmaq_n_f32(c[kk % 4][q], wv[q], xv);
                }
            }
            let a: [float32x4_t; 4] = std::array::from_fn(|q| {
                vaddq_f32(vaddq_f32(c[0][q], c[1][q]), vaddq_f32(c[2][q], c[3][q]))
            });
            let o = r * ys + c0;
            write_row(&lanes(&a), bias, c0, &mut y[o..o + width], accumulate);
            r += 1;
        }
    }
}

/// [`fast_exp`](super::fast_exp) on four lanes, the same operations in the same order.
#[target_feature(enable = "neon")]
#[inline]
pub(super) fn exp4(x: float32x4_t) -> float32x4_t {
    // `f32::max`/`min` return the non-NaN operand, like FMAXNM/FMINNM.
    let x = vminnmq_f32(vmaxnmq_f32(x, vdupq_n_f32(-87.0)), vdupq_n_f32(87.0));
    const ROUND: f32 = 12_582_912.0;
    let round = vdupq_n_f32(ROUND);
    let t = vaddq_f32(vmulq_n_f32(x, std::f32::consts::LOG2_E), round);
    let n = vsubq_f32(t, round);
    let r = vsubq_f32(
        vsubq_f32(x, vmulq_n_f32(n, 0.693_145_75)),
        vmulq_n_f32(n, 1.428_606_8e-6),
    );
    // Horner from the innermost coefficient: c + r·(…), unfused, as the scalar source.
    let horner = |acc: float32x4_t, c: f32| vaddq_f32(vdupq_n_f32(c), vmulq_f32(r, acc));
    let mut p = vdupq_n_f32(0.001_394_275_3);
    for c in [0.008_333_452, 0.041_666_41, 0.166_666_67, 0.5, 1.0, 1.0] {
        p = horner(p, c);
    }
    let ni = vsubq_u32(vreinterpretq_u32_f32(t), vdupq_n_u32(ROUND.to_bits()));
    let scale = vreinterpretq_f32_u32(vshlq_n_u32::<23>(vaddq_u32(ni, vdupq_n_u32(127))));
    vmulq_f32(p, scale)
}

/// [`fast_sigmoid`] on four lanes.
#[target_feature(enable = "neon")]
#[inline]
pub(super) fn sigmoid4(x: float32x4_t) -> float32x4_t {
    let one = vdupq_n_f32(1.0);
    vdivq_f32(one, vaddq_f32(one, exp4(vnegq_f32(x))))
}

/// [`fast_tanh`] on four lanes (both branches evaluated, then selected, as the scalar code).
#[target_feature(enable = "neon")]
#[inline]
pub(super) fn tanh4(x: float32x4_t) -> float32x4_t {
    let one = vdupq_n_f32(1.0);
    let a = vabsq_f32(x);
    let e = exp4(vmulq_n_f32(a, 2.0));
    let big = vsubq_f32(one, vdivq_f32(vdupq_n_f32(2.0), vaddq_f32(e, one)));
    let a2 = vmulq_f32(a, a);
    // a·(1 + a2·(−1/3 + a2·(2/15 − a2·(17/315)))), unfused, as the scalar source.
    let inner = vsubq_f32(vdupq_n_f32(2.0 / 15.0), vmulq_n_f32(a2, 17.0 / 315.0));
    let inner = vaddq_f32(vdupq_n_f32(-1.0 / 3.0), vmulq_f32(a2, inner));
    let small = vmulq_f32(a, vaddq_f32(one, vmulq_f32(a2, inner)));
    let t = vbslq_f32(vcltq_f32(a, vdupq_n_f32(0.0625)), small, big);
    // copysign: magnitude bits of `t`, sign bit of `x`.
    vbslq_f32(vdupq_n_u32(0x8000_0000), x, t)
}

/// The GRU update of [`gru_gates`](super::gru_gates), four hidden units per step, the scalar
/// gate math for the last `hidden % 4`.
#[target_feature(enable = "neon")]
#[allow(clippy::too_many_arguments)]
pub(super) fn gates(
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
        let body = hidden - hidden % 4;
        let one = vdupq_n_f32(1.0);
        for j in (0..body).step_by(4) {
            // Bounds-checked 4-float windows; `load` reads exactly the window.
            let load = |s: &[f32]| {
                let s = &s[j..j + 4];
                // SAFETY: `s` is a slice of exactly 4 f32, what the 4-float load reads.
                unsafe { vld1q_f32(s.as_ptr()) }
            };
            let rg = sigmoid4(vaddq_f32(load(gir), load(ghr)));
            let zg = sigmoid4(vaddq_f32(load(giz), load(ghz)));
            let ng = tanh4(vaddq_f32(load(gin), vmulq_f32(rg, load(ghn))));
            let hv = vaddq_f32(vmulq_f32(vsubq_f32(one, zg), ng), vmulq_f32(zg, load(h)));
            let out = &mut h[j..j + 4];
            // SAFETY: `out` is a mutable slice of exactly 4 f32, what the 4-float store writes.
            unsafe { vst1q_f32(out.as_mut_ptr(), hv) };
        }
        for j in body..hidden {
            let rg = fast_sigmoid(gir[j] + ghr[j]);
            let zg = fast_sigmoid(giz[j] + ghz[j]);
            let ng = fast_tanh(gin[j] + rg * ghn[j]);
            h[j] = (1.0 - zg) * ng + zg * h[j];
        }
    }
}
