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
use crate::nn::conv::{max_pool, Conv2d};
use crate::nn::Linear;
use crate::vars::VarBuilder;
use crate::workspace::{zeroed, ContextTask, Workspace};

pub use crate::crop::{
    ContextImage, ContextShape, CONTEXT_CHANNELS, CONTEXT_CONV_CHANNELS, CONTEXT_FEATURES,
};
use crate::crop::{KERNEL, POOL, STRIDE};
pub use crate::workspace::ContextScratch;

/// Reference names of the context convolutions, in order.
const CONVS: [&str; 3] = ["context_conv", "context_conv2", "context_conv3"];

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
    /// The reference's `context_conv`, `context_conv2`, `context_conv3` and `context_fc` for
    /// crops of `shape` (`None`: only recorded).
    pub fn build(vb: &mut VarBuilder<'_>, shape: ContextShape) -> Result<Option<Self>> {
        let ch = CONTEXT_CONV_CHANNELS;
        let mut convs = Vec::with_capacity(CONVS.len());
        for (i, name) in CONVS.iter().enumerate() {
            let inc = if i == 0 { CONTEXT_CHANNELS } else { ch };
            let mut vb = vb.pp(name);
            let w = vb.tensor("weight", &[ch, inc, KERNEL, KERNEL])?;
            let b = vb.tensor("bias", &[ch])?;
            convs.push(w.zip(b));
        }
        let mut fc = vb.pp("context_fc");
        let w = fc.tensor("weight", &[CONTEXT_FEATURES, shape.flat_size()])?;
        let b = fc.tensor("bias", &[CONTEXT_FEATURES])?;
        let convs: Option<Vec<_>> = convs.into_iter().collect();
        match (convs.map(<[_; 3]>::try_from), w.zip(b)) {
            (Some(Ok(convs)), Some(fc)) => ContextParams::new(shape, convs, fc).map(Some),
            _ => Ok(None),
        }
    }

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
