//! The raster-context encoder of the reference (`use_context`): per agent a 3-channel crop
//! `[3, H, W]` (raw 0..255 values) through
//! `relu(conv 3→16 k3 s2)` → `conv 16→16 k3 s2` → `MaxPool (4, 2)` → `relu(conv 16→16 k3 s2)` →
//! flatten (PyTorch's channel-major order) → `Linear(16·h·w → 64)`. The 64-vector is appended to
//! `enc = [nbr_atten_enc; hist_enc]` before the mode head and the decoders.
//!
//! For the reference's 660 × 60 NGSIM crops: 660 × 60 → 329 × 29 → 164 × 14 → 41 × 7 → 20 × 3,
//! so the linear layer takes 16 · 20 · 3 = 960 inputs.

use crate::error::{MfpError, Result};
use crate::nn::activation::relu_inplace;
use crate::nn::conv::{conv_out, max_pool, Conv2d};
use crate::nn::Linear;
use crate::workspace::{zeroed, Workspace};

/// Width of the context feature appended to the encoding.
pub const CONTEXT_FEATURES: usize = 64;
/// Channels of a context image (R, G, B).
pub const CONTEXT_CHANNELS: usize = 3;
/// Channels of every convolution's output.
pub const CONTEXT_CONV_CHANNELS: usize = 16;
const KERNEL: usize = 3;
const STRIDE: usize = 2;
const POOL: (usize, usize) = (4, 2);

/// Spatial sizes after each stage for an `height × width` crop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContextShape {
    pub input: (usize, usize),
    pub conv1: (usize, usize),
    pub conv2: (usize, usize),
    pub pool: (usize, usize),
    pub conv3: (usize, usize),
}

impl ContextShape {
    /// The stage sizes, or `None` when the crop is too small for some stage.
    pub fn of(height: usize, width: usize) -> Option<Self> {
        let conv =
            |(h, w): (usize, usize)| (conv_out(h, KERNEL, STRIDE), conv_out(w, KERNEL, STRIDE));
        let conv1 = conv((height, width));
        let conv2 = conv(conv1);
        let pool = (
            conv_out(conv2.0, POOL.0, POOL.0),
            conv_out(conv2.1, POOL.1, POOL.1),
        );
        let conv3 = conv(pool);
        (conv3.0 > 0 && conv3.1 > 0).then_some(ContextShape {
            input: (height, width),
            conv1,
            conv2,
            pool,
            conv3,
        })
    }

    /// Inputs of the linear layer, `16 · h · w` of the last convolution.
    pub fn flat_size(&self) -> usize {
        CONTEXT_CONV_CHANNELS * self.conv3.0 * self.conv3.1
    }
}

/// One agent's context image: `[3, height, width]`, channel-first (R, G, B planes), f32 in the
/// value range the model was trained with (the reference: raw 0..255).
#[derive(Debug, Clone, PartialEq)]
pub struct ContextImage {
    pub height: usize,
    pub width: usize,
    pub data: Vec<f32>,
}

impl ContextImage {
    /// Channel-first f32 data; the length must be `3 · height · width`.
    pub fn new(height: usize, width: usize, data: Vec<f32>) -> Result<Self> {
        if data.len() != CONTEXT_CHANNELS * height * width {
            return Err(MfpError::argument(
                "context",
                format!(
                    "{} values for a 3 x {height} x {width} image (needs {})",
                    data.len(),
                    CONTEXT_CHANNELS * height * width
                ),
            ));
        }
        Ok(ContextImage {
            height,
            width,
            data,
        })
    }

    /// From interleaved 8-bit RGB (`[height, width, 3]`, as PNG decoders give), values kept as
    /// 0..255.
    pub fn from_rgb8(height: usize, width: usize, rgb: &[u8]) -> Result<Self> {
        let plane = height * width;
        if rgb.len() != CONTEXT_CHANNELS * plane {
            return Err(MfpError::argument(
                "context",
                format!("{} bytes for a {height} x {width} RGB image", rgb.len()),
            ));
        }
        let mut data = vec![0.0f32; CONTEXT_CHANNELS * plane];
        for (p, px) in rgb.chunks_exact(3).enumerate() {
            for c in 0..CONTEXT_CHANNELS {
                data[c * plane + p] = px[c] as f32;
            }
        }
        ContextImage::new(height, width, data)
    }
}

/// The loaded context network (weights permuted for channel-last im2col at load time).
#[derive(Debug, Clone)]
pub struct ContextParams {
    pub shape: ContextShape,
    pub conv1: Conv2d,
    pub conv2: Conv2d,
    pub conv3: Conv2d,
    /// `context_fc` with its input columns permuted from channel-major `(c, y, x)` to the
    /// channel-last `(y, x, c)` order our last convolution writes.
    pub fc: Linear,
}

impl ContextParams {
    /// `convs`: PyTorch `(weight [16, in, 3, 3], bias [16])` of `context_conv`, `context_conv2`,
    /// `context_conv3`; `fc`: `context_fc` `(weight [64, flat], bias [64])`.
    pub fn new(
        shape: ContextShape,
        convs: [(Vec<f32>, Vec<f32>); 3],
        fc: (Vec<f32>, Vec<f32>),
    ) -> Result<Self> {
        let [(w1, b1), (w2, b2), (w3, b3)] = convs;
        let ch = CONTEXT_CONV_CHANNELS;
        let conv1 = Conv2d::new(&w1, b1, CONTEXT_CHANNELS, ch, KERNEL, KERNEL, STRIDE)?;
        let conv2 = Conv2d::new(&w2, b2, ch, ch, KERNEL, KERNEL, STRIDE)?;
        let conv3 = Conv2d::new(&w3, b3, ch, ch, KERNEL, KERNEL, STRIDE)?;
        let flat = shape.flat_size();
        let (h, w) = shape.conv3;
        let (fw, fb) = fc;
        if fw.len() != CONTEXT_FEATURES * flat {
            return Err(MfpError::Shape {
                name: "context_fc.weight".into(),
                expected: vec![CONTEXT_FEATURES, flat],
                found: vec![fw.len() / flat.max(1)],
            });
        }
        let mut perm = vec![0.0f32; fw.len()];
        for o in 0..CONTEXT_FEATURES {
            for c in 0..ch {
                for p in 0..h * w {
                    perm[o * flat + p * ch + c] = fw[o * flat + c * h * w + p];
                }
            }
        }
        Ok(ContextParams {
            shape,
            conv1,
            conv2,
            conv3,
            fc: Linear::new(perm, fb, flat, CONTEXT_FEATURES)?,
        })
    }

    /// The 64-d feature of one image into `out`, with `scratch` as working memory.
    pub fn encode(&self, img: &ContextImage, s: &mut ContextScratch, out: &mut [f32]) {
        let (h, w) = self.shape.input;
        debug_assert_eq!((img.height, img.width), (h, w));
        let plane = h * w;
        zeroed(&mut s.a, plane * CONTEXT_CHANNELS);
        for c in 0..CONTEXT_CHANNELS {
            for (p, v) in img.data[c * plane..(c + 1) * plane].iter().enumerate() {
                s.a[p * CONTEXT_CHANNELS + c] = *v;
            }
        }
        let (h1, w1) = self.conv1.forward(&s.a, h, w, &mut s.col, &mut s.b);
        relu_inplace(&mut s.b);
        let (h2, w2) = self.conv2.forward(&s.b, h1, w1, &mut s.col, &mut s.a);
        let (h3, w3) = max_pool(
            &s.a,
            h2,
            w2,
            CONTEXT_CONV_CHANNELS,
            POOL.0,
            POOL.1,
            &mut s.b,
        );
        self.conv3.forward(&s.b, h3, w3, &mut s.col, &mut s.a);
        relu_inplace(&mut s.a);
        self.fc.forward(&s.a, 1, out);
    }
}

/// A block of agents whose context features one thread computes, with its own working memory.
#[derive(Debug, Default)]
pub(crate) struct ContextTask {
    row0: usize,
    rows: usize,
    scratch: ContextScratch,
    /// `rows × 64`.
    out: Vec<f32>,
}

/// `ws.context_enc` (`[N, 64]`) of the scene's images: agents split into one block per thread
/// (each agent's arithmetic is the same whatever the split, so results do not depend on it).
pub(crate) fn encode_contexts(p: &ContextParams, images: &[ContextImage], ws: &mut Workspace) {
    let rows = images.len();
    zeroed(&mut ws.context_enc, rows * CONTEXT_FEATURES);
    if rows == 0 {
        return;
    }
    let blocks = ws.threads().clamp(1, rows);
    let per = rows.div_ceil(blocks);
    let tasks = &mut ws.context_tasks;
    let mut n = 0;
    let mut r0 = 0;
    while r0 < rows {
        if tasks.len() <= n {
            tasks.push(ContextTask::default());
        }
        let t = &mut tasks[n];
        (t.row0, t.rows) = (r0, per.min(rows - r0));
        zeroed(&mut t.out, t.rows * CONTEXT_FEATURES);
        r0 += t.rows;
        n += 1;
    }
    tasks.truncate(n);
    let threads = &ws.threads;
    threads.install(|| {
        threads.for_each(tasks, |t| {
            for i in 0..t.rows {
                let out = &mut t.out[i * CONTEXT_FEATURES..(i + 1) * CONTEXT_FEATURES];
                p.encode(&images[t.row0 + i], &mut t.scratch, out);
            }
        })
    });
    for t in tasks.iter() {
        ws.context_enc[t.row0 * CONTEXT_FEATURES..(t.row0 + t.rows) * CONTEXT_FEATURES]
            .copy_from_slice(&t.out);
    }
}

/// Working memory of [`ContextParams::encode`], reused across calls.
#[derive(Debug, Default)]
pub struct ContextScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    col: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_crop_flattens_to_960() {
        let s = ContextShape::of(660, 60).unwrap();
        assert_eq!(s.conv1, (329, 29));
        assert_eq!(s.conv2, (164, 14));
        assert_eq!(s.pool, (41, 7));
        assert_eq!(s.conv3, (20, 3));
        assert_eq!(s.flat_size(), 16 * 20 * 3);
        assert!(ContextShape::of(20, 60).is_none());
        assert!(ContextShape::of(660, 20).is_none());
        assert!(ContextShape::of(51, 27).is_some());
        assert!(ContextShape::of(50, 27).is_none() && ContextShape::of(51, 26).is_none());
    }

    #[test]
    fn rgb8_is_split_into_planes() {
        let img = ContextImage::from_rgb8(1, 2, &[1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(img.data, [1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert!(ContextImage::new(2, 2, vec![0.0; 11]).is_err());
    }
}
