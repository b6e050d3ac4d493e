//! The directories of a study: where its runs live (`--out`) and where its report goes
//! (`--report`), neither of which may be a run directory, and the options the study was
//! started with (`study.json` in `--out`), which every shard of a job array must share.
//!
//! A shard given other options than its study's would train another partition of other
//! runs: it is refused before it trains anything, naming the option. A process of the whole
//! study (no `--shard`) records its options, so that the file always says what the study
//! now is; `--report-only` neither records nor checks them (a report of some arms apart
//! names other `--agents`).

use serde::{Deserialize, Serialize};
use std::fs;
use std::io;
use std::path::{Component, Path, PathBuf};
use symrl::io::DirLock;
use symrl::logging::{EVENT_FILE, METRICS_FILE};

/// The most seeds a study takes per agent or arm: more runs than any machine trains, and
/// few enough that a study's list of runs is refused before it is built.
pub const MAX_SEEDS: u64 = 10_000;

/// The file in a study's `--out` that holds the options it was started with.
pub const OPTIONS_FILE: &str = "study.json";

/// Why a study's directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StudyDirError {
    /// The directory is a run directory, or lies inside one.
    #[error(
        "{option} {}: {} is a run directory ({why}); a study's directories hold runs' \
         directories, never the files of one: choose another {option}",
        dir.display(),
        run.display()
    )]
    RunDirectory {
        /// The option that named it.
        option: &'static str,
        /// The directory named.
        dir: PathBuf,
        /// The run directory it is or lies in.
        run: PathBuf,
        /// What shows that it is one.
        why: String,
    },
    /// A shard's option differs from the study's.
    #[error(
        "{option} is {mine} in this shard and {theirs} in the study in {} ({}); every shard \
         of a study takes the options it was started with (to change them, remove {} first)",
        dir.display(),
        file.display(),
        file.display()
    )]
    OtherOption {
        /// The option.
        option: String,
        /// This shard's value.
        mine: String,
        /// The study's.
        theirs: String,
        /// The study's directory.
        dir: PathBuf,
        /// Its options file.
        file: PathBuf,
    },
    /// The options file does not parse.
    #[error("{}: {message}", file.display())]
    Malformed {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// File-system trouble.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
}

/// Refuses `dir` (named by `option`) when it is a run directory or lies in one: an
/// existing one (it, or a directory above it, holds a run's files), or one of `runs`, the
/// run directories of the study, trained or not.
///
/// # Errors
/// [`StudyDirError::RunDirectory`], naming the option and the run directory.
pub fn refuse_run_dir(
    dir: &Path,
    option: &'static str,
    runs: &[PathBuf],
) -> Result<(), StudyDirError> {
    let refused = |run: &Path, why: String| StudyDirError::RunDirectory {
        option,
        dir: dir.to_path_buf(),
        run: run.to_path_buf(),
        why,
    };
    let target = normal(dir);
    if let Some(run) = runs.iter().find(|run| target.starts_with(normal(run))) {
        return Err(refused(run, "one of this study's runs trains there".into()));
    }
    for above in target.ancestors() {
        if let Some(marker) = run_marker(above) {
            return Err(refused(above, format!("it holds a run's {marker}")));
        }
    }
    Ok(())
}

/// What shows that `dir` is a run directory: its curves, its checkpoints, or a
/// configuration under a run's lock.
fn run_marker(dir: &Path) -> Option<&'static str> {
    if dir.join(METRICS_FILE).is_file() {
        Some(METRICS_FILE)
    } else if dir.join(EVENT_FILE).is_file() {
        Some(EVENT_FILE)
    } else if dir.join("checkpoints").join("LATEST").is_file() {
        Some("checkpoints")
    } else if dir.join("config.json").is_file() && dir.join(DirLock::FILE_NAME).is_file() {
        Some("config.json")
    } else {
        None
    }
}

/// `path` made absolute, with `.` and `..` resolved by its text (the directories need not
/// exist).
fn normal(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut out = PathBuf::new();
    for part in absolute.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// What `study.json` holds: the same whichever process of the study wrote it, so that a
/// study's directory is the same after one process as after the shards of a job array.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Pinned {
    /// The options that define the study's runs, as `[option, value]` in the order of its
    /// command line.
    options: Vec<(String, String)>,
}

/// Records, or for a shard checks, the options of the study in `dir` before this process
/// trains: `options` are the settings that define the study's runs and their order (the
/// option and its value after defaults). A shard records them when none are recorded yet
/// and is refused when others are; a process of the whole study records its own.
///
/// # Errors
/// A shard whose options differ from those recorded, naming the option; an unreadable or
/// malformed `study.json`.
pub fn pin_options(
    dir: &Path,
    options: &[(&'static str, String)],
    shard: bool,
) -> Result<(), StudyDirError> {
    let file = dir.join(OPTIONS_FILE);
    let io_error = |source| StudyDirError::Io {
        path: file.clone(),
        source,
    };
    fs::create_dir_all(dir).map_err(|source| StudyDirError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mine = Pinned {
        options: options
            .iter()
            .map(|(o, v)| (o.to_string(), v.clone()))
            .collect(),
    };
    let found = match read_pinned(&file)? {
        Some(found) => found,
        None if write(&file, &mine, false).map_err(io_error)? => return Ok(()),
        // Another process recorded its options first.
        None => read_pinned(&file)?.ok_or_else(|| StudyDirError::Malformed {
            file: file.clone(),
            message: "vanished while it was read".into(),
        })?,
    };
    if !shard && found != mine {
        return write(&file, &mine, true).map(|_| ()).map_err(io_error);
    }
    match first_difference(&mine.options, &found.options) {
        Some((option, mine, theirs)) => Err(StudyDirError::OtherOption {
            option,
            mine,
            theirs,
            dir: dir.to_path_buf(),
            file,
        }),
        None => Ok(()),
    }
}

/// The first option whose value differs between `mine` and `theirs` (an option one of them
/// lacks is "not given" there): `(option, mine, theirs)`.
fn first_difference(
    mine: &[(String, String)],
    theirs: &[(String, String)],
) -> Option<(String, String, String)> {
    let value = |list: &[(String, String)], option: &str| {
        list.iter()
            .find(|(o, _)| o == option)
            .map_or("not given".to_string(), |(_, v)| v.clone())
    };
    mine.iter()
        .chain(theirs)
        .map(|(option, _)| (option.clone(), value(mine, option), value(theirs, option)))
        .find(|(_, m, t)| m != t)
}

/// The options recorded in `file`, `None` when there is none.
fn read_pinned(file: &Path) -> Result<Option<Pinned>, StudyDirError> {
    let bytes = match fs::read(file) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(StudyDirError::Io {
                path: file.to_path_buf(),
                source,
            })
        }
    };
    serde_json::from_slice(&bytes)
        .map(Some)
        .map_err(|e| StudyDirError::Malformed {
            file: file.to_path_buf(),
            message: e.to_string(),
        })
}

/// Writes `pinned` to `file`: replacing what is there (`replace`), or only when there is
/// nothing yet, whole or not at all (then `false` when another process was first).
fn write(file: &Path, pinned: &Pinned, replace: bool) -> io::Result<bool> {
    let bytes = serde_json::to_vec_pretty(pinned).map_err(io::Error::other)?;
    if replace {
        symrl::io::write_atomic(file, &bytes)?;
        return Ok(true);
    }
    let name = file.file_name().unwrap_or_default().to_string_lossy();
    let temporary = file.with_file_name(format!(".{name}.new-{}", std::process::id()));
    fs::write(&temporary, &bytes)?;
    let linked = fs::hard_link(&temporary, file);
    fs::remove_file(&temporary)?;
    match linked {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e),
    }
}
