//! `imphoton bench scaling`: the paper's scaling experiment (Zhdanov et al., Tables 1–4) as a
//! command — for each core count and mode, the real renderer (processes, groups and threads
//! as the plan makes them) runs for a fixed time; backward paths, forward rays and the
//! speedup against one core are printed in the paper's form, with a CSV and an SVG plot.

use super::plot::{COLOURS, Series, log_log_svg};
use super::progress::si;
use super::{CliError, SceneArgs, load_scene};
use crate::coordinator::{Machine, RenderRequest, Workers, coordinate};
use crate::runtime::{JOB_VERSION, JobDescription, MethodJob, SignalWatcher};
use crate::shm::RunId;
use crate::util::parse_duration;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScalingMode {
    /// Processes per NUMA node, groups with their own masks and maps, synchronous threads.
    ThreeLevel,
    /// One process, one group: every thread shares one mask and one map (the paper's
    /// baseline tile scheduler).
    SingleLevel,
}

impl ScalingMode {
    fn name(self) -> &'static str {
        match self {
            Self::ThreeLevel => "three-level",
            Self::SingleLevel => "single-level",
        }
    }
}

#[derive(Args, Debug)]
pub struct ScalingArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Core counts to measure (default: 1, 2, 4, … up to every CPU, and every CPU).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
    /// Render time per measurement.
    #[arg(long, default_value = "10s")]
    pub time: String,
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "three-level,single-level"
    )]
    pub modes: Vec<ScalingMode>,
    /// Measurements per point; the median is reported.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Worker processes for three-level (default: one per NUMA node the cores span).
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Photons per phase (default: one per pixel).
    #[arg(long)]
    pub photons_per_phase: Option<u64>,
    /// The estimator (default `seed`: the paper's workload, backward paths ending at their
    /// imphoton, so the experiment reproduces its measure).
    #[arg(long, value_enum, default_value = "seed")]
    pub estimator: super::EstimatorArg,
    /// Write the table as CSV here.
    #[arg(long, default_value = "scaling.csv")]
    pub csv: PathBuf,
    /// Write the speedup plot here.
    #[arg(long, default_value = "scaling.svg")]
    pub svg: PathBuf,
}

/// One measurement.
#[derive(Clone, Debug)]
struct Point {
    mode: ScalingMode,
    cores: usize,
    layout: String,
    seconds: f64,
    backward_paths: u64,
    forward_rays: u64,
    rays: u64,
    /// Render time as the workers count it (startup excluded).
    render_seconds: f64,
}

impl Point {
    fn paths_per_second(&self) -> f64 {
        self.backward_paths as f64 / self.render_seconds.max(1e-9)
    }

    fn forward_per_second(&self) -> f64 {
        self.forward_rays as f64 / self.render_seconds.max(1e-9)
    }
}

fn default_cores(all: usize) -> Vec<usize> {
    let mut v: Vec<usize> = std::iter::successors(Some(1usize), |c| Some(c * 2))
        .take_while(|&c| c < all)
        .collect();
    v.push(all);
    v
}

pub fn scaling(args: &ScalingArgs) -> Result<(), CliError> {
    let desc = load_scene(&args.scene)?;
    crate::world::World::from_desc(&desc)
        .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
    let time = parse_duration(&args.time).map_err(|e| CliError::input(format!("--time: {e}")))?;
    let machine = Machine::read(None).map_err(CliError::runtime)?;
    let all = machine.cpu_count();
    let cores = if args.cores.is_empty() {
        default_cores(all)
    } else {
        args.cores.clone()
    };
    if let Some(&c) = cores.iter().find(|&&c| c == 0 || c > all) {
        return Err(CliError::input(format!(
            "--cores {c}: this machine has {all} CPU(s) to use"
        )));
    }
    if args.modes.is_empty() {
        return Err(CliError::input("--modes: name at least one mode"));
    }
    let scene = args.scene.scene_ref();
    let exe = std::env::current_exe().map_err(|e| CliError::runtime(e.to_string()))?;
    let signals = SignalWatcher::install().map_err(CliError::runtime)?;
    let [w, h] = desc.camera.resolution;
    say!(
        "scaling: {} {w}×{h}, {} per point, {} CPU(s) on {} NUMA node(s){}",
        desc.name,
        crate::util::format_duration(time.as_secs_f64()),
        all,
        machine.numa_nodes.len(),
        if machine.synthetic.is_some() {
            " (synthetic)"
        } else {
            ""
        }
    );

    let mut points: Vec<Point> = Vec::new();
    for &mode in &args.modes {
        for &c in &cores {
            let mut m = machine.clone();
            m.restrict_cpus(c);
            let plan = match mode {
                ScalingMode::ThreeLevel => m.plan(args.nodes.map(|n| n.min(c)), None, None),
                ScalingMode::SingleLevel => m.plan(Some(1), Some(1), None),
            }
            .map_err(CliError::input)?;
            let layout = {
                let n = &plan.nodes[0];
                format!("{}×{}×{}", plan.nodes.len(), n.groups, n.threads_per_group)
            };
            let mut runs = Vec::new();
            for _ in 0..args.repeat.max(1) {
                let run = RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?;
                let out = std::env::temp_dir()
                    .join(format!("imphoton-bench-scaling-{}.exr", std::process::id()));
                let job = JobDescription {
                    version: JOB_VERSION,
                    scene: scene.clone(),
                    resolution: Some(desc.camera.resolution),
                    camera: args.scene.camera.clone(),
                    method: MethodJob::Imphoton {
                        single_level: mode == ScalingMode::SingleLevel,
                        groups: None,
                        threads_per_group: None,
                        sync_every: 4,
                        photons_per_phase: args.photons_per_phase,
                        radius_scale: Some(crate::integrator::DEFAULT_RADIUS_SCALE),
                        alpha: crate::integrator::DEFAULT_ALPHA,
                        pin_threads: true,
                        estimator: args.estimator.estimator(),
                        // The paper's workload: light paths by power.
                        adapt_emission: false,
                    },
                    seed: 1,
                    max_depth: None,
                    nodes: plan.nodes.len() as u32,
                    quota_per_node: None,
                    snapshot_interval_ms: 1000,
                    first_phase: 1,
                    continues: None,
                    effects: crate::effects::EffectsChoice::Auto,
                    sampler: crate::sampling::SamplerKind::default(),
                    sequence_seed: 1,
                };
                let mut request = RenderRequest::measurement(
                    run,
                    job,
                    Workers::Spawn {
                        exe: exe.clone(),
                        nodes: plan.nodes.clone(),
                        bind: true,
                    },
                    out.clone(),
                    Duration::from_millis(500),
                );
                request.time = Some(time);
                let outcome =
                    coordinate(&request, &signals, &mut |_| {}).map_err(CliError::runtime)?;
                let _ = std::fs::remove_file(&out);
                if signals.count() > 0 {
                    return Err(CliError::runtime("interrupted"));
                }
                let parts = &outcome.merged.parts;
                let sum = |f: fn(&crate::shm::SnapshotMeta) -> u64| {
                    parts.iter().map(|(_, m)| f(m)).sum::<u64>()
                };
                runs.push(Point {
                    mode,
                    cores: c,
                    layout: layout.clone(),
                    seconds: outcome.status.elapsed.as_secs_f64(),
                    backward_paths: sum(|m| m.camera_paths),
                    forward_rays: sum(|m| m.forward_rays),
                    rays: sum(|m| m.rays),
                    render_seconds: parts
                        .iter()
                        .map(|(_, m)| m.elapsed_ns as f64 * 1e-9)
                        .fold(0.0, f64::max),
                });
            }
            runs.sort_by(|a, b| a.paths_per_second().total_cmp(&b.paths_per_second()));
            let p = runs[runs.len() / 2].clone();
            eprintln!(
                "imphoton: {} {c} core(s) ({}): {}paths/s, {}forward rays/s",
                mode.name(),
                p.layout,
                si(p.paths_per_second()),
                si(p.forward_per_second())
            );
            points.push(p);
        }
    }
    put!("{}", table(&points, time.as_secs_f64()));
    write_csv(&args.csv, &desc.name, &points)?;
    let svg = speedup_svg(&desc.name, &points);
    std::fs::write(&args.svg, svg)
        .map_err(|e| CliError::runtime(format!("{}: {e}", args.svg.display())))?;
    say!("wrote {} and {}", args.csv.display(), args.svg.display());
    Ok(())
}

fn one_core<'a>(points: &'a [Point], p: &Point) -> Option<&'a Point> {
    points.iter().find(|q| q.mode == p.mode && q.cores == 1)
}

fn speedups(points: &[Point], p: &Point) -> (Option<f64>, Option<f64>) {
    one_core(points, p).map_or((None, None), |b| {
        (
            Some(p.paths_per_second() / b.paths_per_second()),
            Some(p.forward_per_second() / b.forward_per_second()),
        )
    })
}

/// The paper's table: per mode, cores against backward paths and forward rays (counted in
/// the fixed time, rescaled to exactly `time` of rendering) and speedups.
fn table(points: &[Point], time: f64) -> String {
    let mut out = format!(
        "\n{:<13} {:>5} {:>9} {:>16} {:>16} {:>9} {:>9}\n",
        "mode", "cores", "p×g×t", "backward paths", "forward rays", "speedup", "(rays)"
    );
    for p in points {
        let (sp, sr) = speedups(points, p);
        let f = |s: Option<f64>| s.map_or("–".to_string(), |s| format!("{s:.2}"));
        out += &format!(
            "{:<13} {:>5} {:>9} {:>16} {:>16} {:>9} {:>9}\n",
            p.mode.name(),
            p.cores,
            p.layout,
            (p.paths_per_second() * time).round() as u64,
            (p.forward_per_second() * time).round() as u64,
            f(sp),
            f(sr)
        );
    }
    out
}

fn write_csv(path: &PathBuf, scene: &str, points: &[Point]) -> Result<(), CliError> {
    let mut csv = String::from(
        "scene,mode,cores,layout,seconds,render_seconds,backward_paths,forward_rays,rays,backward_paths_per_s,forward_rays_per_s,speedup_paths,speedup_forward_rays\n",
    );
    for p in points {
        let (sp, sr) = speedups(points, p);
        let f = |s: Option<f64>| s.map_or(String::new(), |s| format!("{s:.4}"));
        csv += &format!(
            "{scene},{},{},{},{:.3},{:.3},{},{},{},{:.1},{:.1},{},{}\n",
            p.mode.name(),
            p.cores,
            p.layout,
            p.seconds,
            p.render_seconds,
            p.backward_paths,
            p.forward_rays,
            p.rays,
            p.paths_per_second(),
            p.forward_per_second(),
            f(sp),
            f(sr)
        );
    }
    std::fs::write(path, csv).map_err(|e| CliError::runtime(format!("{}: {e}", path.display())))
}

fn speedup_svg(scene: &str, points: &[Point]) -> String {
    let mut series = Vec::new();
    let max_cores = points.iter().map(|p| p.cores).max().unwrap_or(1);
    series.push(Series {
        label: "ideal".into(),
        points: vec![(1.0, 1.0), (max_cores as f64, max_cores as f64)],
        dashed: true,
        colour: "#888888",
    });
    for (k, mode) in [ScalingMode::ThreeLevel, ScalingMode::SingleLevel]
        .into_iter()
        .enumerate()
    {
        let of_mode: Vec<&Point> = points.iter().filter(|p| p.mode == mode).collect();
        if of_mode.is_empty() {
            continue;
        }
        let curve = |paths: bool| -> Vec<(f64, f64)> {
            of_mode
                .iter()
                .filter_map(|p| {
                    let (sp, sr) = speedups(points, p);
                    Some((p.cores as f64, if paths { sp? } else { sr? }))
                })
                .collect()
        };
        series.push(Series {
            label: format!("{} paths", mode.name()),
            points: curve(true),
            dashed: false,
            colour: COLOURS[2 * k],
        });
        series.push(Series {
            label: format!("{} fwd rays", mode.name()),
            points: curve(false),
            dashed: true,
            colour: COLOURS[2 * k + 1],
        });
    }
    log_log_svg(
        &format!("Speedup against one core: {scene}"),
        "cores",
        "speedup",
        &series,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_core_counts_double_up_to_every_cpu() {
        assert_eq!(default_cores(1), vec![1]);
        assert_eq!(default_cores(2), vec![1, 2]);
        assert_eq!(default_cores(12), vec![1, 2, 4, 8, 12]);
        assert_eq!(default_cores(16), vec![1, 2, 4, 8, 16]);
    }
}
