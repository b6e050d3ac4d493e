//! Helpers shared by the UAV CPP integration tests.

// Each test crate includes this module and uses only some of it.
#![allow(dead_code)]

use std::path::PathBuf;

/// The uavSim reference data: `$SYMRL_UAVSIM_REFERENCE`, else
/// `../shared/reference/uavsim` beside the workspace. `None` (with a note on stderr)
/// when it is absent, so that tests needing it skip.
pub fn reference_dir(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("SYMRL_UAVSIM_REFERENCE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/uavsim")
        });
    if dir.join("maps").is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "{test}: skipping: no uavSim reference data at {} (set SYMRL_UAVSIM_REFERENCE)",
            dir.display()
        );
        None
    }
}

/// The project's own maps folder.
pub fn shipped_maps_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("maps")
}
