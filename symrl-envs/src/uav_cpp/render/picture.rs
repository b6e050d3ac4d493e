//! [`Picture`]: what a render draws, once, written as a PNG raster or as SVG.
//!
//! A picture is a list of shapes (rectangles, lines, discs, rings, text). [`Picture::to_image`]
//! rasterises them, text in the module's own bitmap font; [`Picture::to_svg`] writes the same
//! shapes as SVG elements, text as `<text>` stretched to the bitmap text's width, so that
//! both forms have one layout and the SVG's words can be searched and copied. Drawing both
//! from one list, rather than through plotters' SVG backend, keeps the library free of a
//! plotting dependency and the PNG, GIF and SVG of an episode alike pixel for pixel in
//! their layout.

use super::font::{text_width, GLYPH_HEIGHT};
use super::image::Image;
use super::Rgb;
use std::fmt::Write as _;
use std::path::Path;

/// One shape of a [`Picture`], in pixels from the top left corner.
#[derive(Clone, Debug, PartialEq)]
enum Shape {
    Rect {
        x: i64,
        y: i64,
        w: i64,
        h: i64,
        colour: Rgb,
    },
    Line {
        from: (f64, f64),
        to: (f64, f64),
        thickness: f64,
        colour: Rgb,
    },
    Disc {
        centre: (f64, f64),
        radius: f64,
        colour: Rgb,
    },
    Ring {
        centre: (f64, f64),
        radius: f64,
        width: f64,
        colour: Rgb,
    },
    Text {
        x: i64,
        y: i64,
        text: String,
        scale: u32,
        colour: Rgb,
    },
}

impl Shape {
    /// The shape moved `x` pixels right and `y` down.
    fn moved(mut self, x: i64, y: i64) -> Shape {
        let (dx, dy) = (x as f64, y as f64);
        let shift = |p: &mut (f64, f64)| *p = (p.0 + dx, p.1 + dy);
        match &mut self {
            Shape::Rect { x: sx, y: sy, .. } | Shape::Text { x: sx, y: sy, .. } => {
                *sx += x;
                *sy += y;
            }
            Shape::Line { from, to, .. } => {
                shift(from);
                shift(to);
            }
            Shape::Disc { centre, .. } | Shape::Ring { centre, .. } => shift(centre),
        }
        self
    }
}

/// A picture: a background and shapes drawn in order, written as PNG or SVG.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    width: u32,
    height: u32,
    background: Rgb,
    shapes: Vec<Shape>,
}

impl Picture {
    /// An empty picture of `width x height` pixels.
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        Picture {
            width,
            height,
            background,
            shapes: Vec::new(),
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

    /// The texts written on the picture, in drawing order.
    pub fn texts(&self) -> impl Iterator<Item = &str> {
        self.shapes.iter().filter_map(|s| match s {
            Shape::Text { text, .. } => Some(text.as_str()),
            _ => None,
        })
    }

    /// Fills the rectangle with its top left corner at `(x, y)`.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Rgb) {
        self.shapes.push(Shape::Rect { x, y, w, h, colour });
    }

    /// A straight line with round ends.
    pub fn line(&mut self, from: (f64, f64), to: (f64, f64), thickness: f64, colour: Rgb) {
        self.shapes.push(Shape::Line {
            from,
            to,
            thickness,
            colour,
        });
    }

    /// A filled circle.
    pub fn disc(&mut self, centre: (f64, f64), radius: f64, colour: Rgb) {
        self.shapes.push(Shape::Disc {
            centre,
            radius,
            colour,
        });
    }

    /// A circle's outline, `width` pixels wide.
    pub fn ring(&mut self, centre: (f64, f64), radius: f64, width: f64, colour: Rgb) {
        self.shapes.push(Shape::Ring {
            centre,
            radius,
            width,
            colour,
        });
    }

    /// One line of `text`, its top left corner at `(x, y)`, [`Picture::text_width`] wide;
    /// capitals and digits are `7 * scale` pixels high, descenders reach `2 * scale` lower.
    pub fn text(&mut self, x: i64, y: i64, text: impl Into<String>, scale: u32, colour: Rgb) {
        self.shapes.push(Shape::Text {
            x,
            y,
            text: text.into(),
            scale: scale.max(1),
            colour,
        });
    }

    /// Width in pixels of `text` at `scale`.
    pub fn text_width(text: &str, scale: u32) -> u32 {
        text_width(text, scale.max(1))
    }

    /// Draws `other` with its top left corner at `(x, y)`, its background included.
    pub fn place(&mut self, other: &Picture, x: i64, y: i64) {
        self.rect(
            x,
            y,
            other.width.into(),
            other.height.into(),
            other.background,
        );
        self.shapes
            .extend(other.shapes.iter().map(|s| s.clone().moved(x, y)));
    }

    /// The picture as pixels.
    pub fn to_image(&self) -> Image {
        let mut img = Image::new(self.width, self.height, self.background);
        for shape in &self.shapes {
            match shape {
                &Shape::Rect { x, y, w, h, colour } => img.rect(x, y, w, h, colour),
                &Shape::Line {
                    from,
                    to,
                    thickness,
                    colour,
                } => img.line(from, to, thickness, colour),
                &Shape::Disc {
                    centre,
                    radius,
                    colour,
                } => img.disc(centre, radius, colour),
                &Shape::Ring {
                    centre,
                    radius,
                    width,
                    colour,
                } => img.ring(centre, radius, width, colour),
                Shape::Text {
                    x,
                    y,
                    text,
                    scale,
                    colour,
                } => img.text(*x, *y, text, *scale, *colour),
            }
        }
        img
    }

    /// The picture as an SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (self.width, self.height);
        let mut svg = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"{}\"/>\n",
            hex(self.background)
        );
        for shape in &self.shapes {
            let _ = match shape {
                Shape::Rect { x, y, w, h, colour } => writeln!(
                    svg,
                    "<rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\" fill=\"{}\"/>",
                    hex(*colour)
                ),
                Shape::Line {
                    from,
                    to,
                    thickness,
                    colour,
                } => writeln!(
                    svg,
                    "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"{}\" stroke-width=\"{thickness:.2}\" stroke-linecap=\"round\"/>",
                    from.0, from.1, to.0, to.1, hex(*colour)
                ),
                Shape::Disc {
                    centre,
                    radius,
                    colour,
                } => writeln!(
                    svg,
                    "<circle cx=\"{:.2}\" cy=\"{:.2}\" r=\"{radius:.2}\" fill=\"{}\"/>",
                    centre.0,
                    centre.1,
                    hex(*colour)
                ),
                Shape::Ring {
                    centre,
                    radius,
                    width,
                    colour,
                } => writeln!(
                    svg,
                    "<circle cx=\"{:.2}\" cy=\"{:.2}\" r=\"{radius:.2}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width:.2}\"/>",
                    centre.0,
                    centre.1,
                    hex(*colour)
                ),
                Shape::Text {
                    x,
                    y,
                    text,
                    scale,
                    colour,
                } => writeln!(
                    svg,
                    "<text x=\"{x}\" y=\"{}\" font-family=\"monospace\" font-size=\"{}\" textLength=\"{}\" lengthAdjust=\"spacingAndGlyphs\" fill=\"{}\">{}</text>",
                    y + i64::from(GLYPH_HEIGHT * scale),
                    10 * scale,
                    text_width(text, *scale),
                    hex(*colour),
                    escape(text)
                ),
            };
        }
        svg.push_str("</svg>\n");
        svg
    }

    /// Writes the picture: SVG when `path` ends in `.svg` (any case), PNG otherwise.
    ///
    /// # Errors
    /// When the file cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> std::io::Result<()> {
        let path = path.as_ref();
        let svg = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
        if svg {
            std::fs::write(path, self.to_svg())
        } else {
            self.to_image().save(path)
        }
    }
}

/// `#rrggbb`.
fn hex([r, g, b]: Rgb) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// `text` with the characters that XML reserves escaped.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_in_pixels_and_written_as_searchable_svg() {
        let mut picture = Picture::new(60, 20, [255, 255, 255]);
        picture.text(2, 3, "a<b & c", 1, [0, 0, 0]);
        let image = picture.to_image();
        let inked = (0..60)
            .flat_map(|x| (0..20).map(move |y| (x, y)))
            .filter(|&(x, y)| image.pixel(x, y) == [0, 0, 0])
            .collect::<Vec<_>>();
        assert!(!inked.is_empty());
        let right = inked.iter().map(|p| p.0).max().unwrap();
        assert!(right < 2 + Picture::text_width("a<b & c", 1));
        assert!(inked.iter().all(|&(_, y)| (3..12).contains(&y)));
        let svg = picture.to_svg();
        assert!(svg.contains(">a&lt;b &amp; c</text>"), "{svg}");
        assert_eq!(picture.texts().collect::<Vec<_>>(), ["a<b & c"]);
    }

    #[test]
    fn a_placed_picture_moves_with_its_shapes() {
        let mut inner = Picture::new(4, 4, [10, 10, 10]);
        inner.rect(1, 1, 2, 2, [200, 0, 0]);
        let mut outer = Picture::new(10, 10, [255, 255, 255]);
        outer.place(&inner, 5, 5);
        let image = outer.to_image();
        assert_eq!(image.pixel(4, 4), [255, 255, 255]);
        assert_eq!(image.pixel(5, 5), [10, 10, 10]);
        assert_eq!(image.pixel(6, 6), [200, 0, 0]);
        assert_eq!(image.pixel(8, 8), [10, 10, 10]);
    }
}
