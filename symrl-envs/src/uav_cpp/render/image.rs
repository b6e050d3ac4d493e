//! [`Image`]: an RGB raster, the PNG form of a [`Picture`](super::Picture).

use super::font::{glyph, ADVANCE};
use super::Rgb;
use crate::uav_cpp::map::format::encode_rgb;
use symrl_core::grid::GridShape;

/// An RGB picture.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Image {
    pub(super) fn new(width: u32, height: u32, background: Rgb) -> Self {
        Image {
            width,
            height,
            pixels: background.repeat((width * height) as usize),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The colour at `(x, y)`.
    ///
    /// # Panics
    /// Outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Rgb {
        assert!(x < self.width && y < self.height, "pixel outside the image");
        let i = ((y * self.width + x) * 3) as usize;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// The pixels, row by row, three bytes (red, green, blue) each.
    pub(super) fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// The picture as a PNG file.
    pub fn to_png(&self) -> Vec<u8> {
        encode_rgb(
            GridShape::new(self.height as usize, self.width as usize),
            &self.pixels,
        )
    }

    /// Writes the PNG file.
    ///
    /// # Errors
    /// When the file cannot be written.
    pub fn save(&self, path: impl AsRef<std::path::Path>) -> std::io::Result<()> {
        std::fs::write(path, self.to_png())
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = ((y as u32 * self.width + x as u32) * 3) as usize;
            self.pixels[i..i + 3].copy_from_slice(&c);
        }
    }

    pub(super) fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx, yy, c);
            }
        }
    }

    /// A line of the given thickness between two points.
    pub(super) fn line(
        &mut self,
        (x0, y0): (f64, f64),
        (x1, y1): (f64, f64),
        thickness: f64,
        c: Rgb,
    ) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()) * 2.0).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            self.disc((x0 + (x1 - x0) * t, y0 + (y1 - y0) * t), thickness / 2.0, c);
        }
    }

    pub(super) fn disc(&mut self, (cx, cy): (f64, f64), r: f64, c: Rgb) {
        let reach = r.ceil() as i64;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (x, y) = (cx.floor() as i64 + dx, cy.floor() as i64 + dy);
                let (px, py) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if px * px + py * py <= r * r {
                    self.put(x, y, c);
                }
            }
        }
    }

    pub(super) fn ring(&mut self, centre: (f64, f64), r: f64, width: f64, c: Rgb) {
        let reach = (r + width).ceil() as i64;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (x, y) = (centre.0.floor() as i64 + dx, centre.1.floor() as i64 + dy);
                let d = ((x as f64 + 0.5 - centre.0).powi(2) + (y as f64 + 0.5 - centre.1).powi(2))
                    .sqrt();
                if (d - r).abs() <= width / 2.0 {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// `text` in the module's bitmap font, its top left corner at `(x, y)`, each font
    /// pixel a `scale x scale` square.
    pub(super) fn text(&mut self, x: i64, y: i64, text: &str, scale: u32, c: Rgb) {
        let s = i64::from(scale);
        for (k, ch) in text.chars().enumerate() {
            let left = x + k as i64 * i64::from(ADVANCE) * s;
            for (row, bits) in glyph(ch).iter().enumerate() {
                for col in 0..5 {
                    if bits >> (4 - col) & 1 == 1 {
                        self.rect(left + col * s, y + row as i64 * s, s, s, c);
                    }
                }
            }
        }
    }
}
