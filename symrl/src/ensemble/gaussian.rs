//! Ensembles of diagonal Gaussian policies over continuous actions.
//!
//! The actor's output row for an observation is `[mu_1..mu_D, log_sigma_1..log_sigma_D]`.
//! Member `g` evaluated on `L_g s` is read back into the original frame through the
//! signed permutation `rho(g)` of the action ([`SignedPermutation::of_actions`]): its
//! density `p_g(a | s) = pi(rho(g) a | L_g s)` is the diagonal Gaussian with mean
//! `rho(g)^-1 mu(L_g s)` and the standard deviations permuted the same way (a signed
//! permutation has `|det| = 1`, so no Jacobian enters). With `rho(g) e_i = s_i e_{p(i)}`:
//!
//! ```text
//! mean_i = s_i mu_{p(i)}(L_g s)        log_sigma_i = log_sigma_{p(i)}(L_g s)
//! ```
//!
//! The ensemble is the mixture `pi_E(a | s) = 1/|G| sum_g p_g(a | s)`, the paper's average
//! of probabilities carried over to densities: `log pi_E = logsumexp_g log p_g - ln |G|`.
//! It is exactly equivariant, `pi_E(rho(h) a | L_h s) = pi_E(a | s)`, because
//! `g -> g h` permutes the members.

use super::Readout;
use crate::action::{GroupAction, SignedPermutation};
use crate::group::Group;
use crate::space::BoxAction;
use crate::tensor::{Tensor1, Tensor2, Tensor3};
use dfdx::prelude::*;
use rand::Rng;

/// `ln(2 pi) / 2`.
const HALF_LN_2PI: f32 = 0.918_938_5;

/// The members' Gaussians in the original frame: means and log-standard deviations
/// `[B, M, D]`. Carries the actor's tape: the network's part rides on the log-stds, the
/// means hold a twin with their own read-back, so **a loss must use the log-stds** (every
/// method here does) and the means wherever they matter.
#[derive(Clone)]
pub struct MemberGaussians<T> {
    means: Tensor3<T>,
    log_stds: Tensor3<T>,
}

impl<G: Group> super::Ensemble<G> {
    /// The signed permutation `rho(g)` of every member.
    ///
    /// # Errors
    /// When a member's action on `A` is not a signed permutation keeping the bounds.
    pub fn action_maps<A: BoxAction + GroupAction<G>>(
        &self,
    ) -> Result<Vec<SignedPermutation>, crate::action::NotSignedPermutation> {
        self.elements()
            .iter()
            .map(|&g| SignedPermutation::of_actions::<G, A>(g))
            .collect()
    }

    /// Reads the actor's outputs for a transformed batch (`[B * M, 2 D]`, rows as produced
    /// by [`transform`](Self::transform)) back into the original frame.
    ///
    /// # Panics
    /// When the shapes disagree with `A::dim()` and `M`, or a member does not act on `A` as
    /// a signed permutation (the trainer checks this when it is built).
    pub fn gaussians<A, T>(&self, outputs: Tensor2<T>) -> MemberGaussians<T>
    where
        A: BoxAction + GroupAction<G>,
        T: Tape<f32, Cpu>,
    {
        let (rows, cols) = *outputs.shape();
        let (m, d) = (self.size(), A::dim());
        assert_eq!(
            cols,
            2 * d,
            "a Gaussian actor has 2 x {d} outputs (means, log-stds), got {cols}"
        );
        assert_eq!(
            rows % m,
            0,
            "{rows} rows is not a whole number of {m}-member groups"
        );
        let rhos = self.action_maps::<A>().unwrap_or_else(|e| panic!("{e}"));
        let dev = outputs.device().clone();
        let mut mean_index = Vec::with_capacity(rows * d);
        let mut std_index = Vec::with_capacity(rows * d);
        let mut signs = Vec::with_capacity(rows * d);
        for r in 0..rows {
            let rho = &rhos[r % m];
            for i in 0..d {
                let p = rho.perm().apply(i);
                mean_index.push(p);
                std_index.push(d + p);
                signs.push(rho.signs()[i]);
            }
        }
        let means: Tensor2<T> = outputs
            .with_empty_tape()
            .gather(dev.tensor_from_vec(mean_index, (rows, d)));
        let means = means * dev.tensor_from_vec(signs, (rows, d));
        let log_stds: Tensor2<T> = outputs.gather(dev.tensor_from_vec(std_index, (rows, d)));
        let shape = (rows / m, m, d);
        MemberGaussians {
            means: means.reshape_like(&shape),
            log_stds: log_stds.reshape_like(&shape),
        }
    }
}

/// A diagonal Gaussian per sample, `[B, D]` means and log-stds without the tape: the
/// stop-gradient target of the regularizer.
#[derive(Clone, Debug)]
pub struct GaussianTarget {
    /// The means.
    pub means: Tensor2,
    /// The log-standard deviations.
    pub log_stds: Tensor2,
}

impl<T: Tape<f32, Cpu>> MemberGaussians<T> {
    /// Batch size, members and action dimension.
    pub fn shape(&self) -> (usize, usize, usize) {
        *self.means.shape()
    }

    /// Two copies: the first with an empty tape, the second with the tape. **Both must
    /// enter the loss.**
    pub fn into_twins(self) -> (Self, Self) {
        let twin = MemberGaussians {
            means: self.means.with_empty_tape(),
            log_stds: self.log_stds.with_empty_tape(),
        };
        (twin, self)
    }

    /// The means and log-stds `[B, M, D]`, carrying the tape (on the log-stds).
    pub fn into_parts(self) -> (Tensor3<T>, Tensor3<T>) {
        (self.means, self.log_stds)
    }

    /// Every member's mean and standard deviation without the tape, per sample, read out
    /// as `readout` says (every member of the mixture, or member `m` alone).
    pub fn mixtures(&self, readout: Readout) -> Vec<GaussianMixture> {
        let (batch, members, dim) = self.shape();
        let means = self.means.as_vec();
        let stds: Vec<f32> = self.log_stds.as_vec().iter().map(|l| l.exp()).collect();
        let row = |v: &[f32], b: usize, k: std::ops::Range<usize>| {
            v[(b * members + k.start) * dim..(b * members + k.end) * dim].to_vec()
        };
        let range = match readout {
            Readout::Ensemble => 0..members,
            Readout::Member(m) => m..m + 1,
        };
        (0..batch)
            .map(|b| GaussianMixture {
                dim,
                means: row(&means, b, range.clone()),
                stds: row(&stds, b, range.clone()),
            })
            .collect()
    }

    /// The moment-matched diagonal Gaussian of the mixture, without the tape: mean
    /// `mean_g mu_g` and variance `mean_g sigma_g^2 + mean_g (mu_g - mean)^2` per entry.
    pub fn moment_matched(&self) -> GaussianTarget {
        let means = self.means.retaped::<NoneTape>();
        let log_stds = self.log_stds.retaped::<NoneTape>();
        let shape = *means.shape();
        let mean = means.clone().mean::<(usize, usize), Axis<1>>();
        let spread = (means - mean.clone().broadcast_like::<_, Axis<1>>(&shape)).square();
        let var = ((log_stds * 2.0).exp() + spread).mean::<(usize, usize), Axis<1>>();
        GaussianTarget {
            means: mean,
            log_stds: var.ln() * 0.5,
        }
    }

    /// Every member's log-density of the actions `[B, D]`, `[B, M]`.
    pub fn log_probs(self, actions: &Tensor2) -> Tensor2<T> {
        let shape = self.shape();
        let a = actions.clone().broadcast_like::<_, Axis<1>>(&shape);
        let log_stds = self.log_stds;
        let z = (self.means - a) * log_stds.with_empty_tape().negate().exp();
        (z.square() * -0.5 - log_stds - HALF_LN_2PI).sum::<(usize, usize), Axis<2>>()
    }

    /// Every member's entropy `sum_i (log sigma_i + (1 + ln 2 pi) / 2)`, `[B, M]`.
    pub fn entropies(self) -> Tensor2<T> {
        (self.log_stds + (0.5 + HALF_LN_2PI)).sum::<(usize, usize), Axis<2>>()
    }
}

/// The log-density of the policy `readout` stands for, from the members' `[B, M]`: the
/// mixture's `logsumexp_m - ln M`, or member `m`'s.
pub fn read_log_probs<T: Tape<f32, Cpu>>(members: Tensor2<T>, readout: Readout) -> Tensor1<T> {
    match readout {
        Readout::Ensemble => {
            let ln_m = (members.shape().1 as f32).ln();
            members.logsumexp::<(usize,), Axis<1>>() - ln_m
        }
        Readout::Member(m) => select_member(members, m),
    }
}

/// The entropy estimate of the policy `readout` stands for, from the members' `[B, M]`:
/// for the mixture the mean of the members' entropies, a lower bound of the mixture's
/// entropy (concavity) that is exact when the members agree and at most `ln M` below it;
/// member `m`'s own entropy otherwise.
pub fn read_entropies<T: Tape<f32, Cpu>>(members: Tensor2<T>, readout: Readout) -> Tensor1<T> {
    match readout {
        Readout::Ensemble => members.mean::<(usize,), Axis<1>>(),
        Readout::Member(m) => select_member(members, m),
    }
}

fn select_member<T: Tape<f32, Cpu>>(members: Tensor2<T>, m: usize) -> Tensor1<T> {
    let (batch, count) = *members.shape();
    assert!(m < count, "member {m} of {count}");
    let dev = members.device().clone();
    members.select(dev.tensor_from_vec(vec![m; batch], (batch,)))
}

/// An equal-weight mixture of diagonal Gaussians over `R^dim`, without the tape: the
/// policy of one observation during rollouts and evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianMixture {
    dim: usize,
    means: Vec<f32>,
    stds: Vec<f32>,
}

impl GaussianMixture {
    /// The mixture of the members with `means` and `stds` (`members x dim`, member-major).
    ///
    /// # Panics
    /// When the lengths are not a positive multiple of `dim`, or differ.
    pub fn new(dim: usize, means: Vec<f32>, stds: Vec<f32>) -> Self {
        assert!(dim > 0 && !means.is_empty() && means.len().is_multiple_of(dim));
        assert_eq!(means.len(), stds.len(), "one std per mean");
        GaussianMixture { dim, means, stds }
    }

    /// Number of members.
    pub fn members(&self) -> usize {
        self.means.len() / self.dim
    }

    /// Member `m`'s mean.
    pub fn member_mean(&self, m: usize) -> &[f32] {
        &self.means[m * self.dim..(m + 1) * self.dim]
    }

    /// Member `m`'s standard deviations.
    pub fn member_std(&self, m: usize) -> &[f32] {
        &self.stds[m * self.dim..(m + 1) * self.dim]
    }

    /// The mixture's mean: the average of the members' means (the deterministic action).
    pub fn mean(&self) -> Vec<f32> {
        let k = self.members() as f32;
        (0..self.dim)
            .map(|i| {
                (0..self.members())
                    .map(|m| self.member_mean(m)[i])
                    .sum::<f32>()
                    / k
            })
            .collect()
    }

    /// The mixture's standard deviations per entry: `sqrt(mean_m(s_m^2 + mu_m^2) -
    /// mu^2)`, those of its moment-matched Gaussian (a single member's own).
    pub fn std(&self) -> Vec<f32> {
        let k = self.members() as f64;
        let mean = self.mean();
        (0..self.dim)
            .map(|i| {
                let second: f64 = (0..self.members())
                    .map(|m| {
                        let (mu, s) = (self.member_mean(m)[i], self.member_std(m)[i]);
                        f64::from(s).powi(2) + f64::from(mu).powi(2)
                    })
                    .sum::<f64>()
                    / k;
                (second - f64::from(mean[i]).powi(2)).max(0.0).sqrt() as f32
            })
            .collect()
    }

    /// A draw: a member uniformly, then its Gaussian. One member draws no index.
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<f32> {
        let m = if self.members() > 1 {
            rng.gen_range(0..self.members())
        } else {
            0
        };
        let (mean, std) = (self.member_mean(m), self.member_std(m));
        (0..self.dim)
            .map(|i| mean[i] + std[i] * standard_normal(rng))
            .collect()
    }

    /// `log pi_E(a)`, computed in `f64`: `logsumexp_m log p_m(a) - ln M`.
    pub fn log_prob(&self, action: &[f32]) -> f32 {
        let members: Vec<f64> = (0..self.members())
            .map(|m| {
                let (mean, std) = (self.member_mean(m), self.member_std(m));
                (0..self.dim)
                    .map(|i| {
                        let (s, z) = (
                            f64::from(std[i]),
                            (f64::from(action[i]) - f64::from(mean[i])) / f64::from(std[i]),
                        );
                        -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    })
                    .sum()
            })
            .collect();
        let max = members.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let sum: f64 = members.iter().map(|l| (l - max).exp()).sum();
        (max + sum.ln() - (self.members() as f64).ln()) as f32
    }
}

/// A standard normal draw (Box-Muller).
fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u: f64 = 1.0 - rng.gen::<f64>(); // in (0, 1]
    let v: f64 = rng.gen();
    ((-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()) as f32
}

#[cfg(test)]
mod tests {
    use super::GaussianMixture;

    #[test]
    fn the_std_of_a_mixture_includes_the_spread_of_its_means() {
        let one = GaussianMixture::new(2, vec![0.5, -1.0], vec![0.3, 2.0]);
        assert_eq!(one.std(), [0.3, 2.0]);
        let two = GaussianMixture::new(1, vec![-1.0, 1.0], vec![1.0, 1.0]);
        assert!((two.std()[0] - 2f32.sqrt()).abs() < 1e-6, "{:?}", two.std());
    }
}
