//! NEON kernels for aarch64: the packed GEMM and the GRU gate math on 128-bit vectors.
//!
//! NEON (Advanced SIMD) is part of the aarch64 baseline — every `aarch64-*` Rust target enables
//! it, asserted at compile time below — so no run-time detection is needed: the functions are
//! `#[target_feature(enable = "neon")]` (which makes the arithmetic intrinsics safe to call
//! inside them), and calling one is sound on any aarch64 CPU. The other `unsafe` blocks are the
//! vector loads/stores of the [`Simd`] implementation (the GEMM body and its bounds argument
//! are [`crate::tile`]'s, shared with the x86 instantiations).
//!
//! Arithmetic mirrors the other tiers: each output element is a fused multiply-add chain over
//! `k` in order (four interleaved chains, summed `(c0 + c1) + (c2 + c3)`, for the rows left over
//! from the 4-row tiles), so NEON agrees with AVX2/AVX-512 and a row's bits do not depend on how
//! rows are split. The gate math evaluates exactly the portable [`fast_exp`](super::fast_exp)
//! operation sequence lane-wise (unfused multiplies and adds), so it is bitwise equal to it.

use std::arch::aarch64::*;

use crate::math::Gates;
use crate::packed::{Bf16, F16};
use crate::tile::{self, Args, Simd, MR};
use crate::NR;

const _: () = assert!(NR == 16, "four float32x4_t per panel row");
// The dispatch's safety argument: NEON is in the target's baseline, so every CPU this binary
// runs on has it.
const _: () = assert!(cfg!(target_feature = "neon"), "aarch64 targets enable NEON");

/// NEON is available: on aarch64 always (asserted above), so the token is free to make.
#[derive(Clone, Copy)]
pub(crate) struct Neon(());

impl Simd for Neon {
    type V = [float32x4_t; 4];
    #[inline(always)]
    fn zero(self) -> Self::V {
        // SAFETY: NEON is in every aarch64 target's baseline (asserted above).
        [unsafe { vdupq_n_f32(0.0) }; 4]
    }
    #[inline(always)]
    unsafe fn load(self, w: *const f32) -> Self::V {
        // SAFETY: NEON is in the baseline; the caller guarantees 16 readable floats; the four 4-float loads cover
        // `w .. w + 16`.
        std::array::from_fn(|q| unsafe { vld1q_f32(w.add(4 * q)) })
    }
    #[inline(always)]
    unsafe fn load_f16(self, w: *const F16) -> Self::V {
        // Widened by the portable conversion (`float16x4_t` is not stable Rust yet).
        // SAFETY: the caller guarantees 16 readable halves; one unaligned array read.
        let h = unsafe { w.cast::<[F16; NR]>().read_unaligned() };
        let v = h.map(F16::to_f32);
        // SAFETY: `v` holds 16 floats; the four 4-float loads cover them.
        unsafe { self.load(v.as_ptr()) }
    }
    #[inline(always)]
    unsafe fn load_bf16(self, w: *const Bf16) -> Self::V {
        // SAFETY: the caller guarantees 16 readable bfloat16s; the four 4-lane u16 loads cover
        // them, each widened into the high half of a 32-bit lane: the exact f32.
        std::array::from_fn(|q| unsafe {
            vreinterpretq_f32_u32(vshll_n_u16::<16>(vld1_u16(w.add(4 * q).cast())))
        })
    }
    #[inline(always)]
    fn mul_add(self, x: f32, w: Self::V, acc: Self::V) -> Self::V {
        // SAFETY: NEON is in every aarch64 target's baseline (asserted above); registers only.
        std::array::from_fn(|q| unsafe { vfmaq_n_f32(acc[q], w[q], x) })
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        // SAFETY: NEON is in every aarch64 target's baseline (asserted above); registers only.
        std::array::from_fn(|q| unsafe { vaddq_f32(a[q], b[q]) })
    }
    #[inline(always)]
    fn lanes(self, v: Self::V) -> [f32; NR] {
        let mut out = [0.0f32; NR];
        for (i, q) in v.iter().enumerate() {
            // SAFETY: `i < 4`, so the 4-float store covers `out[4i .. 4i + 4]`, inside the 16
            // floats of `out`.
            unsafe { vst1q_f32(out.as_mut_ptr().add(4 * i), *q) };
        }
        out
    }
}

/// The packed GEMM of [`gemm`](super::gemm) on NEON: 4-row × 16-column register tiles (16
/// accumulators and 4 weight vectors of the 32 registers), the single-row tile for the rest.
#[target_feature(enable = "neon")]
pub(super) fn gemm(a: Args<'_>, y: &mut [f32]) {
    tile::gemm::<Neon, MR, 1>(Neon(()), a, y)
}

/// [`fast_exp`](crate::fast_exp) on four lanes, the same operations in the same order.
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

/// The GRU update of [`gru_gates`](crate::gru_gates), four hidden units per step, the scalar
/// gate math for the last `hidden % 4`.
#[target_feature(enable = "neon")]
pub(super) fn gates(g: Gates<'_>) {
    let hidden = g.hidden;
    let body = hidden - hidden % 4;
    let one = vdupq_n_f32(1.0);
    g.for_each_row(|mut row| {
        for j in (0..body).step_by(4) {
            // Bounds-checked 4-float windows; `load` reads exactly the window.
            let load = |s: &[f32]| {
                let s = &s[j..j + 4];
                // SAFETY: `s` is a slice of exactly 4 f32, what the 4-float load reads.
                unsafe { vld1q_f32(s.as_ptr()) }
            };
            let rg = sigmoid4(vaddq_f32(load(row.ir), load(row.hr)));
            let zg = sigmoid4(vaddq_f32(load(row.iz), load(row.hz)));
            let ng = tanh4(vaddq_f32(load(row.inn), vmulq_f32(rg, load(row.hn))));
            let hv = vaddq_f32(
                vmulq_f32(vsubq_f32(one, zg), ng),
                vmulq_f32(zg, load(row.h)),
            );
            let out = &mut row.h[j..j + 4];
            // SAFETY: `out` is a mutable slice of exactly 4 f32, what the 4-float store writes.
            unsafe { vst1q_f32(out.as_mut_ptr(), hv) };
        }
        row.update_scalar(body);
    });
}
