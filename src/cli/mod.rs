//! The command line (clap): parses arguments, runs the requested job, prints progress and
//! summaries, and maps failures to exit codes. The only room that exits the process.
//!
//! Exit codes: 0 success; 1 a failure while running (I/O, a lost worker with nothing saved);
//! 2 bad input (arguments, scene files, references, images) — the message names the file and
//! line.

/// `println!` that tolerates a closed stdout (`imphoton … | head`): the reader left, which is
/// not worth a panic.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that tolerates a closed stdout.
macro_rules! put {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

mod bench;
mod convergence;
mod framing;
mod diff;
mod falsecolor;
mod level3;
mod plot;
mod progress;
mod render;
mod scaling;
mod worker;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// A failure a subcommand reports: what went wrong and which exit code it deserves.
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub message: String,
}

impl CliError {
    /// Bad input: exit code 2.
    pub fn input(message: impl ToString) -> Self {
        Self {
            code: 2,
            message: message.to_string(),
        }
    }

    /// A failure while running: exit code 1.
    pub fn runtime(message: impl ToString) -> Self {
        Self {
            code: 1,
            message: message.to_string(),
        }
    }
}

#[derive(Parser, Debug)]
#[command(
    name = "imphoton",
    version,
    about = "Spectral bidirectional ray tracing with imphoton maps, for NUMA servers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene (the built-in Cornell box if none is given) to an EXR and a PNG preview.
    Render(RenderArgs),
    /// Benchmarks that print throughput figures.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Error of an image against a reference (and a per-pixel error image).
    Diff(diff::DiffArgs),
    /// Which light transport a scene needs, and why (what `--effects auto` simulates).
    Effects(EffectsArgs),
    /// False-colour picture of an EXR's luminance (cd/m²) or error layer (%), with a legend.
    Falsecolor(falsecolor::FalsecolorArgs),
    /// Whether two checkpoints estimate the same image (per-pixel Welch test, pooled).
    Compare(diff::CompareArgs),
    /// Error-versus-time curves, plot and table for several methods on one scene.
    Convergence(convergence::ConvergenceArgs),
    /// The machine's NUMA topology and the process plan (`--synthetic` for another machine).
    Topology(level3::TopologyArgs),
    /// Per-node tables of live or crashed runs from their shared-memory segments.
    Inspect(level3::InspectArgs),
    /// Rebuild an image from a run's node segments (e.g. after the coordinator died).
    Merge(level3::MergeArgs),
    /// Coordinate workers started by someone else (the launcher script).
    Coordinate(level3::CoordinateArgs),
    /// One worker process of a run (started by the coordinator or the launcher).
    Worker(worker::WorkerArgs),
}

/// Options shared by every command that loads a scene.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// A `.toml` scene file or a bare `.obj`; omitted: the built-in Cornell box.
    pub scene: Option<PathBuf>,
    /// Image size, e.g. 512x512 (overrides the scene's camera).
    #[arg(long, value_name = "WxH")]
    pub resolution: Option<String>,
    /// Camera `px,py,pz:tx,ty,tz:fov[:ux,uy,uz]` (position, look-at target, fov in degrees
    /// along the shorter side, optional up vector). Without it, a scene with no camera is
    /// framed automatically (from +z, or the axis view that sees the most light).
    #[arg(long, allow_hyphen_values = true, value_name = "P:T:FOV[:UP]")]
    pub camera: Option<String>,
}

impl SceneArgs {
    /// The scene as a job names it: the built-in box, or the file by its absolute path (so
    /// workers started elsewhere find it).
    pub fn scene_ref(&self) -> crate::runtime::SceneRef {
        match &self.scene {
            None => crate::runtime::SceneRef::Builtin,
            Some(p) => crate::runtime::SceneRef::File(
                std::fs::canonicalize(p)
                    .unwrap_or_else(|_| p.clone())
                    .to_string_lossy()
                    .into_owned(),
            ),
        }
    }
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output EXR (a PNG preview is written beside it).
    #[arg(long, short, default_value = "render.exr")]
    pub out: PathBuf,
    /// Stop after this long, e.g. 30s, 5m, 1h.
    #[arg(long)]
    pub time: Option<String>,
    /// Stop after this many samples per pixel — for imphoton, phases (one camera path per
    /// pixel each). Default when no --time is given: 64.
    #[arg(long)]
    pub spp: Option<u32>,
    /// Seed of every random stream; the same seed and settings reproduce a render.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Light-transport method.
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Where path samples come from: Owen-scrambled Sobol points for the first vertices, or
    /// independent random numbers throughout.
    #[arg(long, value_enum, default_value = "sobol")]
    pub sampler: SamplerArg,
    /// Use only the first N CPUs this process may use (default: all).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Worker processes: default one per NUMA node; more than the machine has splits its CPUs
    /// into disjoint virtual nodes.
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Do not bind workers to their node's CPUs and memory.
    #[arg(long)]
    pub no_bind: bool,
    /// Restart a worker that dies (its last snapshot is kept either way).
    #[arg(long)]
    pub respawn: bool,
    /// Keep the run's shared-memory segments afterwards (for `imphoton inspect`).
    #[arg(long)]
    pub keep_segments: bool,
    /// Stop once the estimated relative error (at --confidence) is at most this, e.g. 0.02.
    #[arg(long)]
    pub target_error: Option<f64>,
    /// What the estimated error (progress, log, --target-error) is the relative error of:
    /// every pixel's R, G and B (rgb, the Cornell reference's metric), or its luminance alone
    /// (luminance; for scenes whose brightest pixels are saturated colours, such as LEDs seen
    /// directly, where a channel near zero makes the per-channel figure jump). A --reference
    /// is measured in the same metric.
    #[arg(long, value_enum, default_value = "rgb")]
    pub error_metric: crate::accuracy::ErrorMetric,
    /// Confidence of the error bound that --target-error is checked against.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// A reference EXR: every merge also reports the true relative error against it.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// The reference's own relative noise, subtracted in quadrature (the Cornell reference's
    /// is 0.008; default 0.008 for it, else 0).
    #[arg(long)]
    pub reference_noise: Option<f64>,
    /// Write one CSV row per merge: time, phases, paths, rays, estimated and true error.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Which effects to simulate: auto (what the scene needs, see `imphoton effects`), all,
    /// or a comma list of direct, indirect, caustics, camera-specular, dispersion.
    #[arg(long, default_value = "auto")]
    pub effects: String,
    /// How often workers publish film snapshots, milliseconds (default 1000; 250 with
    /// --target-error, so the stop follows the estimate closely). A worker stretches it to
    /// 100 times its last publish's duration, so publishing stays under 1 % of its time.
    #[arg(long)]
    pub snapshot_interval_ms: Option<u64>,
    /// Longest path, in bounces.
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Where to keep the checkpoint, rewritten every --checkpoint-every and at every stop
    /// (default: the output's name with `.ckpt`).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Write no checkpoint.
    #[arg(long, conflicts_with = "checkpoint")]
    pub no_checkpoint: bool,
    #[arg(long, default_value = "60s")]
    pub checkpoint_every: String,
    /// How often the coordinator merges the workers' snapshots (at least 50ms; default 500ms,
    /// 250ms with --target-error). Each merge reads every node's snapshot, and only fresh
    /// ones are merged: raise it for many nodes at high resolution (see the README's merge
    /// overhead model).
    #[arg(long)]
    pub merge_every: Option<String>,
    /// Run as one rank of an MPI job (`mpirun -np K imphoton render --cluster …`; needs the
    /// `mpi` feature): one rank per NUMA node, rank 0 coordinates.
    #[arg(long)]
    pub cluster: bool,
    /// Continue the render saved in this checkpoint (same scene and settings). --spp counts
    /// the total with the checkpoint's phases, --time this session only. Work a killed
    /// coordinator left in shared memory is folded in first.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub imphoton: ImphotonArgs,
    /// Skip the PNG preview.
    #[arg(long)]
    pub no_png: bool,
    /// Expose the PNG preview at this many stops (the factor is 2^EV), e.g. 12 or -1.5.
    /// Default: automatic, from the image (its log-average luminance shown as 18 % grey,
    /// Reinhard et al. 2002). The EXR is linear and physical either way.
    #[arg(long, value_name = "EV", allow_negative_numbers = true)]
    pub exposure: Option<f64>,
    /// Rewrite the PNG preview beside the EXR this often while rendering (from the merged
    /// film, atomically: temp file + rename), e.g. 10s, so a viewer can watch the render.
    #[arg(long, value_name = "DURATION", conflicts_with = "no_png")]
    pub preview_every: Option<String>,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Bidirectional: camera paths leave imphotons, light paths gather into them (default).
    Imphoton,
    /// Unidirectional path tracing with next-event estimation and MIS (the reference).
    Path,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeArg {
    /// Groups of threads with random tile masks, cross-map gathering (and processes per node).
    ThreeLevel,
    /// The baseline: one tile queue, one map, barriers across all threads.
    SingleLevel,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimatorArg {
    /// MIS over camera paths (next-event estimation at every diffuse vertex) and merging at
    /// the imphotons: merging keeps what only light paths find (default).
    Mis,
    /// The paper's rule: all indirect light and caustics through the imphoton maps.
    Seed,
}

impl EstimatorArg {
    pub fn estimator(self) -> crate::integrator::Estimator {
        match self {
            Self::Mis => crate::integrator::Estimator::Mis,
            Self::Seed => crate::integrator::Estimator::Seed,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerArg {
    /// Owen-scrambled Sobol (stratified) for the first bounces, independent past them.
    Sobol,
    /// Independent random numbers for every sample.
    Independent,
}

impl SamplerArg {
    pub fn kind(self) -> crate::sampling::SamplerKind {
        match self {
            Self::Sobol => crate::sampling::SamplerKind::Sobol,
            Self::Independent => crate::sampling::SamplerKind::Independent,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightSelectionArg {
    /// By power × how much of the merged image each luminaire's light paths carried in
    /// earlier phases (10 % always by power), re-chosen at every meeting.
    Adaptive,
    /// By power, as next-event estimation.
    Power,
}

/// Parameters of the imphoton method and its parallel levels.
#[derive(Args, Debug, Clone)]
pub struct ImphotonArgs {
    /// Thread groups per process, each with its own mask and map (default from the CPU count).
    #[arg(long)]
    pub groups: Option<usize>,
    /// Threads per group (default from the CPU count).
    #[arg(long)]
    pub threads_per_group: Option<usize>,
    /// Phases between the meetings where masks are re-dealt.
    #[arg(long, default_value_t = 4)]
    pub sync_every: u64,
    /// Light paths per phase for the whole process if every pixel saw a surface (default: two
    /// per pixel with `--estimator mis`, one with `seed`, the paper's); a phase traces this
    /// times the share of pixels whose camera paths leave imphotons, so pixels that see
    /// nothing ask for no light paths.
    #[arg(long)]
    pub photons_per_phase: Option<u64>,
    #[arg(long, value_enum, default_value = "three-level")]
    pub mode: ModeArg,
    /// How camera and light paths are combined.
    #[arg(long, value_enum, default_value = "mis")]
    pub estimator: EstimatorArg,
    /// How light paths pick their emitters.
    #[arg(long, value_enum, default_value = "adaptive")]
    pub light_selection: LightSelectionArg,
    /// Initial gather radius as a multiple of the median pixel footprint (default: 2 in a scene
    /// with caustics, 3 in one without; see `imphoton effects`).
    #[arg(long)]
    pub radius_scale: Option<f32>,
    /// Radius reduction α of progressive photon mapping (0 < α < 1).
    #[arg(long, default_value_t = crate::integrator::DEFAULT_ALPHA)]
    pub alpha: f32,
    /// Do not pin threads to CPUs.
    #[arg(long)]
    pub no_pin: bool,
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// Closest-hit and shadow-ray throughput on incoherent rays inside the scene's bounds.
    Rays(bench::RaysArgs),
    /// Scene load and BVH build of a generated mesh: time and peak memory per triangle.
    Load(bench::LoadArgs),
    /// Imphoton phase throughput per thread and barrier losses, three-level and single-level.
    Phases(bench::PhasesArgs),
    /// Cost of a shared-memory snapshot and a merge per image size, and a worker's throughput
    /// with the coordinator merging every 100 ms versus never.
    Snapshot(bench::SnapshotArgs),
    /// Render time with every effect simulated against `--effects auto`.
    Effects(bench::EffectsBenchArgs),
    /// The paper's scaling experiment: backward paths and forward rays in a fixed time per
    /// core count, three-level against single-level, with speedups (table, CSV, SVG).
    Scaling(scaling::ScalingArgs),
}

/// Parses the command line, runs it and returns the process exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render::run(&args),
        Command::Bench(BenchCommand::Rays(args)) => bench::rays(&args),
        Command::Bench(BenchCommand::Load(args)) => bench::load(&args),
        Command::Bench(BenchCommand::Phases(args)) => bench::phases(&args),
        Command::Bench(BenchCommand::Snapshot(args)) => bench::snapshot(&args),
        Command::Bench(BenchCommand::Effects(args)) => bench::effects(&args),
        Command::Bench(BenchCommand::Scaling(args)) => scaling::scaling(&args),
        Command::Diff(args) => diff::run(&args),
        Command::Compare(args) => diff::compare(&args),
        Command::Falsecolor(args) => falsecolor::run(&args),
        Command::Convergence(args) => convergence::run(&args),
        Command::Effects(args) => effects(&args),
        Command::Topology(args) => level3::topology(&args),
        Command::Inspect(args) => level3::inspect(&args),
        Command::Merge(args) => level3::merge(&args),
        Command::Coordinate(args) => level3::coordinate(&args),
        Command::Worker(args) => worker::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("imphoton: error: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}

#[derive(Args, Debug)]
pub struct EffectsArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

fn effects(args: &EffectsArgs) -> Result<(), CliError> {
    let desc = load_scene(&args.scene)?;
    let world = crate::world::World::from_desc(&desc)
        .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
    let plan = crate::effects::analyse(&world);
    if args.json {
        say!("{}", plan.to_json());
    } else {
        say!("effects of {} ({}):", desc.name, desc.source);
        put!("{}", plan.describe());
    }
    Ok(())
}

/// Threads available to this process (its CPU affinity mask), at least 1.
pub(crate) fn available_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Loads the scene the arguments name and applies the overrides (an automatic camera is framed
/// for the final resolution and turned to the view that sees light); prints the load warnings,
/// once each, and how the camera was framed.
pub(crate) fn load_scene(args: &SceneArgs) -> Result<crate::scene::SceneDesc, CliError> {
    let mut desc = match &args.scene {
        Some(path) => crate::scene::load_scene(path).map_err(CliError::input)?,
        None => crate::scene::builtin_cornell_box(),
    };
    if let Some(text) = &args.camera {
        desc.camera =
            crate::scene::parse_camera_override(text, &desc.camera).map_err(CliError::input)?;
        desc.framing = None;
    }
    if let Some(text) = &args.resolution {
        desc.set_resolution(parse_resolution(text).map_err(CliError::input)?);
    }
    let framing = framing::choose_view(&mut desc)?;
    print_warnings(&desc.warnings);
    if let Some(note) = framing {
        eprintln!("imphoton: {note}");
    }
    Ok(desc)
}

/// Scene warnings, each once, with their number when there are many.
fn print_warnings(warnings: &[String]) {
    let mut seen = std::collections::HashSet::new();
    let unique: Vec<&String> = warnings.iter().filter(|w| seen.insert(*w)).collect();
    for w in &unique {
        eprintln!("imphoton: warning: {w}");
    }
    if unique.len() > 5 {
        eprintln!(
            "imphoton: {} warnings about the scene files (above)",
            unique.len()
        );
    }
}

/// Parses "WxH" with each side 1..=16384 and at most 2²⁶ pixels.
pub(crate) fn parse_resolution(text: &str) -> Result<[u32; 2], String> {
    let bad = || {
        format!(
            "--resolution {text:?}: expected WxH, e.g. 512x512, each side 1..=16384, at most 67108864 pixels"
        )
    };
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) || (w as u64 * h as u64) > 1 << 26 {
        return Err(bad());
    }
    Ok([w, h])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolutions_parse_and_absurd_ones_are_refused() {
        assert_eq!(parse_resolution("640x480"), Ok([640, 480]));
        assert!(parse_resolution("0x10").is_err());
        assert!(parse_resolution("100000x10").is_err());
        assert!(parse_resolution("16384x16384").is_err());
        assert!(parse_resolution("abc").is_err());
    }
}
