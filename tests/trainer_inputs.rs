//! `Trainer::new` refuses observations that the group's transformations cannot stack into
//! one input (a non-square map under quarter turns) and networks of the wrong size.

use dfdx::prelude::*;
use rand::RngCore;
use symrl::env::{Env, EpisodeStats, Transition};
use symrl::model::InputError;
use symrl::nn::{MapNet, MapNetConfig, MapNetIo};
use symrl::ppo::{ActorCritic, AgentKind, PpoConfig, TrainError, Trainer};
use symrl::prelude::*;

#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Strip {
    #[rotate(grid)]
    #[input(map)]
    map: Grid<f32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Go {
    #[dir(east)]
    East,
    #[dir(north)]
    North,
    #[dir(west)]
    West,
    #[dir(south)]
    South,
}

/// A 4x8 strip that never changes.
struct StripEnv;

impl Env for StripEnv {
    type Obs = Strip;
    type Action = Go;
    fn reset(&mut self, _rng: &mut dyn RngCore) {}
    fn step(&mut self, _action: Go) -> Transition {
        Transition {
            reward: 0.0,
            terminated: false,
            truncated: false,
        }
    }
    fn observe(&self) -> Strip {
        Strip {
            map: Grid::from_fn(GridShape::new(4, 8), 1, |p, _| p.x as f32),
        }
    }
    fn action_mask(&self) -> ActionMask<Go> {
        ActionMask::all_allowed()
    }
    fn stats(&self) -> EpisodeStats {
        EpisodeStats::default()
    }
}

fn nets(kind: AgentKind, actions: usize) -> ActorCritic<MapNet> {
    let dev = Cpu::seed_from_u64(0);
    let config = MapNetConfig {
        kernels: 2,
        blocks: 1,
        hidden_size: 8,
        hidden_layers: 1,
        ..MapNetConfig::default()
    };
    let io = |outputs| MapNetIo {
        map_channels: 1,
        scalars: 0,
        outputs,
    };
    ActorCritic {
        actor: MapNet::new(&dev, &config, io(actions)),
        critic: MapNet::new(&dev, &config, io(1)),
        kind,
    }
}

fn config() -> PpoConfig {
    PpoConfig {
        num_envs: 2,
        rollout_steps: 8,
        batch_size: 4,
        ..PpoConfig::default()
    }
}

#[test]
fn quarter_turns_of_a_non_square_map_are_refused_by_new() {
    let envs = || vec![StripEnv, StripEnv];
    let err = Trainer::<_, C4, _>::new(config(), nets(AgentKind::Ensemble, 4), envs(), 0)
        .err()
        .expect("a 4x8 map turned by a quarter turn is 8x4");
    assert!(
        matches!(
            err,
            TrainError::Input(InputError::MapShape {
                expected: (4, 8, 1),
                found: (8, 4, 1),
                ..
            })
        ),
        "{err}"
    );
    assert!(err.to_string().contains("no quarter turns"), "{err}");
    // The mirrors keep the shape; a plain network never turns the map.
    assert!(Trainer::<_, Klein4, _>::new(config(), nets(AgentKind::EnsReg, 4), envs(), 0).is_ok());
    assert!(Trainer::<_, C4, _>::new(config(), nets(AgentKind::Baseline, 4), envs(), 0).is_ok());
}

#[test]
fn an_actor_of_the_wrong_width_is_refused_by_new() {
    let err = Trainer::<_, FlipX, _>::new(
        config(),
        nets(AgentKind::Baseline, 5),
        vec![StripEnv, StripEnv],
        0,
    )
    .err()
    .unwrap();
    assert_eq!(
        err.to_string(),
        "invalid configuration: the actor has 5 outputs for 4 actions and the critic 1 for one value"
    );
}
