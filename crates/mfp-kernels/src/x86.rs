//! The x86-64 instantiations of the GEMM family ([`crate::tile`]) and of the gate math: safe
//! `#[target_feature]` entry points (calling one is `unsafe` only because the CPU must support
//! the feature, which the dispatch in [`gemm`](crate::gemm) checks through [`isa()`](crate::isa)),
//! and the 16-lane operations of AVX-512 (one `__m512`) and AVX2 (two `__m256`).
//!
//! Each entry creates its instruction set's token (`Avx512`, `Avx2`), the proof the
//! [`Simd`] methods rely on; memory accesses are bounds-argued in [`crate::tile`]. Tiles:
//! AVX-512 8 rows × 2 panels (16 of its 32 registers accumulate, two hold weights: ten loads
//! per sixteen FMAs); AVX2 4 rows × 1 panel (eight of sixteen registers).

use std::arch::x86_64::*;

use crate::math::{gates_generic, Gates};
use crate::packed::{Bf16, F16};
use crate::tile::{self, Args, Simd, MR};
use crate::NR;

const _: () = assert!(NR == 16, "one __m512 or two __m256 per panel row");

/// AVX-512F (with AVX2, FMA and F16C, which it implies) is available.
#[derive(Clone, Copy)]
pub(crate) struct Avx512(());

impl Avx512 {
    /// # Safety
    /// AVX-512F must have been detected at run time.
    #[inline(always)]
    pub(crate) unsafe fn new() -> Self {
        Avx512(())
    }
}

impl Simd for Avx512 {
    type V = __m512;
    #[inline(always)]
    fn zero(self) -> __m512 {
        // SAFETY: `self` exists only where AVX-512F was detected (`Avx512::new`).
        unsafe { _mm512_setzero_ps() }
    }
    #[inline(always)]
    unsafe fn load(self, w: *const f32) -> __m512 {
        // SAFETY: AVX-512F is available (`self`); the caller guarantees 16 readable floats.
        unsafe { _mm512_loadu_ps(w) }
    }
    #[inline(always)]
    unsafe fn load_f16(self, w: *const F16) -> __m512 {
        // SAFETY: AVX-512F is available (`self`); the caller guarantees 16 readable halves,
        // the 32 bytes of one unaligned 256-bit load.
        unsafe { _mm512_cvtph_ps(_mm256_loadu_si256(w.cast())) }
    }
    #[inline(always)]
    unsafe fn load_bf16(self, w: *const Bf16) -> __m512 {
        // SAFETY: AVX-512F is available (`self`); the caller guarantees 16 readable bfloat16s,
        // the 32 bytes of one unaligned 256-bit load. Zero-extended and shifted into the high
        // half of each lane: the exact f32.
        unsafe {
            let h = _mm512_cvtepu16_epi32(_mm256_loadu_si256(w.cast()));
            _mm512_castsi512_ps(_mm512_slli_epi32::<16>(h))
        }
    }
    #[inline(always)]
    fn mul_add(self, x: f32, w: __m512, acc: __m512) -> __m512 {
        // SAFETY: AVX-512F is available (`self`); register-only arithmetic.
        unsafe { _mm512_fmadd_ps(_mm512_set1_ps(x), w, acc) }
    }
    #[inline(always)]
    fn add(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: AVX-512F is available (`self`); register-only arithmetic.
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    fn lanes(self, v: __m512) -> [f32; NR] {
        let mut out = [0.0f32; NR];
        // SAFETY: AVX-512F is available (`self`); `out` is 16 f32 = 64 bytes, exactly one
        // unaligned 512-bit store.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), v) };
        out
    }
    #[inline(always)]
    fn prefetch(self, p: *const u8) {
        // SAFETY: SSE is available (`self`); a prefetch is a hint that never faults or reads
        // memory architecturally, whatever the address.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(p.cast()) }
    }
}

/// AVX2, FMA and F16C are available.
#[derive(Clone, Copy)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// # Safety
    /// AVX2, FMA and F16C must have been detected at run time.
    #[inline(always)]
    pub(crate) unsafe fn new() -> Self {
        Avx2(())
    }
}

impl Simd for Avx2 {
    type V = (__m256, __m256);
    #[inline(always)]
    fn zero(self) -> Self::V {
        // SAFETY: `self` exists only where AVX2 was detected (`Avx2::new`).
        unsafe { (_mm256_setzero_ps(), _mm256_setzero_ps()) }
    }
    #[inline(always)]
    unsafe fn load(self, w: *const f32) -> Self::V {
        // SAFETY: AVX2 is available (`self`); the caller guarantees 16 readable floats: two
        // unaligned 8-float loads cover `w .. w + 16`.
        unsafe { (_mm256_loadu_ps(w), _mm256_loadu_ps(w.add(8))) }
    }
    #[inline(always)]
    unsafe fn load_f16(self, w: *const F16) -> Self::V {
        // SAFETY: F16C and AVX2 are available (`self`); the caller guarantees 16 readable
        // halves: two unaligned 128-bit (8-half) loads cover them.
        unsafe {
            let (lo, hi) = (_mm_loadu_si128(w.cast()), _mm_loadu_si128(w.add(8).cast()));
            (_mm256_cvtph_ps(lo), _mm256_cvtph_ps(hi))
        }
    }
    #[inline(always)]
    unsafe fn load_bf16(self, w: *const Bf16) -> Self::V {
        // SAFETY: AVX2 is available (`self`); the caller guarantees 16 readable bfloat16s:
        // two unaligned 128-bit loads cover them. Zero-extended and shifted into each lane's
        // high half: the exact f32.
        unsafe {
            let widen = |p: *const Bf16| {
                let h = _mm256_cvtepu16_epi32(_mm_loadu_si128(p.cast()));
                _mm256_castsi256_ps(_mm256_slli_epi32::<16>(h))
            };
            (widen(w), widen(w.add(8)))
        }
    }
    #[inline(always)]
    fn mul_add(self, x: f32, w: Self::V, acc: Self::V) -> Self::V {
        // SAFETY: AVX2 and FMA are available (`self`); register-only arithmetic.
        unsafe {
            let x = _mm256_set1_ps(x);
            (
                _mm256_fmadd_ps(x, w.0, acc.0),
                _mm256_fmadd_ps(x, w.1, acc.1),
            )
        }
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        // SAFETY: AVX2 is available (`self`); register-only arithmetic.
        unsafe { (_mm256_add_ps(a.0, b.0), _mm256_add_ps(a.1, b.1)) }
    }
    #[inline(always)]
    fn lanes(self, v: Self::V) -> [f32; NR] {
        let mut out = [0.0f32; NR];
        // SAFETY: AVX2 is available (`self`); `out` is 16 f32; the two unaligned 256-bit
        // (8-float) stores cover lanes 0..8 and 8..16.
        unsafe {
            _mm256_storeu_ps(out.as_mut_ptr(), v.0);
            _mm256_storeu_ps(out.as_mut_ptr().add(8), v.1);
        }
        out
    }
}

/// The GEMM on AVX-512: 8-row × 2-panel tiles.
#[target_feature(enable = "avx512f,avx2,fma,f16c")]
pub(crate) fn gemm_avx512(a: Args<'_>, y: &mut [f32]) {
    // SAFETY: this function's own precondition (its `target_feature`), which the dispatch
    // checks through `isa() == Isa::Avx512`: AVX-512F was detected.
    let s = unsafe { Avx512::new() };
    tile::gemm::<Avx512, 8, 2>(s, a, y)
}

/// The GEMM on AVX2+FMA: 4-row × 1-panel tiles.
#[target_feature(enable = "avx2,fma,f16c")]
pub(crate) fn gemm_avx2(a: Args<'_>, y: &mut [f32]) {
    // SAFETY: this function's own precondition (its `target_feature`), which the dispatch
    // checks through `isa()`: AVX2, FMA and F16C were detected.
    let s = unsafe { Avx2::new() };
    tile::gemm::<Avx2, MR, 1>(s, a, y)
}

/// [`gates_generic`] compiled for AVX2+FMA.
#[target_feature(enable = "avx2,fma")]
pub(crate) fn gates_avx2(g: Gates<'_>) {
    gates_generic(g)
}

/// [`gates_generic`] compiled for AVX-512.
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) fn gates_avx512(g: Gates<'_>) {
    gates_generic(g)
}
