//! The film: per-pixel sums of independent estimates, their squares and counts; merging;
//! image output (EXR with metadata, the exposed PNG preview, false-colour pictures).
//!
//! A pixel's value is the mean of its estimates (one per path-tracer sample, or one per
//! imphoton phase); the spread of the estimates gives the error (see `accuracy`). Sums are
//! kept in f64 so long renders lose nothing to rounding.
//!
//! Imphoton phases also record, per estimate, a sample of its radius bias (`radius_bias`):
//! the integrator's bias model applied to how much the gathered part's luminance changes when
//! the gather radius shrinks from r to r/√2 (`integrator::gathered_estimate`), the raw material
//! of the radius-bias estimate. Path-tracer samples record 0 there.

mod exposure;
mod falsecolor;
mod output;

pub use exposure::{
    ChosenExposure, Exposure, KEY, MAX_STOPS, choose_exposure, exposed_srgb8,
    log_average_luminance, srgb8,
};
pub use falsecolor::{
    FalseColour, FalseColourError, MAX_CONTOURS, NO_VALUE, Picture, Scale, Tick, format_value,
    nice_ceil, viridis,
};
pub use output::{
    ImageError, ImageMetadata, RgbImage, read_exr_channel, read_exr_rgb, write_exr, write_png,
    write_png_rgb8,
};

/// The EXR channel of luminance in cd/m².
pub const LUMINANCE_CHANNEL: &str = "Y";
/// The EXR channel of the per-pixel estimated relative error (a fraction: 0.05 is 5 %).
pub const ERROR_CHANNEL: &str = "error.relative";

use crate::util::AtomicF64;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering, fence};

/// Values stored per pixel: Σ R, Σ G, Σ B, Σ R², Σ G², Σ B², count, Σ b, Σ b², where b is
/// an estimate's `radius_bias`, Σ ±G, the green values with alternating signs (+ for a
/// pixel's 1st, 3rd, 5th … estimate): the difference of its two halves' sums, and the same
/// two moments of the luminance Y (Σ Y², Σ ±Y; Σ Y is linear in Σ R, G, B), so that the
/// error can be estimated in luminance too ([`FilmData::luminance`]).
pub const VALUES_PER_PIXEL: usize = 12;
const COUNT: usize = 6;
const DELTA: usize = 7;
const DELTA_SQ: usize = 8;
const ALTERNATING_G: usize = 9;
const Y_SQ: usize = 10;
const ALTERNATING_Y: usize = 11;

/// Tile edge in pixels: films are written tile by tile.
pub const TILE: u32 = 32;

/// A film that threads write tile by tile while other threads take consistent snapshots.
///
/// Each 32×32 tile has a sequence counter used as a seqlock: a writer claims the tile by
/// making the counter odd (so at most one writes a tile at a time), adds its estimates and
/// makes it even again; a reader copies a tile and retries if the counter moved. Readers
/// never block writers, and a snapshot never holds half of an estimate.
pub struct Film {
    width: u32,
    height: u32,
    tiles_x: u32,
    values: Vec<AtomicF64>,
    tile_seq: Vec<AtomicU64>,
}

/// Write access to one claimed tile.
pub struct TileWriter<'a> {
    film: &'a Film,
    rect: TileRect,
}

/// Pixel bounds of a tile: `x0..x1`, `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl TileRect {
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32)> + use<> {
        let r = *self;
        (r.y0..r.y1).flat_map(move |y| (r.x0..r.x1).map(move |x| (x, y)))
    }

    pub fn pixel_count(&self) -> usize {
        ((self.x1 - self.x0) * (self.y1 - self.y0)) as usize
    }
}

impl TileWriter<'_> {
    pub fn rect(&self) -> TileRect {
        self.rect
    }

    /// Adds one independent estimate (linear Rec.709) of pixel (`x`, `y`) of this tile, with
    /// its radius-bias sample (luminance; 0 without gathering).
    #[inline]
    pub fn add(&self, x: u32, y: u32, rgb: [f32; 3], radius_bias: f32) {
        debug_assert!(
            (self.rect.x0..self.rect.x1).contains(&x) && (self.rect.y0..self.rect.y1).contains(&y)
        );
        let index = (y * self.film.width + x) as usize;
        let v = &self.film.values[index * VALUES_PER_PIXEL..(index + 1) * VALUES_PER_PIXEL];
        // The tile claim makes this thread the only writer: load + store, no read-modify-write.
        for c in 0..3 {
            let x = rgb[c] as f64;
            v[c].store(v[c].load() + x);
            v[3 + c].store(v[3 + c].load() + x * x);
        }
        // The sign follows the pixel's own count, so a resumed film continues the alternation.
        let count = v[COUNT].load();
        let sign = if count % 2.0 == 0.0 { 1.0 } else { -1.0 };
        v[ALTERNATING_G].store(v[ALTERNATING_G].load() + sign * rgb[1] as f64);
        let y = luminance_of(rgb.map(f64::from));
        v[Y_SQ].store(v[Y_SQ].load() + y * y);
        v[ALTERNATING_Y].store(v[ALTERNATING_Y].load() + sign * y);
        v[COUNT].store(count + 1.0);
        if radius_bias != 0.0 {
            let d = radius_bias as f64;
            v[DELTA].store(v[DELTA].load() + d);
            v[DELTA_SQ].store(v[DELTA_SQ].load() + d * d);
        }
    }
}

impl Film {
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize * VALUES_PER_PIXEL;
        let tiles_x = width.div_ceil(TILE);
        let tiles = tiles_x as usize * height.div_ceil(TILE) as usize;
        Self {
            width,
            height,
            tiles_x,
            values: (0..n).map(|_| AtomicF64::new(0.0)).collect(),
            tile_seq: (0..tiles).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    pub fn tile_count(&self) -> usize {
        self.tile_seq.len()
    }

    pub fn tile_rect(&self, tile: usize) -> TileRect {
        let (tx, ty) = (tile as u32 % self.tiles_x, tile as u32 / self.tiles_x);
        TileRect {
            x0: tx * TILE,
            y0: ty * TILE,
            x1: ((tx + 1) * TILE).min(self.width),
            y1: ((ty + 1) * TILE).min(self.height),
        }
    }

    /// Claims `tile` (waiting while another thread writes it), lets `f` add estimates, and
    /// releases it.
    pub fn write_tile<R>(&self, tile: usize, f: impl FnOnce(&TileWriter) -> R) -> R {
        let seq = &self.tile_seq[tile];
        let mut spins = 0u32;
        loop {
            let s = seq.load(Ordering::Relaxed);
            if s.is_multiple_of(2)
                && seq
                    .compare_exchange_weak(s, s + 1, Ordering::Acquire, Ordering::Relaxed)
                    .is_ok()
            {
                break;
            }
            spins += 1;
            if spins > 64 {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        // SYNC POINT: the data stores below must not become visible before the odd counter.
        fence(Ordering::Release);
        let result = f(&TileWriter {
            film: self,
            rect: self.tile_rect(tile),
        });
        seq.fetch_add(1, Ordering::Release);
        result
    }

    /// Copies tile `tile` consistently into `out`, which holds film rows from `first_row` on
    /// (values per pixel as [`VALUES_PER_PIXEL`]), converting with `convert`.
    fn copy_tile<T: Copy>(
        &self,
        tile: usize,
        out: &mut [T],
        first_row: u32,
        convert: impl Fn(f64) -> T,
    ) {
        self.copy_tile_rows(tile, first_row, |dst, row| {
            for (o, v) in out[dst..dst + row.len()].iter_mut().zip(row) {
                *o = convert(v.load());
            }
        });
    }

    /// Tile `tile` as of one instant, row by row: `copy_row(dst, values)` gets each row's
    /// accumulators and where they go in a band starting at row `first_row`. A row may be
    /// copied again when a writer changed the tile meanwhile, so `copy_row` must overwrite.
    fn copy_tile_rows(
        &self,
        tile: usize,
        first_row: u32,
        mut copy_row: impl FnMut(usize, &[AtomicF64]),
    ) {
        let seq = &self.tile_seq[tile];
        let rect = self.tile_rect(tile);
        loop {
            let before = seq.load(Ordering::Acquire);
            if before % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            for y in rect.y0..rect.y1 {
                let src = (y * self.width + rect.x0) as usize * VALUES_PER_PIXEL;
                let dst = ((y - first_row) * self.width + rect.x0) as usize * VALUES_PER_PIXEL;
                let len = (rect.x1 - rect.x0) as usize * VALUES_PER_PIXEL;
                copy_row(dst, &self.values[src..src + len]);
            }
            fence(Ordering::Acquire);
            if seq.load(Ordering::Relaxed) == before {
                return;
            }
        }
    }

    /// A consistent copy of the accumulators (each tile as of one instant).
    pub fn snapshot(&self) -> FilmData {
        let mut values = vec![0.0f64; self.values.len()];
        for tile in 0..self.tile_count() {
            self.copy_tile(tile, &mut values, 0, |v| v);
        }
        FilmData {
            width: self.width,
            height: self.height,
            values,
        }
    }

    /// Writes a consistent copy of the accumulators as f32 into `out` (shared-memory
    /// snapshots); `out` must hold `pixel_count() * VALUES_PER_PIXEL` values.
    pub fn snapshot_f32(&self, out: &mut [f32]) {
        assert_eq!(
            out.len(),
            self.values.len(),
            "snapshot buffer of the wrong size"
        );
        for tile in 0..self.tile_count() {
            self.copy_tile(tile, out, 0, |v| v as f32);
        }
    }

    /// A consistent f32 copy delivered band by band (32 rows at a time, top to bottom) to
    /// `emit`, so a shared-memory snapshot needs no image-sized staging buffer. `band` is
    /// scratch space reused between calls.
    pub fn snapshot_f32_bands(&self, band: &mut Vec<f32>, mut emit: impl FnMut(&[f32])) {
        for ty in 0..self.tile_rows() {
            self.snapshot_f32_tile_row(ty, band);
            emit(band);
        }
    }

    /// Rows of tiles: the bands of [`Self::snapshot_f32_bands`].
    pub fn tile_rows(&self) -> u32 {
        self.height.div_ceil(TILE)
    }

    /// Values in band `ty` of [`Self::snapshot_f32_bands`].
    pub fn tile_row_len(&self, ty: u32) -> usize {
        let rows = TILE.min(self.height - ty * TILE);
        (rows * self.width) as usize * VALUES_PER_PIXEL
    }

    /// Band `ty` of [`Self::snapshot_f32_bands`] alone, into `band` (resized to fit): bands
    /// can be copied on several threads at once.
    pub fn snapshot_f32_tile_row(&self, ty: u32, band: &mut Vec<f32>) {
        band.clear();
        band.resize(self.tile_row_len(ty), 0.0);
        for tx in 0..self.tiles_x {
            self.copy_tile((ty * self.tiles_x + tx) as usize, band, ty * TILE, |v| {
                v as f32
            });
        }
    }

    /// Band `ty` of [`Self::snapshot_f32_bands`] stored straight into `words` as f32 bits
    /// (relaxed stores: a shared-memory snapshot buffer), without a scratch copy: at 4K the
    /// final snapshot is 600 MB read and 300 MB written on the worker's cores. Returns false,
    /// storing nothing, when `words` is not the band's length.
    pub fn snapshot_f32_tile_row_into(&self, ty: u32, words: &[AtomicU32]) -> bool {
        if words.len() != self.tile_row_len(ty) {
            return false;
        }
        for tx in 0..self.tiles_x {
            self.copy_tile_rows((ty * self.tiles_x + tx) as usize, ty * TILE, |dst, row| {
                for (w, v) in words[dst..dst + row.len()].iter().zip(row) {
                    w.store((v.load() as f32).to_bits(), Ordering::Relaxed);
                }
            });
        }
        true
    }

    /// Adds previously accumulated data (resuming from a checkpoint).
    pub fn add_data(&self, data: &FilmData) {
        for tile in 0..self.tile_count() {
            self.write_tile(tile, |w| {
                for (x, y) in w.rect().pixels() {
                    let i = (y * self.width + x) as usize * VALUES_PER_PIXEL;
                    for k in 0..VALUES_PER_PIXEL {
                        self.values[i + k].store(self.values[i + k].load() + data.values[i + k]);
                    }
                }
            });
        }
    }
}

/// Rec.709 luminance of linear RGB in f64 (the weights of [`crate::spectral::luminance_of_rgb`]).
#[inline]
fn luminance_of(rgb: [f64; 3]) -> f64 {
    let w = crate::spectral::REC709_LUMINANCE;
    w[0] as f64 * rgb[0] + w[1] as f64 * rgb[1] + w[2] as f64 * rgb[2]
}

/// Unbiased sample variance of one estimate in channel `c` of a pixel's accumulators `v`,
/// which hold `n` ≥ 2 estimates.
#[inline]
fn channel_variance(v: &[f64], c: usize, n: f64) -> f64 {
    sample_variance(v[c], v[3 + c], n)
}

/// Unbiased sample variance of `n` ≥ 2 values from their sum and sum of squares.
#[inline]
fn sample_variance(sum: f64, squares: f64, n: f64) -> f64 {
    ((squares - sum * sum / n) / (n - 1.0)).max(0.0)
}

/// Accumulators as plain numbers: what snapshots, merges, checkpoints and outputs work on.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FilmData {
    pub width: u32,
    pub height: u32,
    #[serde(with = "values_as_bytes")]
    pub values: Vec<f64>,
}

/// The accumulators encoded as little-endian bytes in chunks of [`values_as_bytes::CHUNK`]
/// numbers, each chunk one byte string: an encoder writes a megabyte per call instead of one
/// number per call (a 4K film is 75 M numbers: a third of a second of a render's end).
mod values_as_bytes {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeSeq;
    use serde::{Deserializer, Serializer};
    use std::fmt;

    pub const CHUNK: usize = 1 << 17;
    const SIZE: usize = std::mem::size_of::<f64>();

    struct Bytes<'a>(&'a [u8]);

    impl serde::Serialize for Bytes<'_> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.serialize_bytes(self.0)
        }
    }

    pub fn serialize<S: Serializer>(values: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(values.len().div_ceil(CHUNK)))?;
        // One buffer for every chunk: a fresh megabyte each time is fresh pages to fault in.
        let mut bytes = vec![0u8; CHUNK.min(values.len()) * SIZE];
        for chunk in values.chunks(CHUNK) {
            let bytes = &mut bytes[..chunk.len() * SIZE];
            for (out, v) in bytes.chunks_exact_mut(SIZE).zip(chunk) {
                out.copy_from_slice(&v.to_le_bytes());
            }
            seq.serialize_element(&Bytes(bytes))?;
        }
        seq.end()
    }

    /// One chunk read back, appended to the values.
    struct Append<'a>(&'a mut Vec<f64>);

    impl<'de> serde::de::DeserializeSeed<'de> for Append<'_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_bytes(self)
        }
    }

    impl Visitor<'_> for Append<'_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "at most {CHUNK} little-endian f64s as bytes")
        }
        fn visit_bytes<E: Error>(self, bytes: &[u8]) -> Result<(), E> {
            if !bytes.len().is_multiple_of(SIZE) || bytes.len() > CHUNK * SIZE {
                return Err(E::invalid_length(bytes.len(), &self));
            }
            self.0.extend(
                bytes
                    .chunks_exact(SIZE)
                    .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default())),
            );
            Ok(())
        }
    }

    struct Chunks;

    impl<'de> Visitor<'de> for Chunks {
        type Value = Vec<f64>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a sequence of byte strings")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
            // The hint comes from the file, unchecked: reserve a few chunks at most and let the
            // values grow (a large vector grows by remapping, not copying).
            let chunks = seq.size_hint().unwrap_or(0).min(8);
            let mut values = Vec::with_capacity(chunks * CHUNK);
            while seq.next_element_seed(Append(&mut values))?.is_some() {}
            Ok(values)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        d.deserialize_seq(Chunks)
    }
}

/// A film as its error estimates read it: its colour channels, or its luminance Y in place of
/// each of R, G and B (from the luminance's own sum of squares and halves, so its noise is
/// the luminance's, not a bound from the channels'). The per-channel relative error of the
/// luminance form is the luminance's relative error, with ε from the mean luminance, so one
/// estimator serves both. Measuring in luminance matters where a bright pixel has a colour
/// channel near zero (a narrow-band LED seen directly, whose red and blue are nearly 0): its
/// per-channel relative error is its absolute error against ε, and a few such pixels then
/// decide the whole per-channel figure.
#[derive(Clone, Copy, Debug)]
pub struct FilmView<'a> {
    data: &'a FilmData,
    luminance: bool,
}

impl FilmView<'_> {
    pub fn width(&self) -> u32 {
        self.data.width
    }

    pub fn height(&self) -> u32 {
        self.data.height
    }

    pub fn pixel_count(&self) -> usize {
        self.data.pixel_count()
    }

    /// Whether this is the luminance form.
    pub fn is_luminance(&self) -> bool {
        self.luminance
    }

    #[inline]
    pub fn count(&self, index: usize) -> f64 {
        self.data.count(index)
    }

    /// [`FilmData::mean`], or the luminance of it in every channel.
    #[inline]
    pub fn mean(&self, index: usize) -> [f32; 3] {
        let m = self.data.mean(index);
        if self.luminance {
            [crate::spectral::luminance_of_rgb(m); 3]
        } else {
            m
        }
    }

    /// [`FilmData::estimate_variance`], or the luminance's in every channel.
    #[inline]
    pub fn estimate_variance(&self, index: usize) -> [f64; 3] {
        if !self.luminance {
            return self.data.estimate_variance(index);
        }
        let v = self.data.pixel(index);
        let n = v[COUNT];
        if n < 2.0 {
            return [f64::INFINITY; 3];
        }
        let (sum, squares, _) = luminance_sums(v);
        [sample_variance(sum, squares, n); 3]
    }

    /// [`FilmData::green_variance_of_mean`], or the luminance's.
    #[inline]
    pub fn green_variance_of_mean(&self, index: usize) -> f64 {
        if !self.luminance {
            return self.data.green_variance_of_mean(index);
        }
        // Infinite with fewer than 2 estimates, as the variance is.
        self.estimate_variance(index)[1] / self.count(index)
    }

    /// [`FilmData::half_difference_variance_g`], or the luminance's.
    #[inline]
    pub fn half_difference_variance_g(&self, index: usize) -> Option<f64> {
        if !self.luminance {
            return self.data.half_difference_variance_g(index);
        }
        let v = self.data.pixel(index);
        let (sum, _, alternating) = luminance_sums(v);
        half_difference_variance(sum, alternating, v[COUNT])
    }

    #[inline]
    pub fn radius_bias(&self, index: usize) -> (f64, f64) {
        self.data.radius_bias(index)
    }

    /// The mean image of this form.
    pub fn to_image(&self) -> RgbImage {
        RgbImage {
            width: self.data.width,
            height: self.data.height,
            pixels: (0..self.pixel_count()).map(|i| self.mean(i)).collect(),
        }
    }
}

/// A pixel's luminance sum, sum of squares and alternating sum.
#[inline]
fn luminance_sums(v: &[f64]) -> (f64, f64, f64) {
    (luminance_of([v[0], v[1], v[2]]), v[Y_SQ], v[ALTERNATING_Y])
}

/// `(m₁ − m₂)² n₁ n₂ / n²` from a channel's sum and alternating sum over `n` estimates
/// ([`FilmData::half_difference_variance_g`]).
#[inline]
fn half_difference_variance(sum: f64, alternating: f64, n: f64) -> Option<f64> {
    if n < 2.0 {
        return None;
    }
    let first = (n / 2.0).ceil();
    let second = n - first;
    let difference = 0.5 * (sum + alternating) / first - 0.5 * (sum - alternating) / second;
    Some(difference * difference * first * second / (n * n))
}

impl FilmData {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            values: vec![0.0; width as usize * height as usize * VALUES_PER_PIXEL],
        }
    }

    /// Rebuilds from an f32 snapshot; `None` if the length does not match the size.
    pub fn from_f32(width: u32, height: u32, data: &[f32]) -> Option<Self> {
        (data.len() == width as usize * height as usize * VALUES_PER_PIXEL).then(|| Self {
            width,
            height,
            values: data.iter().map(|&v| v as f64).collect(),
        })
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Adds another film's independent estimates (a different process, group or run).
    /// Fails if the sizes differ.
    pub fn merge(&mut self, other: &FilmData) -> Result<(), String> {
        if (self.width, self.height) != (other.width, other.height) {
            return Err(format!(
                "cannot merge a {}×{} film into a {}×{} one",
                other.width, other.height, self.width, self.height
            ));
        }
        for (a, b) in self.values.iter_mut().zip(&other.values) {
            *a += b;
        }
        Ok(())
    }

    #[inline]
    pub fn pixel(&self, index: usize) -> &[f64] {
        &self.values[index * VALUES_PER_PIXEL..(index + 1) * VALUES_PER_PIXEL]
    }

    /// Number of estimates of pixel `index`.
    #[inline]
    pub fn count(&self, index: usize) -> f64 {
        self.values[index * VALUES_PER_PIXEL + COUNT]
    }

    /// Mean linear Rec.709 value of pixel `index` (black if it has no estimate yet).
    #[inline]
    pub fn mean(&self, index: usize) -> [f32; 3] {
        let v = self.pixel(index);
        if v[COUNT] <= 0.0 {
            return [0.0; 3];
        }
        [0, 1, 2].map(|c| (v[c] / v[COUNT]) as f32)
    }

    /// Unbiased sample variance of one estimate of pixel `index`, per channel.
    #[inline]
    pub fn estimate_variance(&self, index: usize) -> [f64; 3] {
        let v = self.pixel(index);
        let n = v[COUNT];
        if n < 2.0 {
            return [f64::INFINITY; 3];
        }
        [0, 1, 2].map(|c| channel_variance(v, c, n))
    }

    /// The variance of pixel `index`'s mean green value from the spread of its estimates:
    /// [`Self::estimate_variance`]'s green channel over the count (infinite with fewer than 2).
    #[inline]
    pub fn green_variance_of_mean(&self, index: usize) -> f64 {
        let v = self.pixel(index);
        let n = v[COUNT];
        if n < 2.0 {
            return f64::INFINITY;
        }
        channel_variance(v, 1, n) / n
    }

    /// The variance of pixel `index`'s mean green value judged from the difference of its two
    /// halves (its odd- and even-numbered estimates), not from the spread of its estimates:
    /// `(m₁ − m₂)² n₁ n₂ / n²`, unbiased when the estimates are independent, and unlike the
    /// sample variance still right when successive estimates are stratified against each
    /// other (the phases' wavelengths follow a golden-ratio sequence, so their colour errors
    /// cancel as 1/n; the spread of the estimates counts them as noise). `None` with fewer
    /// than two estimates. In a film merged from several processes the halves' counts are
    /// taken as ⌈n/2⌉ and ⌊n/2⌋, each process having alternated on its own; the difference
    /// errs by O(1/n) of the mean there, on the side of more noise.
    #[inline]
    pub fn half_difference_variance_g(&self, index: usize) -> Option<f64> {
        let v = self.pixel(index);
        half_difference_variance(v[1], v[ALTERNATING_G], v[COUNT])
    }

    /// Mean radius-bias sample of pixel `index` and the sample variance of one sample
    /// (infinite with fewer than two estimates).
    #[inline]
    pub fn radius_bias(&self, index: usize) -> (f64, f64) {
        let v = self.pixel(index);
        let n = v[COUNT];
        if n < 2.0 {
            return (0.0, f64::INFINITY);
        }
        let mean = v[DELTA] / n;
        (mean, ((v[DELTA_SQ] - v[DELTA] * mean) / (n - 1.0)).max(0.0))
    }

    /// This film's colour channels, as error estimates read them.
    pub fn colour(&self) -> FilmView<'_> {
        FilmView {
            data: self,
            luminance: false,
        }
    }

    /// This film's luminance Y in place of each colour channel ([`FilmView`]).
    pub fn luminance(&self) -> FilmView<'_> {
        FilmView {
            data: self,
            luminance: true,
        }
    }

    /// Total estimates over all pixels.
    pub fn total_count(&self) -> f64 {
        (0..self.pixel_count()).map(|i| self.count(i)).sum()
    }

    /// The mean image.
    pub fn to_image(&self) -> RgbImage {
        RgbImage {
            width: self.width,
            height: self.height,
            pixels: (0..self.pixel_count()).map(|i| self.mean(i)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn film_data_encodes_as_byte_chunks_and_decodes_to_the_same_bits() {
        // Three chunks, the last one short; the values include signs, subnormals and NaN.
        let width = 2 * values_as_bytes::CHUNK as u32 / VALUES_PER_PIXEL as u32 + 7;
        let mut film = FilmData::new(width, 1);
        for (i, v) in film.values.iter_mut().enumerate() {
            *v = match i % 5 {
                0 => i as f64 * 0.25,
                1 => -(i as f64).sqrt(),
                2 => f64::MIN_POSITIVE / 3.0,
                3 => f64::NAN,
                _ => 1e300,
            };
        }
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&film, config).expect("encodes");
        // Two small sizes, a chunk count, and per chunk a length and its bytes.
        assert!(bytes.len() < film.values.len() * 8 + 64);
        assert!(bytes.len() >= film.values.len() * 8);
        let (back, read): (FilmData, usize) =
            bincode::serde::decode_from_slice(&bytes, config).expect("decodes");
        assert_eq!(read, bytes.len());
        assert_eq!((back.width, back.height), (film.width, film.height));
        assert_eq!(back.values.len(), film.values.len());
        assert!(
            back.values
                .iter()
                .zip(&film.values)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    #[test]
    fn film_data_with_a_chunk_cut_mid_number_is_refused() {
        let film = FilmData::new(1, 1);
        let config = bincode::config::standard();
        let mut bytes = bincode::serde::encode_to_vec(&film, config).expect("encodes");
        // width, height, one chunk of a pixel's bytes: one byte fewer, and drop the last byte.
        let chunk = (VALUES_PER_PIXEL * 8) as u8;
        let at = bytes
            .iter()
            .position(|&b| b == chunk)
            .expect("chunk length");
        bytes[at] = chunk - 1;
        bytes.pop();
        let decoded: Result<(FilmData, usize), _> =
            bincode::serde::decode_from_slice(&bytes, config);
        assert!(decoded.is_err());
    }

    #[test]
    fn the_luminance_view_has_the_moments_of_the_estimates_luminance() {
        // A green LED: red and blue swing about 0 while the luminance barely moves.
        let estimates = [
            [0.02f32, 1.0, -0.01],
            [-0.03, 1.1, 0.02],
            [0.01, 0.9, 0.0],
            [-0.02, 1.05, -0.02],
            [0.04, 0.95, 0.01],
        ];
        let film = Film::new(2, 1);
        for rgb in estimates {
            film.write_tile(0, |w| w.add(1, 0, rgb, 0.25));
        }
        let data = film.snapshot();
        let view = data.luminance();
        let y: Vec<f64> = estimates
            .iter()
            .map(|&e| crate::spectral::luminance_of_rgb(e) as f64)
            .collect();
        let n = y.len() as f64;
        let mean = y.iter().sum::<f64>() / n;
        let variance = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        // Halves: the 1st, 3rd and 5th against the 2nd and 4th.
        let (odd, even) = ((y[0] + y[2] + y[4]) / 3.0, (y[1] + y[3]) / 2.0);
        let halves = (odd - even).powi(2) * 3.0 * 2.0 / (n * n);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1e-9);
        assert!(view.is_luminance() && !data.colour().is_luminance());
        for c in 0..3 {
            assert!(close(view.mean(1)[c] as f64, mean));
            assert!(close(view.estimate_variance(1)[c], variance));
        }
        assert!(close(view.green_variance_of_mean(1), variance / n));
        assert!(close(view.half_difference_variance_g(1).unwrap(), halves));
        assert_eq!(view.radius_bias(1), data.radius_bias(1));
        assert_eq!(view.count(1), 5.0);
        // The colour view is the film itself; a pixel without estimates has none either way.
        assert_eq!(data.colour().mean(1), data.mean(1));
        assert_eq!(view.half_difference_variance_g(0), None);
        assert_eq!(view.mean(0), [0.0; 3]);
    }

    #[test]
    fn halves_of_a_pixels_estimates_give_the_variance_of_its_mean() {
        let film = Film::new(1, 1);
        for g in [1.0f32, 3.0, 2.0, 6.0] {
            film.write_tile(0, |w| w.add(0, 0, [0.0, g, 0.0], 0.0));
        }
        // Halves {1, 2} and {3, 6}: means 1.5 and 4.5, (3)² · 2 · 2 / 4².
        let data = film.snapshot();
        assert_eq!(data.half_difference_variance_g(0), Some(2.25));
        assert_eq!(FilmData::new(1, 1).half_difference_variance_g(0), None);

        // Independent estimates: over many pixels the halves' figure averages to σ²/n, as the
        // spread's does; estimates whose pairs share a colour error that cancels across pairs
        // (as the paired phases' wavelengths) leave the spread large and the halves' figure 0.
        let (pixels, n) = (4000u32, 7);
        let iid = Film::new(pixels, 1);
        let mut rng = crate::util::Rng::new(5, 9);
        for x in 0..pixels {
            for _ in 0..n {
                let g = rng.next_f32() * 2.0;
                iid.write_tile(x as usize / TILE as usize, |w| {
                    w.add(x, 0, [0.0, g, 0.0], 0.0)
                });
            }
        }
        let data = iid.snapshot();
        let halves: f64 = (0..pixels as usize)
            .map(|i| data.half_difference_variance_g(i).unwrap())
            .sum::<f64>()
            / pixels as f64;
        // Uniform on [0, 2): σ² = 1/3, so σ²/n = 1/21; one pixel's figure is σ²/n · χ²₁, whose
        // standard deviation is √2 σ²/n: over 4000 pixels the mean is within 5 · √2/√4000 ≈ 11 %.
        let expected = 1.0 / 3.0 / n as f64;
        assert!(
            (halves / expected - 1.0).abs() < 5.0 * (2.0f64 / pixels as f64).sqrt(),
            "{halves}"
        );
        let paired = Film::new(1, 1);
        for colour_error in [0.5f32, -0.5, 0.25, -0.25, 0.125, -0.125] {
            for g in [1.0 + colour_error; 2] {
                paired.write_tile(0, |w| w.add(0, 0, [0.0, g, 0.0], 0.0));
            }
        }
        let data = paired.snapshot();
        assert!(data.estimate_variance(0)[1] > 0.05);
        assert!(data.half_difference_variance_g(0).unwrap() < 1e-12);
    }

    #[test]
    fn merged_films_equal_one_film_with_all_estimates() {
        let a = Film::new(2, 1);
        let b = Film::new(2, 1);
        let all = Film::new(2, 1);
        for (i, &x) in [0.5f32, 1.5, 2.0, 4.0].iter().enumerate() {
            let film = if i % 2 == 0 { &a } else { &b };
            film.write_tile(0, |w| w.add(1, 0, [x, 2.0 * x, 0.0], 0.0));
            all.write_tile(0, |w| w.add(1, 0, [x, 2.0 * x, 0.0], 0.0));
        }
        let mut merged = a.snapshot();
        merged.merge(&b.snapshot()).unwrap();
        // Every accumulator but the alternating sums, which each film alternates on its own.
        let (merged_values, all_values) = (merged.pixel(1), all.snapshot().values);
        for k in (0..VALUES_PER_PIXEL).filter(|&k| k != ALTERNATING_G && k != ALTERNATING_Y) {
            assert_eq!(
                merged_values[k],
                all_values[VALUES_PER_PIXEL + k],
                "value {k}"
            );
        }
        assert_eq!(merged.mean(1), [2.0, 4.0, 0.0]);
        assert_eq!(merged.count(0), 0.0);
        // Sample variance of {0.5, 1.5, 2, 4}: mean 2, Σ(x−2)² = 6.5, /3.
        assert!((merged.estimate_variance(1)[0] - 6.5 / 3.0).abs() < 1e-12);
        assert!(merged.merge(&FilmData::new(3, 1)).is_err());
    }

    #[test]
    fn bands_stored_in_place_equal_the_copied_bands_and_a_wrong_length_stores_nothing() {
        // 70 × 40: two tile rows (the second short) of three tiles (the last narrow).
        let film = Film::new(70, 40);
        for tile in 0..film.tile_count() {
            film.write_tile(tile, |w| {
                for (x, y) in w.rect().pixels() {
                    w.add(x, y, [x as f32, y as f32, 0.5], 0.25 * x as f32);
                }
            });
        }
        let mut band = Vec::new();
        for ty in 0..film.tile_rows() {
            film.snapshot_f32_tile_row(ty, &mut band);
            let words: Vec<AtomicU32> = (0..band.len()).map(|_| AtomicU32::new(7)).collect();
            assert!(film.snapshot_f32_tile_row_into(ty, &words));
            let stored: Vec<f32> = words
                .iter()
                .map(|w| f32::from_bits(w.load(Ordering::Relaxed)))
                .collect();
            assert_eq!(stored, band, "tile row {ty}");
            let short = &words[1..];
            short[0].store(7, Ordering::Relaxed);
            assert!(!film.snapshot_f32_tile_row_into(ty, short));
            assert_eq!(short[0].load(Ordering::Relaxed), 7);
        }
    }

    #[test]
    fn f32_snapshots_round_trip_in_size() {
        let film = Film::new(3, 2);
        film.write_tile(0, |w| w.add(1, 1, [1.0, 2.0, 3.0], 0.5));
        let mut raw = vec![0.0f32; 3 * 2 * VALUES_PER_PIXEL];
        film.snapshot_f32(&mut raw);
        let back = FilmData::from_f32(3, 2, &raw).unwrap();
        let mut rounded = film.snapshot();
        for v in &mut rounded.values {
            *v = *v as f32 as f64;
        }
        assert_eq!(back, rounded);
        assert!(FilmData::from_f32(3, 3, &raw).is_none());
    }

    #[test]
    fn band_snapshots_equal_whole_snapshots() {
        let film = Film::new(70, 45);
        for tile in 0..film.tile_count() {
            film.write_tile(tile, |w| {
                for (x, y) in w.rect().pixels() {
                    w.add(x, y, [x as f32, y as f32, 1.0], 0.25);
                }
            });
        }
        let mut whole = vec![0.0f32; 70 * 45 * VALUES_PER_PIXEL];
        film.snapshot_f32(&mut whole);
        let mut joined = Vec::new();
        film.snapshot_f32_bands(&mut Vec::new(), |band| joined.extend_from_slice(band));
        assert_eq!(joined, whole);
    }

    #[test]
    fn snapshots_never_see_half_an_estimate() {
        // Writers add (1, 1, 1) estimates; a consistent pixel always has sum == count.
        let film = Film::new(64, 64);
        let done = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|s| {
            for t in 0..2 {
                let (film, done) = (&film, &done);
                s.spawn(move || {
                    for round in 0..300 {
                        let tile = (round + t) % film.tile_count();
                        film.write_tile(tile, |w| {
                            for (x, y) in w.rect().pixels() {
                                w.add(x, y, [1.0, 1.0, 1.0], 0.0);
                            }
                        });
                    }
                    done.store(true, Ordering::Relaxed);
                });
            }
            let mut checked = 0;
            while !done.load(Ordering::Relaxed) || checked < 5 {
                let snap = film.snapshot();
                for i in 0..snap.pixel_count() {
                    assert_eq!(snap.pixel(i)[0], snap.count(i));
                }
                checked += 1;
            }
        });
        assert_eq!(film.snapshot().total_count(), 600.0 * 1024.0);
    }
}
