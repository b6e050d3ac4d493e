//! The CPU kernels of the convolution: forward and backward passes of a batch (in a chain,
//! one chunk of images) over plain slices, a tile of GEMM rows at a time. The tiles run in
//! order; the GEMMs of a tile may use several threads.

use super::{Activation, ConvGeometry};
use crate::nn::buffer::Buffer;
use crate::nn::matmul::{matmul, MatMut, MatRef};
use crate::nn::Float;

/// The parameters of a convolution and the input it reads.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvData<'a, E> {
    /// The NHWC input batch.
    pub input: &'a [E],
    /// The kernel as the `[patch_len, out_channels]` matrix.
    pub kernel: &'a [E],
    /// One bias per output channel.
    pub bias: &'a [E],
}

/// Where the backward pass adds the gradients of a convolution's input, kernel and bias.
#[derive(Debug)]
pub(crate) struct ConvGrads<'a, E> {
    /// Of the input batch.
    pub input: &'a mut [E],
    /// Of the kernel.
    pub kernel: &'a mut [E],
    /// Of the bias.
    pub bias: &'a mut [E],
}

/// How the kernels work through a batch: tiles of this many GEMM rows (output pixels),
/// whose patches are built into one buffer, and the threads each GEMM may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Tiling {
    /// GEMM rows per tile (at least 1).
    pub rows: usize,
    /// Threads of a GEMM (1: the caller runs other work in parallel).
    pub threads: usize,
}

/// The patch buffer of a tile of `tiling` for `g`: none when the input is the patches.
fn patch_buffer<E: Float>(g: &ConvGeometry, tiling: Tiling) -> Buffer<E> {
    let rows = tiling.rows.min(g.gemm_rows());
    Buffer::reused(if g.is_pointwise() {
        0
    } else {
        rows * g.patch_len()
    })
}

/// `out = activation(conv(input, kernel) + bias)`, NHWC.
pub(crate) fn forward<E: Float>(
    g: &ConvGeometry,
    tiling: Tiling,
    data: ConvData<'_, E>,
    activation: Activation,
    out: &mut [E],
) {
    let (n, len) = (g.out_channels, g.patch_len());
    let mut patches = patch_buffer(g, tiling);
    for tile in g.tiles(tiling.rows) {
        let r = tile.len();
        let out = &mut out[tile.start * n..tile.end * n];
        let tile_patches = g.patches(data.input, tile, &mut patches);
        matmul(
            MatMut::row_major(out, r, n),
            false,
            MatRef::row_major(tile_patches, r, len),
            MatRef::row_major(data.kernel, len, n),
            tiling.threads,
        );
        for row in out.chunks_exact_mut(n) {
            for (o, b) in row.iter_mut().zip(data.bias) {
                *o = activation.apply(*o + *b);
            }
        }
    }
}

/// Adds the gradients of the input, kernel and bias of [`forward`] for the gradient
/// `grad_out` of its output; `relu_out` is the output when the activation is a relu.
pub(crate) fn backward<E: Float>(
    g: &ConvGeometry,
    tiling: Tiling,
    data: ConvData<'_, E>,
    relu_out: Option<&[E]>,
    grad_out: &[E],
    grads: ConvGrads<'_, E>,
) {
    let (n, len) = (g.out_channels, g.patch_len());
    let mut patches = patch_buffer(g, tiling);
    let mut patch_grads = patch_buffer(g, tiling);
    let rows = tiling.rows.min(g.gemm_rows());
    let mut masked = Buffer::reused(if relu_out.is_some() { rows * n } else { 0 });
    let kernel_t = MatRef::row_major(data.kernel, len, n).t();
    for tile in g.tiles(tiling.rows) {
        let r = tile.len();
        let tile_grad = &grad_out[tile.start * n..tile.end * n];
        let tile_grad = match relu_out {
            Some(out) => {
                let masked = &mut masked[..r * n];
                let out = &out[tile.start * n..tile.end * n];
                for ((m, &g), &o) in masked.iter_mut().zip(tile_grad).zip(out) {
                    *m = if o > E::zero() { g } else { E::zero() };
                }
                &*masked
            }
            None => tile_grad,
        };
        for row in tile_grad.chunks_exact(n) {
            for (b, g) in grads.bias.iter_mut().zip(row) {
                *b += *g;
            }
        }
        let tile_grad = MatRef::row_major(tile_grad, r, n);
        let tile_patches = g.patches(data.input, tile.clone(), &mut patches);
        matmul(
            MatMut::row_major(grads.kernel, len, n),
            true,
            MatRef::row_major(tile_patches, r, len).t(),
            tile_grad,
            tiling.threads,
        );
        if g.is_pointwise() {
            let dst = &mut grads.input[tile.start * len..tile.end * len];
            let dst = MatMut::row_major(dst, r, len);
            matmul(dst, true, tile_grad, kernel_t, tiling.threads);
        } else {
            let tile_patch_grads = &mut patch_grads[..r * len];
            let dst = MatMut::row_major(tile_patch_grads, r, len);
            matmul(dst, false, tile_grad, kernel_t, tiling.threads);
            g.add_patch_grads(tile_patch_grads, tile, grads.input);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{ConvSpec, Padding};

    /// Values in `[-1, 1)` from a fixed sequence.
    fn values(n: usize, seed: usize) -> Vec<f64> {
        (0..n)
            .map(|i| ((i * 7919 + seed * 104_729) % 2001) as f64 / 1000.0 - 1.0)
            .collect()
    }

    /// Output and gradients (input, kernel, bias) of a convolution in tiles of `rows` rows.
    fn run(g: &ConvGeometry, rows: usize, relu: bool) -> [Vec<f64>; 4] {
        let (n, len) = (g.out_channels, g.patch_len());
        let (input, kernel, bias) = (
            values(g.batch * g.image_len(), 1),
            values(len * n, 2),
            values(n, 3),
        );
        let data = ConvData {
            input: &input,
            kernel: &kernel,
            bias: &bias,
        };
        let activation = if relu {
            Activation::Relu
        } else {
            Activation::Linear
        };
        let tiling = Tiling { rows, threads: 1 };
        let mut out = vec![0.0; g.gemm_rows() * n];
        forward(g, tiling, data, activation, &mut out);
        let grad_out = values(out.len(), 4);
        let (mut gi, mut gk, mut gb) = (vec![0.5; input.len()], vec![0.5; len * n], vec![0.5; n]);
        let grads = ConvGrads {
            input: &mut gi,
            kernel: &mut gk,
            bias: &mut gb,
        };
        let relu_out = relu.then_some(&out[..]);
        backward(g, tiling, data, relu_out, &grad_out, grads);
        [out, gi, gk, gb]
    }

    /// Tiles of one row, of sizes that divide neither an image nor the batch, of one image,
    /// and of the whole batch give the results of the default tiles.
    #[test]
    fn every_tiling_gives_the_default_results() {
        let strided = ConvSpec {
            stride: 2,
            padding: Padding::Valid,
        };
        let geometries = [
            ConvGeometry::new([5, 6, 7, 3], [3, 3, 3, 4], ConvSpec::SAME),
            ConvGeometry::new([4, 5, 5, 2], [1, 1, 2, 3], ConvSpec::SAME),
            ConvGeometry::new([5, 7, 6, 2], [3, 2, 2, 3], strided),
        ];
        for g in &geometries {
            for relu in [false, true] {
                let want = run(g, g.tile_rows::<f64>(), relu);
                let pixels = g.out_pixels();
                for rows in [1, 7, pixels, pixels + 3, g.gemm_rows()] {
                    let got = run(g, rows, relu);
                    for (what, (got, want)) in ["output", "input", "kernel", "bias"]
                        .iter()
                        .zip(got.iter().zip(&want))
                    {
                        for (a, b) in got.iter().zip(want) {
                            assert!(
                                (a - b).abs() < 1e-12,
                                "{g:?}, tiles of {rows}, relu {relu}: {what} {a} vs {b}"
                            );
                        }
                    }
                }
            }
        }
    }
}
