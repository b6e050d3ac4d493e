//! The CPU kernels of the convolution: forward and backward passes over plain slices.

use super::{Activation, ConvGeometry};
use crate::nn::matmul::{matmul, MatMut, MatRef};
use crate::nn::Float;
use rayon::prelude::*;

/// `out = activation(conv(input, kernel) + bias)` (NHWC), on up to `threads` threads.
pub(super) fn forward_kernel<E: Float>(
    g: &ConvGeometry,
    input: &[E],
    kernel: &[E],
    bias: &[E],
    activation: Activation,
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
                        *o = activation.apply(*o + *b);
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

/// Adds the gradients of the input, kernel and bias of `forward_kernel` without its
/// activation, for the gradient `grad_out` of its output before the activation.
#[allow(clippy::too_many_arguments)]
pub(super) fn backward_kernel<E: Float>(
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
