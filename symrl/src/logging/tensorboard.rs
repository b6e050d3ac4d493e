//! The TensorBoard writer: one event file per run directory.

use super::tfrecord::{frame, scalar_event, scan, summary_step, version_event};
use super::{read_existing, reopen, unix_time, LogError, Logger, Record, Repair};
use std::fs::File;
use std::io::Write;
use std::ops::Range;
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
    /// What the last `open` found damaged.
    repairs: Vec<Repair>,
}

impl TensorBoard {
    /// A writer into the run directory `dir` (created when the logger is opened).
    pub fn new(dir: impl AsRef<Path>) -> Self {
        TensorBoard {
            path: dir.as_ref().join(EVENT_FILE),
            file: None,
            repairs: Vec::new(),
        }
    }

    /// The event file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// What a resumed run says of the `damaged` bytes among `records`: where they lie (between
/// the steps of the records around them) and that they were dropped.
fn damage_note(records: &[(Range<usize>, &[u8])], damaged: &Range<usize>, step: u64) -> String {
    let before = records
        .iter()
        .rev()
        .filter(|(r, _)| r.end <= damaged.start)
        .find_map(|(_, e)| summary_step(e));
    let after = records
        .iter()
        .filter(|(r, _)| r.start >= damaged.end)
        .find_map(|(_, e)| summary_step(e));
    let place = match (before, after) {
        (Some(b), Some(a)) => format!("between the records of steps {b} and {a}"),
        (Some(b), None) => format!("after the record of step {b}"),
        (None, Some(a)) => format!("before the record of step {a}"),
        (None, None) => "with no intact record around them".to_string(),
    };
    let fate = if after.is_some_and(|a| a <= step) {
        "dropped; every intact record around them is kept"
    } else {
        "dropped with the records after the run's step, which it writes again"
    };
    format!(
        "bytes {}..{} ({} bytes) hold no intact record, {place}: {fate}",
        damaged.start,
        damaged.end,
        damaged.len()
    )
}

impl Logger for TensorBoard {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        let mut kept = Vec::new();
        frame(&version_event(unix_time()), &mut kept);
        self.repairs.clear();
        if let Some(step) = resume_from {
            let old = read_existing(&self.path)?;
            let found = scan(&old);
            for (range, event) in &found.records {
                if summary_step(event).is_some_and(|s| s <= step) {
                    kept.extend_from_slice(&old[range.clone()]);
                }
            }
            for damaged in &found.damaged {
                self.repairs.push(Repair {
                    path: self.path.clone(),
                    message: damage_note(&found.records, damaged, step),
                });
            }
        }
        self.file = Some(reopen(&self.path, &kept, resume_from.is_some())?);
        Ok(())
    }

    fn take_repairs(&mut self) -> Vec<Repair> {
        std::mem::take(&mut self.repairs)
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
    use super::super::tfrecord::records;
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

    #[test]
    fn a_damaged_record_in_the_middle_loses_no_other_and_is_said() {
        let dir = temp_dir("damaged");
        let mut tb = TensorBoard::new(&dir);
        tb.open(None).unwrap();
        for step in [10, 20, 30, 40, 50] {
            tb.log(&record(step)).unwrap();
        }
        let mut bytes = std::fs::read(tb.path()).unwrap();
        let second = records(&bytes)[2].0.clone();
        bytes[(second.start + second.end) / 2] ^= 0x40;
        std::fs::write(tb.path(), &bytes).unwrap();

        let mut tb = TensorBoard::new(&dir);
        tb.open(Some(40)).unwrap();
        assert_eq!(steps(tb.path()), [10, 30, 40]);
        let repairs = tb.take_repairs();
        assert_eq!(repairs.len(), 1, "{repairs:?}");
        let expected = format!(
            "bytes {}..{} ({} bytes) hold no intact record, between the records of steps 10 \
             and 30: dropped; every intact record around them is kept",
            second.start,
            second.end,
            second.len()
        );
        assert_eq!(repairs[0].message, expected);
        assert_eq!(repairs[0].path, tb.path());
        assert!(tb.take_repairs().is_empty(), "handed over once");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
