//! The two map file formats: PNG images and plain text.
//!
//! **PNG**: one pixel per cell, 8-bit RGB or RGBA (indexed colour is expanded; alpha is
//! ignored). A layer is set where its channel is non-zero: red = no-fly zone, green =
//! obstacle (blocks the camera), blue = landing zone. Yellow (red + green) is a tall
//! building: no flight, no view. Green alone is a low building that can be overflown.
//!
//! **Text** (`.txt`): one line per row, one character per cell, every row of one length.
//! Lines starting with `;` are comments; blank lines are skipped.
//!
//! | char | landing | no-fly | obstacle | meaning |
//! |---|---|---|---|---|
//! | `.` | | | | free |
//! | `L` | x | | | landing / start zone |
//! | `N` | | x | | no-fly zone (blocks flight, not view) |
//! | `o` | | | x | low obstacle (flyable, blocks view) |
//! | `#` | | x | x | building (blocks flight and view) |
//! | `B` | x | | x | landing + obstacle (blocked, as padding) |
//! | `M` | x | x | | landing + no-fly zone |
//! | `X` | x | x | x | all three |

use super::error::MapErrorKind;
use crate::envs::uav_cpp::bitgrid::BitGrid;
use crate::grid::{GridShape, Pos};

/// The cell kinds of the text format, for error messages.
const TEXT_CELLS: &str = "'.' 'L' 'N' 'o' '#' 'B' 'M' 'X'";

/// The text characters indexed by `landing | nfz << 1 | obstacle << 2`.
const CHARS: [char; 8] = ['.', 'L', 'N', 'M', 'o', 'B', '#', 'X'];

/// The three layers of a map, before validation.
pub(crate) struct RawLayers {
    pub landing: BitGrid,
    pub nfz: BitGrid,
    pub obstacle: BitGrid,
}

impl RawLayers {
    fn new(shape: GridShape) -> Self {
        RawLayers {
            landing: BitGrid::new(shape),
            nfz: BitGrid::new(shape),
            obstacle: BitGrid::new(shape),
        }
    }

    fn set(&mut self, p: Pos, landing: bool, nfz: bool, obstacle: bool) {
        self.landing.set(p, landing);
        self.nfz.set(p, nfz);
        self.obstacle.set(p, obstacle);
    }
}

fn check_size(rows: usize, cols: usize) -> Result<GridShape, MapErrorKind> {
    if rows == 0 || cols == 0 {
        return Err(MapErrorKind::Empty);
    }
    if rows > super::MAX_MAP_SIDE || cols > super::MAX_MAP_SIDE {
        return Err(MapErrorKind::TooLarge { rows, cols });
    }
    Ok(GridShape::new(rows, cols))
}

/// Decodes a PNG map.
pub(crate) fn parse_png(bytes: &[u8]) -> Result<RawLayers, MapErrorKind> {
    let png_error = |e: png::DecodingError| MapErrorKind::Png(e.to_string());
    let mut decoder = png::Decoder::new(bytes);
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(png_error)?;
    let (colour, depth) = reader.output_color_type();
    let channels = match (colour, depth) {
        (png::ColorType::Rgb, png::BitDepth::Eight) => 3,
        (png::ColorType::Rgba, png::BitDepth::Eight) => 4,
        _ => {
            return Err(MapErrorKind::UnsupportedColour {
                colour: format!("{colour:?}"),
                bit_depth: depth as u8,
            })
        }
    };
    let info = reader.info();
    let shape = check_size(info.height as usize, info.width as usize)?;
    let mut buffer = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buffer).map_err(png_error)?;
    let mut layers = RawLayers::new(shape);
    for (y, row) in buffer.chunks(frame.line_size).take(shape.rows).enumerate() {
        for (x, px) in row.chunks(channels).take(shape.cols).enumerate() {
            layers.set(
                Pos::new(x as i32, y as i32),
                px[2] != 0,
                px[0] != 0,
                px[1] != 0,
            );
        }
    }
    Ok(layers)
}

/// Parses a text map.
pub(crate) fn parse_text(text: &str) -> Result<RawLayers, MapErrorKind> {
    let rows: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with(';'))
        .collect();
    let cols = rows.first().map_or(0, |(_, l)| l.chars().count());
    let shape = check_size(rows.len(), cols)?;
    let mut layers = RawLayers::new(shape);
    for (y, &(line, row)) in rows.iter().enumerate() {
        let found = row.chars().count();
        if found != cols {
            return Err(MapErrorKind::RaggedRow {
                line,
                expected: cols,
                found,
            });
        }
        for (x, ch) in row.chars().enumerate() {
            let code = CHARS
                .iter()
                .position(|&c| c == ch)
                .ok_or(MapErrorKind::UnknownCell {
                    line,
                    column: x + 1,
                    found: ch,
                    cells: TEXT_CELLS,
                })?;
            let p = Pos::new(x as i32, y as i32);
            layers.set(p, code & 1 != 0, code & 2 != 0, code & 4 != 0);
        }
    }
    Ok(layers)
}

/// Writes the layers in the text format.
pub(crate) fn to_text(landing: &BitGrid, nfz: &BitGrid, obstacle: &BitGrid) -> String {
    let shape = landing.shape();
    let mut out = String::with_capacity((shape.cols + 1) * shape.rows);
    for y in 0..shape.rows as i32 {
        for x in 0..shape.cols as i32 {
            let p = Pos::new(x, y);
            let code = landing.get(p) as usize
                | (nfz.get(p) as usize) << 1
                | (obstacle.get(p) as usize) << 2;
            out.push(CHARS[code]);
        }
        out.push('\n');
    }
    out
}

/// Encodes the layers as an 8-bit RGB PNG (255 in each set channel).
pub(crate) fn to_png(landing: &BitGrid, nfz: &BitGrid, obstacle: &BitGrid) -> Vec<u8> {
    let shape = landing.shape();
    let pixels: Vec<u8> = shape
        .positions()
        .flat_map(|p| {
            [nfz.get(p), obstacle.get(p), landing.get(p)].map(|b| if b { 255 } else { 0 })
        })
        .collect();
    encode_rgb(shape, &pixels)
}

/// Encodes row-major 8-bit RGB pixels as a PNG.
pub(crate) fn encode_rgb(shape: GridShape, pixels: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, shape.cols as u32, shape.rows as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .expect("writing to memory cannot fail");
        writer
            .write_image_data(pixels)
            .expect("the pixel buffer matches the header");
    }
    out
}
