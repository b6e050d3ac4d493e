//! Visiting a model's tensors in dfdx's order, without dfdx's visitor plumbing: the one
//! place that walks a `TensorCollection` read-only (the optimiser's gradient pass, the
//! workers' gradient sums, the weights' hash).

use dfdx::nn::tensor_collection::{
    RecursiveWalker, TensorCollection, TensorOptions, TensorVisitor, ViewTensorRef,
};
use dfdx::prelude::*;

/// What is done with each tensor of a model.
pub(crate) trait EachTensor {
    /// Visits `t`; `trained` when the optimiser updates it.
    ///
    /// # Errors
    /// The CPU device's (it does not fail).
    fn tensor<S: Shape>(&mut self, trained: bool, t: &Tensor<S, f32, Cpu>) -> Result<(), CpuError>;
}

/// Calls `visitor` on every tensor of `model`, trained or not, in dfdx's visiting order.
pub(crate) fn each_tensor<M: TensorCollection<f32, Cpu>>(model: &M, visitor: &mut impl EachTensor) {
    struct Adapter<'a, V>(&'a mut V);
    impl<V: EachTensor> TensorVisitor<f32, Cpu> for Adapter<'_, V> {
        type Viewer = ViewTensorRef;
        type Err = CpuError;
        type E2 = f32;
        type D2 = Cpu;

        fn visit<S: Shape>(
            &mut self,
            opts: TensorOptions<S, f32, Cpu>,
            t: &Tensor<S, f32, Cpu>,
        ) -> Result<Option<Tensor<S, f32, Cpu>>, Self::Err> {
            self.0.tensor(opts.do_gradient_update, t)?;
            Ok(None)
        }
    }
    M::iter_tensors(&mut RecursiveWalker {
        m: model,
        f: &mut Adapter(visitor),
    })
    .expect("the CPU device does not fail");
}
