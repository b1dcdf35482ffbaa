//! Preview exposure: the factor that takes the film's linear, physical values to the PNG's
//! display range — chosen from the image (Reinhard et al. 2002: the log-average luminance
//! becomes middle grey) or fixed in stops. The EXR is never scaled.
//!
//! Reinhard, Stark, Shirley, Ferwerda, "Photographic tone reproduction for digital images",
//! SIGGRAPH 2002, eq. 1–2: `L̄ = exp(mean(ln L))`, scaled by `a / L̄` with key `a = 0.18`.
//! Pixels with no light (L ≤ 0, or not finite) are left out of the mean instead of being
//! offset by a small δ as in the paper, so the chosen factor is exactly inversely
//! proportional to the scene's emission: scaling every light by 1000 gives the same PNG.

use super::RgbImage;
use crate::spectral::{CIE_Y_INTEGRAL, LUMINOUS_EFFICACY, luminance_of_rgb};

/// The key: the log-average luminance is shown as this linear value (18 % grey).
pub const KEY: f64 = 0.18;

/// Stops beyond which an exposure is refused (or clamped, when chosen automatically):
/// 2^±64 keeps every scaled value finite.
pub const MAX_STOPS: f64 = 64.0;

/// How the preview is exposed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    /// From the image: key / log-average luminance.
    Auto,
    /// Fixed: multiply by 2^EV.
    Stops(f64),
}

/// The exposure a preview was written with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChosenExposure {
    /// The factor is 2^stops.
    pub stops: f64,
    /// The log-average luminance it was chosen from (film units, ∫Lȳ/∫ȳ), when automatic
    /// and the image has any light.
    pub log_average: Option<f64>,
    pub auto: bool,
}

impl ChosenExposure {
    /// Exposure 1 (0 EV): what a black image gets.
    pub const UNIT: Self = Self {
        stops: 0.0,
        log_average: None,
        auto: false,
    };

    pub fn multiplier(&self) -> f64 {
        self.stops.exp2()
    }

    /// For summary lines: "+13.6 EV (auto: log-average luminance 62.3 cd/m² shown as 18 %
    /// grey)".
    pub fn describe(&self) -> String {
        let how = match (self.auto, self.log_average) {
            (true, Some(l)) => format!(
                "auto: log-average luminance {} cd/m² shown as 18 % grey",
                significant(l * (LUMINOUS_EFFICACY * CIE_Y_INTEGRAL) as f64)
            ),
            (true, None) => "auto: no light in the image".to_string(),
            (false, _) => "--exposure".to_string(),
        };
        format!("{:+.1} EV ({how})", self.stops)
    }
}

/// Three significant digits, without an exponent for everyday magnitudes.
fn significant(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:.2e}")
    } else {
        let decimals = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.decimals$}")
    }
}

/// `exp(mean(ln L))` over the pixels with finite positive luminance; `None` if there are none.
pub fn log_average_luminance(image: &RgbImage) -> Option<f64> {
    let (sum, n) = image
        .pixels
        .iter()
        .map(|&p| luminance_of_rgb(p) as f64)
        .filter(|l| l.is_finite() && *l > 0.0)
        .fold((0.0f64, 0usize), |(s, n), l| (s + l.ln(), n + 1));
    (n > 0).then(|| (sum / n as f64).exp())
}

/// The exposure `exposure` asks for on `image`. Automatic exposure of an image without light
/// is 0 EV (a black image stays black), and is clamped to ±[`MAX_STOPS`].
pub fn choose_exposure(image: &RgbImage, exposure: Exposure) -> ChosenExposure {
    match exposure {
        Exposure::Stops(stops) => ChosenExposure {
            stops: if stops.is_finite() {
                stops.clamp(-MAX_STOPS, MAX_STOPS)
            } else {
                0.0
            },
            log_average: None,
            auto: false,
        },
        Exposure::Auto => match log_average_luminance(image) {
            Some(l) => ChosenExposure {
                stops: (KEY / l).log2().clamp(-MAX_STOPS, MAX_STOPS),
                log_average: Some(l),
                auto: true,
            },
            None => ChosenExposure {
                auto: true,
                ..ChosenExposure::UNIT
            },
        },
    }
}

/// 8-bit sRGB of a linear value already exposed: clamped to [0, 1], NaN and ±∞ black.
#[inline]
pub fn srgb8(v: f64) -> u8 {
    if !v.is_finite() {
        return 0;
    }
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// The preview's pixels: `image` × the exposure's factor, as 8-bit sRGB, row-major RGB.
pub fn exposed_srgb8(image: &RgbImage, exposure: &ChosenExposure) -> Vec<u8> {
    let m = exposure.multiplier();
    let table = Srgb8Table::get();
    let mut bytes = Vec::with_capacity(3 * image.pixels.len());
    for p in &image.pixels {
        bytes.extend(p.map(|c| table.encode(c as f64 * m)));
    }
    bytes
}

/// [`srgb8`] without a `powf` per value (at 4K the preview's 25 M `powf` were half a second
/// of a render's end): `thresholds[k − 1]` is the smallest value that `srgb8` maps to `k` or
/// more, and `bucket_codes` the code at the start of each bucket of values sharing an f64
/// exponent and their top [`BUCKET_MANTISSA_BITS`] mantissa bits. A bucket is narrower than
/// the gap between two thresholds (checked when the table is built), so a value's code is
/// its bucket's, plus one if it is at or past the next threshold: exactly `srgb8`'s.
struct Srgb8Table {
    thresholds: [f64; 255],
    bucket_codes: Vec<u8>,
}

const BUCKET_MANTISSA_BITS: u32 = 7;
/// Values below this are below the first threshold (≈ 1.5e-4) and encode to 0.
const LOWEST_BUCKET: f64 = 1.0 / 16384.0;

impl Srgb8Table {
    fn get() -> &'static Self {
        static TABLE: std::sync::OnceLock<Srgb8Table> = std::sync::OnceLock::new();
        TABLE.get_or_init(Self::build)
    }

    fn build() -> Self {
        let thresholds: [f64; 255] = std::array::from_fn(|i| {
            let k = i as u8 + 1;
            // Bisection over the bit patterns of [0, 1], where they order as the values do.
            let (mut lo, mut hi) = (0u64, 1.0f64.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if srgb8(f64::from_bits(mid)) >= k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            f64::from_bits(lo)
        });
        assert!(
            thresholds[0] >= LOWEST_BUCKET,
            "the first threshold is below the table"
        );
        let buckets = Self::bucket_of(1.0);
        let bucket_codes = (0..buckets)
            .map(|b| {
                let start = f64::from_bits(LOWEST_BUCKET.to_bits() + ((b as u64) << Self::SHIFT));
                let end = f64::from_bits(LOWEST_BUCKET.to_bits() + ((b as u64 + 1) << Self::SHIFT));
                let code = thresholds.partition_point(|&t| t <= start);
                let inside = thresholds.iter().filter(|&&t| t > start && t < end).count();
                assert!(inside <= 1, "bucket {b} holds {inside} thresholds");
                code as u8
            })
            .collect();
        Self {
            thresholds,
            bucket_codes,
        }
    }

    const SHIFT: u32 = 52 - BUCKET_MANTISSA_BITS;

    /// The bucket of `v` in [`LOWEST_BUCKET`, 1].
    #[inline]
    fn bucket_of(v: f64) -> usize {
        ((v.to_bits() - LOWEST_BUCKET.to_bits()) >> Self::SHIFT) as usize
    }

    #[inline]
    fn encode(&self, v: f64) -> u8 {
        if !(v >= self.thresholds[0]) || !v.is_finite() {
            // Below the first threshold, negative, NaN or ±∞.
            return 0;
        }
        if v >= 1.0 {
            return 255;
        }
        let code = self.bucket_codes[Self::bucket_of(v)];
        code + u8::from(code < 255 && v >= self.thresholds[code as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::Rng;

    #[test]
    fn table_encoding_gives_the_same_bytes_as_the_formula() {
        let table = Srgb8Table::build();
        let mut rng = Rng::keyed(&[23]);
        let mut values: Vec<f64> = vec![
            0.0,
            -0.0,
            -1.0,
            1.0,
            2.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &t in &table.thresholds {
            let bits = t.to_bits();
            values.extend([t, f64::from_bits(bits - 1), f64::from_bits(bits + 1)]);
        }
        for _ in 0..200_000 {
            let u = rng.next_f32() as f64;
            values.extend([u, u * u * u * u, 1e-6 * u]);
        }
        for v in values {
            assert_eq!(table.encode(v), srgb8(v), "{v:e}");
        }
    }

    /// A dim, high-dynamic-range image: a floor near 1e-3, a few LEDs 10⁴ times brighter,
    /// some black pixels.
    fn booth_like(scale: f32) -> RgbImage {
        let mut rng = Rng::keyed(&[19]);
        let pixels = (0..64 * 48)
            .map(|i| {
                let base = if i % 97 == 0 {
                    0.0
                } else if i % 211 == 0 {
                    20.0
                } else {
                    1e-3 * (0.2 + 3.0 * rng.next_f32())
                };
                [base * 1.1, base, base * 0.7 * rng.next_f32()].map(|c| c * scale)
            })
            .collect();
        RgbImage {
            width: 64,
            height: 48,
            pixels,
        }
    }

    #[test]
    fn auto_exposure_is_invariant_to_scaling_the_emission() {
        for scale in [1e-3f32, 1e3, 1e6] {
            let (a, b) = (booth_like(1.0), booth_like(scale));
            let (ea, eb) = (
                choose_exposure(&a, Exposure::Auto),
                choose_exposure(&b, Exposure::Auto),
            );
            let expected = -(scale as f64).log2();
            assert!(
                (eb.stops - ea.stops - expected).abs() < 1e-5,
                "scale {scale}: {ea:?} vs {eb:?}"
            );
            let (pa, pb) = (exposed_srgb8(&a, &ea), exposed_srgb8(&b, &eb));
            let worst = pa
                .iter()
                .zip(&pb)
                .map(|(&x, &y)| x.abs_diff(y))
                .max()
                .unwrap();
            assert!(worst <= 1, "scale {scale}: bytes differ by up to {worst}");
            // The test means something: the unexposed previews differ wildly.
            let fixed = ChosenExposure::UNIT;
            assert_ne!(exposed_srgb8(&a, &fixed), exposed_srgb8(&b, &fixed));
        }
    }

    #[test]
    fn auto_exposure_puts_the_log_average_at_middle_grey() {
        let image = booth_like(1.0);
        let chosen = choose_exposure(&image, Exposure::Auto);
        let l = log_average_luminance(&image).unwrap();
        assert!((l * chosen.multiplier() - KEY).abs() < 1e-9);
        assert!(chosen.auto && chosen.stops > 5.0, "{chosen:?}");
        // Mean 8-bit value of the exposed dim image lies mid-range, not near black.
        let bytes = exposed_srgb8(&image, &chosen);
        let mean = bytes.iter().map(|&b| b as f64).sum::<f64>() / bytes.len() as f64;
        assert!((60.0..180.0).contains(&mean), "mean {mean}");
    }

    #[test]
    fn a_black_image_gives_exposure_one_and_a_black_preview_without_nan() {
        let black = RgbImage {
            width: 8,
            height: 4,
            pixels: vec![[0.0; 3]; 32],
        };
        let chosen = choose_exposure(&black, Exposure::Auto);
        assert_eq!(chosen.stops, 0.0);
        assert_eq!(chosen.multiplier(), 1.0);
        assert!(
            chosen.describe().contains("no light"),
            "{}",
            chosen.describe()
        );
        assert!(exposed_srgb8(&black, &chosen).iter().all(|&b| b == 0));
        // NaN, infinite and negative pixels neither choose the exposure nor turn into NaN.
        let odd = RgbImage {
            width: 4,
            height: 1,
            pixels: vec![[f32::NAN; 3], [f32::INFINITY; 3], [-1.0; 3], [0.0; 3]],
        };
        let chosen = choose_exposure(&odd, Exposure::Auto);
        assert_eq!(chosen.stops, 0.0);
        assert_eq!(
            exposed_srgb8(&odd, &chosen),
            vec![0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn fixed_exposure_multiplies_by_two_to_the_stops() {
        let image = RgbImage {
            width: 1,
            height: 1,
            pixels: vec![[0.125, 0.25, 1.0]],
        };
        let chosen = choose_exposure(&image, Exposure::Stops(2.0));
        assert_eq!(chosen.multiplier(), 4.0);
        assert_eq!(exposed_srgb8(&image, &chosen), vec![srgb8(0.5), 255, 255]);
        assert_eq!(chosen.describe(), "+2.0 EV (--exposure)");
        assert_eq!(
            choose_exposure(&image, Exposure::Stops(f64::NAN)).stops,
            0.0
        );
        assert_eq!(
            choose_exposure(&image, Exposure::Stops(1e9)).stops,
            MAX_STOPS
        );
    }
}
