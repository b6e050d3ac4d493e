//! Hostile input to the library (issue 13): the generator, map frames, traces and
//! checkpoints return errors naming the file, field or value instead of panicking or
//! loading nonsense, and their parsers survive arbitrary bytes (property tests; the map
//! parsers' own are in `uav_maps.rs`, a shipped PNG mutated here). The same
//! rows run through the `uav_cpp` program in `uav_cpp_cli.rs`; configuration files are
//! fuzzed here through the example's own `run_config` module.

#[allow(dead_code, unused_imports, unused_macros)] // only the parser is exercised here
#[path = "../examples/uav_cpp/run_config.rs"]
mod run_config;

use dfdx::prelude::*;
use proptest::prelude::*;
use run_config::{FileFormat, RunConfig};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig, GeneratorError};
use symrl::envs::uav_cpp::replay::{replay_text, ReplayError};
use symrl::envs::uav_cpp::{
    CppConfig, FrameError, MapErrorKind, MapLayers, MapRules, MapSet, Scene,
};
use symrl::nn::{MapNet, MapNetConfig, MapNetIo};
use symrl::optim::AdamState;
use symrl::ppo::checkpoint::{self, CheckpointError};
use symrl::ppo::{ActorCritic, AgentKind, Progress, TrainerState};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("symrl-hostile-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn shipped_maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
}

fn small10() -> MapLayers {
    MapLayers::load(shipped_maps().join("small10.txt"), &MapRules::default()).unwrap()
}

// ---- the generator and map frames ----

#[test]
fn the_generator_refuses_out_of_range_parameters() {
    let rules = MapRules::default();
    for side in [0, 100_000] {
        let config = GeneratorConfig {
            side,
            ..GeneratorConfig::default()
        };
        let err = generate("g", &config, 1, &rules).unwrap_err();
        assert_eq!(err, GeneratorError::Side(side));
        let text = err.to_string();
        assert!(
            text.contains(&format!("side {side}")) && text.contains("1..=256"),
            "{text}"
        );
    }
    let config = GeneratorConfig {
        low_building_share: f64::NAN,
        ..GeneratorConfig::default()
    };
    assert!(generate("g", &config, 1, &rules)
        .unwrap_err()
        .to_string()
        .contains("low_building_share NaN"));
    let config = GeneratorConfig {
        building_density: 1e300,
        ..GeneratorConfig::default()
    };
    let err = generate("g", &config, 1, &rules).unwrap_err();
    assert!(err.to_string().contains("building_density"), "{err}");
    let tiny_battery = MapRules {
        max_budget: 2,
        ..rules
    };
    let config = GeneratorConfig {
        side: 8,
        ..GeneratorConfig::default()
    };
    assert_eq!(
        generate("g", &config, 1, &tiny_battery),
        Err(GeneratorError::Budget(2))
    );
}

#[test]
fn frames_refuse_maps_that_do_not_fit() {
    let map = small10();
    let config = CppConfig::default();
    let err = MapSet::with_side(std::slice::from_ref(&map), 8, &config).unwrap_err();
    assert_eq!(
        err.to_string(),
        "map small10 (10x10) does not fit a 8x8 frame"
    );
    assert_eq!(MapSet::new(&[], &config).unwrap_err(), FrameError::NoMaps);
    for side in [0, 100_000] {
        let err = Scene::new(&map, side, &config).unwrap_err();
        assert_eq!(err, FrameError::Side { side });
        assert!(err.to_string().contains("1..=256"), "{err}");
    }
    let wide_camera = CppConfig {
        camera_half_length: 9,
        ..CppConfig::default()
    };
    assert_eq!(
        Scene::new(&map, 16, &wide_camera).unwrap_err(),
        FrameError::CameraHalfLength(9)
    );
    assert_eq!(MapSet::new(&[map], &config).unwrap().side(), 50);
}

#[test]
fn layers_of_different_shapes_are_an_error() {
    let map = small10();
    let other = MapLayers::from_text("wide", "L...\n....\n", &MapRules::default()).unwrap();
    let err = MapLayers::new(
        "mixed",
        map.landing().clone(),
        other.nfz().clone(),
        map.obstacle().clone(),
        &MapRules::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err.kind, MapErrorKind::LayerShapes { .. }),
        "{err}"
    );
    assert!(
        err.to_string().starts_with("mixed: the layers differ"),
        "{err}"
    );
}

// ---- traces ----

/// One trace line on `small10` (landing cells (1..=2, 1..=2)), before `edit`.
fn trace_line(edit: impl FnOnce(&mut Value)) -> String {
    let mut target = vec!["0000000000".to_owned(); 10];
    target[5] = "1111000000".to_owned();
    let mut line = json!({
        "map": "small10", "width": 10, "height": 10, "gym_size": [10, 10],
        "init": {"position": [1, 1], "budget": 80, "landed": true, "target": target},
        "init_remaining": 4, "num_steps": 0, "steps": [],
        "final": {"total_steps": 0}
    });
    edit(&mut line);
    line.to_string()
}

fn replay(text: &str) -> Result<usize, ReplayError> {
    replay_text(text, Path::new("t.jsonl"), &shipped_maps()).map(|s| s.episodes)
}

fn format_error(text: &str) -> (usize, String) {
    match replay(text) {
        Err(ReplayError::Format { line, message, .. }) => (line, message),
        other => panic!("not a format error: {other:?}"),
    }
}

#[test]
fn a_well_formed_trace_line_replays() {
    // The recorded values are not ours (the final block lacks fields), but the line parses:
    // a mismatch, not an error.
    assert_eq!(replay(&trace_line(|_| {})).unwrap(), 1);
}

#[test]
fn trace_fields_out_of_range_are_errors_naming_line_and_field() {
    let outside = trace_line(|l| l["init"]["position"] = json!([1000, 1000]));
    let (line, message) = format_error(&format!("\n{outside}"));
    assert_eq!(line, 2);
    assert_eq!(
        message,
        "field \"init.position\" [1000, 1000] lies outside the 10x10 map small10"
    );
    let err = replay(&outside).unwrap_err().to_string();
    assert!(
        err.starts_with("t.jsonl:1: field \"init.position\""),
        "{err}"
    );
    for (edit, fragment) in [
        (json!([3, 3]), "is not a start cell"),
        (json!([1e12, 0]), "is not [x, y] with integer coordinates"),
        (json!("here"), "is not [x, y]"),
    ] {
        let (_, message) = format_error(&trace_line(|l| l["init"]["position"] = edit));
        assert!(message.contains(fragment), "{message}");
    }
    let (_, message) = format_error(&trace_line(|l| l["init"]["budget"] = json!(1000)));
    assert!(
        message.contains("\"init.budget\" 1000 exceeds"),
        "{message}"
    );
    let (_, message) = format_error(&trace_line(|l| l["gym_size"] = json!([100000, 100000])));
    assert!(message.contains("gym_size"), "{message}");
    let (_, message) = format_error(&trace_line(|l| {
        l.as_object_mut().unwrap().remove("init_remaining");
    }));
    assert_eq!(message, "missing field \"init_remaining\"");
}

#[test]
fn steps_missing_recorded_fields_are_errors() {
    let only_actions = trace_line(|l| {
        l["steps"] = json!([{"action": 5}, {"action": 0}]);
        l["num_steps"] = json!(2);
    });
    let (line, message) = format_error(&only_actions);
    assert_eq!(line, 1);
    assert!(
        message.starts_with("steps[0] lacks field \"mask\""),
        "{message}"
    );
}

#[test]
fn a_trace_without_episodes_is_an_error() {
    for text in ["", "\n  \n"] {
        let err = replay(text).unwrap_err();
        assert!(matches!(err, ReplayError::NoEpisodes(_)), "{err}");
        assert!(err.to_string().starts_with("t.jsonl: no episodes"), "{err}");
    }
}

// ---- checkpoints ----

fn nets(seed: u64) -> ActorCritic<MapNet> {
    let dev = Cpu::seed_from_u64(seed);
    let config = MapNetConfig {
        kernels: 2,
        blocks: 1,
        hidden_size: 4,
        hidden_layers: 1,
        ..MapNetConfig::default()
    };
    let io = |outputs| MapNetIo {
        map_channels: 2,
        scalars: 1,
        outputs,
    };
    ActorCritic {
        actor: MapNet::new(&dev, &config, io(3)),
        critic: MapNet::new(&dev, &config, io(1)),
        kind: AgentKind::Baseline,
    }
}

fn state(iteration: u64) -> TrainerState {
    TrainerState {
        progress: Progress {
            iteration,
            ..Progress::default()
        },
        seed: 1,
        actor_optimizer: AdamState::default(),
        critic_optimizer: AdamState::default(),
        episodes: Vec::new(),
        reward_normalizer: None,
        observation_normalizer: None,
        group: None,
    }
}

/// A run directory with checkpoints of iterations 1 and 2 (`sidecar` as `run.json`).
fn saved_run(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let nets = nets(0);
    checkpoint::save(&dir, &nets, &state(1), &"sidecar", 2).unwrap();
    let newest = checkpoint::save(&dir, &nets, &state(2), &"sidecar", 2).unwrap();
    (dir, newest)
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn flipped_bytes_in_any_file_of_a_checkpoint_are_detected() {
    let (dir, newest) = saved_run("flipped");
    checkpoint::load_nets(&newest, &mut nets(5)).unwrap();
    checkpoint::read_state::<u32>(&newest).unwrap();
    for file in [
        "actor.safetensors",
        "critic.safetensors",
        "optimizer.safetensors",
        "run.json",
    ] {
        let path = newest.join(file);
        let original = std::fs::read(&path).unwrap();
        let mut flipped = original.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0x01;
        std::fs::write(&path, &flipped).unwrap();
        let err = match file {
            "optimizer.safetensors" => checkpoint::read_state::<u32>(&newest).unwrap_err(),
            "run.json" => checkpoint::read_sidecar::<String>(&newest).unwrap_err(),
            _ => checkpoint::load_nets(&newest, &mut nets(5)).unwrap_err(),
        };
        match &err {
            CheckpointError::Checksum {
                path: p,
                expected,
                found,
            } => {
                assert_eq!(p, &path);
                assert_eq!(expected, &sha256_hex(&original));
                assert_eq!(found, &sha256_hex(&flipped));
            }
            other => panic!("{file}: not a checksum error: {other}"),
        }
        assert!(err.to_string().contains(file), "{err}");
        std::fs::write(&path, original).unwrap();
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_state_that_disagrees_with_its_checkpoint_is_refused() {
    let (dir, newest) = saved_run("state");
    let path = newest.join("state.json");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("\"iteration\": 2", "\"iteration\": 9")).unwrap();
    let err = checkpoint::read_state::<u32>(&newest).unwrap_err();
    assert!(matches!(err, CheckpointError::Checksum { .. }), "{err}");

    // Renamed as a whole (checksums intact), the directory's iteration disagrees.
    std::fs::write(&path, text).unwrap();
    let renamed = newest.with_file_name("iter-000009");
    std::fs::rename(&newest, &renamed).unwrap();
    let err = checkpoint::read_state::<u32>(&renamed)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("records iteration 2, which is inconsistent"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn without_latest_the_newest_complete_checkpoint_is_used_or_the_reason_given() {
    let (dir, newest) = saved_run("latest");
    let root = checkpoint::checkpoints_dir(&dir);
    std::fs::remove_file(root.join("LATEST")).unwrap();
    assert_eq!(checkpoint::latest(&dir).unwrap(), Some(newest.clone()));
    std::fs::remove_file(newest.join("critic.safetensors")).unwrap();
    assert_eq!(
        checkpoint::latest(&dir).unwrap(),
        Some(root.join("iter-000001")),
        "an incomplete checkpoint is passed over"
    );
    std::fs::remove_file(root.join("iter-000001/checksums.json")).unwrap();
    let err = checkpoint::latest(&dir).unwrap_err().to_string();
    assert!(
        err.contains("LATEST: is missing")
            && err.contains("iter-000002 lacks critic.safetensors")
            && err.contains("iter-000001 lacks checksums.json"),
        "{err}"
    );
    std::fs::write(root.join("LATEST"), "../../etc").unwrap();
    let err = checkpoint::latest(&dir).unwrap_err().to_string();
    assert!(
        err.contains("\"../../etc\" is not the name of a checkpoint"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(checkpoint::latest(&dir).unwrap(), None);
}

// ---- configuration files ----

#[test]
fn nested_partial_configs_keep_the_other_fields_of_the_preset() {
    let config =
        RunConfig::from_text(r#"{"ppo": {"actor_lr": {"base": 1e-4}}}"#, FileFormat::Json).unwrap();
    let preset = RunConfig::default();
    assert_eq!(config.ppo.actor_lr.base, 1e-4);
    assert_eq!(
        config.ppo.actor_lr.decay_rate,
        preset.ppo.actor_lr.decay_rate
    );
    assert_eq!(config.ppo.critic_lr, preset.ppo.critic_lr);
    let toml = RunConfig::from_text("[net]\nblocks = 3\n", FileFormat::Toml).unwrap();
    assert_eq!((toml.net.blocks, toml.net.kernels), (3, preset.net.kernels));
    let mse = RunConfig::from_text(r#"{"ppo": {"critic_loss": "mse"}}"#, FileFormat::Json);
    assert_eq!(mse.unwrap().ppo.critic_loss, symrl::ppo::CriticLoss::Mse);
    let huber = RunConfig::from_text(
        r#"{"ppo": {"critic_loss": {"huber": {"delta": 2.0}}}}"#,
        FileFormat::Json,
    );
    assert_eq!(
        huber.unwrap().ppo.critic_loss,
        symrl::ppo::CriticLoss::Huber { delta: 2.0 }
    );
}

#[test]
fn config_errors_name_the_field() {
    let err = RunConfig::from_text(r#"{"ppo": {"epochz": 3}}"#, FileFormat::Json).unwrap_err();
    assert!(
        err.starts_with("`ppo.epochz`: unknown field `epochz`"),
        "{err}"
    );
    let err = RunConfig::from_text(
        r#"{"ppo": {"actor_lr": {"base": "fast"}}}"#,
        FileFormat::Json,
    )
    .unwrap_err();
    assert!(
        err.starts_with("`ppo.actor_lr.base`: invalid type"),
        "{err}"
    );
    let err = RunConfig::from_text("[1, 2]", FileFormat::Json).unwrap_err();
    assert!(err.contains("object of fields"), "{err}");
}

#[test]
fn config_values_out_of_range_are_refused_naming_field_and_range() {
    let cases = [
        (
            r#"{"ppo": {"critic_loss": {"huber": {"delta": -1}}}}"#,
            "critic_loss.huber.delta",
        ),
        (
            r#"{"ppo": {"actor_reg_weight": -100}}"#,
            "actor_reg_weight` (-100) must lie in [0, inf)",
        ),
        (
            r#"{"ppo": {"ensemble_subset": 99}}"#,
            "ensemble_subset` (99) must lie in 1..=4",
        ),
        (
            r#"{"ppo": {"discount": {"decay_rate": 10}}}"#,
            "discount.decay_rate` (10) must lie in (0, 1]",
        ),
        (
            r#"{"ppo": {"actor_lr": {"decay_rate": 10}}}"#,
            "actor_lr.decay_rate",
        ),
        (r#"{"ppo": {"total_steps": 0}}"#, "total_steps"),
    ];
    for (text, message) in cases {
        let config = RunConfig::from_text(text, FileFormat::Json).unwrap();
        let err = config.validate().unwrap_err();
        assert!(err.contains(message), "{text}: {err}");
    }
}

// ---- Gymnasium traces ----

/// The first episode of a Gymnasium reference trace, edited by `edit`, written to a file.
fn gymnasium_line(trace: &str, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/gymnasium");
    let text = std::fs::read_to_string(dir.join(trace)).unwrap();
    let mut episode: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    edit(&mut episode);
    let path = scratch(name).join("trace.jsonl");
    std::fs::write(&path, episode.to_string()).unwrap();
    path
}

#[test]
fn a_gymnasium_episode_that_stops_early_is_a_mismatch() {
    use symrl::envs::gymnasium::replay;
    let path = gymnasium_line("cartpole_v1.jsonl", "early", |e| {
        e["steps"].as_array_mut().unwrap().truncate(3);
    });
    let report = replay(&mut symrl::envs::cartpole::CartPole::new(), &path).unwrap();
    assert_eq!(report.mismatches.len(), 1, "{report}");
    let m = report.mismatches[0].to_string();
    assert!(m.contains("episode end") && m.contains("early"), "{m}");
}

#[test]
fn a_trace_of_another_environment_is_named_as_such() {
    use symrl::envs::gymnasium::replay;
    let path = gymnasium_line("pendulum_v1.jsonl", "other-env", |_| {});
    let err = replay(&mut symrl::envs::cartpole::CartPole::new(), &path)
        .unwrap_err()
        .to_string();
    assert!(err.contains("this is a Pendulum-v1 trace"), "{err}");
}

// ---- arbitrary bytes ----

/// Arbitrary JSON values, a few levels deep, with keys that a configuration or a trace
/// could hold.
fn json_value() -> impl Strategy<Value = Value> {
    let key = prop_oneof![
        Just("ppo".to_owned()),
        Just("net".to_owned()),
        Just("env".to_owned()),
        Just("blocks".to_owned()),
        Just("actor_lr".to_owned()),
        Just("base".to_owned()),
        Just("critic_loss".to_owned()),
        Just("huber".to_owned()),
        Just("position".to_owned()),
        Just("steps".to_owned()),
        "[a-z_]{1,8}",
    ];
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_map(|x| json!(x)),
        "[ -~]{0,8}".prop_map(Value::from),
    ];
    leaf.prop_recursive(4, 32, 6, move |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..6).prop_map(Value::from),
            proptest::collection::btree_map(key.clone(), inner, 0..6)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Writes `bytes` as `file` of the checkpoint and records its checksum, so that the
/// parser, not the checksum, meets them.
fn plant(checkpoint: &Path, file: &str, bytes: &[u8]) {
    std::fs::write(checkpoint.join(file), bytes).unwrap();
    let sums_path = checkpoint.join("checksums.json");
    let mut sums: Value = serde_json::from_slice(&std::fs::read(&sums_path).unwrap()).unwrap();
    sums[file] = json!(sha256_hex(bytes));
    std::fs::write(sums_path, sums.to_string()).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn a_shipped_png_with_bytes_changed_or_cut_never_panics_the_decoder(
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        keep in any::<usize>(),
    ) {
        let mut bytes = std::fs::read(shipped_maps().join("city24.png")).unwrap();
        for (i, b) in flips {
            let n = bytes.len();
            bytes[i % n] = b;
        }
        bytes.truncate(keep % (bytes.len() + 1));
        let _ = MapLayers::from_png("city24.png", &bytes, &MapRules::default());
    }

    #[test]
    fn arbitrary_text_never_panics_the_trace_parser(text in "\\PC{0,300}") {
        let _ = replay(&text);
    }

    #[test]
    fn arbitrary_values_in_a_trace_line_never_panic_the_replay(
        field in prop_oneof![
            Just("map"), Just("width"), Just("gym_size"), Just("init"), Just("init_remaining"),
            Just("num_steps"), Just("steps"), Just("final"), Just("actions"), Just("policy"),
        ],
        inner in prop_oneof![Just(None), Just(Some("position")), Just(Some("budget")), Just(Some("target"))],
        value in json_value(),
        steps in proptest::collection::vec(
            proptest::collection::btree_map(
                prop_oneof![Just("action"), Just("mask"), Just("pos"), Just("budget"), Just("reward")],
                prop_oneof![(0i64..9).prop_map(Value::from), json_value()],
                0..5,
            ),
            0..4,
        ),
    ) {
        let line = trace_line(|l| {
            l["steps"] = Value::from(steps.into_iter()
                .map(|s| Value::Object(s.into_iter().map(|(k, v)| (k.to_owned(), v)).collect()))
                .collect::<Vec<_>>());
            match inner {
                Some(key) if field == "init" => l["init"][key] = value,
                _ => l[field] = value,
            }
        });
        let _ = replay(&line);
        let heuristic = line.replace("\"steps\"", "\"actions\"");
        let _ = replay(&heuristic);
    }

    #[test]
    fn arbitrary_configs_never_panic_the_config_parser(
        text in "\\PC{0,200}",
        value in json_value(),
    ) {
        let _ = RunConfig::from_text(&text, FileFormat::Json);
        let _ = RunConfig::from_text(&text, FileFormat::Toml);
        if let Ok(config) = RunConfig::from_text(&value.to_string(), FileFormat::Json) {
            let _ = config.validate();
        }
    }

    #[test]
    fn arbitrary_sidecars_never_panic_the_checkpoint_readers(
        file in prop_oneof![Just("state.json"), Just("run.json"), Just("checksums.json"), Just("LATEST"),
                            Just("optimizer.safetensors"), Just("actor.safetensors")],
        bytes in prop_oneof![
            proptest::collection::vec(any::<u8>(), 0..300),
            json_value().prop_map(|v| v.to_string().into_bytes()),
        ],
    ) {
        let (dir, newest) = saved_run("fuzz");
        match file {
            "checksums.json" => std::fs::write(newest.join(file), &bytes).unwrap(),
            "LATEST" => std::fs::write(checkpoint::checkpoints_dir(&dir).join(file), &bytes).unwrap(),
            _ => plant(&newest, file, &bytes),
        }
        if let Ok(Some(found)) = checkpoint::latest(&dir) {
            let _ = checkpoint::read_state::<u32>(&found);
            let _ = checkpoint::read_sidecar::<RunConfig>(&found);
            let _ = checkpoint::load_nets(&found, &mut nets(3));
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
