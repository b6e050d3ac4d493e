//! Helpers shared by the UAV CPP integration tests.

// Each test crate includes this module and uses only some of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The uavSim reference data: the copy that ships with the project (`tests/reference/uavsim`,
/// its maps in `maps/uavsim` with their licence), or the folder `$SYMRL_UAVSIM_REFERENCE`
/// names (laid out as uavSim's data is: `maps/`, `static/`, `traces/`, `heuristic/`).
pub struct Reference {
    data: PathBuf,
    maps: PathBuf,
}

impl Reference {
    /// A file or folder of the data (`traces`, `static`, `edge_cases.jsonl`, ...).
    pub fn join(&self, path: &str) -> PathBuf {
        self.data.join(path)
    }

    /// The maps.
    pub fn maps(&self) -> &Path {
        &self.maps
    }
}

/// The uavSim reference data.
///
/// # Panics
/// When it is not where it should be (the message names the folder).
pub fn reference() -> Reference {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let reference = match std::env::var_os("SYMRL_UAVSIM_REFERENCE").map(PathBuf::from) {
        Some(dir) => Reference {
            maps: dir.join("maps"),
            data: dir,
        },
        None => Reference {
            data: root.join("tests/reference/uavsim"),
            maps: root.join("maps/uavsim"),
        },
    };
    for dir in [&reference.data, &reference.maps] {
        assert!(
            dir.is_dir(),
            "no uavSim reference data at {} (it ships with the project; \
             $SYMRL_UAVSIM_REFERENCE may name another copy)",
            dir.display()
        );
    }
    reference
}

/// The project's own maps folder.
pub fn shipped_maps_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("maps")
}
