//! The CPU kernels of the convolution: forward and backward passes of a batch (in a chain,
//! one chunk of images) over plain slices, as products whose left operand is gathered in
//! place from the padded input or the dilated output gradient ([`gathered_matmul`]).
//!
//! - Forward: `out = activation(patches · kernel + bias)`, the patches read from the padded
//!   input through the offsets of their corners (one per output pixel) and of their taps.
//! - Kernel gradient: `patchesᵀ · grad`, the same gathered matrix transposed.
//! - Input gradient: the correlation of the dilated output gradient with the flipped kernel
//!   (see [`ConvGeometry::dilate`]), another gathered product, written straight into the
//!   input gradient (no scatter of patch gradients).

use super::{Activation, ConvGeometry};
use crate::nn::buffer::Buffer;
use crate::nn::matmul::{gathered_matmul, Gathered, MatMut, MatRef};
use crate::nn::simd::{vectorized, KernelPath};
use crate::nn::Float;
use std::sync::OnceLock;

/// The parameters of a convolution and the input it reads.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvData<'a, E> {
    /// The NHWC input batch.
    pub input: &'a [E],
    /// The kernel as the `[patch_len, out_channels]` matrix.
    pub kernel: &'a [E],
    /// One bias per output channel.
    pub bias: &'a [E],
    /// The offset tables of the convolution's geometry.
    pub tables: &'a Tables,
    /// The kernels of the products.
    pub path: KernelPath,
}

/// Where the backward pass adds the gradients of a convolution's input, kernel and bias.
#[derive(Debug)]
pub(crate) struct ConvGrads<'a, E> {
    /// Of the input batch.
    pub input: &'a mut [E],
    /// Whether `input` holds no gradient yet: its values are overwritten, not added to.
    pub fresh_input: bool,
    /// Of the kernel.
    pub kernel: &'a mut [E],
    /// Of the bias.
    pub bias: &'a mut [E],
}

/// The input with its padding (see [`ConvGeometry::padded`]): the input itself, or a copy.
fn padded<'a, E: Float>(
    g: &ConvGeometry,
    input: &'a [E],
    copy: &'a mut Option<Buffer<E>>,
) -> &'a [E] {
    if g.is_unpadded() {
        return input;
    }
    let padded = copy.insert(Buffer::reused(g.padded().len(g.batch)));
    g.pad(input, padded);
    padded
}

/// Where the values of a gathered matrix lie: the offsets of its rows (corners) and of its
/// columns (taps from a corner).
#[derive(Debug)]
struct Offsets {
    corners: Vec<usize>,
    taps: Vec<usize>,
}

impl Offsets {
    /// The matrix of these offsets in `data`.
    fn matrix<'a, E>(&'a self, data: &'a [E]) -> Gathered<'a, E> {
        Gathered::new(data, &self.corners, &self.taps)
    }
}

/// The offset tables of the gathered matrices of a convolution of one geometry: of its
/// patches in the padded input, and of its windows in the dilated output gradient (made by
/// the first backward pass).
#[derive(Debug)]
pub(crate) struct Tables {
    patches: Offsets,
    windows: OnceLock<Offsets>,
}

impl Tables {
    /// The tables of `g`.
    pub(crate) fn of(g: &ConvGeometry) -> Self {
        Tables {
            patches: Offsets {
                corners: g.patch_corners(),
                taps: g.padded().taps(g.kernel_rows, g.kernel_cols),
            },
            windows: OnceLock::new(),
        }
    }

    /// The tables of the windows of `g` (the geometry of these tables).
    fn windows(&self, g: &ConvGeometry) -> &Offsets {
        self.windows.get_or_init(|| Offsets {
            corners: g.window_corners(),
            taps: g.dilated().taps(g.kernel_rows, g.kernel_cols),
        })
    }
}

/// `out = activation(conv(input, kernel) + bias)`, NHWC, with the products on `threads`
/// threads.
pub(crate) fn forward<E: Float>(
    g: &ConvGeometry,
    data: ConvData<'_, E>,
    activation: Activation,
    out: &mut [E],
    threads: usize,
) {
    let (m, n, len) = (g.gemm_rows(), g.out_channels, g.patch_len());
    let mut copy = None;
    let input = padded(g, data.input, &mut copy);
    gathered_matmul(
        data.path,
        MatMut::row_major(out, m, n),
        false,
        data.tables.patches.matrix(input),
        MatRef::row_major(data.kernel, len, n),
        threads,
    );
    vectorized(
        #[inline(always)]
        || {
            for row in out.chunks_exact_mut(n) {
                for (o, b) in row.iter_mut().zip(data.bias) {
                    *o = activation.apply(*o + *b);
                }
            }
        },
    );
}

/// Adds the gradients of the input, kernel and bias of [`forward`] for the gradient
/// `grad_out` of its output, with the products on `threads` threads; `flipped` is the
/// kernel of the input gradient's correlation (see [`super::geometry::flip`]), `relu_out`
/// the output when the activation is a relu.
pub(crate) fn backward<E: Float>(
    g: &ConvGeometry,
    data: ConvData<'_, E>,
    flipped: &[E],
    relu_out: Option<&[E]>,
    grad_out: &[E],
    grads: ConvGrads<'_, E>,
    threads: usize,
) {
    let (m, n, len) = (g.gemm_rows(), g.out_channels, g.patch_len());
    if m == 0 || n == 0 {
        return;
    }
    let mut masked = None;
    let grad_out = match relu_out {
        Some(out) => {
            let masked = masked.insert(Buffer::reused(grad_out.len()));
            vectorized(
                #[inline(always)]
                || {
                    for ((m, &g), &o) in masked.iter_mut().zip(grad_out).zip(out) {
                        *m = if o > E::zero() { g } else { E::zero() };
                    }
                },
            );
            &masked[..]
        }
        None => grad_out,
    };
    vectorized(
        #[inline(always)]
        || {
            // Four rows at a time, so that the sums wait less on one another.
            let rows = grad_out.chunks_exact(4 * n);
            let rest = rows.remainder();
            for rows in rows {
                let (r0, rest) = rows.split_at(n);
                let (r1, rest) = rest.split_at(n);
                let (r2, r3) = rest.split_at(n);
                for (j, b) in grads.bias.iter_mut().enumerate() {
                    *b += (r0[j] + r1[j]) + (r2[j] + r3[j]);
                }
            }
            for row in rest.chunks_exact(n) {
                for (b, g) in grads.bias.iter_mut().zip(row) {
                    *b += *g;
                }
            }
        },
    );
    let mut copy = None;
    let input = padded(g, data.input, &mut copy);
    let grad = MatRef::row_major(grad_out, m, n);
    gathered_matmul(
        data.path,
        MatMut::row_major(grads.kernel, len, n),
        true,
        data.tables.patches.matrix(input).t(),
        grad,
        threads,
    );
    let mut dilated = None;
    let dilated: &[E] = if g.is_pointwise() {
        grad_out
    } else {
        let dilated = dilated.insert(Buffer::reused(g.dilated().len(g.batch)));
        g.dilate(grad_out, dilated);
        dilated
    };
    let windows = data.tables.windows(g);
    let c = g.in_channels;
    gathered_matmul(
        data.path,
        MatMut::row_major(grads.input, g.batch * g.in_rows * g.in_cols, c),
        !grads.fresh_input,
        windows.matrix(dilated),
        MatRef::row_major(flipped, windows.taps.len(), c),
        threads,
    );
}

#[cfg(test)]
mod tests {
    use super::super::geometry::flip;
    use super::*;
    use crate::nn::simd::available_paths;
    use crate::nn::test_values::values;
    use crate::nn::{ConvSpec, Padding};
    use KernelPath::Portable;

    /// The reference loops: output, and gradients of input, kernel and bias for `grad_out`
    /// (of the output before the activation).
    fn naive(g: &ConvGeometry, x: &[f64], k: &[f64], grad_out: &[f64]) -> [Vec<f64>; 4] {
        let (c, n) = (g.in_channels, g.out_channels);
        let mut out = vec![0.0; g.gemm_rows() * n];
        let (mut gi, mut gk, mut gb) = (vec![0.0; x.len()], vec![0.0; k.len()], vec![0.0; n]);
        for p in 0..g.gemm_rows() {
            let (image, y, xx) = (
                p / g.out_pixels(),
                p / g.out_cols % g.out_rows,
                p % g.out_cols,
            );
            for o in 0..n {
                gb[o] += grad_out[p * n + o];
            }
            for ky in 0..g.kernel_rows {
                for kx in 0..g.kernel_cols {
                    let iy = (y * g.stride + ky) as isize - g.pad_top as isize;
                    let ix = (xx * g.stride + kx) as isize - g.pad_left as isize;
                    if iy < 0 || ix < 0 || iy as usize >= g.in_rows || ix as usize >= g.in_cols {
                        continue;
                    }
                    let at = ((image * g.in_rows + iy as usize) * g.in_cols + ix as usize) * c;
                    for ci in 0..c {
                        for o in 0..n {
                            let ki = ((ky * g.kernel_cols + kx) * c + ci) * n + o;
                            out[p * n + o] += x[at + ci] * k[ki];
                            gk[ki] += x[at + ci] * grad_out[p * n + o];
                            gi[at + ci] += k[ki] * grad_out[p * n + o];
                        }
                    }
                }
            }
        }
        [out, gi, gk, gb]
    }

    /// Strides 1 to 3, both paddings, odd and even, square and rectangular, 1x1 kernels.
    fn geometries() -> Vec<ConvGeometry> {
        let spec = |stride, padding| ConvSpec { stride, padding };
        vec![
            ConvGeometry::new([3, 6, 7, 3], [3, 3, 3, 4], ConvSpec::SAME),
            ConvGeometry::new([2, 5, 5, 2], [1, 1, 2, 3], ConvSpec::SAME),
            ConvGeometry::new([2, 5, 5, 2], [1, 1, 2, 3], spec(2, Padding::Same)),
            ConvGeometry::new([3, 7, 6, 2], [3, 2, 2, 9], spec(2, Padding::Valid)),
            ConvGeometry::new([2, 6, 5, 3], [2, 2, 3, 17], spec(1, Padding::Same)),
            ConvGeometry::new([1, 8, 9, 5], [3, 3, 5, 2], spec(3, Padding::Same)),
            ConvGeometry::new([2, 4, 6, 1], [4, 3, 1, 3], spec(1, Padding::Valid)),
            // A last input row that the kernel never reads.
            ConvGeometry::new([2, 6, 7, 2], [3, 3, 2, 3], spec(2, Padding::Valid)),
            // Wide and long: products of several panels and runs, `b` copied out.
            ConvGeometry::new([2, 3, 3, 40], [3, 3, 40, 70], ConvSpec::SAME),
        ]
    }

    /// Output and gradients `[out, input, kernel, bias]` through the kernels, in `E`, the
    /// gradients added to halves (the input gradient written over NaNs when `fresh`).
    fn run<E: Float>(
        g: &ConvGeometry,
        path: KernelPath,
        relu: bool,
        (threads, fresh): (usize, bool),
    ) -> [Vec<f64>; 4] {
        let dims = [g.kernel_rows, g.kernel_cols, g.in_channels, g.out_channels];
        let cast = |v: Vec<f64>| {
            v.into_iter()
                .map(|x| E::from_f64(x).unwrap())
                .collect::<Vec<E>>()
        };
        let x = cast(values(g.batch * g.image_len(), 1));
        let k = cast(values(g.patch_len() * g.out_channels, 2));
        let b = cast(values(g.out_channels, 3));
        let flipped = flip(&k, dims);
        let tables = Tables::of(g);
        let data = ConvData {
            input: &x,
            kernel: &k,
            bias: &b,
            tables: &tables,
            path,
        };
        let activation = if relu {
            Activation::Relu
        } else {
            Activation::Linear
        };
        let mut out = vec![E::zero(); g.gemm_rows() * g.out_channels];
        forward(g, data, activation, &mut out, threads);
        let grad_out = cast(values(out.len(), 4));
        let half = E::from_f64(0.5).unwrap();
        let (mut gi, mut gk, mut gb) = (
            vec![if fresh { E::nan() } else { half }; x.len()],
            vec![half; k.len()],
            vec![half; b.len()],
        );
        let grads = ConvGrads {
            input: &mut gi,
            fresh_input: fresh,
            kernel: &mut gk,
            bias: &mut gb,
        };
        backward(
            g,
            data,
            &flipped,
            relu.then_some(&out[..]),
            &grad_out,
            grads,
            threads,
        );
        [out, gi, gk, gb].map(|v| v.iter().map(|x| x.to_f64().unwrap()).collect())
    }

    /// The kernels against the reference loops, in f64 (through `gemm`) and in f32 on every
    /// kernel path this CPU has, on one and two threads, with and without relu.
    #[test]
    fn the_kernels_match_the_reference_loops() {
        let paths = available_paths();
        for g in &geometries() {
            for relu in [false, true] {
                let x = values(g.batch * g.image_len(), 1);
                let k = values(g.patch_len() * g.out_channels, 2);
                let b = values(g.out_channels, 3);
                let [mut out, ..] = naive(g, &x, &k, &vec![0.0; g.gemm_rows() * g.out_channels]);
                for (o, b) in out.iter_mut().zip(b.iter().cycle()) {
                    *o += b;
                }
                let relu_mask: Vec<f64> = out
                    .iter()
                    .map(|&o| if relu && o <= 0.0 { 0.0 } else { 1.0 })
                    .collect();
                let grad_out: Vec<f64> = values(out.len(), 4)
                    .iter()
                    .zip(&relu_mask)
                    .map(|(g, m)| g * m)
                    .collect();
                let [_, gi, gk, gb] = naive(g, &x, &k, &grad_out);
                let out: Vec<f64> = out.iter().zip(&relu_mask).map(|(o, m)| o * m).collect();
                let want = [out, gi, gk, gb].map(|v| v.iter().map(|x| x + 0.0).collect::<Vec<_>>());
                for (threads, fresh) in [(1, false), (2, true)] {
                    let cut = (threads, fresh);
                    let mut results = vec![(Portable, 1e-12, run::<f64>(g, Portable, relu, cut))];
                    for &path in &paths {
                        results.push((path, 1e-4, run::<f32>(g, path, relu, cut)));
                    }
                    for (path, tolerance, got) in results {
                        for (what, (got, want)) in ["output", "input", "kernel", "bias"]
                            .iter()
                            .zip(got.iter().zip(&want))
                        {
                            let offset = match *what {
                                "output" => 0.0,
                                "input" if fresh => 0.0,
                                _ => 0.5,
                            };
                            for (i, (a, w)) in got.iter().zip(want).enumerate() {
                                assert!(
                                    (a - w - offset).abs() < tolerance * w.abs().max(1.0),
                                    "{g:?}, {path:?}, relu {relu}, {threads} threads: \
                                     {what}[{i}] {a} vs {}",
                                    w + offset
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn results_do_not_depend_on_the_threads() {
        let paths = available_paths();
        for g in &geometries() {
            for &path in &paths {
                let f32s = run::<f32>(g, path, true, (1, false));
                assert_eq!(
                    f32s,
                    run::<f32>(g, path, true, (2, false)),
                    "{g:?}, {path:?}"
                );
            }
            assert_eq!(
                run::<f64>(g, Portable, true, (1, false)),
                run::<f64>(g, Portable, true, (3, false)),
                "{g:?}"
            );
        }
    }
}
