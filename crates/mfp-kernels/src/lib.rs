//! # mfp-kernels
//!
//! The hot-path kernels of `mfp-core` — a packed-weight matrix product and the GRU gate math —
//! in a crate of their own because they are the only code of the workspace that needs `unsafe`:
//! runtime-dispatched SIMD on x86-64 (AVX-512 and AVX2+FMA `#[target_feature]` functions) and
//! NEON on aarch64 (part of that architecture's baseline, so used without detection), with
//! unaligned vector loads and stores. Every other crate is `#![forbid(unsafe_code)]`, which
//! cannot be lifted for one module. Here every `unsafe` block states its argument in a `// SAFETY:` comment (enforced
//! by `clippy::undocumented_unsafe_blocks`). `mfp-core` re-exports this crate as
//! `mfp_core::nn::kernels`.
//!
//! The safety arguments rest on two things only:
//! - [`isa()`] returns [`Isa::Avx512`] only if AVX-512F, AVX2 and FMA were detected at run time,
//!   and [`Isa::Avx2Fma`] only if AVX2 and FMA were; every call into a `#[target_feature]`
//!   function is dispatched on it. [`Isa::Neon`] needs no detection: the only precondition of
//!   the `#[target_feature(enable = "neon")]` kernels is NEON, which every aarch64 target
//!   enables (asserted at compile time).
//! - The SIMD kernels check their own bounds: once per call that every row of `x` fits
//!   (overflow-checked), once per weight panel by slicing exactly `k × NR` floats; the raw
//!   reads and vector loads in the tiles stay inside those, and stores go to local arrays or
//!   bounds-checked slices. No access depends on a check made by another function.
//!
//! Why our own kernel: the shapes are skinny (rows = agents, 1..a few hundred; inner dimension
//! 10..1024) and called thousands of times per prediction, so per-call packing of the weights
//! (what `matrixmultiply` and `gemm` do, allocating a packing buffer on every call) costs more
//! than the product itself and breaks the no-allocation rule. Weights are packed once at load
//! time into panels of [`NR`] output columns; a 4-row × 16-column register tile walks the inner
//! dimension. The same safe Rust source is compiled for a portable baseline and, through
//! `#[target_feature]` entry points chosen at run time, for AVX2+FMA and AVX-512; on aarch64
//! the `neon` module writes the GEMM tile and the exp/tanh/sigmoid lanes out in intrinsics.
//!
//! Determinism: every output element is accumulated over the inner dimension in the same order
//! whatever the number of rows or how rows are split between threads, so results are bitwise
//! identical for any thread count on a given machine.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::sync::OnceLock;

/// Output columns per packed panel.
pub const NR: usize = 16;
/// Rows per register tile.
const MR: usize = 4;

/// Instruction set the kernels run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Portable,
    Avx2Fma,
    Avx512,
    /// aarch64 Advanced SIMD (always present there).
    Neon,
}

/// The best instruction set this CPU offers (override with `MFP_ISA=portable|avx2|avx512`).
///
/// Soundness invariant the dispatch relies on: `Avx512` only if AVX-512F, AVX2 and FMA were
/// detected at run time, `Avx2Fma` only if AVX2 and FMA were. An override can only lower the
/// choice (`avx2` is honoured only when detection found at least AVX2+FMA; `avx512` or anything
/// else means "what was detected").
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| {
        let want = std::env::var("MFP_ISA").unwrap_or_default();
        let detected = detect();
        match want.as_str() {
            "portable" => Isa::Portable,
            "avx2" if detected != Isa::Portable => Isa::Avx2Fma,
            _ => detected,
        }
    })
}

#[cfg(target_arch = "x86_64")]
fn detect() -> Isa {
    let avx2_fma = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
    // AVX2 is checked for the AVX-512 tier too: `gates_avx512` is compiled with it, and the
    // `MFP_ISA=avx2` override may pick the AVX2 kernels on an AVX-512 machine.
    if avx2_fma && is_x86_feature_detected!("avx512f") {
        Isa::Avx512
    } else if avx2_fma {
        Isa::Avx2Fma
    } else {
        Isa::Portable
    }
}

/// NEON is mandatory on aarch64 (every Rust aarch64 target enables it): nothing to detect.
#[cfg(target_arch = "aarch64")]
fn detect() -> Isa {
    Isa::Neon
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
fn detect() -> Isa {
    Isa::Portable
}

/// A `[n, k]` weight matrix (PyTorch layout, y = x Wᵀ) packed as `ceil(n/NR)` panels of
/// `k × NR`, zero-padded.
///
/// Invariant (fields are private; `pack` and `Default` are the only constructors):
/// `data.len() == ceil(n / NR) · k · NR`, a product that does not overflow.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackedMatrix {
    n: usize,
    k: usize,
    data: Vec<f32>,
}

impl PackedMatrix {
    /// Pack columns `cols` of the row-major `[n, stride]` matrix `w`.
    pub fn pack(w: &[f32], n: usize, stride: usize, cols: std::ops::Range<usize>) -> Self {
        let k = cols.len();
        let panels = n.div_ceil(NR);
        let len = panels
            .checked_mul(k)
            .and_then(|v| v.checked_mul(NR))
            .unwrap_or_else(|| panic!("PackedMatrix::pack: {n} x {k} overflows usize"));
        let mut data = vec![0.0f32; len];
        for j in 0..n {
            let (p, jj) = (j / NR, j % NR);
            let row = &w[j * stride + cols.start..j * stride + cols.end];
            for (kk, v) in row.iter().enumerate() {
                data[(p * k + kk) * NR + jj] = *v;
            }
        }
        PackedMatrix { n, k, data }
    }

    /// Rows of several matrices stacked into one (outputs of `a` first), e.g. both directions
    /// of a GRU layer, so one product serves them.
    pub fn pack_stacked(parts: &[&[f32]], stride: usize, cols: std::ops::Range<usize>) -> Self {
        let all: Vec<f32> = parts.iter().flat_map(|p| p.iter().copied()).collect();
        let n = all.len() / stride.max(1);
        PackedMatrix::pack(&all, n, stride, cols)
    }

    pub fn rows(&self) -> usize {
        self.n
    }
    pub fn cols(&self) -> usize {
        self.k
    }
    /// Element `[j, kk]` of the original matrix.
    pub fn get(&self, j: usize, kk: usize) -> f32 {
        self.data[((j / NR) * self.k + kk) * NR + j % NR]
    }

    /// Panel `p` (output columns `p·NR .. p·NR + NR`): exactly `k × NR` floats, bounds-checked.
    #[inline(always)]
    fn panel(&self, p: usize) -> &[f32] {
        let len = self.k * NR;
        &self.data[p * len..(p + 1) * len]
    }
}

/// `y[r] = (accumulate ? y[r] : 0) + (bias + x[r] Wᵀ)` for `rows` rows; `x` rows start every
/// `xs` floats, `y` rows every `ys` floats.
///
/// Tiles of 4 rows share each weight load; rows left over (fewer than 4) use a single-row tile
/// that splits the inner dimension over four accumulator chains to hide FMA latency. Which
/// tile a row gets depends only on its index modulo 4 from the end of the call's rows, and
/// thread blocks are multiples of 4 rows, so every row's arithmetic is fixed.
///
/// Panics if `x`, `y` or `bias` is too short for `rows`, the strides and `w`'s shape.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    x: &[f32],
    xs: usize,
    rows: usize,
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    y: &mut [f32],
    ys: usize,
    accumulate: bool,
) {
    if rows == 0 || w.n == 0 {
        return;
    }
    // One clear message up front (the kernels' own slicing would also catch it, later and
    // less legibly). Checked arithmetic: a wrapped `(rows - 1) · stride` must not pass.
    let span = |stride: usize, width: usize| {
        (rows - 1)
            .checked_mul(stride)
            .and_then(|v| v.checked_add(width))
    };
    assert!(
        span(xs, w.k).is_some_and(|need| x.len() >= need),
        "gemm: x too short"
    );
    assert!(
        span(ys, w.n).is_some_and(|need| y.len() >= need),
        "gemm: y too short"
    );
    assert!(bias.is_none_or(|b| b.len() >= w.n), "gemm: bias too short");
    assert_eq!(w.data.len(), w.n.div_ceil(NR) * w.k * NR);
    match isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx512` only after detecting AVX-512F (and AVX2, FMA) at
        // run time, the only precondition of this safe `#[target_feature(enable = "avx512f")]`
        // function; it bounds-checks its own memory accesses.
        Isa::Avx512 => unsafe { x86::gemm_avx512(x, xs, rows, w, bias, y, ys, accumulate) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx2Fma` only after detecting AVX2 and FMA at run time, the
        // only precondition of this safe `#[target_feature(enable = "avx2,fma")]` function.
        Isa::Avx2Fma => unsafe { x86::gemm_avx2(x, xs, rows, w, bias, y, ys, accumulate) },
        #[cfg(target_arch = "aarch64")]
        // SAFETY: the only precondition of this safe `#[target_feature(enable = "neon")]`
        // function is NEON, which every aarch64 target enables (asserted at compile time in
        // `neon`); it bounds-checks its own memory accesses.
        Isa::Neon => unsafe { neon::gemm(x, xs, rows, w, bias, y, ys, accumulate) },
        _ => gemm_portable(x, xs, rows, w, bias, y, ys, accumulate),
    }
}

/// Write one tile row: `out[j] = (accumulate ? out[j] : 0) + (acc[j] + bias[c0 + j])`.
#[inline(always)]
fn write_row(acc: &[f32; NR], bias: Option<&[f32]>, c0: usize, out: &mut [f32], accumulate: bool) {
    for (j, o) in out.iter_mut().enumerate() {
        let v = acc[j] + bias.map_or(0.0, |b| b[c0 + j]);
        *o = if accumulate { *o + v } else { v };
    }
}

#[allow(clippy::too_many_arguments)]
fn gemm_portable(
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
    let full = rows - rows % MR;
    // Panels by index, not `chunks_exact(k * NR)`, which panics for k = 0 (the SIMD paths
    // then write just the bias; so does this one).
    for p in 0..w.n.div_ceil(NR) {
        let panel = w.panel(p);
        let c0 = p * NR;
        let width = NR.min(w.n - c0);
        for r in 0..rows {
            let xr = &x[r * xs..r * xs + k];
            let mut acc = [0.0f32; NR];
            if r < full {
                for (xv, wv) in xr.iter().zip(panel.chunks_exact(NR)) {
                    for j in 0..NR {
                        acc[j] += xv * wv[j];
                    }
                }
            } else {
                let mut chains = [[0.0f32; NR]; 4];
                for (kk, (xv, wv)) in xr.iter().zip(panel.chunks_exact(NR)).enumerate() {
                    for j in 0..NR {
                        chains[kk % 4][j] += xv * wv[j];
                    }
                }
                for j in 0..NR {
                    acc[j] = (chains[0][j] + chains[1][j]) + (chains[2][j] + chains[3][j]);
                }
            }
            write_row(
                &acc,
                bias,
                c0,
                &mut y[r * ys + c0..r * ys + c0 + width],
                accumulate,
            );
        }
    }
}

/// Rows `0..rows` of `x` (row stride `xs`), `k` floats each, lie inside `x`: `(rows − 1)·xs
/// + k ≤ x.len()`, computed without overflow. Once per call, so the tiles need no checks.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn assert_rows_fit(x: &[f32], xs: usize, rows: usize, k: usize) {
    let end = rows
        .checked_sub(1)
        .map(|last| last.checked_mul(xs).and_then(|v| v.checked_add(k)));
    // `None`: no rows, nothing is read.
    assert!(
        end.is_none_or(|end| end.is_some_and(|end| end <= x.len())),
        "gemm: x too short"
    );
}

#[cfg(target_arch = "aarch64")]
mod neon;

/// The portable kernels whatever [`isa()`] says: the reference the SIMD tiers are checked
/// against (same tiles and summation order, unfused multiply-adds).
pub mod reference {
    use super::PackedMatrix;

    /// [`gemm`](super::gemm) on the portable kernel.
    #[allow(clippy::too_many_arguments)]
    pub fn gemm(
        x: &[f32],
        xs: usize,
        rows: usize,
        w: &PackedMatrix,
        bias: Option<&[f32]>,
        y: &mut [f32],
        ys: usize,
        accumulate: bool,
    ) {
        super::gemm_portable(x, xs, rows, w, bias, y, ys, accumulate)
    }

    /// [`gru_gates`](super::gru_gates) on the portable gate math.
    #[allow(clippy::too_many_arguments)]
    pub fn gru_gates(
        gi: &[f32],
        gis: usize,
        gh: &[f32],
        ghs: usize,
        h: &mut [f32],
        hs: usize,
        rows: usize,
        hidden: usize,
    ) {
        super::gates_generic(gi, gis, gh, ghs, h, hs, rows, hidden)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! Explicit SIMD micro-kernels: safe `#[target_feature]` functions (calling one is `unsafe`
    //! only because the CPU must support the feature, which the dispatch in [`gemm`](super::gemm)
    //! checks). Their memory accesses do not rely on the caller:
    //! - `x`: [`assert_rows_fit`] checks at the top of each kernel that `(rows − 1)·xs + k ≤
    //!   x.len()` (no overflow); every row pointer is then `xp + q·xs` with `q < rows` (inside
    //!   `x` or one past its end) and every read `xp + q·xs + kk` with `kk < k` is inside `x`.
    //! - weights: `panel = w.panel(p)` is a bounds-checked slice of exactly `k·NR` floats; the
    //!   vector loads read `panel[kk·NR .. kk·NR + 16]` with `kk < k`.
    //! - stores go into local `[f32; NR]` arrays; `y` and `bias` are accessed only through
    //!   bounds-checked slices (`write_row`).
    use std::arch::x86_64::*;

    use super::{assert_rows_fit, write_row, PackedMatrix, MR, NR};

    const _: () = assert!(NR == 16, "one __m512 or two __m256 per panel row");

    /// The 16 lanes of `v`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn lanes512(v: __m512) -> [f32; NR] {
        let mut out = [0.0f32; NR];
        // SAFETY: `out` is 16 f32 = 64 bytes, exactly one unaligned 512-bit store.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), v) };
        out
    }

    /// The 8 lanes of `lo` then the 8 lanes of `hi`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn lanes256(lo: __m256, hi: __m256) -> [f32; NR] {
        let mut out = [0.0f32; NR];
        // SAFETY: `out` is 16 f32; the two unaligned 256-bit (8-float) stores cover lanes 0..8
        // and 8..16.
        unsafe {
            _mm256_storeu_ps(out.as_mut_ptr(), lo);
            _mm256_storeu_ps(out.as_mut_ptr().add(8), hi);
        }
        out
    }

    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn gemm_avx512(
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
            // Eight-row tiles (eight independent FMA chains), then a four-row tile: both sum
            // each element over k in the same order, so the split changes no bit.
            while r + 8 <= full {
                // SAFETY: `r + i < rows`, so `(r + i)·xs ≤ (rows − 1)·xs ≤ x.len()`
                // (`assert_rows_fit`): inside `x` or one past its end.
                let xr: [*const f32; 8] = std::array::from_fn(|i| unsafe { xp.add((r + i) * xs) });
                let mut a = [_mm512_setzero_ps(); 8];
                for kk in 0..k {
                    // SAFETY: `kk < k` and `panel.len() == k·NR`: the 16 floats from `kk·NR`
                    // are inside `panel`.
                    let wv = unsafe { _mm512_loadu_ps(wp.add(kk * NR)) };
                    for i in 0..8 {
                        // SAFETY: row `r + i < rows`, column `kk < k`: offset
                        // `(r + i)·xs + kk < (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
                        let xv = unsafe { *xr[i].add(kk) };
                        a[i] = _mm512_fmadd_ps(_mm512_set1_ps(xv), wv, a[i]);
                    }
                }
                for (i, v) in a.into_iter().enumerate() {
                    let o = (r + i) * ys + c0;
                    write_row(&lanes512(v), bias, c0, &mut y[o..o + width], accumulate);
                }
                r += 8;
            }
            while r < full {
                // SAFETY: `r + i < rows`, so `(r + i)·xs ≤ (rows − 1)·xs ≤ x.len()`
                // (`assert_rows_fit`): inside `x` or one past its end.
                let xr: [*const f32; MR] = std::array::from_fn(|i| unsafe { xp.add((r + i) * xs) });
                let mut a = [_mm512_setzero_ps(); MR];
                for kk in 0..k {
                    // SAFETY: `kk < k` and `panel.len() == k·NR`: the 16 floats from `kk·NR`
                    // are inside `panel`.
                    let wv = unsafe { _mm512_loadu_ps(wp.add(kk * NR)) };
                    for i in 0..MR {
                        // SAFETY: row `r + i < rows`, column `kk < k`: offset
                        // `(r + i)·xs + kk < (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
                        let xv = unsafe { *xr[i].add(kk) };
                        a[i] = _mm512_fmadd_ps(_mm512_set1_ps(xv), wv, a[i]);
                    }
                }
                for (i, v) in a.into_iter().enumerate() {
                    let o = (r + i) * ys + c0;
                    write_row(&lanes512(v), bias, c0, &mut y[o..o + width], accumulate);
                }
                r += MR;
            }
            while r < rows {
                // SAFETY: `r < rows`, so `r·xs ≤ (rows − 1)·xs ≤ x.len()` (`assert_rows_fit`).
                let x0 = unsafe { xp.add(r * xs) };
                let mut c = [_mm512_setzero_ps(); 4];
                for kk in 0..k {
                    // SAFETY: `kk < k` and `panel.len() == k·NR`: the 16 floats from `kk·NR`
                    // are inside `panel`; `r·xs + kk < (rows − 1)·xs + k ≤ x.len()`.
                    let (wv, xv) = unsafe { (_mm512_loadu_ps(wp.add(kk * NR)), *x0.add(kk)) };
                    c[kk % 4] = _mm512_fmadd_ps(_mm512_set1_ps(xv), wv, c[kk % 4]);
                }
                let a = _mm512_add_ps(_mm512_add_ps(c[0], c[1]), _mm512_add_ps(c[2], c[3]));
                let o = r * ys + c0;
                write_row(&lanes512(a), bias, c0, &mut y[o..o + width], accumulate);
                r += 1;
            }
        }
    }

    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn gemm_avx2(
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
                // SAFETY: `r + i < rows`, so `(r + i)·xs ≤ (rows − 1)·xs ≤ x.len()`
                // (`assert_rows_fit`): inside `x` or one past its end.
                let xr: [*const f32; MR] = std::array::from_fn(|i| unsafe { xp.add((r + i) * xs) });
                let mut lo = [_mm256_setzero_ps(); MR];
                let mut hi = [_mm256_setzero_ps(); MR];
                for kk in 0..k {
                    // SAFETY: `kk < k` and `panel.len() == k·NR`: the two 8-float loads cover
                    // `kk·NR .. kk·NR + 16`, inside `panel`.
                    let (wl, wh) = unsafe {
                        (
                            _mm256_loadu_ps(wp.add(kk * NR)),
                            _mm256_loadu_ps(wp.add(kk * NR + 8)),
                        )
                    };
                    for i in 0..MR {
                        // SAFETY: row `r + i < rows`, column `kk < k`: offset
                        // `(r + i)·xs + kk < (rows − 1)·xs + k ≤ x.len()` (`assert_rows_fit`).
                        let xv = unsafe { *xr[i].add(kk) };
                        let xv = _mm256_set1_ps(xv);
                        lo[i] = _mm256_fmadd_ps(xv, wl, lo[i]);
                        hi[i] = _mm256_fmadd_ps(xv, wh, hi[i]);
                    }
                }
                for i in 0..MR {
                    let o = (r + i) * ys + c0;
                    write_row(
                        &lanes256(lo[i], hi[i]),
                        bias,
                        c0,
                        &mut y[o..o + width],
                        accumulate,
                    );
                }
                r += MR;
            }
            while r < rows {
                // SAFETY: `r < rows`, so `r·xs ≤ (rows − 1)·xs ≤ x.len()` (`assert_rows_fit`).
                let x0 = unsafe { xp.add(r * xs) };
                let mut lo = [_mm256_setzero_ps(); 4];
                let mut hi = [_mm256_setzero_ps(); 4];
                for kk in 0..k {
                    // SAFETY: `kk < k` and `panel.len() == k·NR`: the two 8-float loads cover
                    // `kk·NR .. kk·NR + 16`, inside `panel`; `r·xs + kk < (rows − 1)·xs + k ≤
                    // x.len()` (`assert_rows_fit`).
                    let (xv, wl, wh) = unsafe {
                        (
                            *x0.add(kk),
                            _mm256_loadu_ps(wp.add(kk * NR)),
                            _mm256_loadu_ps(wp.add(kk * NR + 8)),
                        )
                    };
                    let xv = _mm256_set1_ps(xv);
                    lo[kk % 4] = _mm256_fmadd_ps(xv, wl, lo[kk % 4]);
                    hi[kk % 4] = _mm256_fmadd_ps(xv, wh, hi[kk % 4]);
                }
                let l = _mm256_add_ps(_mm256_add_ps(lo[0], lo[1]), _mm256_add_ps(lo[2], lo[3]));
                let h = _mm256_add_ps(_mm256_add_ps(hi[0], hi[1]), _mm256_add_ps(hi[2], hi[3]));
                let o = r * ys + c0;
                write_row(&lanes256(l, h), bias, c0, &mut y[o..o + width], accumulate);
                r += 1;
            }
        }
    }
}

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

/// The GRU update for `rows` rows: `gi` rows (stride `gis`) hold `W_i x + b_i` for gates
/// (r, z, n), `gh` rows (stride `ghs`) hold `W_h h + b_h`, `h` rows (stride `hs`) are updated
/// in place; `hidden` units per row.
#[allow(clippy::too_many_arguments)]
pub fn gru_gates(
    gi: &[f32],
    gis: usize,
    gh: &[f32],
    ghs: usize,
    h: &mut [f32],
    hs: usize,
    rows: usize,
    hidden: usize,
) {
    match isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx512` only after detecting AVX-512F, AVX2 and FMA at run
        // time, the only precondition of this safe `#[target_feature]` function (all of its
        // accesses are bounds-checked slice indexing).
        Isa::Avx512 => unsafe { gates_avx512(gi, gis, gh, ghs, h, hs, rows, hidden) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx2Fma` only after detecting AVX2 and FMA at run time, the
        // only precondition of this safe `#[target_feature]` function (all of its accesses are
        // bounds-checked slice indexing).
        Isa::Avx2Fma => unsafe { gates_avx2(gi, gis, gh, ghs, h, hs, rows, hidden) },
        #[cfg(target_arch = "aarch64")]
        // SAFETY: NEON, the only precondition of this safe `#[target_feature]` function, is
        // enabled for every aarch64 target (asserted at compile time in `neon`); its accesses
        // are bounds-checked slices.
        Isa::Neon => unsafe { neon::gates(gi, gis, gh, ghs, h, hs, rows, hidden) },
        _ => gates_generic(gi, gis, gh, ghs, h, hs, rows, hidden),
    }
}

/// [`gates_generic`] compiled for AVX2+FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn gates_avx2(
    gi: &[f32],
    gis: usize,
    gh: &[f32],
    ghs: usize,
    h: &mut [f32],
    hs: usize,
    rows: usize,
    hidden: usize,
) {
    gates_generic(gi, gis, gh, ghs, h, hs, rows, hidden)
}

/// [`gates_generic`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn gates_avx512(
    gi: &[f32],
    gis: usize,
    gh: &[f32],
    ghs: usize,
    h: &mut [f32],
    hs: usize,
    rows: usize,
    hidden: usize,
) {
    gates_generic(gi, gis, gh, ghs, h, hs, rows, hidden)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gates_generic(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_math_is_accurate() {
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for i in -20000..=20000 {
            let x = i as f32 * 0.002;
            let e = fast_exp(x) as f64;
            let want = (x as f64).exp();
            worst.0 = worst.0.max(((e - want) / want).abs());
            worst.1 = worst.1.max((fast_tanh(x) as f64 - (x as f64).tanh()).abs());
            worst.2 = worst
                .2
                .max((fast_sigmoid(x) as f64 - 1.0 / (1.0 + (-(x as f64)).exp())).abs());
        }
        assert!(worst.0 < 4e-7, "exp rel {}", worst.0);
        assert!(worst.1 < 3e-7, "tanh abs {}", worst.1);
        assert!(worst.2 < 2e-7, "sigmoid abs {}", worst.2);
        assert_eq!(fast_exp(-1000.0), fast_exp(-87.0));
        assert!(fast_exp(1000.0).is_finite());
    }

    type GemmFn = fn(&[f32], usize, usize, &PackedMatrix, Option<&[f32]>, &mut [f32], usize, bool);

    #[cfg(target_arch = "x86_64")]
    #[allow(clippy::too_many_arguments)]
    fn avx2(
        x: &[f32],
        xs: usize,
        rows: usize,
        w: &PackedMatrix,
        bias: Option<&[f32]>,
        y: &mut [f32],
        ys: usize,
        accumulate: bool,
    ) {
        assert!(matches!(isa(), Isa::Avx2Fma | Isa::Avx512));
        // SAFETY: asserted just above: `isa()` returned a tier for which AVX2 and FMA were
        // detected at run time.
        unsafe { x86::gemm_avx2(x, xs, rows, w, bias, y, ys, accumulate) }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(clippy::too_many_arguments)]
    fn avx512(
        x: &[f32],
        xs: usize,
        rows: usize,
        w: &PackedMatrix,
        bias: Option<&[f32]>,
        y: &mut [f32],
        ys: usize,
        accumulate: bool,
    ) {
        assert_eq!(isa(), Isa::Avx512);
        // SAFETY: asserted just above: `isa()` returned `Avx512`, so AVX-512F was detected at
        // run time.
        unsafe { x86::gemm_avx512(x, xs, rows, w, bias, y, ys, accumulate) }
    }

    /// Every kernel this CPU can run, by name: the dispatcher picks one per process, so the
    /// tests call each directly to cover all of them (and every `unsafe` block) in one run.
    fn kernels() -> Vec<(&'static str, GemmFn)> {
        let mut all: Vec<(&'static str, GemmFn)> =
            vec![("dispatch", gemm), ("portable", gemm_portable)];
        #[cfg(target_arch = "x86_64")]
        {
            if matches!(isa(), Isa::Avx2Fma | Isa::Avx512) {
                all.push(("avx2", avx2));
            }
            if isa() == Isa::Avx512 {
                all.push(("avx512", avx512));
            }
        }
        #[cfg(target_arch = "aarch64")]
        all.push(("neon", neon_gemm));
        let _ = &mut all;
        all
    }

    #[cfg(target_arch = "aarch64")]
    #[allow(clippy::too_many_arguments)]
    fn neon_gemm(
        x: &[f32],
        xs: usize,
        rows: usize,
        w: &PackedMatrix,
        bias: Option<&[f32]>,
        y: &mut [f32],
        ys: usize,
        accumulate: bool,
    ) {
        // SAFETY: NEON is enabled for every aarch64 target (asserted at compile time in `neon`).
        unsafe { neon::gemm(x, xs, rows, w, bias, y, ys, accumulate) }
    }

    /// On aarch64 the dispatcher picks NEON unless told `MFP_ISA=portable`.
    #[test]
    fn dispatch_picks_the_architecture_kernels() {
        let forced = std::env::var("MFP_ISA").is_ok_and(|v| v == "portable");
        #[cfg(target_arch = "aarch64")]
        assert_eq!(isa(), if forced { Isa::Portable } else { Isa::Neon });
        #[cfg(target_arch = "x86_64")]
        assert!(forced || isa() != Isa::Neon);
    }

    /// The NEON gate math evaluates the portable operation sequence lane-wise: bitwise equal.
    #[cfg(target_arch = "aarch64")]
    #[test]
    fn neon_gates_equal_the_portable_ones_bitwise() {
        let (rows, hidden) = (3, 23);
        let gi: Vec<f32> = (0..rows * 3 * hidden)
            .map(|i| (i as f32 * 0.37).sin() * 12.0)
            .collect();
        let gh: Vec<f32> = (0..rows * 3 * hidden)
            .map(|i| (i as f32 * 0.13).cos() * 9.0)
            .collect();
        let h0: Vec<f32> = (0..rows * hidden).map(|i| (i as f32 * 0.7).sin()).collect();
        let (mut a, mut b) = (h0.clone(), h0);
        // SAFETY: NEON is enabled for every aarch64 target (asserted at compile time in `neon`).
        unsafe {
            neon::gates(
                &gi,
                3 * hidden,
                &gh,
                3 * hidden,
                &mut a,
                hidden,
                rows,
                hidden,
            )
        };
        gates_generic(
            &gi,
            3 * hidden,
            &gh,
            3 * hidden,
            &mut b,
            hidden,
            rows,
            hidden,
        );
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
    }

    #[test]
    fn gemm_matches_the_naive_product_for_awkward_shapes() {
        for (name, kernel) in kernels() {
            for (rows, n, k) in [
                (1, 1, 1),
                (3, 17, 5),
                (9, 33, 130),
                (4, 16, 16),
                (13, 5, 1024),
                (21, 40, 3),
                (6, 18, 0),
            ] {
                let w: Vec<f32> = (0..n * (k + 3))
                    .map(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0)
                    .collect();
                // Exactly as long as `gemm` requires: the last row ends at the last float.
                let x: Vec<f32> = (0..(rows - 1) * (k + 2) + k)
                    .map(|i| ((i * 104_729) % 97) as f32 / 40.0 - 1.2)
                    .collect();
                let b: Vec<f32> = (0..n).map(|j| j as f32 * 0.1).collect();
                let p = PackedMatrix::pack(&w, n, k + 3, 1..k + 1);
                let mut y = vec![1.0f32; rows * (n + 1)];
                kernel(&x, k + 2, rows, &p, Some(&b), &mut y, n + 1, true);
                for r in 0..rows {
                    for j in 0..n {
                        let want: f64 = 1.0
                            + b[j] as f64
                            + (0..k)
                                .map(|kk| {
                                    x[r * (k + 2) + kk] as f64 * w[j * (k + 3) + 1 + kk] as f64
                                })
                                .sum::<f64>();
                        let got = y[r * (n + 1) + j] as f64;
                        assert!(
                            (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                            "{name} {rows}x{n}x{k} [{r},{j}]: {got} vs {want}"
                        );
                    }
                    assert_eq!(y[r * (n + 1) + n], 1.0, "{name}: padding column untouched");
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "gemm: x too short")]
    fn a_stride_whose_span_overflows_is_rejected() {
        let p = PackedMatrix::pack(&[1.0; 4], 2, 2, 0..2);
        let mut y = [0.0; 4];
        // (rows - 1) · xs + k wraps to 1 in release builds: must not pass as "x long enough".
        gemm(&[1.0; 2], usize::MAX, 2, &p, None, &mut y, 2, false);
    }

    #[test]
    fn gru_gates_match_the_exact_formula() {
        let (rows, hidden) = (5, 19);
        let gi: Vec<f32> = (0..rows * 3 * hidden)
            .map(|i| (i as f32 * 0.31).sin() * 3.0)
            .collect();
        let gh: Vec<f32> = (0..rows * 3 * hidden)
            .map(|i| (i as f32 * 0.17).cos() * 3.0)
            .collect();
        let h0: Vec<f32> = (0..rows * hidden)
            .map(|i| (i as f32 * 0.05).sin())
            .collect();
        let mut h = h0.clone();
        gru_gates(
            &gi,
            3 * hidden,
            &gh,
            3 * hidden,
            &mut h,
            hidden,
            rows,
            hidden,
        );
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        for r in 0..rows {
            for j in 0..hidden {
                let g = |a: &[f32], gate: usize| a[r * 3 * hidden + gate * hidden + j] as f64;
                let rg = sig(g(&gi, 0) + g(&gh, 0));
                let zg = sig(g(&gi, 1) + g(&gh, 1));
                let ng = (g(&gi, 2) + rg * g(&gh, 2)).tanh();
                let want = (1.0 - zg) * ng + zg * h0[r * hidden + j] as f64;
                let got = h[r * hidden + j] as f64;
                assert!((got - want).abs() < 1e-5, "[{r},{j}]: {got} vs {want}");
            }
        }
    }

    /// What thread blocks do: splitting rows at a multiple of 4 changes no bit.
    #[test]
    fn row_blocks_do_not_change_any_bit() {
        let (n, k) = (40, 77);
        let w: Vec<f32> = (0..n * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let x: Vec<f32> = (0..11 * k).map(|i| (i as f32 * 0.11).cos()).collect();
        let p = PackedMatrix::pack(&w, n, k, 0..k);
        for (name, kernel) in kernels() {
            let mut all = vec![0.0; 11 * n];
            kernel(&x, k, 11, &p, None, &mut all, n, false);
            let mut split = vec![0.0; 11 * n];
            kernel(&x, k, 8, &p, None, &mut split, n, false);
            kernel(&x[8 * k..], k, 3, &p, None, &mut split[8 * n..], n, false);
            assert_eq!(all, split, "{name}");
        }
    }
}
