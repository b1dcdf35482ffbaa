//! Levels 1 and 2 of the imphoton method inside one process, and the single-level baseline.
//!
//! Level 1: the T threads of a *group* share a mask (a random subset of the image's 32×32
//! tiles) and one imphoton map; they take work by atomic cursors and meet at barriers between
//! the backward pass, the map build, the forward pass and the resolve. A group renders its
//! mask's part of a phase in *batches* of about [`ImphotonJob::batch_tiles`] tiles' worth of
//! pixels that leave imphotons (at most four times that many tiles, see [`super::batches`]),
//! each with its own map and `N · (batch's gathering pixels / image pixels)` light paths, so
//! that a map stays cache-sized and a batch short whatever the image size (the paper's
//! level-1 masks), and pixels that see no surface (background) ask for no light paths. Every
//! pixel still gets one estimate per phase, at the phase's radius and wavelengths.
//! (Issue 21 refines DESIGN.md §2, where a group's mask is one unit of a phase: the mask is
//! now rendered in these bounded batches.)
//!
//! With several processes (level 3), node k of N starts its masks' tile order k/N of the way
//! round the order every node shares, so the nodes' first phases cover the image together
//! rather than the same tiles first.
//!
//! A stop request or an abort is honoured within a work unit (8 rows of a tile, or a
//! forward-pass chunk of at most [`PATH_CHUNK_MAX`] light paths): the batch in progress is dropped — none of it reaches the film — and batches the
//! phase completed before it keep their estimates (one more for their pixels).
//!
//! Level 2: G groups run on their own between *meetings*; every R phases all threads meet,
//! the tiles are shuffled and dealt anew, and the stop decision is taken. A light path of any
//! group gathers into every map of the same phase that is published once its chunk of paths
//! has been traced (a chunk traces first, then gathers its light vertices sorted in space);
//! each map counts the light paths that queried it and normalises by that count. A
//! group closes its map when its forward pass ends: it marks the map closing and waits until
//! no querier holds it, so no contribution is lost or counted twice. What a merge adds goes to
//! the merging thread's own lane of sums ([`GatherLanes`], issue 17's per-group accumulation,
//! taken one step further: per thread), which the map's owner sums (and zeroes) when it
//! resolves; during a forward pass no two threads write one cache line of sums, and a merge
//! adds without a locked instruction.
//!
//! Single-level baseline: one group of all threads over the whole image, tiles in order, one
//! map, barriers across every thread — the scheme the paper compares against, with the same
//! kernels and work units.

use super::RenderControl;
use super::affinity::Affinity;
use super::barrier::PhaseBarrier;
use super::batches::{Batch, TileGathering, plan_batches};
use crate::film::Film;
use crate::imphoton::{Imphoton, ImphotonMap, SECONDARY_TERMINATED};
use crate::integrator::{
    DeltaTally, Estimator, GatherPoint, Moments, PhaseParams, RadiusSchedule, Transport,
    backward_pixel, forward_path, gather_contribution, gather_normalisation, gathered_estimate,
    radius_bias_per_delta,
};
use crate::lights::EmissionSelection;
use crate::sampling::SamplerKind;
use crate::spectral::luminance_of_rgb;
use crate::util::{AtomicF32, Counters, Rng, morton_cell_key};
use crate::world::World;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How a process organises its threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Groups with random tile masks and cross-map gathering (levels 1–2; level 3 adds
    /// processes on top).
    ThreeLevel,
    /// One tile queue, one map, global barriers.
    SingleLevel,
}

/// Everything that defines an imphoton render in one process.
#[derive(Clone, Debug)]
pub struct ImphotonJob {
    pub mode: Mode,
    pub groups: usize,
    pub threads_per_group: usize,
    /// Phases between meetings (R).
    pub sync_every: u64,
    /// Light paths per phase for the whole process (split among the groups) if every pixel
    /// left an imphoton; a phase traces this times the share of pixels that do.
    pub photons_per_phase: u64,
    pub camera_paths: u32,
    pub max_depth: u32,
    pub seed: u64,
    pub radius: RadiusSchedule,
    /// Number of the first phase (1, or later when resuming).
    pub first_phase: u64,
    /// This process renders phases `first_phase + j·phase_stride + phase_offset`, j = 0, 1, …:
    /// with one process per node, node k of N takes stride N and offset k, so the merged
    /// render has the phase numbers (radii, wavelengths) of a single process rendering them all.
    pub phase_stride: u64,
    pub phase_offset: u64,
    /// Stop after this many phases (counted from `first_phase`).
    pub phases: Option<u64>,
    pub time: Option<Duration>,
    /// Pin threads to distinct CPUs when there are enough.
    pub pin_threads: bool,
    /// Kinds of transport to simulate (see the `effects` room).
    pub transport: Transport,
    /// How camera and light paths are combined.
    pub estimator: Estimator,
    /// Adapt the light paths' choice of emitters at every meeting to what their merges
    /// carried (otherwise by power, as next-event estimation).
    pub adapt_emission: bool,
    /// Tiles' worth of gathering pixels a group renders in one batch of a phase
    /// ([`DEFAULT_BATCH_TILES`]; a batch holds at most [`BATCH_TILE_CAP`] times as many tiles).
    pub batch_tiles: usize,
    /// Which sequence paths draw from, and the key of its scrambles (shared by the processes
    /// and resumed runs of one render; see [`crate::sampling::PathSampler`]).
    pub sampler: SamplerKind,
    pub sequence_seed: u64,
}

/// Tiles per batch by default: 64 tiles are 65 536 pixels, an imphoton map of about 3.4 MB,
/// the whole of a 256² image; larger images are rendered in batches of this size.
pub const DEFAULT_BATCH_TILES: usize = 64;

/// A batch takes more tiles where some of its pixels see no surface, up to this many times
/// [`ImphotonJob::batch_tiles`] (its accumulators and map capacity are sized for that).
pub const BATCH_TILE_CAP: usize = 4;

/// A progress report from the render (about every 200 ms, and once at the end).
#[derive(Clone, Debug, Default)]
pub struct ImphotonProgress {
    pub elapsed: Duration,
    /// Phases every pixel has completed.
    pub phases: u64,
    pub counters: Counters,
    pub radius: f32,
    /// Imphotons stored in the last phase, summed over groups.
    pub map_len: usize,
    /// Bytes per imphoton of the maps at full capacity.
    pub map_bytes_per_imphoton: f64,
    /// Bytes of the groups' maps and their per-batch accumulators (not the film).
    pub map_bytes: usize,
    /// CPUs the threads were pinned to (empty if unpinned).
    pub pinned: Vec<usize>,
    /// Probability with which light paths pick each emission group now.
    pub emission: Vec<f32>,
    pub done: bool,
}

/// Map slot states, kept with the phase number in one atomic word: `phase << 2 | state`.
const IDLE: u64 = 0;
const PUBLISHED: u64 = 1;
const CLOSING: u64 = 2;

/// A group's map, the sums its imphotons gather, and the protocol that lets other groups
/// query it.
struct MapSlot {
    map: ImphotonMap,
    state: AtomicU64,
    holders: AtomicU32,
    /// Light paths that were tested against this map in the current batch.
    tested: AtomicU64,
    /// Per pixel of the batch (indexed by tile slot × 1024 + row × 32 + column): the direct
    /// estimate (RGB) and the camera paths' delta part (luminance). Its gathered sums are in
    /// the [`GatherLanes`].
    direct: Vec<[AtomicF32; 4]>,
    /// Imphotons left by each tile slot's camera paths in the current batch.
    slot_imphotons: Vec<AtomicU32>,
}

impl MapSlot {
    fn new(batch_pixels: usize, capacity: usize, glossy: bool) -> Self {
        Self {
            // Glossy imphotons need 12 bytes more each; a scene without them does not pay.
            map: if glossy {
                ImphotonMap::with_glossy(capacity)
            } else {
                ImphotonMap::new(capacity)
            },
            state: AtomicU64::new(IDLE),
            holders: AtomicU32::new(0),
            tested: AtomicU64::new(0),
            direct: (0..batch_pixels).map(|_| Default::default()).collect(),
            slot_imphotons: (0..batch_pixels.div_ceil(TILE_PIXELS))
                .map(|_| AtomicU32::new(0))
                .collect(),
        }
    }

    fn memory_bytes(&self) -> usize {
        (self.map.capacity() as f64 * self.map.bytes_per_imphoton()) as usize
            + self.direct.len() * size_of::<[AtomicF32; 4]>()
            + self.slot_imphotons.len() * size_of::<AtomicU32>()
    }
}

impl MapSlot {
    /// Takes a reference to the map if it is published for `phase`.
    #[inline]
    fn try_acquire(&self, phase: u64) -> bool {
        let want = phase << 2 | PUBLISHED;
        if self.state.load(Ordering::Acquire) != want {
            return false;
        }
        self.holders.fetch_add(1, Ordering::SeqCst);
        // SYNC POINT: pairs with `close` (store state, then read holders): either the owner
        // sees this holder, or this querier sees the map closing.
        if self.state.load(Ordering::SeqCst) != want {
            self.holders.fetch_sub(1, Ordering::Release);
            return false;
        }
        true
    }

    #[inline]
    fn release(&self) {
        self.holders.fetch_sub(1, Ordering::Release);
    }

    /// Stops new queries and waits for the current ones; returns the light paths tested.
    fn close(&self, phase: u64) -> u64 {
        self.state.store(phase << 2 | CLOSING, Ordering::SeqCst);
        let mut spins = 0u32;
        while self.holders.load(Ordering::SeqCst) != 0 {
            spins += 1;
            if spins < 128 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        let tested = self.tested.load(Ordering::Acquire);
        self.state.store(phase << 2 | IDLE, Ordering::Release);
        tested
    }
}

/// The gathered sums of every map's batch pixels (RGB, then the luminance gathered within
/// r/√2), in lanes: one per render thread where memory allows ([`GATHER_LANES_BUDGET`]), so
/// that a merge adds with a plain load and store; else as many lanes as fit, each shared by
/// a run of consecutive threads (a group's, where there are at least as many lanes as groups,
/// so no two groups write one lane), which add by compare-and-swap. A lock-prefixed add per
/// channel and merge cost 10–20 % of a Cornell-box phase on one thread (Intel Xeon), and
/// between cores it bounces the pixel's cache line as well. Lane `l` holds map `m`'s pixel
/// `p` at `m · batch_pixels + p`; the map's owner sums the lanes when it resolves, after the
/// map closed (every querier released it), and zeroes them before the map is published again.
struct GatherLanes {
    lanes: Vec<Vec<[AtomicF32; 4]>>,
    threads: usize,
    batch_pixels: usize,
}

/// Most bytes the gather lanes may take; beyond it, fewer lanes than threads.
const GATHER_LANES_BUDGET: usize = 256 << 20;

impl GatherLanes {
    /// Lanes for `threads` threads gathering into `maps` maps of `batch_pixels` pixels: one
    /// per thread if they take at most `budget` bytes, else as many as fit (at least one).
    fn new(threads: usize, maps: usize, batch_pixels: usize, budget: usize) -> Self {
        let per_lane = maps * batch_pixels;
        let lane_bytes = (per_lane * size_of::<[AtomicF32; 4]>()).max(1);
        let lanes = (budget / lane_bytes).clamp(1, threads.max(1));
        Self {
            lanes: (0..lanes)
                .map(|_| (0..per_lane).map(|_| Default::default()).collect())
                .collect(),
            threads: threads.max(1),
            batch_pixels,
        }
    }

    /// Whether each thread has its own lane.
    #[inline]
    fn exclusive(&self) -> bool {
        self.lanes.len() == self.threads
    }

    /// Thread `thread`'s lane.
    fn lane(&self, thread: usize) -> &[[AtomicF32; 4]] {
        let l = (thread % self.threads) * self.lanes.len() / self.threads;
        &self.lanes[l]
    }

    /// Adds `sums` to `lane` at map `map`'s pixel `pixel`.
    #[inline]
    fn add(&self, lane: &[[AtomicF32; 4]], map: usize, pixel: u32, sums: [f32; 4]) {
        let Some(acc) = lane.get(map * self.batch_pixels + pixel as usize) else {
            return;
        };
        let exclusive = self.exclusive();
        for (a, v) in acc.iter().zip(sums) {
            if v == 0.0 {
                continue;
            }
            if exclusive {
                a.store(a.load() + v);
            } else {
                a.add(v);
            }
        }
    }

    /// Map `map`'s pixel `pixel`, summed over the lanes, which are left at zero.
    #[inline]
    fn take(&self, map: usize, pixel: u32) -> [f32; 4] {
        let index = map * self.batch_pixels + pixel as usize;
        let mut sums = [0.0f32; 4];
        for lane in &self.lanes {
            if let Some(acc) = lane.get(index) {
                for (s, a) in sums.iter_mut().zip(acc) {
                    *s += a.load();
                    a.store(0.0);
                }
            }
        }
        sums
    }

    fn memory_bytes(&self) -> usize {
        self.lanes.iter().map(|l| l.len()).sum::<usize>() * size_of::<[AtomicF32; 4]>()
    }
}

/// Per-group shared state.
struct Group {
    slot: MapSlot,
    barrier: PhaseBarrier,
    /// Tiles of the current mask, and their batches.
    mask: Mutex<(Vec<u32>, Vec<Batch>)>,
    backward_cursor: AtomicU64,
    forward_cursor: AtomicU64,
    resolve_cursor: AtomicU64,
    /// Normalisation 1/(π r² N) of the phase being resolved, f32 bits.
    resolve_scale: AtomicU32,
    /// Set by any thread that stopped a pass early on an abort; sticky, as aborts end renders.
    aborted: AtomicBool,
    totals: Mutex<Counters>,
    phases_done: AtomicU64,
}

/// Process-wide shared state.
struct Shared<'a> {
    world: &'a World,
    film: &'a Film,
    job: &'a ImphotonJob,
    groups: Vec<Group>,
    gather_lanes: GatherLanes,
    meeting: PhaseBarrier,
    stop_decided: AtomicBool,
    interval: AtomicU64,
    start: Instant,
    control: &'a RenderControl,
    /// Per tile, the pixels expected to leave imphotons (sizes batches and their light paths).
    gathering: TileGathering,
    /// Tiles' worth of gathering pixels per batch, and the most tiles a batch may hold.
    batch_target: u64,
    batch_cap: usize,
    /// How light paths pick emission groups in the current interval (set at meetings), and
    /// what every thread's light paths carried so far.
    emission: Mutex<EmissionSelection>,
    emission_tally: Mutex<EmissionTally>,
    /// Per pixel, whether it sees a delta surface ([`crate::integrator::pixel_sees_delta_surface`]),
    /// found the first time the pixel is rendered ([`DELTA_VIEW_UNKNOWN`] until then), and
    /// per [`DELTA_BLOCK`]² block of pixels its [`DeltaTally`] (fields at the `TALLY_*`
    /// places); both empty where the world has no delta surface. A block lies in one
    /// backward strip, which one thread renders in a phase, and one tile, which one thread
    /// resolves; phases and passes are ordered by barriers: plain loads and stores.
    delta_view: Vec<AtomicU8>,
    delta_tallies: Vec<[AtomicF32; TALLY_FIELDS]>,
}

const DELTA_VIEW_UNKNOWN: u8 = u8::MAX;
/// Where a block's [`DeltaTally`] fields lie: the backward pass writes the delta part's
/// samples (camera paths' at `TALLY_CAMERA`, chains' at `TALLY_CHAIN`: sum, sum of squares,
/// count) and the chains' spread within pixels, the resolve pass the rest of the estimates
/// (`TALLY_REST`).
const TALLY_CAMERA: usize = 0;
const TALLY_CHAIN: usize = 3;
const TALLY_REST: usize = 6;
const TALLY_WITHIN_SQ: usize = 9;
const TALLY_WITHIN_DOF: usize = 10;
const TALLY_FIELDS: usize = 11;
/// Edge in pixels of the blocks whose delta tallies decide their delta chains: a backward
/// strip's height, so a strip holds whole blocks.
const DELTA_BLOCK: u32 = STRIP_ROWS;

impl Shared<'_> {
    /// Whether pixel (`px`, `py`) sees a delta surface (two threads finding that at once find
    /// the same: fixed rays decide).
    #[inline]
    fn sees_delta(&self, px: u32, py: u32) -> bool {
        let Some(view) = self.delta_view.get((py * self.film.width() + px) as usize) else {
            return false;
        };
        match view.load(Ordering::Relaxed) {
            DELTA_VIEW_UNKNOWN => {
                let sees = crate::integrator::pixel_sees_delta_surface(self.world, px, py);
                view.store(sees as u8, Ordering::Relaxed);
                sees
            }
            v => v != 0,
        }
    }

    #[inline]
    fn delta_block(&self, px: u32, py: u32) -> usize {
        let blocks_per_row = self.film.width().div_ceil(DELTA_BLOCK);
        ((py / DELTA_BLOCK) * blocks_per_row + px / DELTA_BLOCK) as usize
    }

    /// The tally of the block holding pixel (`px`, `py`), as earlier phases left it.
    #[inline]
    fn delta_tally(&self, px: u32, py: u32) -> DeltaTally {
        let Some(t) = self.delta_tallies.get(self.delta_block(px, py)) else {
            return DeltaTally::default();
        };
        let moments = |at: usize| Moments {
            sum: t[at].load(),
            sum_sq: t[at + 1].load(),
            n: t[at + 2].load(),
        };
        DeltaTally {
            camera: moments(TALLY_CAMERA),
            chain: moments(TALLY_CHAIN),
            rest: moments(TALLY_REST),
            within_sq: t[TALLY_WITHIN_SQ].load(),
            within_dof: t[TALLY_WITHIN_DOF].load(),
        }
    }

    /// Stores the delta-part samples and within-pixel spread of `tally` (the backward pass's)
    /// for the block holding pixel (`px`, `py`).
    #[inline]
    fn store_delta_samples(&self, px: u32, py: u32, tally: &DeltaTally) {
        let Some(t) = self.delta_tallies.get(self.delta_block(px, py)) else {
            return;
        };
        for (at, m) in [(TALLY_CAMERA, &tally.camera), (TALLY_CHAIN, &tally.chain)] {
            t[at].store(m.sum);
            t[at + 1].store(m.sum_sq);
            t[at + 2].store(m.n);
        }
        t[TALLY_WITHIN_SQ].store(tally.within_sq);
        t[TALLY_WITHIN_DOF].store(tally.within_dof);
    }

    /// Adds the rest of pixel (`px`, `py`)'s estimate of a phase (luminance `y`: all but its
    /// delta part) to its block's tally, if it sees a delta surface (the resolve pass's
    /// part; one thread resolves a tile).
    #[inline]
    fn add_delta_rest(&self, px: u32, py: u32, y: f32) {
        let index = (py * self.film.width() + px) as usize;
        if self
            .delta_view
            .get(index)
            .map(|v| v.load(Ordering::Relaxed))
            != Some(1)
        {
            return;
        }
        if let Some(t) = self.delta_tallies.get(self.delta_block(px, py)) {
            t[TALLY_REST].add(y);
            t[TALLY_REST + 1].add(y * y);
            t[TALLY_REST + 2].add(1.0);
        }
    }
}

/// Backward-pass work unit: 8 rows of a tile.
const STRIP_ROWS: u32 = 8;
/// Light paths per forward-pass chunk, at least and at most: a chunk's light vertices are
/// gathered together, sorted in space, and it holds its maps while it gathers.
const PATH_CHUNK_MIN: u64 = 256;
const PATH_CHUNK_MAX: u64 = 1 << 16;
/// Chunks per thread of a batch at least where a group has several threads, so that they
/// finish its forward pass close together; a group of one thread takes its batch in as few
/// chunks as the size bound allows, since every chunk gathers into the maps that are open
/// when its paths are traced, and after all of them more of the other groups' maps are.
const CHUNKS_PER_THREAD: u64 = 2;

/// Light paths per forward-pass chunk for a batch of `light_paths` shared by `threads`.
/// Larger chunks sort more light vertices together (better cache reuse in the gathers);
/// smaller ones balance the threads' ends of the pass.
fn forward_chunk(light_paths: u64, threads: usize) -> u64 {
    let chunks = if threads <= 1 {
        1
    } else {
        threads as u64 * CHUNKS_PER_THREAD
    };
    (light_paths / chunks).clamp(PATH_CHUNK_MIN, PATH_CHUNK_MAX)
}

/// Pixels of a full tile.
const TILE_PIXELS: usize = (crate::film::TILE * crate::film::TILE) as usize;

/// Deals the image's tiles to the groups: shuffled for three-level, in order for the baseline.
/// Node `node` of `nodes` starts `node/nodes` of the way round the order (all nodes of a
/// render share the seed), so the nodes' phases reach different tiles first.
fn deal_masks(
    tiles: usize,
    groups: usize,
    mode: Mode,
    seed: u64,
    meeting: u64,
    (node, nodes): (u64, u64),
) -> Vec<Vec<u32>> {
    let mut order: Vec<u32> = (0..tiles as u32).collect();
    if mode == Mode::ThreeLevel {
        Rng::keyed(&[seed, meeting, 0x4D41_534B]).shuffle(&mut order);
    }
    let nodes = nodes.max(1);
    order.rotate_left((tiles as u64 * (node % nodes) / nodes) as usize);
    let mut masks = vec![Vec::with_capacity(tiles / groups + 1); groups];
    for (i, t) in order.into_iter().enumerate() {
        masks[i % groups].push(t);
    }
    masks
}

/// Renders phases into `film` until the job's limits, a stop request or an abort (both
/// honoured within a work unit; the batch in progress is dropped). Returns the final progress.
pub fn render_imphoton(
    world: &World,
    film: &Film,
    job: &ImphotonJob,
    control: &RenderControl,
    progress: &mut dyn FnMut(&ImphotonProgress),
) -> ImphotonProgress {
    let groups = match job.mode {
        Mode::ThreeLevel => job.groups.max(1),
        Mode::SingleLevel => 1,
    };
    let tpg = match job.mode {
        Mode::ThreeLevel => job.threads_per_group.max(1),
        Mode::SingleLevel => (job.groups * job.threads_per_group).max(1),
    };
    let tiles = film.tile_count();
    let batch_cap = tiles
        .div_ceil(groups)
        .min(job.batch_tiles.max(1) * BATCH_TILE_CAP);
    let batch_pixels = batch_cap * TILE_PIXELS;
    let glossy_imphotons = world
        .materials
        .iter()
        .any(|m| m.gathers() && !m.is_lambertian());
    let capacity = if job.transport.needs_light_paths() {
        batch_pixels * job.camera_paths as usize
    } else {
        1
    };
    let (gathering, probe_rays) = if job.transport.needs_light_paths() {
        // Found once per world, here rather than inside the first phase's backward pass.
        world.boundaries();
        TileGathering::probe(world, film, groups * tpg)
    } else {
        (TileGathering::all_pixels(film), 0)
    };
    let delta_surfaces =
        job.transport.camera_specular && world.materials.iter().any(|m| m.is_delta());
    let (delta_pixels, delta_blocks) = if delta_surfaces {
        let blocks = film.width().div_ceil(DELTA_BLOCK) * film.height().div_ceil(DELTA_BLOCK);
        (film.pixel_count(), blocks as usize)
    } else {
        (0, 0)
    };
    let shared = Shared {
        world,
        film,
        job,
        groups: (0..groups)
            .map(|_| Group {
                slot: MapSlot::new(batch_pixels, capacity, glossy_imphotons),
                barrier: PhaseBarrier::new(tpg),
                mask: Mutex::new((Vec::new(), Vec::new())),
                backward_cursor: AtomicU64::new(0),
                forward_cursor: AtomicU64::new(0),
                resolve_cursor: AtomicU64::new(0),
                resolve_scale: AtomicU32::new(0),
                aborted: AtomicBool::new(false),
                totals: Mutex::new(Counters::default()),
                phases_done: AtomicU64::new(0),
            })
            .collect(),
        gather_lanes: GatherLanes::new(groups * tpg, groups, batch_pixels, GATHER_LANES_BUDGET),
        meeting: PhaseBarrier::new(groups * tpg),
        stop_decided: AtomicBool::new(false),
        interval: AtomicU64::new(0),
        start: Instant::now(),
        control,
        gathering,
        batch_target: (job.batch_tiles.max(1) * TILE_PIXELS) as u64,
        batch_cap,
        emission: Mutex::new(world.lights.selection_by_power()),
        emission_tally: Mutex::new(EmissionTally::new(world.lights.group_count())),
        delta_view: (0..delta_pixels)
            .map(|_| AtomicU8::new(DELTA_VIEW_UNKNOWN))
            .collect(),
        delta_tallies: (0..delta_blocks).map(|_| Default::default()).collect(),
    };
    // The probe's rays are part of the render's work.
    shared.groups[0]
        .totals
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .rays += probe_rays;
    let affinity = if job.pin_threads {
        Affinity::current()
    } else {
        Affinity::unpinned(groups * tpg)
    };
    let pinned = Mutex::new(Vec::new());

    let report = |done: bool| {
        let mut counters = Counters::default();
        let mut phases = u64::MAX;
        for g in &shared.groups {
            counters += *g.totals.lock().unwrap_or_else(|e| e.into_inner());
            phases = phases.min(g.phases_done.load(Ordering::Relaxed));
        }
        let phase = job.first_phase + phases.saturating_sub(1);
        let mut cpus: Vec<usize> = pinned.lock().unwrap_or_else(|e| e.into_inner()).clone();
        cpus.sort_unstable();
        ImphotonProgress {
            elapsed: shared.start.elapsed(),
            phases,
            counters,
            radius: job.radius.radius(phase.max(1)),
            map_len: shared.groups.iter().map(|g| g.slot.map.len()).sum(),
            map_bytes_per_imphoton: shared.groups[0].slot.map.bytes_per_imphoton(),
            map_bytes: shared
                .groups
                .iter()
                .map(|g| g.slot.memory_bytes())
                .sum::<usize>()
                + shared.gather_lanes.memory_bytes(),
            pinned: cpus,
            emission: {
                let selection = shared.emission.lock().unwrap_or_else(|e| e.into_inner());
                (0..selection.len())
                    .map(|g| selection.probability(g))
                    .collect()
            },
            done,
        }
    };

    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..groups * tpg)
            .map(|global| {
                let (shared, affinity, pinned) = (&shared, &affinity, &pinned);
                scope.spawn(move || {
                    if let Some(cpu) = affinity.pin_current_thread(global, groups * tpg) {
                        pinned.lock().unwrap_or_else(|e| e.into_inner()).push(cpu);
                    }
                    worker_thread(shared, global / tpg, global % tpg, tpg, global == 0);
                })
            })
            .collect();
        let mut last = Instant::now();
        while !handles.iter().all(|h| h.is_finished()) {
            std::thread::sleep(Duration::from_millis(20));
            if last.elapsed() >= Duration::from_millis(200) {
                last = Instant::now();
                progress(&report(false));
            }
        }
    });
    let last = report(true);
    progress(&last);
    last
}

/// The life of one worker thread: meetings, and R phases of its group between them.
fn worker_thread(shared: &Shared, g: usize, t: usize, tpg: usize, process_leader: bool) {
    let job = shared.job;
    let group = &shared.groups[g];
    let mut local = ThreadLocal {
        imphotons: Vec::with_capacity(group.slot.map.capacity() / tpg + 1024),
        counters: Counters::default(),
        emission: EmissionTally::new(shared.world.lights.group_count()),
        gather_points: Vec::new(),
        gather_order: Vec::new(),
        gather_sorted: Vec::new(),
    };
    let mut mask: (Vec<u32>, Vec<Batch>) = (Vec::new(), Vec::new());
    let mut emission = shared.world.lights.selection_by_power();
    loop {
        // Meeting: every thread of every group.
        local.counters.ns_barrier += shared.meeting.wait();
        if process_leader {
            let interval = shared.interval.load(Ordering::Relaxed);
            let phases_done = interval * job.sync_every;
            let stop = shared.control.stop_requested()
                || job.phases.is_some_and(|p| phases_done >= p)
                || job
                    .time
                    .is_some_and(|limit| shared.start.elapsed() >= limit);
            shared.stop_decided.store(stop, Ordering::Relaxed);
            if !stop {
                let masks = deal_masks(
                    shared.film.tile_count(),
                    shared.groups.len(),
                    job.mode,
                    job.seed,
                    interval,
                    (job.phase_offset, job.phase_stride),
                );
                for (grp, m) in shared.groups.iter().zip(masks) {
                    let plan = plan_batches(
                        &m,
                        |tile| shared.gathering.estimate(tile),
                        shared.batch_target,
                        shared.batch_cap,
                    );
                    *grp.mask.lock().unwrap_or_else(|e| e.into_inner()) = (m, plan);
                }
                if job.adapt_emission {
                    let tally = shared
                        .emission_tally
                        .lock()
                        .unwrap_or_else(|e| e.into_inner());
                    if let Some(next) = tally.selection(&shared.world.lights.power_shares()) {
                        *shared.emission.lock().unwrap_or_else(|e| e.into_inner()) = next;
                    }
                }
            }
        }
        local.counters.ns_barrier += shared.meeting.wait();
        if shared.stop_decided.load(Ordering::Relaxed) {
            break;
        }
        mask.clone_from(&group.mask.lock().unwrap_or_else(|e| e.into_inner()));
        emission.clone_from(&shared.emission.lock().unwrap_or_else(|e| e.into_inner()));
        let interval = shared.interval.load(Ordering::Relaxed);
        let mut phases_in_interval = job.sync_every;
        if let Some(p) = job.phases {
            phases_in_interval = phases_in_interval.min(p - interval * job.sync_every);
        }
        for k in 0..phases_in_interval {
            let local_phase = interval * job.sync_every + k;
            let phase = job.first_phase + local_phase * job.phase_stride.max(1) + job.phase_offset;
            let completed = run_phase(
                shared,
                g,
                t,
                tpg,
                phase,
                (&mask.0, &mask.1),
                &emission,
                &mut local,
            );
            if t == 0 && completed {
                group.phases_done.fetch_add(1, Ordering::Relaxed);
            }
            *group.totals.lock().unwrap_or_else(|e| e.into_inner()) +=
                std::mem::take(&mut local.counters);
            if !completed {
                break;
            }
        }
        shared
            .emission_tally
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .add(&local.emission);
        local.emission.clear();
        // The process leader advances the interval between the two meeting barriers of the
        // next meeting; everyone has read it by then.
        local.counters.ns_barrier += shared.meeting.wait();
        if process_leader {
            shared.interval.fetch_add(1, Ordering::Relaxed);
        }
    }
    *group.totals.lock().unwrap_or_else(|e| e.into_inner()) += local.counters;
}

/// One phase of group `g`, as seen by its thread `t`: per batch of its mask, the four passes
/// between the group's barriers. Returns false if the phase was cut short (the batch in
/// progress dropped): every thread of the group returns the same.
#[allow(clippy::too_many_arguments)]
fn run_phase(
    shared: &Shared,
    g: usize,
    t: usize,
    tpg: usize,
    phase: u64,
    (mask, batches): (&[u32], &[Batch]),
    emission: &EmissionSelection,
    local: &mut ThreadLocal,
) -> bool {
    let job = shared.job;
    let film = shared.film;
    let group = &shared.groups[g];
    let image_pixels = film.pixel_count().max(1) as f64;
    for (b, batch) in batches.iter().enumerate() {
        let tiles = &mask[batch.start..batch.end];
        // Light paths matched to the pixels of the batch that leave imphotons.
        let light_paths = ((job.photons_per_phase as f64 * batch.gathering as f64 / image_pixels)
            .ceil() as u64)
            .max(1);
        let mut params = PhaseParams::new(
            job.seed,
            phase,
            job.radius.radius(phase),
            job.camera_paths,
            job.max_depth,
            emission,
        );
        params.transport = job.transport;
        params.estimator = job.estimator;
        params.sampler = job.sampler;
        params.sequence_seed = job.sequence_seed;
        // The merge density's N: every group's batch queries the maps of the others.
        params.light_paths = (light_paths * shared.groups.len() as u64) as f32;
        let run = PhaseRun {
            shared,
            group,
            g,
            t,
            tpg,
            phase,
            tiles,
            stream: (g as u64) << 32 | b as u64,
            light_paths,
            params,
        };
        run.backward_pass(local);
        // Without light paths (no indirect light, no caustics) there is no map to build and
        // no forward pass: the phase estimate is its direct part.
        let needs_light = job.transport.needs_light_paths();
        if needs_light {
            run.build_map(local);
            run.forward_pass(local);
        }
        run.resolve(needs_light, &mut local.counters);
        if group.aborted.load(Ordering::Relaxed) {
            return false;
        }
    }
    true
}

/// What a thread keeps between phases: its imphotons of the phase, counters, and what its
/// light paths carried per emission group.
struct ThreadLocal {
    imphotons: Vec<Imphoton>,
    counters: Counters,
    emission: EmissionTally,
    /// A forward-pass chunk's light vertices with their paths' emission groups, and their
    /// gathering order (Morton key, index); reused from chunk to chunk.
    gather_points: Vec<(GatherPoint, u32)>,
    gather_order: Vec<(u64, u32)>,
    gather_sorted: Vec<(GatherPoint, u32)>,
}

/// What light paths of each emission group carried through their merges (luminance of the
/// weighted, normalised contributions), and how many light paths were traced in all.
#[derive(Clone, Debug, Default)]
struct EmissionTally {
    carried: Vec<f64>,
    paths: u64,
}

impl EmissionTally {
    fn new(groups: usize) -> Self {
        Self {
            carried: vec![0.0; groups],
            paths: 0,
        }
    }

    fn add(&mut self, other: &Self) {
        for (a, b) in self.carried.iter_mut().zip(&other.carried) {
            *a += b;
        }
        self.paths += other.paths;
    }

    fn clear(&mut self) {
        self.carried.iter_mut().for_each(|c| *c = 0.0);
        self.paths = 0;
    }

    /// The selection for the next interval: by power × how much of the merged image each
    /// group carries per unit power, mixed with [`EMISSION_FLOOR`] by power so every group
    /// keeps a positive probability. A light path's contribution already carries 1/(its
    /// selection probability), so `carried / paths` estimates each group's share of the
    /// merged image whatever selections were used before; by power while nothing merged.
    fn selection(&self, power_shares: &[f64]) -> Option<EmissionSelection> {
        let total: f64 = self.carried.iter().sum();
        if !(total > 0.0) || !total.is_finite() || self.paths == 0 {
            return None;
        }
        let weights: Vec<f64> = power_shares
            .iter()
            .zip(&self.carried)
            .map(|(&p, &c)| EMISSION_FLOOR * p + (1.0 - EMISSION_FLOOR) * c / total)
            .collect();
        EmissionSelection::from_weights(&weights)
    }
}

/// Share of light paths always chosen by power, whatever the merges say.
const EMISSION_FLOOR: f64 = 0.1;

/// One batch of one phase of one group, as one of its threads runs it.
struct PhaseRun<'a> {
    shared: &'a Shared<'a>,
    group: &'a Group,
    /// The group's index, and the thread's within it.
    g: usize,
    t: usize,
    tpg: usize,
    phase: u64,
    /// The batch's tiles.
    tiles: &'a [u32],
    /// Random stream of its light paths (group and batch).
    stream: u64,
    light_paths: u64,
    params: PhaseParams<'a>,
}

/// Index of pixel (`px`, `py`) in the accumulators of a batch, its tile being the batch's
/// `slot`-th with top-left corner (`x0`, `y0`).
#[inline]
fn batch_index(slot: usize, px: u32, py: u32, x0: u32, y0: u32) -> u32 {
    (slot as u32 * crate::film::TILE + (py - y0)) * crate::film::TILE + (px - x0)
}

impl PhaseRun<'_> {
    fn leader(&self) -> bool {
        self.t == 0
    }

    /// A stop, an abort, or the job's own time limit: the batch in progress is dropped.
    #[inline]
    fn must_stop(&self) -> bool {
        let shared = self.shared;
        shared.control.stop_requested()
            || shared
                .job
                .time
                .is_some_and(|limit| shared.start.elapsed() >= limit)
    }

    /// Backward pass over the mask, by strips of tiles: direct estimates into `direct`,
    /// imphotons into the thread's list.
    fn backward_pass(&self, local: &mut ThreadLocal) {
        let (shared, group) = (self.shared, self.group);
        let (world, film) = (shared.world, shared.film);
        let counters = &mut local.counters;
        let strips_per_tile = crate::film::TILE.div_ceil(STRIP_ROWS) as u64;
        let pass_start = Instant::now();
        local.imphotons.clear();
        let units = self.tiles.len() as u64 * strips_per_tile;
        loop {
            if self.must_stop() {
                group.aborted.store(true, Ordering::Relaxed);
                break;
            }
            let u = group.backward_cursor.fetch_add(1, Ordering::Relaxed);
            if u >= units {
                break;
            }
            let slot = (u / strips_per_tile) as usize;
            let rect = film.tile_rect(self.tiles[slot] as usize);
            let y0 = rect.y0 + (u % strips_per_tile) as u32 * STRIP_ROWS;
            let imphotons_before = local.imphotons.len();
            // The strip's blocks: their tallies as earlier phases left them (which decide
            // the delta chains) and what this phase adds.
            let blocks = (rect.x1 - rect.x0).div_ceil(DELTA_BLOCK) as usize;
            let mut past = [DeltaTally::default(); (crate::film::TILE / DELTA_BLOCK) as usize];
            let mut now = past;
            if !shared.delta_tallies.is_empty() {
                for (b, t) in past.iter_mut().enumerate().take(blocks) {
                    *t = shared.delta_tally(rect.x0 + b as u32 * DELTA_BLOCK, y0);
                }
            }
            for py in y0..(y0 + STRIP_ROWS).min(rect.y1) {
                for px in rect.x0..rect.x1 {
                    let index = batch_index(slot, px, py, rect.x0, rect.y0);
                    let b = ((px - rect.x0) / DELTA_BLOCK) as usize;
                    let delta = if shared.sees_delta(px, py) {
                        (past[b].chains(), Some(&mut now[b]))
                    } else {
                        (0, None)
                    };
                    let (rgb, delta_luminance) = backward_pixel(
                        world,
                        &self.params,
                        px,
                        py,
                        index,
                        delta,
                        &mut local.imphotons,
                        counters,
                    );
                    let d = &group.slot.direct[index as usize];
                    for c in 0..3 {
                        d[c].store(rgb[c]);
                    }
                    d[3].store(delta_luminance);
                }
            }
            if !shared.delta_tallies.is_empty() {
                for b in 0..blocks {
                    if now[b].camera.n > 0.0 {
                        past[b].merge(&now[b]);
                        shared.store_delta_samples(rect.x0 + b as u32 * DELTA_BLOCK, y0, &past[b]);
                    }
                }
            }
            group.slot.slot_imphotons[slot].fetch_add(
                (local.imphotons.len() - imphotons_before) as u32,
                Ordering::Relaxed,
            );
        }
        if self.leader() {
            group.forward_cursor.store(0, Ordering::Relaxed);
            group.slot.map.set_radius(self.params.radius);
        }
        counters.ns_backward += pass_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
    }

    /// Map build: count, prefix sum, scatter; then the map is published to every group.
    fn build_map(&self, local: &mut ThreadLocal) {
        let group = self.group;
        let map = &group.slot.map;
        let counters = &mut local.counters;
        let build_start = Instant::now();
        map.count(&local.imphotons);
        counters.ns_build += build_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
        let build_start = Instant::now();
        if self.leader() {
            // The capacity covers every pixel of the largest mask; more cannot happen.
            let _ = map.prefix_sum();
        }
        counters.ns_build += build_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
        let build_start = Instant::now();
        map.scatter(&local.imphotons);
        counters.ns_build += build_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
        if self.leader() {
            group.slot.tested.store(0, Ordering::Relaxed);
            group
                .slot
                .state
                .store(self.phase << 2 | PUBLISHED, Ordering::SeqCst);
        }
        // Every light path of this group sees its own map.
        counters.ns_barrier += group.barrier.wait();
    }

    /// Forward pass: chunks of light paths, each traced first and then gathered, its light
    /// vertices in Morton order, into every map published by then. What each vertex's merges
    /// carried is tallied per its path's emission group for the next selection.
    fn forward_pass(&self, local: &mut ThreadLocal) {
        let (shared, group) = (self.shared, self.group);
        let world = shared.world;
        let params = &self.params;
        let ThreadLocal {
            counters,
            emission,
            gather_points,
            gather_order,
            gather_sorted,
            ..
        } = local;
        // Tallies are kept normalised per unit disc area, so phases of any radius compare.
        let tally_scale = 1.0 / (std::f32::consts::PI * params.radius * params.radius);
        // Gathers run in Morton order of cells a query wide, so that consecutive queries scan
        // the same buckets and add to the same pixels' lanes while they are in cache.
        let inv_cell = 0.5 / params.radius;
        let chunk = forward_chunk(self.light_paths, self.tpg);
        let pass_start = Instant::now();
        let mut held: Vec<(usize, &MapSlot)> = Vec::with_capacity(shared.groups.len());
        let lanes = &shared.gather_lanes;
        let lane = lanes.lane(self.g * self.tpg + self.t);
        let stream = self.stream;
        loop {
            if self.must_stop() {
                group.aborted.store(true, Ordering::Relaxed);
                break;
            }
            let c = group.forward_cursor.fetch_add(1, Ordering::Relaxed);
            let first = c * chunk;
            if first >= self.light_paths {
                break;
            }
            let count = chunk.min(self.light_paths - first);
            gather_points.clear();
            for index in first..first + count {
                let path_start = gather_points.len();
                let emitter_group =
                    forward_path(world, params, stream, index, counters, |point, _| {
                        gather_points.push((*point, 0));
                    });
                for (_, g) in &mut gather_points[path_start..] {
                    *g = emitter_group;
                }
            }
            gather_order.clear();
            gather_order.extend(
                gather_points
                    .iter()
                    .enumerate()
                    .map(|(i, (p, _))| (morton_cell_key(p.position, inv_cell), i as u32)),
            );
            gather_order.sort_unstable();
            // Copied into that order first: the copy's loads overlap one another, where a
            // gather waiting on its point's load would stall.
            gather_sorted.clear();
            gather_sorted.extend(gather_order.iter().map(|&(_, i)| gather_points[i as usize]));
            held.clear();
            for (m, other) in shared.groups.iter().enumerate() {
                if other.slot.try_acquire(self.phase) {
                    other.slot.tested.fetch_add(count, Ordering::Relaxed);
                    held.push((m, &other.slot));
                }
            }
            for (point, emitter_group) in gather_sorted.iter() {
                let mut carried = 0.0f32;
                let mut any = false;
                for &(m, slot) in &held {
                    let n = slot
                        .map
                        .gather(point.position, point.normal, point.wi, |v| {
                            let rgb = gather_contribution(world, params, point, &v);
                            let y = luminance_of_rgb(rgb);
                            lanes.add(
                                lane,
                                m,
                                v.pixel_and_flags & !SECONDARY_TERMINATED,
                                [rgb[0], rgb[1], rgb[2], v.inner * y],
                            );
                            carried += y;
                        });
                    counters.gather_hits += n as u64;
                    any |= n > 0;
                }
                if any {
                    counters.gathers += 1;
                }
                if let Some(c) = emission.carried.get_mut(*emitter_group as usize)
                    && carried.is_finite()
                {
                    *c += f64::from(carried * tally_scale);
                }
            }
            emission.paths += count;
            for (_, slot) in &held {
                slot.release();
            }
        }
        counters.ns_forward += pass_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
    }

    /// Closes the map (waits for other groups' queriers), then writes the phase estimate of
    /// the mask's pixels to the film: direct part plus normalised gathered part.
    fn resolve(&self, light_paths: bool, counters: &mut Counters) {
        let (shared, group) = (self.shared, self.group);
        let film = shared.film;
        if self.leader() {
            let tested = if light_paths {
                group.slot.close(self.phase)
            } else {
                0
            };
            // With no light path tested against the map the gathered part is 0/0, not 0: the
            // phase is dropped rather than added with its indirect light missing.
            let scale = if group.aborted.load(Ordering::Relaxed) {
                f32::NAN
            } else if !light_paths {
                0.0
            } else {
                gather_normalisation(self.params.radius, tested).unwrap_or(f32::NAN)
            };
            group
                .resolve_scale
                .store(scale.to_bits(), Ordering::Relaxed);
            group.resolve_cursor.store(0, Ordering::Relaxed);
            // Every thread finished the backward pass before the barrier after it.
            group.backward_cursor.store(0, Ordering::Relaxed);
        }
        counters.ns_barrier += group.barrier.wait();
        let resolve_start = Instant::now();
        let scale = f32::from_bits(group.resolve_scale.load(Ordering::Relaxed));
        let bias_per_delta = radius_bias_per_delta(&self.params.transport);
        let slot = &group.slot;
        loop {
            let i = group.resolve_cursor.fetch_add(1, Ordering::Relaxed) as usize;
            if i >= self.tiles.len() {
                break;
            }
            let rect = film.tile_rect(self.tiles[i] as usize);
            let imphotons = slot.slot_imphotons[i].swap(0, Ordering::Relaxed);
            if scale.is_nan() {
                counters.phases_dropped += 1;
                for (x, y) in rect.pixels() {
                    shared
                        .gather_lanes
                        .take(self.g, batch_index(i, x, y, rect.x0, rect.y0));
                }
                continue;
            }
            shared.gathering.record(
                self.tiles[i],
                imphotons.div_ceil(shared.job.camera_paths.max(1)),
            );
            film.write_tile(self.tiles[i] as usize, |w| {
                for (x, y) in w.rect().pixels() {
                    let p = batch_index(i, x, y, rect.x0, rect.y0) as usize;
                    let d = &slot.direct[p];
                    let sums = shared.gather_lanes.take(self.g, p as u32);
                    let (gathered, radius_bias) = gathered_estimate(sums, scale, bias_per_delta);
                    let rgb = [0, 1, 2].map(|c| d[c].load() + gathered[c]);
                    if rgb.iter().all(|v| v.is_finite()) && radius_bias.is_finite() {
                        w.add(x, y, rgb, radius_bias);
                        shared.add_delta_rest(x, y, luminance_of_rgb(rgb) - d[3].load());
                    } else {
                        counters.nonfinite_discarded += 1;
                    }
                }
            });
        }
        group.slot.map.clear_part(self.t, self.tpg);
        counters.ns_resolve += resolve_start.elapsed().as_nanos() as u64;
        counters.ns_barrier += group.barrier.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_lanes_sum_what_every_thread_added_and_are_left_empty() {
        // 3 threads, 2 maps of 5 pixels: lanes of 10 entries of 16 bytes.
        for (budget, lane_count) in [(30 * 16, 3), (30 * 16 - 1, 2), (10 * 16 - 1, 1)] {
            let lanes = GatherLanes::new(3, 2, 5, budget);
            assert_eq!(lanes.lanes.len(), lane_count, "budget {budget}");
            assert_eq!(lanes.exclusive(), lane_count == 3, "budget {budget}");
            for thread in 0..3 {
                let lane = lanes.lane(thread);
                lanes.add(lane, 1, 4, [1.0, 2.0, 0.0, thread as f32]);
                lanes.add(lane, 0, 2, [0.5; 4]);
            }
            assert_eq!(lanes.take(1, 4), [3.0, 6.0, 0.0, 3.0]);
            assert_eq!(lanes.take(0, 2), [1.5; 4]);
            assert_eq!(lanes.take(1, 4), [0.0; 4], "taken sums leave zeros");
            assert_eq!(lanes.take(0, 3), [0.0; 4], "other pixels untouched");
            // A pixel beyond the batch is ignored, not a panic.
            lanes.add(lanes.lane(0), 1, 5, [1.0; 4]);
            assert_eq!(lanes.take(1, 5), [0.0; 4]);
        }
    }

    #[test]
    fn shared_gather_lanes_keep_each_groups_threads_together() {
        // 2 groups × 2 threads, 2 maps of 5 pixels, room for two lanes of 10 entries.
        let lanes = GatherLanes::new(4, 2, 5, 2 * 10 * 16);
        assert_eq!((lanes.lanes.len(), lanes.exclusive()), (2, false));
        let same = |a: usize, b: usize| std::ptr::eq(lanes.lane(a), lanes.lane(b));
        assert!(same(0, 1) && same(2, 3), "a group's threads share its lane");
        assert!(!same(1, 2), "the two groups write different lanes");
    }

    #[test]
    fn forward_chunks_give_every_thread_several_within_the_size_bounds() {
        for (paths, threads) in [
            (131_072u64, 1usize),
            (40_000, 1),
            (131_072, 4),
            (4_000_000, 16),
            (300, 8),
        ] {
            let chunk = forward_chunk(paths, threads);
            assert!((PATH_CHUNK_MIN..=PATH_CHUNK_MAX).contains(&chunk));
            let chunks = paths.div_ceil(chunk);
            if threads == 1 {
                // One thread takes its batch whole, up to the size bound.
                assert_eq!(chunks, paths.div_ceil(PATH_CHUNK_MAX), "{paths}");
            } else if chunk > PATH_CHUNK_MIN && chunk < PATH_CHUNK_MAX {
                assert!(
                    chunks >= threads as u64 * CHUNKS_PER_THREAD,
                    "{paths} {threads}"
                );
            }
        }
    }

    #[test]
    fn masks_cover_every_tile_exactly_once_between_meetings() {
        for groups in [1usize, 3, 4, 7] {
            for meeting in 0..5 {
                let masks = deal_masks(100, groups, Mode::ThreeLevel, 42, meeting, (0, 1));
                let mut seen = vec![0u32; 100];
                for m in &masks {
                    for &t in m {
                        seen[t as usize] += 1;
                    }
                }
                assert!(
                    seen.iter().all(|&c| c == 1),
                    "groups {groups}, meeting {meeting}"
                );
                let sizes: Vec<usize> = masks.iter().map(|m| m.len()).collect();
                assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1);
            }
        }
        // Masks differ between meetings (re-randomised), but not the baseline's.
        assert_ne!(
            deal_masks(100, 4, Mode::ThreeLevel, 42, 0, (0, 1)),
            deal_masks(100, 4, Mode::ThreeLevel, 42, 1, (0, 1))
        );
        assert_eq!(
            deal_masks(10, 1, Mode::SingleLevel, 42, 0, (0, 1))[0],
            (0..10).collect::<Vec<u32>>()
        );
        // Two nodes share the order, each starting half-way round the other's: the first
        // halves of their masks cover every tile once.
        let node0 = deal_masks(100, 1, Mode::ThreeLevel, 42, 0, (0, 2)).remove(0);
        let node1 = deal_masks(100, 1, Mode::ThreeLevel, 42, 0, (1, 2)).remove(0);
        let mut first: Vec<u32> = node0[..50].iter().chain(&node1[..50]).copied().collect();
        first.sort_unstable();
        assert_eq!(first, (0..100).collect::<Vec<u32>>());
    }

    #[test]
    fn emitter_selection_follows_what_merges_carried_above_a_floor_by_power() {
        let mut tally = EmissionTally::new(3);
        let power = [0.9, 0.09, 0.01];
        assert_eq!(
            tally.selection(&power),
            None,
            "nothing merged yet: by power"
        );
        tally.carried = vec![1.0, 0.0, 3.0];
        tally.paths = 100;
        let s = tally.selection(&power).unwrap();
        let expect = [0.1 * 0.9 + 0.9 * 0.25, 0.1 * 0.09, 0.1 * 0.01 + 0.9 * 0.75];
        for (g, e) in expect.iter().enumerate() {
            assert!((s.probability(g) as f64 - e).abs() < 1e-6, "{g}: {s:?}");
        }
        // Tallies of threads add up.
        let mut sum = EmissionTally::new(3);
        sum.add(&tally);
        sum.add(&tally);
        assert_eq!((sum.carried[2], sum.paths), (6.0, 200));
        sum.clear();
        assert_eq!((sum.carried[2], sum.paths), (0.0, 0));
    }
}
