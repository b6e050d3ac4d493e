//! Adam with element-wise gradient clipping, a guard against non-finite gradients, and a
//! state that can be saved and restored (dfdx's own Adam keeps its moments private, so a
//! resumed run could not continue exactly).

use crate::visit::{each_tensor, EachTensor};
use dfdx::nn::tensor_collection::{
    RecursiveWalker, TensorCollection, TensorOptions, TensorVisitor, ViewTensorMut,
};
use dfdx::prelude::*;
use serde::{Deserialize, Serialize};

/// Why an optimiser step was refused. The model is left untouched.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A gradient element is NaN or infinite.
    #[error("gradient of parameter tensor {tensor} is not finite; the update was skipped")]
    NonFiniteGradient {
        /// Index of the parameter tensor in the model's visiting order.
        tensor: usize,
    },
    /// The optimiser state was made for a model with other parameter sizes.
    #[error("optimiser state does not fit the model: {0}")]
    StateMismatch(String),
}

/// The saved state of [`Adam`]: step count and both moments of every parameter tensor, in
/// the model's visiting order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamState {
    /// Steps taken.
    pub t: i32,
    /// First moments.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
}

/// Adam (Kingma and Ba), betas 0.9 and 0.999, epsilon 1e-8 as Keras and dfdx, with every
/// gradient element clipped to `[-clip, clip]` first (as the reference clips).
#[derive(Clone, Debug)]
pub struct Adam {
    cfg: AdamConfig,
    clip: Option<f32>,
    state: AdamState,
}

impl Adam {
    /// Adam with learning rate `lr` and element-wise clipping to `[-clip, clip]` (`None`:
    /// no clipping).
    pub fn new(lr: f64, clip: Option<f32>) -> Self {
        Adam {
            cfg: AdamConfig {
                lr,
                ..AdamConfig::default()
            },
            clip,
            state: AdamState::default(),
        }
    }

    /// Sets the learning rate of the next steps.
    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// The learning rate.
    pub fn lr(&self) -> f64 {
        self.cfg.lr
    }

    /// The state to save.
    pub fn state(&self) -> &AdamState {
        &self.state
    }

    /// Restores a saved state (checked against the model at the next step).
    pub fn set_state(&mut self, state: AdamState) {
        self.state = state;
    }

    /// Clips the gradients of `model` in `grads` and applies one Adam step.
    ///
    /// # Errors
    /// When a gradient element is not finite, or the state belongs to another model; the
    /// model is not changed then.
    pub fn step<M: TensorCollection<f32, Cpu>>(
        &mut self,
        model: &mut M,
        grads: &mut Gradients<f32, Cpu>,
    ) -> Result<(), StepError> {
        // First pass: clip the gradients in place, record their sizes, find non-finite
        // elements.
        let (clip, mut sizes, mut non_finite) = (self.clip, Vec::new(), None);
        for_each_gradient(&*model, grads, |grad| {
            if non_finite.is_none() && grad.iter().any(|g| !g.is_finite()) {
                non_finite = Some(sizes.len());
            }
            if let Some(c) = clip {
                for g in grad.iter_mut() {
                    *g = g.clamp(-c, c);
                }
            }
            sizes.push(grad.len());
        });
        if let Some(tensor) = non_finite {
            return Err(StepError::NonFiniteGradient { tensor });
        }
        if self.state.m.is_empty() {
            self.state.m = sizes.iter().map(|&n| vec![0.0; n]).collect();
            self.state.v = self.state.m.clone();
        }
        let fits = |moments: &[Vec<f32>]| {
            moments.len() == sizes.len() && moments.iter().zip(&sizes).all(|(m, &n)| m.len() == n)
        };
        if !fits(&self.state.m) || !fits(&self.state.v) {
            return Err(StepError::StateMismatch(format!(
                "{} moment tensors for a model with {} parameter tensors",
                self.state.m.len(),
                sizes.len()
            )));
        }
        self.state.t += 1;
        let mut update = Update {
            cfg: &self.cfg,
            t: self.state.t,
            state: &mut self.state,
            grads: &*grads,
            index: 0,
        };
        M::iter_tensors(&mut RecursiveWalker {
            m: model,
            f: &mut update,
        })
        .expect("the CPU device does not fail");
        Ok(())
    }
}

/// Calls `f` on the gradient in `grads` of each trained tensor of `model`, in visiting
/// order (zeros are allocated for a tensor that has none).
pub(crate) fn for_each_gradient<M: TensorCollection<f32, Cpu>>(
    model: &M,
    grads: &mut Gradients<f32, Cpu>,
    f: impl FnMut(&mut [f32]),
) {
    struct Visit<'a, F> {
        grads: &'a mut Gradients<f32, Cpu>,
        f: F,
    }
    impl<F: FnMut(&mut [f32])> EachTensor for Visit<'_, F> {
        fn tensor<S: Shape>(
            &mut self,
            trained: bool,
            t: &Tensor<S, f32, Cpu>,
        ) -> Result<(), CpuError> {
            if trained {
                (self.f)(self.grads.get_or_alloc_mut(t)?);
            }
            Ok(())
        }
    }
    each_tensor(model, &mut Visit { grads, f });
}

/// Second pass: the Adam update with dfdx's kernel and our moments.
struct Update<'a> {
    cfg: &'a AdamConfig,
    t: i32,
    state: &'a mut AdamState,
    grads: &'a Gradients<f32, Cpu>,
    index: usize,
}

impl TensorVisitor<f32, Cpu> for Update<'_> {
    type Viewer = ViewTensorMut;
    type Err = <Cpu as HasErr>::Err;
    type E2 = f32;
    type D2 = Cpu;

    fn visit<S: Shape>(
        &mut self,
        opts: TensorOptions<S, f32, Cpu>,
        p: &mut Tensor<S, f32, Cpu>,
    ) -> Result<Option<Tensor<S, f32, Cpu>>, Self::Err> {
        if !opts.do_gradient_update {
            return Ok(None);
        }
        let grad = self.grads.get(p).as_vec();
        let i = self.index;
        self.index += 1;
        let mut values = p.as_vec();
        adam_update(
            self.cfg,
            self.t,
            &mut values,
            &mut self.state.m[i],
            &mut self.state.v[i],
            &grad,
        );
        p.copy_from(&values);
        Ok(None)
    }
}

/// One Adam step on plain slices, in the same arithmetic as dfdx's CPU kernel.
fn adam_update(
    cfg: &AdamConfig,
    t: i32,
    param: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    grad: &[f32],
) {
    let [b1, b2] = cfg.betas.map(|x| x as f32);
    let (eps, lr) = (cfg.eps as f32, cfg.lr as f32);
    let (c1, c2) = ((1.0 - b1.powi(t)).recip(), (1.0 - b2.powi(t)).recip());
    for (((p, &g), m), v) in param
        .iter_mut()
        .zip(grad)
        .zip(m.iter_mut())
        .zip(v.iter_mut())
    {
        *m = *m * b1 + g * (1.0 - b1);
        *v = *v * b2 + g.powi(2) * (1.0 - b2);
        *p -= lr * (*m * c1) / ((*v * c2).sqrt() + eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_dfdx_adam_without_clipping() {
        let dev = Cpu::default();
        let mut ours: Tensor<Rank1<3>, f32, _> = dev.tensor([1.0, -2.0, 0.5]);
        let mut theirs = ours.clone();
        let mut adam = Adam::new(1e-2, None);
        let mut reference = dfdx::optim::Adam::new(
            &theirs,
            AdamConfig {
                lr: 1e-2,
                ..Default::default()
            },
        );
        for _ in 0..5 {
            let mut g = (ours.leaky_trace() * 3.0).square().sum().backward();
            adam.step(&mut ours, &mut g).unwrap();
            let g = (theirs.leaky_trace() * 3.0).square().sum().backward();
            reference.update(&mut theirs, &g).unwrap();
        }
        assert_eq!(ours.array(), theirs.array());
        assert_eq!(adam.state().t, 5);
    }

    #[test]
    fn clips_each_element_and_refuses_non_finite_gradients() {
        let dev = Cpu::default();
        let mut w: Tensor<Rank1<2>, f32, _> = dev.tensor([1.0, 1.0]);
        let mut grads = (w.leaky_trace() * dev.tensor([100.0, 0.5]))
            .sum()
            .backward();
        let mut adam = Adam::new(1.0, Some(1.0));
        adam.step(&mut w, &mut grads).unwrap();
        assert_eq!(grads.get(&w).array(), [1.0, 0.5]);
        let before = w.array();
        let mut bad = (w.leaky_trace() * dev.tensor([f32::NAN, 1.0]))
            .sum()
            .backward();
        assert_eq!(
            adam.step(&mut w, &mut bad),
            Err(StepError::NonFiniteGradient { tensor: 0 })
        );
        assert_eq!(w.array(), before);
        assert_eq!(adam.state().t, 1);
    }

    #[test]
    fn restored_state_continues_identically_and_mismatch_is_an_error() {
        let dev = Cpu::default();
        let start: Tensor<Rank1<2>, f32, _> = dev.tensor([0.3, -0.7]);
        let loss =
            |w: &Tensor<Rank1<2>, f32, Cpu>| (w.leaky_trace() - 0.1).square().sum().backward();
        let (mut a, mut opt_a) = (start.clone(), Adam::new(0.05, Some(1.0)));
        for _ in 0..3 {
            let mut g = loss(&a);
            opt_a.step(&mut a, &mut g).unwrap();
        }
        let (mut b, mut opt_b) = (a.clone(), Adam::new(0.05, Some(1.0)));
        opt_b.set_state(opt_a.state().clone());
        for _ in 0..3 {
            let mut g = loss(&a);
            opt_a.step(&mut a, &mut g).unwrap();
            let mut g = loss(&b);
            opt_b.step(&mut b, &mut g).unwrap();
        }
        assert_eq!(a.array(), b.array());
        let mut other: Tensor<Rank1<3>, f32, _> = dev.zeros();
        let mut g = other.leaky_trace().sum().backward();
        assert!(matches!(
            opt_b.step(&mut other, &mut g),
            Err(StepError::StateMismatch(_))
        ));
    }
}
