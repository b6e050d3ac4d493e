//! Pooling of NHWC maps on the dfdx tape: 2x2 max pooling, and global max and mean pooling
//! over rows and columns: their kernels, run as stages of a chain (the ops are in
//! `super::ops`).
//!
//! Max pooling picks one input value per output value; its backward pass routes each output
//! gradient to that value, picked again from the input by the same comparisons (or, after a
//! relu, by the picks its forward pass kept: [`max_2x2_of_relu`]). On ties the
//! first maximum in row-major order wins (a valid subgradient; TensorFlow splits the gradient
//! among ties instead, which only differs on exactly equal inputs).

use super::simd::{by_width, vectorized};
use super::Float;
use serde::{Deserialize, Serialize};

/// Pooling of each channel over all rows and columns, `[B, H, W, C] -> [B, C]`: the step
/// from feature maps to a feature vector.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GlobalPool {
    /// The largest value ([`global_max_pool`](super::global_max_pool)), as the reference's
    /// `reduce_max`.
    #[default]
    Max,
    /// The mean ([`global_mean_pool`](super::global_mean_pool)).
    Mean,
}

/// A pooling of NHWC maps: a stage of a chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Pooling {
    /// 2x2 max pooling with stride 2.
    Max2x2,
    /// Over all rows and columns.
    Global(GlobalPool),
}

impl Pooling {
    /// The sizes of the output for an input of sizes `[b, h, w, c]`.
    ///
    /// # Panics
    /// For global pooling of maps without cells.
    pub(crate) fn output_dims(self, [b, h, w, c]: [usize; 4]) -> [usize; 4] {
        match self {
            Pooling::Max2x2 => [b, h / 2, w / 2, c],
            Pooling::Global(_) => {
                assert!(h * w > 0, "global pooling of maps without cells");
                [b, 1, 1, c]
            }
        }
    }

    /// Writes the pooling of `input` (sizes `dims`) into `out`.
    pub(crate) fn forward<E: Float>(self, dims: [usize; 4], input: &[E], out: &mut [E]) {
        let (in_len, out_len) = image_lens(self, dims);
        let c = dims[3];
        per_image(
            (out, out_len),
            [(input, in_len)],
            #[inline(always)]
            |out, [input]| match self {
                Pooling::Max2x2 => max_2x2(dims, input, out, None),
                Pooling::Global(GlobalPool::Max) => {
                    global_max_picks(c, input, |ch, i| out[ch] = input[i]);
                }
                Pooling::Global(GlobalPool::Mean) => {
                    out.fill(E::zero());
                    for cell in input.chunks_exact(c) {
                        add_scaled(out, cell, mean_scale(dims));
                    }
                }
            },
        );
    }

    /// Whether the backward pass writes every value of the input gradient (a 2x2 max
    /// pooling of even sides, a mean), so that it can take a buffer with any values.
    pub(crate) fn writes_input_grad(self, [_, h, w, _]: [usize; 4]) -> bool {
        match self {
            Pooling::Max2x2 => h % 2 == 0 && w % 2 == 0,
            Pooling::Global(GlobalPool::Mean) => true,
            Pooling::Global(GlobalPool::Max) => false,
        }
    }

    /// Adds the gradient of `input` (sizes `dims`) to `grad_input`, for the gradient
    /// `grad_out` of the output; writes it instead when `fresh` (which
    /// [`writes_input_grad`](Self::writes_input_grad) must allow).
    pub(crate) fn backward<E: Float>(
        self,
        dims: [usize; 4],
        (input, grad_out): (&[E], &[E]),
        grad_input: &mut [E],
        fresh: bool,
    ) {
        debug_assert!(!fresh || self.writes_input_grad(dims));
        let (in_len, out_len) = image_lens(self, dims);
        let c = dims[3];
        per_image(
            (grad_input, in_len),
            [(input, in_len), (grad_out, out_len)],
            #[inline(always)]
            |grad_input, [input, grad_out]| match self {
                Pooling::Max2x2 if fresh => {
                    max_2x2_backward::<E, true>(dims, input, grad_out, grad_input)
                }
                Pooling::Max2x2 => max_2x2_backward::<E, false>(dims, input, grad_out, grad_input),
                Pooling::Global(GlobalPool::Max) => {
                    global_max_picks(c, input, |ch, i| grad_input[i] += grad_out[ch]);
                }
                Pooling::Global(GlobalPool::Mean) => {
                    let scale = mean_scale(dims);
                    for cell in grad_input.chunks_exact_mut(c) {
                        if fresh {
                            for (d, &g) in cell.iter_mut().zip(grad_out) {
                                *d = g * scale;
                            }
                        } else {
                            add_scaled(cell, grad_out, scale);
                        }
                    }
                }
            },
        );
    }
}

/// The values of one input image and of one output image of `pooling` on maps of sizes
/// `dims`.
fn image_lens(pooling: Pooling, dims: [usize; 4]) -> (usize, usize) {
    let [_, h, w, c] = dims;
    let [_, oh, ow, _] = pooling.output_dims(dims);
    (h * w * c, oh * ow * c)
}

/// Runs `f` on each image of `dst` and the same image of each source, [`vectorized`]. `dst`
/// and the sources are given with their values per image. `f`, and the functions it calls,
/// are inlined (`#[inline(always)]`) so that they are compiled as part of the vectorized
/// loop.
fn per_image<E: Float, const N: usize>(
    (dst, dst_len): (&mut [E], usize),
    sources: [(&[E], usize); N],
    f: impl Fn(&mut [E], [&[E]; N]),
) {
    if dst_len == 0 {
        return;
    }
    vectorized(
        #[inline(always)]
        || {
            for (image, dst) in dst.chunks_exact_mut(dst_len).enumerate() {
                f(dst, sources.map(|(src, len)| &src[image * len..][..len]));
            }
        },
    );
}

/// `1 / cells` of maps of sizes `dims`.
#[inline(always)]
fn mean_scale<E: Float>([_, h, w, _]: [usize; 4]) -> E {
    E::one() / E::from_usize(h * w).expect("a cell count is a float")
}

/// `dst += scale * src`, element-wise.
#[inline(always)]
fn add_scaled<E: Float>(dst: &mut [E], src: &[E], scale: E) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += *s * scale;
    }
}

/// Calls `f(window, at)` for each output pixel of the 2x2 max pooling of one image of maps
/// of sizes `dims`, in order: `window` the input offsets of its four cells (in row-major
/// order), `at` its output offset. Nested loops over rows and columns, so that no offset
/// costs a division (on the small networks' 4 and 8 channels, one per window cost more
/// than the window's work).
#[inline(always)]
fn each_window(dims: [usize; 4], mut f: impl FnMut([usize; 4], usize)) {
    let [_, h, w, c] = dims;
    let (oh, ow) = (h / 2, w / 2);
    for y in 0..oh {
        for x in 0..ow {
            let top_left = (2 * y * w + 2 * x) * c;
            let below = top_left + w * c;
            f([top_left, top_left + c, below, below + c], (y * ow + x) * c);
        }
    }
}

/// The largest of four values and which of them it is, as a float (0 to 3): the first of
/// the largest on ties. Selects rather than branches, so that loops over it vectorise.
#[inline(always)]
fn first_max<E: Float>(v: [E; 4]) -> (E, E) {
    let (mut max, mut which, mut index) = (v[0], E::zero(), E::zero());
    for &value in &v[1..] {
        index += E::one();
        let larger = value > max;
        max = if larger { value } else { max };
        which = if larger { index } else { which };
    }
    (max, which)
}

/// The 2x2 max pooling of one image of maps of sizes `dims` into `out`, and when `picks` is
/// given the picks of [`max_2x2_of_relu`] into it. `C` channels at a time, as in
/// [`route_2x2`] (a loop over a cell's 4 or 8 channels would not vectorise).
#[inline(always)]
fn max_2x2<E: Float>(dims: [usize; 4], input: &[E], out: &mut [E], picks: Option<&mut [E]>) {
    let c = dims[3];
    let none = E::from_f64(NO_PICK).expect("a small integer is a float");
    by_width!(c, C => {
        let input = input.as_chunks::<C>().0;
        let out = out.as_chunks_mut::<C>().0;
        let mut picks = picks.map(|picks| picks.as_chunks_mut::<C>().0);
        each_window(
            dims,
            #[inline(always)]
            |window, at| {
                for u in 0..c / C {
                    let [a, b, d, e] = window.map(|corner| input[corner / C + u]);
                    let (mut max, mut pick) = ([E::zero(); C], [E::zero(); C]);
                    for i in 0..C {
                        let (m, which) = first_max([a[i], b[i], d[i], e[i]]);
                        max[i] = m;
                        pick[i] = if m > E::zero() { which } else { none };
                    }
                    out[at / C + u] = max;
                    if let Some(picks) = picks.as_deref_mut() {
                        picks[at / C + u] = pick;
                    }
                }
            },
        );
    });
}

/// Adds the gradient of the input of [`max_2x2`] to `grad_input`, or writes it when
/// `FRESH` (every value of an image of even sides).
#[inline(always)]
fn max_2x2_backward<E: Float, const FRESH: bool>(
    dims: [usize; 4],
    input: &[E],
    grad_out: &[E],
    grad_input: &mut [E],
) {
    by_width!(dims[3], C => {
        let input = input.as_chunks::<C>().0;
        route_2x2::<E, FRESH, C>(
            dims,
            grad_out,
            grad_input,
            #[inline(always)]
            |window, _, u| {
                let [a, b, d, e] = window.map(|corner| input[corner / C + u]);
                std::array::from_fn(|i| first_max([a[i], b[i], d[i], e[i]]).1)
            },
        )
    });
}

/// Routes `grad_out` to the cells of each 2x2 window that `pick(window, at, u)` names
/// (for the `C` channels of unit `u` of the window at output offset `at`, each the cell's
/// index 0 to 3 as a float, any other value for none): adds to `grad_input`, or writes it
/// when `FRESH`. `C` channels at a time, for channels a multiple of `C`: on the small
/// networks' 8 and 16 channels, a loop over a cell's channels cost more than its work.
#[inline(always)]
fn route_2x2<E: Float, const FRESH: bool, const C: usize>(
    dims: [usize; 4],
    grad_out: &[E],
    grad_input: &mut [E],
    pick: impl Fn([usize; 4], usize, usize) -> [E; C],
) {
    let units = dims[3] / C;
    let grad_out = grad_out.as_chunks::<C>().0;
    let grad_input = grad_input.as_chunks_mut::<C>().0;
    each_window(
        dims,
        #[inline(always)]
        |window, at| {
            for u in 0..units {
                let which = pick(window, at, u);
                let grad = grad_out[at / C + u];
                let mut cell = E::zero();
                for corner in window {
                    let cell_grad = &mut grad_input[corner / C + u];
                    for ((d, &w), &g) in cell_grad.iter_mut().zip(&which).zip(&grad) {
                        let value = if w == cell { g } else { E::zero() };
                        *d = if FRESH { value } else { *d + value };
                    }
                    cell += E::one();
                }
            }
        },
    );
}

/// The pick of a window whose maximum is not positive in [`max_2x2_of_relu`]: no cell.
const NO_PICK: f64 = 4.0;

/// The 2x2 max pooling of `input` (sizes `dims`), the output of a relu, into `out`, with
/// the picks of its backward pass ([`unpool_2x2_of_relu`]) in `picks` (as many values as
/// `out`): the cell of each window that holds the maximum (0 to 3 in row-major order, the
/// first on ties) when it is positive, no cell when it is zero (the relu's gradient there
/// is zero, whichever cell it came from).
pub(crate) fn max_2x2_of_relu<E: Float>(
    dims: [usize; 4],
    input: &[E],
    out: &mut [E],
    picks: &mut [E],
) {
    let (in_len, out_len) = image_lens(Pooling::Max2x2, dims);
    if out_len == 0 {
        return;
    }
    vectorized(
        #[inline(always)]
        || {
            let images = out
                .chunks_exact_mut(out_len)
                .zip(picks.chunks_exact_mut(out_len));
            for (image, (out, picks)) in images.enumerate() {
                max_2x2(dims, &input[image * in_len..][..in_len], out, Some(picks));
            }
        },
    );
}

/// The gradient of the relu's output `input` of [`max_2x2_of_relu`] (sizes `dims`) taken
/// through the relu too (the gradient of its input), written to `grad_input` (every value
/// when `fresh`, which [`Pooling::writes_input_grad`] must allow; added to otherwise), for
/// the gradient `grad_out` of the output and the pooling's `picks`.
pub(crate) fn unpool_2x2_of_relu<E: Float>(
    dims: [usize; 4],
    (picks, grad_out): (&[E], &[E]),
    grad_input: &mut [E],
    fresh: bool,
) {
    debug_assert!(!fresh || Pooling::Max2x2.writes_input_grad(dims));
    let (in_len, out_len) = image_lens(Pooling::Max2x2, dims);
    per_image(
        (grad_input, in_len),
        [(picks, out_len), (grad_out, out_len)],
        #[inline(always)]
        |grad_input, [picks, grad_out]| {
            by_width!(dims[3], C => {
                let picks = picks.as_chunks::<C>().0;
                let pick = |_, at: usize, u| picks[at / C + u];
                if fresh {
                    route_2x2::<E, true, C>(dims, grad_out, grad_input, pick);
                } else {
                    route_2x2::<E, false, C>(dims, grad_out, grad_input, pick);
                }
            });
        },
    );
}

/// Calls `pick(ch, i)` for each of the `c` channels of one image (`input`), with `i` the
/// index in `input` of the channel's largest value (the first in row-major order on ties).
/// `C` channels at a time over the cells, so that the comparisons vectorise (a loop over one
/// channel's cells reads values `c` apart, one at a time).
#[inline(always)]
fn global_max_picks<E: Float>(c: usize, input: &[E], mut pick: impl FnMut(usize, usize)) {
    by_width!(c, C => {
        for first in (0..c).step_by(C) {
            let mut value: [E; C] = std::array::from_fn(|i| input[first + i]);
            let mut best = [0usize; C];
            for (cell, cells) in input.chunks_exact(c).enumerate().skip(1) {
                let values = &cells[first..][..C];
                for i in 0..C {
                    let larger = values[i] > value[i];
                    value[i] = if larger { values[i] } else { value[i] };
                    best[i] = if larger { cell } else { best[i] };
                }
            }
            for (i, cell) in best.into_iter().enumerate() {
                pick(first + i, cell * c + first + i);
            }
        }
    });
}
