//! [`Animation`]: the frames of an episode, drawn one at a time and written as an animated
//! GIF without ever holding more than one frame's pixels.

use super::image::Image;
use super::layout::{Layout, Track};
use super::picture::Picture;
use super::Rgb;
use crate::envs::uav_cpp::action::CppAction;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::{self, Write};

/// Hundredths of a second each frame of an animation is shown.
const FRAME_DELAY_CS: u16 = 10;
/// Hundredths of a second the last frame is shown.
const LAST_FRAME_DELAY_CS: u16 = 200;
/// Bytes per pixel that encoding one frame holds: its RGB pixels, their palette indices and
/// about as much again for the compressed frame.
const ENCODING_BYTES_PER_PIXEL: u64 = 5;

/// An animation of an episode, from [`render_animation`](super::render_animation): one
/// picture per state, each drawn when it is needed, so that an animation of thousands of
/// large frames takes the memory of one.
pub struct Animation {
    track: Track,
    actions: Vec<CppAction>,
    headers: Vec<Vec<String>>,
    layout: Layout,
}

impl fmt::Debug for Animation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (width, height) = self.layout.size();
        f.debug_struct("Animation")
            .field("frames", &self.len())
            .field("width", &width)
            .field("height", &height)
            .finish()
    }
}

impl Animation {
    /// The animation of `track` (its start stepped through `actions`), one frame per state
    /// with the header of its step, drawn by `layout`.
    pub(super) fn new(
        track: Track,
        actions: &[CppAction],
        headers: Vec<Vec<String>>,
        layout: Layout,
    ) -> Self {
        Animation {
            track,
            actions: actions.to_vec(),
            headers,
            layout,
        }
    }

    /// The number of frames: the start, then one after each action.
    pub fn len(&self) -> usize {
        self.headers.len()
    }

    /// Whether there are no frames (never, for an animation of an episode).
    pub fn is_empty(&self) -> bool {
        self.headers.is_empty()
    }

    /// Width and height of every frame, in pixels.
    pub fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    /// About the bytes of memory that writing the GIF takes at once: those of one frame
    /// being encoded (an animation never holds more).
    pub fn encoding_bytes(&self) -> u64 {
        let (width, height) = self.size();
        u64::from(width) * u64::from(height) * ENCODING_BYTES_PER_PIXEL
    }

    /// The frames: the start, then the state after each action, each drawn when the
    /// iterator reaches it.
    pub fn frames(&self) -> impl Iterator<Item = Picture> + '_ {
        let mut state = self.track.start().clone();
        self.headers.iter().enumerate().map(move |(step, header)| {
            if step > 0 {
                state.step(self.actions[step - 1]);
            }
            self.layout.draw(header, &self.track, &state, step)
        })
    }

    /// Writes the animation as an animated GIF to `out` (10 frames per second, the last
    /// frame held for two seconds, played once), frame by frame. The colours are exact when
    /// all frames together use at most 256 of them (the pictures of this module do);
    /// otherwise each frame is quantised.
    ///
    /// # Errors
    /// When a frame is larger than GIF allows (65535 pixels a side), or `out` fails.
    pub fn write_gif(&self, out: impl Write) -> io::Result<()> {
        write_gif(|| self.frames(), out)
    }

    /// The animated GIF of [`Animation::write_gif`], in memory.
    ///
    /// # Errors
    /// As [`Animation::write_gif`].
    pub fn to_gif(&self) -> io::Result<Vec<u8>> {
        let mut out = Vec::new();
        self.write_gif(&mut out)?;
        Ok(out)
    }

    /// Writes the animated GIF file, frame by frame; a file left incomplete by an error is
    /// removed.
    ///
    /// # Errors
    /// When the file cannot be written, or as [`Animation::write_gif`].
    pub fn save(&self, path: impl AsRef<std::path::Path>) -> io::Result<()> {
        let path = path.as_ref();
        let written = std::fs::File::create(path).and_then(|file| {
            let mut out = io::BufWriter::new(file);
            self.write_gif(&mut out)?;
            out.into_inner().map_err(|e| e.into_error())?.sync_all()
        });
        if written.is_err() {
            let _ = std::fs::remove_file(path);
        }
        written
    }
}

/// Writes the pictures that `frames` yields (all of one size) as an animated GIF to `out`,
/// rasterising one at a time: once to find their colours, once to encode them.
fn write_gif<I: Iterator<Item = Picture>>(
    frames: impl Fn() -> I,
    out: impl Write,
) -> io::Result<()> {
    let too_large = || {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "an animation frame is larger than 65535 pixels a side, which GIF cannot hold",
        )
    };
    let Some(first) = frames().next() else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "an animation without frames",
        ));
    };
    let width = u16::try_from(first.width()).map_err(|_| too_large())?;
    let height = u16::try_from(first.height()).map_err(|_| too_large())?;
    let palette = shared_palette(frames().map(|p| p.to_image()));
    let global: Vec<u8> = palette
        .as_ref()
        .map(|p| p.keys().flatten().copied().collect())
        .unwrap_or_default();
    let mut encoder = gif::Encoder::new(out, width, height, &global).map_err(io::Error::other)?;
    let mut images = frames().map(|p| p.to_image()).peekable();
    while let Some(image) = images.next() {
        let mut frame = match &palette {
            Some(index) => gif::Frame {
                width,
                height,
                buffer: image
                    .pixels()
                    .chunks_exact(3)
                    .map(|c| index[&[c[0], c[1], c[2]]])
                    .collect::<Vec<u8>>()
                    .into(),
                ..gif::Frame::default()
            },
            None => gif::Frame::from_rgb_speed(width, height, image.pixels(), 10),
        };
        frame.delay = if images.peek().is_none() {
            LAST_FRAME_DELAY_CS
        } else {
            FRAME_DELAY_CS
        };
        encoder.write_frame(&frame).map_err(io::Error::other)?;
    }
    encoder.into_inner().map_err(io::Error::other)?.flush()
}

/// The colours of all `frames`, each with its index in a palette, when there are at most
/// 256 of them.
fn shared_palette(frames: impl Iterator<Item = Image>) -> Option<BTreeMap<Rgb, u8>> {
    let mut colours = BTreeSet::new();
    for image in frames {
        for c in image.pixels().chunks_exact(3) {
            if colours.insert([c[0], c[1], c[2]]) && colours.len() > 256 {
                return None;
            }
        }
    }
    Some(colours.into_iter().zip(0..=255).collect())
}

#[cfg(test)]
mod tests {
    use super::super::{FREE, SEEN, TARGET};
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

    /// The GIF of `frames`.
    fn gif_of(frames: &[Picture]) -> io::Result<Vec<u8>> {
        let mut out = Vec::new();
        write_gif(|| frames.iter().cloned(), &mut out)?;
        Ok(out)
    }

    #[test]
    fn few_colours_are_kept_exactly_and_the_last_frame_is_held() {
        let frames = vec![
            Picture::new(5, 3, FREE),
            Picture::new(5, 3, TARGET),
            Picture::new(5, 3, SEEN),
        ];
        let decoded = decode(&gif_of(&frames).unwrap());
        assert_eq!(decoded.len(), 3);
        for (picture, (_, rgb)) in frames.iter().zip(&decoded) {
            assert_eq!(picture.to_image().pixels(), rgb);
        }
        let delays: Vec<u16> = decoded.iter().map(|(d, _)| *d).collect();
        assert_eq!(
            delays,
            [FRAME_DELAY_CS, FRAME_DELAY_CS, LAST_FRAME_DELAY_CS]
        );
    }

    #[test]
    fn many_colours_are_quantised_close_to_the_original() {
        let mut picture = Picture::new(64, 64, FREE);
        for i in 0..64 * 64 {
            let (x, y) = (i % 64, i / 64);
            picture.rect(x, y, 1, 1, [(x * 4) as u8, (y * 4) as u8, 128]);
        }
        let image = picture.to_image();
        assert!(shared_palette(std::iter::once(image.clone())).is_none());
        let decoded = decode(&gif_of(&[picture]).unwrap());
        let error = image
            .pixels()
            .iter()
            .zip(&decoded[0].1)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / image.pixels().len() as f64;
        // Far below the 43 of a picture of the mean colour.
        assert!(error < 8.0, "mean error {error} per channel");
    }

    #[test]
    fn an_animation_without_frames_is_an_error() {
        let error = gif_of(&[]).unwrap_err();
        assert!(error.to_string().contains("without frames"), "{error}");
    }
}
