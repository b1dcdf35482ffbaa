//! Multi-threaded path tracing over the film's 32×32 tiles in passes, until a sample count, a time
//! limit or a stop request.

use super::RenderControl;
use crate::film::Film;
use crate::integrator::{PathSettings, path_sample};
use crate::util::Counters;
use crate::world::World;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// What to render and when to stop.
#[derive(Clone, Debug)]
pub struct PathJob {
    pub settings: PathSettings,
    pub threads: usize,
    pub seed: u64,
    /// Samples per pixel to reach (`None`: until time or stop).
    pub spp: Option<u32>,
    pub time: Option<Duration>,
    /// Samples per pixel per tile visit: more means less scheduling, coarser stopping.
    pub spp_per_pass: u32,
    /// Sample number of this run's first sample (resume, or several processes on one film).
    pub first_sample: u64,
    /// Sample numbers step by this (the number of processes rendering one film), so that
    /// processes interleave one sequence; 1 for a single process.
    pub sample_stride: u64,
}

/// A progress report, sent about every 200 ms and once at the end.
#[derive(Clone, Debug)]
pub struct PathProgress {
    pub elapsed: Duration,
    pub counters: Counters,
    /// Fraction of the sample target done (0 when running to a time limit only).
    pub fraction: f64,
    /// Complete passes over the image.
    pub passes: u64,
    pub done: bool,
}

/// Renders into `film`; returns the final progress (counters and time).
pub fn render_path(
    world: &World,
    film: &Film,
    job: &PathJob,
    control: &RenderControl,
    progress: &mut dyn FnMut(&PathProgress),
) -> PathProgress {
    let tiles = film.tile_count() as u64;
    let spp_per_pass = job.spp_per_pass.max(1);
    let total_passes = job.spp.map(|s| s.div_ceil(spp_per_pass) as u64);
    let next_item = AtomicU64::new(0);
    let items_done = AtomicU64::new(0);
    let totals = Mutex::new(Counters::default());
    let start = Instant::now();
    let expired = || job.time.is_some_and(|t| start.elapsed() >= t) || control.stop_requested();

    let report = |totals: &Mutex<Counters>, done: bool| {
        let counters = *totals.lock().unwrap_or_else(|e| e.into_inner());
        let items = items_done.load(Ordering::Relaxed);
        PathProgress {
            elapsed: start.elapsed(),
            counters,
            fraction: total_passes.map_or(0.0, |p| items as f64 / (p * tiles) as f64),
            passes: items / tiles,
            done,
        }
    };

    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..job.threads.max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut local = Counters::default();
                    let mut estimates: Vec<(u32, u32, [f32; 3])> = Vec::with_capacity(1024);
                    loop {
                        if expired() {
                            break;
                        }
                        let item = next_item.fetch_add(1, Ordering::Relaxed);
                        let pass = item / tiles;
                        if total_passes.is_some_and(|p| pass >= p) {
                            break;
                        }
                        let tile = (item % tiles) as usize;
                        let samples = match job.spp {
                            Some(spp) => spp_per_pass.min(spp - (pass as u32 * spp_per_pass)),
                            None => spp_per_pass,
                        };
                        // Render into a private buffer, then hold the tile only to add:
                        // snapshots never wait for a tile's rendering.
                        estimates.clear();
                        for (px, py) in film.tile_rect(tile).pixels() {
                            for s in 0..samples {
                                let index = job.first_sample
                                    + (pass * spp_per_pass as u64 + s as u64)
                                        * job.sample_stride.max(1);
                                if let Some(rgb) = path_sample(
                                    world,
                                    &job.settings,
                                    px,
                                    py,
                                    index,
                                    job.seed,
                                    &mut local,
                                ) {
                                    estimates.push((px, py, rgb));
                                }
                            }
                        }
                        film.write_tile(tile, |tw| {
                            for &(px, py, rgb) in &estimates {
                                tw.add(px, py, rgb, 0.0);
                            }
                        });
                        items_done.fetch_add(1, Ordering::Relaxed);
                        // Publish counters per tile: a lock every few milliseconds, not per sample.
                        *totals.lock().unwrap_or_else(|e| e.into_inner()) +=
                            std::mem::take(&mut local);
                    }
                    *totals.lock().unwrap_or_else(|e| e.into_inner()) += local;
                })
            })
            .collect();
        while !workers.iter().all(|w| w.is_finished()) {
            std::thread::sleep(Duration::from_millis(50));
            if start.elapsed().as_millis() % 200 < 50 {
                progress(&report(&totals, false));
            }
        }
    });
    let last = report(&totals, true);
    progress(&last);
    last
}
