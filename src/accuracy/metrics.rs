//! Image error metrics: relative RMSE (the Cornell reference's definition), its luminance
//! form, RMSE, MAE, bias.

use crate::film::RgbImage;
use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Metric {
    /// `sqrt(mean((x − r)² / (r² + ε)))` over every pixel and channel, `ε = (0.01·mean(r))²`.
    Relrmse,
    /// [`Metric::Relrmse`] of the luminance Y alone (`relrmse_y` of the peers' `compare.py`):
    /// `sqrt(mean((Y_x − Y_r)² / (Y_r² + ε)))`, `ε = (0.01·mean(Y_r))²`.
    RelrmseLuminance,
    /// `sqrt(mean((x − r)²))`.
    Rmse,
    /// `mean(|x − r|)`.
    Mae,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ImageError {
    SizeMismatch {
        image: (u32, u32),
        reference: (u32, u32),
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SizeMismatch { image, reference } => write!(
                f,
                "image is {}×{} but the reference is {}×{}",
                image.0, image.1, reference.0, reference.1
            ),
        }
    }
}

impl std::error::Error for ImageError {}

fn check(image: &RgbImage, reference: &RgbImage) -> Result<(), ImageError> {
    if (image.width, image.height) != (reference.width, reference.height) {
        return Err(ImageError::SizeMismatch {
            image: (image.width, image.height),
            reference: (reference.width, reference.height),
        });
    }
    Ok(())
}

/// Mean over all pixels and channels of the reference.
fn reference_mean(reference: &RgbImage) -> f64 {
    reference
        .pixels
        .iter()
        .flat_map(|p| p.iter())
        .map(|&v| v as f64)
        .sum::<f64>()
        / (3 * reference.pixels.len()).max(1) as f64
}

/// The image with each pixel's R, G and B replaced by its luminance: the per-channel metrics of
/// such images are the luminance's.
fn luminance_image(image: &RgbImage) -> RgbImage {
    RgbImage {
        width: image.width,
        height: image.height,
        pixels: image
            .pixels
            .iter()
            .map(|&p| [crate::spectral::luminance_of_rgb(p); 3])
            .collect(),
    }
}

/// Per-pixel error image (one value per pixel, the metric over its three channels).
pub fn per_pixel_error(
    image: &RgbImage,
    reference: &RgbImage,
    metric: Metric,
) -> Result<Vec<f32>, ImageError> {
    check(image, reference)?;
    if metric == Metric::RelrmseLuminance {
        return per_pixel_error(
            &luminance_image(image),
            &luminance_image(reference),
            Metric::Relrmse,
        );
    }
    let eps = super::estimate::relative_epsilon(reference_mean(reference));
    Ok(image
        .pixels
        .iter()
        .zip(&reference.pixels)
        .map(|(x, r)| {
            let terms = (0..3).map(|c| {
                let (x, r) = (x[c] as f64, r[c] as f64);
                match metric {
                    Metric::Relrmse | Metric::RelrmseLuminance => (x - r).powi(2) / (r * r + eps),
                    Metric::Rmse => (x - r).powi(2),
                    Metric::Mae => (x - r).abs(),
                }
            });
            let mean = terms.sum::<f64>() / 3.0;
            match metric {
                Metric::Mae => mean as f32,
                _ => mean.sqrt() as f32,
            }
        })
        .collect())
}

/// The whole-image error.
pub fn image_error(
    image: &RgbImage,
    reference: &RgbImage,
    metric: Metric,
) -> Result<f64, ImageError> {
    check(image, reference)?;
    if metric == Metric::RelrmseLuminance {
        return image_error(
            &luminance_image(image),
            &luminance_image(reference),
            Metric::Relrmse,
        );
    }
    let eps = super::estimate::relative_epsilon(reference_mean(reference));
    let mut sum = 0.0f64;
    for (x, r) in image.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            let (x, r) = (x[c] as f64, r[c] as f64);
            sum += match metric {
                Metric::Relrmse | Metric::RelrmseLuminance => (x - r).powi(2) / (r * r + eps),
                Metric::Rmse => (x - r).powi(2),
                Metric::Mae => (x - r).abs(),
            };
        }
    }
    let mean = sum / (3 * image.pixels.len()).max(1) as f64;
    Ok(match metric {
        Metric::Mae => mean,
        _ => mean.sqrt(),
    })
}

/// `mean(x_c)/mean(r_c) − 1` per channel.
pub fn channel_bias(image: &RgbImage, reference: &RgbImage) -> Result<[f64; 3], ImageError> {
    check(image, reference)?;
    let mut sx = [0.0f64; 3];
    let mut sr = [0.0f64; 3];
    for (x, r) in image.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            sx[c] += x[c] as f64;
            sr[c] += r[c] as f64;
        }
    }
    Ok([0, 1, 2].map(|c| sx[c] / sr[c] - 1.0))
}

/// How concentrated the squared error of a per-pixel error image (from [`per_pixel_error`]
/// with an RMS metric) is: for each fraction `f`, the share of the total squared error held
/// by the worst `f` of the pixels. Biased edges show up as a few pixels holding much of it;
/// noise spread evenly gives shares close to the fractions.
pub fn error_concentration(per_pixel: &[f32], fractions: &[f64]) -> Vec<f64> {
    let mut squares: Vec<f64> = per_pixel.iter().map(|&e| (e as f64).powi(2)).collect();
    squares.sort_by(|a, b| b.total_cmp(a));
    let total: f64 = squares.iter().sum();
    fractions
        .iter()
        .map(|&f| {
            let count =
                ((f.clamp(0.0, 1.0) * squares.len() as f64).round() as usize).min(squares.len());
            if total > 0.0 {
                squares[..count].iter().sum::<f64>() / total
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_have_zero_error_and_scaled_ones_the_scale() {
        let r = RgbImage {
            width: 2,
            height: 1,
            pixels: vec![[1.0, 2.0, 3.0], [0.5, 0.5, 0.5]],
        };
        assert_eq!(image_error(&r, &r, Metric::Relrmse).unwrap(), 0.0);
        let mut x = r.clone();
        for p in &mut x.pixels {
            for c in p.iter_mut() {
                *c *= 1.1;
            }
        }
        let e = image_error(&x, &r, Metric::Relrmse).unwrap();
        assert!((e - 0.1).abs() < 1e-3, "{e}");
        let b = channel_bias(&x, &r).unwrap();
        assert!(b.iter().all(|v| (v - 0.1).abs() < 1e-6));
        assert!(
            image_error(
                &x,
                &RgbImage {
                    width: 1,
                    height: 1,
                    pixels: vec![[0.0; 3]]
                },
                Metric::Rmse
            )
            .is_err()
        );
    }

    #[test]
    fn the_luminance_metric_ignores_errors_in_a_dim_channel_of_a_bright_pixel() {
        // A green light's red channel is near 0: an absolute error there is huge against
        // the per-channel ε but nothing against the pixel's luminance.
        let r = RgbImage {
            width: 2,
            height: 1,
            pixels: vec![[0.0, 10.0, 0.0], [1.0, 1.0, 1.0]],
        };
        let mut x = r.clone();
        x.pixels[0][0] = 0.1;
        let per_channel = image_error(&x, &r, Metric::Relrmse).unwrap();
        let luminance = image_error(&x, &r, Metric::RelrmseLuminance).unwrap();
        assert!(per_channel > 1.0, "{per_channel}");
        // ΔY = 0.2126 · 0.1 against Y = 7.152, over two pixels.
        let want = ((0.02126f64 / 7.152).powi(2) / 2.0).sqrt();
        assert!(
            (luminance - want).abs() < 1e-3 * want,
            "{luminance} vs {want}"
        );
        // Uniform scaling is the same in both.
        let scaled = RgbImage {
            pixels: r.pixels.iter().map(|p| p.map(|v| v * 1.1)).collect(),
            ..r.clone()
        };
        let e = image_error(&scaled, &r, Metric::RelrmseLuminance).unwrap();
        assert!((e - 0.1).abs() < 1e-3, "{e}");
        let per_pixel = per_pixel_error(&x, &r, Metric::RelrmseLuminance).unwrap();
        assert_eq!(per_pixel[1], 0.0);
    }

    #[test]
    fn error_concentration_finds_the_few_pixels_holding_the_error() {
        let even = vec![0.5f32; 100];
        let shares = error_concentration(&even, &[0.01, 0.1, 1.0]);
        for (share, want) in shares.iter().zip([0.01, 0.1, 1.0]) {
            assert!((share - want).abs() < 1e-12, "{share} vs {want}");
        }
        // One pixel with error 3 among 99 with error 0.1: it holds 9 / (9 + 0.99).
        let mut edge = vec![0.1f32; 100];
        edge[37] = 3.0;
        let shares = error_concentration(&edge, &[0.01]);
        let want = 9.0 / (9.0 + 99.0 * 0.01);
        assert!((shares[0] - want).abs() < 1e-6, "{} vs {want}", shares[0]);
        assert_eq!(error_concentration(&[0.0; 4], &[0.5]), vec![0.0]);
    }
}
