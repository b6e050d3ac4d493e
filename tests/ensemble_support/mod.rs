//! Equivariance of an agent's behaviour policy and value, for any network and observation.
#![allow(dead_code)] // each test binary uses a different subset

use dfdx::prelude::*;
use symrl::ppo::{ActorCritic, Inference};
use symrl::prelude::*;

pub fn infer<G, N, O, A>(nets: &ActorCritic<N>, obs: &[O], masks: &[ActionMask<A>]) -> Inference
where
    G: Group,
    N: Network,
    O: Observation<Input = N::Input> + GroupAction<G>,
    A: DiscreteAction + GroupAction<G>,
{
    let flags: Vec<bool> = masks.iter().flat_map(|m| m.flags().to_vec()).collect();
    nets.infer::<G, O, A>(&Cpu::default(), obs, &flags)
        .expect("the observations fit the networks")
}

/// `|a - b| <= 1e-5 * max(|a|, |b|, 0.1)`: 1e-5 relative, and for values near zero
/// (a mean of member values of either sign, a probability of 1e-4) 1e-6 absolute, which
/// is what `f32` rounding of terms of order one leaves.
pub fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(0.1)
}

/// The largest deviation of the policy and value over all `h`, or the first violation.
pub fn check_equivariance<G, N, O, A>(
    nets: &ActorCritic<N>,
    obs: &[O],
    masks: &[ActionMask<A>],
) -> Result<f32, String>
where
    G: Group,
    N: Network,
    O: Observation<Input = N::Input> + GroupAction<G>,
    A: DiscreteAction + GroupAction<G>,
{
    let base = infer::<G, N, O, A>(nets, obs, masks);
    let mut worst = 0.0f32;
    for &h in G::elements() {
        let moved_obs: Vec<O> = obs.iter().map(|o| o.act(h)).collect();
        let moved_masks: Vec<ActionMask<A>> = masks.iter().map(|m| m.act(h)).collect();
        let moved = infer::<G, N, O, A>(nets, &moved_obs, &moved_masks);
        for b in 0..obs.len() {
            for a in A::all() {
                let p = base.row(b)[a.index()].exp();
                let q = moved.row(b)[a.act(h).index()].exp();
                worst = worst.max((p - q).abs());
                if !close(p, q) {
                    return Err(format!("{h:?}, sample {b}, {a:?}: pi_bar {p} vs {q}"));
                }
            }
            let (v, w) = (base.values[b], moved.values[b]);
            worst = worst.max((v - w).abs());
            if !close(v, w) {
                return Err(format!("{h:?}, sample {b}: V_bar {v} vs {w}"));
            }
        }
    }
    Ok(worst)
}
