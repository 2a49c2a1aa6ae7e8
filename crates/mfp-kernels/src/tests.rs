//! The kernel family's tests, run against every instantiation this CPU can execute (the
//! dispatcher picks one per process, so each is also called directly).

use crate::tile::{self, Args};
use crate::*;

/// An instantiation's entry.
type Entry = fn(Args<'_>, &mut [f32]);
/// One instantiation: name, entry, whether it fuses multiply-adds.
type Instantiation = (&'static str, Entry, bool);
/// A kernel in `gemm`'s signature.
type GemmDyn<'a> =
    dyn Fn(&[f32], usize, usize, &PackedMatrix, Option<&[f32]>, &mut [f32], usize, bool) + 'a;

type GemmFn = fn(&[f32], usize, usize, &PackedMatrix, Option<&[f32]>, &mut [f32], usize, bool);

/// Run instantiation `f` with an explicit row block (the public entry derives it from L2).
#[allow(clippy::too_many_arguments)]
fn with_block(
    f: Entry,
    block: usize,
    x: &[f32],
    xs: usize,
    rows: usize,
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    y: &mut [f32],
    ys: usize,
    accumulate: bool,
) {
    if let Some(mut a) = checked_args(x, xs, rows, w, bias, y, ys, accumulate) {
        a.block = block;
        f(a, y)
    }
}

/// Every GEMM instantiation this CPU can run, by name, with its row block (`0`: the detected
/// one), and whether it fuses multiply-adds.
fn instantiations() -> Vec<Instantiation> {
    let mut all: Vec<Instantiation> = vec![("portable", tile::gemm_portable, false)];
    #[cfg(target_arch = "x86_64")]
    {
        fn avx2(a: Args<'_>, y: &mut [f32]) {
            assert!(matches!(isa(), Isa::Avx2Fma | Isa::Avx512));
            // SAFETY: asserted just above: `isa()` returned a tier for which AVX2, FMA and
            // F16C were detected at run time.
            unsafe { crate::x86::gemm_avx2(a, y) }
        }
        fn avx512(a: Args<'_>, y: &mut [f32]) {
            assert_eq!(isa(), Isa::Avx512);
            // SAFETY: asserted just above: `isa()` returned `Avx512`, so AVX-512F (and AVX2,
            // FMA, F16C) were detected at run time.
            unsafe { crate::x86::gemm_avx512(a, y) }
        }
        if matches!(isa(), Isa::Avx2Fma | Isa::Avx512) {
            all.push(("avx2", avx2, true));
        }
        if isa() == Isa::Avx512 {
            all.push(("avx512", avx512, true));
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        fn neon(a: Args<'_>, y: &mut [f32]) {
            // SAFETY: NEON is enabled for every aarch64 target (asserted at compile time in
            // `neon`).
            unsafe { crate::neon::gemm(a, y) }
        }
        all.push(("neon", neon, true));
    }
    all
}

/// The public entry and every instantiation at a small and the detected row block, in the
/// classic `gemm` signature: what the shape tests run.
type BoxedGemm = Box<GemmDyn<'static>>;

/// Instantiation `f` in `gemm`'s signature with row block `block` (`0`: the detected one).
fn at_block(f: Entry, block: usize) -> BoxedGemm {
    Box::new(
        move |x: &[f32], xs, rows, w: &PackedMatrix, b: Option<&[f32]>, y: &mut [f32], ys, acc| {
            let block = if block == 0 {
                block_rows(w.cols())
            } else {
                block
            };
            with_block(f, block, x, xs, rows, w, b, y, ys, acc)
        },
    )
}

fn kernels() -> Vec<(String, BoxedGemm)> {
    let mut all: Vec<(String, BoxedGemm)> = vec![("dispatch".into(), Box::new(gemm as GemmFn))];
    for (name, f, _) in instantiations() {
        for block in [8, 0] {
            all.push((format!("{name} block {block}"), at_block(f, block)));
        }
    }
    all
}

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
        crate::neon::gates(crate::math::Gates {
            gi: &gi,
            gis: 3 * hidden,
            gh: &gh,
            ghs: 3 * hidden,
            h: &mut a,
            hs: hidden,
            rows,
            hidden,
        })
    };
    crate::math::gates_generic(crate::math::Gates {
        gi: &gi,
        gis: 3 * hidden,
        gh: &gh,
        ghs: 3 * hidden,
        h: &mut b,
        hs: hidden,
        rows,
        hidden,
    });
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
                            .map(|kk| x[r * (k + 2) + kk] as f64 * w[j * (k + 3) + 1 + kk] as f64)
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

/// The grid of shapes the bit-identity checks run: rows around every tile boundary, panel
/// counts odd and even, padded last panels, `k` from 0 to 1024, strided or not, bias and
/// accumulate.
fn shapes() -> impl Iterator<Item = (usize, usize, usize, usize)> {
    let rows = [
        1usize, 2, 3, 4, 5, 7, 8, 9, 12, 13, 16, 17, 23, 24, 31, 32, 33, 40, 64, 77, 128,
    ];
    let nk = [
        (1usize, 1usize),
        (5, 3),
        (16, 16),
        (17, 10),
        (31, 33),
        (32, 64),
        (33, 128),
        (48, 130),
        (64, 256),
        (100, 7),
        (384, 128),
        (80, 1024),
        (15, 0),
    ];
    rows.into_iter().flat_map(move |r| {
        nk.into_iter()
            .flat_map(move |(n, k)| (0..2).map(move |v| (r, n, k, v)))
    })
}

/// One case of [`shapes`]: weights `[n, k + 1]` packed from column 1, `x`, bias, initial `y`.
fn case(
    rows: usize,
    n: usize,
    k: usize,
    variant: usize,
) -> (PackedMatrix, Vec<f32>, Vec<f32>, Vec<f32>) {
    let w: Vec<f32> = (0..n * (k + 1))
        .map(|i| ((i as f32) * 0.618_034 + (n * k) as f32).sin() * 0.7)
        .collect();
    let xs = k + variant;
    let ys = n + 2 * variant;
    let x: Vec<f32> = (0..rows * xs + k)
        .map(|i| ((i as f32) * 0.414_213_5 + rows as f32).cos() * 1.3)
        .collect();
    let b: Vec<f32> = (0..n).map(|j| (j as f32 * 0.1).sin()).collect();
    let y: Vec<f32> = (0..rows * ys + n)
        .map(|i| (i as f32 * 0.03).sin())
        .collect();
    (PackedMatrix::pack(&w, n, k + 1, 1..k + 1), x, b, y)
}

/// FNV-1a over the bits of every output of `kernel` on [`shapes`].
fn digest(kernel: &GemmDyn) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for (rows, n, k, v) in shapes() {
        let (p, x, b, mut y) = case(rows, n, k, v);
        let bias = (v == 0).then_some(&b[..]);
        kernel(&x, k + v, rows, &p, bias, &mut y, n + 2 * v, v == 1);
        for byte in y.iter().flat_map(|f| f.to_bits().to_le_bytes()) {
            hash ^= byte as u64;
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    hash
}

/// The digests of the kernels as they were before the family refactor (AVX2, AVX-512 and
/// NEON fuse multiply-adds and agree bitwise; the portable tier rounds products separately).
const DIGEST_FUSED: u64 = 0xc856_85b6_bb3d_4f87;
const DIGEST_PORTABLE: u64 = 0x7bc7_2d57_bc32_93f7;

#[test]
fn every_instantiation_reproduces_the_previous_kernels_bits() {
    for (name, f, fused) in instantiations() {
        for block in [8, 16, 64, 0] {
            let want = if fused { DIGEST_FUSED } else { DIGEST_PORTABLE };
            let got = digest(&*at_block(f, block));
            assert_eq!(got, want, "{name}, row block {block}: {got:#018x}");
        }
    }
    let want = if isa() == Isa::Portable {
        DIGEST_PORTABLE
    } else {
        DIGEST_FUSED
    };
    assert_eq!(digest(&gemm), want, "dispatch ({:?})", isa());
    assert_eq!(digest(&reference::gemm), DIGEST_PORTABLE, "reference");
}

/// The summation order written out as scalar code: one chain over `k` from zero, or, for the
/// last `rows % 4` rows, four chains by `kk mod 4` summed `(c0 + c1) + (c2 + c3)`.
#[allow(clippy::too_many_arguments)]
fn chain_model(
    fused: bool,
    x: &[f32],
    xs: usize,
    rows: usize,
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    y: &mut [f32],
    ys: usize,
    accumulate: bool,
) {
    let step = |acc: f32, a: f32, b: f32| {
        if fused {
            a.mul_add(b, acc)
        } else {
            acc + a * b
        }
    };
    for r in 0..rows {
        for j in 0..w.rows() {
            let xr = &x[r * xs..];
            let sum = if r < rows - rows % 4 {
                (0..w.cols()).fold(0.0, |acc, kk| step(acc, xr[kk], w.get(j, kk)))
            } else {
                let mut c = [0.0f32; 4];
                for kk in 0..w.cols() {
                    c[kk % 4] = step(c[kk % 4], xr[kk], w.get(j, kk));
                }
                (c[0] + c[1]) + (c[2] + c[3])
            };
            let v = sum + bias.map_or(0.0, |b| b[j]);
            let o = &mut y[r * ys + j];
            *o = if accumulate { *o + v } else { v };
        }
    }
}

/// Each instantiation, in every precision, equals the scalar model of its summation order
/// bit for bit (16-bit weights widen exactly, so the model reads them through `get`).
#[test]
fn every_instantiation_follows_the_summation_order_bitwise_in_every_precision() {
    for (name, f, fused) in instantiations() {
        for (rows, n, k, v) in shapes().filter(|s| s.0 % 3 != 2 && s.2 <= 256) {
            let (p, x, b, y0) = case(rows, n, k, v);
            for prec in [Precision::F32, Precision::F16, Precision::Bf16] {
                let p = p.with_precision(prec).unwrap();
                let bias = (v == 0).then_some(&b[..]);
                let (mut got, mut want) = (y0.clone(), y0.clone());
                with_block(
                    f,
                    16,
                    &x,
                    k + v,
                    rows,
                    &p,
                    bias,
                    &mut got,
                    n + 2 * v,
                    v == 1,
                );
                chain_model(
                    fused,
                    &x,
                    k + v,
                    rows,
                    &p,
                    bias,
                    &mut want,
                    n + 2 * v,
                    v == 1,
                );
                let bits = |y: &[f32]| y.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert!(
                    bits(&got) == bits(&want),
                    "{name} {prec:?} {rows}x{n}x{k}/{v}"
                );
            }
        }
    }
}

/// 16-bit weights against f32 ones, within the bound derived from the rounding of each
/// weight: |Δy| ≤ Σₖ |x|·(u·|w| + s) from the weights (u the storage's unit roundoff, s its
/// subnormal spacing), plus twice the f32 accumulation error γₖ·Σₖ |x·w| (γₖ = k·2⁻²⁴ / (1 −
/// k·2⁻²⁴)) of the two products. And not equal: the storage really is 16-bit.
#[test]
fn reduced_precision_products_stay_within_the_rounding_bound() {
    let (rows, n, k) = (13, 70, 300);
    let w: Vec<f32> = (0..n * k)
        .map(|i| ((i as f32) * 0.377).sin() * 10f32.powi((i % 7) as i32 - 5))
        .collect();
    let x: Vec<f32> = (0..rows * k)
        .map(|i| (i as f32 * 0.123).cos() * 2.0)
        .collect();
    let p = PackedMatrix::pack(&w, n, k, 0..k);
    let mut exact = vec![0.0f32; rows * n];
    gemm(&x, k, rows, &p, None, &mut exact, n, false);
    for prec in [Precision::F16, Precision::Bf16] {
        let h = p.with_precision(prec).unwrap();
        let mut got = vec![0.0f32; rows * n];
        gemm(&x, k, rows, &h, None, &mut got, n, false);
        let eps = k as f64 * 2f64.powi(-24);
        let gamma = eps / (1.0 - eps);
        let mut differs = false;
        for r in 0..rows {
            for j in 0..n {
                let (mut store, mut mag) = (0.0f64, 0.0f64);
                for kk in 0..k {
                    let (xv, wv) = (x[r * k + kk].abs() as f64, w[j * k + kk].abs() as f64);
                    store += xv * (prec.unit_roundoff() as f64 * wv + prec.subnormal_step() as f64);
                    mag += xv * wv;
                }
                let bound = store + 2.0 * gamma * (mag + store);
                let d = (got[r * n + j] as f64 - exact[r * n + j] as f64).abs();
                assert!(d <= bound, "{prec:?} [{r},{j}]: |Δ| {d:e} > {bound:e}");
                differs |= d > 0.0;
            }
        }
        assert!(differs, "{prec:?}: no output changed");
    }
}
