//! Maps: three layers (landing zone, no-fly zone, obstacles), loaded from PNG or text
//! files and validated.

mod error;
pub mod format;

pub use error::{MapError, MapErrorKind};

use super::bitgrid::BitGrid;
pub use super::config::MAX_MAP_SIDE;
use super::config::{CppConfig, Occlusion};
use super::layers::{landing_distances, unsolvable_cells, view_masks, ViewWindow};
use crate::grid::{GridShape, Pos};
use std::path::Path;

/// What a map must satisfy to be used: uavSim's checks with its baseline values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MapRules {
    /// The battery capacity the solvability check assumes.
    pub max_budget: u32,
    /// The camera half length the solvability check assumes.
    pub camera_half_length: u32,
}

impl Default for MapRules {
    fn default() -> Self {
        MapRules {
            max_budget: 100,
            camera_half_length: 2,
        }
    }
}

/// A map as drawn: its name and three layers over its own grid.
///
/// A valid map has at least one *start cell* (landing and not obstacle) and is solvable
/// in uavSim's sense (see [`crate::envs::uav_cpp::layers::unsolvable_cells`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapLayers {
    name: String,
    landing: BitGrid,
    nfz: BitGrid,
    obstacle: BitGrid,
}

impl MapLayers {
    /// A map from its layers, validated against `rules`; `name` also names the map in
    /// errors.
    ///
    /// # Errors
    /// When the layers' shapes differ, the shape is out of range, there is no start cell,
    /// or the map is not solvable.
    pub fn new(
        name: impl Into<String>,
        landing: BitGrid,
        nfz: BitGrid,
        obstacle: BitGrid,
        rules: &MapRules,
    ) -> Result<Self, MapError> {
        let name = name.into();
        let shape = landing.shape();
        if nfz.shape() != shape || obstacle.shape() != shape {
            return Err(MapError::new(
                name,
                MapErrorKind::LayerShapes {
                    landing: shape,
                    nfz: nfz.shape(),
                    obstacle: obstacle.shape(),
                },
            ));
        }
        let map = MapLayers {
            name,
            landing,
            nfz,
            obstacle,
        };
        map.validate(&map.name, rules)?;
        Ok(map)
    }

    /// Loads a `.png` or `.txt` map; its name is the file stem.
    ///
    /// # Errors
    /// When the file cannot be read or decoded, or the map is invalid; the error names
    /// the file.
    pub fn load(path: impl AsRef<Path>, rules: &MapRules) -> Result<Self, MapError> {
        let path = path.as_ref();
        let source = path.display().to_string();
        let err = |kind| MapError::new(&source, kind);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let extension = path.extension().map(|e| e.to_ascii_lowercase());
        let raw = match extension.as_ref().and_then(|e| e.to_str()) {
            Some("png") => {
                format::parse_png(&std::fs::read(path).map_err(|e| err(MapErrorKind::Io(e)))?)
            }
            Some("txt") => format::parse_text(
                &std::fs::read_to_string(path).map_err(|e| err(MapErrorKind::Io(e)))?,
            ),
            _ => Err(MapErrorKind::UnknownFormat),
        }
        .map_err(err)?;
        Self::from_raw(name, raw, &source, rules)
    }

    /// Decodes a PNG map held in memory.
    ///
    /// # Errors
    /// As [`load`](Self::load), naming the map by `name`.
    pub fn from_png(name: &str, bytes: &[u8], rules: &MapRules) -> Result<Self, MapError> {
        let raw = format::parse_png(bytes).map_err(|k| MapError::new(name, k))?;
        Self::from_raw(name.into(), raw, name, rules)
    }

    /// Parses a text map held in memory (the format is described in [`mod@format`]).
    ///
    /// # Errors
    /// As [`load`](Self::load), naming the map by `name`.
    pub fn from_text(name: &str, text: &str, rules: &MapRules) -> Result<Self, MapError> {
        let raw = format::parse_text(text).map_err(|k| MapError::new(name, k))?;
        Self::from_raw(name.into(), raw, name, rules)
    }

    fn from_raw(
        name: String,
        raw: format::RawLayers,
        source: &str,
        rules: &MapRules,
    ) -> Result<Self, MapError> {
        let map = MapLayers {
            name,
            landing: raw.landing,
            nfz: raw.nfz,
            obstacle: raw.obstacle,
        };
        map.validate(source, rules)?;
        Ok(map)
    }

    fn validate(&self, source: &str, rules: &MapRules) -> Result<(), MapError> {
        let err = |kind| Err(MapError::new(source, kind));
        let shape = self.shape();
        if shape.cells() == 0 {
            return err(MapErrorKind::Empty);
        }
        if shape.rows > MAX_MAP_SIDE || shape.cols > MAX_MAP_SIDE {
            return err(MapErrorKind::TooLarge {
                rows: shape.rows,
                cols: shape.cols,
            });
        }
        if self.start_cells().next().is_none() {
            return err(MapErrorKind::NoStartCell);
        }
        if rules.camera_half_length > CppConfig::MAX_CAMERA_HALF_LENGTH {
            return err(MapErrorKind::CameraHalfLength(rules.camera_half_length));
        }
        let window = ViewWindow::new(rules.camera_half_length);
        let views = view_masks(&self.obstacle, window, Occlusion::Reference);
        let landing = landing_distances(&self.landing, &self.nfz);
        let cells = unsolvable_cells(&self.obstacle, &landing, &views, window, rules.max_budget);
        if !cells.is_empty() {
            return err(MapErrorKind::Unsolvable { cells });
        }
        Ok(())
    }

    /// The map's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same map under another name.
    pub fn renamed(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// Rows and columns.
    pub fn shape(&self) -> GridShape {
        self.landing.shape()
    }

    /// The landing (and start) zone.
    pub fn landing(&self) -> &BitGrid {
        &self.landing
    }

    /// The no-fly zone: the drone cannot enter it.
    pub fn nfz(&self) -> &BitGrid {
        &self.nfz
    }

    /// The obstacles: they block the camera's view.
    pub fn obstacle(&self) -> &BitGrid {
        &self.obstacle
    }

    /// The cells where an episode may start: landing and not obstacle.
    pub fn start_cells(&self) -> impl Iterator<Item = Pos> + '_ {
        self.landing.ones().filter(|&p| !self.obstacle.get(p))
    }

    /// The map in the text format.
    pub fn to_text(&self) -> String {
        format::to_text(&self.landing, &self.nfz, &self.obstacle)
    }

    /// The map as an RGB PNG.
    pub fn to_png(&self) -> Vec<u8> {
        format::to_png(&self.landing, &self.nfz, &self.obstacle)
    }

    /// Loads every `.png` and `.txt` map of a folder, sorted by name.
    ///
    /// # Errors
    /// The first map that fails to load, or a folder that cannot be read.
    pub fn load_dir(dir: impl AsRef<Path>, rules: &MapRules) -> Result<Vec<Self>, MapError> {
        let dir = dir.as_ref();
        let io = |e| MapError::new(dir.display().to_string(), MapErrorKind::Io(e));
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .map_err(io)?
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("png" | "txt")))
            .collect();
        paths.sort();
        paths.iter().map(|p| Self::load(p, rules)).collect()
    }

    /// Finds the map called `name` in `dir` (`name.png`, else `name.txt`) and loads it.
    ///
    /// # Errors
    /// When neither file exists (the error names both), or loading fails.
    pub fn find(dir: impl AsRef<Path>, name: &str, rules: &MapRules) -> Result<Self, MapError> {
        let dir = dir.as_ref();
        for ext in ["png", "txt"] {
            let path = dir.join(format!("{name}.{ext}"));
            if path.is_file() {
                return Self::load(path, rules);
            }
        }
        Err(MapError::new(
            dir.join(format!("{name}.png")).display().to_string(),
            MapErrorKind::Io(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "no map named {name:?} in {} (looked for {name}.png and {name}.txt)",
                    dir.display()
                ),
            )),
        ))
    }
}
