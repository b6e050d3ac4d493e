//! The forward and backward passes of a chain: segment after segment, each in chunks of
//! images that go through all of the segment's stages before the next chunk, the chunks (or
//! groups of chunks) in parallel.

use super::plan::{segments, Plan, Segment, StageSize};
use super::Stage;
use crate::buffer::Buffer;
use crate::simd::add_in_parallel;
use crate::Float;
use dfdx::prelude::*;
use rayon::prelude::*;
use std::ops::Range;

/// The number of values of a batch of sizes `dims`.
pub(super) fn len([b, h, w, c]: [usize; 4]) -> usize {
    b * h * w * c
}

/// The number of values of one image of a batch of sizes `dims`.
pub(super) fn per_image([_, h, w, c]: [usize; 4]) -> usize {
    h * w * c
}

/// The stages of a chain, the sizes of their inputs and outputs, and its segments.
pub struct Chain<E: Float> {
    pub(super) stages: Vec<Stage<E>>,
    /// `dims[i]` are the sizes of the input of stage `i`, the last those of the output.
    pub(super) dims: Vec<[usize; 4]>,
    segments: Vec<Segment>,
}

/// The values a backward pass reads: the input of each stage, the output of the last when
/// it reads it (empty otherwise), and what each stage kept besides (empty for none).
pub struct Values<'a, E> {
    pub(super) inputs: Vec<&'a [E]>,
    pub(super) output: &'a [E],
    pub(super) saved: Vec<&'a [E]>,
}

/// Where a forward pass writes what it keeps: the outputs of the stages but the last (see
/// [`Chain::slots`]), and the values each stage keeps for the backward pass besides.
pub struct Slots<E: Float> {
    outputs: Vec<Option<Buffer<E>>>,
    saved: Vec<Option<Buffer<E>>>,
}

impl<E: Float> Slots<E> {
    /// What a backward pass reads of a forward pass on `input` that kept these slots, with
    /// the last stage's `output` when it reads it (empty otherwise).
    ///
    /// # Panics
    /// When the slots were not kept for a backward pass.
    pub(super) fn values<'a>(&'a self, input: &'a [E], output: &'a [E]) -> Values<'a, E> {
        let mut inputs: Vec<&[E]> = vec![input];
        inputs.extend(
            self.outputs
                .iter()
                .map(|slot| slot.as_deref().expect("kept for the tape")),
        );
        let saved = self
            .saved
            .iter()
            .map(|s| s.as_deref().unwrap_or(&[]))
            .collect();
        Values {
            inputs,
            output,
            saved,
        }
    }
}

impl<'a, E> Values<'a, E> {
    /// The output of stage `i` (empty for the last when it does not read it).
    fn output_of(&self, i: usize) -> &'a [E] {
        self.inputs.get(i + 1).copied().unwrap_or(self.output)
    }
}

impl<E: Float> Chain<E> {
    /// The chain of `stages` on an input of sizes `input`.
    ///
    /// # Panics
    /// When there are no stages, or a stage does not accept the output of the one before.
    pub(super) fn new(stages: Vec<Stage<E>>, input: [usize; 4]) -> Self {
        assert!(!stages.is_empty(), "a chain needs a stage");
        let mut dims = vec![input];
        for stage in &stages {
            dims.push(stage.output_dims(dims[dims.len() - 1]));
        }
        let sizes: Vec<StageSize> = stages
            .iter()
            .zip(&dims)
            .map(|(stage, &d)| StageSize {
                values: stage.values_per_image(d),
                params: stage.param_len(),
            })
            .collect();
        Chain {
            segments: segments::<E>(input[0], &sizes, stages[0].members()),
            stages,
            dims,
        }
    }

    /// This chain cut into `segments` instead (tests choose their chunks with it).
    #[cfg(test)]
    fn with_segments(self, segments: Vec<Segment>) -> Self {
        Chain { segments, ..self }
    }

    /// Slots for the outputs of all stages but the last: a buffer for each when they are
    /// `kept` for a backward pass, otherwise for those that end a segment (the inputs of the
    /// next); and, when `kept`, for what each stage keeps besides.
    pub(super) fn slots(&self, kept: bool) -> Slots<E> {
        let last = self.stages.len() - 1;
        let outputs = (0..last)
            .map(|i| {
                let ends = self.segments.iter().any(|s| s.stages.end == i + 1);
                (kept || ends).then(|| Buffer::reused(len(self.dims[i + 1])))
            })
            .collect();
        let saved = self
            .stages
            .iter()
            .zip(&self.dims)
            .map(|(stage, &dims)| {
                let values = dims[0] * stage.saved_per_image(dims);
                (kept && values > 0).then(|| Buffer::reused(values))
            })
            .collect();
        Slots { outputs, saved }
    }

    /// The sizes of the inputs and outputs of the stages of a chunk of `images` images.
    fn chunk_dims(&self, images: usize) -> Vec<[usize; 4]> {
        self.dims
            .iter()
            .map(|&[_, h, w, c]| [images, h, w, c])
            .collect()
    }

    /// Runs the chain on `input`: the output of stage `i` goes to its slot of `slots` (of
    /// [`Self::slots`]) when it has a buffer, that of the last stage to `out`, and what
    /// stage `i` keeps besides to its slot when it has one.
    pub(super) fn forward(&self, input: &[E], slots: &mut Slots<E>, out: &mut [E]) {
        let last = self.stages.len() - 1;
        let mut out = Some(out);
        let mut saved_slots = slots.saved.iter_mut();
        for segment in &self.segments {
            let (first, plan) = (segment.stages.start, segment.plan);
            let (before, after) = slots.outputs.split_at_mut(first);
            let input = match first {
                0 => input,
                _ => before[first - 1]
                    .as_deref()
                    .expect("a segment's input is kept"),
            };
            // For each chunk, the part of each stage's output slot (`None`: no slot).
            let mut targets = after.iter_mut().map(|slot| slot.as_deref_mut());
            let outputs = segment.stages.clone().map(|i| {
                let target = if i == last {
                    out.take()
                } else {
                    targets.next().expect("a slot per stage")
                };
                (target, per_image(self.dims[i + 1]))
            });
            let parts = plan.parts(outputs.collect());
            // For each chunk, the part of each stage's slot for what it keeps besides.
            let saved = segment.stages.clone().map(|i| {
                let slot = saved_slots.next().expect("a slot per stage");
                (
                    slot.as_deref_mut(),
                    self.stages[i].saved_per_image(self.dims[i]),
                )
            });
            let saved = plan.parts(saved.collect());
            let full = self.chunk_dims(plan.images_of(0).len());
            for i in segment.stages.clone() {
                self.stages[i].prepare_forward(full[i]);
            }
            let threads = Plan::product_threads(plan.chunks());
            parts
                .into_par_iter()
                .zip(saved)
                .enumerate()
                .for_each(|(chunk, (parts, saved))| {
                    let images = plan.images_of(chunk).len();
                    let dims = self.chunk_dims(images);
                    // The values between stages that no slot keeps live as long as their chunk.
                    let mut scratch: Vec<Buffer<E>> = (segment.stages.clone())
                        .zip(&parts)
                        .filter(|(_, part)| part.is_none())
                        .map(|(i, _)| Buffer::reused(len(dims[i + 1])))
                        .collect();
                    let mut scratch = scratch.iter_mut();
                    let mut outputs: Vec<&mut [E]> = parts
                        .into_iter()
                        .map(|part| {
                            part.unwrap_or_else(|| scratch.next().expect("a buffer per stage"))
                        })
                        .collect();
                    let chunk_input = match first {
                        0 => self.input_part(input, plan, chunk),
                        _ => plan.part(input, per_image(dims[first]), chunk),
                    };
                    let stages = segment.stages.clone().enumerate().zip(saved);
                    for ((j, i), saved) in stages {
                        let (done, rest) = outputs.split_at_mut(j);
                        let input = done.last().map_or(chunk_input, |previous| &**previous);
                        self.stages[i].forward(dims[i], input, (rest[0], saved), threads);
                    }
                });
        }
    }

    /// The part of the chain's input `input` of chunk `chunk` of the first segment's `plan`:
    /// the chunk's images, or for a shared first stage those of their observations (the
    /// plan's chunks hold whole observations).
    fn input_part<'a>(&self, input: &'a [E], plan: Plan, chunk: usize) -> &'a [E] {
        let (images, members) = (plan.images_of(chunk), self.stages[0].members());
        let width = per_image(self.dims[0]);
        &input[images.start / members * width..images.end / members * width]
    }

    /// A buffer for the gradient of the input of stage `i` for `images` images, and whether
    /// it is fresh: a stage that writes every value of its input gradient gets it as it
    /// comes, the others zeros to add to.
    fn input_grad(&self, i: usize, images: usize) -> (Buffer<E>, bool) {
        let [_, h, w, c] = self.dims[i];
        let len = images * h * w * c;
        if self.stages[i].writes_input_grad(self.dims[i]) {
            (Buffer::reused(len), true)
        } else {
            (Buffer::zeros(len), false)
        }
    }

    /// The offsets of the parameter gradients of each stage of `segment` in a flat buffer,
    /// and its length.
    fn param_offsets(&self, segment: &Segment) -> (Vec<usize>, usize) {
        let mut total = 0;
        let offsets = self.stages[segment.stages.clone()]
            .iter()
            .map(|stage| {
                total += stage.param_len();
                total - stage.param_len()
            })
            .collect();
        (offsets, total)
    }

    /// Adds the gradient of the chain's input to `grad_x` (when given) for the gradient
    /// `grad_out` of its output, and calls `add_params(i, grads)` with the gradients of the
    /// parameters of each stage `i` that has some (kernel then bias).
    pub(super) fn backward(
        &self,
        values: &Values<'_, E>,
        grad_out: &[E],
        mut grad_x: Option<&mut [E]>,
        mut add_params: impl FnMut(usize, &[E]) -> Result<(), CpuError>,
    ) -> Result<(), CpuError> {
        // The gradient of the output of the segment at hand, from the last one down.
        let mut grad: Option<Buffer<E>> = None;
        for segment in self.segments.iter().rev() {
            let first = segment.stages.start;
            let (mut grad_input, fresh) = match first {
                0 => (None, false),
                _ => {
                    let (buffer, fresh) = self.input_grad(first, self.dims[0][0]);
                    (Some(buffer), fresh)
                }
            };
            let sums = SegmentBackward {
                chain: self,
                segment,
                values,
                grad_out: grad.as_deref().unwrap_or(grad_out),
            }
            .run(grad_input.as_deref_mut().or_else(|| grad_x.take()), fresh);
            let (offsets, _) = self.param_offsets(segment);
            for (i, offset) in segment.stages.clone().zip(offsets) {
                let params = self.stages[i].param_len();
                if params > 0 {
                    add_params(i, &sums[offset..offset + params])?;
                }
            }
            grad = grad_input;
        }
        Ok(())
    }
}

/// The input gradient of one chunk of a segment, when it is computed.
type GradPart<'a, E> = Option<&'a mut [E]>;

/// The backward pass of one segment.
struct SegmentBackward<'a, E: Float> {
    chain: &'a Chain<E>,
    segment: &'a Segment,
    values: &'a Values<'a, E>,
    /// The gradient of the segment's output.
    grad_out: &'a [E],
}

impl<E: Float> SegmentBackward<'_, E> {
    /// Adds the gradient of the segment's input to `grad_input` (writes it, when `fresh`;
    /// computes none without it) and returns the parameter gradients of its stages (flat,
    /// at [`Chain::param_offsets`]).
    fn run(&self, grad_input: Option<&mut [E]>, fresh: bool) -> Buffer<E> {
        let plan = self.segment.plan;
        let (_, params) = self.chain.param_offsets(self.segment);
        let width = per_image(self.chain.dims[self.segment.stages.start]);
        let mut grad_input = grad_input.map(|g| plan.cut(g, width).into_iter());
        let groups: Vec<(Range<usize>, Vec<GradPart<'_, E>>)> = (0..plan.groups())
            .map(|group| {
                let chunks = plan.chunks_of(group);
                let grads = chunks
                    .clone()
                    .map(|_| grad_input.as_mut().and_then(Iterator::next))
                    .collect();
                (chunks, grads)
            })
            .collect();
        let full = self.chain.chunk_dims(plan.images_of(0).len());
        for i in self.segment.stages.clone() {
            let input_grad = i > self.segment.stages.start || grad_input.is_some();
            self.chain.stages[i].prepare_backward(full[i], input_grad);
        }
        let threads = Plan::product_threads(plan.groups());
        let partials: Vec<Buffer<E>> = groups
            .into_par_iter()
            .map(|(chunks, grad_input)| {
                let mut partial = Buffer::zeros(params);
                for (chunk, grad_input) in chunks.zip(grad_input) {
                    self.chunk(chunk, (grad_input, fresh), &mut partial, threads);
                }
                partial
            })
            .collect();
        let mut partials = partials.into_iter();
        let mut sum = partials.next().unwrap_or_else(|| Buffer::zeros(params));
        for partial in partials {
            add_in_parallel(&mut sum, &partial);
        }
        sum
    }

    /// The backward pass of chunk `chunk`: adds to its input gradient `grad_input` (writes
    /// it, when fresh; computes none without it) and to the parameter gradients `params`,
    /// with the products on `threads` threads.
    fn chunk(
        &self,
        chunk: usize,
        (mut grad_input, fresh): (Option<&mut [E]>, bool),
        params: &mut [E],
        threads: usize,
    ) {
        let (chain, segment, plan) = (self.chain, self.segment, self.segment.plan);
        let images = plan.images_of(chunk).len();
        let dims = chain.chunk_dims(images);
        let (offsets, _) = chain.param_offsets(segment);
        // The gradient of the output of the stage at hand, from the last one down.
        let mut grad: Option<Buffer<E>> = None;
        for (j, i) in segment.stages.clone().enumerate().rev() {
            let stage = &chain.stages[i];
            let input = match i {
                0 => chain.input_part(self.values.inputs[0], plan, chunk),
                _ => plan.part(self.values.inputs[i], per_image(dims[i]), chunk),
            };
            let output = self.values.output_of(i);
            let output = if output.is_empty() {
                output
            } else {
                plan.part(output, per_image(dims[i + 1]), chunk)
            };
            let grad_out = match &grad {
                Some(grad) => &grad[..],
                None => plan.part(self.grad_out, per_image(dims[i + 1]), chunk),
            };
            let saved = plan.part(self.values.saved[i], stage.saved_per_image(dims[i]), chunk);
            let stage_params = &mut params[offsets[j]..][..stage.param_len()];
            let (mut stage_grad, fresh_input) = if i > segment.stages.start {
                let (buffer, fresh) = chain.input_grad(i, images);
                (Some(buffer), fresh)
            } else {
                (None, fresh)
            };
            let input_grad = stage_grad.as_deref_mut().or_else(|| grad_input.take());
            stage.backward(
                dims[i],
                (input, output, saved),
                grad_out,
                (input_grad, fresh_input),
                stage_params,
                threads,
            );
            grad = stage_grad;
        }
    }
}

/// What [`Passes::backward`] calls with the parameter gradients of each stage that has
/// some (see [`Chain::backward`]).
pub type AddParams<'a, E> = &'a mut dyn FnMut(usize, &[E]) -> Result<(), CpuError>;

/// The forward and backward passes of chains of `Self` values, as functions of this crate
/// for `f32` and `f64`: the kernels under them are compiled and optimised once, here, rather
/// than in every crate whose generic code runs a chain (a test binary, an example).
pub trait Passes: Sized {
    /// [`Chain::forward`].
    fn forward(chain: &Chain<Self>, input: &[Self], slots: &mut Slots<Self>, out: &mut [Self])
    where
        Self: Float;

    /// [`Chain::backward`].
    fn backward(
        chain: &Chain<Self>,
        values: &Values<'_, Self>,
        grad_out: &[Self],
        grad_x: Option<&mut [Self]>,
        add_params: AddParams<'_, Self>,
    ) -> Result<(), CpuError>
    where
        Self: Float;
}

/// [`Passes`] for each of the element types, by [`Chain`]'s own passes.
macro_rules! passes {
    ($($e:ty),*) => {$(
        impl Passes for $e {
            fn forward(chain: &Chain<$e>, input: &[$e], slots: &mut Slots<$e>, out: &mut [$e]) {
                chain.forward(input, slots, out);
            }

            fn backward(
                chain: &Chain<$e>,
                values: &Values<'_, $e>,
                grad_out: &[$e],
                grad_x: Option<&mut [$e]>,
                add_params: AddParams<'_, $e>,
            ) -> Result<(), CpuError> {
                chain.backward(values, grad_out, grad_x, add_params)
            }
        }
    )*};
}

passes!(f32, f64);

#[cfg(test)]
mod tests {
    use super::super::plan::{Plan, Segment};
    use super::*;
    use crate::chain::{fused, share};
    use crate::conv::ConvStage;
    use crate::inputs::MapMembers;
    use crate::pool::GlobalPool;
    use crate::pool::Pooling;
    use crate::test_values::values;
    use crate::{Activation, ConvSpec, Padding};

    /// A chain of every kind of stage (convolutions with and without relu, strided and with
    /// a 1x1 kernel, 2x2 max pooling, global max pooling) on batches of 7x6 maps.
    fn stages(dev: &Cpu) -> Vec<Stage<f64>> {
        let conv = |[kh, kw, c, n]: [usize; 4], spec, activation, seed| {
            let kernel = dev.tensor_from_vec(values(kh * kw * c * n, seed), (kh, kw, c, n));
            let bias = dev.tensor_from_vec(values(n, seed + 1), (n,));
            Stage::Conv(Box::new(ConvStage::new(&kernel, &bias, spec, activation)))
        };
        let strided = ConvSpec {
            stride: 2,
            padding: Padding::Same,
        };
        vec![
            conv([1, 1, 3, 4], ConvSpec::SAME, Activation::Linear, 10),
            conv([3, 3, 4, 5], ConvSpec::SAME, Activation::Relu, 20),
            Stage::Pool(Pooling::Max2x2),
            conv([3, 2, 5, 6], strided, Activation::Relu, 30),
            Stage::Pool(Pooling::Global(GlobalPool::Max)),
        ]
    }

    /// Output, input gradient and parameter gradients (by stage) of the chain of [`stages`]
    /// on a batch of `batch` images, cut into `segments` (`None`: the chain's own).
    fn run(batch: usize, segments: Option<Vec<Segment>>) -> Vec<Vec<f64>> {
        let dev = Cpu::default();
        let input = values(batch * 7 * 6 * 3, 1);
        run_on(stages(&dev), [batch, 7, 6, 3], &input, segments, true)
    }

    /// Output, input gradient (when `input_grad`; empty otherwise) and parameter gradients
    /// (by stage) of the chain of `stages` on the images `input` read as a batch of sizes
    /// `dims`, cut into `segments` (`None`: the chain's own).
    fn run_on(
        stages: Vec<Stage<f64>>,
        dims: [usize; 4],
        input: &[f64],
        segments: Option<Vec<Segment>>,
        input_grad: bool,
    ) -> Vec<Vec<f64>> {
        let mut chain = Chain::new(stages, dims);
        if let Some(segments) = segments {
            chain = chain.with_segments(segments);
        }
        let mut out = vec![0.0; len(chain.dims[chain.dims.len() - 1])];
        // Without keeping the values for a backward pass: the same output.
        let mut slots = chain.slots(false);
        chain.forward(input, &mut slots, &mut out);
        let inference = out.clone();
        let mut slots = chain.slots(true);
        chain.forward(input, &mut slots, &mut out);
        assert_eq!(inference, out);
        let values_ = slots.values(input, &[]);
        let mut grad_x = vec![0.0; if input_grad { input.len() } else { 0 }];
        let mut params = vec![Vec::new(); chain.stages.len()];
        let grad_out = values(out.len(), 2);
        chain
            .backward(
                &values_,
                &grad_out,
                input_grad.then_some(&mut grad_x[..]),
                |i, grads| {
                    params[i] = grads.to_vec();
                    Ok(())
                },
            )
            .expect("no tape errors");
        [vec![out, grad_x], params].concat()
    }

    /// A relu convolution and the 2x2 max pooling after it made one stage ([`fused`]) give
    /// the results of the two stages apart to the bit (output, input gradient, parameter
    /// gradients), on maps of odd and even sides, in the chain's own chunks, in one and in
    /// chunks of two images.
    #[test]
    fn a_convolution_fused_with_its_pooling_gives_the_results_of_the_two() {
        let dev = Cpu::default();
        let fused_stages = fused(stages(&dev));
        assert_eq!(fused_stages.len(), 4);
        assert!(matches!(fused_stages[1], Stage::ConvPool(_)));
        let batch = 5;
        let cuts = |stages: usize| {
            [
                None,
                Some(vec![Segment {
                    stages: 0..stages,
                    plan: Plan::whole(batch),
                }]),
                Some(vec![Segment {
                    stages: 0..stages,
                    plan: Plan::of_chunks(batch, 2, 2),
                }]),
            ]
        };
        for rows in [7, 8] {
            let dims = [batch, rows, 6, 3];
            let input = values(len(dims), 1);
            for (apart, together) in cuts(5).into_iter().zip(cuts(4)) {
                let what = format!("{rows} rows, {together:?}");
                let want = run_on(stages(&dev), dims, &input, apart, true);
                let got = run_on(fused(stages(&dev)), dims, &input, together, true);
                let params = |mut got: Vec<Vec<f64>>| {
                    let params = got.split_off(2).concat();
                    [got, vec![params]].concat()
                };
                assert_eq!(params(got), params(want), "{what}");
            }
        }
    }

    /// The chain gives the results of one chunk of the whole batch when cut into chunks of
    /// one image, into chunks that do not divide the batch, and into several segments.
    #[test]
    fn every_cut_gives_the_results_of_the_whole_batch() {
        let batch = 7;
        let whole = |stages| Segment {
            stages,
            plan: Plan::whole(batch),
        };
        let chunks = |stages, images, groups| Segment {
            stages,
            plan: Plan::of_chunks(batch, images, groups),
        };
        let want = run(batch, Some(vec![whole(0..5)]));
        let cuts = [
            None,
            Some(vec![chunks(0..5, 1, 1)]),
            Some(vec![chunks(0..5, 3, 2)]),
            Some(vec![chunks(0..2, 2, 3), whole(2..4), chunks(4..5, 4, 1)]),
            Some(vec![chunks(0..3, 5, 1), chunks(3..5, 1, 7)]),
        ];
        for cut in cuts {
            let what = format!("{cut:?}");
            for (got, want) in run(batch, cut).iter().zip(&want) {
                assert_eq!(got.len(), want.len(), "{what}");
                for (g, w) in got.iter().zip(want) {
                    assert!((g - w).abs() < 1e-12, "{what}: {g} vs {w}");
                }
            }
        }
    }

    /// A first stage shared by the members of each observation (each reading the images in
    /// its own cell order) gives the results of the chain on every member's images, however
    /// the batch is cut into chunks of whole observations (f64, to 1e-12): with the 3x3
    /// convolution after it run once per observation too when the orders are motions of
    /// the 7x6 maps (turned by a half turn, flipped, kept), and without when one is not (a
    /// shift that wraps around). The parameter gradients are compared all stages together,
    /// as a shared stage holds two convolutions' parameters.
    #[test]
    fn a_shared_first_stage_gives_the_results_of_every_members_images() {
        let dev = Cpu::default();
        let (observations, cells) = (3, 7 * 6);
        let flipped = (0..cells).map(|j| (j / 6) * 6 + 5 - j % 6).collect();
        let shifted = (0..cells).map(|j| (j + 1) % cells).collect();
        let cases: [(Vec<Vec<usize>>, bool); 2] = [
            (
                vec![(0..cells).rev().collect(), flipped, (0..cells).collect()],
                true,
            ),
            (vec![(0..cells).rev().collect(), shifted], false),
        ];
        for (orders, stacks) in cases {
            let count = orders.len();
            let members = MapMembers::new(cells, orders);
            let base = values(observations * cells * 3, 1);
            let mut every = vec![0.0; count * base.len()];
            members.gather(&base, 3, &mut every);
            let batch = count * observations;
            let flat = |mut got: Vec<Vec<f64>>| {
                let params = got.split_off(2).concat();
                [got, vec![params]].concat()
            };
            let dims = [batch, 7, 6, 3];
            let want = flat(run_on(stages(&dev), dims, &every, None, false));
            let shared = share(stages(&dev), members.clone(), [7, 6]);
            let Stage::Shared(first) = &shared[0] else {
                panic!("the first stage is shared");
            };
            assert_eq!(first.stacks_next(), stacks);
            let last = shared.len();
            let chunks = |stages, images, groups| Segment {
                stages,
                plan: Plan::of_chunks(batch, images, groups),
            };
            let cuts = [
                None,
                Some(vec![chunks(0..last, count, 3)]),
                Some(vec![chunks(0..2, 2 * count, 2), chunks(2..last, 1, 6)]),
            ];
            for cut in cuts {
                let what = format!("{stacks} {cut:?}");
                let shared = share(stages(&dev), members.clone(), [7, 6]);
                let got = flat(run_on(shared, dims, &base, cut, false));
                for (got, want) in got.iter().zip(&want) {
                    assert_eq!(got.len(), want.len(), "{what}");
                    for (g, w) in got.iter().zip(want) {
                        assert!((g - w).abs() < 1e-12, "{what}: {g} vs {w}");
                    }
                }
            }
        }
    }
}
