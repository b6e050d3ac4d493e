//! Files that are either fully written or not there: nothing half-written survives a crash;
//! a lock that gives one process at a time a directory; and the rules of a run directory
//! built on both ([`run_dir`]).

use fs4::fs_std::FileExt;
use std::fs;
use std::io::{self, Read, Seek, Write};
use std::path::{Path, PathBuf};

pub mod json;
pub mod run_dir;

/// What follows a name in its temporaries' names (`.name.tmp-<pid>`).
const TEMPORARY_MARK: &str = ".tmp-";
/// What follows a name in the name of its aside copy (`.name.old`).
const ASIDE_SUFFIX: &str = ".old";

/// A sibling path of `path` for temporary data (same directory, so renames are atomic).
fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}{TEMPORARY_MARK}{}", std::process::id()))
}

/// The sibling path an older `path` is moved to while its replacement is renamed in.
fn aside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}{ASIDE_SUFFIX}"))
}

/// Writes `bytes` to `path` atomically: into a temporary file beside it, flushed to disk,
/// then renamed over `path`.
///
/// # Errors
/// The I/O error, with the path in its message.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = temporary(path);
    let result = (|| {
        let mut file = fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
    })
}

/// Creates the directory `dir` atomically: `fill` writes its contents into a temporary
/// directory beside it, which is then renamed to `dir`. An older `dir` is first moved aside
/// (to `.dir.old`) and removed only once the new one is in place, so that at every moment
/// one complete copy exists under a known name: after a crash in between,
/// [`run_dir::repair`] moves the old one back.
///
/// # Errors
/// Any error of `fill` or of the file system, with the path in its message; the old `dir`
/// is kept then.
pub fn create_dir_atomic(dir: &Path, fill: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let tmp = temporary(dir);
    let old = aside(dir);
    let context =
        |e: io::Error| io::Error::new(e.kind(), format!("writing {}: {e}", dir.display()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(context)?;
    }
    fs::create_dir_all(&tmp).map_err(context)?;
    let result = fill(&tmp).and_then(|()| {
        if !dir.exists() {
            return fs::rename(&tmp, dir);
        }
        if old.exists() {
            fs::remove_dir_all(&old)?;
        }
        fs::rename(dir, &old)?;
        if let Err(e) = fs::rename(&tmp, dir) {
            fs::rename(&old, dir)?;
            return Err(e);
        }
        fs::remove_dir_all(&old)
    });
    if result.is_err() && tmp.exists() {
        let _ = fs::remove_dir_all(&tmp);
    }
    result.map_err(context)
}

/// Why a directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error(
        "{}: another process ({holder}) is using this directory; wait for it to finish or \
         choose another directory",
        path.display()
    )]
    Busy {
        /// The lock file.
        path: PathBuf,
        /// Who holds it, as the lock file says (`pid 1234`).
        holder: String,
    },
    /// The lock file could not be created, locked or written.
    #[error("{}: cannot lock: {source}", path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
}

/// An exclusive lock on a directory, held until it is dropped: one writer per run.
///
/// It is an advisory lock of the operating system on the file [`DirLock::FILE_NAME`] in
/// the directory, which records the holder's process id. The system releases it when the
/// holder exits in any way, killed included, so a crashed run never leaves it stuck; the
/// file itself stays and is reused.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    // Held open: closing it releases the lock.
    _file: fs::File,
}

impl DirLock {
    /// The lock file's name inside the directory.
    pub const FILE_NAME: &'static str = ".lock";

    /// Creates `dir` if needed and locks it, without waiting.
    ///
    /// # Errors
    /// [`LockError::Busy`] when another process (or another `DirLock` of this one) holds
    /// the lock, [`LockError::Io`] when the file cannot be created or locked.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        let path = dir.join(Self::FILE_NAME);
        let io_error = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        fs::create_dir_all(dir).map_err(io_error)?;
        let mut file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_error)?;
        if !file.try_lock_exclusive().map_err(io_error)? {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = match holder.trim() {
                "" => "unknown process id".to_owned(),
                text => text.to_owned(),
            };
            return Err(LockError::Busy { path, holder });
        }
        let record = (|| {
            file.set_len(0)?;
            file.rewind()?;
            write!(file, "pid {}", std::process::id())?;
            file.flush()
        })();
        record.map_err(io_error)?;
        Ok(DirLock { path, _file: file })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_and_leave_no_temporaries() {
        let dir = std::env::temp_dir().join(format!("symrl-io-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a.txt");
        write_atomic(&file, b"one").unwrap();
        write_atomic(&file, b"two").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"two");
        let sub = dir.join("ckpt");
        create_dir_atomic(&sub, |d| fs::write(d.join("x"), b"1")).unwrap();
        let failed = create_dir_atomic(&sub, |_| Err(io::Error::other("boom")));
        assert!(failed.unwrap_err().to_string().contains("boom"));
        assert_eq!(
            fs::read(sub.join("x")).unwrap(),
            b"1",
            "a failed write keeps the old directory"
        );
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "temporaries left behind: {names:?}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_locked_directory_is_refused_until_the_lock_is_dropped() {
        let dir = std::env::temp_dir().join(format!("symrl-lock-{}", std::process::id()));
        let first = DirLock::acquire(&dir).unwrap();
        let err = DirLock::acquire(&dir).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, LockError::Busy { .. }), "{text}");
        assert!(
            text.contains(&format!("pid {}", std::process::id())),
            "{text}"
        );
        assert!(text.contains(".lock"), "{text}");
        drop(first);
        let again = DirLock::acquire(&dir).unwrap();
        assert_eq!(again.path(), dir.join(DirLock::FILE_NAME));
        drop(again);
        fs::remove_dir_all(&dir).unwrap();
    }
}
