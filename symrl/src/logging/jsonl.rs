//! The JSON lines writer: `metrics.jsonl` and `evaluations.jsonl` in the run directory.

use super::{read_existing, reopen, LogError, Logger, Record, Repair, Stream, Value};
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
    /// What the last `open` found damaged.
    repairs: Vec<Repair>,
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
            repairs: Vec::new(),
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
    fn open(&mut self, resume_from: Option<u64>) -> Result<Vec<Repair>, LogError> {
        let (kept, repairs) = match resume_from {
            Some(step) => self.kept_until(step)?,
            None => (Vec::new(), Vec::new()),
        };
        self.file = Some(reopen(&self.path, &kept, resume_from.is_some())?);
        Ok(repairs)
    }

    /// The bytes of the file that a run resumed at `step` keeps: its lines up to `step`,
    /// with any damaged line among them as it is (a line that is not a JSON object with an
    /// `env_steps` count), and what was damaged. Lines after `step` and a last line cut
    /// short (no newline: a kill in the middle of a write) are dropped as a matter of
    /// course; a damaged line after the last kept one is dropped with them, and said.
    fn kept_until(&self, step: u64) -> Result<(Vec<u8>, Vec<Repair>), LogError> {
        let old = read_existing(&self.path)?;
        let mut kept = Vec::new();
        let mut repairs = Vec::new();
        // Damaged lines since the last kept one: `(line number, bytes, why)`.
        let mut damaged: Vec<(usize, &[u8], String)> = Vec::new();
        let mut last_kept = None;
        for (i, line) in old.split_inclusive(|&b| b == b'\n').enumerate() {
            if !line.ends_with(b"\n") {
                break;
            }
            match line_step(line) {
                Ok(s) if s <= step => {
                    for (number, bytes, why) in damaged.drain(..) {
                        kept.extend_from_slice(bytes);
                        let place = match last_kept {
                            Some(before) => {
                                format!("between the records of steps {before} and {s}")
                            }
                            None => format!("before the record of step {s}"),
                        };
                        repairs.push(self.repair(format!(
                            "line {number} {why}; kept as it is, {place}: repair or remove it"
                        )));
                    }
                    kept.extend_from_slice(line);
                    last_kept = Some(s);
                }
                Ok(_) => {}
                Err(why) => damaged.push((i + 1, line, why)),
            }
        }
        for (number, _, why) in damaged {
            repairs.push(self.repair(format!(
                "line {number} {why}; dropped with the records after step {step}, which the \
                 resumed run writes again"
            )));
        }
        Ok((kept, repairs))
    }

    fn repair(&self, message: String) -> Repair {
        Repair {
            path: self.path.clone(),
            message,
        }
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

/// The step of a line of a log, or why it is not a record.
fn line_step(line: &[u8]) -> Result<u64, String> {
    let value: serde_json::Value =
        serde_json::from_slice(line).map_err(|e| format!("is not JSON ({e})"))?;
    value[STEP_KEY]
        .as_u64()
        .ok_or_else(|| format!("is not a record (no `{STEP_KEY}` count)"))
}

impl Logger for JsonLines {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        self.repairs = self.iterations.open(resume_from)?;
        let more = self.evaluations.open(resume_from)?;
        self.repairs.extend(more);
        Ok(())
    }

    fn take_repairs(&mut self) -> Vec<Repair> {
        std::mem::take(&mut self.repairs)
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

    #[test]
    fn a_damaged_line_is_kept_in_place_or_dropped_after_the_step_and_said() {
        let dir = temp_dir("damaged");
        let mut log = JsonLines::new(&dir);
        log.open(None).unwrap();
        for step in [10, 20, 30, 40] {
            log.log(&record(Stream::Iteration, step)).unwrap();
        }
        let text = std::fs::read_to_string(log.metrics_path()).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        lines.insert(1, "{\"iteration\":2,\"env_st\u{1}ps\":20");
        lines.insert(3, "{\"no\":\"step\"}");
        lines.push("garbage");
        let damaged = format!("{}\n{{\"torn", lines.join("\n"));
        std::fs::write(log.metrics_path(), &damaged).unwrap();

        let mut log = JsonLines::new(&dir);
        log.open(Some(30)).unwrap();
        let kept = std::fs::read_to_string(log.metrics_path()).unwrap();
        assert_eq!(kept.lines().collect::<Vec<_>>(), lines[..5], "{kept}");
        let repairs: Vec<String> = log
            .take_repairs()
            .iter()
            .map(|r| r.message.clone())
            .collect();
        assert_eq!(repairs.len(), 3, "{repairs:?}");
        assert!(
            repairs[0].starts_with("line 2 is not JSON")
                && repairs[0].ends_with(
                    "kept as it is, between the records of steps 10 and 20: repair or remove it"
                ),
            "{repairs:?}"
        );
        assert!(
            repairs[1].starts_with("line 4 is not a record (no `env_steps` count)")
                && repairs[1].contains("between the records of steps 20 and 30"),
            "{repairs:?}"
        );
        assert!(
            repairs[2].starts_with("line 7 is not JSON")
                && repairs[2].contains("dropped with the records after step 30"),
            "{repairs:?}"
        );
        assert!(log.take_repairs().is_empty(), "handed over once");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
