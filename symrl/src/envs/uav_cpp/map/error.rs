//! Why a map cannot be loaded.

use crate::grid::Pos;
use std::fmt;

/// A map that cannot be loaded or used, with the file (or map name) it came from.
#[derive(Debug)]
pub struct MapError {
    /// The file, or the map's name when it did not come from a file.
    pub source: String,
    /// What is wrong.
    pub kind: MapErrorKind,
}

/// What is wrong with a map.
#[derive(Debug)]
pub enum MapErrorKind {
    /// The file could not be read.
    Io(std::io::Error),
    /// The file's extension is neither `.png` nor `.txt`.
    UnknownFormat,
    /// The PNG could not be decoded.
    Png(String),
    /// The PNG is not 8-bit RGB or RGBA (or indexed colour).
    UnsupportedColour {
        /// The PNG colour type.
        colour: String,
        /// Bits per channel.
        bit_depth: u8,
    },
    /// The map has no cells.
    Empty,
    /// A side is longer than [`MAX_MAP_SIDE`](super::MAX_MAP_SIDE).
    TooLarge {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A text row's length differs from the first row's.
    RaggedRow {
        /// 1-based line in the file.
        line: usize,
        /// Length of the first row.
        expected: usize,
        /// Length of this row.
        found: usize,
    },
    /// A character of the text format that names no cell kind.
    UnknownCell {
        /// 1-based line in the file.
        line: usize,
        /// 1-based column in the line.
        column: usize,
        /// The character.
        found: char,
    },
    /// No landing cell without an obstacle, where an episode could start.
    NoStartCell,
    /// Some free cells cannot be seen from any cell the drone can reach and return from.
    Unsolvable {
        /// The offending cells.
        cells: Vec<Pos>,
    },
}

impl MapError {
    /// An error of `kind` for `source`.
    pub fn new(source: impl Into<String>, kind: MapErrorKind) -> Self {
        MapError {
            source: source.into(),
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

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.source)?;
        match &self.kind {
            MapErrorKind::Io(e) => write!(f, "cannot read the file: {e}"),
            MapErrorKind::UnknownFormat => {
                write!(f, "unknown map format (expected a .png image or a .txt map)")
            }
            MapErrorKind::Png(e) => write!(f, "not a valid PNG image: {e}"),
            MapErrorKind::UnsupportedColour { colour, bit_depth } => write!(
                f,
                "unsupported PNG colour format {colour} with {bit_depth} bits per channel \
                 (a map is an 8-bit RGB or RGBA image: red = no-fly zone, green = obstacle, blue = landing)"
            ),
            MapErrorKind::Empty => write!(f, "the map has no cells"),
            MapErrorKind::TooLarge { rows, cols } => write!(
                f,
                "the map is {cols}x{rows} cells; at most {0}x{0} are supported",
                super::MAX_MAP_SIDE
            ),
            MapErrorKind::RaggedRow { line, expected, found } => write!(
                f,
                "line {line} has {found} cells, but the first row has {expected}"
            ),
            MapErrorKind::UnknownCell { line, column, found } => write!(
                f,
                "line {line}, column {column}: {found:?} is not a cell kind (use one of {})",
                super::format::TEXT_CELLS
            ),
            MapErrorKind::NoStartCell => write!(
                f,
                "no start cell: at least one landing cell must be free of obstacles"
            ),
            MapErrorKind::Unsolvable { cells } => write!(
                f,
                "not solvable: {} cell(s) at (x, y) = {} cannot be seen from any cell within \
                 reach of a landing zone",
                cells.len(),
                list_cells(cells)
            ),
        }
    }
}

impl std::error::Error for MapError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            MapErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}
