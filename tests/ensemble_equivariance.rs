//! For random networks (random weights, not trained), random observations and every `h`
//! in C4 and D4: the ensemble policy is equivariant, `pi_bar(K_h a | L_h s) =
//! pi_bar(a | s)`, and the ensemble value invariant, to 1e-5 relative; a plain network is
//! not. Checked on the UAV environment's observations and on an observation type that
//! nothing else in the project uses.

mod common;
mod ensemble_support;

use dfdx::prelude::*;
use ensemble_support::{check_equivariance, infer};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use symrl::env::Env;
use symrl::nn::{GlobalPool, MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{ActorCritic, AgentKind};
use symrl::prelude::*;
use symrl_envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl_envs::uav_cpp::{
    CppAction, CppConfig, CppEnv, CppObservation, MapRules, MapSet, Occlusion,
};

/// A made-up observation: a heat map and a wind reading.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct HeatObs {
    #[rotate(grid)]
    #[input(map)]
    heat: Grid<f32>,
    wind: Vec<f32>,
}

/// A fire-fighting drone's view: a heat map, and a heading and a wind that turn with it
/// (features that are not invariant).
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct DroneObs {
    #[rotate(grid)]
    #[input(map)]
    heat: Grid<f32>,
    #[rotate(vector)]
    heading: Dir,
    #[rotate(vector)]
    wind: Vec2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Fly {
    #[dir(east)]
    East,
    #[dir(north_east)]
    NorthEast,
    #[dir(north)]
    North,
    #[dir(north_west)]
    NorthWest,
    #[dir(west)]
    West,
    #[dir(south_west)]
    SouthWest,
    #[dir(south)]
    South,
    #[dir(south_east)]
    SouthEast,
    Hover,
}

const CHANNELS: usize = 2;

/// Observations of `count` UAV environments after random valid steps on one generated map.
fn uav_observations(seed: u64, count: usize) -> (Vec<CppObservation>, Vec<ActionMask<CppAction>>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let side = rng.gen_range(8..=14);
    let generator = GeneratorConfig {
        side,
        ..GeneratorConfig::default()
    };
    let map = generate("random", &generator, rng.gen(), &MapRules::default()).unwrap();
    let config = CppConfig {
        occlusion: Occlusion::Symmetric,
        min_size: side,
        ..CppConfig::default()
    };
    let maps = Arc::new(MapSet::new(&[map], &config).unwrap());
    let mut env = CppEnv::new(config, maps).unwrap();
    (0..count)
        .map(|_| {
            env.reset(&mut rng);
            for _ in 0..rng.gen_range(0..30) {
                let a = env.random_valid_action(&mut rng);
                if env.step(a).done() {
                    env.reset(&mut rng);
                }
            }
            let obs = env.observe();
            let mask = obs.mask.clone();
            (obs, mask)
        })
        .unzip()
}

fn observations(side: usize, count: usize) -> impl Strategy<Value = Vec<HeatObs>> {
    let cells = side * side * CHANNELS;
    proptest::collection::vec(
        (
            proptest::collection::vec(-1.0f32..1.0, cells),
            proptest::collection::vec(-1.0f32..1.0, 2),
        ),
        count,
    )
    .prop_map(move |v| {
        v.into_iter()
            .map(|(data, wind)| HeatObs {
                heat: Grid::from_vec(GridShape::square(side), CHANNELS, data).unwrap(),
                wind,
            })
            .collect()
    })
}

fn masks(count: usize) -> impl Strategy<Value = Vec<ActionMask<Fly>>> {
    proptest::collection::vec(
        proptest::collection::vec(any::<bool>(), Fly::count()),
        count,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|mut flags| {
                flags[Fly::count() - 1] = true; // at least one action allowed
                ActionMask::from_flags(&flags)
            })
            .collect()
    })
}

fn nets(seed: u64, kind: AgentKind, pool: GlobalPool) -> ActorCritic<MapNet> {
    let dev = Cpu::seed_from_u64(seed);
    let config = MapNetConfig {
        kernels: 4,
        blocks: 2,
        hidden_size: 16,
        hidden_layers: 1,
        global_pool: pool,
        ..MapNetConfig::default()
    };
    let io = |outputs| MapNetIo {
        map_channels: CHANNELS,
        scalars: 2,
        outputs,
    };
    ActorCritic {
        actor: MapNet::new(&dev, &config, io(Fly::count())),
        critic: MapNet::new(&dev, &config, io(1)),
        kind,
    }
}

proptest! {
    #![proptest_config(common::config("ensemble_equivariance", 24))]

    #[test]
    fn the_ensemble_is_equivariant_and_its_value_invariant_under_c4_and_d4(
        seed in any::<u64>(),
        side in 4usize..9,
        obs in observations(8, 3),
        masks in masks(3),
        mean_pool in any::<bool>(),
    ) {
        let pool = if mean_pool { GlobalPool::Mean } else { GlobalPool::Max };
        // Crop the random maps to the drawn side (odd and even sizes).
        let obs: Vec<HeatObs> = obs
            .into_iter()
            .map(|o| HeatObs {
                heat: Grid::from_fn(GridShape::square(side), CHANNELS, |p, c| *o.heat.get(p, c).unwrap()),
                wind: o.wind,
            })
            .collect();
        let ens = nets(seed, AgentKind::Ensemble, pool);
        check_equivariance::<C4, _, _, _>(&ens, &obs, &masks).map_err(TestCaseError::fail)?;
        check_equivariance::<D4, _, _, _>(&ens, &obs, &masks).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn the_ensemble_is_equivariant_with_features_that_turn_with_the_map(
        seed in any::<u64>(),
        obs in observations(6, 3),
        // Offsets of a few cells: features of the scale of the maps' values, so that 1e-5
        // relative is what f32 rounding allows.
        headings in proptest::collection::vec((common::dir(), -3i32..=3, -3i32..=3), 3),
        masks in masks(3),
    ) {
        let obs: Vec<DroneObs> = obs
            .into_iter()
            .zip(headings)
            .map(|(o, (heading, dx, dy))| DroneObs { heat: o.heat, heading, wind: Vec2::new(dx, dy) })
            .collect();
        // Four features: the heading's and the wind's offsets.
        let dev = Cpu::seed_from_u64(seed);
        let config = MapNetConfig { kernels: 4, hidden_size: 16, hidden_layers: 1, ..MapNetConfig::default() };
        let input = obs[0].input(&dev).unwrap();
        assert_eq!(input.scalars().shape().1, 4);
        let nets = ActorCritic {
            actor: MapNet::new(&dev, &config, MapNetIo::of(&input, Fly::count())),
            critic: MapNet::new(&dev, &config, MapNetIo::of(&input, 1)),
            kind: AgentKind::Ensemble,
        };
        check_equivariance::<C4, _, _, _>(&nets, &obs, &masks).map_err(TestCaseError::fail)?;
        check_equivariance::<D4, _, _, _>(&nets, &obs, &masks).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn the_ensemble_is_equivariant_on_uav_observations(seed in any::<u64>(), net_seed in any::<u64>()) {
        let (obs, masks) = uav_observations(seed, 3);
        let dev = Cpu::seed_from_u64(net_seed);
        let config = MapNetConfig { kernels: 4, hidden_size: 16, hidden_layers: 1, ..MapNetConfig::default() };
        let nets = ActorCritic {
            actor: MapNet::new(&dev, &config, MapNetIo::of(&obs[0].input(&dev).unwrap(), CppAction::count())),
            critic: MapNet::new(&dev, &config, MapNetIo::of(&obs[0].input(&dev).unwrap(), 1)),
            kind: AgentKind::EnsReg,
        };
        check_equivariance::<C4, _, _, _>(&nets, &obs, &masks).map_err(TestCaseError::fail)?;
        check_equivariance::<D4, _, _, _>(&nets, &obs, &masks).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn a_plain_network_is_not_equivariant() {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let obs = observations(6, 4).new_tree(&mut runner).unwrap().current();
    let masks: Vec<ActionMask<Fly>> = (0..4).map(|_| ActionMask::all_allowed()).collect();
    let plain = nets(1, AgentKind::Baseline, GlobalPool::Max);
    let err = check_equivariance::<C4, _, _, _>(&plain, &obs, &masks).unwrap_err();
    eprintln!("plain network: {err}");
    // The difference is real, not rounding: some probability moves by more than 1e-3.
    let base = infer::<C4, _, _, _>(&plain, &obs, &masks);
    let h = C4::new(1);
    let moved = infer::<C4, _, _, _>(
        &plain,
        &obs.iter().map(|o| o.act(h)).collect::<Vec<_>>(),
        &masks.iter().map(|m| m.act(h)).collect::<Vec<_>>(),
    );
    let gap = (0..obs.len())
        .flat_map(|b| Fly::all().map(move |a| (b, a)))
        .map(|(b, a)| (base.row(b)[a.index()].exp() - moved.row(b)[a.act(h).index()].exp()).abs())
        .fold(0.0f32, f32::max);
    assert!(
        gap > 1e-3,
        "plain network looks equivariant: largest gap {gap}"
    );
    let ensemble = nets(1, AgentKind::Ensemble, GlobalPool::Max);
    let worst = check_equivariance::<C4, _, _, _>(&ensemble, &obs, &masks).unwrap();
    assert!(worst < 1e-5, "{worst}");
}
