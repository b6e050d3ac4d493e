//! The rules of a run directory, shared by every program that trains: which files a run
//! owns, one writer at a time, starting over without touching anything else, and repairing
//! what an interrupted atomic replacement left.
//!
//! A run directory holds only what its run writes (the names a [`Layout`] lists, the lock
//! file and the hidden temporaries of [`write_atomic`](super::write_atomic) and
//! [`create_dir_atomic`](super::create_dir_atomic)). A directory that holds anything else
//! is refused, naming the entry, so that no run ever writes over or deletes a user's file.

use super::{DirLock, LockError, ASIDE_SUFFIX, TEMPORARY_MARK};
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Why a run directory could not be opened, cleared or repaired.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// Another process holds the directory.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// The directory holds an entry no run writes.
    #[error(
        "{}: {} holds {}, which this run does not write; choose an empty or new directory \
         (nothing in it was changed)",
        option,
        dir.display(),
        entry.display()
    )]
    Foreign {
        /// The option that named the directory (`--out`).
        option: &'static str,
        /// The directory.
        dir: PathBuf,
        /// The first entry it holds that no run writes.
        entry: PathBuf,
    },
    /// The path is a symbolic link that leads back to itself, directly or through others.
    #[error(
        "{option}: {} is a loop of symbolic links (following it leads back to it); remove \
         the link or choose another directory",
        dir.display()
    )]
    LinkLoop {
        /// The option that named it.
        option: &'static str,
        /// The path.
        dir: PathBuf,
    },
    /// The path is a symbolic link to nothing.
    #[error(
        "{option}: {} is a symbolic link to {}, which does not exist",
        dir.display(),
        target.display()
    )]
    DanglingLink {
        /// The option that named it.
        option: &'static str,
        /// The path.
        dir: PathBuf,
        /// Where the link points.
        target: PathBuf,
    },
    /// The path exists and is not a directory.
    #[error("{option}: {} is not a directory", dir.display())]
    NotADirectory {
        /// The option that named it.
        option: &'static str,
        /// The path.
        dir: PathBuf,
    },
    /// A directory the program must write into cannot be written.
    #[error("{option} {}: cannot write there: {source}", dir.display())]
    Unwritable {
        /// The option that named it.
        option: &'static str,
        /// The directory.
        dir: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
    /// File-system trouble.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
}

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What a run writes into its directory: the names of its files and subdirectories.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    option: &'static str,
    files: &'static [&'static str],
    more_files: &'static [&'static str],
    dirs: &'static [&'static str],
}

impl Layout {
    /// A run that writes the files `files` and the directories `dirs` into the directory
    /// the command-line option `option` names (for messages, such as `--out`).
    pub const fn new(
        option: &'static str,
        files: &'static [&'static str],
        dirs: &'static [&'static str],
    ) -> Self {
        Layout {
            option,
            files,
            more_files: &[],
            dirs,
        }
    }

    /// This layout with the files `more` besides (a list shared by several programs, such
    /// as [`CURVE_FILES`](crate::logging::CURVE_FILES)); a second call replaces the list
    /// of the first.
    pub const fn with_files(self, more: &'static [&'static str]) -> Self {
        Layout {
            more_files: more,
            ..self
        }
    }

    /// Whether the run writes an entry of this name (its lock and temporaries included).
    fn owns(&self, name: &str) -> bool {
        name == DirLock::FILE_NAME
            || is_leftover(name)
            || self.files.contains(&name)
            || self.more_files.contains(&name)
            || self.dirs.contains(&name)
    }
}

/// Whether `name` is a temporary or an aside copy of an atomic write (`.x.tmp-12`,
/// `.x.old`).
fn is_leftover(name: &str) -> bool {
    name.starts_with('.') && (name.contains(TEMPORARY_MARK) || name.ends_with(ASIDE_SUFFIX))
}

/// A locked run directory: one process at a time writes it, until this is dropped.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    layout: Layout,
    _lock: DirLock,
}

impl RunDir {
    /// Opens `path` as a run directory of `layout`: creates it if needed, refuses one that
    /// holds anything the run does not write, locks it, and repairs what an interrupted
    /// replacement left in it and its subdirectories ([`repair`]).
    ///
    /// # Errors
    /// [`RunDirError::Foreign`] naming an entry the run does not write (nothing is
    /// changed then), [`RunDirError::LinkLoop`] or [`RunDirError::DanglingLink`] for a
    /// symbolic link that leads nowhere, [`RunDirError::Lock`] when another process holds
    /// it, I/O errors.
    pub fn open(path: &Path, layout: Layout) -> Result<Self, RunDirError> {
        check_link(path, layout.option)?;
        if path.exists() && !path.is_dir() {
            return Err(RunDirError::NotADirectory {
                option: layout.option,
                dir: path.to_path_buf(),
            });
        }
        if path.is_dir() {
            check_owned(path, &layout)?;
        }
        let lock = DirLock::acquire(path)?;
        // Checked again under the lock: nothing appeared meanwhile.
        check_owned(path, &layout)?;
        repair(path)?;
        for dir in layout.dirs {
            let sub = path.join(dir);
            if sub.is_dir() {
                repair(&sub)?;
            }
        }
        Ok(RunDir {
            path: path.to_path_buf(),
            layout,
            _lock: lock,
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Removes what the run wrote (everything but the lock), to start over.
    ///
    /// # Errors
    /// I/O errors, naming the entry.
    pub fn clear(&self) -> Result<(), RunDirError> {
        for entry in fs::read_dir(&self.path).map_err(io_error(&self.path))? {
            let entry = entry.map_err(io_error(&self.path))?;
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name == DirLock::FILE_NAME || !self.layout.owns(&name) {
                continue;
            }
            let path = entry.path();
            if path.is_dir() {
                fs::remove_dir_all(&path)
            } else {
                fs::remove_file(&path)
            }
            .map_err(io_error(&path))?;
        }
        Ok(())
    }
}

/// The most symbolic links followed in a row before a path counts as a loop (Linux's
/// limit).
const MAX_LINK_HOPS: usize = 40;

/// Refuses a path that is a symbolic link leading nowhere: one that loops back to itself,
/// or that points to nothing (an existing path, or one that does not exist yet, passes).
fn check_link(path: &Path, option: &'static str) -> Result<(), RunDirError> {
    let is_link = |p: &Path| fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink());
    let unreachable = match fs::metadata(path) {
        Err(e) if is_link(path) => e,
        _ => return Ok(()),
    };
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINK_HOPS {
        let target = fs::read_link(&current).map_err(io_error(&current))?;
        current = current.parent().unwrap_or(Path::new("")).join(target);
        match fs::symlink_metadata(&current) {
            Ok(m) if m.file_type().is_symlink() => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(RunDirError::DanglingLink {
                    option,
                    dir: path.to_path_buf(),
                    target: current,
                })
            }
            _ => return Err(io_error(path)(unreachable)),
        }
    }
    Err(RunDirError::LinkLoop {
        option,
        dir: path.to_path_buf(),
    })
}

/// The first entry of `dir` the run does not own, as an error.
fn check_owned(dir: &Path, layout: &Layout) -> Result<(), RunDirError> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .map_err(io_error(dir))?
        .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect::<io::Result<_>>()
        .map_err(io_error(dir))?;
    names.sort();
    match names.into_iter().find(|n| !layout.owns(n)) {
        None => Ok(()),
        Some(name) => Err(RunDirError::Foreign {
            option: layout.option,
            dir: dir.to_path_buf(),
            entry: dir.join(name),
        }),
    }
}

/// Repairs what an interrupted [`create_dir_atomic`](super::create_dir_atomic) or
/// [`write_atomic`](super::write_atomic) left in `dir`: an aside copy (`.x.old`) whose
/// replacement never arrived is moved back to `x`, one whose replacement did is removed,
/// and temporaries (`.x.tmp-<pid>`) are removed unless `x` is missing (then they may hold
/// the only copy: see [`adopt_temporary`]). Call it only while holding the directory's
/// lock.
///
/// # Errors
/// I/O errors, naming the entry.
pub fn repair(dir: &Path) -> Result<(), RunDirError> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .map_err(io_error(dir))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in names.iter().filter(|n| n.starts_with('.')) {
        let path = dir.join(name);
        if let Some(original) = name.strip_suffix(ASIDE_SUFFIX).map(|n| dir.join(&n[1..])) {
            if original.exists() {
                remove(&path)?;
            } else {
                fs::rename(&path, &original).map_err(io_error(&path))?;
            }
        }
    }
    for name in names.iter().filter(|n| n.starts_with('.')) {
        let path = dir.join(name);
        if let Some((original, _)) = name[1..].split_once(TEMPORARY_MARK) {
            if dir.join(original).exists() && path.exists() {
                remove(&path)?;
            }
        }
    }
    Ok(())
}

/// Moves a temporary of the missing `target` into place when `is_complete` accepts it:
/// what a replacement that removed the old copy before renaming the new one in (as older
/// versions did) leaves when it is killed in between. Returns whether one was adopted.
///
/// # Errors
/// I/O errors, naming the entry.
pub fn adopt_temporary(
    target: &Path,
    is_complete: impl Fn(&Path) -> bool,
) -> Result<bool, RunDirError> {
    let (Some(dir), Some(name)) = (target.parent(), target.file_name()) else {
        return Ok(false);
    };
    if target.exists() || !dir.is_dir() {
        return Ok(false);
    }
    let prefix = format!(".{}{TEMPORARY_MARK}", name.to_string_lossy());
    for entry in fs::read_dir(dir).map_err(io_error(dir))? {
        let path = entry.map_err(io_error(dir))?.path();
        let found = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(&prefix));
        if found && is_complete(&path) {
            fs::rename(&path, target).map_err(io_error(&path))?;
            return Ok(true);
        }
    }
    Ok(false)
}

/// Checks that files can be written into `dir` (creating it), so that a program refuses
/// an unwritable output directory before its work rather than after.
///
/// # Errors
/// [`RunDirError::LinkLoop`] or [`RunDirError::DanglingLink`] for a symbolic link that
/// leads nowhere, [`RunDirError::Unwritable`] naming `option` and the directory.
pub fn check_writable(dir: &Path, option: &'static str) -> Result<(), RunDirError> {
    check_link(dir, option)?;
    let probe = dir.join(format!(".write-test{TEMPORARY_MARK}{}", std::process::id()));
    fs::create_dir_all(dir)
        .and_then(|()| fs::write(&probe, b""))
        .and_then(|()| fs::remove_file(&probe))
        .map_err(|source| RunDirError::Unwritable {
            option,
            dir: dir.to_path_buf(),
            source,
        })
}

fn remove(path: &Path) -> Result<(), RunDirError> {
    if path.is_dir() {
        fs::remove_dir_all(path)
    } else {
        fs::remove_file(path)
    }
    .map_err(io_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAYOUT: Layout = Layout::new("--out", &["config.json"], &["checkpoints"]);

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("symrl-rundir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_directory_with_a_users_file_is_refused_and_left_alone() {
        let dir = scratch("foreign");
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("notes.txt"), b"mine").unwrap();
        fs::write(dir.join("config.json"), b"{}").unwrap();
        let err = RunDir::open(&dir, LAYOUT).unwrap_err().to_string();
        assert!(err.contains("notes.txt") && err.contains("--out"), "{err}");
        assert_eq!(fs::read(dir.join("notes.txt")).unwrap(), b"mine");
        assert!(!dir.join(DirLock::FILE_NAME).exists(), "not even locked");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn links_that_loop_or_lead_nowhere_are_named_as_such() {
        use std::os::unix::fs::symlink;
        let dir = scratch("links");
        fs::create_dir_all(&dir).unwrap();
        symlink("self", dir.join("self")).unwrap();
        symlink("b", dir.join("a")).unwrap();
        symlink("a", dir.join("b")).unwrap();
        symlink("nowhere", dir.join("dangling")).unwrap();
        for name in ["self", "a"] {
            let err = RunDir::open(&dir.join(name), LAYOUT).unwrap_err();
            assert!(matches!(err, RunDirError::LinkLoop { .. }), "{err}");
            assert!(err.to_string().contains("loop of symbolic links"), "{err}");
        }
        let err = RunDir::open(&dir.join("dangling"), LAYOUT).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "--out: {} is a symbolic link to {}, which does not exist",
                dir.join("dangling").display(),
                dir.join("nowhere").display()
            )
        );
        fs::create_dir_all(dir.join("real")).unwrap();
        symlink("real", dir.join("good")).unwrap();
        drop(RunDir::open(&dir.join("good"), LAYOUT).unwrap());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn clear_removes_what_the_run_wrote_and_keeps_the_lock() {
        let dir = scratch("clear");
        let run = RunDir::open(&dir, LAYOUT).unwrap();
        fs::write(dir.join("config.json"), b"{}").unwrap();
        fs::create_dir_all(dir.join("checkpoints/iter-000001")).unwrap();
        run.clear().unwrap();
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [DirLock::FILE_NAME]);
        assert!(matches!(
            RunDir::open(&dir, LAYOUT),
            Err(RunDirError::Lock(LockError::Busy { .. }))
        ));
        drop(run);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn repair_restores_an_aside_copy_and_removes_stale_temporaries() {
        let dir = scratch("repair");
        fs::create_dir_all(dir.join(".iter-2.old")).unwrap();
        fs::write(dir.join(".iter-2.old/x"), b"old").unwrap();
        fs::create_dir_all(dir.join(".iter-2.tmp-7")).unwrap();
        fs::create_dir_all(dir.join("iter-1")).unwrap();
        fs::create_dir_all(dir.join(".iter-1.old")).unwrap();
        fs::create_dir_all(dir.join(".iter-3.tmp-9")).unwrap();
        repair(&dir).unwrap();
        assert_eq!(fs::read(dir.join("iter-2/x")).unwrap(), b"old");
        assert!(!dir.join(".iter-2.tmp-7").exists());
        assert!(!dir.join(".iter-1.old").exists());
        assert!(
            dir.join(".iter-3.tmp-9").exists(),
            "the only copy of iter-3"
        );
        assert!(adopt_temporary(&dir.join("iter-3"), |p| p.is_dir()).unwrap());
        assert!(dir.join("iter-3").is_dir());
        fs::remove_dir_all(&dir).unwrap();
    }
}
