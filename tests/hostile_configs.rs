//! Hostile configurations (issue 38): every section of a run configuration refuses fields
//! it does not know, a key given twice and TOML's `nan` and `inf`, naming the field;
//! values that would hang training or exhaust memory (thousands of target shapes, kernels
//! wider than the maps, batteries near `u32::MAX`, a negative entropy bonus) are refused
//! before any work, with the reason. Read through the `uav_cpp` example's own
//! `run_config` module, as `train --config` reads them.

#[allow(dead_code, unused_imports, unused_macros)] // only the parser is exercised here
#[path = "../examples/uav_cpp/run_config.rs"]
mod run_config;

use rand::rngs::SmallRng;
use rand::SeedableRng;
use run_config::{FileFormat, RunConfig};
use std::path::Path;
use std::sync::Arc;
use symrl::envs::uav_cpp::{CppAction, CppConfig, CppState, MapLayers, MapRules, MapSet, Scenario};

/// The error of reading `text` as a run configuration, parsing or validating.
fn refused(text: &str, format: FileFormat) -> String {
    match RunConfig::from_text(text, format) {
        Err(e) => e,
        Ok(config) => config.validate().expect_err(text),
    }
}

#[test]
fn every_section_refuses_a_field_it_does_not_know() {
    for (text, message) in [
        (
            r#"{"net": {"kernel": 64}}"#,
            "`net.kernel`: unknown field `kernel`",
        ),
        (
            r#"{"env": {"rewards": {"bonus": 1}}}"#,
            "`env.rewards.bonus`: unknown field",
        ),
        (
            r#"{"env": {"targets": {"shapes": 1}}}"#,
            "`env.targets.shapes`: unknown field",
        ),
        (
            r#"{"ppo": {"discount": {"gamma": 1}}}"#,
            "`ppo.discount.gamma`: unknown field",
        ),
        (
            r#"{"ppo": {"actor_lr": {"rate": 1}}}"#,
            "`ppo.actor_lr.rate`: unknown field",
        ),
        (
            r#"{"ppo": {"critic_loss": {"huber": {"d": 1}}}}"#,
            "unknown field `d`",
        ),
        (r#"{"speed": 1}"#, "unknown field `speed`"),
    ] {
        let err = refused(text, FileFormat::Json);
        assert!(err.contains(message), "{text}: {err}");
    }
}

#[test]
fn another_programs_configuration_is_named_as_such() {
    // CartPole's `config.json` (its fields as `cartpole train` writes them) once trained a
    // UAV agent: the MLP's fields were ignored by the map network's section.
    let cartpole = r#"{"agent": "ensemble", "seed": 0,
        "net": {"hidden": [64, 64], "nonlinearity": "tanh"},
        "ppo": {"total_steps": 150000, "normalize_rewards": false}}"#;
    let err = refused(cartpole, FileFormat::Json);
    assert_eq!(
        err,
        "this is the configuration of a cartpole run, not of a uav_cpp run"
    );
    let pendulum = cartpole.replace("false", "true");
    let err = refused(&pendulum, FileFormat::Json);
    assert!(err.contains("of a pendulum run"), "{err}");
    // The small preset's own configuration, written out and read back, is a UAV run.
    let own = serde_json::to_string(&RunConfig::default()).unwrap();
    assert_eq!(
        RunConfig::from_text(&own, FileFormat::Json).unwrap(),
        RunConfig::default()
    );
}

#[test]
fn a_key_given_twice_is_refused_naming_it() {
    let err = refused(
        "{\"ppo\": {\"epochs\": 2,\n \"epochs\": 3}}",
        FileFormat::Json,
    );
    assert!(
        err.starts_with("duplicate key `ppo.epochs` at line 2"),
        "{err}"
    );
    let err = refused(r#"{"seed": 1, "seed": 1}"#, FileFormat::Json);
    assert!(err.contains("duplicate key `seed`"), "{err}");
    let err = refused("[ppo]\nepochs = 2\nepochs = 3\n", FileFormat::Toml);
    assert!(err.contains("duplicate key `epochs`"), "{err}");
}

#[test]
fn toml_nan_and_inf_say_that_numbers_must_be_finite() {
    for (text, message) in [
        ("[ppo]\ngae_lambda = nan\n", "`ppo.gae_lambda` is NaN"),
        (
            "[env.rewards]\ncell_reward = inf\n",
            "`env.rewards.cell_reward` is inf",
        ),
        (
            "[env.rewards]\ncrash_penalty = -inf\n",
            "`env.rewards.crash_penalty` is -inf",
        ),
        (
            "[env.targets]\ncoverage_range = [0.2, nan]\n",
            "`env.targets.coverage_range[1]` is NaN",
        ),
    ] {
        let err = refused(text, FileFormat::Toml);
        assert!(err.contains(message), "{text}: {err}");
        assert!(err.contains("must be finite"), "{err}");
        assert!(!err.contains("null"), "{err}");
    }
    // Finite TOML numbers read as before.
    let config = RunConfig::from_text("[ppo]\ngae_lambda = 0.5\n", FileFormat::Toml).unwrap();
    assert_eq!(config.ppo.gae_lambda, 0.5);
}

#[test]
fn values_that_would_hang_or_wrap_are_refused_with_the_reason() {
    for (text, message) in [
        (
            r#"{"env": {"targets": {"shape_range": [1, 4294967295]}}}"#,
            "shape_range [1, 4294967295] allows more than 64 shapes",
        ),
        (
            r#"{"env": {"budget_range": [50, 4294967295]}}"#,
            "budget_range [50, 4294967295]: the capacity 4294967295 exceeds 1000000000",
        ),
        (
            r#"{"env": {"charge_amount": 4294967295}}"#,
            "charge_amount 4294967295 exceeds 1000000000",
        ),
        (
            r#"{"ppo": {"entropy_coef": -1000}}"#,
            "ppo: `entropy_coef` (-1000) must lie in [0, inf)",
        ),
        (
            r#"{"ppo": {"critic_lr": {"decay_steps": -1}}}"#,
            "ppo: `critic_lr.decay_steps` (-1) must lie in (0, inf)",
        ),
    ] {
        let err = refused(text, FileFormat::Json);
        assert!(err.contains(message), "{text}: {err}");
    }
    // A reward that is not a number, as a configuration built in code could hold it.
    let config = CppConfig {
        rewards: symrl::envs::uav_cpp::RewardConfig {
            cell_reward: f64::NAN,
            ..Default::default()
        },
        ..CppConfig::default()
    };
    let err = config.validate().unwrap_err().to_string();
    assert!(
        err.contains("rewards.cell_reward NaN is not a finite number"),
        "{err}"
    );
    // At the bounds, the values are accepted.
    let edge = r#"{"env": {"budget_range": [50, 1000000000], "charge_amount": 1000000000,
        "targets": {"shape_range": [1, 64]}}}"#;
    RunConfig::from_text(edge, FileFormat::Json)
        .unwrap()
        .validate()
        .unwrap();
}

#[test]
fn kernels_wider_than_the_maps_are_refused_before_training() {
    let text = r#"{"net": {"kernel_size": 1000, "kernels": 1}}"#;
    let config = RunConfig::from_text(text, FileFormat::Json).unwrap();
    config.validate().unwrap();
    let maps = config.load_maps().unwrap();
    let err = config.train_set(&maps).unwrap_err().to_string();
    assert!(
        err.contains("net.kernel_size") && err.contains("use at most 31"),
        "{err}"
    );
}

#[test]
fn a_charge_near_u32_max_never_wraps_the_battery() {
    // A configuration that was never validated (the state's own constructor takes any):
    // the cap `capacity + 1` and `budget + charge + 1` once wrapped to a battery of 0.
    let config = CppConfig {
        budget_range: (u32::MAX - 10, u32::MAX),
        charge_amount: u32::MAX,
        min_size: 0,
        ..CppConfig::default()
    };
    let map = MapLayers::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/small10.txt"),
        &MapRules::default(),
    )
    .unwrap();
    let maps = MapSet::new(std::slice::from_ref(&map), &config).unwrap();
    let scenario = Scenario::random(&maps.scenes()[0], &config, &mut SmallRng::seed_from_u64(1));
    let mut state = CppState::new(Arc::new(config), &scenario);
    assert!(state.landed());
    let before = state.budget();
    state.step(CppAction::Charge);
    assert!(
        state.budget() >= before.min(u32::MAX - 1),
        "a charge took the battery from {before} to {}",
        state.budget()
    );
    assert!(!state.crashed());
}
