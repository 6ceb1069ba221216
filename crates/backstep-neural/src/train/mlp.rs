//! The dense network the POD operators train as their branch.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use crate::config::Activation;

/// An MLP as a burn module: dense layers with the activation between them (none after the
/// last).
#[derive(Module, Debug)]
pub(crate) struct Mlp {
    pub(crate) layers: Vec<Linear>,
}

impl Mlp {
    /// Layers `sizes[k] → sizes[k + 1]`, initialised in that order on `device`.
    pub(crate) fn new(sizes: &[usize], device: &Device) -> Self {
        Mlp {
            layers: sizes
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
    }

    pub(crate) fn forward(&self, x: Tensor<2>, act: Activation) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut h = x;
        for (k, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h);
            if k < last {
                h = act.forward(h);
            }
        }
        h
    }
}
