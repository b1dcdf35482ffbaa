//! Image files: EXR (linear Rec.709 beauty, luminance, extra layers, metadata) written
//! atomically, EXR reading (references, single channels), and PNG files — the exposed sRGB
//! preview and any 8-bit picture — through the `image` crate's PNG encoder.

use super::LUMINANCE_CHANNEL;
use super::exposure::{ChosenExposure, Exposure, choose_exposure, exposed_srgb8};
use crate::spectral::{CIE_Y_INTEGRAL, LUMINOUS_EFFICACY, luminance_of_rgb};
use exr::prelude::{
    AttributeValue, Encoding, Image, Layer, LayerAttributes, SpecificChannels, Text, Vec2,
    WritableImage,
};
use image::ImageEncoder;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A linear Rec.709 image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

/// Text attributes stored in the EXR header (`imphoton:<key>`).
#[derive(Clone, Debug, Default)]
pub struct ImageMetadata {
    pub entries: Vec<(String, String)>,
}

impl ImageMetadata {
    pub fn with(mut self, key: &str, value: impl ToString) -> Self {
        self.entries.push((key.to_string(), value.to_string()));
        self
    }
}

#[derive(Debug)]
pub enum ImageError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    Exr {
        path: PathBuf,
        message: String,
    },
    MissingChannel {
        path: PathBuf,
        channel: String,
    },
    SizeMismatch {
        expected: (u32, u32),
        found: (u32, u32),
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Exr { path, message } => {
                write!(f, "{}: not a readable EXR image: {message}", path.display())
            }
            Self::MissingChannel { path, channel } => {
                write!(f, "{}: EXR has no channel {channel:?}", path.display())
            }
            Self::SizeMismatch { expected, found } => write!(
                f,
                "image is {}×{}, expected {}×{}",
                found.0, found.1, expected.0, expected.1
            ),
        }
    }
}

impl std::error::Error for ImageError {}

/// A sibling temp path; renaming it over `path` makes the write atomic.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes to a temp file with `write`, flushes it to disk and renames it over `path`.
pub(crate) fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), ImageError>,
) -> Result<(), ImageError> {
    let tmp = temp_path(path);
    let io = |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    };
    let result = write(&tmp).and_then(|()| {
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn ascii(text: &str) -> Text {
    let clean: String = text
        .chars()
        .map(|c| {
            if c.is_ascii() && !c.is_ascii_control() {
                c
            } else {
                '?'
            }
        })
        .collect();
    Text::new_or_none(&clean).unwrap_or_else(|| Text::from("?"))
}

/// Writes `image` as a single-part EXR (channels R, G, B, and Y = luminance in cd/m² for
/// radiance in W·m⁻²·sr⁻¹·nm⁻¹) plus the `extra` channel when it has a value per pixel,
/// atomically (temp file + rename).
pub fn write_exr(
    path: &Path,
    image: &RgbImage,
    extra: Option<(&str, &[f32])>,
    metadata: &ImageMetadata,
) -> Result<(), ImageError> {
    let size = (image.width as usize, image.height as usize);
    let mut attributes = LayerAttributes::named("");
    attributes.layer_name = None;
    attributes.software_name = Some(Text::from("imphoton"));
    for (key, value) in &metadata.entries {
        attributes.other.insert(
            ascii(&format!("imphoton:{key}")),
            AttributeValue::Text(ascii(value)),
        );
    }
    let to_cd_m2 = LUMINOUS_EFFICACY * CIE_Y_INTEGRAL;
    let pixels = &image.pixels;
    // Channels are read from the image per pixel as the blocks are built: at 4K, planes
    // copied out first were 130 MB of fresh memory and a fifth of a second.
    let rgb_y = move |at: Vec2<usize>| {
        let p = pixels[at.y() * size.0 + at.x()];
        (p[0], p[1], p[2], luminance_of_rgb(p) * to_cd_m2)
    };
    let rgb_y_channels = || {
        SpecificChannels::build()
            .with_channel("R")
            .with_channel("G")
            .with_channel("B")
            .with_channel(LUMINANCE_CHANNEL)
    };
    write_atomically(path, |tmp| {
        // Blocks are compressed on all cores (exr's `rayon` feature): at 4K the single-threaded
        // write was a second of every render's end.
        let written = match extra.filter(|(_, values)| values.len() == pixels.len()) {
            None => Image::from_layer(Layer::new(
                size,
                attributes,
                Encoding::FAST_LOSSLESS,
                rgb_y_channels().with_pixel_fn(rgb_y),
            ))
            .write()
            .to_file(tmp),
            Some((name, values)) => Image::from_layer(Layer::new(
                size,
                attributes,
                Encoding::FAST_LOSSLESS,
                rgb_y_channels()
                    .with_channel(ascii(name))
                    .with_pixel_fn(move |at: Vec2<usize>| {
                        let (r, g, b, y) = rgb_y(at);
                        (r, g, b, y, values[at.y() * size.0 + at.x()])
                    }),
            ))
            .write()
            .to_file(tmp),
        };
        written.map_err(|e| ImageError::Exr {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    })
}

/// The first layer of an EXR file: its size and its channels by name.
struct ExrLayer {
    width: u32,
    height: u32,
    channels: Vec<(String, Vec<f32>)>,
}

impl ExrLayer {
    fn read(path: &Path) -> Result<Self, ImageError> {
        // A missing or unreadable file is an I/O error (the EXR reader would call it a
        // format error).
        std::fs::File::open(path).map_err(|source| ImageError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let image =
            exr::prelude::read_first_flat_layer_from_file(path).map_err(|e| ImageError::Exr {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let layer = image.layer_data;
        Ok(Self {
            width: layer.size.width() as u32,
            height: layer.size.height() as u32,
            channels: layer
                .channel_data
                .list
                .into_iter()
                .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
                .collect(),
        })
    }

    fn take(&mut self, path: &Path, name: &str) -> Result<Vec<f32>, ImageError> {
        let n = self.width as usize * self.height as usize;
        match self
            .channels
            .iter()
            .position(|(c, v)| c == name && v.len() == n)
        {
            Some(i) => Ok(self.channels.swap_remove(i).1),
            None => Err(ImageError::MissingChannel {
                path: path.to_path_buf(),
                channel: name.into(),
            }),
        }
    }
}

/// Reads the R, G, B channels of an EXR's first layer (by name, whatever their order).
pub fn read_exr_rgb(path: &Path) -> Result<RgbImage, ImageError> {
    let mut layer = ExrLayer::read(path)?;
    let (r, g, b) = (
        layer.take(path, "R")?,
        layer.take(path, "G")?,
        layer.take(path, "B")?,
    );
    Ok(RgbImage {
        width: layer.width,
        height: layer.height,
        pixels: r
            .into_iter()
            .zip(g)
            .zip(b)
            .map(|((r, g), b)| [r, g, b])
            .collect(),
    })
}

/// Reads one channel of an EXR's first layer (e.g. `Y`, `error.relative`): width, height and
/// values row by row.
pub fn read_exr_channel(path: &Path, name: &str) -> Result<(u32, u32, Vec<f32>), ImageError> {
    let mut layer = ExrLayer::read(path)?;
    let values = layer.take(path, name)?;
    Ok((layer.width, layer.height, values))
}

/// Writes an 8-bit sRGB PNG preview of `image`, exposed as `exposure` asks (clamped), atomically;
/// returns the exposure used.
pub fn write_png(
    path: &Path,
    image: &RgbImage,
    exposure: Exposure,
) -> Result<ChosenExposure, ImageError> {
    let chosen = choose_exposure(image, exposure);
    write_png_rgb8(
        path,
        image.width,
        image.height,
        &exposed_srgb8(image, &chosen),
    )?;
    Ok(chosen)
}

/// Writes 8-bit sRGB pixels (row-major RGB, `3 · width · height` bytes) as a PNG
/// (deflate-compressed, through the `image` crate), atomically.
pub fn write_png_rgb8(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), ImageError> {
    let (w, h) = (width as usize, height as usize);
    if rgb.len() != 3 * w * h {
        return Err(ImageError::SizeMismatch {
            expected: (width, height),
            found: (rgb.len() as u32 / 3, 1),
        });
    }
    let mut png = Vec::new();
    // Fast deflate: a preview is rewritten during long renders and written at their end,
    // where at 4K the default level costs about a second for a file ~15 % smaller.
    image::codecs::png::PngEncoder::new_with_quality(
        &mut png,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
    .map_err(|e| ImageError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_atomically(path, |tmp| {
        std::fs::File::create(tmp)
            .and_then(|mut f| f.write_all(&png))
            .map_err(|source| ImageError::Io {
                path: path.to_path_buf(),
                source,
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("imphoton-test-{}-{name}", std::process::id()))
    }

    #[test]
    fn exr_round_trips_bit_exactly_with_metadata() {
        let image = RgbImage {
            width: 5,
            height: 3,
            pixels: (0..15)
                .map(|i| [i as f32 * 0.25, -1.0 / (i as f32 + 1.0), 1e6 * i as f32])
                .collect(),
        };
        let path = temp("roundtrip.exr");
        let meta = ImageMetadata::default()
            .with("scene", "cornell-box")
            .with("spp", 16);
        write_exr(&path, &image, Some(("error.rel", &[0.5; 15])), &meta).unwrap();
        let back = read_exr_rgb(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back, image);
    }

    #[test]
    fn single_channels_read_back_by_name_and_missing_ones_are_named() {
        let image = RgbImage {
            width: 3,
            height: 2,
            pixels: (0..6).map(|i| [i as f32, 0.0, 0.0]).collect(),
        };
        let path = temp("channels.exr");
        let error = vec![0.01, 0.02, 0.03, 0.04, 0.05, f32::INFINITY];
        write_exr(
            &path,
            &image,
            Some(("error.relative", &error)),
            &ImageMetadata::default(),
        )
        .unwrap();
        let (w, h, y) = read_exr_channel(&path, LUMINANCE_CHANNEL).unwrap();
        let (_, _, e) = read_exr_channel(&path, "error.relative").unwrap();
        let missing = read_exr_channel(&path, "Z").unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert_eq!((w, h), (3, 2));
        let to_cd_m2 = LUMINOUS_EFFICACY * CIE_Y_INTEGRAL;
        for (i, v) in y.iter().enumerate() {
            assert_eq!(*v, luminance_of_rgb(image.pixels[i]) * to_cd_m2);
        }
        assert_eq!(e, error);
        assert!(
            missing.contains("channels.exr") && missing.contains("\"Z\""),
            "{missing}"
        );
        let absent = read_exr_channel(&temp("absent.exr"), "Y")
            .unwrap_err()
            .to_string();
        assert!(absent.contains("absent.exr"), "{absent}");
    }

    #[test]
    fn reading_garbage_is_an_error_naming_the_file() {
        let path = temp("garbage.exr");
        std::fs::write(&path, b"this is not an exr").unwrap();
        let err = read_exr_rgb(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(err.contains("garbage.exr"), "{err}");
    }

    #[test]
    fn png_previews_decode_to_the_pixels_written_and_are_compressed() {
        let path = temp("preview.png");
        let image = RgbImage {
            width: 300,
            height: 200,
            pixels: vec![[0.5, 0.2, 1.5]; 60_000],
        };
        write_png(&path, &image, Exposure::Stops(0.0)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        // A flat image deflates to a small fraction of its 180 kB of scanlines.
        assert!(bytes.len() < 20_000, "{} bytes", bytes.len());
        let decoded = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!((decoded.width(), decoded.height()), (300, 200));
        let chosen = choose_exposure(&image, Exposure::Stops(0.0));
        let expected = exposed_srgb8(&image, &chosen);
        assert_eq!(decoded.as_raw(), &expected);
    }
}
