//! Files that are either fully written or not there: nothing half-written survives a crash.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A sibling path of `path` for temporary data (same directory, so renames are atomic).
fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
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
/// directory beside it, which is then renamed to `dir` (replacing an older `dir`).
///
/// # Errors
/// Any error of `fill` or of the file system, with the path in its message.
pub fn create_dir_atomic(dir: &Path, fill: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let tmp = temporary(dir);
    let context =
        |e: io::Error| io::Error::new(e.kind(), format!("writing {}: {e}", dir.display()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(context)?;
    }
    fs::create_dir_all(&tmp).map_err(context)?;
    let result = fill(&tmp).and_then(|()| {
        if dir.exists() {
            fs::remove_dir_all(dir)?;
        }
        fs::rename(&tmp, dir)
    });
    if result.is_err() {
        let _ = fs::remove_dir_all(&tmp);
    }
    result.map_err(context)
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
}
