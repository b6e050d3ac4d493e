//! For random networks (random weights, not trained), random observations and every `h`
//! in C4 and D4: the ensemble policy is equivariant, `pi_bar(K_h a | L_h s) =
//! pi_bar(a | s)`, and the ensemble value invariant, to 1e-5 relative; a plain network is
//! not. The observation type below is used by nothing else in the project.

mod common;

use dfdx::prelude::*;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use symrl::env::MapObservation;
use symrl::nn::{GlobalPool, MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{ActorCritic, AgentKind, Inference};
use symrl::prelude::*;

/// A made-up observation: a heat map and a wind reading.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct HeatObs {
    #[rotate(grid)]
    heat: Grid<f32>,
    wind: Vec<f32>,
}

impl MapObservation for HeatObs {
    fn map(&self) -> &Grid<f32> {
        &self.heat
    }
    fn scalars(&self) -> &[f32] {
        &self.wind
    }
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
    proptest::collection::vec(proptest::collection::vec(any::<bool>(), Fly::COUNT), count).prop_map(
        |v| {
            v.into_iter()
                .map(|mut flags| {
                    flags[Fly::COUNT - 1] = true; // at least one action allowed
                    ActionMask::from_flags(&flags)
                })
                .collect()
        },
    )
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
        actor: MapNet::new(&dev, &config, io(Fly::COUNT)),
        critic: MapNet::new(&dev, &config, io(1)),
        kind,
    }
}

fn infer<G: Group>(
    nets: &ActorCritic<MapNet>,
    obs: &[HeatObs],
    masks: &[ActionMask<Fly>],
) -> Inference
where
    HeatObs: GroupAction<G>,
    Fly: GroupAction<G>,
{
    let flags: Vec<bool> = masks.iter().flat_map(|m| m.flags().to_vec()).collect();
    nets.infer::<G, _, Fly>(&Cpu::default(), obs, &flags)
}

/// `|a - b| <= 1e-5 * max(|a|, |b|)`, with a floor for values that are zero in exact
/// arithmetic.
fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1e-3)
}

/// The largest deviation of the policy and value over all `h`, or the first violation.
fn check_equivariance<G: Group>(
    nets: &ActorCritic<MapNet>,
    obs: &[HeatObs],
    masks: &[ActionMask<Fly>],
) -> Result<f32, String>
where
    HeatObs: GroupAction<G>,
    Fly: GroupAction<G>,
{
    let base = infer::<G>(nets, obs, masks);
    let mut worst = 0.0f32;
    for &h in G::ELEMENTS {
        let moved_obs: Vec<HeatObs> = obs.iter().map(|o| o.act(h)).collect();
        let moved_masks: Vec<ActionMask<Fly>> = masks.iter().map(|m| m.act(h)).collect();
        let moved = infer::<G>(nets, &moved_obs, &moved_masks);
        for b in 0..obs.len() {
            for a in Fly::all() {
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
        check_equivariance::<C4>(&ens, &obs, &masks).map_err(TestCaseError::fail)?;
        check_equivariance::<D4>(&ens, &obs, &masks).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn a_plain_network_is_not_equivariant() {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let obs = observations(6, 4).new_tree(&mut runner).unwrap().current();
    let masks: Vec<ActionMask<Fly>> = (0..4).map(|_| ActionMask::all_allowed()).collect();
    let plain = nets(1, AgentKind::Baseline, GlobalPool::Max);
    let err = check_equivariance::<C4>(&plain, &obs, &masks).unwrap_err();
    eprintln!("plain network: {err}");
    // The difference is real, not rounding: some probability moves by more than 1e-3.
    let base = infer::<C4>(&plain, &obs, &masks);
    let h = C4::new(1);
    let moved = infer::<C4>(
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
    let worst = check_equivariance::<C4>(&ensemble, &obs, &masks).unwrap();
    assert!(worst < 1e-5, "{worst}");
}
