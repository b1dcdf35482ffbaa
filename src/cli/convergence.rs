//! `imphoton convergence`: renders a scene with each method for a fixed time, logging the
//! error at every merge, then writes the error-versus-time plot (SVG, log–log), a Markdown
//! table of the time each method needs to reach 10 %, 5 %, 2 % and 1 %, and the curves' slopes.

use super::plot::{COLOURS, Series, log_log_svg};
use super::render::{finish, prepare};
use super::{
    CliError, EstimatorArg, ImphotonArgs, Method, ModeArg, RenderArgs, SamplerArg, SceneArgs,
};
use crate::accuracy::ConvergenceFit;
use crate::coordinator::{Machine, RenderRequest, Workers};
use crate::film::Exposure;
use crate::runtime::SignalWatcher;
use crate::shm::RunId;
use clap::Args;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Args, Debug)]
pub struct ConvergenceArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Render time per method, e.g. 120s.
    #[arg(long)]
    pub time: String,
    /// Directory for the logs, images, plot and table.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Methods to compare, comma separated: `imphoton` (the `mis` estimator), `seed` (the
    /// imphoton method with the paper's estimator), `path`.
    #[arg(long, value_delimiter = ',', default_value = "imphoton,path")]
    pub methods: Vec<ConvergenceMethod>,
    /// Samplers to render each method with, comma separated (`sobol`, `independent`); with
    /// more than one, each curve is named method-sampler.
    #[arg(long, value_delimiter = ',', default_value = "sobol")]
    pub samplers: Vec<SamplerArg>,
    /// Reference image for the true error (default for the built-in Cornell box at 256²:
    /// scenes/cornell-box/reference-256.exr when it can be found).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    #[arg(long)]
    pub reference_noise: Option<f64>,
    #[arg(long)]
    pub nodes: Option<usize>,
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Merge (and log) this often, milliseconds.
    #[arg(long, default_value_t = 500)]
    pub merge_ms: u64,
    #[arg(long, short)]
    pub quiet: bool,
}

/// A curve of the convergence study.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvergenceMethod {
    /// The imphoton method with the `mis` estimator.
    #[value(alias = "mis")]
    Imphoton,
    /// The imphoton method with the paper's estimator (all indirect light through the maps).
    Seed,
    /// The path tracer.
    Path,
}

impl ConvergenceMethod {
    /// Its name in file names and tables.
    fn name(self) -> &'static str {
        match self {
            Self::Imphoton => "imphoton",
            Self::Seed => "imphoton-seed",
            Self::Path => "path",
        }
    }

    fn method(self) -> (Method, EstimatorArg) {
        match self {
            Self::Imphoton => (Method::Imphoton, EstimatorArg::Mis),
            Self::Seed => (Method::Imphoton, EstimatorArg::Seed),
            Self::Path => (Method::Path, EstimatorArg::Mis),
        }
    }
}

/// Rows of a method's CSV log: (seconds, estimated error, true error).
fn read_log(path: &Path) -> Result<Vec<(f64, f64, Option<f64>)>, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::runtime(format!("{}: {e}", path.display())))?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|line| {
            let cols: Vec<&str> = line.split(',').collect();
            let secs = cols.first()?.parse().ok()?;
            let estimated = cols.get(5)?.parse().ok()?;
            let truth = cols.get(9).and_then(|c| c.parse().ok());
            Some((secs, estimated, truth))
        })
        .collect())
}

/// First time the curve is at or below `level`.
fn time_to(points: &[(f64, f64)], level: f64) -> Option<f64> {
    points.iter().find(|&&(_, e)| e <= level).map(|&(t, _)| t)
}

fn default_reference(args: &ConvergenceArgs) -> Option<PathBuf> {
    if args.reference.is_some() {
        return args.reference.clone();
    }
    if args.scene.scene.is_some()
        || args
            .scene
            .resolution
            .as_deref()
            .is_some_and(|r| r != "256x256")
        || args.scene.camera.is_some()
    {
        return None;
    }
    let candidates = [
        PathBuf::from("scenes/cornell-box/reference-256.exr"),
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/cornell-box/reference-256.exr"
        )),
    ];
    candidates.into_iter().find(|p| p.exists())
}

pub fn run(args: &ConvergenceArgs) -> Result<(), CliError> {
    let signals = SignalWatcher::install().map_err(CliError::runtime)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::runtime(format!("{}: {e}", args.out.display())))?;
    let reference = default_reference(args);
    let mut machine = Machine::read(None).map_err(CliError::runtime)?;
    if let Some(t) = args.threads {
        machine.restrict_cpus(t.max(1));
    }
    let mut series = Vec::new();
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| method | slope | 10 % | 5 % | 2 % | 1 % |\n|---|---|---|---|---|---|"
    );
    let mut curves = Vec::new();
    let runs: Vec<(ConvergenceMethod, SamplerArg)> = args
        .methods
        .iter()
        .flat_map(|&m| args.samplers.iter().map(move |&s| (m, s)))
        .collect();
    for (i, &(curve, sampler)) in runs.iter().enumerate() {
        let name = if args.samplers.len() > 1 {
            format!("{}-{}", curve.name(), sampler.kind().name())
        } else {
            curve.name().to_string()
        };
        let name = name.as_str();
        let (method, estimator) = curve.method();
        let log = args.out.join(format!("{name}.csv"));
        let render = RenderArgs {
            scene: args.scene.clone(),
            out: args.out.join(format!("{name}.exr")),
            time: Some(args.time.clone()),
            spp: None,
            seed: args.seed,
            method: Some(method),
            sampler,
            threads: None,
            nodes: args.nodes,
            no_bind: false,
            respawn: false,
            keep_segments: false,
            target_error: None,
            confidence: 0.95,
            error_metric: crate::accuracy::ErrorMetric::Rgb,
            reference: reference.clone(),
            reference_noise: args.reference_noise,
            log: Some(log.clone()),
            effects: "auto".into(),
            snapshot_interval_ms: Some(args.merge_ms.clamp(100, 1000)),
            max_depth: None,
            imphoton: ImphotonArgs {
                groups: None,
                threads_per_group: None,
                sync_every: 4,
                photons_per_phase: None,
                mode: ModeArg::ThreeLevel,
                radius_scale: None,
                alpha: crate::integrator::DEFAULT_ALPHA,
                no_pin: false,
                estimator,
                light_selection: super::LightSelectionArg::Adaptive,
            },
            no_png: false,
            exposure: None,
            preview_every: None,
            quiet: args.quiet,
            checkpoint: None,
            cluster: false,
            no_checkpoint: true,
            checkpoint_every: "60s".into(),
            merge_every: Some("500ms".into()),
            resume: None,
        };
        let plan = machine
            .plan(args.nodes, None, None)
            .map_err(CliError::input)?;
        let prepared = prepare(&render, plan.nodes.len() as u32)?;
        let exe = std::env::current_exe().map_err(|e| CliError::runtime(e.to_string()))?;
        let request = RenderRequest {
            run: RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?,
            job: prepared.job,
            workers: Workers::Spawn {
                exe,
                nodes: plan.nodes,
                bind: true,
            },
            time: prepared.time,
            out: render.out.clone(),
            preview: Some(Exposure::Auto),
            preview_every: None,
            write_every: None,
            merge_every: Duration::from_millis(args.merge_ms.max(50)),
            respawn: false,
            metadata: prepared.metadata,
            keep_segments: false,
            target_error: None,
            error_metric: render.error_metric,
            reference: prepared.reference,
            log: Some(log.clone()),
            checkpoint: None,
            checkpoint_every: Duration::from_secs(60),
            resume: None,
        };
        if !args.quiet {
            eprintln!("imphoton: convergence: {name} for {}", args.time);
        }
        finish(&request, &signals, args.quiet)?;
        if signals.count() > 0 {
            return Err(CliError::runtime("interrupted"));
        }
        let rows = read_log(&log)?;
        let has_truth = rows.iter().any(|r| r.2.is_some());
        let estimated: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, r.1)).collect();
        let truth: Vec<(f64, f64)> = rows.iter().filter_map(|r| r.2.map(|t| (r.0, t))).collect();
        let main = if has_truth { &truth } else { &estimated };
        let mut fit = ConvergenceFit::default();
        for &(t, e) in main {
            fit.push(t, e);
        }
        let slope = fit
            .fit()
            .map_or("–".to_string(), |(s, _)| format!("{s:.2}"));
        let cell = |level: f64| {
            time_to(main, level).map_or("not reached".to_string(), |t| format!("{t:.1} s"))
        };
        let _ = writeln!(
            table,
            "| {name} | {slope} | {} | {} | {} | {} |",
            cell(0.10),
            cell(0.05),
            cell(0.02),
            cell(0.01)
        );
        say!(
            "{name}: error-vs-time slope {slope} ({} error; ideal Monte Carlo −0.5)",
            if has_truth { "true" } else { "estimated" }
        );
        let colour = COLOURS[i % COLOURS.len()];
        if has_truth {
            series.push(Series {
                label: format!("{name} (true)"),
                points: truth.clone(),
                dashed: false,
                colour,
            });
        }
        series.push(Series {
            label: format!("{name} (estimated)"),
            points: estimated.clone(),
            dashed: true,
            colour,
        });
        curves.push(name.to_string());
    }
    let title = format!("relative RMS error vs time ({})", curves.join(" vs "));
    let svg = log_log_svg(&title, "seconds", "relative RMS error", &series);
    let svg_path = args.out.join("convergence.svg");
    std::fs::write(&svg_path, svg)
        .map_err(|e| CliError::runtime(format!("{}: {e}", svg_path.display())))?;
    let md_path = args.out.join("convergence.md");
    let note = match &reference {
        Some(r) => format!(
            "True error against `{}`; estimated error from the renders' own moments.\n\n",
            r.display()
        ),
        None => "No reference: times and slopes use the renders' estimated error.\n\n".to_string(),
    };
    std::fs::write(&md_path, format!("{note}{table}"))
        .map_err(|e| CliError::runtime(format!("{}: {e}", md_path.display())))?;
    put!("{table}");
    say!("→ {} and {}", svg_path.display(), md_path.display());
    Ok(())
}
