//! The first stages of a chain on an ensemble batch whose maps are held once per
//! observation ([`MapMembers`]), run once per observation: the embedding (a pointwise
//! convolution, which commutes with any moving of the cells), and when the members' cell
//! orders are rotations or reflections of the maps, the convolution after it too, as one
//! convolution by the members' kernels side by side ([`StackedConv`]). Each member
//! then gets its copy of the output in its cell order.

use super::observations;
use crate::buffer::Buffer;
use crate::conv::{ConvStage, StackedConv};
use crate::inputs::MapMembers;
use crate::Float;
use dfdx::prelude::*;

/// The stages run once per observation, and the members they feed.
pub(crate) struct Shared<E: Float> {
    /// The pointwise convolution on the held maps.
    embed: ConvStage<E>,
    /// The convolution after it, when it runs once per observation too.
    next: Option<Stacked<E>>,
    members: MapMembers,
}

/// A convolution of the members' batch run as one convolution of the held maps.
struct Stacked<E: Float> {
    /// The convolution, whose parameters get the gradients.
    conv: ConvStage<E>,
    /// It, by the members' kernels side by side, without activation.
    stacked: StackedConv<E>,
}

impl<E: Float> Shared<E> {
    /// `embed` (a pointwise convolution) run once per observation for `members`, and
    /// `next` as well when it is a convolution that commutes with the members' cell orders
    /// on maps of `rows` x `cols` cells (given back otherwise).
    ///
    /// # Panics
    /// When `embed` is not pointwise ([`ConvStage::is_pointwise`]).
    pub(crate) fn new(
        embed: ConvStage<E>,
        next: Option<ConvStage<E>>,
        members: MapMembers,
        [rows, cols]: [usize; 2],
    ) -> (Self, Option<ConvStage<E>>) {
        assert!(
            embed.is_pointwise(),
            "only a pointwise convolution runs once per observation"
        );
        let (next, rest) = match (next, members.motions(rows, cols)) {
            (Some(conv), Some(motions)) => match StackedConv::new(&conv, &motions) {
                Some(stacked) => (Some(Stacked { conv, stacked }), None),
                None => (None, Some(conv)),
            },
            (next, _) => (None, next),
        };
        let shared = Shared {
            embed,
            next,
            members,
        };
        (shared, rest)
    }

    /// The number of members.
    pub(super) fn members(&self) -> usize {
        self.members.count()
    }

    /// Whether the convolution after the embedding runs once per observation too.
    #[cfg(test)]
    pub(super) fn stacks_next(&self) -> bool {
        self.next.is_some()
    }

    /// The convolutions, in order.
    fn convs(&self) -> impl Iterator<Item = &ConvStage<E>> {
        std::iter::once(&self.embed).chain(self.next.as_ref().map(|n| &n.conv))
    }

    /// The sizes of the members' output for members' input of sizes `input`.
    pub(super) fn output_dims(&self, input: [usize; 4]) -> [usize; 4] {
        self.convs().fold(input, |dims, conv| {
            let (b, h, w, c) = conv.geometry(dims).output_shape();
            [b, h, w, c]
        })
    }

    /// The values the forward pass works on per member image of an input of sizes `input`
    /// (those of the members' convolutions).
    pub(super) fn values_per_image(&self, input: [usize; 4]) -> usize {
        let mut dims = input;
        let mut values = 0;
        for conv in self.convs() {
            let g = conv.geometry(dims);
            values = values.max(g.values_per_image());
            let (b, h, w, c) = g.output_shape();
            dims = [b, h, w, c];
        }
        values
    }

    /// The number of parameter values: the embedding's, then the next convolution's (each
    /// kernel then bias).
    pub(super) fn param_len(&self) -> usize {
        self.convs().map(ConvStage::param_len).sum()
    }

    /// Whether the backward pass reads the output (that of a relu).
    pub(super) fn reads_output(&self) -> bool {
        self.next.as_ref().is_some_and(|n| n.conv.reads_output())
    }

    /// The embedding's output for the observations' images `input` (sizes `held`).
    fn embedded(&self, held: [usize; 4], input: &[E], threads: usize) -> (Buffer<E>, [usize; 4]) {
        let g = self.embed.geometry(held);
        let (b, h, w, c) = g.output_shape();
        let mut out = Buffer::reused(b * h * w * c);
        self.embed.forward(&g, input, &mut out, threads);
        (out, [b, h, w, c])
    }

    /// Writes the members' output (sizes `dims` of their input) for the observations'
    /// images `input` into `out`, with the products on `threads` threads.
    pub(super) fn forward(&self, dims: [usize; 4], input: &[E], out: &mut [E], threads: usize) {
        let (embedded, dims) = self.embedded(observations(dims, &self.members), input, threads);
        let Some(next) = &self.next else {
            return self.members.gather(&embedded, dims[3], out);
        };
        let g = next.stacked.conv().geometry(dims);
        let mut stacked = Buffer::reused(g.gemm_rows() * g.output_shape().3);
        next.stacked
            .conv()
            .forward(&g, &embedded, &mut stacked, threads);
        let (activation, channels) = (next.conv.activation(), g.output_shape().3);
        let channels = channels / self.members();
        self.members.gather_own(&stacked, channels, activation, out);
    }

    /// Adds the gradients of the parameters (flat, as [`Self::param_len`] counts them) to
    /// `params`, for the gradient `grad_out` of the members' output `out` (read when
    /// [`Self::reads_output`]) on the observations' images `input` (members' input sizes
    /// `dims`), with the products on `threads` threads.
    pub(super) fn backward(
        &self,
        dims: [usize; 4],
        (input, out): (&[E], &[E]),
        grad_out: &[E],
        params: &mut [E],
        threads: usize,
    ) {
        let held = observations(dims, &self.members);
        let g = self.embed.geometry(held);
        let (embed_params, next_params) = params.split_at_mut(self.embed.param_len());
        let channels = g.output_shape().3;
        let grad = match &self.next {
            None => {
                let mut grad = Buffer::zeros(g.gemm_rows() * channels);
                self.members.add_to_base(grad_out, channels, &mut grad);
                grad
            }
            Some(next) => {
                // The embedding's output again (the chain keeps the members' values, not
                // it): a pointwise product on the observations alone, a small part of
                // the turned convolution's backward pass that reads it.
                let (embedded, dims) = self.embedded(held, input, threads);
                let mut grad = Buffer::reused(embedded.len());
                let grads = (&mut grad[..], next_params);
                next.backward(
                    &self.members,
                    (&embedded, dims),
                    (out, grad_out),
                    grads,
                    threads,
                );
                grad
            }
        };
        let grads = self.embed.grads((None, false), embed_params);
        self.embed
            .backward(&g, (input, None), &grad, grads, threads);
    }

    /// Adds the parameter gradients `params` (flat, as [`Self::param_len`] counts them) to
    /// `grads`.
    pub(super) fn add_param_grads(
        &self,
        grads: &mut Gradients<E, Cpu>,
        mut params: &[E],
    ) -> Result<(), CpuError> {
        for conv in self.convs() {
            let (values, rest) = params.split_at(conv.param_len());
            conv.add_param_grads(grads, values)?;
            params = rest;
        }
        Ok(())
    }
}

impl<E: Float> Stacked<E> {
    /// Writes the gradient of its input `embedded` (sizes `dims`, of the held maps) to
    /// `grad_input` and adds those of the convolution's parameters to `params`, for the
    /// gradient `grad_out` of the members' output `out`.
    fn backward(
        &self,
        members: &MapMembers,
        (embedded, dims): (&[E], [usize; 4]),
        (out, grad_out): (&[E], &[E]),
        (grad_input, params): (&mut [E], &mut [E]),
        threads: usize,
    ) {
        let g = self.stacked.conv().geometry(dims);
        let channels = g.output_shape().3 / members.count();
        let mut grad = Buffer::reused(g.gemm_rows() * g.output_shape().3);
        let activation = self.conv.activation();
        members.scatter_own((grad_out, out), channels, activation, &mut grad);
        let conv = self.stacked.conv();
        let mut stacked_params = Buffer::zeros(conv.param_len());
        let grads = conv.grads((Some(grad_input), true), &mut stacked_params);
        conv.backward(&g, (embedded, None), &grad, grads, threads);
        self.stacked.fold(&stacked_params, params);
    }
}
