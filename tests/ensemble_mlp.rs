//! For random `Mlp` networks, random vector observations and every `h` of the mirror group,
//! of `S_3` and of a group generated at run time from tables (a quadruped's two mirrors):
//! the ensemble's policy is equivariant and its value invariant, to 1e-5 relative; a plain
//! network is not.

mod common;
mod ensemble_support;

use common::quadruped::{self, Lift, QuadObs, K4};
use dfdx::prelude::*;
use ensemble_support::{check_equivariance, infer};
use proptest::prelude::*;
use symrl::envs::cartpole::{CartPoleObs, Push};
use symrl::nn::{Mlp, MlpConfig, MlpIo, Nonlinearity};
use symrl::ppo::{ActorCritic, AgentKind};
use symrl::prelude::*;

/// Three identical objects, two features each, in no particular order, plus the time.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Objects {
    #[act(permute)]
    objects: [[f32; 2]; 3],
    time: f32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Take {
    #[entry(0)]
    First,
    #[entry(1)]
    Second,
    #[entry(2)]
    Third,
    Wait,
}

fn nets(seed: u64, inputs: usize, actions: usize, kind: AgentKind, relu: bool) -> ActorCritic<Mlp> {
    let dev = Cpu::seed_from_u64(seed);
    let config = MlpConfig {
        hidden: vec![16, 8],
        nonlinearity: if relu {
            Nonlinearity::Relu
        } else {
            Nonlinearity::Tanh
        },
    };
    ActorCritic {
        actor: Mlp::new(
            &dev,
            &config,
            MlpIo {
                inputs,
                outputs: actions,
            },
        ),
        critic: Mlp::new(&dev, &config, MlpIo { inputs, outputs: 1 }),
        kind,
    }
}

fn cartpole_obs(n: usize) -> impl Strategy<Value = Vec<CartPoleObs>> {
    proptest::collection::vec(proptest::array::uniform4(-3.0f32..3.0), n)
        .prop_map(|v| v.into_iter().map(|values| CartPoleObs { values }).collect())
}

fn objects(n: usize) -> impl Strategy<Value = (Vec<Objects>, Vec<ActionMask<Take>>)> {
    let one = (
        proptest::array::uniform3(proptest::array::uniform2(-2.0f32..2.0)),
        0.0f32..1.0,
    )
        .prop_map(|(objects, time)| Objects { objects, time });
    let mask = proptest::array::uniform4(any::<bool>()).prop_map(|f| ActionMask::from_flags(&f));
    (
        proptest::collection::vec(one, n),
        proptest::collection::vec(mask, n),
    )
}

proptest! {
    #![proptest_config(common::config("ensemble_mlp", 32))]

    #[test]
    fn mlp_ensembles_are_equivariant_under_the_mirror(seed in any::<u64>(), obs in cartpole_obs(5), relu in any::<bool>()) {
        let masks = vec![ActionMask::<Push>::all_allowed(); obs.len()];
        for kind in [AgentKind::Ensemble, AgentKind::EnsReg] {
            check_equivariance::<Mirror, _, _, _>(&nets(seed, 4, 2, kind, relu), &obs, &masks)
                .map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn mlp_ensembles_are_equivariant_under_a_generated_group(
        seed in any::<u64>(),
        values in proptest::collection::vec(proptest::array::uniform6(-2.0f32..2.0), 4),
        flags in proptest::collection::vec(proptest::array::uniform4(any::<bool>()), 4),
        relu in any::<bool>(),
    ) {
        quadruped::install();
        let obs: Vec<QuadObs> = values.into_iter().map(|values| QuadObs { values }).collect();
        let masks: Vec<ActionMask<Lift>> = flags
            .iter()
            .map(|f| {
                let mut f = *f;
                f[3] |= !f.iter().any(|&a| a); // at least one action allowed
                ActionMask::from_flags(&f)
            })
            .collect();
        for kind in [AgentKind::Ensemble, AgentKind::EnsReg] {
            check_equivariance::<K4, _, _, _>(&nets(seed, 6, 4, kind, relu), &obs, &masks)
                .map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn mlp_ensembles_are_equivariant_under_s3(seed in any::<u64>(), (obs, masks) in objects(4), relu in any::<bool>()) {
        check_equivariance::<Sym<3>, _, _, _>(&nets(seed, 7, 4, AgentKind::Ensemble, relu), &obs, &masks)
            .map_err(TestCaseError::fail)?;
    }
}

#[test]
fn a_plain_mlp_is_not_equivariant() {
    let obs: Vec<CartPoleObs> = (0..6)
        .map(|i| CartPoleObs {
            values: [0.3 * i as f32, -0.5, 0.2, 1.0 - 0.4 * i as f32],
        })
        .collect();
    let masks = vec![ActionMask::<Push>::all_allowed(); obs.len()];
    // relu: a tanh network with zero biases (as initialised) is odd, f(-x) = -f(x), which
    // under the mirror happens to swap the two logits exactly.
    let plain = nets(9, 4, 2, AgentKind::Baseline, true);
    assert!(check_equivariance::<Mirror, _, _, _>(&plain, &obs, &masks).is_err());
    let base = infer::<Mirror, _, _, _>(&plain, &obs, &masks);
    let mirrored: Vec<CartPoleObs> = obs.iter().map(|o| o.act(Mirror::Reflect)).collect();
    let moved = infer::<Mirror, _, _, _>(&plain, &mirrored, &masks);
    let gap = (0..obs.len())
        .map(|b| (base.row(b)[0].exp() - moved.row(b)[1].exp()).abs())
        .fold(0.0f32, f32::max);
    assert!(
        gap > 1e-3,
        "a plain network looks equivariant: largest gap {gap}"
    );

    let (objs, masks) = {
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        proptest::strategy::ValueTree::current(&objects(4).new_tree(&mut runner).unwrap())
    };
    let plain = nets(9, 7, 4, AgentKind::Baseline, true);
    assert!(check_equivariance::<Sym<3>, _, _, _>(&plain, &objs, &masks).is_err());
}
