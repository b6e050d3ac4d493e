//! The ensemble reads member outputs back into the original frame, masks, averages
//! probabilities in log space, and passes gradients to every member; the regularizers
//! vanish exactly when the members agree.

use dfdx::prelude::*;
use symrl::ensemble::Ensemble;
use symrl::prelude::*;
use symrl::regularize::{self, Divergence};

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Act {
    #[dir(east)]
    E,
    #[dir(south)]
    S,
    #[dir(west)]
    W,
    #[dir(north)]
    N,
    Stay,
}

const A: usize = 5;

/// Logits for `batch * members` rows, all different.
fn logits(rows: usize) -> Vec<f32> {
    (0..rows * A)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) * 0.3)
        .collect()
}

fn log_softmax(row: &[f32]) -> Vec<f32> {
    let max = row.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    let lse = row.iter().map(|x| (x - max).exp()).sum::<f32>().ln() + max;
    row.iter().map(|x| x - lse).collect()
}

#[test]
fn members_are_read_back_into_the_original_frame() {
    let dev = Cpu::default();
    let ens = Ensemble::<C4>::full();
    let batch = 2;
    let data = logits(batch * 4);
    let masks = vec![true; batch * A];
    let members = ens.policies::<Act, _>(dev.tensor_from_vec(data.clone(), (batch * 4, A)), &masks);
    let got = members.detached().as_vec();
    for b in 0..batch {
        for (m, &g) in ens.elements().iter().enumerate() {
            let row = &data[(b * 4 + m) * A..(b * 4 + m + 1) * A];
            let lp = log_softmax(row);
            for a in Act::all() {
                // Member m saw L_g s, so original action a is its action K_g a.
                let expected = lp[a.act(g).index()];
                let actual = got[(b * 4 + m) * A + a.index()];
                assert!(
                    (expected - actual).abs() < 1e-6,
                    "b {b} m {m} {a:?}: {expected} vs {actual}"
                );
            }
        }
    }
}

#[test]
fn the_ensemble_averages_probabilities_and_respects_masks() {
    let dev = Cpu::default();
    let ens = Ensemble::<D4>::full();
    let batch = 3;
    let data = logits(batch * 8);
    let mut masks = vec![true; batch * A];
    masks[1] = false; // sample 0 may not go south
    masks[A + 4] = false; // sample 1 may not stay
    let members = ens.policies::<Act, _>(dev.tensor_from_vec(data, (batch * 8, A)), &masks);
    let per_member = members.detached().as_vec();
    let ensemble = members.ensemble_detached().as_vec();
    for b in 0..batch {
        let mut total = 0.0;
        for a in 0..A {
            let mean: f32 = (0..8)
                .map(|m| per_member[(b * 8 + m) * A + a].exp())
                .sum::<f32>()
                / 8.0;
            assert!((ensemble[b * A + a].exp() - mean).abs() < 1e-6);
            if !masks[b * A + a] {
                assert_eq!(
                    ensemble[b * A + a].exp(),
                    0.0,
                    "masked action has probability"
                );
            }
            total += ensemble[b * A + a].exp();
        }
        assert!((total - 1.0).abs() < 1e-5);
    }
}

#[test]
fn gradients_reach_every_member() {
    let dev = Cpu::default();
    let ens = Ensemble::<C4>::full();
    let batch = 2;
    let x = dev.tensor_from_vec(logits(batch * 4), (batch * 4, A));
    let masks = vec![true; batch * A];
    let lp = ens
        .policies::<Act, _>(x.leaky_trace(), &masks)
        .into_ensemble();
    let picked = lp.select(dev.tensor_from_vec(vec![0usize, 3], (batch,)));
    let grads = picked.sum().backward();
    let g = grads.get(&x).as_vec();
    for row in 0..batch * 4 {
        let norm: f32 = g[row * A..(row + 1) * A].iter().map(|v| v.abs()).sum();
        assert!(norm > 1e-4, "member row {row} got no gradient");
    }
}

#[test]
fn values_average_over_members() {
    let dev = Cpu::default();
    let ens = Ensemble::<C4>::full();
    let v = dev.tensor_from_vec(vec![1.0, 2.0, 3.0, 6.0, -1.0, -1.0, -1.0, -1.0], (8, 1));
    let members = ens.values(v);
    assert_eq!(members.ensemble_detached().as_vec(), vec![3.0, -1.0]);
    assert_eq!(members.clone().into_member(3).as_vec(), vec![6.0, -1.0]);
}

#[test]
fn regularizers_vanish_exactly_when_members_agree() {
    let dev = Cpu::default();
    let ens = Ensemble::<C4>::full();
    let batch = 2;
    let masks = vec![true, false, true, true, true, true, true, true, false, true];
    // Agreeing members: each member's logits are the original-frame logits moved by K_g.
    let base = logits(batch);
    let mut agreeing = vec![0.0; batch * 4 * A];
    for b in 0..batch {
        for (m, &g) in ens.elements().iter().enumerate() {
            for a in Act::all() {
                agreeing[(b * 4 + m) * A + a.act(g).index()] = base[b * A + a.index()];
            }
        }
    }
    for (data, agree) in [(agreeing, true), (logits(batch * 4), false)] {
        let members = ens.policies::<Act, _>(dev.tensor_from_vec(data, (batch * 4, A)), &masks);
        let target = members.ensemble_detached();
        for div in [
            Divergence::KlMemberToEnsemble,
            Divergence::KlEnsembleToMember,
            Divergence::SymmetricKl,
        ] {
            let x = members.detached();
            let reg = regularize::actor(x.leaky_trace(), &target, div);
            let value = reg.array();
            let grads = reg.backward();
            assert!(
                grads.get(&x).as_vec().iter().all(|g| g.is_finite()),
                "{div:?}: non-finite gradient"
            );
            if agree {
                assert!(value.abs() < 1e-6, "{div:?}: {value} for agreeing members");
            } else {
                assert!(value > 1e-3, "{div:?}: {value} for disagreeing members");
            }
        }
    }
    let same = dev.tensor_from_vec(vec![2.0; 8], (2, 4));
    assert_eq!(
        regularize::critic(
            same.leaky_trace(),
            &dev.tensor_from_vec(vec![2.0, 2.0], (2,))
        )
        .array(),
        0.0
    );
    let differ = dev.tensor_from_vec(vec![1.0, 3.0, 1.0, 3.0, 0.0, 0.0, 0.0, 0.0], (2, 4));
    assert_eq!(
        regularize::critic(
            differ.leaky_trace(),
            &dev.tensor_from_vec(vec![2.0, 0.0], (2,))
        )
        .array(),
        0.5
    );
}

#[test]
fn random_subsets_are_the_full_ensemble_in_expectation() {
    let dev = Cpu::default();
    let batch = 2;
    let full = Ensemble::<D4>::full();
    let masks = vec![true; batch * A];
    // One network output per (sample, element): the element's rows of a full pass.
    let data = logits(batch * 8);
    let full_probs: Vec<f32> = full
        .policies::<Act, _>(dev.tensor_from_vec(data.clone(), (batch * 8, A)), &masks)
        .ensemble_detached()
        .as_vec()
        .iter()
        .map(|l| l.exp())
        .collect();
    for k in [1usize, 2, 3, 5] {
        // Average the subset ensemble over every k-subset (the uniform distribution).
        let mut mean = vec![0.0f32; batch * A];
        let mut count = 0;
        for bits in 0u32..256 {
            if bits.count_ones() as usize != k {
                continue;
            }
            let chosen: Vec<usize> = (0..8).filter(|i| bits & (1 << i) != 0).collect();
            let ens = Ensemble::over(chosen.iter().map(|&i| D4::elements()[i]).collect());
            let rows: Vec<f32> = (0..batch)
                .flat_map(|b| {
                    chosen
                        .iter()
                        .flat_map(move |&i| (0..A).map(move |a| (b, i, a)))
                })
                .map(|(b, i, a)| data[(b * 8 + i) * A + a])
                .collect();
            let probs = ens
                .policies::<Act, _>(dev.tensor_from_vec(rows, (batch * k, A)), &masks)
                .ensemble_detached()
                .as_vec();
            for (m, p) in mean.iter_mut().zip(probs) {
                *m += p.exp();
            }
            count += 1;
        }
        for (m, f) in mean.iter().zip(&full_probs) {
            assert!(
                (m / count as f32 - f).abs() < 1e-5,
                "k = {k}: {} vs {f}",
                m / count as f32
            );
        }
    }
    let mut rng = rand::thread_rng();
    let drawn = Ensemble::<D4>::random_subset(3, &mut rng);
    assert_eq!(drawn.size(), 3);
    let mut e = drawn.elements().to_vec();
    e.sort();
    e.dedup();
    assert_eq!(e.len(), 3);
}
