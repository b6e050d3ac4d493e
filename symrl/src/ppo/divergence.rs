//! Telling a diverging run from a healthy one by the statistics of its updates.
//!
//! A learning rate far too high does not always make a loss NaN (which the trainer itself
//! refuses): the policy can collapse while the losses stay finite and only the KL estimate
//! turns NaN or huge. [`check_update`] looks at every statistic of an update and returns a
//! [`DivergenceError`] naming the first one out of bounds, so that a training loop can stop
//! before it writes a checkpoint of the diverged networks.

use super::report::UpdateStats;

/// Bounds beyond which an update counts as diverged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DivergenceLimits {
    /// The largest magnitude of a loss or regularizer. Healthy runs stay many orders of
    /// magnitude below the default, 1e6 (advantages are normalised; the Huber critic loss
    /// grows linearly).
    pub max_abs_loss: f32,
    /// The largest estimated KL divergence between the updated policy and the behaviour
    /// policy, in nats. Clipped PPO keeps it near the clip range's scale (typically below
    /// 0.1); the default, 1, means the policy was thrown far from the one that collected
    /// the data.
    pub max_approx_kl: f32,
}

impl Default for DivergenceLimits {
    fn default() -> Self {
        DivergenceLimits {
            max_abs_loss: 1e6,
            max_approx_kl: 1.0,
        }
    }
}

/// An update whose statistics show that training diverged.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "training diverged in iteration {iteration}: {statistic} is {value}{}; the run stopped \
     before checkpointing these weights, so its newest checkpoint, if any, predates the \
     divergence; lower the learning rates (`ppo.actor_lr`, `ppo.critic_lr`) and start the \
     run afresh",
    bound.map_or(String::new(), |b| format!(", beyond {b}"))
)]
pub struct DivergenceError {
    /// The iteration of the update.
    pub iteration: u64,
    /// The statistic, as named in `metrics.jsonl` (`approx_kl`, `critic_loss`, ...).
    pub statistic: &'static str,
    /// Its value.
    pub value: f32,
    /// The bound it exceeded, `None` when it is not finite.
    pub bound: Option<f32>,
}

/// Checks the statistics of the update of `iteration` against `limits`.
///
/// # Errors
/// The first statistic that is NaN or infinite, or beyond its bound.
pub fn check_update(
    stats: &UpdateStats,
    iteration: u64,
    limits: &DivergenceLimits,
) -> Result<(), DivergenceError> {
    let loss = Some(limits.max_abs_loss);
    let checked = [
        ("actor_loss", stats.actor_loss, loss),
        ("critic_loss", stats.critic_loss, loss),
        ("actor_reg", stats.actor_reg, loss),
        ("critic_reg", stats.critic_reg, loss),
        ("entropy", stats.entropy, None),
        ("clip_fraction", stats.clip_fraction, None),
        ("approx_kl", stats.approx_kl, Some(limits.max_approx_kl)),
    ];
    for (statistic, value, bound) in checked {
        let error = |bound| DivergenceError {
            iteration,
            statistic,
            value,
            bound,
        };
        if !value.is_finite() {
            return Err(error(None));
        }
        if let Some(b) = bound.filter(|&b| value.abs() > b) {
            return Err(error(Some(b)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn healthy() -> UpdateStats {
        UpdateStats {
            actor_loss: -0.02,
            critic_loss: 0.4,
            actor_reg: 0.01,
            critic_reg: 0.02,
            entropy: 1.2,
            clip_fraction: 0.1,
            approx_kl: 0.01,
            policy_loss: -0.03,
            value_loss: 0.38,
        }
    }

    #[test]
    fn healthy_updates_pass() {
        check_update(&healthy(), 3, &DivergenceLimits::default()).unwrap();
    }

    #[test]
    fn non_finite_statistics_are_named() {
        let stats = UpdateStats {
            approx_kl: f32::NAN,
            ..healthy()
        };
        let err = check_update(&stats, 7, &DivergenceLimits::default()).unwrap_err();
        assert_eq!(
            (err.statistic, err.iteration, err.bound),
            ("approx_kl", 7, None)
        );
        let text = err.to_string();
        assert!(text.contains("approx_kl is NaN"), "{text}");
        assert!(text.contains("iteration 7"), "{text}");
        let stats = UpdateStats {
            entropy: f32::INFINITY,
            ..healthy()
        };
        let err = check_update(&stats, 1, &DivergenceLimits::default()).unwrap_err();
        assert_eq!(err.statistic, "entropy");
    }

    #[test]
    fn exploding_losses_and_kl_exceed_their_bounds() {
        let limits = DivergenceLimits::default();
        let stats = UpdateStats {
            critic_loss: -3e7,
            ..healthy()
        };
        let err = check_update(&stats, 2, &limits).unwrap_err();
        assert_eq!((err.statistic, err.bound), ("critic_loss", Some(1e6)));
        assert!(err.to_string().contains("beyond 1000000"), "{err}");
        let stats = UpdateStats {
            approx_kl: 4.0,
            ..healthy()
        };
        let err = check_update(&stats, 2, &limits).unwrap_err();
        assert_eq!(err.statistic, "approx_kl");
    }
}
