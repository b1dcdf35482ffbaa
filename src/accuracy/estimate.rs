//! The error a render carries, estimated from its own film: the noise from the spread of
//! independent estimates, and the radius bias of the gathered part from how the gathered
//! luminance changes when the radius shrinks.
//!
//! Per pixel and channel the expected squared error of the mean is `σ²/n + b²`. `σ²` is the
//! sample variance of the pixel's `n` estimates. Successive estimates are not independent,
//! though: a phase's wavelengths are shared by every pixel and follow a golden-ratio sequence,
//! and a pixel's Sobol points are stratified against each other, so the colour and sampling
//! errors of the mean cancel faster than the spread says (it overstated the Cornell box's
//! error by 1.45–1.57×). The image's noise is therefore the figure of the difference of each
//! pixel's two halves (its odd- and even-numbered estimates, independent by construction:
//! paired wavelengths, two scrambles), summed over the image's green channel
//! ([`FilmData::half_difference_variance_g`]); this refines the spread-only estimate of
//! DESIGN.md §4. One pixel's halves are a single degree of freedom, so they set the image's
//! level, and the pooled per-pixel spread (below) how it divides over pixels and channels; the
//! per-pixel layer is the pooled spread scaled by the image's Σ halves / Σ spread, which keeps
//! the pooling's safety for single pixels (so its RMS sits a few per cent above the image's
//! figure). For the bias, each imphoton phase records a sample of its radius bias: κ times
//! δ = Y(gathered at r) − Y(gathered at r/√2), κ = `1 / (1 − 2^(−p/2))` for a bias growing as
//! rᵖ, with p chosen by the integrator from the scene (`integrator::radius_bias_per_delta`: 2
//! for smooth gathered light, κ = 2; 1 where caustics make edges, κ ≈ 3.41; DESIGN.md §4 takes
//! 3.41 everywhere, which overstated the Cornell box's bias about twofold). The luminance bias
//! is spread over the channels in proportion to the pixel's colour, and its square is
//! corrected for the noise of the samples themselves (`E[b̄²] = B² + var(b)/n`).
//!
//! The image error is the relative RMS error over every pixel and channel, with the same
//! ε = (0.01 · mean)² floor as [`super::Metric::Relrmse`], so an estimate can be compared with
//! the true error against a reference directly. [`ErrorMetric::Luminance`] estimates the
//! luminance's relative error instead ([`super::Metric::RelrmseLuminance`]) by the same
//! arithmetic on the film's luminance form ([`FilmView`]: the luminance's own sums, squares
//! and halves in every channel); DESIGN.md §4 knows only the per-channel figure, which a few
//! bright pixels with a colour channel near zero (narrow-band LEDs seen directly) decide: their
//! channel's absolute error against ε made the light-guide booth's estimate jump tenfold
//! between merges. Pixels that no light reached (mean and spread
//! zero) count with zero error and stay in the mean, as the metric counts them; an image
//! that is black everywhere has no relative error ([`ErrorEstimate::black`]), and one with a
//! pixel of fewer than 2 estimates has no estimate yet: [`ErrorEstimate::describe`] says so
//! instead of printing NaN or ∞. The true value a pixel's error is relative to
//! is unknown; it is taken as the smaller of the pixel's own mean and its 3×3 neighbourhood's
//! mean. A rare large estimate (early on, a caustic seen through glass) inflates a pixel's
//! mean together with its error, and judging that error against the inflated mean would hide
//! it; the neighbourhood says what the pixel should be. Elsewhere the two agree, except at
//! the bright side of an edge, where the estimate errs on the safe side.

use crate::film::{FilmData, FilmView, RgbImage};
use crate::spectral::luminance_of_rgb;

/// The estimated error of a render.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ErrorEstimate {
    /// Relative RMS error of the image (the relRMSE a reference would measure).
    pub relative: f64,
    /// Its noise part alone.
    pub relative_noise: f64,
    /// Its radius-bias part alone.
    pub relative_bias: f64,
    /// Fewest estimates of any pixel (error estimates need at least 2).
    pub min_count: f64,
    /// Relative standard deviation of the squared noise part (`relative_noise²`), from how
    /// the halves' figure varies over blocks of the image; not finite where it is unknown.
    pub noise_uncertainty: f64,
    /// No pixel has received any light: a relative error means nothing.
    pub black: bool,
}

impl ErrorEstimate {
    /// The relative error, where one exists: every pixel has 2 estimates or more and some
    /// pixel is not black.
    pub fn value(&self) -> Option<f64> {
        (self.min_count >= 2.0 && !self.black && self.relative.is_finite()).then_some(self.relative)
    }

    /// The estimate for a summary line: `estimated error 2.31%`, or why there is none.
    pub fn describe(&self) -> String {
        match self.value() {
            Some(e) => format!("estimated error {:.2}%", 100.0 * e),
            None if self.black && self.min_count >= 2.0 => {
                "no error estimate: the image is black (no pixel received light)".to_string()
            }
            None => format!(
                "no error estimate yet (it needs 2 estimates per pixel; the fewest is {})",
                if self.min_count.is_finite() {
                    self.min_count
                } else {
                    0.0
                }
            ),
        }
    }
}

/// Whether a render's estimates can include rare, very bright samples (caustics: light that
/// a camera path finds through glass only by chance, a merge that lands where few do). Where
/// they can, a pixel that has not met one yet looks less noisy than it is, and the image's
/// noise keeps the pooling's safety (each pixel's noise raised to its neighbourhood's, its
/// value judged against the smaller of its own mean and its neighbourhood's); where they
/// cannot, the halves' figure alone is the image's noise. The workers' effects analysis
/// decides (`SnapshotMeta::SMOOTH_LIGHT`); `Possible` where nothing says. Measured
/// (2026-12-18, AMD EPYC, 2 vCPUs): on the Cornell box the pooled figure overstated the error by
/// 5–10 % and `--target-error 0.05` stopped at 1.29–1.44× the ideal time, with the halves alone
/// at 1.14–1.34×; on the glass-sphere caustic (48², three seeds) the halves alone stopped one
/// render of three at a true error of 5.22 %, the pooled figure none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RareEvents {
    #[default]
    Possible,
    Absent,
}

/// The ε of the relative error: (1 % of the image mean)², and never 0, so that a pixel whose
/// mean and noise are both zero (one that no light reached) counts with zero error, as in
/// [`super::Metric::Relrmse`], instead of 0/0.
pub(crate) fn relative_epsilon(image_mean: f64) -> f64 {
    (0.01 * image_mean).powi(2).max(f64::MIN_POSITIVE)
}

/// Expected squared error of pixel `index`'s mean, per channel: (noise, squared bias). The
/// squared bias is `b̄² − var(b)/n` of the radius-bias samples b: unbiased, so it can be negative in a single pixel;
/// sums over many pixels are meaningful, and [`pixel_squared_error`] clamps for display.
#[inline]
fn pixel_error_terms(data: &FilmView, index: usize) -> ([f64; 3], [f64; 3]) {
    let n = data.count(index);
    if n < 2.0 {
        return ([f64::INFINITY; 3], [0.0; 3]);
    }
    let var = data.estimate_variance(index);
    let mean = data.mean(index);
    let (bias_y, bias_var) = data.radius_bias(index);
    let y = luminance_of_rgb(mean) as f64;
    let bias_y2 = bias_y * bias_y - bias_var / n;
    let noise = [0, 1, 2].map(|c| var[c] / n);
    let bias = [0, 1, 2].map(|c| {
        if y > 0.0 {
            let share = (mean[c] as f64 / y).max(0.0);
            bias_y2 * share * share
        } else {
            bias_y2
        }
    });
    (noise, bias)
}

/// Expected squared error of pixel `index`'s mean, per channel: (noise, squared bias), the
/// bias term clamped at zero (a single pixel's unbiased estimate can be negative).
#[inline]
pub fn pixel_squared_error(data: &FilmView, index: usize) -> ([f64; 3], [f64; 3]) {
    let (noise, bias) = pixel_error_terms(data, index);
    (noise, bias.map(|b| b.max(0.0)))
}

/// Per channel, the smaller of pixel `index`'s mean and the mean over its 3×3 neighbourhood:
/// the value its relative error is judged against.
fn reference_value(data: &FilmView, index: usize) -> [f32; 3] {
    neighbourhood_min(data, index, |j| data.mean(j))
}

/// Per channel, the smaller of `mean(index)` and the mean of `mean` over the pixel's 3×3
/// neighbourhood.
#[inline]
fn neighbourhood_min(data: &FilmView, index: usize, mean: impl Fn(usize) -> [f32; 3]) -> [f32; 3] {
    let (w, h) = (data.width() as i64, data.height() as i64);
    let mut sum = [0.0f32; 3];
    let mut n = 0.0f32;
    for_neighbours(index as i64 % w, index as i64 / w, w, h, |j| {
        let m = mean(j);
        for c in 0..3 {
            sum[c] += m[c];
        }
        n += 1.0;
    });
    let own = mean(index);
    [0, 1, 2].map(|c| own[c].min(sum[c] / n))
}

/// Per channel, the larger of `relative(index)` and the mean of `relative` over the finite
/// values of the pixel's 3×3 neighbourhood.
#[inline]
fn neighbourhood_max(
    data: &FilmView,
    index: usize,
    relative: impl Fn(usize) -> [f64; 3],
) -> [f64; 3] {
    let (w, h) = (data.width() as i64, data.height() as i64);
    let own = relative(index);
    let mut sum = [0.0f64; 3];
    let mut n = 0.0f64;
    for_neighbours(index as i64 % w, index as i64 / w, w, h, |j| {
        let r = relative(j);
        if r.iter().all(|v| v.is_finite()) {
            for c in 0..3 {
                sum[c] += r[c];
            }
            n += 1.0;
        }
    });
    if n == 0.0 {
        return own;
    }
    [0, 1, 2].map(|c| own[c].max(sum[c] / n))
}

/// Squared relative noise of pixel `index` per channel: variance of its mean over the square
/// of its reference value (plus ε).
fn relative_noise(data: &FilmView, index: usize, eps: f64) -> [f64; 3] {
    let (noise, _) = pixel_error_terms(data, index);
    let m = reference_value(data, index);
    [0, 1, 2].map(|c| noise[c] / ((m[c] as f64).powi(2) + eps))
}

/// [`relative_noise`], raised to the mean over the 3×3 neighbourhood where that is larger.
/// Where rare large estimates occur (caustics through glass), a pixel that has not met one
/// yet has a small sample variance but is as uncertain as its neighbours that have: its true
/// value includes the rare events it is still missing. Relative noise, unlike variance, can
/// be pooled across pixels of very different brightness.
fn pooled_relative_noise(data: &FilmView, index: usize, eps: f64) -> [f64; 3] {
    neighbourhood_max(data, index, |j| relative_noise(data, j, eps))
}

/// Rows a band of the full-image error pass covers. Each band recomputes its halo of relative
/// noise (a row each side: the pooled noise reads the neighbours' relative noise; the means
/// they read are computed once, as the image the render writes anyway), about 3 % extra at
/// 64 rows, and keeps its scratch in cache: the image-sized fields it replaces cost 60 B per
/// pixel (half a gigabyte at 4K) and most of the 1.8 s a 4K render's end took to estimate its
/// error.
const BAND_ROWS: usize = 64;

/// What an image's error estimate is made of: the mean over pixels and channels (which sets ε),
/// the fewest estimates of a pixel, the sums of squared relative noise and bias terms, and
/// the green channel's squared relative noise over the pixels that have a noise estimate, once
/// from the spread of the estimates and once from the difference of their halves (the halves
/// set the noise sum's level, [`ImageSums::image_noise_factor`], and calibrate the per-pixel
/// layer, [`ImageSums::stratification_factor`]).
#[derive(Default)]
struct ImageSums {
    mean_all: f64,
    min_count: f64,
    noise: f64,
    bias: f64,
    /// The green part of `noise`, and the halves' green figure, both against the
    /// neighbourhood-min reference value ([`reference_value`]).
    green_pooled: f64,
    green_halves_pooled: f64,
    green_spread: f64,
    green_halves: f64,
    /// Σ over [`UNCERTAINTY_BLOCK`]² blocks of the square of each block's halves' figure.
    green_halves_block_squares: f64,
}

/// Edge in pixels of the blocks over which the halves' figure is summed for its uncertainty:
/// wider than a gather disc at the default radius (whose merges make neighbours' noise
/// alike), so that blocks are nearly independent of each other.
const UNCERTAINTY_BLOCK: usize = 8;

/// [`ImageSums`] over every pixel, from bands of `band_rows` rows spread over the cores; with
/// `layer`, each pixel's estimated relative error is written there too. Per pixel the
/// arithmetic is that of [`reference_value`], [`pooled_relative_noise`] (scaled by
/// [`ImageSums::stratification_factor`] in the layer) and [`pixel_error_terms`]; only the
/// order in which the sums are added differs.
fn image_error_sums(
    data: &FilmView,
    band_rows: usize,
    layer: Option<&mut [f32]>,
) -> (ImageSums, Vec<[f32; 3]>) {
    let (w, h) = (data.width() as usize, data.height() as usize);
    let band_rows = band_rows.max(1);
    let bands = h.div_ceil(band_rows);
    let rows_of = |band: usize| band * band_rows..((band + 1) * band_rows).min(h);
    // First pass: every pixel's mean (kept: the bands' halos read them, and they are the
    // image a render writes), the image mean (which sets ε), the fewest estimates, and the
    // green noise from spread and halves that calibrates the rest (read from the same
    // accumulators, so the layer below can be calibrated too).
    let calibration_eps = calibration_epsilon(data);
    let mut means = vec![[0.0f32; 3]; w * h];
    let firsts = {
        let mut pieces: Vec<&mut [[f32; 3]]> = means.chunks_mut(band_rows * w.max(1)).collect();
        over_band_slices(&mut pieces, |band, piece| {
            let (mut sum, mut fewest) = (0.0f64, f64::INFINITY);
            let rows = rows_of(band);
            let first = rows.start * w;
            let mut green = GreenSums::for_rows(rows, w);
            for (k, out) in piece.iter_mut().enumerate() {
                let m = data.mean(first + k);
                *out = m;
                sum += (m[0] + m[1] + m[2]) as f64;
                fewest = fewest.min(data.count(first + k));
                green.add_green(data, first + k, m[1], calibration_eps, w);
            }
            (sum, fewest, green)
        })
    };
    let mean_all = firsts.iter().map(|f| f.0).sum::<f64>() / (3 * w * h) as f64;
    let min_count = firsts.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
    let eps = relative_epsilon(mean_all);
    let mean_at = |j: usize| means[j];
    let mut image = ImageSums {
        mean_all,
        min_count,
        ..ImageSums::default()
    };
    // Blocks a band boundary cuts are put together before they are squared.
    let mut blocks = vec![0.0f64; w.div_ceil(UNCERTAINTY_BLOCK) * h.div_ceil(UNCERTAINTY_BLOCK)];
    for (_, _, green) in &firsts {
        image.green_spread += green.spread;
        image.green_halves += green.halves;
        green.add_blocks_into(&mut blocks);
    }
    image.green_halves_block_squares = blocks.iter().map(|b| b * b).sum();
    let factor = image.stratification_factor();

    let band_sums = |band: usize, mut out: Option<&mut [f32]>| {
        let rows = rows_of(band);
        // A band where no pixel has 2 estimates yet (most of a large render's first phases)
        // is infinite throughout: its halo and fields would not be read.
        if (rows.start * w..rows.end * w).all(|i| data.count(i) < 2.0) {
            if let Some(out) = out.as_deref_mut() {
                out[..rows.len() * w].fill(f32::INFINITY);
            }
            return BandSums {
                noise: f64::INFINITY,
                green_pooled: f64::INFINITY,
                green_halves_pooled: 0.0,
                bias: 0.0,
            };
        }
        let field_rows = rows.start.saturating_sub(1)..(rows.end + 1).min(h);
        // Per pixel of the field rows: reference value, relative noise, squared bias.
        let field: Vec<([f32; 3], [f64; 3], [f64; 3])> = (field_rows.start * w..field_rows.end * w)
            .map(|i| {
                if data.count(i) < 2.0 {
                    // No noise estimate: its relative noise is infinite (its neighbours'
                    // pooling skips it), its bias term 0, and its reference value is never
                    // read (below, such a pixel is inf without it). Early in a large render
                    // most pixels are like this, and skipping their arithmetic is most of
                    // the pass.
                    return ([0.0; 3], [f64::INFINITY; 3], [0.0; 3]);
                }
                let m = neighbourhood_min(data, i, mean_at);
                let (noise, bias) = pixel_error_terms(data, i);
                let relative = [0, 1, 2].map(|c| noise[c] / ((m[c] as f64).powi(2) + eps));
                (m, relative, bias)
            })
            .collect();
        let field_at = |j: usize| &field[j - field_rows.start * w];
        let mut sums = BandSums::default();
        for i in rows.start * w..rows.end * w {
            if data.count(i) < 2.0 {
                sums.noise = f64::INFINITY;
                sums.green_pooled = f64::INFINITY;
                if let Some(out) = out.as_deref_mut() {
                    out[i - rows.start * w] = f32::INFINITY;
                }
                continue;
            }
            let noise = neighbourhood_max(data, i, |j| field_at(j).1);
            let (m, _, bias) = *field_at(i);
            sums.green_pooled += noise[1];
            sums.green_halves_pooled += halves_against(data, i, m[1], eps);
            let mut pixel = 0.0f64;
            for c in 0..3 {
                let denom = (m[c] as f64).powi(2) + eps;
                sums.noise += noise[c];
                // The image's sum keeps negative squared-bias terms (their noise cancels);
                // one pixel's error cannot be below its noise.
                sums.bias += bias[c] / denom;
                pixel += factor * noise[c] + bias[c].max(0.0) / denom;
            }
            if let Some(out) = out.as_deref_mut() {
                out[i - rows.start * w] = (pixel / 3.0).sqrt() as f32;
            }
        }
        sums
    };
    let sums = match layer {
        Some(layer) => {
            let mut pieces: Vec<&mut [f32]> = layer.chunks_mut(band_rows * w).collect();
            over_band_slices(&mut pieces, |band, piece| band_sums(band, Some(*piece)))
        }
        None => over_bands(bands, |band| band_sums(band, None)),
    };
    for band in &sums {
        image.noise += band.noise;
        image.green_pooled += band.green_pooled;
        image.green_halves_pooled += band.green_halves_pooled;
        image.bias += band.bias;
    }
    (image, means)
}

/// One band's share of [`ImageSums`]'s noise and bias sums.
#[derive(Default)]
struct BandSums {
    noise: f64,
    green_pooled: f64,
    green_halves_pooled: f64,
    bias: f64,
}

/// Pixel `index`'s halves' green figure relative to `green`² + `eps` (0 with fewer than two
/// estimates).
#[inline]
fn halves_against(data: &FilmView, index: usize, green: f32, eps: f64) -> f64 {
    data.half_difference_variance_g(index)
        .map_or(0.0, |h| h / ((green as f64).powi(2) + eps))
}

/// Some rows' share of [`ImageSums`]'s green sums, with the halves' figure per
/// [`UNCERTAINTY_BLOCK`]² block (the blocks from row `first_block_row` of blocks on).
#[derive(Default)]
struct GreenSums {
    spread: f64,
    halves: f64,
    first_block_row: usize,
    blocks_wide: usize,
    blocks: Vec<f64>,
}

impl GreenSums {
    /// Sums for image rows `rows` of an image `width` pixels wide.
    fn for_rows(rows: std::ops::Range<usize>, width: usize) -> Self {
        let first_block_row = rows.start / UNCERTAINTY_BLOCK;
        let block_rows = rows.end.div_ceil(UNCERTAINTY_BLOCK) - first_block_row;
        let blocks_wide = width.div_ceil(UNCERTAINTY_BLOCK);
        Self {
            first_block_row,
            blocks_wide,
            blocks: vec![0.0; block_rows * blocks_wide],
            ..Self::default()
        }
    }

    /// Adds pixel `index`'s squared relative green noise, from the spread of its estimates and
    /// from their halves, each relative to its green mean `green` squared plus `eps` (nothing
    /// with fewer than 2 estimates).
    #[inline]
    fn add_green(&mut self, data: &FilmView, index: usize, green: f32, eps: f64, width: usize) {
        let Some(halves) = data.half_difference_variance_g(index) else {
            return;
        };
        let denom = (green as f64).powi(2) + eps;
        let halves = halves / denom;
        self.spread += data.green_variance_of_mean(index) / denom;
        self.halves += halves;
        let (x, y) = (index % width, index / width);
        let row = y / UNCERTAINTY_BLOCK - self.first_block_row;
        self.blocks[row * self.blocks_wide + x / UNCERTAINTY_BLOCK] += halves;
    }

    /// Adds this band's blocks into the image's.
    fn add_blocks_into(&self, image: &mut [f64]) {
        let start = self.first_block_row * self.blocks_wide;
        for (out, b) in image[start..].iter_mut().zip(&self.blocks) {
            *out += b;
        }
    }
}

impl ImageSums {
    /// How much of the estimates' spread is noise of the mean, measured on the green channel
    /// over the image: the halves' squared difference against the spread. Successive phases
    /// sample wavelengths from a golden-ratio sequence, so their colour errors cancel much
    /// faster than independent noise, and the spread alone overstated the error by 1.4–1.5×
    /// on the Cornell box (path tracing and imphoton alike). One pixel's halves are a single
    /// degree of freedom, so the factor is taken over the image, not per pixel; the pooled
    /// per-pixel noise (with its safety for rare events) is scaled by it, in the image's sum
    /// and in the per-pixel layer. 1 where no pixel has a spread yet.
    fn stratification_factor(&self) -> f64 {
        if self.green_spread > 0.0 && self.green_halves.is_finite() {
            self.green_halves / self.green_spread
        } else {
            1.0
        }
    }

    /// The factor that makes the image's noise sum the halves' figure: Σ halves over the
    /// pooled green noise, both against the same reference value (the smaller of the pixel's
    /// own mean and its neighbourhood's), so the pooling (a pixel's noise raised to its
    /// neighbourhood's where that is larger) shapes only how the noise is spread over pixels
    /// and channels, not how much there is. Each pixel's halves estimate its mean's variance
    /// without bias, rare events included once they have happened, so their sum is the
    /// image's noise; the pooling is a per-pixel safety, and summed over the image it
    /// overstated the error by 5–10 % (Cornell box 256², 40 s: the noise part alone 1.04× the
    /// whole true error), which a stop within 1.3× of the ideal time cannot afford. Against
    /// each pixel's own mean the halves fell 5 % short of the path tracer's noise instead (a
    /// bright sample raises the mean it is judged against). The per-pixel layer keeps the
    /// pooling ([`Self::stratification_factor`]). That factor where there is no pooled figure
    /// yet.
    fn image_noise_factor(&self) -> f64 {
        if self.green_pooled > 0.0
            && self.green_pooled.is_finite()
            && self.green_halves_pooled.is_finite()
        {
            self.green_halves_pooled / self.green_pooled
        } else {
            self.stratification_factor()
        }
    }

    /// The factor the pooled noise sum is scaled by: [`Self::image_noise_factor`] where the
    /// scene has no rare events, else [`Self::stratification_factor`], which keeps the
    /// pooling's safety in the image's figure too.
    fn noise_factor(&self, rare: RareEvents) -> f64 {
        match rare {
            RareEvents::Absent => self.image_noise_factor(),
            RareEvents::Possible => self.stratification_factor(),
        }
    }

    fn estimate(&self, pixels: usize, rare: RareEvents) -> ErrorEstimate {
        let n = (3 * pixels) as f64;
        let bias = self.bias.max(0.0);
        let noise = self.noise * self.noise_factor(rare);
        // A block's figure is a sum of χ²₁ terms; were they one term, its variance would be
        // 2/3 of its expected square: an upper bound, as the pixels of a block are alike.
        let noise_uncertainty =
            (2.0 / 3.0 * self.green_halves_block_squares).sqrt() / self.green_halves;
        ErrorEstimate {
            noise_uncertainty: if noise_uncertainty.is_finite() {
                noise_uncertainty
            } else {
                f64::INFINITY
            },
            relative: ((noise + bias) / n).sqrt(),
            relative_noise: (noise / n).sqrt(),
            relative_bias: (bias / n).sqrt(),
            min_count: self.min_count,
            black: self.mean_all == 0.0,
        }
    }
}

/// The ε the full-image pass's halves' calibration weighs pixels with: [`relative_epsilon`]
/// of the image mean over at most 65 536 pixels at an even stride (exact for smaller images),
/// so that the pass which reads the means can calibrate at once. (A sampled estimate has its
/// own sample's ε before its second loop and uses that.)
fn calibration_epsilon(data: &FilmView) -> f64 {
    let stride = data.pixel_count().div_ceil(1 << 16).max(1);
    let (mut sum, mut pixels) = (0.0f64, 0usize);
    for i in (0..data.pixel_count()).step_by(stride) {
        let m = data.mean(i);
        sum += (m[0] + m[1] + m[2]) as f64;
        pixels += 1;
    }
    relative_epsilon(sum / (3 * pixels.max(1)) as f64)
}

/// Cores a pass over the image uses.
fn pass_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `f(band)` for every band, in order, the bands split into contiguous runs over the cores.
fn over_bands<T: Send>(bands: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    over_band_slices(&mut vec![(); bands], |band, ()| f(band))
}

/// `f(k, &mut pieces[k])` for every band `k`, in order, the bands split into contiguous runs
/// over the cores.
fn over_band_slices<P: Send, T: Send>(
    pieces: &mut [P],
    f: impl Fn(usize, &mut P) -> T + Sync,
) -> Vec<T> {
    let bands = pieces.len();
    let run = bands.div_ceil(pass_threads()).max(1);
    if run >= bands {
        return pieces
            .iter_mut()
            .enumerate()
            .map(|(k, p)| f(k, p))
            .collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let parts: Vec<_> = pieces
            .chunks_mut(run)
            .enumerate()
            .map(|(k, chunk)| {
                scope.spawn(move || {
                    chunk
                        .iter_mut()
                        .enumerate()
                        .map(|(j, piece)| f(k * run + j, piece))
                        .collect::<Vec<T>>()
                })
            })
            .collect();
        parts
            .into_iter()
            .flat_map(|p| p.join().expect("an image band panicked"))
            .collect()
    })
}

/// Calls `f` with the index of every pixel of the 3×3 neighbourhood of (x, y) inside the
/// image, row by row.
#[inline]
fn for_neighbours(x: i64, y: i64, width: i64, height: i64, mut f: impl FnMut(usize)) {
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && nx < width && ny < height {
                f((ny * width + nx) as usize);
            }
        }
    }
}

/// Which relative error a render's estimate, its halting target and its log are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ErrorMetric {
    /// Over every pixel and each of R, G and B ([`super::Metric::Relrmse`], the Cornell
    /// reference's metric).
    #[default]
    Rgb,
    /// Of the luminance alone ([`super::Metric::RelrmseLuminance`]): for scenes whose bright
    /// pixels are saturated colours (narrow-band LEDs seen directly), where a channel near
    /// zero makes the per-channel figure the absolute error of a few pixels against ε.
    Luminance,
}

impl ErrorMetric {
    /// The film in the form this metric's estimates read.
    pub fn view(self, data: &FilmData) -> FilmView<'_> {
        match self {
            Self::Rgb => data.colour(),
            Self::Luminance => data.luminance(),
        }
    }

    /// The metric a reference measures this error with.
    pub fn true_metric(self) -> super::Metric {
        match self {
            Self::Rgb => super::Metric::Relrmse,
            Self::Luminance => super::Metric::RelrmseLuminance,
        }
    }
}

/// The image's estimated relative RMS error, split into noise and bias. The squared-bias
/// terms are summed unclamped, so their noise cancels over the image instead of piling up.
pub fn estimate_error(data: &FilmData) -> ErrorEstimate {
    estimate_error_with(data, RareEvents::Possible)
}

/// [`estimate_error`] for a render whose estimates can or cannot include rare events.
pub fn estimate_error_with(data: &FilmData, rare: RareEvents) -> ErrorEstimate {
    estimate_error_sampled(data, usize::MAX, rare, ErrorMetric::Rgb)
}

/// [`estimate_error`] in `metric` over at most about `max_pixels` pixels, taken at an even
/// stride (for frequent progress reports on large images; the mean is unbiased for the full
/// one).
pub fn estimate_error_sampled(
    data: &FilmData,
    max_pixels: usize,
    rare: RareEvents,
    metric: ErrorMetric,
) -> ErrorEstimate {
    let stride = data.pixel_count().div_ceil(max_pixels.max(1)).max(1);
    // Over every pixel, the precomputed field is about ten times cheaper; over a sparse
    // sample, computing the few pixels needed on demand is cheaper than the whole field.
    estimate_error_strided(&metric.view(data), stride, stride == 1, rare)
}

fn estimate_error_strided(
    data: &FilmView,
    stride: usize,
    precompute: bool,
    rare: RareEvents,
) -> ErrorEstimate {
    let all = data.pixel_count();
    let pixels = all.div_ceil(stride);
    if pixels == 0 {
        return ErrorEstimate::default();
    }
    if stride == 1 && precompute {
        return image_error_sums(data, BAND_ROWS, None)
            .0
            .estimate(all, rare);
    }
    let mut sums = ImageSums {
        min_count: f64::INFINITY,
        ..ImageSums::default()
    };
    let width = data.width() as usize;
    let mut green = GreenSums::for_rows(0..data.height() as usize, width);
    for i in (0..all).step_by(stride) {
        let m = data.mean(i);
        sums.mean_all += (m[0] + m[1] + m[2]) as f64;
        sums.min_count = sums.min_count.min(data.count(i));
    }
    sums.mean_all /= (3 * pixels) as f64;
    let eps = relative_epsilon(sums.mean_all);
    for i in (0..all).step_by(stride) {
        let (_, bias) = pixel_error_terms(data, i);
        let noise = pooled_relative_noise(data, i, eps);
        let m = reference_value(data, i);
        green.add_green(data, i, data.mean(i)[1], eps, width);
        sums.green_pooled += noise[1];
        sums.green_halves_pooled += halves_against(data, i, m[1], eps);
        for c in 0..3 {
            let denom = (m[c] as f64).powi(2) + eps;
            sums.noise += noise[c];
            sums.bias += bias[c] / denom;
        }
    }
    sums.green_spread = green.spread;
    sums.green_halves = green.halves;
    sums.green_halves_block_squares = green.blocks.iter().map(|b| b * b).sum();
    sums.estimate(pixels, rare)
}

/// Per-pixel estimated relative error (RMS over the three channels), for an EXR layer.
pub fn per_pixel_estimated_error(data: &FilmData) -> Vec<f32> {
    final_figures(data, RareEvents::Possible, ErrorMetric::Rgb).layer
}

/// A render's final figures from one pass over the film: the image, its estimated error
/// over every pixel and the per-pixel error layer.
#[derive(Clone, Debug)]
pub struct FinalFigures {
    pub estimate: ErrorEstimate,
    /// [`per_pixel_estimated_error`], for the EXR's error layer.
    pub layer: Vec<f32>,
    /// [`FilmData::to_image`].
    pub image: RgbImage,
}

/// [`estimate_error`] over every pixel, [`per_pixel_estimated_error`] and the image, from one
/// noise field and one computation of the means: each alone costs a few tenths of a second
/// at 4K, at the end of every render. The estimate and the layer are in `metric`; the image
/// is the colour image whichever it is.
pub fn final_figures(data: &FilmData, rare: RareEvents, metric: ErrorMetric) -> FinalFigures {
    let pixels = data.pixel_count();
    if pixels == 0 {
        return FinalFigures {
            estimate: ErrorEstimate::default(),
            layer: Vec::new(),
            image: data.to_image(),
        };
    }
    let view = metric.view(data);
    let mut layer = vec![0.0f32; pixels];
    let (sums, means) = image_error_sums(&view, BAND_ROWS, Some(&mut layer));
    FinalFigures {
        estimate: sums.estimate(pixels, rare),
        layer,
        image: if view.is_luminance() {
            data.to_image()
        } else {
            RgbImage {
                width: data.width,
                height: data.height,
                pixels: means,
            }
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_combined_final_figures_equal_the_separate_ones() {
        // The large film is split into bands over the cores.
        for (width, height, seed, sparse) in
            [(37, 23, 3, false), (37, 23, 4, true), (400, 400, 5, true)]
        {
            let film = random_film(width, height, seed, sparse);
            let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-12 * b.abs();
            for metric in [ErrorMetric::Rgb, ErrorMetric::Luminance] {
                for rare in [RareEvents::Possible, RareEvents::Absent] {
                    let figures = final_figures(&film, rare, metric);
                    let alone = estimate_error_sampled(&film, usize::MAX, rare, metric);
                    // The same sums, added in another order.
                    assert!(close(figures.estimate.relative, alone.relative));
                    assert!(close(figures.estimate.relative_noise, alone.relative_noise));
                    assert!(close(figures.estimate.relative_bias, alone.relative_bias));
                    assert_eq!(figures.estimate.min_count, alone.min_count);
                }
                let FinalFigures { layer, image, .. } =
                    final_figures(&film, RareEvents::Possible, metric);
                // The image is the colour image whatever the metric.
                assert_eq!(image, film.to_image());
                let view = metric.view(&film);
                let eps = relative_epsilon_of(&view);
                let factor = image_error_sums(&view, BAND_ROWS, None)
                    .0
                    .stratification_factor();
                let reference: Vec<f32> = (0..film.pixel_count())
                    .map(|i| {
                        let (_, bias) = pixel_squared_error(&view, i);
                        let noise = pooled_relative_noise(&view, i, eps);
                        let m = reference_value(&view, i);
                        let s: f64 = (0..3)
                            .map(|c| factor * noise[c] + bias[c] / ((m[c] as f64).powi(2) + eps))
                            .sum();
                        (s / 3.0).sqrt() as f32
                    })
                    .collect();
                assert_eq!(layer.len(), reference.len());
                for (a, b) in layer.iter().zip(&reference) {
                    assert!(a == b || (a - b).abs() <= 1e-6 * b.abs(), "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn colour_errors_that_cancel_between_phase_pairs_are_not_counted_as_noise() {
        // Every pixel: 16 estimates of mean 1, iid noise of σ = 0.1, and in half the films a
        // colour error of ±0.4 that each pair of estimates shares and the next pair cancels
        // (as the paired phases' golden-ratio wavelengths). The spread counts it; the error
        // of the mean does not contain it.
        let (width, height, n, sigma) = (96u32, 96u32, 16, 0.1f32);
        for colour in [0.0f32, 0.4] {
            let film = crate::film::Film::new(width, height);
            let mut rng = crate::util::Rng::new(11, colour.to_bits() as u64);
            for k in 0..n {
                let shared = if (k / 2) % 2 == 0 { colour } else { -colour };
                for tile in 0..film.tile_count() {
                    film.write_tile(tile, |w| {
                        for (x, y) in w.rect().pixels() {
                            // Uniform noise of standard deviation σ.
                            let e = (rng.next_f32() - 0.5) * sigma * 12f32.sqrt();
                            let v = 1.0 + shared + e;
                            w.add(x, y, [v; 3], 0.0);
                        }
                    });
                }
            }
            let estimate = estimate_error(&film.snapshot());
            // The true relative error of a mean: σ/√n = 2.5 %. The halves' figure, over 9216
            // pixels, is known to about ±3 %.
            let truth = sigma as f64 / (n as f64).sqrt();
            let ratio = estimate.relative_noise / truth;
            assert!((0.9..1.15).contains(&ratio), "colour {colour}: {ratio}");
        }
    }

    fn relative_epsilon_of(film: &FilmView) -> f64 {
        let pixels = film.pixel_count();
        let mean_all = (0..pixels)
            .map(|i| film.mean(i).iter().map(|&v| v as f64).sum::<f64>())
            .sum::<f64>()
            / (3 * pixels) as f64;
        relative_epsilon(mean_all)
    }
    use crate::film::VALUES_PER_PIXEL;
    use crate::util::Rng;

    /// A film of random moments; with `sparse`, some pixels have no or one estimate.
    fn random_film(width: u32, height: u32, seed: u64, sparse: bool) -> FilmData {
        let mut rng = Rng::keyed(&[seed]);
        let mut film = FilmData::new(width, height);
        for pixel in film.values.chunks_mut(VALUES_PER_PIXEL) {
            let n = match rng.next_f32() {
                u if sparse && u < 0.05 => 0.0,
                u if sparse && u < 0.1 => 1.0,
                u => (2.0 + 60.0 * u).floor() as f64,
            };
            for c in 0..3 {
                let mean = 2.0 * rng.next_f32() as f64;
                let spread = rng.next_f32() as f64;
                pixel[c] = mean * n;
                pixel[3 + c] = (mean * mean + spread) * n;
            }
            pixel[6] = n;
            // The luminance's squares: its mean's square plus a spread of its own.
            let y = crate::spectral::luminance_of_rgb(
                [0, 1, 2].map(|c| (pixel[c] / n.max(1.0)) as f32),
            );
            pixel[10] = ((y * y) as f64 + 0.5 * rng.next_f32() as f64) * n;
            let delta = 0.1 * (rng.next_f32() as f64 - 0.3);
            pixel[7] = delta * n;
            pixel[8] = (delta * delta + 0.001 * rng.next_f32() as f64) * n;
        }
        film
    }

    #[test]
    fn banded_error_pass_equals_the_pixel_by_pixel_computation() {
        // Bands of 1, 2 and 3 rows make every pixel's halo cross a band edge.
        for (width, height, seed, sparse) in
            [(37, 23, 5, true), (41, 19, 6, false), (5, 130, 7, true)]
        {
            let mut film = random_film(width, height, seed, sparse);
            if height > 100 {
                // Rows 64..70 with one estimate each: bands of up to 6 rows there have no
                // pixel with an error estimate.
                for pixel in film.values
                    [64 * width as usize * VALUES_PER_PIXEL..70 * width as usize * VALUES_PER_PIXEL]
                    .chunks_mut(VALUES_PER_PIXEL)
                {
                    let n = pixel[6].max(1.0);
                    for v in pixel.iter_mut() {
                        *v /= n;
                    }
                    pixel[6] = 1.0;
                }
            }
            let data = film;
            let film = data.colour();
            let pixels = film.pixel_count();
            let mut layers = Vec::new();
            for band_rows in [1, 2, 3, 64] {
                let mut layer = vec![0.0f32; pixels];
                let (sums, image) = image_error_sums(&film, band_rows, Some(&mut layer));
                assert_eq!(image, film.to_image().pixels, "{band_rows} rows");
                for rare in [RareEvents::Possible, RareEvents::Absent] {
                    let slow = estimate_error_strided(&film, 1, false, rare);
                    let banded = sums.estimate(pixels, rare);
                    let alone = image_error_sums(&film, band_rows, None)
                        .0
                        .estimate(pixels, rare);
                    assert_eq!(banded, alone, "{band_rows} rows");
                    // The same sums, added in another order.
                    let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-12 * b.abs();
                    assert!(
                        close(banded.relative, slow.relative)
                            && close(banded.relative_noise, slow.relative_noise)
                            && close(banded.relative_bias, slow.relative_bias)
                            && banded.min_count == slow.min_count
                            && banded.black == slow.black,
                        "{band_rows} rows, {rare:?}: {banded:?} vs {slow:?}"
                    );
                }
                layers.push(layer);
            }
            // Per pixel the layer is the pixel's own error, computed on its own (pixels of
            // fewer than 2 estimates, here 10 % of the sparse films, are infinite).
            let eps = relative_epsilon(
                (0..pixels)
                    .map(|i| film.mean(i).iter().map(|&v| v as f64).sum::<f64>())
                    .sum::<f64>()
                    / (3 * pixels) as f64,
            );
            let factor = image_error_sums(&film, 1, None).0.stratification_factor();
            for (i, &value) in layers[0].iter().enumerate() {
                let noise = pooled_relative_noise(&film, i, eps);
                let (_, bias) = pixel_error_terms(&film, i);
                let m = reference_value(&film, i);
                let alone = ((0..3)
                    .map(|c| factor * noise[c] + bias[c].max(0.0) / ((m[c] as f64).powi(2) + eps))
                    .sum::<f64>()
                    / 3.0)
                    .sqrt() as f32;
                assert!(
                    value == alone || (value - alone).abs() <= 1e-6 * alone.abs(),
                    "pixel {i}: {value} vs {alone}"
                );
                assert_eq!(value.is_infinite(), film.count(i) < 2.0, "pixel {i}");
            }
            // Per pixel the arithmetic does not depend on the bands: bit for bit the same.
            for layer in &layers[1..] {
                for (i, (a, b)) in layer.iter().zip(&layers[0]).enumerate() {
                    assert!(
                        a == b || (a.is_nan() && b.is_nan()),
                        "pixel {i}: {a} vs {b}"
                    );
                }
            }
        }
        let dense = estimate_error_strided(
            &random_film(41, 19, 6, false).colour(),
            1,
            true,
            RareEvents::Possible,
        );
        assert!(
            dense.relative.is_finite() && dense.relative > 0.0,
            "{dense:?}"
        );
    }

    #[test]
    fn black_and_single_estimate_films_give_no_nan_and_say_why() {
        let mut black = FilmData::new(8, 4);
        for pixel in black.values.chunks_mut(VALUES_PER_PIXEL) {
            pixel[6] = 5.0;
        }
        let e = estimate_error(&black);
        assert!(
            e.black && e.relative.is_finite() && e.value().is_none(),
            "{e:?}"
        );
        assert!(e.describe().contains("black"), "{}", e.describe());
        assert!(
            per_pixel_estimated_error(&black)
                .iter()
                .all(|v| v.is_finite())
        );

        let mut one = random_film(8, 4, 3, false);
        for pixel in one.values.chunks_mut(VALUES_PER_PIXEL) {
            let n = pixel[6].max(1.0);
            for v in pixel.iter_mut() {
                *v /= n;
            }
        }
        for pixel in one.values.chunks_mut(VALUES_PER_PIXEL) {
            pixel[6] = 1.0;
        }
        let e = estimate_error(&one);
        assert!(e.value().is_none());
        let text = e.describe();
        assert!(
            text.contains("no error estimate yet")
                && !text.contains("inf")
                && !text.contains("NaN"),
            "{text}"
        );
        // A film where some pixels saw nothing and others light has a finite error.
        let mut mixed = random_film(8, 4, 4, false);
        for pixel in mixed.values.chunks_mut(VALUES_PER_PIXEL).step_by(2) {
            for v in &mut pixel[..6] {
                *v = 0.0;
            }
            pixel[7] = 0.0;
            pixel[8] = 0.0;
        }
        let e = estimate_error(&mixed);
        assert!(e.value().is_some_and(f64::is_finite), "{e:?}");
    }
}
