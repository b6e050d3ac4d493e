//! The TensorBoard writer: one event file per run directory.

use super::tfrecord::{frame, records, scalar_event, summary_step, version_event};
use super::{read_existing, reopen, unix_time, LogError, Logger, Record};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The name of the event file in the run directory (TensorBoard reads every file whose
/// name holds `tfevents`). One fixed name per directory: a resumed run rewrites it rather
/// than adding a second file whose steps would repeat the first's.
pub const EVENT_FILE: &str = "events.out.tfevents.symrl";

/// Writes the records as scalar summaries into `DIR/events.out.tfevents.symrl`, each
/// record one `Event` at its step (environment steps) and wall time, with one value per
/// scalar that has a tag. Look at them with `tensorboard --logdir DIR` (or a parent of
/// several run directories, to see the runs side by side).
#[derive(Debug)]
pub struct TensorBoard {
    path: PathBuf,
    file: Option<File>,
}

impl TensorBoard {
    /// A writer into the run directory `dir` (created when the logger is opened).
    pub fn new(dir: impl AsRef<Path>) -> Self {
        TensorBoard {
            path: dir.as_ref().join(EVENT_FILE),
            file: None,
        }
    }

    /// The event file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Logger for TensorBoard {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        let mut kept = Vec::new();
        frame(&version_event(unix_time()), &mut kept);
        if let Some(step) = resume_from {
            let old = read_existing(&self.path)?;
            for (range, event) in records(&old) {
                if summary_step(event).is_some_and(|s| s <= step) {
                    kept.extend_from_slice(&old[range]);
                }
            }
        }
        self.file = Some(reopen(&self.path, &kept, resume_from.is_some())?);
        Ok(())
    }

    fn log(&mut self, record: &Record) -> Result<(), LogError> {
        let file = self.file.as_mut().ok_or_else(|| LogError::NotOpened {
            path: self.path.clone(),
        })?;
        let scalars = record
            .scalars()
            .iter()
            .filter_map(|s| Some((s.tag()?, s.value().as_f32()?)));
        let mut bytes = Vec::new();
        frame(
            &scalar_event(record.wall_time(), record.step(), scalars),
            &mut bytes,
        );
        file.write_all(&bytes)
            .and_then(|()| file.flush())
            .map_err(|e| LogError::io(&self.path, &e))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Stream, Value};
    use super::*;

    fn record(step: u64) -> Record {
        let mut r = Record::new(Stream::Iteration, step, 100.0 + step as f64);
        r.push("iteration", None, Value::Count(step / 10))
            .push(
                "entropy",
                Some("losses/entropy"),
                Value::Single(step as f32),
            )
            .push(
                "mean_return",
                Some("charts/episodic_return"),
                Value::Missing,
            );
        r
    }

    /// `(step, [(tag, value)])` of every summary event of the file, in order.
    fn read(path: &Path) -> Vec<(u64, usize)> {
        let bytes = std::fs::read(path).unwrap();
        records(&bytes)
            .into_iter()
            .filter_map(|(_, e)| Some((summary_step(e)?, e.len())))
            .collect()
    }

    fn steps(path: &Path) -> Vec<u64> {
        read(path).into_iter().map(|(s, _)| s).collect()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("symrl-tb-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_resumed_run_keeps_the_steps_up_to_its_checkpoint_once() {
        let dir = temp_dir("resume");
        let mut tb = TensorBoard::new(&dir);
        tb.open(None).unwrap();
        for step in [10, 20, 30, 40] {
            tb.log(&record(step)).unwrap();
        }
        // Killed in the middle of writing step 50.
        let mut partial = Vec::new();
        frame(
            &scalar_event(1.0, 50, [("losses/entropy", 5.0)]),
            &mut partial,
        );
        let mut file = std::fs::OpenOptions::new()
            .append(true)
            .open(tb.path())
            .unwrap();
        file.write_all(&partial[..partial.len() - 3]).unwrap();
        drop(file);
        assert_eq!(steps(tb.path()), [10, 20, 30, 40]);

        // Resumed from the checkpoint at step 20.
        let mut tb = TensorBoard::new(&dir);
        tb.open(Some(20)).unwrap();
        for step in [30, 40, 50] {
            tb.log(&record(step)).unwrap();
        }
        assert_eq!(steps(tb.path()), [10, 20, 30, 40, 50]);
        let bytes = std::fs::read(tb.path()).unwrap();
        let all = records(&bytes);
        assert_eq!(
            all.last().unwrap().0.end,
            bytes.len(),
            "no torn record left"
        );
        assert_eq!(summary_step(all[0].1), None, "the version event first");
        assert_eq!(
            all.iter()
                .filter(|(_, e)| summary_step(e).is_none())
                .count(),
            1
        );

        // A new run in the same directory starts afresh.
        let mut tb = TensorBoard::new(&dir);
        tb.open(None).unwrap();
        tb.log(&record(10)).unwrap();
        assert_eq!(steps(tb.path()), [10]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_tagged_present_values_are_written_and_logging_needs_opening() {
        let dir = temp_dir("tags");
        let mut tb = TensorBoard::new(&dir);
        let err = tb.log(&record(1)).unwrap_err();
        assert!(matches!(err, LogError::NotOpened { .. }), "{err}");
        tb.open(None).unwrap();
        tb.log(&record(10)).unwrap();
        let expected = scalar_event(110.0, 10, [("losses/entropy", 10.0)]);
        let bytes = std::fs::read(tb.path()).unwrap();
        assert_eq!(records(&bytes)[1].1, expected.as_slice());
        assert_eq!(read(tb.path()), [(10, expected.len())]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
