//! Training curves in files: what a run reports, written as JSON lines and as TensorBoard
//! event files.
//!
//! A [`Record`] is one point of the curves: its step (environment steps), its wall time,
//! and named scalars, each with the key of its JSON field and, where it is drawn, the tag
//! of its TensorBoard chart. A [`Logger`] receives the records of a run; the writers are
//! [`JsonLines`] (`metrics.jsonl`, `evaluations.jsonl`) and [`TensorBoard`] (an event file
//! that `tensorboard --logdir` reads), and a pair or a `Vec` of loggers writes to each.
//! The trainer builds the records ([`Trainer::with_logger`](crate::ppo::Trainer::with_logger)
//! attaches a logger in one line); this module knows nothing of training.
//!
//! # Resuming and crashes
//!
//! A logger is [opened](Logger::open) before its first record with the step the run
//! resumes from (`None` for a new run). It then drops the records of its files that come
//! after that step (they were written by a run killed after its last checkpoint, and the
//! resumed run writes those steps again), together with a last record cut short by a kill
//! in the middle of a write, rewriting each file atomically before it appends. So a run
//! killed with `kill -9` and resumed leaves one curve, with no step twice and none missing.
//!
//! Damage in the middle of a file (a line that is not a record, a TensorBoard record whose
//! checksum fails) loses nothing else: every intact record up to the step is kept, and the
//! logger says what it found and did ([`Logger::take_repairs`]). A damaged JSON line among
//! the kept ones stays as it is (its text may be repaired by hand, and the step keeps its
//! place in both files); a damaged TensorBoard record is dropped (TensorBoard's reader
//! stops at the first one), and reading resumes at the next intact record.

mod jsonl;
mod tensorboard;
pub mod tfrecord;

pub use jsonl::{JsonLines, EVALUATIONS_FILE, METRICS_FILE};
pub use tensorboard::{TensorBoard, EVENT_FILE};

/// The files a run's curves are written to: [`METRICS_FILE`], [`EVALUATIONS_FILE`] and
/// [`EVENT_FILE`] (for [`Layout::with_files`](crate::io::run_dir::Layout::with_files)).
pub const CURVE_FILES: &[&str] = &[METRICS_FILE, EVALUATIONS_FILE, EVENT_FILE];

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The value of one scalar of a record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A count (written as a JSON integer).
    Count(u64),
    /// A single-precision value.
    Single(f32),
    /// A double-precision value (TensorBoard stores it in single precision).
    Double(f64),
    /// No value this time (JSON `null`; no TensorBoard event): the mean return of an
    /// iteration in which no episode finished, say.
    Missing,
}

impl Value {
    /// An optional double: [`Value::Missing`] for `None`.
    pub fn maybe(value: Option<f64>) -> Self {
        value.map_or(Value::Missing, Value::Double)
    }

    /// The value in the single precision of a TensorBoard scalar, `None` when missing.
    pub fn as_f32(self) -> Option<f32> {
        match self {
            Value::Count(n) => Some(n as f32),
            Value::Single(v) => Some(v),
            Value::Double(v) => Some(v as f32),
            Value::Missing => None,
        }
    }
}

/// One named scalar of a record.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    key: String,
    tag: Option<String>,
    value: Value,
}

impl Scalar {
    /// The key of its JSON field.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// The tag of its TensorBoard chart, `None` for values that only the JSON lines hold
    /// (the iteration's number, the step itself).
    pub fn tag(&self) -> Option<&str> {
        self.tag.as_deref()
    }

    /// The value.
    pub fn value(&self) -> Value {
        self.value
    }
}

/// Which curves a record belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// A training iteration's report.
    Iteration,
    /// An evaluation of the agent.
    Evaluation,
}

/// One point of a run's curves.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    stream: Stream,
    step: u64,
    wall_time: f64,
    scalars: Vec<Scalar>,
}

impl Record {
    /// An empty record of `stream` at `step` environment steps, made at `wall_time`
    /// (seconds since the Unix epoch).
    pub fn new(stream: Stream, step: u64, wall_time: f64) -> Self {
        Record {
            stream,
            step,
            wall_time,
            scalars: Vec::new(),
        }
    }

    /// Adds a scalar with the JSON `key` and, when it is drawn, the TensorBoard `tag`.
    pub fn push(&mut self, key: impl Into<String>, tag: Option<&str>, value: Value) -> &mut Self {
        self.scalars.push(Scalar {
            key: key.into(),
            tag: tag.map(str::to_owned),
            value,
        });
        self
    }

    /// Which curves it belongs to.
    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// Environment steps: the x-axis.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Seconds since the Unix epoch when it was made.
    pub fn wall_time(&self) -> f64 {
        self.wall_time
    }

    /// The scalars, in the order they were added.
    pub fn scalars(&self) -> &[Scalar] {
        &self.scalars
    }
}

/// Seconds since the Unix epoch: the wall time of a record made now.
pub fn unix_time() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Why a log could not be written.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LogError {
    /// A file of the log could not be read or written.
    #[error("log file {}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error's message.
        reason: String,
    },
    /// A record came before [`Logger::open`].
    #[error("the logger writing {} was not opened before its first record", path.display())]
    NotOpened {
        /// Where it writes.
        path: PathBuf,
    },
}

impl LogError {
    /// The I/O error `error` on `path`.
    fn io(path: &Path, error: &io::Error) -> Self {
        LogError::Io {
            path: path.to_owned(),
            reason: error.to_string(),
        }
    }
}

/// Damage a logger found in one of its files when it opened them to resume a run, and what
/// it did about it ([`Logger::take_repairs`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Repair {
    /// The file.
    pub path: PathBuf,
    /// What was damaged, where, and what became of it.
    pub message: String,
}

impl fmt::Display for Repair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

/// Receives the records of a run.
pub trait Logger: Send + Sync {
    /// Prepares the files before the first record: a new run (`resume_from: None`) starts
    /// them afresh; a run resumed at `Some(step)` keeps the records at or before `step`
    /// and drops the later ones and a truncated last record.
    ///
    /// # Errors
    /// When a file cannot be read or written.
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError>;

    /// Writes one record.
    ///
    /// # Errors
    /// When the logger was not opened, or its file cannot be written.
    fn log(&mut self, record: &Record) -> Result<(), LogError>;

    /// What the last [`open`](Self::open) found damaged in the files (beyond the records
    /// after the step and a last record cut short, which a resumed run drops as a matter of
    /// course) and what it did, handed over once: for the program to say. None by default.
    fn take_repairs(&mut self) -> Vec<Repair> {
        Vec::new()
    }
}

impl<L: Logger + ?Sized> Logger for Box<L> {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        (**self).open(resume_from)
    }

    fn log(&mut self, record: &Record) -> Result<(), LogError> {
        (**self).log(record)
    }

    fn take_repairs(&mut self) -> Vec<Repair> {
        (**self).take_repairs()
    }
}

/// Every logger of the list receives every record.
impl<L: Logger> Logger for Vec<L> {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        self.iter_mut().try_for_each(|l| l.open(resume_from))
    }

    fn log(&mut self, record: &Record) -> Result<(), LogError> {
        self.iter_mut().try_for_each(|l| l.log(record))
    }

    fn take_repairs(&mut self) -> Vec<Repair> {
        self.iter_mut().flat_map(|l| l.take_repairs()).collect()
    }
}

/// Both loggers receive every record: `(JsonLines::new(dir), TensorBoard::new(dir))`.
impl<A: Logger, B: Logger> Logger for (A, B) {
    fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
        self.0.open(resume_from)?;
        self.1.open(resume_from)
    }

    fn log(&mut self, record: &Record) -> Result<(), LogError> {
        self.0.log(record)?;
        self.1.log(record)
    }

    fn take_repairs(&mut self) -> Vec<Repair> {
        let mut repairs = self.0.take_repairs();
        repairs.extend(self.1.take_repairs());
        repairs
    }
}

/// Starts `path` with `kept` and opens it for appending. A resumed run rewrites it
/// atomically (a kill in the middle leaves the old file whole); a new run (`kept` is
/// nothing, or the file's header) truncates it in place, writing through a link as any
/// later record does.
fn reopen(path: &Path, kept: &[u8], resuming: bool) -> Result<std::fs::File, LogError> {
    use std::io::Write;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| LogError::io(dir, &e))?;
    }
    if resuming {
        crate::io::write_atomic(path, kept).map_err(|e| LogError::io(path, &e))?;
        return std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| LogError::io(path, &e));
    }
    let mut file = std::fs::File::create(path).map_err(|e| LogError::io(path, &e))?;
    file.write_all(kept)
        .and_then(|()| file.flush())
        .map_err(|e| LogError::io(path, &e))?;
    Ok(file)
}

/// The contents of `path`, empty when it does not exist.
fn read_existing(path: &Path) -> Result<Vec<u8>, LogError> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(bytes),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(LogError::io(path, &e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A logger that remembers what it received.
    #[derive(Default)]
    struct Memory {
        opened: Vec<Option<u64>>,
        steps: Vec<u64>,
    }

    impl Logger for Memory {
        fn open(&mut self, resume_from: Option<u64>) -> Result<(), LogError> {
            self.opened.push(resume_from);
            Ok(())
        }

        fn log(&mut self, record: &Record) -> Result<(), LogError> {
            self.steps.push(record.step());
            Ok(())
        }
    }

    #[test]
    fn pairs_and_lists_pass_everything_to_each_logger() {
        let mut pair = (
            Memory::default(),
            vec![Memory::default(), Memory::default()],
        );
        pair.open(Some(7)).unwrap();
        let mut record = Record::new(Stream::Iteration, 9, 1.5);
        record.push("entropy", Some("losses/entropy"), Value::Single(0.5));
        pair.log(&record).unwrap();
        for m in std::iter::once(&pair.0).chain(&pair.1) {
            assert_eq!(
                (m.opened.as_slice(), m.steps.as_slice()),
                (&[Some(7)][..], &[9][..])
            );
        }
    }

    #[test]
    fn values_in_single_precision() {
        assert_eq!(Value::Count(3).as_f32(), Some(3.0));
        assert_eq!(Value::Double(0.1).as_f32(), Some(0.1f32));
        assert_eq!(Value::maybe(None).as_f32(), None);
        assert_eq!(Value::maybe(Some(2.5)), Value::Double(2.5));
    }
}
