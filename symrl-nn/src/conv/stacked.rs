//! One convolution for all the members of an ensemble batch whose maps are moved copies of
//! one map (rotated, flipped: [`Motion`]).
//!
//! Member `m` reads the held map `x` with its cell `p` taken from `x`'s cell
//! `A_m p + t_m`. A convolution of stride 1 whose padding is the same on every side
//! commutes with such a move once its kernel moves too: the output of member `m` at `p` is
//! the convolution of `x` by the kernel `K_m` at `A_m p + t_m`, with `K_m[A_m d] = W[d]`
//! for every tap `d` (taken from the kernel's centre). So the members' convolutions are
//! one convolution of the held maps by the members' kernels side by side (the output
//! channels of member `m` are the `m`-th block), each block then copied in its member's
//! cell order: the products of `M` members on `B` maps are one product of `B` rows by
//! `M` times the columns, and the patches are read once instead of `M` times.

use super::{Activation, ConvSpec, ConvStage};
use crate::buffer::Buffer;
use crate::Float;

/// How a member's cell order moves the cells of a map: the images of a step along the rows
/// and of one along the columns (unit vectors `[rows, cols]`, one per axis), so that the
/// member's cell `(r, c)` is the held map's `t + r * row_step + c * col_step`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Motion {
    row_step: [isize; 2],
    col_step: [isize; 2],
}

impl Motion {
    /// The motion of the cell order `order` (row-major cells of a `rows` x `cols` map, cell
    /// `j` read from `order[j]`), when it is one: every cell moved by the same rotation or
    /// reflection of the axes and a shift, the map onto itself. On a map of one row (or
    /// column) the other axis's step cannot be seen and is taken straight (a kernel's other
    /// rows read padding only).
    pub(crate) fn of_order(order: &[usize], rows: usize, cols: usize) -> Option<Self> {
        let at = |j: usize| [(order[j] / cols) as isize, (order[j] % cols) as isize];
        if order.len() != rows * cols || order.is_empty() {
            return None;
        }
        let origin = at(0);
        let step = |j: usize| {
            let to = at(j);
            [to[0] - origin[0], to[1] - origin[1]]
        };
        let unit = |[a, b]: [isize; 2]| a.abs() + b.abs() == 1;
        let (row_step, col_step) = match (rows > 1, cols > 1) {
            (true, true) => (step(cols), step(1)),
            (false, true) => ([1, 0], step(1)),
            (true, false) => (step(1), [0, 1]),
            (false, false) => ([1, 0], [0, 1]),
        };
        let crossed = row_step[0] * col_step[0] + row_step[1] * col_step[1];
        if !unit(row_step) || !unit(col_step) || crossed != 0 {
            return None;
        }
        let motion = Motion { row_step, col_step };
        let fits = (0..rows * cols).all(|j| {
            let [r, c] = motion.apply([(j / cols) as isize, (j % cols) as isize]);
            let [r, c] = [origin[0] + r, origin[1] + c];
            (0..rows as isize).contains(&r)
                && (0..cols as isize).contains(&c)
                && order[j] == r as usize * cols + c as usize
        });
        fits.then_some(motion)
    }

    /// Whether it turns rows into columns.
    fn swaps_axes(&self) -> bool {
        self.row_step[0] == 0
    }

    /// The offset `[rows, cols]` of the held map that the member's offset `d` reads.
    fn apply(&self, [r, c]: [isize; 2]) -> [isize; 2] {
        [
            r * self.row_step[0] + c * self.col_step[0],
            r * self.row_step[1] + c * self.col_step[1],
        ]
    }
}

/// For each member (block of the stacked kernel) and each value of the kernel `[kh, kw,
/// c, n]`, in order, the index of its copy in the stacked kernel `[kh, kw, c, M * n]`.
fn stacked_indices(
    [kh, kw, c, n]: [usize; 4],
    motions: &[Motion],
) -> impl Iterator<Item = usize> + '_ {
    let centre = [(kh / 2) as isize, (kw / 2) as isize];
    let members = motions.len();
    motions.iter().enumerate().flat_map(move |(m, motion)| {
        (0..kh * kw).flat_map(move |tap| {
            let d = [
                (tap / kw) as isize - centre[0],
                (tap % kw) as isize - centre[1],
            ];
            let [r, s] = motion.apply(d);
            let moved = (r + centre[0]) as usize * kw + (s + centre[1]) as usize;
            (0..c * n).map(move |v| {
                let (ci, co) = (v / n, v % n);
                (moved * c + ci) * members * n + m * n + co
            })
        })
    })
}

/// A convolution of the members' batch as one convolution of the held maps by the
/// members' kernels side by side ([`StackedConv::new`]).
pub(crate) struct StackedConv<E: Float> {
    /// The convolution by the stacked kernel, without activation.
    conv: ConvStage<E>,
    /// For each member and each value of the original kernel (member-major), the index of
    /// its copy in the stacked kernel.
    copies: Vec<usize>,
    /// The number of members.
    members: usize,
}

impl<E: Float> StackedConv<E> {
    /// The convolutions of `conv` of each member's maps (one per motion, in order) as one
    /// convolution of the held maps: kernels side by side, the bias repeated, without
    /// activation (the caller applies it to each member's copy). `None` when `conv` does
    /// not commute with the motions: a stride other than 1, padding not the same on every
    /// side (valid padding, or an even kernel side), or a motion that swaps the axes of a
    /// kernel that is not square.
    pub(crate) fn new(conv: &ConvStage<E>, motions: &[Motion]) -> Option<Self> {
        let [kh, kw, c, n] = conv.kernel_dims;
        let commutes = conv.spec == ConvSpec::SAME
            && kh % 2 == 1
            && kw % 2 == 1
            && (kh == kw || !motions.iter().any(Motion::swaps_axes));
        if !commutes || motions.is_empty() {
            return None;
        }
        let copies: Vec<usize> = stacked_indices(conv.kernel_dims, motions).collect();
        let mut kernel = Buffer::reused(copies.len());
        let originals = conv.kernel.iter().cycle();
        for (&to, &value) in copies.iter().zip(originals) {
            kernel[to] = value;
        }
        let dims = [kh, kw, c, n * motions.len()];
        let stacked = ConvStage::of_values(
            kernel,
            dims,
            conv.bias.repeat(motions.len()),
            (ConvSpec::SAME, Activation::Linear),
            None,
        );
        Some(StackedConv {
            conv: stacked,
            copies,
            members: motions.len(),
        })
    }

    /// The convolution by the stacked kernel.
    pub(crate) fn conv(&self) -> &ConvStage<E> {
        &self.conv
    }

    /// Adds the gradient of the stacked parameters `stacked` (kernel then bias) to `into`
    /// (the original convolution's kernel then bias): the adjoint of the stacking, the
    /// members summed in order.
    pub(crate) fn fold(&self, stacked: &[E], into: &mut [E]) {
        let (stacked_kernel, stacked_bias) = stacked.split_at(self.copies.len());
        let (into_kernel, into_bias) = into.split_at_mut(self.copies.len() / self.members);
        for copies in self.copies.chunks_exact(into_kernel.len()) {
            for (g, &at) in into_kernel.iter_mut().zip(copies) {
                *g += stacked_kernel[at];
            }
        }
        for block in stacked_bias.chunks_exact(into_bias.len()) {
            for (b, &g) in into_bias.iter_mut().zip(block) {
                *b += g;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell order of the map `rows` x `cols` read through `f` (the held cell of each
    /// member cell `(r, c)`).
    fn order(rows: usize, cols: usize, f: impl Fn(usize, usize) -> (usize, usize)) -> Vec<usize> {
        (0..rows * cols)
            .map(|j| {
                let (r, c) = f(j / cols, j % cols);
                r * cols + c
            })
            .collect()
    }

    #[test]
    fn the_rotations_and_reflections_of_a_map_are_motions_and_other_orders_are_not() {
        let (n, m) = (4, 3);
        let square: [&dyn Fn(usize, usize) -> (usize, usize); 4] = [
            &|r, c| (r, c),
            &|r, c| (c, n - 1 - r),
            &|r, c| (n - 1 - r, n - 1 - c),
            &|r, c| (c, r),
        ];
        let steps = [
            ([1, 0], [0, 1]),
            ([0, -1], [1, 0]),
            ([-1, 0], [0, -1]),
            ([0, 1], [1, 0]),
        ];
        for (f, (row_step, col_step)) in square.iter().zip(steps) {
            let motion = Motion::of_order(&order(n, n, f), n, n);
            assert_eq!(motion, Some(Motion { row_step, col_step }));
        }
        let flipped = Motion::of_order(&order(n, m, |r, c| (r, m - 1 - c)), n, m);
        assert_eq!(
            flipped,
            Some(Motion {
                row_step: [1, 0],
                col_step: [0, -1]
            })
        );
        // A shift that wraps around, two cells swapped, a wrong length: no motion.
        let wrapped = order(n, n, |r, c| (r, (c + 1) % n));
        let mut swapped = order(n, n, |r, c| (r, c));
        swapped.swap(5, 6);
        for bad in [wrapped, swapped, vec![0, 1, 2]] {
            assert_eq!(Motion::of_order(&bad, n, n), None, "{bad:?}");
        }
        // One row: the column step alone is seen.
        assert!(Motion::of_order(&[2, 1, 0], 1, 3).is_some());
    }

    /// The held cell of member cell `(r, c)` under each rotation and reflection of an
    /// `rows` x `cols` map that keeps its shape (all of D4 on a square map).
    fn symmetries(rows: usize, cols: usize) -> Vec<Vec<usize>> {
        let (h, w) = (rows - 1, cols - 1);
        let count = if rows == cols { 8 } else { 4 };
        (0..count)
            .map(|k| {
                order(rows, cols, |r, c| match k {
                    0 => (r, c),
                    1 => (h - r, c),
                    2 => (r, w - c),
                    3 => (h - r, w - c),
                    4 => (c, r),
                    5 => (c, w - r),
                    6 => (h - c, r),
                    _ => (h - c, w - r),
                })
            })
            .collect()
    }

    /// For every rotation and reflection keeping the map's shape, kernels of odd sides (3x3,
    /// 5x5, 1x3, 3x1) and maps square and not: block `m` of the stacked convolution of the
    /// held maps, read in member `m`'s cell order, is the convolution of member `m`'s maps
    /// (f64, to 1e-12); a kernel that is not square is refused with motions that swap the
    /// axes.
    #[test]
    fn the_stacked_convolution_is_each_members_convolution_in_its_cell_order() {
        let dev = dfdx::prelude::Cpu::default();
        use dfdx::prelude::TensorFromVec;
        let value = |i: usize, seed: f64| ((i as f64 + seed) * 0.7137).sin();
        for (rows, cols) in [(5, 5), (4, 6)] {
            let orders = symmetries(rows, cols);
            let motions: Vec<Motion> = orders
                .iter()
                .map(|o| Motion::of_order(o, rows, cols).expect("a motion"))
                .collect();
            for [kh, kw, c, n] in [[3, 3, 2, 3], [5, 5, 2, 2], [1, 3, 2, 2], [3, 1, 1, 2]] {
                let kernel: Vec<f64> = (0..kh * kw * c * n).map(|i| value(i, 1.0)).collect();
                let bias: Vec<f64> = (0..n).map(|i| value(i, 2.0)).collect();
                let conv = ConvStage::new(
                    &dev.tensor_from_vec(kernel, (kh, kw, c, n)),
                    &dev.tensor_from_vec(bias, (n,)),
                    ConvSpec::SAME,
                    Activation::Linear,
                );
                let Some(stacked) = StackedConv::new(&conv, &motions) else {
                    assert!(kh != kw && rows == cols, "{kh}x{kw} on {rows}x{cols}");
                    continue;
                };
                let (images, cells, m) = (2, rows * cols, motions.len());
                let held: Vec<f64> = (0..images * cells * c).map(|i| value(i, 3.0)).collect();
                let dims = [images, rows, cols, c];
                let mut got = vec![0.0; images * cells * m * n];
                let stacked = stacked.conv();
                stacked.forward(&stacked.geometry(dims), &held, &mut got, 1);
                for (member, order) in orders.iter().enumerate() {
                    let moved: Vec<f64> = (0..images * cells * c)
                        .map(|i| {
                            let (b, j, ch) = (i / (cells * c), i / c % cells, i % c);
                            held[(b * cells + order[j]) * c + ch]
                        })
                        .collect();
                    let mut want = vec![0.0; images * cells * n];
                    conv.forward(&conv.geometry(dims), &moved, &mut want, 1);
                    for (i, want) in want.iter().enumerate() {
                        let (b, j, ch) = (i / (cells * n), i / n % cells, i % n);
                        let at = ((b * cells + order[j]) * m + member) * n + ch;
                        let what = format!("{kh}x{kw} on {rows}x{cols}, member {member}, {i}");
                        assert!((got[at] - want).abs() < 1e-12, "{what}");
                    }
                }
            }
        }
    }

    /// `fold_stacked` is the adjoint of `stacked`: `<stacked(W), G> = <W, fold(G)>` for
    /// kernels and gradients of distinct values, under four motions of a 3x3 kernel.
    #[test]
    fn folding_is_the_adjoint_of_stacking() {
        let dev = dfdx::prelude::Cpu::default();
        use dfdx::prelude::TensorFromVec;
        let dims = [3, 3, 2, 3];
        let len: usize = dims.iter().product();
        let kernel: Vec<f64> = (0..len).map(|i| (i as f64 * 0.37).sin()).collect();
        let bias = vec![0.5, -1.0, 2.0];
        let conv = ConvStage::new(
            &dev.tensor_from_vec(kernel.clone(), (3, 3, 2, 3)),
            &dev.tensor_from_vec(bias.clone(), (3,)),
            ConvSpec::SAME,
            Activation::Relu,
        );
        let motions = [
            Motion {
                row_step: [1, 0],
                col_step: [0, 1],
            },
            Motion {
                row_step: [0, -1],
                col_step: [1, 0],
            },
            Motion {
                row_step: [-1, 0],
                col_step: [0, 1],
            },
            Motion {
                row_step: [0, 1],
                col_step: [1, 0],
            },
        ];
        let stacked = StackedConv::new(&conv, &motions).expect("a 3x3 same convolution");
        let (k, b) = (stacked.conv().kernel.len(), stacked.conv().bias.len());
        assert_eq!((k, b), (4 * len, 12));
        let grad: Vec<f64> = (0..k + b).map(|i| (i as f64 * 0.71).cos()).collect();
        let mut folded = vec![0.0; len + 3];
        stacked.fold(&grad, &mut folded);
        let stacked = stacked.conv();
        let values: Vec<f64> = stacked
            .kernel
            .iter()
            .chain(&stacked.bias)
            .copied()
            .collect();
        let left: f64 = values.iter().zip(&grad).map(|(v, g)| v * g).sum();
        let right: f64 = kernel
            .iter()
            .chain(&bias)
            .zip(&folded)
            .map(|(v, g)| v * g)
            .sum();
        assert!((left - right).abs() < 1e-12, "{left} vs {right}");
        // The identity's block is the kernel itself; the turned one moves the centre row.
        for (tap, ci, co) in [(0, 0, 0), (4, 1, 2), (7, 0, 1)] {
            let at = |t: usize, m: usize| (t * 2 + ci) * 12 + m * 3 + co;
            let original = kernel[(tap * 2 + ci) * 3 + co];
            assert_eq!(stacked.kernel[at(tap, 0)], original);
        }
        // Member 2 flips the rows: tap (0, 0) goes to (2, 0).
        assert_eq!(stacked.kernel[(6 * 2) * 12 + 2 * 3], kernel[0]);
        // Even kernels, valid padding, strides: no stacking.
        let even = ConvStage::new(
            &dev.tensor_from_vec(vec![0.0; 2 * 2], (2, 2, 1, 1)),
            &dev.tensor_from_vec(vec![0.0], (1,)),
            ConvSpec::SAME,
            Activation::Linear,
        );
        assert!(StackedConv::new(&even, &motions).is_none());
    }
}
