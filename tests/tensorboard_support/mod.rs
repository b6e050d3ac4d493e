//! What the tests that hand a run directory to TensorBoard's own reader share: the map
//! of the trainer's tags to their JSON fields, and running
//! `tests/tensorboard_support/check_events.py` (Python is `$SYMRL_PYTHON`, or `python3`),
//! which says that it skips, and why, without Python or the `tensorboard` package.
#![allow(dead_code)] // each test binary uses a different subset

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use symrl::ppo::records::{evaluation_record, iteration_record};
use symrl::ppo::{IterationReport, Progress};

/// `tag -> (file, key)` of every tagged scalar the trainer logs, with `action_stds`
/// standard deviations of a continuous policy.
pub fn trainer_tags(action_stds: usize) -> BTreeMap<String, (String, String)> {
    let progress = Progress::default();
    let report = IterationReport {
        progress,
        episodes: Vec::new(),
        update: Default::default(),
        gamma: 0.99,
        collect_seconds: 0.0,
        update_seconds: 0.0,
        explained_variance: None,
        learning_rates: (0.0, 0.0),
        action_stds: vec![1.0; action_stds],
        reduced_bytes: 0,
        exchange_seconds: 0.0,
    };
    let mut tags = BTreeMap::new();
    for (file, record) in [
        ("metrics.jsonl", iteration_record(&report, 0.0, 0.0)),
        ("evaluations.jsonl", evaluation_record(progress, &[])),
    ] {
        for s in record.scalars() {
            if let Some(tag) = s.tag() {
                tags.insert(tag.to_owned(), (file.to_owned(), s.key().to_owned()));
            }
        }
    }
    tags
}

/// The tags of the list that every discrete run of the trainer has values of,
/// CleanRL's names first.
pub const CLEANRL_AND_SYMRL_TAGS: [&str; 15] = [
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/learning_rate",
    "charts/SPS",
    "losses/value_loss",
    "losses/policy_loss",
    "losses/entropy",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
    "losses/actor_regularizer",
    "losses/critic_regularizer",
    "charts/discount",
    "charts/solved_ratio",
    "charts/coverage_ratio",
];

/// Reads the event files of `dir` with TensorBoard's `EventAccumulator` and compares every
/// tag of `tags`, step and value with the JSON lines; panics on a difference. Returns the
/// reader's report (`tag: N points, steps a..b` per tag), or `None` after saying that it
/// skipped.
pub fn check_events(dir: &Path, tags: &BTreeMap<String, (String, String)>) -> Option<String> {
    let tags_path = dir.with_extension("tags.json");
    std::fs::write(&tags_path, serde_json::to_string_pretty(tags).unwrap()).unwrap();
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tensorboard_support/check_events.py");
    let python = std::env::var("SYMRL_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let output = Command::new(&python)
        .arg(&script)
        .arg(dir)
        .arg(&tags_path)
        .output();
    let _ = std::fs::remove_file(&tags_path);
    let output = match output {
        Ok(output) => output,
        Err(e) => {
            eprintln!(
                "SKIPPED the TensorBoard reader's check: no Python at `{python}` ({e}); set SYMRL_PYTHON to a Python with the `tensorboard` package (`.ci/run` makes one)"
            );
            return None;
        }
    };
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    if output.status.code() == Some(3) {
        eprintln!(
            "SKIPPED the TensorBoard reader's check: `{python}` has no `tensorboard` package ({}); set SYMRL_PYTHON to a Python with it (`.ci/run` makes one)",
            text.trim()
        );
        return None;
    }
    eprintln!("{text}");
    assert!(
        output.status.success(),
        "TensorBoard's reader disagrees on {}:\n{text}",
        dir.display()
    );
    Some(text)
}

/// Asserts that the reader's `report` holds a curve of each of `tags`.
pub fn assert_curves(report: &str, tags: &[&str]) {
    for tag in tags {
        assert!(
            report.lines().any(|l| l.starts_with(&format!("{tag}: "))),
            "no curve of {tag} in TensorBoard's reading:\n{report}"
        );
    }
}
