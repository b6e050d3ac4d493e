//! Equivariant ensembles over any network.
//!
//! For a group `G` acting on observations (`L_g`) and on discrete actions (`K_g`), the
//! ensemble of a policy network `pi` and a value network `V` is
//!
//! ```text
//! pi_bar(a | s) = 1/|G| sum_g pi(K_g a | L_g s)      V_bar(s) = 1/|G| sum_g V(L_g s)
//! ```
//!
//! which is equivariant and invariant by construction. The `|G| * B` transformed
//! observations ([`Ensemble::transform`]) make one batch for one forward pass of the network
//! ([`Observation::batch_members`](crate::model::Observation::batch_members) over
//! [`Ensemble::elements`], which holds a map that turns as a grid once);
//! [`Ensemble::policies`] and [`Ensemble::values`] read the network's outputs back into
//! the original frame, apply the original masks, and average probabilities in log space
//! (`logsumexp_g log p_g - ln |G|`, stable and differentiable).
//!
//! For continuous actions the members are diagonal Gaussians read back through the signed
//! permutation `rho(g)` of the action, and the ensemble is their mixture
//! ([`Ensemble::gaussians`], [`MemberGaussians`]; the math is in that module's docs).
//!
//! An ensemble may use a subset of the group ([`Ensemble::random_subset`]): averaged over
//! the draws, its policy is the full ensemble's, at a fraction of the cost for large groups.

mod gaussian;
mod members;

pub use gaussian::{
    read_entropies, read_log_probs, GaussianMixture, GaussianTarget, MemberGaussians,
};
pub use members::{MemberPolicies, MemberValues, Readout};

use crate::action::{GroupAction, Permutation};
use crate::group::Group;
use crate::nn::masked_log_softmax;
use crate::space::DiscreteAction;
use crate::tensor::Tensor2;
use dfdx::prelude::*;
use rand::seq::index::sample;
use rand::Rng;

/// The group elements an ensemble averages over.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ensemble<G: Group> {
    elements: Vec<G>,
}

impl<G: Group> Ensemble<G> {
    /// The ensemble over the whole group, as in the paper.
    pub fn full() -> Self {
        Ensemble {
            elements: G::elements().to_vec(),
        }
    }

    /// The identity alone: the plain network.
    pub fn identity() -> Self {
        Ensemble {
            elements: vec![G::identity()],
        }
    }

    /// The ensemble over the given elements.
    ///
    /// # Panics
    /// When `elements` is empty.
    pub fn over(elements: Vec<G>) -> Self {
        assert!(
            !elements.is_empty(),
            "an ensemble needs at least one element"
        );
        Ensemble { elements }
    }

    /// `k` distinct elements drawn uniformly (all of them when `k >= |G|`).
    pub fn random_subset(k: usize, rng: &mut impl Rng) -> Self {
        let n = G::order();
        if k >= n {
            return Self::full();
        }
        let elements = sample(rng, n, k.max(1))
            .into_iter()
            .map(|i| G::elements()[i])
            .collect();
        Ensemble { elements }
    }

    /// The members' group elements, in member order.
    pub fn elements(&self) -> &[G] {
        &self.elements
    }

    /// Number of members, `M`.
    pub fn size(&self) -> usize {
        self.elements.len()
    }

    /// The transformed observations, member-minor: `out[b * M + m] = obs[b].act(g_m)`.
    pub fn transform<'a, O: GroupAction<G> + 'a>(
        &self,
        obs: impl IntoIterator<Item = &'a O>,
    ) -> Vec<O> {
        obs.into_iter()
            .flat_map(|o| self.elements.iter().map(move |&g| o.act(g)))
            .collect()
    }

    /// For each member `m` and original action `a`, the index of `K_{g_m} a`: the column
    /// of the member's output that holds the original action `a`.
    fn action_columns<A: DiscreteAction + GroupAction<G>>(&self) -> Vec<usize> {
        self.elements
            .iter()
            .flat_map(|&g| Permutation::of_actions::<G, A>(g).images().to_vec())
            .collect()
    }

    /// Reads the actor's logits for a transformed batch (`[B * M, A]`, rows as produced by
    /// [`transform`](Self::transform)) back into the original frame, masks them with the
    /// original masks (`B * A` flags, row-major) and normalises each member.
    ///
    /// # Panics
    /// When the shapes disagree with `A::count()`, `M` and the mask length.
    pub fn policies<A, T>(&self, logits: Tensor2<T>, masks: &[bool]) -> MemberPolicies<T>
    where
        A: DiscreteAction + GroupAction<G>,
        T: Tape<f32, Cpu>,
    {
        let (rows, actions) = *logits.shape();
        let m = self.size();
        assert_eq!(
            actions,
            A::count(),
            "logits have {actions} columns for {} actions",
            A::count()
        );
        assert_eq!(
            rows % m,
            0,
            "{rows} rows is not a whole number of {m}-member groups"
        );
        let batch = rows / m;
        assert_eq!(
            masks.len(),
            batch * actions,
            "one mask flag per action and sample"
        );
        let dev = logits.device().clone();
        let columns = self.action_columns::<A>();
        let index: Vec<usize> = (0..rows)
            .flat_map(|r| {
                columns[(r % m) * actions..(r % m + 1) * actions]
                    .iter()
                    .copied()
            })
            .collect();
        let index = dev.tensor_from_vec(index, (rows, actions));
        let allowed: Vec<bool> = (0..rows)
            .flat_map(|r| {
                masks[(r / m) * actions..(r / m + 1) * actions]
                    .iter()
                    .copied()
            })
            .collect();
        let allowed = dev.tensor_from_vec(allowed, (rows, actions));
        let log_probs =
            masked_log_softmax(logits.gather(index), &allowed).reshape_like(&(batch, m, actions));
        MemberPolicies::new(log_probs)
    }

    /// Reads the critic's values for a transformed batch (`[B * M, 1]`) into `[B, M]`.
    ///
    /// # Panics
    /// When the rows are not a whole number of member groups or there is not one column.
    pub fn values<T: Tape<f32, Cpu>>(&self, values: Tensor2<T>) -> MemberValues<T> {
        let (rows, cols) = *values.shape();
        let m = self.size();
        assert_eq!(cols, 1, "a critic has one output column, got {cols}");
        assert_eq!(
            rows % m,
            0,
            "{rows} rows is not a whole number of {m}-member groups"
        );
        MemberValues::new(values.reshape_like(&(rows / m, m)))
    }
}
