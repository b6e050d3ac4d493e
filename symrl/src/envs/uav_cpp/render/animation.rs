//! [`Animation`]: the frames of an episode, written as an animated GIF.

use super::image::Image;
use super::picture::Picture;
use super::Rgb;

/// Hundredths of a second each frame of an animation is shown.
const FRAME_DELAY_CS: u16 = 10;
/// Hundredths of a second the last frame is shown.
const LAST_FRAME_DELAY_CS: u16 = 200;

/// An animation of an episode: one picture per state, from
/// [`render_animation`](super::render_animation).
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    frames: Vec<Picture>,
}

impl Animation {
    /// An animation of `frames`, all of one size.
    pub(super) fn new(frames: Vec<Picture>) -> Self {
        Animation { frames }
    }

    /// The frames: the start, then the state after each action.
    pub fn frames(&self) -> &[Picture] {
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
        let images: Vec<Image> = self.frames.iter().map(Picture::to_image).collect();
        let Some(first) = images.first() else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "an animation without frames",
            ));
        };
        let width = u16::try_from(first.width()).map_err(|_| too_large())?;
        let height = u16::try_from(first.height()).map_err(|_| too_large())?;
        let palette = shared_palette(&images);
        let global: Vec<u8> = palette
            .as_ref()
            .map(|p| p.keys().flatten().copied().collect())
            .unwrap_or_default();
        let mut out = Vec::new();
        {
            let mut encoder = gif::Encoder::new(&mut out, width, height, &global)
                .map_err(std::io::Error::other)?;
            for (i, image) in images.iter().enumerate() {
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
                frame.delay = if i + 1 == images.len() {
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

    #[test]
    fn few_colours_are_kept_exactly_and_the_last_frame_is_held() {
        let frames = vec![
            Picture::new(5, 3, FREE),
            Picture::new(5, 3, TARGET),
            Picture::new(5, 3, SEEN),
        ];
        let gif = Animation {
            frames: frames.clone(),
        }
        .to_gif()
        .unwrap();
        let decoded = decode(&gif);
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
        assert!(shared_palette(std::slice::from_ref(&image)).is_none());
        let decoded = decode(
            &Animation {
                frames: vec![picture],
            }
            .to_gif()
            .unwrap(),
        );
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
        let error = Animation { frames: vec![] }.to_gif().unwrap_err();
        assert!(error.to_string().contains("without frames"), "{error}");
    }
}
