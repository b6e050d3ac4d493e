//! The kernel of F(2x2, 3x3) transformed, `U = G g Gᵀ`, and the adjoint of that transform
//! for the kernel gradient.

use super::tiles::zip3;
use crate::buffer::Buffer;
use crate::conv::geometry::transpose;
use crate::matmul::{MatRef, Packed};
use crate::simd::vectorized;
use crate::{from_f32, Float};
use rayon::prelude::*;

/// A 3x3 kernel transformed, `U[ξ] = (G g Gᵀ)[ξ]`: 16 `[in, out]` matrices, and where the
/// products keep them packed.
#[derive(Debug)]
pub(in crate::conv) struct Transformed<E: Float> {
    values: Buffer<E>,
    channels: [usize; 2],
    packed: [Packed; 16],
}

impl<E: Float> Transformed<E> {
    /// The transform of `kernel`, of sizes `[3, 3, in, out]` (the Keras layout).
    ///
    /// # Panics
    /// When the kernel is not 3x3 or has another number of values.
    pub(in crate::conv) fn new(kernel: &[E], [kh, kw, c, n]: [usize; 4]) -> Self {
        assert_eq!([kh, kw], [3, 3], "F(2x2, 3x3) takes 3x3 kernels");
        assert_eq!(kernel.len(), 9 * c * n, "a kernel of the given sizes");
        let half = from_f32::<E>(0.5);
        let len = c * n;
        // Row `i` of G applied to three matrices: G's rows are `[1, 0, 0]`, `[1, 1, 1] / 2`,
        // `[1, -1, 1] / 2` and `[0, 0, 1]`.
        let combine = |i: usize, dst: &mut [E], [a, b, e]: [&[E]; 3]| match i {
            0 => dst.copy_from_slice(a),
            1 => zip3(dst, [a, b, e], |_, a, b, e| (a + b + e) * half),
            2 => zip3(dst, [a, b, e], |_, a, b, e| (a - b + e) * half),
            _ => dst.copy_from_slice(e),
        };
        // G g: row `i` of G over the kernel's rows, for each column `x`; then (G g) Gᵀ: row
        // `j` of G over the columns of each row `i`. In runs of the matrices' values on the
        // threads (a large kernel is megabytes; a pass makes it once, before its chunks share
        // the threads), each run's rows of G g staying in the L1 cache between the two.
        let mut values = Buffer::reused(16 * len);
        let runs = runs_of(&mut values, len);
        runs.into_par_iter().for_each(|(at, mut u)| {
            let width = u[0].len();
            let tap = |y: usize, x: usize| &kernel[(y * 3 + x) * len + at..][..width];
            let mut rows = vec![E::zero(); 12 * width];
            vectorized(
                #[inline(always)]
                || {
                    for (ix, row) in rows.chunks_exact_mut(width).enumerate() {
                        let (i, x) = (ix / 3, ix % 3);
                        combine(i, row, [tap(0, x), tap(1, x), tap(2, x)]);
                    }
                    for (xi, u) in u.iter_mut().enumerate() {
                        let (i, j) = (xi / 4, xi % 4);
                        let row = |x: usize| &rows[(3 * i + x) * width..][..width];
                        combine(j, u, [row(0), row(1), row(2)]);
                    }
                },
            );
        });
        Transformed {
            values,
            channels: [c, n],
            packed: Default::default(),
        }
    }

    /// The transform of the flipped kernel (see [`flip`](crate::conv::geometry::flip)), of
    /// sizes `[3, 3, out, in]`, from this one: `G` reversed along its columns is `G` with its
    /// first and last rows swapped, so that element `(i, j)` of the flipped kernel's
    /// transform is element `(s(i), s(j))` of this one transposed, `s` swapping 0 and 3 (the
    /// results those of transforming the flipped kernel, up to rounding). Sixteen transposes,
    /// on the threads.
    pub(in crate::conv) fn flipped(&self) -> Self {
        let [c, n] = self.channels;
        let len = c * n;
        let swap = |i: usize| match i {
            0 => 3,
            3 => 0,
            i => i,
        };
        let mut values = Buffer::reused(16 * len);
        values
            .par_chunks_exact_mut(len)
            .enumerate()
            .for_each(|(xi, u)| {
                let source = 4 * swap(xi / 4) + swap(xi % 4);
                let matrix = &self.values[source * len..][..len];
                transpose(|ci| &matrix[ci * n..][..n], [c, n], u);
            });
        Transformed {
            values,
            channels: [n, c],
            packed: Default::default(),
        }
    }

    /// Its 16 matrices' values, one after the other.
    #[cfg(test)]
    pub(super) fn values(&self) -> &[E] {
        &self.values
    }

    /// Its channels, in and out.
    pub(super) fn channels(&self) -> [usize; 2] {
        self.channels
    }

    /// The product's right operand of element `xi`.
    pub(super) fn matrix(&self, xi: usize) -> MatRef<'_, E> {
        let [c, n] = self.channels;
        MatRef::row_major(&self.values[xi * c * n..][..c * n], c, n).with_packed(&self.packed[xi])
    }
}

/// Values of the matrices of a kernel and of its transform that [`Transformed::new`] and
/// [`add_untransformed`] take at a time (their runs of all matrices stay in the L1 cache).
const RUN: usize = 512;

/// The matrices of `len` values one after the other in `values`, cut into runs of [`RUN`]
/// values: for each run, its first value's index in a matrix and its part of each matrix.
fn runs_of<E>(values: &mut [E], len: usize) -> Vec<(usize, Vec<&mut [E]>)> {
    let mut matrices: Vec<_> = values
        .chunks_exact_mut(len)
        .map(|m| m.chunks_mut(RUN))
        .collect();
    (0..len.div_ceil(RUN))
        .map(|run| {
            let parts = matrices.iter_mut().filter_map(Iterator::next).collect();
            (run * RUN, parts)
        })
        .collect()
}

/// Adds `Gᵀ dU G` of the 16 `[in, out]` matrices `du` to the `[3, 3, in, out]` kernel
/// gradient `kernel_grad`: the adjoint of [`Transformed::new`].
pub(super) fn add_untransformed<E: Float>(du: &[E], [c, n]: [usize; 2], kernel_grad: &mut [E]) {
    let half = from_f32::<E>(0.5);
    // Column `y` of G: its entries in rows 0 to 3.
    let column = |y: usize| -> [E; 4] {
        let (one, zero) = (E::one(), E::zero());
        match y {
            0 => [one, half, half, zero],
            1 => [zero, half, -half, zero],
            _ => [zero, half, half, one],
        }
    };
    let len = c * n;
    // In runs of the matrices' values on the threads (a large kernel's sums are megabytes).
    let runs = runs_of(&mut kernel_grad[..9 * len], len);
    runs.into_par_iter().for_each(|(at, mut taps)| {
        for (tap, grad) in taps.iter_mut().enumerate() {
            let (gy, gx) = (column(tap / 3), column(tap % 3));
            for xi in 0..16 {
                let weight = gy[xi / 4] * gx[xi % 4];
                if weight != E::zero() {
                    let u = &du[xi * len + at..][..grad.len()];
                    vectorized(
                        #[inline(always)]
                        || {
                            for (g, &u) in grad.iter_mut().zip(u) {
                                *g += weight * u;
                            }
                        },
                    );
                }
            }
        }
    });
}
