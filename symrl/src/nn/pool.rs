//! Pooling of NHWC maps on the dfdx tape: 2x2 max pooling, and global max and mean pooling
//! over rows and columns.
//!
//! Max pooling picks one input value per output value; its backward pass routes each output
//! gradient to that value. On ties the first maximum in row-major order wins (a valid
//! subgradient; TensorFlow splits the gradient among ties instead, which only differs on
//! exactly equal inputs).

use super::tape::{grad_values, put_grad, take_grad, to_vec};
use super::{Float, MapShape};
use dfdx::prelude::*;

/// A pooling that copies, to each output value `i`, the input value `picks[i]` where
/// `picks = pick(input)`, with the backward pass that adds each output gradient to the
/// gradient of its pick.
fn gather<S: Shape, E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
    out_shape: S,
    pick: impl FnOnce(&[E]) -> Vec<usize>,
) -> Tensor<S, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (x, mut tape) = x.contiguous().split_tape();
    let input = to_vec(&x);
    let picks = pick(&input);
    let out = picks.iter().map(|&i| input[i]).collect();
    let out = x.device().tensor_from_vec(out, out_shape);
    if T::OWNS_TAPE {
        let (x, out) = (x.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let grad_x = grad_values::<E>(grads.get_or_alloc_mut(&x)?);
            for (&i, g) in picks.iter().zip(&grad_out) {
                grad_x[i] += *g;
            }
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}

/// 2x2 max pooling with stride 2, as Keras' `MaxPool2D(2)`: `[B, H, W, C] -> [B, H/2, W/2, C]`
/// rounded down, so that an odd last row or column is dropped.
pub fn max_pool_2x2<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<MapShape, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (b, h, w, c) = *x.shape();
    let (oh, ow) = (h / 2, w / 2);
    gather(x, (b, oh, ow, c), |input| {
        let mut picks = Vec::with_capacity(b * oh * ow * c);
        for image in 0..b {
            for y in 0..oh {
                for x in 0..ow {
                    let top_left = ((image * h + 2 * y) * w + 2 * x) * c;
                    let corners = [
                        top_left,
                        top_left + c,
                        top_left + w * c,
                        top_left + (w + 1) * c,
                    ];
                    let [p0, p1, p2, p3] = corners.map(|at| &input[at..at + c]);
                    picks.extend((0..c).map(|ch| {
                        let (mut best, mut value) = (corners[0] + ch, p0[ch]);
                        for (at, v) in [
                            (corners[1], p1[ch]),
                            (corners[2], p2[ch]),
                            (corners[3], p3[ch]),
                        ] {
                            if v > value {
                                (best, value) = (at + ch, v);
                            }
                        }
                        best
                    }));
                }
            }
        }
        picks
    })
}

/// Images, cells per image and channels of the input of a global pooling.
///
/// # Panics
/// When the maps have no cells.
fn global_dims<E: Dtype, T>(x: &Tensor<MapShape, E, Cpu, T>) -> (usize, usize, usize) {
    let (b, h, w, c) = *x.shape();
    assert!(h * w > 0, "global pooling of maps without cells");
    (b, h * w, c)
}

/// The largest value of each channel over all rows and columns: `[B, H, W, C] -> [B, C]`.
///
/// # Panics
/// When the maps have no cells.
pub fn global_max_pool<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (b, cells, c) = global_dims(&x);
    gather(x, (b, c), |input| {
        let mut picks = Vec::with_capacity(b * c);
        for image in 0..b {
            let first = image * cells * c;
            let mut best: Vec<usize> = (first..first + c).collect();
            for cell in 1..cells {
                let at = first + cell * c;
                for (ch, best) in best.iter_mut().enumerate() {
                    if input[at + ch] > input[*best] {
                        *best = at + ch;
                    }
                }
            }
            picks.extend(best);
        }
        picks
    })
}

/// The mean of each channel over all rows and columns: `[B, H, W, C] -> [B, C]`.
///
/// # Panics
/// When the maps have no cells.
pub fn global_mean_pool<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    let (b, cells, c) = global_dims(&x);
    let scale = E::one() / E::from_usize(cells).expect("a cell count is a float");
    let (x, mut tape) = x.contiguous().split_tape();
    let input = to_vec(&x);
    let mut out = vec![E::zero(); b * c];
    for (image, out) in input.chunks_exact(cells * c).zip(out.chunks_exact_mut(c)) {
        for cell in image.chunks_exact(c) {
            for (o, v) in out.iter_mut().zip(cell) {
                *o += *v;
            }
        }
        for o in out.iter_mut() {
            *o *= scale;
        }
    }
    let out = x.device().tensor_from_vec(out, (b, c));
    if T::OWNS_TAPE {
        let (x, out) = (x.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let grad_x = grad_values::<E>(grads.get_or_alloc_mut(&x)?);
            for (image, g) in grad_x
                .chunks_exact_mut(cells * c)
                .zip(grad_out.chunks_exact(c))
            {
                for cell in image.chunks_exact_mut(c) {
                    for (d, g) in cell.iter_mut().zip(g) {
                        *d += *g * scale;
                    }
                }
            }
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}
