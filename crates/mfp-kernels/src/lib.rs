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
//! - The GEMM body (`tile`, one generic source for every instruction set) checks its own
//!   bounds: once per call that every row of `x` fits (overflow-checked), once per weight panel
//!   by slicing exactly `k × NR` values; the raw reads and vector loads in the tiles stay inside
//!   those, and stores go to local arrays or bounds-checked slices. No access depends on a
//!   check made by another function.
//!
//! Why our own kernel: the shapes are skinny (rows = agents, 1..a few hundred; inner dimension
//! 10..1024) and called thousands of times per prediction, so per-call packing of the weights
//! (what `matrixmultiply` and `gemm` do, allocating a packing buffer on every call) costs more
//! than the product itself and breaks the no-allocation rule. Weights are packed once at load
//! time into panels of [`NR`] output columns (f32, or opt-in 16-bit storage: [`Precision`]);
//! register tiles of several rows × one or two panels walk the inner dimension. One generic
//! GEMM body (`tile`) is instantiated for the portable baseline and, through
//! `#[target_feature]` entry points chosen at run time, for AVX2+FMA and AVX-512 (`x86`) and
//! NEON (`neon`, which also writes the exp/tanh/sigmoid lanes out in intrinsics). Rows are
//! blocked to the detected L2 size ([`cache`]).
//!
//! Determinism: every output element is accumulated over the inner dimension in the same order
//! whatever the number of rows or how rows are split between threads, so results are bitwise
//! identical for any thread count on a given machine.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::sync::OnceLock;

pub mod cache;
pub mod clock;
mod math;
#[cfg(target_arch = "aarch64")]
mod neon;
mod packed;
mod tile;
#[cfg(target_arch = "x86_64")]
mod x86;

#[cfg(test)]
mod tests;

pub use cache::{block_rows, cache_sizes, CacheSizes};
pub use math::{fast_exp, fast_sigmoid, fast_tanh};
pub use packed::{Bf16, PackedMatrix, Precision, PrecisionError, F16};

use tile::Args;

/// Output columns per packed panel.
pub const NR: usize = 16;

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
/// Soundness invariant the dispatch relies on: `Avx512` only if AVX-512F, AVX2, FMA and F16C
/// were detected at run time, `Avx2Fma` only if AVX2, FMA and F16C were (F16C widens f16
/// weights; every AVX2 CPU has it). An override can only lower the choice (`avx2` is honoured
/// only when detection found at least AVX2+FMA; `avx512` or anything else means "what was
/// detected").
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
    let avx2_fma = is_x86_feature_detected!("avx2")
        && is_x86_feature_detected!("fma")
        && is_x86_feature_detected!("f16c");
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

/// `y[r] = (accumulate ? y[r] : 0) + (bias + x[r] Wᵀ)` for `rows` rows; `x` rows start every
/// `xs` floats, `y` rows every `ys` floats. `w` may store f32 or 16-bit weights; the
/// arithmetic is f32 either way.
///
/// Tiles of several rows share each weight load; rows left over (fewer than 4) use a
/// single-row tile that splits the inner dimension over four accumulator chains to hide FMA
/// latency. Which tile a row gets depends only on its index modulo 4 from the end of the
/// call's rows, and thread blocks are multiples of 4 rows, so every row's arithmetic is fixed.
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
    let Some(a) = checked_args(x, xs, rows, w, bias, y, ys, accumulate) else {
        return;
    };
    match isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx512` only after detecting AVX-512F, AVX2, FMA and F16C
        // at run time, the only precondition of this safe `#[target_feature]` function; it
        // bounds-checks its own memory accesses.
        Isa::Avx512 => unsafe { x86::gemm_avx512(a, y) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx2Fma` only after detecting AVX2, FMA and F16C at run
        // time, the only precondition of this safe `#[target_feature]` function.
        Isa::Avx2Fma => unsafe { x86::gemm_avx2(a, y) },
        #[cfg(target_arch = "aarch64")]
        // SAFETY: the only precondition of this safe `#[target_feature(enable = "neon")]`
        // function is NEON, which every aarch64 target enables (asserted at compile time in
        // `neon`); it bounds-checks its own memory accesses.
        Isa::Neon => unsafe { neon::gemm(a, y) },
        _ => tile::gemm_portable(a, y),
    }
}

/// The up-front checks of [`gemm`] (one clear message each; the kernels' own slicing would
/// also catch them, later and less legibly), and the row block for `w`'s inner dimension.
/// `None`: nothing to compute.
#[allow(clippy::too_many_arguments)]
fn checked_args<'a>(
    x: &'a [f32],
    xs: usize,
    rows: usize,
    w: &'a PackedMatrix,
    bias: Option<&'a [f32]>,
    y: &[f32],
    ys: usize,
    accumulate: bool,
) -> Option<Args<'a>> {
    if rows == 0 || w.rows() == 0 {
        return None;
    }
    // Checked arithmetic: a wrapped `(rows - 1) · stride` must not pass.
    let span = |stride: usize, width: usize| {
        (rows - 1)
            .checked_mul(stride)
            .and_then(|v| v.checked_add(width))
    };
    assert!(
        span(xs, w.cols()).is_some_and(|need| x.len() >= need),
        "gemm: x too short"
    );
    assert!(
        span(ys, w.rows()).is_some_and(|need| y.len() >= need),
        "gemm: y too short"
    );
    assert!(
        bias.is_none_or(|b| b.len() >= w.rows()),
        "gemm: bias too short"
    );
    w.check_len();
    Some(Args {
        x,
        xs,
        rows,
        w,
        bias,
        ys,
        accumulate,
        block: block_rows(w.cols()),
    })
}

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
        if let Some(a) = super::checked_args(x, xs, rows, w, bias, y, ys, accumulate) {
            super::tile::gemm_portable(a, y)
        }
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
        super::math::gates_generic(super::math::Gates {
            gi,
            gis,
            gh,
            ghs,
            h,
            hs,
            rows,
            hidden,
        })
    }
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
    let g = math::Gates {
        gi,
        gis,
        gh,
        ghs,
        h,
        hs,
        rows,
        hidden,
    };
    match isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx512` only after detecting AVX-512F, AVX2 and FMA at run
        // time, the only precondition of this safe `#[target_feature]` function (all of its
        // accesses are bounds-checked slice indexing).
        Isa::Avx512 => unsafe { x86::gates_avx512(g) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `isa()` returns `Avx2Fma` only after detecting AVX2 and FMA at run time, the
        // only precondition of this safe `#[target_feature]` function (all of its accesses are
        // bounds-checked slice indexing).
        Isa::Avx2Fma => unsafe { x86::gates_avx2(g) },
        #[cfg(target_arch = "aarch64")]
        // SAFETY: NEON, the only precondition of this safe `#[target_feature]` function, is
        // enabled for every aarch64 target (asserted at compile time in `neon`); its accesses
        // are bounds-checked slices.
        Isa::Neon => unsafe { neon::gates(g) },
        _ => math::gates_generic(g),
    }
}
