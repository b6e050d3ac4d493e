//! Why a map cannot be loaded.

use crate::grid::Pos;

/// A map that cannot be loaded or used, with the file (or map name) it came from.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {kind}")]
pub struct MapError {
    /// The file, or the map's name when it did not come from a file.
    pub origin: String,
    /// What is wrong.
    #[source]
    pub kind: MapErrorKind,
}

/// What is wrong with a map.
#[derive(Debug, thiserror::Error)]
pub enum MapErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(#[source] std::io::Error),
    /// The file's extension is neither `.png` nor `.txt`.
    #[error("unknown map format (expected a .png image or a .txt map)")]
    UnknownFormat,
    /// The PNG could not be decoded.
    #[error("not a valid PNG image: {0}")]
    Png(String),
    /// The PNG is not 8-bit RGB or RGBA (or indexed colour).
    #[error(
        "unsupported PNG colour format {colour} with {bit_depth} bits per channel \
         (a map is an 8-bit RGB or RGBA image: red = no-fly zone, green = obstacle, blue = landing)"
    )]
    UnsupportedColour {
        /// The PNG colour type.
        colour: String,
        /// Bits per channel.
        bit_depth: u8,
    },
    /// The map has no cells.
    #[error("the map has no cells")]
    Empty,
    /// A side is longer than [`MAX_MAP_SIDE`](super::MAX_MAP_SIDE).
    #[error("the map is {cols}x{rows} cells; at most {max}x{max} are supported", max = super::MAX_MAP_SIDE)]
    TooLarge {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// The layers given to [`MapLayers::new`](super::MapLayers::new) differ in shape.
    #[error("the layers differ in shape: landing {landing}, no-fly {nfz}, obstacle {obstacle}")]
    LayerShapes {
        /// The landing layer's shape.
        landing: crate::grid::GridShape,
        /// The no-fly layer's shape.
        nfz: crate::grid::GridShape,
        /// The obstacle layer's shape.
        obstacle: crate::grid::GridShape,
    },
    /// A text row's length differs from the first row's.
    #[error("line {line} has {found} cells, but the first row has {expected}")]
    RaggedRow {
        /// 1-based line in the file.
        line: usize,
        /// Length of the first row.
        expected: usize,
        /// Length of this row.
        found: usize,
    },
    /// A character of the text format that names no cell kind.
    #[error("line {line}, column {column}: {found:?} is not a cell kind (use one of {cells})")]
    UnknownCell {
        /// 1-based line in the file.
        line: usize,
        /// 1-based column in the line.
        column: usize,
        /// The character.
        found: char,
        /// The characters that are cell kinds.
        cells: &'static str,
    },
    /// The rules' camera half length is above [`CppConfig::MAX_CAMERA_HALF_LENGTH`](crate::envs::uav_cpp::CppConfig::MAX_CAMERA_HALF_LENGTH).
    #[error(
        "the camera half length {0} of the map rules exceeds {max}",
        max = crate::envs::uav_cpp::CppConfig::MAX_CAMERA_HALF_LENGTH
    )]
    CameraHalfLength(u32),
    /// No landing cell without an obstacle, where an episode could start.
    #[error("no start cell: at least one landing cell must be free of obstacles")]
    NoStartCell,
    /// Some free cells cannot be seen from any cell the drone can reach and return from.
    #[error(
        "not solvable: {} cell(s) at (x, y) = {} cannot be seen from any cell within \
         reach of a landing zone",
        cells.len(),
        list_cells(cells)
    )]
    Unsolvable {
        /// The offending cells.
        cells: Vec<Pos>,
    },
}

impl MapError {
    /// An error of `kind` for `origin` (a file, or a map's name).
    pub fn new(origin: impl Into<String>, kind: MapErrorKind) -> Self {
        MapError {
            origin: origin.into(),
            kind,
        }
    }
}

/// Lists at most a few cells, then how many more there are.
fn list_cells(cells: &[Pos]) -> String {
    const SHOWN: usize = 8;
    let mut text: Vec<String> = cells
        .iter()
        .take(SHOWN)
        .map(|p| format!("({}, {})", p.x, p.y))
        .collect();
    if cells.len() > SHOWN {
        text.push(format!("and {} more", cells.len() - SHOWN));
    }
    text.join(", ")
}
