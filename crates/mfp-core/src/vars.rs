//! One declaration of the model's named tensors, many uses: every layer's constructor asks a
//! [`VarBuilder`] for its tensors by their PyTorch `state_dict` names (scoped by
//! [`pp`](VarBuilder::pp), so `vb.pp("enc_lstm").tensor("bias_ih_l0", …)` is
//! `enc_lstm.bias_ih_l0`), and the builder's [`Source`] decides what that means:
//!
//! - [`TensorStore`](crate::store::TensorStore): read the tensor from a safetensors file
//!   (shape- and finiteness-checked) — loading a model;
//! - [`Layout`]: only note the name and shape — the layout list and the parameter count, without
//!   allocating the weights (a valid config may ask for 10¹¹ of them);
//! - `RandomSource` (feature `random-model`): seeded uniform values — random models.
//!
//! A constructor returns `Ok(None)` when its source only records, so the same code path that
//! builds a layer also lists it. The idea is candle-nn's `VarBuilder`; the code is ours.
//!
//! ```
//! use mfp_core::vars::{Layout, VarBuilder};
//! use mfp_core::nn::Linear;
//! let mut layout = Layout::default();
//! let built = Linear::build(&mut VarBuilder::new(&mut layout).pp("op_modes"), 4, 3).unwrap();
//! assert!(built.is_none());
//! assert_eq!(layout.names(), ["op_modes.weight", "op_modes.bias"]);
//! assert_eq!(layout.parameter_count(), 15);
//! ```

use crate::error::Result;

/// What a declared tensor is: a trained parameter of the reference module (counted by
/// `sum(p.numel() for p in module.parameters())`), or a tensor our file carries beside them
/// (`y_mean`, which the reference keeps outside its `state_dict`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Parameter,
    Extra,
}

/// How a random source fills a tensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Uniform in ±1/√fan, fan being the product of the trailing dimensions of a matrix (its
    /// fan-in) or the length of a vector (PyTorch's default scale, as our random models always
    /// had it).
    FanIn,
    /// Uniform in ±bound.
    Uniform(f32),
}

/// One declared tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorSpec<'a> {
    /// The full `state_dict` name.
    pub name: &'a str,
    pub shape: &'a [usize],
    pub kind: Kind,
    pub init: Init,
}

/// Where the values of declared tensors come from.
pub trait Source {
    /// The values of `spec` (exactly `spec.shape` elements, row-major), or `None` when this
    /// source only records the declaration.
    fn tensor(&mut self, spec: &TensorSpec<'_>) -> Result<Option<Vec<f32>>>;
}

/// A [`Source`] with a name prefix: what a layer's constructor is given.
pub struct VarBuilder<'a> {
    source: &'a mut dyn Source,
    prefix: String,
}

impl<'a> VarBuilder<'a> {
    pub fn new(source: &'a mut dyn Source) -> Self {
        VarBuilder {
            source,
            prefix: String::new(),
        }
    }

    /// The builder one level down: names get `name.` in front (PyTorch's submodule naming).
    pub fn pp(&mut self, name: impl std::fmt::Display) -> VarBuilder<'_> {
        VarBuilder {
            prefix: self.full(&name.to_string()),
            source: &mut *self.source,
        }
    }

    fn full(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        }
    }

    /// A parameter tensor `name` of `shape`, PyTorch's default initialisation.
    pub fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Option<Vec<f32>>> {
        self.declare(name, shape, Kind::Parameter, Init::FanIn)
    }

    /// A tensor with everything said: its kind and its random initialisation.
    pub fn declare(
        &mut self,
        name: &str,
        shape: &[usize],
        kind: Kind,
        init: Init,
    ) -> Result<Option<Vec<f32>>> {
        let full = self.full(name);
        self.source.tensor(&TensorSpec {
            name: &full,
            shape,
            kind,
            init,
        })
    }
}

/// A [`Source`] that records every declaration and supplies no values.
#[derive(Debug, Clone, Default)]
pub struct Layout {
    entries: Vec<(String, Vec<usize>, Kind)>,
}

impl Layout {
    /// `(name, shape, kind)` of every declared tensor, in declaration order.
    pub fn entries(&self) -> &[(String, Vec<usize>, Kind)] {
        &self.entries
    }
    pub fn names(&self) -> Vec<&str> {
        self.entries.iter().map(|(n, _, _)| n.as_str()).collect()
    }
    /// Elements of the [`Kind::Parameter`] tensors (saturating: a valid config's product of
    /// sizes may exceed `usize` on 32-bit targets).
    pub fn parameter_count(&self) -> usize {
        self.entries
            .iter()
            .filter(|(_, _, k)| *k == Kind::Parameter)
            .map(|(_, s, _)| elements(s))
            .fold(0, usize::saturating_add)
    }
    pub fn into_entries(self) -> Vec<(String, Vec<usize>, Kind)> {
        self.entries
    }
}

/// Elements of a tensor of `shape`, saturating.
pub fn elements(shape: &[usize]) -> usize {
    shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .unwrap_or(usize::MAX)
}

impl Source for Layout {
    fn tensor(&mut self, spec: &TensorSpec<'_>) -> Result<Option<Vec<f32>>> {
        self.entries
            .push((spec.name.to_string(), spec.shape.to_vec(), spec.kind));
        Ok(None)
    }
}

/// A [`Source`] of seeded uniform values ([`Init`]), which also keeps every tensor it made so
/// that they can be written as a model file; it builds no layer (returns `None`).
#[cfg(feature = "random-model")]
pub struct RandomSource {
    rng: rand_chacha::ChaCha8Rng,
    pub tensors: Vec<(String, Vec<usize>, Vec<f32>)>,
}

#[cfg(feature = "random-model")]
impl RandomSource {
    pub fn new(seed: u64) -> Self {
        use rand::SeedableRng;
        RandomSource {
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            tensors: Vec::new(),
        }
    }
}

#[cfg(feature = "random-model")]
impl Source for RandomSource {
    fn tensor(&mut self, spec: &TensorSpec<'_>) -> Result<Option<Vec<f32>>> {
        use rand_distr::{Distribution, Uniform};
        let shape = spec.shape;
        let bound = match spec.init {
            Init::Uniform(b) => b,
            Init::FanIn => {
                let fan: usize = match shape {
                    [] => 1,
                    [n] => *n,
                    [_, rest @ ..] => rest.iter().product(),
                };
                1.0 / (fan.max(1) as f32).sqrt()
            }
        };
        let u = Uniform::new_inclusive(-bound, bound);
        let values = (0..elements(shape))
            .map(|_| u.sample(&mut self.rng))
            .collect();
        self.tensors
            .push((spec.name.to_string(), shape.to_vec(), values));
        Ok(None)
    }
}
