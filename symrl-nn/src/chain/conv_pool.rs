//! A relu convolution and the 2x2 max pooling of its output, run as one stage of a chain.
//!
//! Apart, the two stages keep the convolution's output for the backward pass: the pooling
//! reads it to pick each window's maximum again, and the convolution to mask its gradient
//! by the relu's zeros. As one stage, the forward pass keeps the pooling's picks instead
//! (a quarter as many values, [`max_2x2_of_relu`]), and the backward pass routes the output
//! gradient by them to the relu's input at once ([`unpool_2x2_of_relu`]): the convolution's
//! output lives only as long as a chunk. The results are the two stages' to the bit: the
//! same comparisons pick the same cells, and a picked value is positive exactly when the
//! relu passes its gradient.

use super::run::{len, per_image};
use crate::buffer::Buffer;
use crate::conv::{ConvGeometry, ConvGrads, ConvStage};
use crate::pool::{max_2x2_of_relu, unpool_2x2_of_relu, Pooling};
use crate::Float;

/// A convolution with a relu, then 2x2 max pooling with stride 2.
pub(crate) struct ConvPool<E: Float> {
    conv: ConvStage<E>,
}

impl<E: Float> ConvPool<E> {
    /// The stage of `conv` and the pooling of its output.
    ///
    /// # Panics
    /// When `conv` does not end in a relu ([`ConvStage::reads_output`]).
    pub(super) fn new(conv: ConvStage<E>) -> Self {
        assert!(
            conv.reads_output(),
            "only a relu's zeros are the picks' none"
        );
        ConvPool { conv }
    }

    /// The convolution.
    pub(super) fn conv(&self) -> &ConvStage<E> {
        &self.conv
    }

    /// The geometry of the convolution of an input of sizes `input`, and the sizes of its
    /// output (the pooling's input).
    fn geometry(&self, input: [usize; 4]) -> (ConvGeometry, [usize; 4]) {
        let g = self.conv.geometry(input);
        let (b, h, w, c) = g.output_shape();
        (g, [b, h, w, c])
    }

    /// The sizes of the output for an input of sizes `input`.
    pub(super) fn output_dims(&self, input: [usize; 4]) -> [usize; 4] {
        Pooling::Max2x2.output_dims(self.geometry(input).1)
    }

    /// The values the forward pass works on per image, at most: those of the convolution or
    /// of the pooling, whichever works on more (as the two stages apart).
    pub(super) fn values_per_image(&self, input: [usize; 4]) -> usize {
        let (g, conv_out) = self.geometry(input);
        g.values_per_image()
            .max(per_image(conv_out) + per_image(self.output_dims(input)))
    }

    /// The values kept for the backward pass per image: the picks, one per output value.
    pub(super) fn saved_per_image(&self, input: [usize; 4]) -> usize {
        per_image(self.output_dims(input))
    }

    /// Writes the output for `input` (sizes `dims`) into `out`, and the picks into `picks`
    /// when given ([`Self::saved_per_image`] per image), with the products on `threads`
    /// threads.
    pub(super) fn forward(
        &self,
        dims: [usize; 4],
        input: &[E],
        (out, picks): (&mut [E], Option<&mut [E]>),
        threads: usize,
    ) {
        let (g, conv_out) = self.geometry(dims);
        let mut values = Buffer::reused(len(conv_out));
        self.conv.forward(&g, input, &mut values, threads);
        match picks {
            Some(picks) => max_2x2_of_relu(conv_out, &values, out, picks),
            None => Pooling::Max2x2.forward(conv_out, &values, out),
        }
    }

    /// Adds the gradients of `input` (sizes `dims`) and of the parameters to `grads`, for
    /// the gradient `grad_out` of the output and the forward pass's `picks`, with the
    /// products on `threads` threads.
    pub(super) fn backward(
        &self,
        dims: [usize; 4],
        (input, picks): (&[E], &[E]),
        grad_out: &[E],
        grads: ConvGrads<'_, E>,
        threads: usize,
    ) {
        let (g, conv_out) = self.geometry(dims);
        let fresh = Pooling::Max2x2.writes_input_grad(conv_out);
        let mut grad = match fresh {
            true => Buffer::reused(len(conv_out)),
            false => Buffer::zeros(len(conv_out)),
        };
        unpool_2x2_of_relu(conv_out, (picks, grad_out), &mut grad, fresh);
        self.conv.backward(&g, (input, None), &grad, grads, threads);
    }
}
