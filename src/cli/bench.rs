//! `imphoton bench …`: throughput figures printed for humans (never asserted in tests).

use super::progress::si;
use super::{CliError, SceneArgs, available_threads, load_scene};
use crate::accel::{BvhQuality, QueryWork};
use crate::sampling::uniform_sphere;
use crate::util::{Rng, Vec3, format_duration};
use crate::world::{World, bvh_quality_from_env};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct RaysArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Rays per measurement.
    #[arg(long, default_value_t = 4_000_000)]
    pub rays: usize,
    /// Threads for the parallel measurement (default: all available).
    #[arg(long)]
    pub threads: Option<usize>,
    /// BVH build presets to measure, in turn (fast, medium, slow, very-slow; default: the
    /// preset renders use, see IMPHOTON_BVH_QUALITY).
    #[arg(long, value_delimiter = ',')]
    pub bvh_quality: Vec<BvhQuality>,
}

#[derive(Args, Debug)]
pub struct LoadArgs {
    /// Triangles in the generated mesh.
    #[arg(long, default_value_t = 1_000_000)]
    pub triangles: usize,
    /// Where to write the generated OBJ (default: the temp directory; removed afterwards).
    #[arg(long)]
    pub obj: Option<PathBuf>,
    /// BVH build preset (fast, medium, slow, very-slow; default: the preset renders use).
    #[arg(long)]
    pub bvh_quality: Option<BvhQuality>,
}

/// Incoherent rays: origins uniform in the scene's box, directions uniform on the sphere.
fn incoherent_rays(world: &World, n: usize, seed: u64) -> Vec<(Vec3, Vec3, f32)> {
    let (lo, hi) = world.bounds();
    let diag = (hi - lo).length();
    let mut rng = Rng::new(seed, 0);
    (0..n)
        .map(|_| {
            let o = lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            (o, uniform_sphere(rng.next_2d()), rng.next_f32() * diag)
        })
        .collect()
}

/// Runs `kernel` over `rays` on `threads` threads; returns (seconds, hits).
/// Generic over the kernel so it is inlined: a `dyn` call per ray costs a quarter of a
/// closest-hit query on small scenes and would be measured as the BVH's.
fn timed<K: Fn(&(Vec3, Vec3, f32)) -> bool + Sync>(
    rays: &[(Vec3, Vec3, f32)],
    threads: usize,
    kernel: &K,
) -> (f64, usize) {
    let start = Instant::now();
    let chunk = rays.len().div_ceil(threads.max(1)).max(1);
    let hits: usize = std::thread::scope(|s| {
        let handles: Vec<_> = rays
            .chunks(chunk)
            .map(|part| s.spawn(move || part.iter().filter(|r| kernel(r)).count()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or(0)).sum()
    });
    (start.elapsed().as_secs_f64(), hits)
}

pub fn rays(args: &RaysArgs) -> Result<(), CliError> {
    let desc = load_scene(&args.scene)?;
    let qualities = if args.bvh_quality.is_empty() {
        vec![bvh_quality_from_env().map_err(|e| CliError::input(e.to_string()))?]
    } else {
        args.bvh_quality.clone()
    };
    let threads = args.threads.unwrap_or_else(available_threads).max(1);
    for quality in qualities {
        let world = World::from_desc_with(&desc, quality)
            .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
        rays_in(&desc.name, &world, args.rays.max(1), threads);
    }
    Ok(())
}

/// `bench rays` for one world (one BVH preset).
fn rays_in(name: &str, world: &World, count: usize, threads: usize) {
    let rays = incoherent_rays(world, count, 7);
    let n = rays.len() as f64;
    let tris = world.triangle_count().max(1) as f64;
    let build = world.bvh_build_time().as_secs_f64();
    say!(
        "scene {name}: {} triangles, {} incoherent rays; BVH {}: built in {} ({:.2} s per million \
         triangles), {:.0} bytes/triangle",
        world.triangle_count(),
        si(n),
        world.accel.quality(),
        format_duration(build),
        build / tris * 1e6,
        world.accel.memory_bytes() as f64 / tris
    );
    say!("  tree: {}", world.accel.stats());
    // The work per query, counted on a sample apart from the timed runs.
    let sample = &rays[..rays.len().min(100_000)];
    let (mut closest_work, mut shadow_work) = (QueryWork::default(), QueryWork::default());
    for r in sample {
        world
            .accel
            .intersect_counted(r.0, r.1, f32::INFINITY, &mut closest_work);
        world
            .accel
            .occluded_counted(r.0, r.1, r.2, &mut shadow_work);
    }
    say!("  closest-hit: {closest_work}; shadow: {shadow_work}");
    let closest = |r: &(Vec3, Vec3, f32)| world.accel.intersect(r.0, r.1, f32::INFINITY).is_some();
    let shadow = |r: &(Vec3, Vec3, f32)| world.accel.occluded(r.0, r.1, r.2);
    // Warm caches and page in the BVH before timing.
    let _ = timed(sample, 1, &closest);
    say!(
        "{:<12} {:>8} {:>14} {:>10}",
        "kind",
        "threads",
        "Mrays/s",
        "hit rate"
    );
    let mut counts = vec![1];
    if threads > 1 {
        counts.push(threads);
    }
    for name in ["closest-hit", "shadow"] {
        for &t in &counts {
            let (secs, hits) = if name == "shadow" {
                timed(&rays, t, &shadow)
            } else {
                timed(&rays, t, &closest)
            };
            say!(
                "{name:<12} {t:>8} {:>14.2} {:>9.1}%",
                n / secs / 1e6,
                100.0 * hits as f64 / n
            );
        }
    }
}

/// Peak and current resident memory of this process, bytes (from /proc/self/status).
fn memory_bytes() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
            .map_or(0, |kb| kb * 1024)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

pub fn load(args: &LoadArgs) -> Result<(), CliError> {
    let side = ((args.triangles.max(2) as f64 / 2.0).sqrt().ceil()) as usize;
    let path = args.obj.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("imphoton-bench-{}.obj", std::process::id()))
    });
    let mtl = path.with_extension("mtl");
    let io = |e: std::io::Error| CliError::runtime(format!("{}: {e}", path.display()));
    {
        std::fs::write(
            &mtl,
            "newmtl grey\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 10 10 10\n",
        )
        .map_err(io)?;
        let mut f = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io)?);
        let mtl_name = mtl
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        writeln!(f, "mtllib {mtl_name}\no terrain\nusemtl grey").map_err(io)?;
        // A bumpy height field: vertices shared between neighbouring triangles, as in real meshes.
        for j in 0..=side {
            for i in 0..=side {
                let (x, z) = (i as f32 / side as f32, j as f32 / side as f32);
                let y = 0.05 * ((x * 40.0).sin() * (z * 37.0).cos());
                writeln!(f, "v {x} {y} {z}").map_err(io)?;
            }
        }
        let idx = |i: usize, j: usize| j * (side + 1) + i + 1;
        for j in 0..side {
            for i in 0..side {
                writeln!(f, "f {} {} {}", idx(i, j), idx(i, j + 1), idx(i + 1, j + 1))
                    .map_err(io)?;
                writeln!(f, "f {} {} {}", idx(i, j), idx(i + 1, j + 1), idx(i + 1, j))
                    .map_err(io)?;
            }
        }
        let base = (side + 1) * (side + 1);
        writeln!(
            f,
            "o lamp\nusemtl lamp\nv 0.4 1 0.4\nv 0.6 1 0.4\nv 0.6 1 0.6\nv 0.4 1 0.6"
        )
        .map_err(io)?;
        writeln!(
            f,
            "f {} {} {}\nf {} {} {}",
            base + 1,
            base + 2,
            base + 3,
            base + 1,
            base + 3,
            base + 4
        )
        .map_err(io)?;
    }
    let (_, rss_before) = memory_bytes();
    let start = Instant::now();
    let desc = crate::scene::load_scene(&path).map_err(CliError::input);
    let parse_secs = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&mtl);
    if args.obj.is_none() {
        let _ = std::fs::remove_file(&path);
    }
    let desc = desc?;
    let (peak_parse, _) = memory_bytes();
    let quality = match args.bvh_quality {
        Some(q) => q,
        None => bvh_quality_from_env().map_err(|e| CliError::input(e.to_string()))?,
    };
    let world =
        World::from_desc_with(&desc, quality).map_err(|e| CliError::input(e.to_string()))?;
    let total_secs = start.elapsed().as_secs_f64();
    let (peak, rss_after) = memory_bytes();
    // After the memory figures: the imphoton method builds these on first use.
    let boundary_start = Instant::now();
    let boundary_count = world.boundaries().len();
    let boundary_secs = boundary_start.elapsed().as_secs_f64();
    let radius = crate::integrator::initial_radius(&world, crate::integrator::DEFAULT_RADIUS_SCALE);
    let grid_start = Instant::now();
    let pieces = world.boundary_grid(radius).piece_count();
    let grid_secs = grid_start.elapsed().as_secs_f64();
    let tris = world.triangle_count() as f64;
    drop(desc);
    say!("triangles            {}", world.triangle_count());
    say!(
        "peak after parsing   {:.0} bytes/triangle",
        peak_parse.saturating_sub(rss_before) as f64 / tris
    );
    say!("parse OBJ            {}", format_duration(parse_secs));
    say!(
        "BVH build ({:<9}) {} ({:.2} s per million triangles)",
        world.accel.quality().name(),
        format_duration(world.bvh_build_time().as_secs_f64()),
        world.bvh_build_time().as_secs_f64() / tris * 1e6
    );
    say!(
        "surface edges        {} ({} boundary segments; built on the imphoton method's first use)",
        format_duration(boundary_secs),
        boundary_count
    );
    say!(
        "boundary grid        {} ({} pieces at the first gather radius, {:.3} units; first clip)",
        format_duration(grid_secs),
        pieces,
        radius
    );
    say!("load + world total   {}", format_duration(total_secs));
    say!(
        "peak memory          {:.0} bytes/triangle (peak RSS growth during load)",
        (peak.saturating_sub(rss_before)) as f64 / tris
    );
    say!(
        "resident afterwards  {:.0} bytes/triangle",
        (rss_after.saturating_sub(rss_before)) as f64 / tris
    );
    say!(
        "world geometry       {:.0} bytes/triangle",
        world.geometry_bytes() as f64 / tris
    );
    Ok(())
}

#[derive(Args, Debug)]
pub struct PhasesArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Phases per measurement.
    #[arg(long, default_value_t = 16)]
    pub phases: u64,
    /// Thread counts to measure (default: 1 and all available).
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Phases between meetings.
    #[arg(long, default_value_t = 4)]
    pub sync_every: u64,
    /// The estimator whose phases are timed (`seed` is the paper's workload: backward paths
    /// end at their imphoton).
    #[arg(long, value_enum, default_value = "mis")]
    pub estimator: super::EstimatorArg,
    /// Tiles' worth of pixels that see a surface per batch of a phase (a batch's map and
    /// light paths are bounded by it; a batch holds at most 4 times as many tiles).
    #[arg(long, default_value_t = crate::runtime::DEFAULT_BATCH_TILES)]
    pub batch_tiles: usize,
    /// Image sizes to compare (e.g. 256x256,1024x1024,1920x1080,3840x2160): one timed run
    /// each on every thread, three-level, printing speeds, their ratio to the first size, and
    /// resident memory per megapixel.
    #[arg(long, value_delimiter = ',')]
    pub resolutions: Vec<String>,
    /// Seconds per run of `--resolutions`.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
}

/// Resident set size of this process, bytes (Linux; 0 where unknown).
fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |pages| pages * 4096)
}

/// `bench phases --resolutions`: the same scene at several sizes for a fixed time each.
fn phases_by_resolution(args: &PhasesArgs) -> Result<(), CliError> {
    use crate::integrator::{RadiusSchedule, initial_radius};
    use crate::runtime::{ImphotonJob, Mode, default_layout, render_imphoton};
    let threads = args
        .threads
        .first()
        .copied()
        .unwrap_or_else(available_threads);
    let (groups, tpg) = default_layout(threads, None, None);
    say!(
        "{} s per size, {threads} threads ({groups}×{tpg}), estimator {}, batches of {} tiles' worth of pixels that see a surface (≤ {} tiles)",
        args.seconds,
        args.estimator.estimator().name(),
        args.batch_tiles,
        args.batch_tiles * crate::runtime::BATCH_TILE_CAP
    );
    say!(
        "{:<11} {:>9} {:>13} {:>13} {:>11} {:>7} {:>10} {:>12} {:>12}",
        "size",
        "phases",
        "back paths/s",
        "fwd rays/s",
        "rays/s",
        "× first",
        "maps MB",
        "RSS MB",
        "RSS MB/MP"
    );
    let mut first_rate = None;
    for text in &args.resolutions {
        let [w, h] = super::parse_resolution(text).map_err(CliError::input)?;
        let mut scene = args.scene.clone();
        scene.resolution = Some(format!("{w}x{h}"));
        let desc = load_scene(&scene)?;
        let world = World::from_desc(&desc)
            .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
        let before = resident_bytes();
        let job = ImphotonJob {
            mode: Mode::ThreeLevel,
            groups,
            threads_per_group: tpg,
            sync_every: args.sync_every,
            photons_per_phase: w as u64 * h as u64,
            camera_paths: 1,
            max_depth: 1024,
            seed: 1,
            radius: RadiusSchedule {
                initial: initial_radius(&world, crate::integrator::DEFAULT_RADIUS_SCALE),
                alpha: crate::integrator::DEFAULT_ALPHA,
            },
            first_phase: 1,
            phase_stride: 1,
            phase_offset: 0,
            phases: None,
            time: Some(std::time::Duration::from_secs_f64(args.seconds.max(0.1))),
            pin_threads: true,
            transport: crate::integrator::Transport::ALL,
            estimator: args.estimator.estimator(),
            adapt_emission: true,
            batch_tiles: args.batch_tiles,
            sampler: crate::sampling::SamplerKind::default(),
            sequence_seed: 1,
        };
        let film = crate::film::Film::new(w, h);
        let mut peak = 0u64;
        let p = render_imphoton(
            &world,
            &film,
            &job,
            &crate::runtime::RenderControl::default(),
            &mut |_| peak = peak.max(resident_bytes()),
        );
        let used = peak.max(resident_bytes()).saturating_sub(before) as f64;
        let secs = p.elapsed.as_secs_f64().max(1e-9);
        let c = &p.counters;
        let rate = c.total_rays() as f64 / secs;
        let first = *first_rate.get_or_insert(rate);
        let mp = (w as f64 * h as f64) / 1e6;
        say!(
            "{:<11} {:>9} {:>13} {:>13} {:>11} {:>7.2} {:>10.1} {:>12.1} {:>12.1}",
            format!("{w}×{h}"),
            p.phases,
            si(c.camera_paths as f64 / secs),
            si(c.forward_rays as f64 / secs),
            si(rate),
            rate / first,
            p.map_bytes as f64 / 1e6,
            used / 1e6,
            used / 1e6 / mp
        );
    }
    say!(
        "RSS: resident memory this run added (film, maps, accumulators; the scene is loaded before)"
    );
    Ok(())
}

/// Backward paths/s, forward rays/s and the share of time lost at barriers, for both modes.
pub fn phases(args: &PhasesArgs) -> Result<(), CliError> {
    use crate::integrator::{RadiusSchedule, initial_radius};
    use crate::runtime::{ImphotonJob, Mode, render_imphoton};
    if !args.resolutions.is_empty() {
        return phases_by_resolution(args);
    }
    let desc = load_scene(&args.scene)?;
    let world =
        World::from_desc(&desc).map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
    let [w, h] = desc.camera.resolution;
    let r1 = initial_radius(&world, crate::integrator::DEFAULT_RADIUS_SCALE);
    let mut thread_counts = args.threads.clone();
    if thread_counts.is_empty() {
        thread_counts.push(1);
        if available_threads() > 1 {
            thread_counts.push(available_threads());
        }
    }
    say!(
        "scene {} {w}×{h}, {} phases, {} light paths per phase, map radius r1 = {:.3} scene units",
        desc.name,
        args.phases,
        w as u64 * h as u64,
        r1 / world.frame.scale as f32
    );
    say!(
        "{:<13} {:>7} {:>7} {:>14} {:>14} {:>14} {:>14} {:>9} {:>10} {:>9}",
        "mode",
        "threads",
        "layout",
        "back paths/s",
        "per thread",
        "fwd rays/s",
        "per thread",
        "barrier",
        "B/imphoton",
        "hits/vtx"
    );
    for &threads in &thread_counts {
        for mode in [Mode::ThreeLevel, Mode::SingleLevel] {
            let (groups, tpg) = match mode {
                Mode::ThreeLevel => {
                    let t = (threads / 2).clamp(1, 4);
                    (threads / t, t)
                }
                Mode::SingleLevel => (1, threads),
            };
            let job = ImphotonJob {
                mode,
                groups,
                threads_per_group: tpg,
                sync_every: args.sync_every,
                photons_per_phase: w as u64 * h as u64,
                camera_paths: 1,
                max_depth: 1024,
                seed: 1,
                radius: RadiusSchedule {
                    initial: r1,
                    alpha: crate::integrator::DEFAULT_ALPHA,
                },
                first_phase: 1,
                phase_stride: 1,
                phase_offset: 0,
                phases: Some(args.phases),
                time: None,
                pin_threads: true,
                transport: crate::integrator::Transport::ALL,
                estimator: args.estimator.estimator(),
                adapt_emission: true,
                batch_tiles: args.batch_tiles,
                sampler: crate::sampling::SamplerKind::default(),
                sequence_seed: 1,
            };
            let film = crate::film::Film::new(w, h);
            let p = render_imphoton(
                &world,
                &film,
                &job,
                &crate::runtime::RenderControl::default(),
                &mut |_| {},
            );
            let secs = p.elapsed.as_secs_f64();
            let c = &p.counters;
            let n = (groups * tpg) as f64;
            let barrier = c.ns_barrier as f64 / c.ns_total().max(1) as f64;
            let name = match mode {
                Mode::ThreeLevel => "three-level",
                Mode::SingleLevel => "single-level",
            };
            say!(
                "{name:<13} {:>7} {:>7} {:>14} {:>14} {:>14} {:>14} {:>8.1}% {:>10.1} {:>9.2}",
                groups * tpg,
                format!("{groups}×{tpg}"),
                si(c.camera_paths as f64 / secs),
                si(c.camera_paths as f64 / secs / n),
                si(c.forward_rays as f64 / secs),
                si(c.forward_rays as f64 / secs / n),
                100.0 * barrier,
                p.map_bytes_per_imphoton,
                c.gather_hits as f64 / c.gathers.max(1) as f64
            );
            say!(
                "{:<13} time split: backward {:.0}%, build {:.0}%, forward {:.0}%, resolve {:.0}%, barrier {:.0}%; gathers/light path {:.2}",
                "",
                100.0 * c.ns_backward as f64 / c.ns_total().max(1) as f64,
                100.0 * c.ns_build as f64 / c.ns_total().max(1) as f64,
                100.0 * c.ns_forward as f64 / c.ns_total().max(1) as f64,
                100.0 * c.ns_resolve as f64 / c.ns_total().max(1) as f64,
                100.0 * barrier,
                c.gathers as f64 / c.light_paths.max(1) as f64
            );
        }
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct SnapshotArgs {
    /// Repetitions per size (the median is printed).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Phases of the throughput comparison (Cornell box, 256², all CPUs).
    #[arg(long, default_value_t = 96)]
    pub phases: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Snapshot publish and merge cost per size, and a worker's throughput with the coordinator
/// merging every 100 ms against never.
pub fn snapshot(args: &SnapshotArgs) -> Result<(), CliError> {
    use crate::coordinator::{Machine, Merger, RenderRequest, Workers, coordinate};
    use crate::film::{Film, VALUES_PER_PIXEL};
    use crate::runtime::{JOB_VERSION, JobDescription, MethodJob, SceneRef, SignalWatcher};
    use crate::shm::{NodeLayout, NodeSegment, NodeView, RunId, SnapshotMeta, unlink_run};
    let repeat = args.repeat.max(1);
    say!(
        "{:<10} {:>12} {:>14} {:>14} {:>12}",
        "size",
        "snapshot MB",
        "publish ms",
        "merge ms",
        "merge MB/s"
    );
    for (name, w, h) in [
        ("256²", 256u32, 256u32),
        ("1080p", 1920, 1080),
        ("4K", 3840, 2160),
    ] {
        let film = Film::new(w, h);
        for tile in 0..film.tile_count() {
            film.write_tile(tile, |tw| {
                for (x, y) in tw.rect().pixels() {
                    tw.add(x, y, [x as f32, y as f32, 0.5], 0.1);
                }
            });
        }
        let run = RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?;
        let layout = NodeLayout {
            width: w,
            height: h,
            values_per_pixel: VALUES_PER_PIXEL as u32,
            cpus: [0; crate::shm::CPU_BITMAP_WORDS],
            groups: 1,
            threads_per_group: 1,
        };
        let segment = NodeSegment::create(run, 0, layout).map_err(CliError::runtime)?;
        let mut band = Vec::new();
        let mut publish = Vec::new();
        for _ in 0..repeat + 1 {
            let t = Instant::now();
            segment
                .publish_with(&SnapshotMeta::default(), |wr| {
                    film.snapshot_f32_bands(&mut band, |b| wr.push(b))
                })
                .map_err(CliError::runtime)?;
            publish.push(t.elapsed().as_secs_f64() * 1e3);
        }
        publish.remove(0);
        let view = NodeView::attach(run, 0).map_err(CliError::runtime)?;
        let mut merger = Merger::default();
        let mut merge = Vec::new();
        for _ in 0..repeat + 1 {
            let t = Instant::now();
            let _ = merger.merge(w, h, &[(0, &view)]);
            merge.push(t.elapsed().as_secs_f64() * 1e3);
        }
        // The first merge pays for page faults in a fresh buffer; a coordinator reuses it.
        merge.remove(0);
        drop(view);
        drop(segment);
        let _ = unlink_run(run);
        let mb = (w as f64 * h as f64 * VALUES_PER_PIXEL as f64 * 4.0) / 1e6;
        let (p, m) = (median(publish), median(merge));
        say!(
            "{name:<10} {mb:>12.1} {p:>14.2} {m:>14.2} {:>12.0}",
            mb / (m / 1e3)
        );
    }

    // Throughput: the same job through the coordinator, merging every 100 ms vs never.
    let machine = Machine::read(None).map_err(CliError::runtime)?;
    let plan = machine.plan(None, None, None).map_err(CliError::runtime)?;
    let exe = std::env::current_exe().map_err(|e| CliError::runtime(e.to_string()))?;
    let signals = SignalWatcher::default();
    say!(
        "\nworker throughput, Cornell box 256², {} phases, {} process(es):",
        args.phases,
        plan.nodes.len()
    );
    for (label, every) in [
        ("merging every 100 ms", Duration::from_millis(100)),
        ("never merging", Duration::from_secs(86_400)),
    ] {
        let mut rates = Vec::new();
        for _ in 0..3 {
            let run = RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?;
            let out = std::env::temp_dir().join(format!(
                "imphoton-bench-snapshot-{}.exr",
                std::process::id()
            ));
            let job = JobDescription {
                version: JOB_VERSION,
                scene: SceneRef::Builtin,
                resolution: None,
                camera: None,
                method: MethodJob::Imphoton {
                    single_level: false,
                    groups: None,
                    threads_per_group: None,
                    sync_every: 4,
                    photons_per_phase: None,
                    radius_scale: Some(crate::integrator::DEFAULT_RADIUS_SCALE),
                    alpha: crate::integrator::DEFAULT_ALPHA,
                    pin_threads: true,
                    estimator: crate::integrator::Estimator::Mis,
                    adapt_emission: true,
                },
                seed: 1,
                max_depth: None,
                nodes: plan.nodes.len() as u32,
                quota_per_node: Some(args.phases.div_ceil(plan.nodes.len() as u64)),
                snapshot_interval_ms: 1000,
                first_phase: 1,
                continues: None,
                effects: crate::effects::EffectsChoice::Auto,
                sampler: crate::sampling::SamplerKind::default(),
                sequence_seed: 1,
            };
            let request = RenderRequest::measurement(
                run,
                job,
                Workers::Spawn {
                    exe: exe.clone(),
                    nodes: plan.nodes.clone(),
                    bind: true,
                },
                out.clone(),
                every,
            );
            let outcome = coordinate(&request, &signals, &mut |_| {}).map_err(CliError::runtime)?;
            let _ = std::fs::remove_file(&out);
            rates.push(outcome.merged.rays() as f64 / outcome.status.elapsed.as_secs_f64());
        }
        say!("  {label:<22} {} rays/s (median of 3)", si(median(rates)));
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct EffectsBenchArgs {
    /// Scenes to time (default: the effects examples of the README).
    pub scenes: Vec<PathBuf>,
    /// Phases per render.
    #[arg(long, default_value_t = 32)]
    pub phases: u64,
    /// Resolution of every render.
    #[arg(long, default_value = "128x128")]
    pub resolution: String,
}

/// Time of the same imphoton render with every effect simulated and with `--effects auto`.
pub fn effects(args: &EffectsBenchArgs) -> Result<(), CliError> {
    use crate::effects::analyse;
    use crate::integrator::{RadiusSchedule, Transport, initial_radius};
    use crate::runtime::{ImphotonJob, Mode, RenderControl, default_layout, render_imphoton};
    let scenes: Vec<Option<PathBuf>> = if args.scenes.is_empty() {
        vec![
            None,
            Some("scenes/effects/single-plane.toml".into()),
            Some("scenes/hard/mirror-box/scene.toml".into()),
            Some("scenes/hard/dispersive-prism/scene.toml".into()),
            Some("scenes/light-guides/scene-d65.toml".into()),
        ]
    } else {
        args.scenes.iter().cloned().map(Some).collect()
    };
    let resolution = super::parse_resolution(&args.resolution).map_err(CliError::input)?;
    let threads = available_threads();
    let (groups, tpg) = default_layout(threads, None, None);
    say!(
        "{:<28} {:>10} {:>10} {:>8}   auto simulates",
        "scene",
        "all (s)",
        "auto (s)",
        "speedup"
    );
    for scene in scenes {
        let sa = SceneArgs {
            scene: scene.clone(),
            resolution: Some(args.resolution.clone()),
            camera: None,
        };
        let desc = load_scene(&sa)?;
        let world = World::from_desc(&desc)
            .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
        let auto = analyse(&world).transport;
        let mut seconds = Vec::new();
        for transport in [Transport::ALL, auto] {
            let job = ImphotonJob {
                mode: Mode::ThreeLevel,
                groups,
                threads_per_group: tpg,
                sync_every: 4,
                photons_per_phase: resolution[0] as u64 * resolution[1] as u64,
                camera_paths: 1,
                max_depth: 1024,
                seed: 1,
                radius: RadiusSchedule {
                    initial: initial_radius(&world, crate::integrator::DEFAULT_RADIUS_SCALE),
                    alpha: crate::integrator::DEFAULT_ALPHA,
                },
                first_phase: 1,
                phase_stride: 1,
                phase_offset: 0,
                phases: Some(args.phases),
                time: None,
                pin_threads: true,
                transport,
                estimator: crate::integrator::Estimator::Mis,
                adapt_emission: true,
                batch_tiles: crate::runtime::DEFAULT_BATCH_TILES,
                sampler: crate::sampling::SamplerKind::default(),
                sequence_seed: 1,
            };
            let film = crate::film::Film::new(resolution[0], resolution[1]);
            let p = render_imphoton(&world, &film, &job, &RenderControl::default(), &mut |_| {});
            seconds.push(p.elapsed.as_secs_f64());
        }
        let on: Vec<&str> = [
            ("direct", auto.direct),
            ("indirect", auto.indirect_diffuse),
            ("caustics", auto.caustics),
            ("camera-specular", auto.camera_specular),
            ("dispersion", auto.dispersion),
        ]
        .iter()
        .filter(|x| x.1)
        .map(|x| x.0)
        .collect();
        let label = match &scene {
            Some(p) if desc.name == "scene" => p
                .parent()
                .and_then(|d| d.file_name())
                .map_or(desc.name.clone(), |d| d.to_string_lossy().into_owned()),
            _ => desc.name.clone(),
        };
        say!(
            "{:<28} {:>10.3} {:>10.3} {:>7.2}×   {}",
            label,
            seconds[0],
            seconds[1],
            seconds[0] / seconds[1],
            if on.is_empty() {
                "emission only".to_string()
            } else {
                on.join(", ")
            }
        );
    }
    Ok(())
}
