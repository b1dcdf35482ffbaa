//! How a group's mask is cut into batches: by the pixels whose camera paths leave imphotons
//! (only they ask for light paths), estimated per tile by a primary-ray probe before the
//! first phase and from each tile's own imphotons in the phases after.
//!
//! A batch's light paths are matched to its *gathering* pixels rather than to all of its
//! pixels: a tile of background (camera rays that leave the scene) leaves no imphoton for a
//! light path to find, so a batch made of such tiles and scene tiles takes more tiles to reach
//! its share of gathering pixels, and every gathering pixel keeps about the same number of
//! light paths merging with it whatever the image shows. The estimates only size batches and
//! their light-path counts; they are fixed before a batch starts (at the meeting), so every
//! batch stays an unbiased estimate given the past.

use crate::film::Film;
use crate::world::World;
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};

/// Probe rays per tile side (8 × 8 per full tile).
const PROBE_GRID: u32 = 8;

/// One batch of a group's mask: mask entries `start..end`, and how many of their pixels are
/// expected to leave imphotons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Batch {
    pub start: usize,
    pub end: usize,
    pub gathering: u64,
}

/// Per tile, the pixels expected to leave imphotons: the probe's estimate, then the count of
/// the tile's last completed phase; never below one probe ray's share of the tile, so a thin
/// object between probe rays still draws light paths.
pub(super) struct TileGathering {
    per_tile: Vec<AtomicU32>,
    floor: Vec<u32>,
}

impl TileGathering {
    /// Every pixel of every tile gathers (what a render without a probe assumes).
    pub fn all_pixels(film: &Film) -> Self {
        let pixels = |t: usize| film.tile_rect(t).pixels().count() as u32;
        Self {
            per_tile: (0..film.tile_count())
                .map(|t| AtomicU32::new(pixels(t)))
                .collect(),
            floor: (0..film.tile_count())
                .map(|t| pixels(t).div_ceil(PROBE_GRID * PROBE_GRID).max(1))
                .collect(),
        }
    }

    /// Estimates from one primary ray per cell of an 8 × 8 grid over each tile (a hit on any
    /// surface counts as gathering), traced on `threads` threads. Returns the estimates and
    /// the rays traced.
    pub fn probe(world: &World, film: &Film, threads: usize) -> (Self, u64) {
        let estimates = Self::all_pixels(film);
        let cursor = AtomicUsize::new(0);
        let rays = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads.max(1))
                .map(|_| {
                    scope.spawn(|| {
                        let mut rays = 0u64;
                        loop {
                            let tile = cursor.fetch_add(1, Ordering::Relaxed);
                            if tile >= film.tile_count() {
                                break rays;
                            }
                            let (hits, samples) = probe_tile(world, film, tile);
                            rays += samples as u64;
                            let pixels = film.tile_rect(tile).pixels().count() as u64;
                            let estimate = (hits as u64 * pixels).div_ceil(samples.max(1) as u64);
                            estimates.per_tile[tile].store(estimate as u32, Ordering::Relaxed);
                        }
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or(0))
                .sum::<u64>()
        });
        (estimates, rays)
    }

    /// The estimate for `tile`.
    #[inline]
    pub fn estimate(&self, tile: u32) -> u64 {
        let t = tile as usize;
        self.per_tile[t].load(Ordering::Relaxed).max(self.floor[t]) as u64
    }

    /// What `tile`'s completed phase found: `gathering` of its pixels left imphotons.
    #[inline]
    pub fn record(&self, tile: u32, gathering: u32) {
        self.per_tile[tile as usize].store(gathering, Ordering::Relaxed);
    }
}

/// Primary rays through the centres of a grid of cells over `tile`: (hits, rays).
fn probe_tile(world: &World, film: &Film, tile: usize) -> (u32, u32) {
    let rect = film.tile_rect(tile);
    let (w, h) = (rect.x1 - rect.x0, rect.y1 - rect.y0);
    let (gx, gy) = (PROBE_GRID.min(w), PROBE_GRID.min(h));
    let mut hits = 0;
    for j in 0..gy {
        for i in 0..gx {
            let px = rect.x0 + (2 * i + 1) * w / (2 * gx);
            let py = rect.y0 + (2 * j + 1) * h / (2 * gy);
            let (o, d) = world.camera.generate_ray(px, py, [0.5, 0.5]);
            if world.intersect(o, d, f32::INFINITY).is_some() {
                hits += 1;
            }
        }
    }
    (hits, gx * gy)
}

/// Cuts `mask` into consecutive batches of about `target` gathering pixels (by `estimate`)
/// and at most `max_tiles` tiles each, as even as the cap allows. Every mask entry is in
/// exactly one batch; an empty mask has none.
pub(super) fn plan_batches(
    mask: &[u32],
    estimate: impl Fn(u32) -> u64,
    target: u64,
    max_tiles: usize,
) -> Vec<Batch> {
    let max_tiles = max_tiles.max(1);
    let total: u64 = mask.iter().map(|&t| estimate(t)).sum();
    let batches = total
        .div_ceil(target.max(1))
        .max(mask.len().div_ceil(max_tiles) as u64)
        .max(1);
    let mut plan = Vec::with_capacity(batches as usize + 1);
    let (mut start, mut gathering, mut cumulative) = (0, 0u64, 0u64);
    for (i, &tile) in mask.iter().enumerate() {
        let e = estimate(tile);
        gathering += e;
        cumulative += e;
        let share_reached = cumulative * batches >= total * (plan.len() as u64 + 1);
        if i + 1 - start == max_tiles || (share_reached && plan.len() as u64 + 1 < batches) {
            plan.push(Batch {
                start,
                end: i + 1,
                gathering,
            });
            (start, gathering) = (i + 1, 0);
        }
    }
    if start < mask.len() {
        plan.push(Batch {
            start,
            end: mask.len(),
            gathering,
        });
    }
    plan
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_partition(mask: &[u32], plan: &[Batch], max_tiles: usize) {
        let mut next = 0;
        for b in plan {
            assert_eq!(b.start, next, "{plan:?}");
            assert!(b.end > b.start && b.end - b.start <= max_tiles, "{plan:?}");
            next = b.end;
        }
        assert_eq!(next, mask.len(), "{plan:?}");
    }

    #[test]
    fn uniform_tiles_make_even_batches_of_the_target_size() {
        let mask: Vec<u32> = (0..200).collect();
        let plan = plan_batches(&mask, |_| 1024, 64 * 1024, 256);
        check_partition(&mask, &plan, 256);
        assert_eq!(plan.len(), 4, "{plan:?}");
        assert!(plan.iter().all(|b| b.end - b.start == 50), "{plan:?}");
        assert_eq!(plan.iter().map(|b| b.gathering).sum::<u64>(), 200 * 1024);
    }

    #[test]
    fn background_tiles_widen_a_batch_up_to_the_tile_cap() {
        // Every other tile sees nothing (its floor of 16 pixels): batches of about 64 tiles
        // worth of gathering pixels hold about twice the tiles.
        let mask: Vec<u32> = (0..512).collect();
        let estimate = |t: u32| if t.is_multiple_of(2) { 1024 } else { 16 };
        let plan = plan_batches(&mask, estimate, 64 * 1024, 256);
        check_partition(&mask, &plan, 256);
        let total: u64 = mask.iter().map(|&t| estimate(t)).sum();
        assert_eq!(plan.len() as u64, total.div_ceil(64 * 1024));
        for b in &plan {
            assert!((b.gathering as f64 - total as f64 / plan.len() as f64).abs() <= 1024.0);
        }
        // A mask of nothing but background is cut by the cap alone.
        let plan = plan_batches(&mask, |_| 16, 64 * 1024, 100);
        check_partition(&mask, &plan, 100);
        assert_eq!(plan.len(), 6);
    }

    #[test]
    fn a_small_or_empty_mask_is_one_batch_or_none() {
        assert!(plan_batches(&[], |_| 1024, 1024, 4).is_empty());
        let plan = plan_batches(&[7, 3], |_| 1024, 64 * 1024, 256);
        assert_eq!(
            plan,
            vec![Batch {
                start: 0,
                end: 2,
                gathering: 2048
            }]
        );
    }
}
