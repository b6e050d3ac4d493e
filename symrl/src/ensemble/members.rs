//! The members' outputs in the original frame, and their ensembles.

use crate::tensor::{Tensor1, Tensor2, Tensor3};
use dfdx::prelude::*;

/// Every member's action log-probabilities in the original frame, `[B, M, A]`:
/// `log p_m(a | s) = log pi(K_{g_m} a | L_{g_m} s)` under the original mask. Carries the
/// actor's tape.
#[derive(Clone)]
pub struct MemberPolicies<T> {
    log_probs: Tensor3<T>,
}

impl<T: Tape<f32, Cpu>> MemberPolicies<T> {
    pub(crate) fn new(log_probs: Tensor3<T>) -> Self {
        MemberPolicies { log_probs }
    }

    /// Batch size, members and actions.
    pub fn shape(&self) -> (usize, usize, usize) {
        *self.log_probs.shape()
    }

    /// The members' log-probabilities without the tape (for diagnostics and targets).
    pub fn detached(&self) -> Tensor3 {
        self.log_probs.retaped::<NoneTape>()
    }

    /// The ensemble's log-probabilities without the tape, `[B, A]` (behaviour policy
    /// during rollouts; the stop-gradient target of the regularizer).
    pub fn ensemble_detached(&self) -> Tensor2 {
        ensemble_of(self.detached())
    }

    /// The ensemble's log-probabilities `log pi_bar(a | s)`, `[B, A]`, carrying the tape.
    pub fn into_ensemble(self) -> Tensor2<T> {
        ensemble_of(self.log_probs)
    }

    /// Member `m`'s log-probabilities, `[B, A]`, carrying the tape.
    ///
    /// # Panics
    /// When `m` is not a member.
    pub fn into_member(self, m: usize) -> Tensor2<T> {
        let (batch, members, _) = self.shape();
        assert!(m < members, "member {m} of {members}");
        let dev = self.log_probs.device().clone();
        let index = dev.tensor_from_vec(vec![m; batch], (batch,));
        self.log_probs.select(index)
    }

    /// The members' log-probabilities `[B, M, A]`, carrying the tape.
    pub fn into_members(self) -> Tensor3<T> {
        self.log_probs
    }

    /// The policy read out as `readout` says, `[B, A]`, carrying the tape.
    pub fn into_readout(self, readout: Readout) -> Tensor2<T> {
        match readout {
            Readout::Ensemble => self.into_ensemble(),
            Readout::Member(m) => self.into_member(m),
        }
    }

    /// The policy read out as `readout` says and the members' log-probabilities, for a
    /// loss that uses both (the PPO objective and the regularizer). The members carry the
    /// tape and the policy an empty one that joins it: **both must enter the loss**.
    pub fn into_readout_and_members(self, readout: Readout) -> (Tensor2<T>, Tensor3<T>) {
        let twin = MemberPolicies::new(self.log_probs.with_empty_tape());
        (twin.into_readout(readout), self.log_probs)
    }
}

/// Which policy or value a forward pass over the members stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Readout {
    /// The ensemble of all members.
    Ensemble,
    /// Member `m` alone (member 0 is the identity in full ensembles).
    Member(usize),
}

/// `logsumexp_m log p_m - ln M` over axis 1 of `[B, M, A]`.
pub(crate) fn ensemble_of<T: Tape<f32, Cpu>>(log_probs: Tensor3<T>) -> Tensor2<T> {
    let (_, members, _) = *log_probs.shape();
    let ln_m = (members as f32).ln();
    log_probs.logsumexp::<(usize, usize), Axis<1>>() - ln_m
}

/// Every member's value `V(L_{g_m} s)`, `[B, M]`. Carries the critic's tape.
#[derive(Clone)]
pub struct MemberValues<T> {
    values: Tensor2<T>,
}

impl<T: Tape<f32, Cpu>> MemberValues<T> {
    pub(crate) fn new(values: Tensor2<T>) -> Self {
        MemberValues { values }
    }

    /// Batch size and members.
    pub fn shape(&self) -> (usize, usize) {
        *self.values.shape()
    }

    /// The members' values without the tape.
    pub fn detached(&self) -> Tensor2 {
        self.values.retaped::<NoneTape>()
    }

    /// The ensemble value without the tape, `[B]`.
    pub fn ensemble_detached(&self) -> Tensor1 {
        self.detached().mean::<(usize,), Axis<1>>()
    }

    /// The ensemble value `V_bar(s)`, `[B]`, carrying the tape.
    pub fn into_ensemble(self) -> Tensor1<T> {
        self.values.mean::<(usize,), Axis<1>>()
    }

    /// Member `m`'s values, `[B]`, carrying the tape.
    ///
    /// # Panics
    /// When `m` is not a member.
    pub fn into_member(self, m: usize) -> Tensor1<T> {
        let (batch, members) = self.shape();
        assert!(m < members, "member {m} of {members}");
        let dev = self.values.device().clone();
        let index = dev.tensor_from_vec(vec![m; batch], (batch,));
        self.values.select(index)
    }

    /// The members' values `[B, M]`, carrying the tape.
    pub fn into_members(self) -> Tensor2<T> {
        self.values
    }

    /// The value read out as `readout` says, `[B]`, carrying the tape.
    pub fn into_readout(self, readout: Readout) -> Tensor1<T> {
        match readout {
            Readout::Ensemble => self.into_ensemble(),
            Readout::Member(m) => self.into_member(m),
        }
    }

    /// The value read out as `readout` says and the members' values; see
    /// [`MemberPolicies::into_readout_and_members`]: **both must enter the loss**.
    pub fn into_readout_and_members(self, readout: Readout) -> (Tensor1<T>, Tensor2<T>) {
        let twin = MemberValues::new(self.values.with_empty_tape());
        (twin.into_readout(readout), self.values)
    }
}
