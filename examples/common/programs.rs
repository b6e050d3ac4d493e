//! Which of the example programs wrote a run: a program given another program's run
//! directory or configuration file says so, instead of failing on the first field it does
//! not know.
//!
//! The programs' configurations differ in their fields: `uav_cpp`'s has `maps` and `env`;
//! the classic-control programs' have an MLP (`net.hidden`) and PPO settings, and of those
//! only Pendulum's Gaussian PPO normalises rewards (`ppo.normalize_rewards`, fixed by each
//! program).

use serde_json::Value;
use std::path::{Path, PathBuf};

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

/// A run directory that another program wrote.
#[derive(Debug, thiserror::Error)]
#[error(
    "{option} {} holds a {writer} run (see its config.json), not a {program} run; choose \
     another directory",
    dir.display()
)]
pub struct ForeignRun {
    /// The option that named the directory (`--out`, `--run`).
    pub option: &'static str,
    /// The directory.
    pub dir: PathBuf,
    /// The program that wrote the run found there.
    pub writer: &'static str,
    /// The program that was given it.
    pub program: &'static str,
}

/// Refuses the run directory `dir` (named by the option `option`) when its `config.json`
/// says that another program than `program` wrote it. A directory without one, or with one
/// that does not parse, is left to the checks that follow.
///
/// # Errors
/// [`ForeignRun`], naming both programs.
pub fn refuse_foreign_run(
    program: &'static str,
    option: &'static str,
    dir: &Path,
) -> Result<(), ForeignRun> {
    let config = std::fs::read_to_string(dir.join("config.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<Value>(&text).ok());
    match config.as_ref().and_then(|c| foreign(program, c)) {
        Some(writer) => Err(ForeignRun {
            option,
            dir: dir.to_path_buf(),
            writer,
            program,
        }),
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
