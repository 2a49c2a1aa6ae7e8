//! Weights packed once at load time into panels of [`NR`] output columns, stored as f32 (the
//! default) or, opt-in, as 16-bit floats ([`Precision`]) that the kernels widen to f32 on load:
//! half the bytes streamed per product, the arithmetic still f32.

use crate::NR;

/// How a [`PackedMatrix`] stores its weights. The products always accumulate in f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// 32-bit floats: the weights exactly as loaded (the default).
    #[default]
    F32,
    /// IEEE binary16 (10-bit mantissa, |w| ≤ 65504): relative rounding error ≤ 2⁻¹¹.
    F16,
    /// bfloat16 (7-bit mantissa, f32's range): relative rounding error ≤ 2⁻⁸.
    Bf16,
}

impl Precision {
    /// Relative error bound of rounding one normal weight to this storage (unit roundoff).
    pub fn unit_roundoff(self) -> f32 {
        match self {
            Precision::F32 => 0.0,
            Precision::F16 => 1.0 / 2048.0,
            Precision::Bf16 => 1.0 / 256.0,
        }
    }

    /// Absolute error bound for weights below the normal range (f16 subnormals are spaced
    /// 2⁻²⁴; bf16 shares f32's exponent range, so its subnormals are f32's).
    pub fn subnormal_step(self) -> f32 {
        match self {
            Precision::F16 => 1.0 / 16_777_216.0,
            _ => 0.0,
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    /// `f32`, `f16` or `bf16` (any case).
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "f32" => Ok(Precision::F32),
            "f16" => Ok(Precision::F16),
            "bf16" => Ok(Precision::Bf16),
            _ => Err(format!("weight precision `{s}`: expected f32, f16 or bf16")),
        }
    }
}

/// A weight that cannot be stored in the requested precision.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("weight [{row}, {col}] = {value} does not fit {precision:?} (|w| ≤ 65504 for F16)")]
pub struct PrecisionError {
    pub row: usize,
    pub col: usize,
    pub value: f32,
    pub precision: Precision,
}

/// One binary16 weight, as its bits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(transparent)]
pub struct F16(pub u16);

/// One bfloat16 weight, as its bits (the high half of an f32).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(transparent)]
pub struct Bf16(pub u16);

impl F16 {
    /// Round to nearest, ties to even; `None` if the rounded value overflows to infinity.
    pub fn from_f32(v: f32) -> Option<Self> {
        let b = v.to_bits();
        let sign = ((b >> 16) & 0x8000) as u16;
        let mag = b & 0x7fff_ffff;
        if mag > 0x7f80_0000 {
            return Some(F16(sign | 0x7e00)); // NaN stays NaN
        }
        if mag >= 0x3880_0000 {
            // Normal in f16 (≥ 2⁻¹⁴): rebias the exponent, round the 13 dropped bits.
            let r = mag - 0x3800_0000; // exponent bias 127 → 15
            let rounded = r + 0x0fff + ((r >> 13) & 1);
            let h = rounded >> 13;
            return (h < 0x7c00).then_some(F16(sign | h as u16));
        }
        // Subnormal or zero: value / 2⁻²⁴ rounded to an integer, ties to even. Exact in f32:
        // |v| < 2⁻¹⁴, so the quotient is < 1024 and the rounding adds at most 2²³.
        let q = f32::from_bits(mag) * 16_777_216.0;
        const ROUND: f32 = 8_388_608.0; // 2²³: adding it rounds to an integer, ties to even
        let h = ((q + ROUND) - ROUND) as u16;
        Some(F16(sign | h))
    }

    pub fn to_f32(self) -> f32 {
        let h = self.0 as u32;
        let sign = (h & 0x8000) << 16;
        let exp = (h >> 10) & 0x1f;
        let man = h & 0x3ff;
        let mag = match exp {
            // Subnormal (or zero): man · 2⁻²⁴, exact in f32.
            0 => (man as f32 * (1.0 / 16_777_216.0)).to_bits(),
            31 => 0x7f80_0000 | (man << 13),
            _ => ((exp + 112) << 23) | (man << 13),
        };
        f32::from_bits(sign | mag)
    }
}

impl Bf16 {
    /// Round to nearest, ties to even (never overflows a finite f32 to a non-finite value
    /// except within half an ulp of f32::MAX, which rounds to infinity as IEEE says).
    pub fn from_f32(v: f32) -> Self {
        let b = v.to_bits();
        if v.is_nan() {
            return Bf16(((b >> 16) | 0x40) as u16);
        }
        Bf16((b.wrapping_add(0x7fff + ((b >> 16) & 1)) >> 16) as u16)
    }

    pub fn to_f32(self) -> f32 {
        f32::from_bits((self.0 as u32) << 16)
    }
}

/// The packed values, in one of the precisions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Store {
    F32(Vec<f32>),
    F16(Vec<F16>),
    Bf16(Vec<Bf16>),
}

impl Default for Store {
    fn default() -> Self {
        Store::F32(Vec::new())
    }
}

impl Store {
    fn len(&self) -> usize {
        match self {
            Store::F32(v) => v.len(),
            Store::F16(v) => v.len(),
            Store::Bf16(v) => v.len(),
        }
    }

    fn get(&self, i: usize) -> f32 {
        match self {
            Store::F32(v) => v[i],
            Store::F16(v) => v[i].to_f32(),
            Store::Bf16(v) => v[i].to_f32(),
        }
    }
}

/// A `[n, k]` weight matrix (PyTorch layout, y = x Wᵀ) packed as `ceil(n/NR)` panels of
/// `k × NR`, zero-padded.
///
/// Invariant (fields are private; `pack`, `with_precision` and `Default` are the only
/// constructors): the store holds `ceil(n / NR) · k · NR` values, a product that does not
/// overflow.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackedMatrix {
    pub(crate) n: usize,
    pub(crate) k: usize,
    pub(crate) data: Store,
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
        PackedMatrix {
            n,
            k,
            data: Store::F32(data),
        }
    }

    /// Rows of several matrices stacked into one (outputs of `a` first), e.g. both directions
    /// of a GRU layer, so one product serves them.
    pub fn pack_stacked(parts: &[&[f32]], stride: usize, cols: std::ops::Range<usize>) -> Self {
        let all: Vec<f32> = parts.iter().flat_map(|p| p.iter().copied()).collect();
        let n = all.len() / stride.max(1);
        PackedMatrix::pack(&all, n, stride, cols)
    }

    /// The same matrix stored in `precision`, each weight rounded to nearest (ties to even)
    /// from its current value; f32 widens exactly. Fails on an f16 overflow, naming the weight.
    pub fn with_precision(&self, precision: Precision) -> Result<Self, PrecisionError> {
        let len = self.data.len();
        let value = |i: usize| self.data.get(i);
        let data = match precision {
            Precision::F32 => Store::F32((0..len).map(value).collect()),
            Precision::Bf16 => Store::Bf16((0..len).map(|i| Bf16::from_f32(value(i))).collect()),
            Precision::F16 => Store::F16(
                (0..len)
                    .map(|i| {
                        F16::from_f32(value(i)).ok_or_else(|| {
                            let (panel, kk, jj) = (i / (self.k * NR), (i / NR) % self.k, i % NR);
                            PrecisionError {
                                row: panel * NR + jj,
                                col: kk,
                                value: value(i),
                                precision,
                            }
                        })
                    })
                    .collect::<Result<_, _>>()?,
            ),
        };
        Ok(PackedMatrix {
            n: self.n,
            k: self.k,
            data,
        })
    }

    /// How the weights are stored.
    pub fn precision(&self) -> Precision {
        match self.data {
            Store::F32(_) => Precision::F32,
            Store::F16(_) => Precision::F16,
            Store::Bf16(_) => Precision::Bf16,
        }
    }

    /// Bytes of packed weights (what one product streams).
    pub fn bytes(&self) -> usize {
        match &self.data {
            Store::F32(v) => 4 * v.len(),
            Store::F16(v) => 2 * v.len(),
            Store::Bf16(v) => 2 * v.len(),
        }
    }

    pub fn rows(&self) -> usize {
        self.n
    }
    pub fn cols(&self) -> usize {
        self.k
    }
    /// Element `[j, kk]` of the original matrix (as stored, widened to f32).
    pub fn get(&self, j: usize, kk: usize) -> f32 {
        self.data.get(((j / NR) * self.k + kk) * NR + j % NR)
    }

    /// `ceil(n / NR) · k · NR`, the store's length by the invariant.
    pub(crate) fn check_len(&self) {
        assert_eq!(self.data.len(), self.n.div_ceil(NR) * self.k * NR);
    }
}

/// Panel `p` of a store (output columns `p·NR .. p·NR + NR`): exactly `k × NR` values,
/// bounds-checked.
#[inline(always)]
pub(crate) fn panel<T>(data: &[T], k: usize, p: usize) -> &[T] {
    let len = k * NR;
    &data[p * len..(p + 1) * len]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_round_trips_every_half_and_rounds_to_nearest_even() {
        for h in 0..=u16::MAX {
            let v = F16(h).to_f32();
            if v.is_nan() {
                assert!(F16::from_f32(v).unwrap().to_f32().is_nan());
                continue;
            }
            if v.is_infinite() {
                assert_eq!(F16::from_f32(v), None);
                continue;
            }
            assert_eq!(F16::from_f32(v), Some(F16(h)), "{h:#06x} = {v}");
        }
        // Halfway cases between neighbours go to the even one; just above goes up.
        let one = F16::from_f32(1.0).unwrap().0;
        let half_ulp = 1.0 / 2048.0;
        assert_eq!(F16::from_f32(1.0 + half_ulp).unwrap().0, one);
        assert_eq!(F16::from_f32(1.0 + 3.0 * half_ulp).unwrap().0, one + 2);
        assert_eq!(F16::from_f32(1.0 + half_ulp * 1.01).unwrap().0, one + 1);
        assert_eq!(F16::from_f32(65504.0).map(F16::to_f32), Some(65504.0));
        assert_eq!(F16::from_f32(65520.0), None);
        // Subnormals: spacing 2⁻²⁴; half of the smallest rounds to zero (even).
        assert_eq!(F16::from_f32(2f32.powi(-24)).unwrap().0, 1);
        assert_eq!(F16::from_f32(2f32.powi(-25)).unwrap().0, 0);
        assert_eq!(F16::from_f32(1.5 * 2f32.powi(-24)).unwrap().0, 2);
    }

    #[test]
    fn f16_error_is_within_its_bound_on_a_sweep() {
        for i in 0..200_000i32 {
            let v = ((i as f32) * 0.7373).sin() * 10f32.powi(i % 12 - 8);
            let r = F16::from_f32(v).unwrap().to_f32();
            let bound = Precision::F16.unit_roundoff() * v.abs() + Precision::F16.subnormal_step();
            assert!((r - v).abs() <= bound, "{v} -> {r}");
        }
    }

    #[test]
    fn bf16_is_the_rounded_high_half() {
        assert_eq!(Bf16::from_f32(1.0).to_f32(), 1.0);
        // 1 + 2⁻⁸ is halfway between 1 and 1 + 2⁻⁷: ties to even (1).
        assert_eq!(Bf16::from_f32(1.0 + 1.0 / 256.0).to_f32(), 1.0);
        assert_eq!(
            Bf16::from_f32(1.0 + 3.0 / 256.0).to_f32(),
            1.0 + 4.0 / 256.0
        );
        for i in 0..200_000i32 {
            let v = ((i as f32) * 0.7373).sin() * 10f32.powi(i % 12 - 8);
            let r = Bf16::from_f32(v).to_f32();
            assert!(
                (r - v).abs() <= Precision::Bf16.unit_roundoff() * v.abs(),
                "{v} -> {r}"
            );
        }
        assert!(Bf16::from_f32(f32::NAN).to_f32().is_nan());
    }

    #[test]
    fn precision_round_trip_keeps_shape_and_rounds_each_weight() {
        let w: Vec<f32> = (0..37 * 11)
            .map(|i| (i as f32 * 0.37).sin() * 3.0)
            .collect();
        let p = PackedMatrix::pack(&w, 37, 11, 0..11);
        for prec in [Precision::F16, Precision::Bf16] {
            let h = p.with_precision(prec).unwrap();
            assert_eq!((h.rows(), h.cols(), h.precision()), (37, 11, prec));
            assert_eq!(2 * h.bytes(), p.bytes());
            let back = h.with_precision(Precision::F32).unwrap();
            for j in 0..37 {
                for kk in 0..11 {
                    let (a, b) = (p.get(j, kk), back.get(j, kk));
                    assert!((a - b).abs() <= prec.unit_roundoff() * a.abs());
                    assert_eq!(h.get(j, kk), b);
                }
            }
            // Widening back and rounding again changes nothing.
            assert_eq!(back.with_precision(prec).unwrap(), h);
        }
        assert_eq!(p.with_precision(Precision::F32).unwrap(), p);
        assert_eq!("BF16".parse::<Precision>(), Ok(Precision::Bf16));
        assert_eq!("f16".parse::<Precision>(), Ok(Precision::F16));
        assert!("f8".parse::<Precision>().is_err());
        let big = PackedMatrix::pack(&[1.0, 7.0e4], 2, 1, 0..1);
        let err = big.with_precision(Precision::F16).unwrap_err();
        assert_eq!((err.row, err.col, err.value), (1, 0, 7.0e4));
    }
}
