//! Chains of map operations (convolutions and poolings) run as one op on the dfdx tape.
//!
//! Between two stages of a chain the values stay in this module's [`Buffer`]s rather than in
//! dfdx tensors: nothing is copied into and out of a tensor, dfdx allocates no gradient for
//! them, and the memory of one call is reused by the next. Each op of [`crate::nn`] is a
//! chain of one stage; [`MapNet`](super::MapNet) runs its whole trunk, from the maps to the
//! pooled features, as one chain.
//!
//! A chain cuts its batch into chunks of whole images (see [`Plan`]) and takes each chunk
//! through every stage before the next, so that the values passed between stages stay in
//! the cache whatever the batch; the chunks run in parallel on the threads of the current
//! rayon pool. A stage's backward pass reads the input saved in the forward pass (and, for a
//! relu, its output: the next stage's input).
//!
//! The results do not depend on the threads: every value is computed by the same arithmetic
//! in the same order, the parameter gradients included (each group of chunks of the plan
//! sums its own, and the groups' sums are added in order).

use super::buffer::Buffer;
use super::conv::{ConvGrads, ConvStage};
use super::pool::Pooling;
use super::tape::{put_grad, take_grad, to_buffer};
use super::{Float, MapShape};
use dfdx::prelude::*;
use rayon::prelude::*;
use std::ops::Range;

/// One stage of a chain.
pub(crate) enum Stage<E: Float> {
    /// A convolution with its parameters.
    Conv(ConvStage<E>),
    /// A pooling.
    Pool(Pooling),
}

impl<E: Float> Stage<E> {
    /// The sizes of the output for an input of sizes `input`.
    ///
    /// # Panics
    /// When the stage does not accept such an input.
    fn output_dims(&self, input: [usize; 4]) -> [usize; 4] {
        match self {
            Stage::Conv(conv) => {
                let (b, h, w, c) = conv.geometry(input).output_shape();
                [b, h, w, c]
            }
            Stage::Pool(pool) => pool.output_dims(input),
        }
    }

    /// The values the forward pass works on per image of an input of sizes `input`.
    fn values_per_image(&self, input: [usize; 4]) -> usize {
        match self {
            Stage::Conv(conv) => conv.geometry(input).values_per_image(),
            Stage::Pool(pool) => per_image(input) + per_image(pool.output_dims(input)),
        }
    }

    /// The number of kernel and of bias values.
    fn param_lens(&self) -> (usize, usize) {
        match self {
            Stage::Conv(conv) => conv.param_lens(),
            Stage::Pool(_) => (0, 0),
        }
    }

    /// Whether the backward pass reads the output.
    fn reads_output(&self) -> bool {
        matches!(self, Stage::Conv(conv) if conv.reads_output())
    }

    /// Writes the output for `input` (sizes `dims`) into `out`, with GEMMs on `threads`
    /// threads.
    fn forward(&self, dims: [usize; 4], input: &[E], out: &mut [E], threads: usize) {
        match self {
            Stage::Conv(conv) => conv.forward(&conv.geometry(dims), input, out, threads),
            Stage::Pool(pool) => pool.forward(dims, input, out),
        }
    }

    /// Adds the gradients of the input `values.0` (sizes `dims`) and of the parameters to
    /// `grads`, for the gradient `grad_out` of the output `values.1` (read when
    /// [`Self::reads_output`]), with GEMMs on `threads` threads.
    fn backward(
        &self,
        dims: [usize; 4],
        values: (&[E], &[E]),
        grad_out: &[E],
        grads: ConvGrads<'_, E>,
        threads: usize,
    ) {
        match self {
            Stage::Conv(conv) => {
                conv.backward(&conv.geometry(dims), values, grad_out, grads, threads);
            }
            Stage::Pool(pool) => pool.backward(dims, values.0, grad_out, grads.input),
        }
    }
}

/// The number of values of a batch of sizes `dims`.
fn len([b, h, w, c]: [usize; 4]) -> usize {
    b * h * w * c
}

/// The number of values of one image of a batch of sizes `dims`.
fn per_image([_, h, w, c]: [usize; 4]) -> usize {
    h * w * c
}

/// The bytes of values a chunk works on in the forward pass of its largest stage, at most
/// (unless it has one image): small enough to stay in the L1 and L2 caches with the
/// backward pass's values (about twice as many). Measured on the default network: 128 KiB
/// (3 images) is up to 10% faster than 512 KiB, and than 64 KiB.
const CHUNK_BYTES: usize = 128 << 10;

/// The chunks a batch is cut into at least (when it has as many images), so that a small
/// batch keeps the threads busy.
const MIN_CHUNKS: usize = 4;

/// The most bytes the partial parameter gradients of the groups of a backward pass may take
/// together, beyond the first two groups.
const PARTIAL_BYTES: usize = 4 << 20;

/// The most groups of chunks whose parameter gradients are summed apart (more than threads
/// on the machines this runs on, so that a stalled thread does not hold the others back).
const MAX_GROUPS: usize = 16;

/// How a chain cuts a batch: chunks of whole images, and groups of consecutive chunks that
/// sum their parameter gradients apart. It depends on the sizes alone, never on the threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Plan {
    /// Images of the batch.
    batch: usize,
    /// Images per chunk (the last may have fewer), at least 1.
    images: usize,
    /// Chunks per group (the last may have fewer), at least 1.
    per_group: usize,
}

impl Plan {
    /// The plan for `batch` images, whose largest stage works on `values` values of `E` per
    /// image, with `params` parameter values.
    fn new<E>(batch: usize, values: usize, params: usize) -> Self {
        let size = std::mem::size_of::<E>();
        let images = (CHUNK_BYTES / (values * size).max(1))
            .min(batch.div_ceil(MIN_CHUNKS))
            .max(1);
        let chunks = batch.div_ceil(images);
        let fit = (PARTIAL_BYTES / (params * size).max(1)).max(2);
        let groups = chunks.min(fit).clamp(1, MAX_GROUPS);
        Plan {
            batch,
            images,
            per_group: chunks.div_ceil(groups).max(1),
        }
    }

    /// The number of chunks.
    fn chunks(&self) -> usize {
        self.batch.div_ceil(self.images)
    }

    /// The images of chunk `chunk`.
    fn images_of(&self, chunk: usize) -> Range<usize> {
        chunk * self.images..((chunk + 1) * self.images).min(self.batch)
    }

    /// The threads of each GEMM: all of them when there is a single chunk (group), one when
    /// the chunks (groups) run in parallel.
    fn gemm_threads(parallel: usize) -> usize {
        if parallel > 1 {
            1
        } else {
            rayon::current_num_threads()
        }
    }

    /// `data`, `per_image` values per image, cut into the chunks of the plan.
    fn cut<'a, E>(&self, mut data: &'a mut [E], per_image: usize) -> Vec<&'a mut [E]> {
        (0..self.chunks())
            .map(|chunk| {
                let (head, tail) =
                    std::mem::take(&mut data).split_at_mut(self.images_of(chunk).len() * per_image);
                data = tail;
                head
            })
            .collect()
    }

    /// The part of `data` (`per_image` values per image) of chunk `chunk`.
    fn part<'a, E>(&self, data: &'a [E], per_image: usize, chunk: usize) -> &'a [E] {
        let images = self.images_of(chunk);
        &data[images.start * per_image..images.end * per_image]
    }
}

/// The stages of a chain with the sizes of their inputs and outputs.
struct Stages<E: Float> {
    stages: Vec<Stage<E>>,
    /// `dims[i]` are the sizes of the input of stage `i`, the last those of the output.
    dims: Vec<[usize; 4]>,
}

impl<E: Float> Stages<E> {
    /// The sizes of the inputs and outputs of the stages of a chunk of `images` images.
    fn chunk_dims(&self, images: usize) -> Vec<[usize; 4]> {
        self.dims
            .iter()
            .map(|&[_, h, w, c]| [images, h, w, c])
            .collect()
    }

    /// Runs the stages on one chunk: `outputs[i]` receives the output of stage `i`.
    fn forward(&self, images: usize, input: &[E], mut outputs: Vec<&mut [E]>, threads: usize) {
        let dims = self.chunk_dims(images);
        for (i, stage) in self.stages.iter().enumerate() {
            let (before, after) = outputs.split_at_mut(i);
            let input = before.last().map_or(input, |out| &**out);
            stage.forward(dims[i], input, after[0], threads);
        }
    }

    /// The offsets of the parameter gradients of each stage in a flat buffer, and its length.
    fn param_offsets(&self) -> (Vec<usize>, usize) {
        let mut total = 0;
        let offsets = self
            .stages
            .iter()
            .map(|stage| {
                let (kernel, bias) = stage.param_lens();
                total += kernel + bias;
                total - kernel - bias
            })
            .collect();
        (offsets, total)
    }
}

/// Runs `stages` in order on the NHWC batch `x`, recorded on the tape of `x` as one op. The
/// output has the shape that `shape` makes of the last stage's output sizes.
///
/// # Panics
/// When a stage does not accept the output of the one before.
pub(crate) fn chain<E: Float, T: Tape<E, Cpu>, S: Shape>(
    x: Tensor<MapShape, E, Cpu, T>,
    stages: Vec<Stage<E>>,
    shape: impl FnOnce([usize; 4]) -> S,
) -> Tensor<S, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (x, mut tape) = x.contiguous().split_tape();
    let (b, h, w, c) = *x.shape();
    let mut dims = vec![[b, h, w, c]];
    for stage in &stages {
        dims.push(stage.output_dims(dims[dims.len() - 1]));
    }
    let values = stages
        .iter()
        .zip(&dims)
        .map(|(stage, &d)| stage.values_per_image(d))
        .max()
        .unwrap_or(0);
    let stages = Stages { stages, dims };
    let plan = Plan::new::<E>(b, values, stages.param_offsets().1);
    let input = to_buffer(&x);
    let (last, sizes) = (stages.stages.len() - 1, &stages.dims);
    let mut out = vec![E::zero(); len(sizes[last + 1])];
    // The inputs of stages 1 to `last`, kept for the backward pass.
    let mut saved: Vec<Buffer<E>> = if T::OWNS_TAPE {
        sizes[1..=last]
            .iter()
            .map(|&d| Buffer::reused(len(d)))
            .collect()
    } else {
        Vec::new()
    };
    let mut outputs: Vec<Vec<&mut [E]>> = (0..plan.chunks()).map(|_| Vec::new()).collect();
    for (buffer, &d) in saved.iter_mut().zip(&sizes[1..]) {
        for (outputs, part) in outputs.iter_mut().zip(plan.cut(buffer, per_image(d))) {
            outputs.push(part);
        }
    }
    for (outputs, part) in outputs
        .iter_mut()
        .zip(plan.cut(&mut out, per_image(sizes[last + 1])))
    {
        outputs.push(part);
    }
    let threads = Plan::gemm_threads(plan.chunks());
    outputs
        .into_par_iter()
        .enumerate()
        .for_each(|(chunk, outputs)| {
            let images = plan.images_of(chunk).len();
            let input = plan.part(&input, per_image(sizes[0]), chunk);
            // Without a tape, the values between stages live only as long as their chunk.
            let mut between: Vec<Buffer<E>> = Vec::new();
            if !T::OWNS_TAPE {
                between = sizes[1..=last]
                    .iter()
                    .map(|&d| Buffer::reused(images * per_image(d)))
                    .collect();
            }
            let outputs = between.iter_mut().map(|b| &mut b[..]).chain(outputs);
            stages.forward(images, input, outputs.collect(), threads);
        });
    let kept = (T::OWNS_TAPE && stages.stages[last].reads_output()).then(|| Buffer::copy_of(&out));
    let out = x.device().tensor_from_vec(out, shape(sizes[last + 1]));
    if T::OWNS_TAPE {
        let (x, out) = (x.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let mut grad_x = take_grad::<E>(grads.get_or_alloc_mut(&x)?);
            let mut inputs: Vec<&[E]> = vec![&input];
            inputs.extend(saved.iter().map(|b| &b[..]));
            let backward = Backward {
                stages: &stages,
                plan,
                inputs,
                output: kept.as_deref().unwrap_or(&[]),
                grad_out: &grad_out,
            };
            let param_grads = backward.run(&mut grad_x);
            let (offsets, _) = stages.param_offsets();
            for (stage, offset) in stages.stages.iter().zip(offsets) {
                if let Stage::Conv(conv) = stage {
                    let (kernel, bias) = conv.param_lens();
                    let (k, rest) = param_grads[offset..].split_at(kernel);
                    conv.add_param_grads(grads, (k, &rest[..bias]))?;
                }
            }
            put_grad::<E>(grads.get_or_alloc_mut(&x)?, grad_x);
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}

/// What the backward pass of a chain reads.
struct Backward<'a, E: Float> {
    stages: &'a Stages<E>,
    plan: Plan,
    /// The inputs of the stages (whole batch).
    inputs: Vec<&'a [E]>,
    /// The output of the last stage when it reads it (empty otherwise).
    output: &'a [E],
    /// The gradient of the output.
    grad_out: &'a [E],
}

impl<E: Float> Backward<'_, E> {
    /// Adds the gradient of the chain's input to `grad_x` and returns the parameter
    /// gradients of the stages (flat, at [`Stages::param_offsets`]).
    fn run(&self, grad_x: &mut [E]) -> Buffer<E> {
        let (plan, sizes) = (self.plan, &self.stages.dims);
        let (_, params) = self.stages.param_offsets();
        let mut grad_x = plan.cut(grad_x, per_image(sizes[0]));
        let groups = plan.chunks().div_ceil(plan.per_group);
        let threads = Plan::gemm_threads(groups);
        let partials: Vec<Buffer<E>> = grad_x
            .par_chunks_mut(plan.per_group)
            .enumerate()
            .map(|(group, grad_x)| {
                let mut partial = Buffer::zeros(params);
                for (i, grad_x) in grad_x.iter_mut().enumerate() {
                    let chunk = group * plan.per_group + i;
                    self.chunk(chunk, grad_x, &mut partial, threads);
                }
                partial
            })
            .collect();
        let mut sum = Buffer::zeros(params);
        for partial in &partials {
            for (s, p) in sum.iter_mut().zip(partial.iter()) {
                *s += *p;
            }
        }
        sum
    }

    /// The backward pass of chunk `chunk`: adds to its input gradient `grad_x` and to the
    /// parameter gradients `params`.
    fn chunk(&self, chunk: usize, grad_x: &mut [E], params: &mut [E], threads: usize) {
        let (plan, stages) = (self.plan, self.stages);
        let images = plan.images_of(chunk).len();
        let dims = stages.chunk_dims(images);
        let (offsets, _) = stages.param_offsets();
        // The gradient of the output of the stage at hand, from the last one down.
        let mut grad: Option<Buffer<E>> = None;
        for (i, stage) in stages.stages.iter().enumerate().rev() {
            let input = plan.part(self.inputs[i], per_image(dims[i]), chunk);
            let output = match self.inputs.get(i + 1) {
                Some(&output) => plan.part(output, per_image(dims[i + 1]), chunk),
                None if stage.reads_output() => {
                    plan.part(self.output, per_image(dims[i + 1]), chunk)
                }
                None => &[],
            };
            let grad_out = match &grad {
                Some(grad) => &grad[..],
                None => plan.part(self.grad_out, per_image(dims[i + 1]), chunk),
            };
            let (kernel, bias) = stage.param_lens();
            let (kernel_grad, rest) = params[offsets[i]..].split_at_mut(kernel);
            let mut grad_input = (i > 0).then(|| Buffer::zeros(len(dims[i])));
            let grads = ConvGrads {
                input: grad_input.as_deref_mut().unwrap_or(&mut *grad_x),
                kernel: kernel_grad,
                bias: &mut rest[..bias],
            };
            stage.backward(dims[i], (input, output), grad_out, grads, threads);
            grad = grad_input;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_depend_on_the_sizes_alone() {
        // Chunks of the cache budget, at least four of them, grouped by at most 16.
        let plan = Plan::new::<f32>(1000, 250, 100);
        assert_eq!((plan.images, plan.chunks()), (131, 8));
        assert_eq!(plan.per_group, 1);
        let plan = Plan::new::<f32>(10_000, 250, 100);
        assert_eq!((plan.images, plan.chunks(), plan.per_group), (131, 77, 5));
        // Small batches: four chunks; one image: one chunk of one group.
        assert_eq!(Plan::new::<f32>(10, 1, 1).images, 3);
        assert_eq!(Plan::new::<f32>(1, 1, 1).chunks(), 1);
        // Huge images: one per chunk; many parameters: two groups.
        let plan = Plan::new::<f64>(6, 1 << 30, 1 << 30);
        assert_eq!((plan.images, plan.per_group), (1, 3));
        assert_eq!(Plan::new::<f32>(0, 10, 10).chunks(), 0);
    }

    #[test]
    fn a_cut_covers_the_data_in_chunks() {
        let plan = Plan::new::<f32>(10, 1, 1);
        let mut data: Vec<u32> = (0..20).collect();
        let parts: Vec<Vec<u32>> = plan.cut(&mut data, 2).iter().map(|p| p.to_vec()).collect();
        assert_eq!(parts.len(), plan.chunks());
        assert_eq!(parts.concat(), (0..20).collect::<Vec<_>>());
        for (chunk, part) in parts.iter().enumerate() {
            assert_eq!(plan.part(&data, 2, chunk), &part[..]);
        }
        assert!(plan
            .cut(&mut Vec::<u32>::new(), 0)
            .iter()
            .all(|p| p.is_empty()));
    }
}
