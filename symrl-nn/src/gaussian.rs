//! A Gaussian policy head with state-independent log-standard deviations.

use super::param::{new_param, zeros, ParamDim, Shape1};
use super::Float;
use dfdx::prelude::*;

/// Wraps a network that outputs the means of a diagonal Gaussian, `[B, D]`, and appends
/// `D` learned log-standard deviations that do not depend on the state: its outputs are
/// `[B, 2 D]`, means then log-stds, the layout of a continuous actor (CleanRL's
/// `actor_logstd`, initialised to zero). Its parameters, as dfdx visits them: `net.*` and
/// `log_std`.
///
/// For state-dependent standard deviations use a network with `2 D` outputs directly.
#[derive(Clone, Debug)]
pub struct GaussianHead<N, E: Dtype = f32, D: Storage<E> = Cpu> {
    /// The network of the means.
    pub net: N,
    /// One log-standard deviation per action entry.
    pub log_std: Tensor<Shape1, E, D>,
}

impl<N, E: Float> GaussianHead<N, E, Cpu>
where
    Cpu: Device<E>,
{
    /// `net` (with `dim` outputs) and `dim` log-stds of zero (standard deviations of 1).
    pub fn new(dev: &Cpu, net: N, dim: usize) -> Self {
        GaussianHead {
            net,
            log_std: new_param(dev, (ParamDim(dim),), zeros),
        }
    }
}

impl<N, E: Dtype, D: Storage<E>> GaussianHead<N, E, D> {
    /// The action dimension `D`.
    pub fn dim(&self) -> usize {
        self.log_std.shape().0 .0
    }

    /// The means' outputs followed by the log-stds, `[B, M + D]` for `M` means (`2 D` when
    /// the wrapped network fits), on the means' tape.
    pub fn append_log_stds<T: Tape<E, D>>(
        &self,
        means: Tensor<(usize, usize), E, D, T>,
    ) -> Tensor<(usize, usize), E, D, T>
    where
        D: Device<E>,
    {
        let (batch, dim) = (means.shape().0, self.dim());
        // Same id as the parameter, so that its gradient lands on it.
        let log_std = self
            .log_std
            .retaped::<T>()
            .reshape_like(&(dim,))
            .broadcast_like::<_, Axis<0>>(&(batch, dim));
        (means, log_std).concat_along(Axis::<1>)
    }
}

impl<N, E, D> TensorCollection<E, D> for GaussianHead<N, E, D>
where
    N: TensorCollection<E, D>,
    E: Float,
    D: Device<E>,
{
    type To<E2: Dtype, D2: Device<E2>> = GaussianHead<N::To<E2, D2>, E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        visitor.visit_fields(
            (
                Self::module("net", |h| &h.net, |h| &mut h.net),
                Self::tensor(
                    "log_std",
                    |h| &h.log_std,
                    |h| &mut h.log_std,
                    TensorOptions::reset_with(zeros),
                ),
            ),
            |(net, log_std)| GaussianHead { net, log_std },
        )
    }
}
