//! The JSON lines writer: `metrics.jsonl` and `evaluations.jsonl` in the run directory.

use super::{read_existing, reopen, LogError, Logger, Record, Stream, Value};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The file of the iterations' lines in the run directory.
pub const METRICS_FILE: &str = "metrics.jsonl";

/// The file of the evaluations' lines in the run directory.
pub const EVALUATIONS_FILE: &str = "evaluations.jsonl";

/// The JSON field of every record that holds its step.
pub const STEP_KEY: &str = "env_steps";

/// Writes each record as one JSON object per line, its scalars as fields in their order
/// (counts as integers, missing values as `null`): iterations into `DIR/metrics.jsonl`,
/// evaluations into `DIR/evaluations.jsonl`. The step of a line is its `env_steps` field,
/// which every record of the trainer has.
#[derive(Debug)]
pub struct JsonLines {
    iterations: Lines,
    evaluations: Lines,
}

/// One file of lines.
#[derive(Debug)]
struct Lines {
    path: PathBuf,
    file: Option<File>,
}

impl JsonLines {
    /// A writer into the run directory `dir` (created when the logger is opened).
    pub fn new(dir: impl AsRef<Path>) -> Self {
        let lines = |name: &str| Lines {
            path: dir.as_ref().join(name),
            file: None,
        };
        JsonLines {
            iterations: lines(METRICS_FILE),
            evaluations: lines(EVALUATIONS_FILE),
        }
    }

    /// The file of the iterations' lines.
    pub fn metrics_path(&self) -> &Path {
        &self.iterations.path
    }

    /// The file of the evaluations' lines.
    pub fn evaluations_path(&self) -> &Path {
        &self.evaluations.path
    }
}

impl Lines {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        let mut kept = String::new();
        if let Some(step) = resume_from {
            let old = read_existing(&self.path)?;
            // A line cut short by a kill has no newline and does not parse.
            for line in String::from_utf8_lossy(&old).split_inclusive('\n') {
                let parsed = serde_json::from_str::<serde_json::Value>(line).ok();
                let line_step = parsed.as_ref().and_then(|v| v[STEP_KEY].as_u64());
                if line.ends_with('\n') && line_step.is_some_and(|s| s <= step) {
                    kept.push_str(line);
                }
            }
        }
        self.file = Some(reopen(&self.path, kept.as_bytes(), resume_from.is_some())?);
        Ok(())
    }

    fn write(&mut self, record: &Record) -> Result<(), LogError> {
        let file = self.file.as_mut().ok_or_else(|| LogError::NotOpened {
            path: self.path.clone(),
        })?;
        let fields: Vec<String> = record
            .scalars()
            .iter()
            .map(|s| {
                let key = serde_json::Value::from(s.key());
                format!("{key}:{}", json(s.value()))
            })
            .collect();
        let line = format!("{{{}}}\n", fields.join(","));
        file.write_all(line.as_bytes())
            .and_then(|()| file.flush())
            .map_err(|e| LogError::io(&self.path, &e))
    }
}

/// A value as JSON: the shortest text that reads back to the same `f32` or `f64`, as
/// `serde_json` writes the fields of a struct (non-finite numbers as `null`).
fn json(value: Value) -> String {
    let text = match value {
        Value::Count(n) => serde_json::to_string(&n),
        Value::Single(v) => serde_json::to_string(&v),
        Value::Double(v) => serde_json::to_string(&v),
        Value::Missing => Ok("null".to_owned()),
    };
    text.expect("numbers serialise")
}

impl Logger for JsonLines {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        self.iterations.open(resume_from)?;
        self.evaluations.open(resume_from)
    }

    fn log(&mut self, record: &Record) -> Result<(), LogError> {
        match record.stream() {
            Stream::Iteration => self.iterations.write(record),
            Stream::Evaluation => self.evaluations.write(record),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(stream: Stream, step: u64) -> Record {
        let mut r = Record::new(stream, step, 0.0);
        r.push("iteration", None, Value::Count(step / 10))
            .push(STEP_KEY, None, Value::Count(step))
            .push("actor_loss", Some("losses/actor_loss"), Value::Single(0.1))
            .push("gamma", Some("charts/discount"), Value::Double(0.1))
            .push(
                "mean_return",
                Some("charts/episodic_return"),
                Value::Missing,
            );
        r
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("symrl-jsonl-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn lines_are_what_serde_writes_for_a_struct() {
        #[derive(serde::Serialize)]
        struct Line {
            iteration: u64,
            env_steps: u64,
            actor_loss: f32,
            gamma: f64,
            mean_return: Option<f64>,
        }
        let dir = temp_dir("fields");
        let mut log = JsonLines::new(&dir);
        log.open(None).unwrap();
        log.log(&record(Stream::Iteration, 30)).unwrap();
        let expected = serde_json::to_string(&Line {
            iteration: 3,
            env_steps: 30,
            actor_loss: 0.1,
            gamma: 0.1,
            mean_return: None,
        })
        .unwrap();
        let text = std::fs::read_to_string(log.metrics_path()).unwrap();
        assert_eq!(text, format!("{expected}\n"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_resumed_run_drops_later_and_torn_lines() {
        let dir = temp_dir("resume");
        let mut log = JsonLines::new(&dir);
        log.open(None).unwrap();
        for step in [10, 20, 30] {
            log.log(&record(Stream::Iteration, step)).unwrap();
        }
        log.log(&record(Stream::Evaluation, 20)).unwrap();
        log.log(&record(Stream::Evaluation, 30)).unwrap();
        let mut file = std::fs::OpenOptions::new()
            .append(true)
            .open(log.metrics_path())
            .unwrap();
        file.write_all(b"{\"iteration\":4,\"env_steps\":4").unwrap();
        drop(file);

        let mut log = JsonLines::new(&dir);
        log.open(Some(20)).unwrap();
        log.log(&record(Stream::Iteration, 30)).unwrap();
        let steps = |path: &Path| -> Vec<u64> {
            std::fs::read_to_string(path)
                .unwrap()
                .lines()
                .map(|l| {
                    serde_json::from_str::<serde_json::Value>(l).unwrap()[STEP_KEY]
                        .as_u64()
                        .unwrap()
                })
                .collect()
        };
        assert_eq!(steps(log.metrics_path()), [10, 20, 30]);
        assert_eq!(steps(log.evaluations_path()), [20]);

        let mut log = JsonLines::new(&dir);
        log.open(None).unwrap();
        assert_eq!(steps(log.metrics_path()), Vec::<u64>::new());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
