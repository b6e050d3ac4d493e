//! Chains of map operations (convolutions and poolings) run as one op on the dfdx tape.
//!
//! Between two stages of a chain the values stay in this module's [`Buffer`]s rather than in
//! dfdx tensors: nothing is copied into and out of a tensor, dfdx allocates no gradient for
//! them, and the memory of one call is reused by the next. Each op of [this crate](crate) is a
//! chain of one stage; [`MapNet`](super::MapNet) runs its whole trunk, from the maps to the
//! pooled features, as one chain.
//!
//! A chain cuts its stages into segments and its batch into chunks of whole images ([`plan`]):
//! each chunk goes through all stages of a segment before the next chunk, so that the values
//! passed between stages stay in the cache whatever the batch, and the chunks run in
//! parallel on the threads of the current rayon pool ([`run`]). Stages with large kernels
//! go through the whole batch at once, their products sharing the threads. A stage's
//! backward pass reads the input saved in the forward pass (and, for a relu, its output: the
//! next stage's input). A relu convolution followed by 2x2 max pooling runs as one stage
//! ([`conv_pool`]), which keeps the pooling's picks instead of the convolution's output.
//!
//! The results do not depend on the threads: every value is computed by the same arithmetic
//! in the same order, the parameter gradients included (each group of chunks of a plan sums
//! its own, and the groups' sums are added in order).

mod conv_pool;
mod plan;
mod run;
mod shared;

use super::buffer::Buffer;
use super::conv::ConvStage;
use super::inputs::MapMembers;
use super::pool::Pooling;
use super::tape::{put_grad, take_grad, to_buffer};
use super::{Float, MapShape};
use conv_pool::ConvPool;
use dfdx::prelude::*;
pub(crate) use run::Passes;
use run::{len, per_image, Chain};
use shared::Shared;

/// One stage of a chain.
pub(crate) enum Stage<E: Float> {
    /// A convolution with its parameters (boxed: it holds its kernel's buffers).
    Conv(Box<ConvStage<E>>),
    /// The first stages of a chain whose input holds one image per observation of an
    /// ensemble batch, run once per observation ([`share`]).
    Shared(Box<Shared<E>>),
    /// A pooling.
    Pool(Pooling),
    /// A relu convolution and the 2x2 max pooling of its output ([`fused`]).
    ConvPool(Box<ConvPool<E>>),
}

/// `stages` with each convolution that ends in a relu and is followed by a 2x2 max pooling
/// made one stage with it ([`ConvPool`]): the same results, with a quarter of the
/// convolution's output kept for the backward pass instead of all of it.
fn fused<E: Float>(stages: Vec<Stage<E>>) -> Vec<Stage<E>> {
    let mut fused = Vec::with_capacity(stages.len());
    for stage in stages {
        match (fused.pop(), stage) {
            (Some(Stage::Conv(conv)), Stage::Pool(Pooling::Max2x2)) if conv.reads_output() => {
                fused.push(Stage::ConvPool(Box::new(ConvPool::new(*conv))));
            }
            (last, stage) => {
                fused.extend(last);
                fused.push(stage);
            }
        }
    }
    fused
}

/// `stages` run on the members' batch of an ensemble batch that holds each observation's
/// maps once (`rows` x `cols` cells; [`MapMembers`]): the first, a pointwise convolution,
/// runs once per observation and so does the second when it is a convolution that
/// commutes with the members' cell orders (a rotation or reflection of the maps each;
/// see [`Shared`]). The chain's input then holds one image per observation.
///
/// # Panics
/// When the first stage is not a pointwise convolution ([`ConvStage::is_pointwise`]).
pub(crate) fn share<E: Float>(
    stages: Vec<Stage<E>>,
    members: MapMembers,
    [rows, cols]: [usize; 2],
) -> Vec<Stage<E>> {
    let mut stages = stages.into_iter();
    let Some(Stage::Conv(embed)) = stages.next() else {
        panic!("only a pointwise convolution runs once per observation");
    };
    let (next, after) = match stages.next() {
        Some(Stage::Conv(conv)) => (Some(*conv), None),
        other => (None, other),
    };
    let (shared, next) = Shared::new(*embed, next, members, [rows, cols]);
    std::iter::once(Stage::Shared(Box::new(shared)))
        .chain(next.map(|conv| Stage::Conv(Box::new(conv))))
        .chain(after)
        .chain(stages)
        .collect()
}

impl<E: Float> Stage<E> {
    /// The images of its output per image of its input: the members of a shared stage, 1
    /// for the others.
    fn members(&self) -> usize {
        match self {
            Stage::Shared(shared) => shared.members(),
            Stage::Conv(_) | Stage::Pool(_) | Stage::ConvPool(_) => 1,
        }
    }

    /// The sizes of the output for an input of sizes `input` (for a shared stage, those of
    /// the members).
    ///
    /// # Panics
    /// When the stage does not accept such an input.
    fn output_dims(&self, input: [usize; 4]) -> [usize; 4] {
        match self {
            Stage::Conv(conv) => {
                let (b, h, w, c) = conv.geometry(input).output_shape();
                [b, h, w, c]
            }
            Stage::Shared(shared) => shared.output_dims(input),
            Stage::Pool(pool) => pool.output_dims(input),
            Stage::ConvPool(conv_pool) => conv_pool.output_dims(input),
        }
    }

    /// The values the forward pass works on per image of an input of sizes `input`.
    fn values_per_image(&self, input: [usize; 4]) -> usize {
        match self {
            Stage::Conv(conv) => conv.geometry(input).values_per_image(),
            Stage::Shared(shared) => shared.values_per_image(input),
            Stage::Pool(pool) => per_image(input) + per_image(pool.output_dims(input)),
            Stage::ConvPool(conv_pool) => conv_pool.values_per_image(input),
        }
    }

    /// The values per image of an input of sizes `input` that the forward pass keeps for
    /// the backward pass besides the stages' outputs (the picks of a [`ConvPool`]).
    fn saved_per_image(&self, input: [usize; 4]) -> usize {
        match self {
            Stage::ConvPool(conv_pool) => conv_pool.saved_per_image(input),
            Stage::Conv(_) | Stage::Shared(_) | Stage::Pool(_) => 0,
        }
    }

    /// The number of parameter values.
    fn param_len(&self) -> usize {
        match self {
            Stage::Conv(conv) => conv.param_len(),
            Stage::Shared(shared) => shared.param_len(),
            Stage::Pool(_) => 0,
            Stage::ConvPool(conv_pool) => conv_pool.conv().param_len(),
        }
    }

    /// Whether the backward pass writes every value of the gradient of an input of sizes
    /// `input` (a convolution, some poolings), so that it can take a buffer with any values
    /// and [`ConvGrads::fresh_input`](super::conv::ConvGrads::fresh_input).
    fn writes_input_grad(&self, input: [usize; 4]) -> bool {
        match self {
            Stage::Conv(_) | Stage::Shared(..) | Stage::ConvPool(_) => true,
            Stage::Pool(pool) => pool.writes_input_grad(input),
        }
    }

    /// Whether the backward pass reads the output.
    fn reads_output(&self) -> bool {
        match self {
            Stage::Conv(conv) => conv.reads_output(),
            Stage::Shared(shared) => shared.reads_output(),
            Stage::Pool(_) | Stage::ConvPool(_) => false,
        }
    }

    /// Makes, with the threads of the current pool, what its forward passes on inputs of
    /// sizes `dims` read and the first would otherwise make alone (see
    /// [`ConvStage::prepare_forward`]); before the chunks of a segment share the threads.
    fn prepare_forward(&self, dims: [usize; 4]) {
        if let Some(conv) = self.conv() {
            conv.prepare_forward(&conv.geometry(dims));
        }
    }

    /// [`Self::prepare_forward`] for its backward passes, which compute the input gradient
    /// when `input_grad` (see [`ConvStage::prepare_backward`]).
    fn prepare_backward(&self, dims: [usize; 4], input_grad: bool) {
        if let Some(conv) = self.conv() {
            conv.prepare_backward(&conv.geometry(dims), input_grad);
        }
    }

    /// The convolution of a convolution's stage, or of a [`ConvPool`].
    fn conv(&self) -> Option<&ConvStage<E>> {
        match self {
            Stage::Conv(conv) => Some(conv),
            Stage::ConvPool(conv_pool) => Some(conv_pool.conv()),
            Stage::Shared(_) | Stage::Pool(_) => None,
        }
    }

    /// Writes the output for `input` (sizes `dims`; for a shared stage, `dims` are those of
    /// the members and `input` holds their observations' images) into `out`, and the values
    /// it keeps for the backward pass ([`Self::saved_per_image`]) into `saved` when given,
    /// with the products on `threads` threads.
    fn forward(
        &self,
        dims: [usize; 4],
        input: &[E],
        (out, saved): (&mut [E], Option<&mut [E]>),
        threads: usize,
    ) {
        match self {
            Stage::Conv(conv) => conv.forward(&conv.geometry(dims), input, out, threads),
            Stage::Shared(shared) => shared.forward(dims, input, out, threads),
            Stage::Pool(pool) => pool.forward(dims, input, out),
            Stage::ConvPool(conv_pool) => conv_pool.forward(dims, input, (out, saved), threads),
        }
    }

    /// Adds the gradients of the input `values` (sizes `dims`, to `input.0` when given:
    /// written when `input.1` says it is fresh) and of the parameters (flat, as
    /// [`Self::param_len`] counts them; a pooling has none) to `params`, for the gradient
    /// `grad_out` of the `output` (read when [`Self::reads_output`]) and the values `saved`
    /// that the forward pass kept, with the products on `threads` threads.
    fn backward(
        &self,
        dims: [usize; 4],
        (values, output, saved): (&[E], &[E], &[E]),
        grad_out: &[E],
        (input, fresh_input): (Option<&mut [E]>, bool),
        params: &mut [E],
        threads: usize,
    ) {
        match self {
            Stage::Conv(conv) => {
                let grads = conv.grads((input, fresh_input), params);
                let relu_out = conv.reads_output().then_some(output);
                let g = conv.geometry(dims);
                conv.backward(&g, (values, relu_out), grad_out, grads, threads);
            }
            Stage::ConvPool(conv_pool) => {
                let grads = conv_pool.conv().grads((input, fresh_input), params);
                conv_pool.backward(dims, (values, saved), grad_out, grads, threads);
            }
            Stage::Shared(shared) => {
                assert!(
                    input.is_none(),
                    "the maps of a batch held once per observation are data: no gradient"
                );
                shared.backward(dims, (values, output), grad_out, params, threads);
            }
            Stage::Pool(pool) => {
                if let Some(grad_input) = input {
                    pool.backward(dims, (values, grad_out), grad_input, fresh_input);
                }
            }
        }
    }

    /// Adds the parameter gradients `params` (flat, as [`Self::param_len`] counts them) to
    /// `grads`.
    fn add_param_grads(&self, grads: &mut Gradients<E, Cpu>, params: &[E]) -> Result<(), CpuError> {
        match self {
            Stage::Conv(conv) => conv.add_param_grads(grads, params),
            Stage::Shared(shared) => shared.add_param_grads(grads, params),
            Stage::ConvPool(conv_pool) => conv_pool.conv().add_param_grads(grads, params),
            Stage::Pool(_) => Ok(()),
        }
    }
}

/// The sizes of the observations' images of a batch of `members` of sizes `dims`.
fn observations([images, h, w, c]: [usize; 4], members: &MapMembers) -> [usize; 4] {
    debug_assert_eq!(images % members.count(), 0, "chunks of whole observations");
    [images / members.count(), h, w, c]
}

/// Whether a chain's backward pass computes the gradient of its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum InputGrad {
    /// Computed and added to the input's gradient on the tape, as for any op.
    Computed,
    /// Not computed, and the input gets no gradient on the tape: for an input that is data
    /// (the observations a network reads), whose gradient nothing reads. Saves the first
    /// stage's input-gradient product and a gradient of the input's size.
    Skipped,
}

/// Runs `stages` in order on the NHWC batch `x`, recorded on the tape of `x` as one op. The
/// output has the shape that `shape` makes of the last stage's output sizes. When the first
/// stage is [`Stage::Shared`], `x` holds one image per observation, and the chain runs on
/// the members' batch.
///
/// # Panics
/// When a stage does not accept the output of the one before, or the gradient of a shared
/// stage's input is asked for.
pub(crate) fn chain<E: Float, T: Tape<E, Cpu>, S: Shape>(
    x: Tensor<MapShape, E, Cpu, T>,
    stages: Vec<Stage<E>>,
    shape: impl FnOnce([usize; 4]) -> S,
    input_grad: InputGrad,
) -> Tensor<S, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (x, mut tape) = x.contiguous().split_tape();
    let (b, h, w, c) = *x.shape();
    let members = stages.first().map_or(1, Stage::members);
    assert!(
        members == 1 || input_grad == InputGrad::Skipped,
        "the maps of a batch held once per observation are data: no gradient"
    );
    let chain = Chain::new(fused(stages), [b * members, h, w, c]);
    let input = to_buffer(&x);
    let output = chain.dims[chain.dims.len() - 1];
    let mut out = vec![E::zero(); len(output)];
    let mut slots = chain.slots(T::OWNS_TAPE);
    E::forward(&chain, &input, &mut slots, &mut out);
    let last = &chain.stages[chain.stages.len() - 1];
    let kept = (T::OWNS_TAPE && last.reads_output()).then(|| Buffer::copy_of(&out));
    let out = x.device().tensor_from_vec(out, shape(output));
    if T::OWNS_TAPE {
        let (x, out) = (x.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let mut grad_x = match input_grad {
                InputGrad::Computed => Some(take_grad::<E>(grads.get_or_alloc_mut(&x)?)),
                InputGrad::Skipped => None,
            };
            let values = slots.values(&input, kept.as_deref().unwrap_or(&[]));
            E::backward(
                &chain,
                &values,
                &grad_out,
                grad_x.as_deref_mut(),
                &mut |i, params| chain.stages[i].add_param_grads(grads, params),
            )?;
            if let Some(grad_x) = grad_x {
                put_grad::<E>(grads.get_or_alloc_mut(&x)?, grad_x);
            }
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}
