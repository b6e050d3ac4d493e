//! Which of the example programs wrote a run: a program given another program's run
//! directory or configuration file says so, instead of failing on the first field it does
//! not know.
//!
//! The programs' configurations differ in their fields: `uav_cpp`'s has `maps` and `env`;
//! the classic-control programs' have an MLP (`net.hidden`) and PPO settings, and of those
//! only Pendulum's Gaussian PPO normalises rewards (`ppo.normalize_rewards`, fixed by each
//! program).

use serde_json::Value;
use std::path::Path;

/// The program that wrote the run configuration `config` (the text of a `config.json`, or
/// of a checkpoint's `run.json`), when its fields say so.
pub fn writer(config: &Value) -> Option<&'static str> {
    let object = config.as_object()?;
    if object.contains_key("maps") || object.contains_key("env") {
        return Some("uav_cpp");
    }
    let mlp = config.pointer("/net/hidden").is_some();
    match config.pointer("/ppo/normalize_rewards") {
        Some(Value::Bool(true)) if mlp => Some("pendulum"),
        Some(Value::Bool(false)) if mlp => Some("cartpole"),
        _ => None,
    }
}

/// The program that wrote `config`, when it is not `me`.
pub fn foreign(me: &str, config: &Value) -> Option<&'static str> {
    writer(config).filter(|other| *other != me)
}

/// Refuses the run directory `dir` (named by the option `option`, such as `--out`) when its
/// `config.json` says that another program than `me` wrote it. A directory without one, or
/// with one that does not parse, is left to the checks that follow.
///
/// # Errors
/// `<option> <dir> holds a <other> run (see its config.json), not a <me> run; ...`.
pub fn refuse_foreign_run(me: &str, option: &str, dir: &Path) -> Result<(), String> {
    let Ok(text) = std::fs::read_to_string(dir.join("config.json")) else {
        return Ok(());
    };
    let Ok(config) = serde_json::from_str::<Value>(&text) else {
        return Ok(());
    };
    match foreign(me, &config) {
        Some(other) => Err(format!(
            "{option} {} holds a {other} run (see its config.json), not a {me} run; \
             choose another directory",
            dir.display()
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn each_programs_configuration_is_told_apart() {
        let classic = |normalize| json!({"agent": "baseline", "seed": 0, "net": {"hidden": [64], "nonlinearity": "tanh"}, "ppo": {"normalize_rewards": normalize}});
        assert_eq!(writer(&classic(false)), Some("cartpole"));
        assert_eq!(writer(&classic(true)), Some("pendulum"));
        assert_eq!(
            writer(&json!({"maps": [], "net": {"kernels": 4}})),
            Some("uav_cpp")
        );
        assert_eq!(writer(&json!({"ppo": {"epochs": 3}})), None);
        assert_eq!(writer(&json!({"net": {"hidden": [1]}})), None);
        assert_eq!(writer(&json!([1])), None);
        assert_eq!(foreign("uav_cpp", &classic(false)), Some("cartpole"));
        assert_eq!(foreign("cartpole", &classic(false)), None);
    }
}
