//! The per-agent raster crop of the context network (`use_context`): the image type a scene
//! carries, and the spatial sizes a crop of `height × width` takes through the network's stages
//! (see [`crate::context`]). Kept apart from the network so that configs and scenes, which
//! only need sizes and images, do not depend on it.

use crate::error::{MfpError, Result};
use crate::nn::conv::conv_out;

/// Width of the context feature appended to the encoding.
pub const CONTEXT_FEATURES: usize = 64;
/// Channels of a context image (R, G, B).
pub const CONTEXT_CHANNELS: usize = 3;
/// Channels of every convolution's output.
pub const CONTEXT_CONV_CHANNELS: usize = 16;
/// Kernel side of every convolution.
pub(crate) const KERNEL: usize = 3;
/// Stride of every convolution.
pub(crate) const STRIDE: usize = 2;
/// Max-pool window and stride, (rows, columns).
pub(crate) const POOL: (usize, usize) = (4, 2);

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
