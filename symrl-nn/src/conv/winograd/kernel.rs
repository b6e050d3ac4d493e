//! The kernel of F(2x2, 3x3) transformed, `U = G g Gᵀ`, and the adjoint of that transform
//! for the kernel gradient.

use super::tiles::zip3;
use crate::buffer::Buffer;
use crate::matmul::{MatRef, Packed};
use crate::simd::vectorized;
use crate::{from_f32, Float};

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
        let tap = |y: usize, x: usize| &kernel[(y * 3 + x) * len..][..len];
        // G g: row `i` of G over the kernel's rows, for each column `x`; then (G g) Gᵀ: row
        // `j` of G over the columns of each row `i`. Not on the threads: this runs in a
        // chunk's pass, where the other threads wait for it.
        let mut rows = vec![E::zero(); 12 * len];
        let mut values = Buffer::reused(16 * len);
        vectorized(
            #[inline(always)]
            || {
                for (ix, row) in rows.chunks_exact_mut(len).enumerate() {
                    let (i, x) = (ix / 3, ix % 3);
                    combine(i, row, [tap(0, x), tap(1, x), tap(2, x)]);
                }
                for (xi, u) in values.chunks_exact_mut(len).enumerate() {
                    let (i, j) = (xi / 4, xi % 4);
                    let row = |x: usize| &rows[(3 * i + x) * len..][..len];
                    combine(j, u, [row(0), row(1), row(2)]);
                }
            },
        );
        Transformed {
            values,
            channels: [c, n],
            packed: Default::default(),
        }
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
    let matrices: Vec<&[E]> = du.chunks_exact(c * n).collect();
    for (tap, grad) in kernel_grad.chunks_exact_mut(c * n).enumerate().take(9) {
        let (gy, gx) = (column(tap / 3), column(tap % 3));
        for xi in 0..16 {
            let weight = gy[xi / 4] * gx[xi % 4];
            if weight != E::zero() {
                for (g, &u) in grad.iter_mut().zip(matrices[xi]) {
                    *g += weight * u;
                }
            }
        }
    }
}
