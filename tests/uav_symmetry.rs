//! The MDP commutes with the grid symmetries: for random maps, targets, batteries and
//! trajectories, stepping the transformed state with the transformed action gives the
//! transformed result (reward, termination, mask, observation, state), for every element of
//! C4 and D4, under the symmetric occlusion model.

use proptest::prelude::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use symrl::prelude::*;
use symrl_envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl_envs::uav_cpp::{
    random_allowed, CppAction, CppConfig, CppState, MapRules, MapSet, Occlusion, Scenario,
};

/// A random state: a generated map (padded or not), a random scenario, random valid steps.
fn random_state(seed: u64) -> (CppState, SmallRng) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let side = rng.gen_range(6..=16);
    let generator = GeneratorConfig {
        side,
        building_density: rng.gen_range(0.0..60.0),
        nfz_density: rng.gen_range(0.0..20.0),
        landing_density: rng.gen_range(2.0..12.0),
        ..GeneratorConfig::default()
    };
    let map = generate("random", &generator, rng.gen(), &MapRules::default()).unwrap();
    let config = CppConfig {
        occlusion: Occlusion::Symmetric,
        budget_range: (rng.gen_range(2..20), rng.gen_range(20..100)),
        timeout_steps: rng.gen_range(20..200),
        min_size: side + rng.gen_range(0..3),
        ..CppConfig::default()
    };
    let maps = MapSet::new(&[map], &config).unwrap();
    let scenario = Scenario::random(&maps.scenes()[0], &config, &mut rng);
    let mut state = CppState::new(Arc::new(config), &scenario);
    for _ in 0..rng.gen_range(0..40) {
        state.step(random_allowed(state.mask_bits(), &mut rng));
    }
    (state, rng)
}

/// Steps `state` and its image under `g` side by side and compares them after every step.
fn check_commutes<G: GridSymmetry>(
    state: &CppState,
    rng: &mut SmallRng,
) -> Result<(), TestCaseError> {
    let steps = rng.gen_range(1..30);
    let actions: Vec<CppAction> = {
        let mut probe = state.clone();
        (0..steps)
            .map(|i| {
                // Mostly valid moves, sometimes any action (infeasible ones crash).
                let a = if i + 1 == steps || rng.gen_bool(0.1) {
                    CppAction::from_index(rng.gen_range(0..CppAction::count())).unwrap()
                } else {
                    random_allowed(probe.mask_bits(), rng)
                };
                probe.step(a);
                a
            })
            .collect()
    };
    for &g in G::elements() {
        let mut s = state.clone();
        let mut t = state.act(g);
        prop_assert_eq!(t.observe(), s.observe().act(g), "observation under {:?}", g);
        for &a in &actions {
            let (ka, ks) = (a.act(g), s.step(a));
            let kt = t.step(ka);
            prop_assert_eq!(kt, ks, "step outcome of {:?} under {:?}", a, g);
            prop_assert_eq!(
                t.action_mask(),
                s.action_mask().act(g),
                "mask under {:?}",
                g
            );
            prop_assert_eq!(t.observe(), s.observe().act(g), "observation under {:?}", g);
        }
        prop_assert!(t == s.act(g), "state after the steps under {:?}", g);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn stepping_commutes_with_c4(seed in any::<u64>()) {
        let (state, mut rng) = random_state(seed);
        check_commutes::<C4>(&state, &mut rng)?;
    }

    #[test]
    fn stepping_commutes_with_d4(seed in any::<u64>()) {
        let (state, mut rng) = random_state(seed);
        check_commutes::<D4>(&state, &mut rng)?;
    }
}

#[test]
fn actions_observations_and_states_obey_the_action_laws() {
    symrl::laws::check_discrete_action::<D4, CppAction>().unwrap();
    let (state, _) = random_state(3);
    symrl::laws::check_action::<C4, _>(&state.observe()).unwrap();
    assert_eq!(CppAction::East.act(C4::new(1)), CppAction::North);
    assert_eq!(CppAction::Charge.act(D4::FLIP_X), CppAction::Charge);
}
