//! The environment as the trainer drives it: resets, observations, rotated map sets, the
//! heuristic on the shipped maps.

mod uav_support;

use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::sync::Arc;
use symrl::env::Env;
use symrl::grid::Pos;
use symrl::GroupAction;
use symrl_envs::uav_cpp::{
    channel, CppAction, CppConfig, CppEnv, CppObservation, GreedyHeuristic, MapLayers, MapRules,
    MapSet, Scenario,
};

fn small_maps() -> Vec<MapLayers> {
    let dir = uav_support::shipped_maps_dir();
    ["small10", "small12", "small16"]
        .iter()
        .map(|n| MapLayers::find(&dir, n, &MapRules::default()).unwrap())
        .collect()
}

fn small_env() -> CppEnv {
    let config = CppConfig {
        min_size: 16,
        ..CppConfig::default()
    };
    let maps = Arc::new(MapSet::new(&small_maps(), &config).unwrap());
    CppEnv::new(config, maps).unwrap()
}

#[test]
fn resets_draw_valid_scenarios_on_every_map() {
    let mut env = small_env();
    let mut rng = SmallRng::seed_from_u64(5);
    let mut seen = std::collections::HashSet::new();
    for _ in 0..60 {
        env.reset(&mut rng);
        let s = env.state();
        seen.insert(s.scene().name().to_owned());
        assert!(s.landed() && s.steps() == 0 && s.remaining_count() == s.target_count());
        assert!(s.scene().start_cells().contains(&s.position()));
        assert!((50..=100).contains(&s.budget()));
        let (origin, shape) = s.scene().region();
        let layers = s.scene().layers();
        for p in s.target().ones() {
            assert!(
                !layers.obstacle.get(p) && layers.inside.get(p),
                "target at {p:?}"
            );
            assert!(shape.contains(Pos::new(p.x - origin.x, p.y - origin.y)));
        }
        assert!(s.target_count() > 0);
        assert_eq!(
            env.action_mask().flags(),
            &[false, false, false, false, false, true, true]
        );
    }
    assert_eq!(seen.len(), 3, "every map is drawn: {seen:?}");
}

#[test]
fn observations_follow_the_reference_layout_and_reuse_buffers() {
    let mut env = small_env();
    let mut rng = SmallRng::seed_from_u64(9);
    env.reset(&mut rng);
    let mut obs = CppObservation::empty();
    env.observe_into(&mut obs);
    assert_eq!(obs, env.observe());
    assert_eq!(obs.map.shape(), symrl::grid::GridShape::square(16));
    assert_eq!(obs.map.channels(), channel::COUNT);
    let start = env.state().position();
    assert_eq!(obs.map.get(start, channel::POSITION), Some(&1.0));
    assert_eq!(obs.map.get(start, channel::HISTORY), Some(&1.0));
    assert_eq!(&obs.scalars, &[env.state().budget() as f32 / 100.0, 1.0]);
    // Take off, then fly two valid moves: the history decays by 0.99 per step.
    env.step(CppAction::TakeOff);
    for _ in 0..2 {
        let a = env.random_valid_action(&mut rng);
        assert!((a as usize) < 4, "a move is allowed after take-off");
        env.step(a);
    }
    let buffer = obs.map.as_slice().as_ptr();
    env.observe_into(&mut obs);
    assert_eq!(obs.map.as_slice().as_ptr(), buffer, "the buffer is reused");
    assert_eq!(obs, env.observe());
    let history = *obs.map.get(start, channel::HISTORY).unwrap();
    let visited_again = env.state().visits().any(|(p, age)| p == start && age < 3);
    if !visited_again {
        assert_eq!(history, (0.99f64 * 0.99 * 0.99) as f32);
    }
    let remaining = obs
        .map
        .as_slice()
        .chunks(channel::COUNT)
        .filter(|c| c[channel::TARGET] == 1.0)
        .count();
    assert_eq!(remaining as u32, env.state().remaining_count());
    // Padding reads as landing + obstacle; small10 is padded from 10 to 16.
    let padded = env
        .state()
        .scene()
        .frame()
        .positions()
        .find(|p| !env.state().scene().layers().inside.get(*p));
    if let Some(p) = padded {
        let cell = obs.map.cell(p).unwrap();
        assert_eq!(&cell[..3], &[1.0, 0.0, 1.0]);
    }
}

#[test]
fn rotated_map_sets_hold_every_rotation_with_recomputed_static_data() {
    let config = CppConfig {
        min_size: 16,
        ..CppConfig::default()
    };
    let maps = MapSet::new(&small_maps(), &config).unwrap();
    let rotated = maps.with_rotations();
    assert_eq!(rotated.len(), 12);
    let names: Vec<&str> = rotated.names().collect();
    assert_eq!(
        &names[..4],
        &[
            "small10",
            "small10@rot90",
            "small10@rot180",
            "small10@rot270"
        ]
    );
    let quarter = rotated.get("small10@rot90").unwrap();
    let original = maps.get("small10").unwrap();
    assert_eq!(
        quarter.layers(),
        &original.layers().act(symrl::group::C4::new(1))
    );
    assert_eq!(quarter.start_cells().len(), original.start_cells().len());
    // The padding turns with the map: small10 now sits in the bottom-left corner.
    let (origin, shape) = quarter.region();
    assert_eq!((origin, shape.rows, shape.cols), (Pos::new(0, 6), 10, 10));
}

#[test]
fn the_heuristic_solves_scenarios_on_the_shipped_small_maps() {
    let config = Arc::new(CppConfig {
        min_size: 16,
        ..CppConfig::default()
    });
    let maps = MapSet::new(&small_maps(), &config).unwrap();
    let mut rng = SmallRng::seed_from_u64(2);
    for scene in maps.scenes() {
        let mut planner = GreedyHeuristic::new(scene.clone());
        for _ in 0..3 {
            let scenario = Scenario::random(scene, &config, &mut rng);
            let episode = planner.run(config.clone(), &scenario);
            assert!(episode.solved, "{}: heuristic failed", scene.name());
            assert_eq!(episode.steps() as usize, episode.actions.len());
            assert!(!episode.state.crashed());
        }
    }
}
