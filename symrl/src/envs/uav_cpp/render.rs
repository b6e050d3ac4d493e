//! PNG pictures of a state or of a whole episode, and GIF animations of an episode.
//!
//! The map is drawn cell by cell: free cells light grey, landing zones blue, no-fly zones
//! red, low obstacles dark green, tall buildings (no-fly + obstacle) dark olive. Target
//! cells not seen yet are orange, seen ones green. An episode adds the trajectory (a line
//! from pale to dark blue as time goes on, white rings where the drone landed) and, below
//! the map, the battery over time (black line; shaded while landed; a red bar marks a crash).
//! An animation ([`render_animation`]) shows the state after every step: the coverage so
//! far, the path flown so far, the drone, and the battery as a bar below the map.

use super::action::CppAction;
use super::map::format::encode_rgb;
use super::state::CppState;
use crate::grid::{GridShape, Pos};

type Rgb = [u8; 3];

const FREE: Rgb = [235, 235, 235];
const LANDING: Rgb = [70, 110, 230];
const NFZ: Rgb = [230, 120, 120];
const LOW_OBSTACLE: Rgb = [40, 100, 40];
const BUILDING: Rgb = [110, 100, 30];
const TARGET: Rgb = [250, 165, 40];
const SEEN: Rgb = [120, 200, 110];
const GRID_LINE: Rgb = [200, 200, 200];
const CRASH: Rgb = [200, 0, 0];

/// An RGB picture.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Image {
    fn new(width: u32, height: u32, background: Rgb) -> Self {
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

    fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx, yy, c);
            }
        }
    }

    /// A line of the given thickness between two points.
    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), thickness: f64, c: Rgb) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()) * 2.0).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            self.disc((x0 + (x1 - x0) * t, y0 + (y1 - y0) * t), thickness / 2.0, c);
        }
    }

    fn disc(&mut self, (cx, cy): (f64, f64), r: f64, c: Rgb) {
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

    fn ring(&mut self, centre: (f64, f64), r: f64, width: f64, c: Rgb) {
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
}

fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    std::array::from_fn(|i| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * t).round() as u8)
}

/// Pixels per cell of the pictures, by default.
pub const DEFAULT_CELL_PIXELS: u32 = 12;

/// The largest scale that programs should offer: a 256x256 map at this scale is a
/// 16384-pixel square.
pub const MAX_CELL_PIXELS: u32 = 64;

/// The map part of a picture: terrain and targets of `state`, cropped to the original map.
fn draw_map(state: &CppState, cell: u32) -> Image {
    let scene = state.scene();
    let (origin, shape) = scene.region();
    let layers = scene.layers();
    let mut img = Image::new(
        shape.cols as u32 * cell,
        shape.rows as u32 * cell,
        GRID_LINE,
    );
    for local in shape.positions() {
        let p = local.offset(origin.x, origin.y);
        let (nfz, obstacle) = (layers.nfz.get(p), layers.obstacle.get(p));
        let mut colour = match (nfz, obstacle) {
            (true, true) => BUILDING,
            (false, true) => LOW_OBSTACLE,
            (true, false) => NFZ,
            (false, false) if layers.landing.get(p) => LANDING,
            _ => FREE,
        };
        if state.target().get(p) {
            let seen = if state.remaining().get(p) {
                TARGET
            } else {
                SEEN
            };
            colour = if colour == FREE {
                seen
            } else {
                mix(colour, seen, 0.6)
            };
        }
        let inset = (cell > 4) as i64;
        let (x, y) = (local.x as i64 * cell as i64, local.y as i64 * cell as i64);
        img.rect(
            x + inset,
            y + inset,
            cell as i64 - inset,
            cell as i64 - inset,
            colour,
        );
    }
    img
}

/// The picture of a state: the map, the targets (seen and not), and the drone (a dark
/// disc; white ring when landed; red when crashed).
pub fn render_state(state: &CppState, cell_pixels: u32) -> Image {
    let mut img = draw_map(state, cell_pixels);
    draw_drone(&mut img, state, cell_pixels);
    img
}

fn centre(state: &CppState, p: Pos, cell: u32) -> (f64, f64) {
    let (origin, _) = state.scene().region();
    (
        ((p.x - origin.x) as f64 + 0.5) * cell as f64,
        ((p.y - origin.y) as f64 + 0.5) * cell as f64,
    )
}

fn draw_drone(img: &mut Image, state: &CppState, cell: u32) {
    let c = centre(state, state.position(), cell);
    let colour = if state.crashed() { CRASH } else { [20, 20, 60] };
    img.disc(c, cell as f64 * 0.35, colour);
    if state.landed() {
        img.ring(c, cell as f64 * 0.42, 2.0, [255, 255, 255]);
    }
}

/// One recorded step of an episode, for [`render_episode`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Frame {
    position: Pos,
    budget: u32,
    landed: bool,
    crashed: bool,
}

impl Frame {
    fn of(state: &CppState) -> Self {
        Frame {
            position: state.position(),
            budget: state.budget(),
            landed: state.landed(),
            crashed: state.crashed(),
        }
    }
}

/// The picture of an episode: `start` stepped through `actions`. The map shows the final
/// coverage and the whole trajectory; a battery plot runs below it. Steps after the
/// episode ended are applied too (they change nothing after a crash).
pub fn render_episode(start: &CppState, actions: &[CppAction], cell_pixels: u32) -> Image {
    let mut state = start.clone();
    let mut frames = vec![Frame::of(&state)];
    for &a in actions {
        state.step(a);
        frames.push(Frame::of(&state));
    }
    let cell = cell_pixels.max(2);
    let map = draw_map(&state, cell);
    let plot_height = (map.height() / 4).max(40);
    let mut img = Image::new(map.width(), map.height() + plot_height, [255, 255, 255]);
    img.pixels[..map.pixels.len()].copy_from_slice(&map.pixels);

    // Trajectory: pale to dark as time goes on; rings where the drone landed.
    let n = frames.len().max(2) as f64 - 1.0;
    for (i, pair) in frames.windows(2).enumerate() {
        let (a, b) = (
            centre(&state, pair[0].position, cell),
            centre(&state, pair[1].position, cell),
        );
        let colour = mix([150, 190, 255], [10, 20, 120], i as f64 / n);
        if a != b {
            img.line(a, b, (cell as f64 / 5.0).max(1.0), colour);
        }
        if pair[1].landed && !pair[0].landed {
            img.ring(b, cell as f64 * 0.42, 2.0, [255, 255, 255]);
        }
    }
    let start_centre = centre(&state, frames[0].position, cell);
    img.ring(start_centre, cell as f64 * 0.45, 2.0, [0, 0, 0]);
    draw_drone(&mut img, &state, cell);

    // Battery over time.
    let (top, width) = (map.height() as f64 + 4.0, map.width() as f64);
    let height = plot_height as f64 - 8.0;
    let capacity = state.config().max_budget().max(1) as f64;
    let x_of = |i: usize| i as f64 / n * (width - 1.0);
    let y_of = |b: u32| top + height * (1.0 - (b as f64 / capacity).min(1.0));
    for (i, _) in frames.iter().enumerate().filter(|(_, f)| f.landed) {
        let x0 = x_of(i).floor() as i64;
        let x1 = x_of(i + 1).ceil() as i64;
        img.rect(
            x0,
            top as i64,
            (x1 - x0).max(1),
            height as i64 + 1,
            [205, 220, 250],
        );
    }
    img.line(
        (0.0, top + height),
        (width, top + height),
        1.0,
        [160, 160, 160],
    );
    for (i, pair) in frames.windows(2).enumerate() {
        img.line(
            (x_of(i), y_of(pair[0].budget)),
            (x_of(i + 1), y_of(pair[1].budget)),
            1.5,
            [0, 0, 0],
        );
    }
    if let Some(i) = frames.iter().position(|f| f.crashed) {
        let x = x_of(i).round() as i64;
        img.rect(x - 1, top as i64, 3, height as i64 + 1, CRASH);
    }
    img
}

/// Colour of the path flown so far in an animation.
const TRAIL: Rgb = [60, 90, 200];
/// Background of the battery bar of an animation.
const BAR_BACKGROUND: Rgb = [225, 225, 225];
/// Hundredths of a second each frame of an animation is shown.
const FRAME_DELAY_CS: u16 = 10;
/// Hundredths of a second the last frame is shown.
const LAST_FRAME_DELAY_CS: u16 = 200;

/// An animation of an episode: one picture per state, from [`render_animation`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Animation {
    frames: Vec<Image>,
}

/// The animation of an episode: `start` stepped through `actions`, one frame for the start
/// and one after each action. Each frame shows the map with the coverage so far, the path
/// flown so far, the drone, and below the map the battery as a bar (black: charge left;
/// blue while landed; red after a crash).
pub fn render_animation(start: &CppState, actions: &[CppAction], cell_pixels: u32) -> Animation {
    let cell = cell_pixels.max(2);
    let mut state = start.clone();
    let mut path = vec![state.position()];
    let mut frames = vec![animation_frame(&state, &path, cell)];
    for &a in actions {
        state.step(a);
        path.push(state.position());
        frames.push(animation_frame(&state, &path, cell));
    }
    Animation { frames }
}

fn animation_frame(state: &CppState, path: &[Pos], cell: u32) -> Image {
    let map = draw_map(state, cell);
    let bar_height = cell.max(8);
    let mut img = Image::new(map.width(), map.height() + bar_height, [255, 255, 255]);
    img.pixels[..map.pixels.len()].copy_from_slice(&map.pixels);
    for pair in path.windows(2).filter(|p| p[0] != p[1]) {
        let (a, b) = (centre(state, pair[0], cell), centre(state, pair[1], cell));
        img.line(a, b, (cell as f64 / 5.0).max(1.0), TRAIL);
    }
    img.ring(
        centre(state, path[0], cell),
        cell as f64 * 0.45,
        2.0,
        [0, 0, 0],
    );
    draw_drone(&mut img, state, cell);

    let (top, width) = (map.height() as i64 + 2, map.width() as i64);
    let height = bar_height as i64 - 4;
    img.rect(0, top, width, height, BAR_BACKGROUND);
    let capacity = state.config().max_budget().max(1) as f64;
    let charge = (width as f64 * (state.budget() as f64 / capacity).min(1.0)).round() as i64;
    let colour = match (state.crashed(), state.landed()) {
        (true, _) => CRASH,
        (false, true) => LANDING,
        (false, false) => [0, 0, 0],
    };
    img.rect(0, top, charge, height, colour);
    img
}

impl Animation {
    /// The frames: the start, then the state after each action.
    pub fn frames(&self) -> &[Image] {
        &self.frames
    }

    /// The animation as an animated GIF (10 frames per second, the last frame held for two
    /// seconds, played once). The colours are exact when all frames together use at most
    /// 256 of them (the pictures of this module do); otherwise each frame is quantised.
    ///
    /// # Errors
    /// When a frame is larger than GIF allows (65535 pixels a side).
    pub fn to_gif(&self) -> std::io::Result<Vec<u8>> {
        let too_large = || {
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "an animation frame is larger than 65535 pixels a side, which GIF cannot hold",
            )
        };
        let Some(first) = self.frames.first() else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "an animation without frames",
            ));
        };
        let width = u16::try_from(first.width).map_err(|_| too_large())?;
        let height = u16::try_from(first.height).map_err(|_| too_large())?;
        let palette = shared_palette(&self.frames);
        let global: Vec<u8> = palette
            .as_ref()
            .map(|p| p.keys().flatten().copied().collect())
            .unwrap_or_default();
        let mut out = Vec::new();
        {
            let mut encoder = gif::Encoder::new(&mut out, width, height, &global)
                .map_err(std::io::Error::other)?;
            for (i, image) in self.frames.iter().enumerate() {
                let mut frame = match &palette {
                    Some(index) => gif::Frame {
                        width,
                        height,
                        buffer: image
                            .pixels
                            .chunks_exact(3)
                            .map(|c| index[&[c[0], c[1], c[2]]])
                            .collect::<Vec<u8>>()
                            .into(),
                        ..gif::Frame::default()
                    },
                    None => gif::Frame::from_rgb_speed(width, height, &image.pixels, 10),
                };
                frame.delay = if i + 1 == self.frames.len() {
                    LAST_FRAME_DELAY_CS
                } else {
                    FRAME_DELAY_CS
                };
                encoder.write_frame(&frame).map_err(std::io::Error::other)?;
            }
        }
        Ok(out)
    }

    /// Writes the animated GIF file.
    ///
    /// # Errors
    /// When the file cannot be written, or as [`Animation::to_gif`].
    pub fn save(&self, path: impl AsRef<std::path::Path>) -> std::io::Result<()> {
        std::fs::write(path, self.to_gif()?)
    }
}

/// The colours of all `frames`, each with its index in a palette, when there are at most
/// 256 of them.
fn shared_palette(frames: &[Image]) -> Option<std::collections::BTreeMap<Rgb, u8>> {
    let mut colours = std::collections::BTreeSet::new();
    for image in frames {
        for c in image.pixels.chunks_exact(3) {
            if colours.insert([c[0], c[1], c[2]]) && colours.len() > 256 {
                return None;
            }
        }
    }
    Some(colours.into_iter().zip(0..=255).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(gif: &[u8]) -> Vec<(u16, Vec<u8>)> {
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(gif).expect("a GIF");
        let mut frames = Vec::new();
        while let Some(frame) = decoder.read_next_frame().expect("a frame") {
            let rgb = frame
                .buffer
                .chunks_exact(4)
                .flat_map(|c| [c[0], c[1], c[2]])
                .collect();
            frames.push((frame.delay, rgb));
        }
        frames
    }

    #[test]
    fn few_colours_are_kept_exactly_and_the_last_frame_is_held() {
        let frames = vec![
            Image::new(5, 3, FREE),
            Image::new(5, 3, TARGET),
            Image::new(5, 3, SEEN),
        ];
        let gif = Animation {
            frames: frames.clone(),
        }
        .to_gif()
        .unwrap();
        let decoded = decode(&gif);
        assert_eq!(decoded.len(), 3);
        for (image, (_, rgb)) in frames.iter().zip(&decoded) {
            assert_eq!(&image.pixels, rgb);
        }
        let delays: Vec<u16> = decoded.iter().map(|(d, _)| *d).collect();
        assert_eq!(
            delays,
            [FRAME_DELAY_CS, FRAME_DELAY_CS, LAST_FRAME_DELAY_CS]
        );
    }

    #[test]
    fn many_colours_are_quantised_close_to_the_original() {
        let mut image = Image::new(64, 64, FREE);
        for (i, p) in image.pixels.chunks_exact_mut(3).enumerate() {
            p.copy_from_slice(&[(i % 64 * 4) as u8, (i / 64 * 4) as u8, 128]);
        }
        assert!(shared_palette(std::slice::from_ref(&image)).is_none());
        let decoded = decode(
            &Animation {
                frames: vec![image.clone()],
            }
            .to_gif()
            .unwrap(),
        );
        let error = image
            .pixels
            .iter()
            .zip(&decoded[0].1)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / image.pixels.len() as f64;
        // Far below the 43 of a picture of the mean colour.
        assert!(error < 8.0, "mean error {error} per channel");
    }

    #[test]
    fn an_animation_without_frames_is_an_error() {
        let error = Animation { frames: vec![] }.to_gif().unwrap_err();
        assert!(error.to_string().contains("without frames"), "{error}");
    }
}
