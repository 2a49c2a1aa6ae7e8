//! The packed GEMM written once, over a 16-lane vector of one instruction set ([`Simd`]), and
//! instantiated per instruction set by `#[target_feature]` entry points (`x86`, `neon`) and for
//! the portable baseline here.
//!
//! Summation order — what makes every instantiation's bits fixed: each output element is one
//! multiply-add chain over the inner dimension in order, from zero (`acc = x·w + acc`, fused on
//! the SIMD tiers, rounded twice on the portable one); except in the last `rows % 4` rows of a
//! call, which split the chain into four interleaved chains (`kk mod 4`) summed
//! `(c0 + c1) + (c2 + c3)` to hide the multiply-add latency of a single row. Tile shapes (rows ×
//! panels per register tile), row blocks and panel order only decide *when* a chain advances,
//! never its operations, so they are free to be chosen per machine (see [`crate::cache`]).

use crate::packed::{panel, Bf16, PackedMatrix, Store, F16};
use crate::NR;

/// Rows per register tile of the remainder rule: the last `rows % MR` rows of a call take the
/// four-chain single-row tile. Thread blocks are multiples of it, so no row's arithmetic
/// depends on the split.
pub(crate) const MR: usize = 4;

/// One product's operands (everything but the output).
#[derive(Clone, Copy)]
pub(crate) struct Args<'a> {
    pub x: &'a [f32],
    pub xs: usize,
    pub rows: usize,
    pub w: &'a PackedMatrix,
    pub bias: Option<&'a [f32]>,
    pub ys: usize,
    pub accumulate: bool,
    /// Rows per cache block (a multiple of 8), from [`crate::cache::block_rows`].
    pub block: usize,
}

/// The 16-lane operations the GEMM body needs, for one instruction set. A value of an
/// implementing type is the proof that its instruction set is available (each type's
/// constructor is `unsafe` with that contract), so the methods run its instructions unchecked.
pub(crate) trait Simd: Copy {
    /// Sixteen f32 lanes (one panel row).
    type V: Copy;
    fn zero(self) -> Self::V;
    /// Sixteen f32 weights from `w`.
    ///
    /// # Safety
    /// `w .. w + 16` must be readable.
    unsafe fn load(self, w: *const f32) -> Self::V;
    /// Sixteen binary16 weights from `w`, widened exactly.
    ///
    /// # Safety
    /// `w .. w + 16` must be readable.
    unsafe fn load_f16(self, w: *const F16) -> Self::V;
    /// Sixteen bfloat16 weights from `w`, widened exactly.
    ///
    /// # Safety
    /// `w .. w + 16` must be readable.
    unsafe fn load_bf16(self, w: *const Bf16) -> Self::V;
    /// `acc + x · w` lane-wise (fused on the SIMD tiers).
    fn mul_add(self, x: f32, w: Self::V, acc: Self::V) -> Self::V;
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn lanes(self, v: Self::V) -> [f32; NR];
    /// Hint that the cache line at `p` will be read soon (no access is made: any address).
    #[inline(always)]
    fn prefetch(self, _p: *const u8) {}
}

/// A stored weight type: which [`Simd`] load widens it.
pub(crate) trait Weight: Copy {
    /// # Safety
    /// `w .. w + 16` must be readable.
    unsafe fn load<S: Simd>(s: S, w: *const Self) -> S::V;
}

impl Weight for f32 {
    #[inline(always)]
    unsafe fn load<S: Simd>(s: S, w: *const Self) -> S::V {
        // SAFETY: forwarded contract: `w .. w + 16` is readable.
        unsafe { s.load(w) }
    }
}

impl Weight for F16 {
    #[inline(always)]
    unsafe fn load<S: Simd>(s: S, w: *const Self) -> S::V {
        // SAFETY: forwarded contract: `w .. w + 16` is readable.
        unsafe { s.load_f16(w) }
    }
}

impl Weight for Bf16 {
    #[inline(always)]
    unsafe fn load<S: Simd>(s: S, w: *const Self) -> S::V {
        // SAFETY: forwarded contract: `w .. w + 16` is readable.
        unsafe { s.load_bf16(w) }
    }
}

/// Write one tile row: `out[j] = (accumulate ? out[j] : 0) + (acc[j] + bias[c0 + j])`.
#[inline(always)]
pub(crate) fn write_row(
    acc: &[f32; NR],
    bias: Option<&[f32]>,
    c0: usize,
    out: &mut [f32],
    accumulate: bool,
) {
    // A full panel row as fixed-size arrays (so it compiles to vector adds); the padded last
    // panel element by element. The same operations either way.
    if let Ok(out) = <&mut [f32; NR]>::try_from(&mut *out) {
        let mut b = [0.0f32; NR];
        if let Some(bias) = bias {
            b.copy_from_slice(&bias[c0..c0 + NR]);
        }
        for j in 0..NR {
            let v = acc[j] + b[j];
            out[j] = if accumulate { out[j] + v } else { v };
        }
        return;
    }
    for (j, o) in out.iter_mut().enumerate() {
        let v = acc[j] + bias.map_or(0.0, |b| b[c0 + j]);
        *o = if accumulate { *o + v } else { v };
    }
}

/// Rows `0..rows` of `x` (row stride `xs`), `k` floats each, lie inside `x`: `(rows − 1)·xs
/// + k ≤ x.len()`, computed without overflow. Once per call, so the tiles need no checks.
#[inline(always)]
pub(crate) fn assert_rows_fit(x: &[f32], xs: usize, rows: usize, k: usize) {
    let end = rows
        .checked_sub(1)
        .map(|last| last.checked_mul(xs).and_then(|v| v.checked_add(k)));
    // `None`: no rows, nothing is read.
    assert!(
        end.is_none_or(|end| end.is_some_and(|end| end <= x.len())),
        "gemm: x too short"
    );
}

/// The product on instruction set `s` with `R`-row × `P`-panel register tiles (`R` a multiple
/// of [`MR`]), for whichever precision `a.w` stores.
///
/// Memory accesses rely on no caller:
/// - `x`: [`assert_rows_fit`] checks up front that `(rows − 1)·xs + k ≤ x.len()` (no
///   overflow); every row pointer is then `xp + q·xs` with `q < rows` (inside `x` or one past
///   its end) and every read `xp + q·xs + kk` with `kk < k` is inside `x`.
/// - weights: each panel is a bounds-checked slice of exactly `k·NR` values ([`panel`]); loads
///   read `panel[kk·NR .. kk·NR + 16]` with `kk < k`.
/// - `y` and `bias` only through bounds-checked slices (`write_row`).
#[inline(always)]
pub(crate) fn gemm<S: Simd, const R: usize, const P: usize>(s: S, a: Args<'_>, y: &mut [f32]) {
    match &a.w.data {
        Store::F32(d) => body::<S, f32, R, P>(s, a, d, y),
        Store::F16(d) => body::<S, F16, R, P>(s, a, d, y),
        Store::Bf16(d) => body::<S, Bf16, R, P>(s, a, d, y),
    }
}

#[inline(always)]
fn body<S: Simd, T: Weight, const R: usize, const P: usize>(
    s: S,
    a: Args<'_>,
    data: &[T],
    y: &mut [f32],
) {
    const { assert!(R.is_multiple_of(MR) && P > 0) };
    let (k, rows) = (a.w.k, a.rows);
    assert_rows_fit(a.x, a.xs, rows, k);
    assert_eq!(data.len(), a.w.n.div_ceil(NR) * k * NR);
    let full = rows - rows % MR;
    let panels = a.w.n.div_ceil(NR);
    let block = a.block.max(R);
    let mut r0 = 0;
    while r0 < full {
        let r1 = full.min(r0 + block);
        let mut p = 0;
        while p + P <= panels {
            tiles::<S, T, R, P>(s, a, data, p, r0..r1, y);
            p += P;
        }
        while p < panels {
            tiles::<S, T, R, 1>(s, a, data, p, r0..r1, y);
            p += 1;
        }
        r0 = r1;
    }
    let mut p = 0;
    while p + P <= panels {
        singles::<S, T, P>(s, a, data, p, full, y);
        p += P;
    }
    while p < panels {
        singles::<S, T, 1>(s, a, data, p, full, y);
        p += 1;
    }
}

/// Rows `rs` (a multiple of [`MR`] long, inside `0..full`) against panels `p0 .. p0 + P`:
/// `R`-row tiles, then [`MR`]-row tiles for the rest.
#[inline(always)]
fn tiles<S: Simd, T: Weight, const R: usize, const P: usize>(
    s: S,
    a: Args<'_>,
    data: &[T],
    p0: usize,
    rs: std::ops::Range<usize>,
    y: &mut [f32],
) {
    let k = a.w.k;
    let wp: [*const T; P] = std::array::from_fn(|q| panel(data, k, p0 + q).as_ptr());
    // The first tile also prefetches the panels that follow (the next group's, contiguous
    // after these), which come from L3 when the weights do not fit L2.
    let next = data.as_ptr().wrapping_add((p0 + P) * k * NR);
    let next_end = data.as_ptr().wrapping_add(data.len());
    let mut ahead = Some((next, next_end));
    let mut r = rs.start;
    while r + R <= rs.end {
        let acc = tile::<S, T, R, P>(s, a, wp, r, ahead.take());
        store(s, a, &acc, p0, r, y);
        r += R;
    }
    while r < rs.end {
        let acc = tile::<S, T, MR, P>(s, a, wp, r, ahead.take());
        store(s, a, &acc, p0, r, y);
        r += MR;
    }
}

/// One register tile: rows `r .. r + RR` (all `< rows`) × the `P` panels at `wp` (each `k·NR`
/// values), one chain per element over `k` in order.
#[inline(always)]
fn tile<S: Simd, T: Weight, const RR: usize, const P: usize>(
    s: S,
    a: Args<'_>,
    wp: [*const T; P],
    r: usize,
    ahead: Option<(*const T, *const T)>,
) -> [[S::V; P]; RR] {
    let xp = a.x.as_ptr();
    // SAFETY: `r + i < rows`, so `(r + i)·xs ≤ (rows − 1)·xs ≤ x.len()` (`assert_rows_fit`):
    // inside `x` or one past its end.
    let xr: [*const f32; RR] = std::array::from_fn(|i| unsafe { xp.add((r + i) * a.xs) });
    let mut acc = [[s.zero(); P]; RR];
    for kk in 0..a.w.k {
        // SAFETY: `kk < k` and each panel holds exactly `k·NR` values: the 16 from `kk·NR`
        // are inside it.
        let wv: [S::V; P] = std::array::from_fn(|q| unsafe { T::load(s, wp[q].add(kk * NR)) });
        if let Some((next, end)) = ahead {
            // Lines of the next panels at the same pace (P of them per step); wrapping
            // arithmetic, and only below the store's end: a hint, never a read.
            for q in 0..P {
                let line = next.wrapping_add((q * a.w.k + kk) * NR);
                if line < end {
                    s.prefetch(line.cast());
                }
            }
        }
        for i in 0..RR {
            // SAFETY: row `r + i < rows`, column `kk < k`: offset `(r + i)·xs + kk <
            // (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
            let xv = unsafe { *xr[i].add(kk) };
            for q in 0..P {
                acc[i][q] = s.mul_add(xv, wv[q], acc[i][q]);
            }
        }
    }
    acc
}

/// The remainder rows `full .. rows` (fewer than [`MR`]) against panels `p0 .. p0 + P`: four
/// interleaved chains per element, summed `(c0 + c1) + (c2 + c3)`.
#[inline(always)]
fn singles<S: Simd, T: Weight, const P: usize>(
    s: S,
    a: Args<'_>,
    data: &[T],
    p0: usize,
    full: usize,
    y: &mut [f32],
) {
    let k = a.w.k;
    let wp: [*const T; P] = std::array::from_fn(|q| panel(data, k, p0 + q).as_ptr());
    let xp = a.x.as_ptr();
    for r in full..a.rows {
        // SAFETY: `r < rows`, so `r·xs ≤ (rows − 1)·xs ≤ x.len()` (`assert_rows_fit`).
        let x0 = unsafe { xp.add(r * a.xs) };
        let mut c = [[s.zero(); P]; 4];
        for kk in 0..k {
            // SAFETY: `kk < k` and each panel holds exactly `k·NR` values: the 16 from `kk·NR`
            // are inside it.
            let wv: [S::V; P] = std::array::from_fn(|q| unsafe { T::load(s, wp[q].add(kk * NR)) });
            // SAFETY: `r·xs + kk < (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
            let xv = unsafe { *x0.add(kk) };
            for q in 0..P {
                c[kk % 4][q] = s.mul_add(xv, wv[q], c[kk % 4][q]);
            }
        }
        let acc: [[S::V; P]; 1] = [std::array::from_fn(|q| {
            s.add(s.add(c[0][q], c[1][q]), s.add(c[2][q], c[3][q]))
        })];
        store(s, a, &acc, p0, r, y);
    }
}

/// Bias, accumulate and write the tile `acc` (rows `r ..`, panels `p0 ..`) into `y`, only the
/// matrix's real columns of a padded last panel.
#[inline(always)]
fn store<S: Simd, const RR: usize, const P: usize>(
    s: S,
    a: Args<'_>,
    acc: &[[S::V; P]; RR],
    p0: usize,
    r: usize,
    y: &mut [f32],
) {
    for (i, row) in acc.iter().enumerate() {
        for (q, v) in row.iter().enumerate() {
            let c0 = (p0 + q) * NR;
            let width = NR.min(a.w.n - c0);
            let o = (r + i) * a.ys + c0;
            write_row(&s.lanes(*v), a.bias, c0, &mut y[o..o + width], a.accumulate);
        }
    }
}

/// The portable baseline: plain f32 arrays, each multiply and add rounded separately.
#[derive(Clone, Copy)]
pub(crate) struct Portable;

impl Simd for Portable {
    type V = [f32; NR];
    #[inline(always)]
    fn zero(self) -> Self::V {
        [0.0; NR]
    }
    #[inline(always)]
    unsafe fn load(self, w: *const f32) -> Self::V {
        // SAFETY: the caller guarantees `w .. w + 16` is readable; an unaligned array read.
        unsafe { w.cast::<[f32; NR]>().read_unaligned() }
    }
    #[inline(always)]
    unsafe fn load_f16(self, w: *const F16) -> Self::V {
        // SAFETY: the caller guarantees `w .. w + 16` is readable; an unaligned array read.
        let h = unsafe { w.cast::<[F16; NR]>().read_unaligned() };
        h.map(F16::to_f32)
    }
    #[inline(always)]
    unsafe fn load_bf16(self, w: *const Bf16) -> Self::V {
        // SAFETY: the caller guarantees `w .. w + 16` is readable; an unaligned array read.
        let h = unsafe { w.cast::<[Bf16; NR]>().read_unaligned() };
        h.map(Bf16::to_f32)
    }
    #[inline(always)]
    fn mul_add(self, x: f32, w: Self::V, acc: Self::V) -> Self::V {
        std::array::from_fn(|j| acc[j] + x * w[j])
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| a[j] + b[j])
    }
    #[inline(always)]
    fn lanes(self, v: Self::V) -> [f32; NR] {
        v
    }
}

/// [`gemm`] on the portable baseline (4-row × 1-panel tiles).
pub(crate) fn gemm_portable(a: Args<'_>, y: &mut [f32]) {
    gemm::<Portable, MR, 1>(Portable, a, y)
}
