//! Moving data between dfdx tensors, gradients and the plain slices the CPU kernels of this
//! module work on.
//!
//! dfdx 0.13 lends no slice of a tensor's storage outside its own crate, so a custom op copies
//! its inputs out (a `memcpy`, small next to the work of a convolution) and builds its output
//! from a `Vec`. Gradients are reachable mutably through [`Gradients::get_or_alloc_mut`]; a
//! backward pass that needs several of them at once moves them out of the map with
//! [`take_grad`] and back with [`put_grad`]; one that needs the gradient of a tensor whose
//! type it does not know keeps a [`GradSlot`] for it.

use super::buffer::Buffer;
use super::Float;
use dfdx::prelude::*;

/// A gradient buffer of the CPU device as dfdx stores it (it dereferences to a `Vec<E>`).
pub(crate) type GradBuf<E> = <Cpu as Storage<E>>::Vec;

/// The data of a contiguous tensor, copied into a new `Vec` in row-major order.
///
/// Callers make the tensor contiguous first (`ReshapeTo::contiguous`), which is free for
/// tensors that already are; the parameters of this module's layers always are.
pub(crate) fn to_vec<S: Shape, E: Unit, T>(t: &Tensor<S, E, Cpu, T>) -> Vec<E> {
    let mut data = vec![E::default(); t.shape().num_elements()];
    t.copy_into(&mut data);
    data
}

/// The data of a contiguous tensor (see [`to_vec`]), copied into a [`Buffer`].
pub(crate) fn to_buffer<S: Shape, E: Float, T>(t: &Tensor<S, E, Cpu, T>) -> Buffer<E> {
    let mut data = Buffer::reused(t.shape().num_elements());
    t.copy_into(&mut data);
    data
}

/// The gradient buffer of one tensor, allocated on first use, whatever the tensor's shape.
pub(crate) type GradSlot<E> =
    Box<dyn Fn(&mut Gradients<E, Cpu>) -> Result<&mut GradBuf<E>, CpuError> + Send + Sync>;

/// The [`GradSlot`] of `t`.
pub(crate) fn grad_slot<S: Shape, E: Dtype, T>(t: &Tensor<S, E, Cpu, T>) -> GradSlot<E>
where
    Cpu: Device<E>,
{
    let ghost = t.ghost();
    Box::new(move |grads| grads.get_or_alloc_mut(&ghost))
}

/// The values of a gradient buffer.
///
/// (Functions bounded by `Cpu: Device<E>` see `GradBuf<E>` as opaque; this one, without that
/// bound, sees through it.)
pub(crate) fn grad_values<E: Unit>(slot: &mut GradBuf<E>) -> &mut [E] {
    slot
}

/// Moves a gradient out of its slot, leaving the slot empty until [`put_grad`].
pub(crate) fn take_grad<E: Unit>(slot: &mut GradBuf<E>) -> Vec<E> {
    std::mem::take(&mut **slot)
}

/// Puts back a gradient moved out by [`take_grad`].
pub(crate) fn put_grad<E: Unit>(slot: &mut GradBuf<E>, grad: Vec<E>) {
    **slot = grad;
}
