//! 2-D convolution of NHWC maps: the shape arithmetic, the im2col + GEMM kernels and the op
//! that records its backward pass on the dfdx tape.
//!
//! With the channels of a cell contiguous, the patch of an output pixel is a few runs of
//! contiguous input values (one per kernel row), and the convolution of a batch is the GEMM
//! `[B*Ho*Wo, Kh*Kw*Cin] x [Kh*Kw*Cin, Cout] -> [B*Ho*Wo, Cout]`, whose result is the NHWC
//! output itself. The kernel is stored as `[Kh, Kw, Cin, Cout]` (the Keras layout), which is
//! that `[Kh*Kw*Cin, Cout]` matrix. The patches are built a cache-sized tile of rows at a
//! time, and the batch is split into one group of images per thread.

use super::matmul::{matmul, MatMut, MatRef};
use super::tape::{grad_values, put_grad, take_grad, to_vec};
use super::{Float, MapShape};
use dfdx::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// How a convolution treats the border of its input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Padding {
    /// Zero padding as Keras' `padding="same"`: the output has `ceil(input / stride)` rows
    /// and columns (the input's size for stride 1); when the padding of an axis is odd, the
    /// extra row or column goes to the bottom or right.
    #[default]
    Same,
    /// No padding, as Keras' `padding="valid"`: `(input - kernel) / stride + 1` rows and
    /// columns, rounded down.
    Valid,
}

/// The stride and padding of a convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ConvSpec {
    /// Step between two output pixels, in input pixels, along both axes (at least 1).
    pub stride: usize,
    /// Border handling.
    pub padding: Padding,
}

impl ConvSpec {
    /// Stride 1 with "same" padding: the output has the size of the input.
    pub const SAME: ConvSpec = ConvSpec {
        stride: 1,
        padding: Padding::Same,
    };
}

/// Every size of one convolution of a batch, resolved from the input and kernel shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ConvGeometry {
    /// Images in the batch.
    pub batch: usize,
    /// Input rows.
    pub in_rows: usize,
    /// Input columns.
    pub in_cols: usize,
    /// Input channels.
    pub in_channels: usize,
    /// Kernel rows.
    pub kernel_rows: usize,
    /// Kernel columns.
    pub kernel_cols: usize,
    /// Output channels (number of kernels).
    pub out_channels: usize,
    /// Stride along both axes.
    pub stride: usize,
    /// Zero rows added above the input.
    pub pad_top: usize,
    /// Zero columns added left of the input.
    pub pad_left: usize,
    /// Output rows.
    pub out_rows: usize,
    /// Output columns.
    pub out_cols: usize,
}

/// Output size and padding before the input along one axis.
fn resolve_axis(input: usize, kernel: usize, spec: ConvSpec) -> (usize, usize) {
    match spec.padding {
        Padding::Same => {
            let out = input.div_ceil(spec.stride);
            let total = ((out.max(1) - 1) * spec.stride + kernel).saturating_sub(input);
            (out, total / 2)
        }
        Padding::Valid => {
            assert!(
                input >= kernel,
                "conv2d with valid padding: a kernel of size {kernel} does not fit an input \
                 of size {input}"
            );
            ((input - kernel) / spec.stride + 1, 0)
        }
    }
}

impl ConvGeometry {
    /// The geometry of convolving an NHWC `input` of shape `[batch, rows, cols, channels]`
    /// with a kernel of shape `[kernel_rows, kernel_cols, in_channels, out_channels]`.
    ///
    /// # Panics
    /// When the channels disagree or are 0, the stride is 0, the kernel is empty, or (valid
    /// padding) the kernel is larger than the input.
    pub fn new(input: [usize; 4], kernel: [usize; 4], spec: ConvSpec) -> Self {
        let [batch, in_rows, in_cols, in_channels] = input;
        let [kernel_rows, kernel_cols, kernel_in, out_channels] = kernel;
        assert!(spec.stride > 0, "conv2d: the stride must be at least 1");
        assert!(
            kernel_rows > 0 && kernel_cols > 0,
            "conv2d: the kernel must have at least one row and column, got {kernel_rows}x{kernel_cols}"
        );
        assert_eq!(
            in_channels, kernel_in,
            "conv2d: the input has {in_channels} channels, the kernel expects {kernel_in}"
        );
        assert!(
            in_channels > 0,
            "conv2d: the input needs at least one channel"
        );
        let (out_rows, pad_top) = resolve_axis(in_rows, kernel_rows, spec);
        let (out_cols, pad_left) = resolve_axis(in_cols, kernel_cols, spec);
        ConvGeometry {
            batch,
            in_rows,
            in_cols,
            in_channels,
            kernel_rows,
            kernel_cols,
            out_channels,
            stride: spec.stride,
            pad_top,
            pad_left,
            out_rows,
            out_cols,
        }
    }

    /// Shape of the NHWC output, `[batch, out_rows, out_cols, out_channels]`.
    pub fn output_shape(&self) -> MapShape {
        (self.batch, self.out_rows, self.out_cols, self.out_channels)
    }

    /// Values in one patch, `kernel_rows * kernel_cols * in_channels`: the inner dimension of
    /// the GEMM.
    pub fn patch_len(&self) -> usize {
        self.kernel_rows * self.kernel_cols * self.in_channels
    }

    /// Rows of the GEMM: output pixels of the whole batch.
    pub fn gemm_rows(&self) -> usize {
        self.batch * self.out_pixels()
    }

    /// Output pixels of one image.
    fn out_pixels(&self) -> usize {
        self.out_rows * self.out_cols
    }

    /// Values of one input image.
    fn image_len(&self) -> usize {
        self.in_rows * self.in_cols * self.in_channels
    }

    /// Whether the patches are the input pixels themselves (a 1x1 kernel, stride 1, no
    /// padding), so that the input is the GEMM's left matrix without copying.
    fn is_pointwise(&self) -> bool {
        self.patch_len() == self.in_channels
            && self.stride == 1
            && (self.out_rows, self.out_cols) == (self.in_rows, self.in_cols)
    }

    /// GEMM rows per tile: enough to amortise the GEMM's setup, few enough that a tile of
    /// patches stays in the L2 cache.
    fn tile_rows<E>(&self) -> usize {
        const TILE_BYTES: usize = 256 * 1024;
        (TILE_BYTES / (self.patch_len() * std::mem::size_of::<E>())).max(256)
    }

    /// How a batch is spread over `threads` threads: tasks of this many whole images (enough
    /// output rows to fill a tile of patches; whole images, so that the input gradients of two
    /// tasks never overlap), and the threads the GEMMs of a task may use (all of them when
    /// the batch makes a single task, otherwise one: the tasks run in parallel).
    fn tasks<E>(&self, threads: usize) -> (usize, usize) {
        let per_task = (self.tile_rows::<E>() / self.out_pixels().max(1)).max(1);
        let gemm_threads = if self.batch > per_task { 1 } else { threads };
        (per_task, gemm_threads)
    }

    /// The GEMM rows of the `rows` output rows from image `first_image` on, and the tiles
    /// they are worked through in.
    fn tiles<E>(
        &self,
        first_image: usize,
        rows: usize,
    ) -> (Range<usize>, impl Iterator<Item = Range<usize>>) {
        let start = first_image * self.out_pixels();
        let rows = start..start + rows;
        let (end, step) = (rows.end, self.tile_rows::<E>());
        let tiles = rows
            .clone()
            .step_by(step)
            .map(move |start| start..(start + step).min(end));
        (rows, tiles)
    }

    /// The output pixel of GEMM row `row`.
    fn out_pixel(&self, row: usize) -> OutPixel {
        let (image, pixel) = (row / self.out_pixels(), row % self.out_pixels());
        OutPixel {
            image,
            y: pixel / self.out_cols,
            x: pixel % self.out_cols,
        }
    }

    /// The output pixel of the GEMM row after that of `p`.
    fn next_pixel(&self, p: OutPixel) -> OutPixel {
        if p.x + 1 < self.out_cols {
            OutPixel { x: p.x + 1, ..p }
        } else if p.y + 1 < self.out_rows {
            OutPixel {
                y: p.y + 1,
                x: 0,
                ..p
            }
        } else {
            OutPixel {
                image: p.image + 1,
                y: 0,
                x: 0,
            }
        }
    }

    /// The input row and column of the top left value of the patch of `p` (negative in the
    /// padding), and whether the whole patch lies inside the input.
    fn patch_corner(&self, p: OutPixel) -> (isize, isize, bool) {
        let top = (p.y * self.stride) as isize - self.pad_top as isize;
        let left = (p.x * self.stride) as isize - self.pad_left as isize;
        let inside = top >= 0
            && left >= 0
            && top as usize + self.kernel_rows <= self.in_rows
            && left as usize + self.kernel_cols <= self.in_cols;
        (top, left, inside)
    }

    /// Calls `run(col, pixel, len)` for each run of values that the patch of `p` copies
    /// from the input: patch values `col..col + len` are the input values
    /// `pixel..pixel + len` (offsets into the batch's NHWC data), one run per kernel row that
    /// meets the input. Patch values outside every run are padding.
    fn patch_runs(&self, p: OutPixel, mut run: impl FnMut(usize, usize, usize)) {
        let c = self.in_channels;
        let (kh, kw) = (self.kernel_rows, self.kernel_cols);
        let (top, left, inside) = self.patch_corner(p);
        let row_len = self.in_cols * c;
        if inside {
            let mut pixel =
                ((p.image * self.in_rows + top as usize) * self.in_cols + left as usize) * c;
            for ky in 0..kh {
                run(ky * kw * c, pixel, kw * c);
                pixel += row_len;
            }
            return;
        }
        let kx_lo = (-left).clamp(0, kw as isize) as usize;
        let kx_hi = (self.in_cols as isize - left).clamp(0, kw as isize) as usize;
        if kx_lo >= kx_hi {
            return;
        }
        let x = (left + kx_lo as isize) as usize;
        for ky in 0..kh {
            let y = top + ky as isize;
            if (0..self.in_rows as isize).contains(&y) {
                run(
                    (ky * kw + kx_lo) * c,
                    ((p.image * self.in_rows + y as usize) * self.in_cols + x) * c,
                    (kx_hi - kx_lo) * c,
                );
            }
        }
    }

    /// The patches of GEMM rows `rows`, one row of `patch_len` values each: for a pointwise
    /// convolution the input itself, otherwise built into `scratch` (im2col).
    fn patches<'a, E: Float>(
        &self,
        input: &'a [E],
        rows: Range<usize>,
        scratch: &'a mut Vec<E>,
    ) -> &'a [E] {
        let len = self.patch_len();
        if self.is_pointwise() {
            return &input[rows.start * len..rows.end * len];
        }
        scratch.resize(rows.len() * len, E::zero());
        let mut p = self.out_pixel(rows.start);
        for patch in scratch.chunks_exact_mut(len) {
            if !self.patch_corner(p).2 {
                patch.fill(E::zero());
            }
            self.patch_runs(p, |col, pixel, n| {
                patch[col..col + n].copy_from_slice(&input[pixel..pixel + n]);
            });
            p = self.next_pixel(p);
        }
        scratch
    }

    /// Adds the gradients of the patches of GEMM rows `rows` to the gradient of the input
    /// images from `first_image` on (col2im).
    fn add_patch_grads<E: Float>(
        &self,
        patch_grads: &[E],
        rows: Range<usize>,
        first_image: usize,
        input_grad: &mut [E],
    ) {
        let len = self.patch_len();
        let offset = first_image * self.image_len();
        let mut p = self.out_pixel(rows.start);
        for patch in patch_grads.chunks_exact(len) {
            self.patch_runs(p, |col, pixel, n| {
                let dst = &mut input_grad[pixel - offset..pixel - offset + n];
                for (d, s) in dst.iter_mut().zip(&patch[col..col + n]) {
                    *d += *s;
                }
            });
            p = self.next_pixel(p);
        }
    }
}

/// An output pixel: the image and the row and column in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct OutPixel {
    image: usize,
    y: usize,
    x: usize,
}

/// `out = conv(input, kernel) + bias` (NHWC), on up to `threads` threads.
fn forward_kernel<E: Float>(
    g: &ConvGeometry,
    input: &[E],
    kernel: &[E],
    bias: &[E],
    out: &mut [E],
    threads: usize,
) {
    let (n, len) = (g.out_channels, g.patch_len());
    let (per_task, gemm_threads) = g.tasks::<E>(threads);
    if out.is_empty() {
        return;
    }
    out.par_chunks_mut(per_task * g.out_pixels() * n)
        .enumerate()
        .for_each_init(Vec::new, |scratch, (task, out)| {
            let (rows, tiles) = g.tiles::<E>(task * per_task, out.len() / n);
            for tile in tiles {
                let (r, local) = (tile.len(), tile.start - rows.start);
                let out_tile = &mut out[local * n..(local + r) * n];
                let patches = g.patches(input, tile, scratch);
                matmul(
                    MatMut::row_major(out_tile, r, n),
                    false,
                    MatRef::row_major(patches, r, len),
                    MatRef::row_major(kernel, len, n),
                    gemm_threads,
                );
                for row in out_tile.chunks_exact_mut(n) {
                    for (o, b) in row.iter_mut().zip(bias) {
                        *o += *b;
                    }
                }
            }
        });
}

/// What the tasks of one thread of `backward_kernel` accumulate (kernel and bias
/// gradients) and reuse (buffers for patches and their gradients).
struct TaskState<E> {
    kernel_grad: Vec<E>,
    bias_grad: Vec<E>,
    patches: Vec<E>,
    patch_grads: Vec<E>,
}

/// Adds the gradients of the input, kernel and bias of `forward_kernel` for the output
/// gradient `grad_out`.
#[allow(clippy::too_many_arguments)]
fn backward_kernel<E: Float>(
    g: &ConvGeometry,
    input: &[E],
    kernel: &[E],
    grad_out: &[E],
    grad_input: &mut [E],
    grad_kernel: &mut [E],
    grad_bias: &mut [E],
    threads: usize,
) {
    let (n, len) = (g.out_channels, g.patch_len());
    let (per_task, gemm_threads) = g.tasks::<E>(threads);
    if grad_input.is_empty() || grad_out.is_empty() {
        return;
    }
    let new_state = || TaskState {
        kernel_grad: vec![E::zero(); len * n],
        bias_grad: vec![E::zero(); n],
        patches: Vec::new(),
        patch_grads: Vec::new(),
    };
    let task = |mut state: TaskState<E>, (task, input_grad): (usize, &mut [E])| {
        let first = task * per_task;
        let images = input_grad.len() / g.image_len();
        let (rows, tiles) = g.tiles::<E>(first, images * g.out_pixels());
        for tile in tiles {
            let (r, local) = (tile.len(), tile.start - rows.start);
            let grad_out_tile = &grad_out[tile.start * n..tile.end * n];
            for row in grad_out_tile.chunks_exact(n) {
                add_assign(&mut state.bias_grad, row);
            }
            let grad_out = MatRef::row_major(grad_out_tile, r, n);
            let patches = g.patches(input, tile.clone(), &mut state.patches);
            matmul(
                MatMut::row_major(&mut state.kernel_grad, len, n),
                true,
                MatRef::row_major(patches, r, len).t(),
                grad_out,
                gemm_threads,
            );
            let kernel_t = MatRef::row_major(kernel, len, n).t();
            if g.is_pointwise() {
                let dst = &mut input_grad[local * len..(local + r) * len];
                matmul(
                    MatMut::row_major(dst, r, len),
                    true,
                    grad_out,
                    kernel_t,
                    gemm_threads,
                );
            } else {
                state.patch_grads.resize(r * len, E::zero());
                matmul(
                    MatMut::row_major(&mut state.patch_grads, r, len),
                    false,
                    grad_out,
                    kernel_t,
                    gemm_threads,
                );
                g.add_patch_grads(&state.patch_grads[..r * len], tile, first, input_grad);
            }
        }
        state
    };
    let sum = |(mut kernel, mut bias): (Vec<E>, Vec<E>), (k, b): (Vec<E>, Vec<E>)| {
        add_assign(&mut kernel, &k);
        add_assign(&mut bias, &b);
        (kernel, bias)
    };
    let (kernel_grad, bias_grad) = grad_input
        .par_chunks_mut(per_task * g.image_len())
        .enumerate()
        .fold(new_state, task)
        .map(|state| (state.kernel_grad, state.bias_grad))
        .reduce_with(sum)
        .expect("a batch with values has a task");
    add_assign(grad_kernel, &kernel_grad);
    add_assign(grad_bias, &bias_grad);
}

/// `dst += src`, element-wise.
fn add_assign<E: Float>(dst: &mut [E], src: &[E]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += *s;
    }
}

/// The sizes of a tensor of rank 4.
fn dims4<S: Shape>(shape: &S, what: &str) -> [usize; 4] {
    let concrete = shape.concrete();
    <[usize; 4]>::try_from(concrete.as_ref()).unwrap_or_else(|_| {
        panic!("conv2d: the {what} must have 4 dimensions, its shape is {shape:?}")
    })
}

/// 2-D convolution of an NHWC batch `x`, plus a bias, recorded on the tape of `x`.
///
/// `kernel` has the sizes `[kernel_rows, kernel_cols, in_channels, out_channels]` and `bias`
/// `out_channels` values; any shape types with those sizes do (the layers use
/// [`ParamDim`](super::ParamDim)s). The output is `[batch, out_rows, out_cols, out_channels]`
/// as [`ConvGeometry`] computes it. Gradients flow to `x`, `kernel` and `bias`. The work runs
/// on the threads of the current rayon pool.
///
/// # Panics
/// When the shapes do not fit together (see [`ConvGeometry::new`]).
pub fn conv2d<E: Float, K: Shape, B: Shape, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
    kernel: &Tensor<K, E, Cpu>,
    bias: &Tensor<B, E, Cpu>,
    spec: ConvSpec,
) -> Tensor<MapShape, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let x = x.contiguous();
    let g = ConvGeometry::new(x.shape().concrete(), dims4(kernel.shape(), "kernel"), spec);
    assert_eq!(
        bias.shape().num_elements(),
        g.out_channels,
        "conv2d: {} kernels need as many biases, got {}",
        g.out_channels,
        bias.shape().num_elements()
    );
    let (x, mut tape) = x.split_tape();
    let input = to_vec(&x);
    let kernel_data = to_vec(kernel);
    let mut out = vec![E::zero(); g.output_shape().num_elements()];
    forward_kernel(
        &g,
        &input,
        &kernel_data,
        &to_vec(bias),
        &mut out,
        super::threads(),
    );
    let out = x.device().tensor_from_vec(out, g.output_shape());
    if T::OWNS_TAPE {
        let (x, kernel, bias, out) = (x.ghost(), kernel.ghost(), bias.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let mut grad_x = take_grad::<E>(grads.get_or_alloc_mut(&x)?);
            let mut grad_kernel = take_grad::<E>(grads.get_or_alloc_mut(&kernel)?);
            backward_kernel(
                &g,
                &input,
                &kernel_data,
                &grad_out,
                &mut grad_x,
                &mut grad_kernel,
                grad_values::<E>(grads.get_or_alloc_mut(&bias)?),
                super::threads(),
            );
            put_grad::<E>(grads.get_or_alloc_mut(&kernel)?, grad_kernel);
            put_grad::<E>(grads.get_or_alloc_mut(&x)?, grad_x);
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}
