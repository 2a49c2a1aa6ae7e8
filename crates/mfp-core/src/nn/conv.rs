//! `Conv2d` (stride, no padding) and `MaxPool2d` (stride = kernel, floor) over channel-last
//! (`[H, W, C]`) images, PyTorch semantics.
//!
//! A convolution is im2col + the packed matrix kernel: every output pixel's receptive field is
//! copied into one row `(ky, kx, c)` of a column buffer, and one product with the weight
//! (PyTorch's `[out, in, kh, kw]`, permuted to `[out, kh, kw, in]` at load time) gives all output
//! channels of all pixels, channel-last again. Buffers are the caller's, so nothing allocates once
//! they have grown.
//!
//! ```
//! use mfp_core::nn::conv::Conv2d;
//! // One 2x2 kernel summing a 1-channel 3x3 image's windows, stride 1.
//! let conv = Conv2d::new(&[1.0; 4], vec![0.5], 1, 1, 2, 2, 1).unwrap();
//! let img: Vec<f32> = (0..9).map(|v| v as f32).collect();
//! let (mut col, mut out) = (Vec::new(), Vec::new());
//! assert_eq!(conv.forward(&img, 3, 3, &mut col, &mut out), (2, 2));
//! assert_eq!(out, [8.5, 12.5, 20.5, 24.5]);
//! ```

use mfp_kernels::{gemm, PackedMatrix};

use crate::error::{MfpError, Result};

/// Output length of a valid (unpadded) window of `k` with stride `s` over `n` inputs; 0 when the
/// window does not fit.
pub fn conv_out(n: usize, k: usize, s: usize) -> usize {
    if n < k || s == 0 {
        0
    } else {
        (n - k) / s + 1
    }
}

#[derive(Debug, Clone)]
pub struct Conv2d {
    in_ch: usize,
    out_ch: usize,
    kh: usize,
    kw: usize,
    stride: usize,
    weight: PackedMatrix,
    bias: Vec<f32>,
}

impl Conv2d {
    /// `weight` in PyTorch's `[out_ch, in_ch, kh, kw]` layout (row-major), `bias` `[out_ch]`.
    pub fn new(
        weight: &[f32],
        bias: Vec<f32>,
        in_ch: usize,
        out_ch: usize,
        kh: usize,
        kw: usize,
        stride: usize,
    ) -> Result<Self> {
        let k = in_ch * kh * kw;
        if weight.len() != out_ch * k || bias.len() != out_ch || stride == 0 || k == 0 {
            return Err(MfpError::Shape {
                name: "conv2d".into(),
                expected: vec![out_ch, in_ch, kh, kw],
                found: vec![bias.len(), weight.len() / out_ch.max(1)],
            });
        }
        // [out, c, ky, kx] → [out, ky, kx, c], the order of an im2col row of a channel-last image.
        let mut perm = vec![0.0f32; weight.len()];
        for o in 0..out_ch {
            for c in 0..in_ch {
                for ky in 0..kh {
                    for kx in 0..kw {
                        perm[o * k + (ky * kw + kx) * in_ch + c] =
                            weight[((o * in_ch + c) * kh + ky) * kw + kx];
                    }
                }
            }
        }
        Ok(Conv2d {
            in_ch,
            out_ch,
            kh,
            kw,
            stride,
            weight: PackedMatrix::pack(&perm, out_ch, k, 0..k),
            bias,
        })
    }

    /// For [`Model::with_weight_precision`](crate::Model::with_weight_precision).
    pub(crate) fn packed_mut(&mut self) -> &mut PackedMatrix {
        &mut self.weight
    }
    pub fn in_channels(&self) -> usize {
        self.in_ch
    }
    pub fn out_channels(&self) -> usize {
        self.out_ch
    }

    /// Output size for an `h × w` input.
    pub fn out_size(&self, h: usize, w: usize) -> (usize, usize) {
        (
            conv_out(h, self.kh, self.stride),
            conv_out(w, self.kw, self.stride),
        )
    }

    /// Convolve the channel-last image `x` (`[h, w, in_ch]`) into `out` (`[oh, ow, out_ch]`,
    /// resized), using `col` as the im2col buffer. Returns `(oh, ow)`.
    pub fn forward(
        &self,
        x: &[f32],
        h: usize,
        w: usize,
        col: &mut Vec<f32>,
        out: &mut Vec<f32>,
    ) -> (usize, usize) {
        let (oh, ow) = self.out_size(h, w);
        let (c, s, kw) = (self.in_ch, self.stride, self.kw);
        assert!(x.len() >= h * w * c, "conv2d: input too short");
        let k = c * self.kh * kw;
        let rows = oh * ow;
        col.clear();
        col.resize(rows * k, 0.0);
        for oy in 0..oh {
            for ox in 0..ow {
                let dst = &mut col[(oy * ow + ox) * k..(oy * ow + ox + 1) * k];
                for ky in 0..self.kh {
                    // The kernel row's kw·c inputs are contiguous in a channel-last image.
                    let src = ((oy * s + ky) * w + ox * s) * c;
                    dst[ky * kw * c..(ky + 1) * kw * c].copy_from_slice(&x[src..src + kw * c]);
                }
            }
        }
        out.clear();
        out.resize(rows * self.out_ch, 0.0);
        gemm(
            col,
            k,
            rows,
            &self.weight,
            Some(&self.bias),
            out,
            self.out_ch,
            false,
        );
        (oh, ow)
    }
}

/// `MaxPool2d(kernel_size = (kh, kw))` (stride = kernel, no padding, floor) of the channel-last
/// image `x` (`[h, w, c]`) into `out` (`[h / kh, w / kw, c]`, resized). Returns the output size.
pub fn max_pool(
    x: &[f32],
    h: usize,
    w: usize,
    c: usize,
    kh: usize,
    kw: usize,
    out: &mut Vec<f32>,
) -> (usize, usize) {
    let (oh, ow) = (conv_out(h, kh, kh), conv_out(w, kw, kw));
    out.clear();
    out.resize(oh * ow * c, f32::NEG_INFINITY);
    for oy in 0..oh {
        for ox in 0..ow {
            let dst = &mut out[(oy * ow + ox) * c..(oy * ow + ox + 1) * c];
            for ky in 0..kh {
                for kx in 0..kw {
                    let src = ((oy * kh + ky) * w + ox * kw + kx) * c;
                    for (d, v) in dst.iter_mut().zip(&x[src..src + c]) {
                        // NaN propagates, as in PyTorch.
                        if *v > *d || v.is_nan() {
                            *d = *v;
                        }
                    }
                }
            }
        }
    }
    (oh, ow)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct convolution of a channel-first image, straight from the definition.
    fn naive(
        x: &[f32],
        (c, h, w): (usize, usize, usize),
        wt: &[f32],
        b: &[f32],
        (o, k, s): (usize, usize, usize),
    ) -> Vec<f32> {
        let (oh, ow) = (conv_out(h, k, s), conv_out(w, k, s));
        let mut y = vec![0.0; o * oh * ow];
        for oc in 0..o {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut acc = b[oc] as f64;
                    for ic in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                acc += wt[((oc * c + ic) * k + ky) * k + kx] as f64
                                    * x[(ic * h + oy * s + ky) * w + ox * s + kx] as f64;
                            }
                        }
                    }
                    y[(oc * oh + oy) * ow + ox] = acc as f32;
                }
            }
        }
        y
    }

    #[test]
    fn im2col_matches_the_definition() {
        let (c, h, w, o, k, s) = (3, 11, 8, 5, 3, 2);
        let x: Vec<f32> = (0..c * h * w)
            .map(|i| ((i * 37) % 19) as f32 - 9.0)
            .collect();
        let wt: Vec<f32> = (0..o * c * k * k)
            .map(|i| ((i * 13) % 7) as f32 * 0.25 - 0.7)
            .collect();
        let b: Vec<f32> = (0..o).map(|i| i as f32 * 0.1).collect();
        let want = naive(&x, (c, h, w), &wt, &b, (o, k, s));
        // channel-first → channel-last
        let mut hwc = vec![0.0; x.len()];
        for ic in 0..c {
            for p in 0..h * w {
                hwc[p * c + ic] = x[ic * h * w + p];
            }
        }
        let conv = Conv2d::new(&wt, b, c, o, k, k, s).unwrap();
        let (mut col, mut out) = (Vec::new(), Vec::new());
        let (oh, ow) = conv.forward(&hwc, h, w, &mut col, &mut out);
        assert_eq!((oh, ow), (5, 3));
        for oc in 0..o {
            for p in 0..oh * ow {
                let d = (out[p * o + oc] - want[oc * oh * ow + p]).abs();
                assert!(d < 1e-4, "{oc} {p}: {d}");
            }
        }
    }

    #[test]
    fn max_pool_floors_and_takes_maxima() {
        // 5x3 image, 1 channel, pool (4, 2) → 1x1 over rows 0..4, cols 0..2.
        let x: Vec<f32> = (0..15).map(|v| v as f32).collect();
        let mut out = Vec::new();
        assert_eq!(max_pool(&x, 5, 3, 1, 4, 2, &mut out), (1, 1));
        assert_eq!(out, [10.0]);
        assert_eq!(conv_out(2, 3, 2), 0);
    }

    #[test]
    fn bad_shapes_are_refused() {
        assert!(Conv2d::new(&[0.0; 5], vec![0.0], 1, 1, 2, 2, 1).is_err());
        assert!(Conv2d::new(&[0.0; 4], vec![0.0], 1, 1, 2, 2, 0).is_err());
    }
}
