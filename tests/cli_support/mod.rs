//! What the tests that drive the example programs share: finding the binary, scratch
//! directories, and checks of a refusal or a success.
//!
//! The programs are the example binaries that `cargo test` builds beside the test binaries
//! (`target/<profile>/examples/<name>`). `cargo test --workspace` always builds them first;
//! a test run that does not (`cargo test --test <name>` alone) fails, saying which program
//! is missing and how to build it.
#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The example binary `name` beside this test binary (`target/<profile>/deps/..`).
///
/// # Panics
///
/// When it is not built: a test that cannot run its program fails, it never passes
/// unseen.
pub fn program(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test binary lies in target/<profile>/deps");
    let bin = profile_dir
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.is_file(),
        "{} is not built: run the tests with `cargo test --workspace`, which builds the \
         examples first, or `cargo build --examples` before `cargo test --test <name>`",
        bin.display()
    );
    bin
}

/// A fresh scratch directory for one test, removed when dropped.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("symrl-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

pub fn run(bin: &Path, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the program starts")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `uav_cpp study` (`bin`) of `seeds` seeds of the arms `agents`, for `steps` steps,
/// one scenario per map and no uavSim maps, into `out`, with `extra` after.
pub fn uav_study(
    bin: &Path,
    (steps, seeds, agents): (&str, &str, &str),
    out: &Path,
    extra: &[&str],
) -> Output {
    let none = out.with_file_name("no-reference-maps");
    let args = [
        "study",
        "--steps",
        steps,
        "--seeds",
        seeds,
        "--episodes",
        "1",
        "--agents",
        agents,
        "--reference-maps",
        none.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    run(bin, &[&args[..], extra].concat())
}

/// Asserts exit status 1, no panic, and every fragment in the error message; returns it.
pub fn refused(out: &Output, fragments: &[&str]) -> String {
    let text = stderr(out);
    assert_eq!(
        out.status.code(),
        Some(1),
        "status {:?}: {text}",
        out.status
    );
    assert!(
        !text.contains("panicked") && !text.contains("backtrace"),
        "a panic: {text}"
    );
    for f in fragments {
        assert!(text.contains(f), "{f:?} missing from: {text}");
    }
    text
}

/// Asserts success and returns standard output.
pub fn succeeded(out: &Output) -> String {
    assert!(out.status.success(), "failed: {}", stderr(out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The files directly in `dir` (a study's report beside its runs' directories), by name:
/// what two reports of the same runs must hold byte for byte.
pub fn report_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// Asserts that the reports in `a` and `b` hold the same files, byte for byte, naming the
/// first that differs; returns their names.
pub fn assert_same_report(a: &Path, b: &Path) -> Vec<String> {
    let (a, b) = (report_files(a), report_files(b));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the reports hold other files"
    );
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs between the reports");
    }
    a.into_keys().collect()
}
