//! `imphoton render` and `imphoton coordinate`: plan the processes, start (or expect) the
//! workers, follow their progress, write the result.

use super::progress::{ProgressDisplay, si};
use super::{CliError, LightSelectionArg, Method, ModeArg, RenderArgs, load_scene};
use crate::coordinator::{
    Checkpoint, Continuation, Digest, FoldError, Machine, NodeStatus, Outcome, Reference,
    RenderRequest, Status, TargetError, Workers, coordinate, fold_run, orphans_of,
};
use crate::film::{Exposure, ImageMetadata, MAX_STOPS};
use crate::runtime::{JOB_VERSION, JobDescription, MethodJob, SignalWatcher};
use crate::shm::RunId;
use crate::util::{format_duration, parse_duration};
use std::time::Duration;

/// The parts of a render request both `render` and `coordinate` derive from the arguments.
pub(super) struct Prepared {
    pub job: JobDescription,
    pub target_error: Option<TargetError>,
    pub reference: Option<Reference>,
    pub time: Option<Duration>,
    pub metadata: ImageMetadata,
    pub name: String,
    pub resolution: [u32; 2],
    pub checkpoint: Option<std::path::PathBuf>,
    pub checkpoint_every: Duration,
    pub merge_every: Duration,
    pub resume: Option<Continuation>,
    /// The PNG preview's exposure (`None`: no PNG) and how often it is rewritten meanwhile.
    pub preview: Option<Exposure>,
    pub preview_every: Option<Duration>,
}

/// Folds into `c` the work killed coordinators of its render left in shared memory (saving
/// the fold back to `path` and removing the folded segments).
fn fold_orphans(mut c: Checkpoint, path: &std::path::Path) -> Result<Checkpoint, CliError> {
    for run in orphans_of(&c) {
        match fold_run(run, Some((&c, path))) {
            Ok((folded, _)) => {
                let gained = folded.work.phases.saturating_sub(c.work.phases);
                folded.write(path).map_err(CliError::runtime)?;
                let _ = crate::shm::unlink_run(run);
                eprintln!(
                    "imphoton: folded run {run} (its coordinator is gone) into {}: {} phases in all, {gained} more",
                    path.display(),
                    folded.work.phases
                );
                c = folded;
            }
            Err(FoldError::NothingPublished(_)) => {
                // Dead before its first snapshot: nothing to keep.
                let _ = crate::shm::unlink_run(run);
            }
            Err(e) => eprintln!("imphoton: warning: run {run} not folded: {e}"),
        }
    }
    Ok(c)
}

pub(super) fn prepare(args: &RenderArgs, nodes: u32) -> Result<Prepared, CliError> {
    let desc = load_scene(&args.scene)?;
    // Validate the whole scene here, so bad input fails before any worker starts.
    crate::world::World::from_desc(&desc)
        .map_err(|e| CliError::input(format!("{}: {e}", desc.source)))?;
    let time = match &args.time {
        Some(t) => Some(parse_duration(t).map_err(|e| CliError::input(format!("--time: {e}")))?),
        None => desc.render.time_s.map(Duration::from_secs_f64),
    };
    let resumed = match &args.resume {
        Some(path) => Some((Checkpoint::read(path).map_err(CliError::input)?, path)),
        None => None,
    };
    let spp = args
        .spp
        .or(desc.render.spp)
        .or(if time.is_none() && args.target_error.is_none() {
            Some(64)
        } else {
            None
        });
    if spp == Some(0) {
        return Err(CliError::input("--spp must be at least 1"));
    }
    let method = match (args.method, desc.render.method.as_deref()) {
        (Some(m), _) => m,
        (None, Some("path")) => Method::Path,
        (None, Some("imphoton") | None) => Method::Imphoton,
        (None, Some(other)) => {
            return Err(CliError::input(format!(
                "{}: unknown render method {other:?} (imphoton, path)",
                desc.source
            )));
        }
    };
    let ia = &args.imphoton;
    if !(ia.alpha > 0.0 && ia.alpha < 1.0) {
        return Err(CliError::input("--alpha must lie strictly between 0 and 1"));
    }
    if ia.radius_scale.is_some_and(|s| !(s > 0.0 && s.is_finite())) {
        return Err(CliError::input("--radius-scale must be a positive number"));
    }
    if ia.sync_every == 0 {
        return Err(CliError::input("--sync-every must be at least 1"));
    }
    let scene = args.scene.scene_ref();
    let method_job = match method {
        Method::Path => MethodJob::Path,
        Method::Imphoton => MethodJob::Imphoton {
            single_level: ia.mode == ModeArg::SingleLevel,
            groups: ia.groups,
            threads_per_group: ia.threads_per_group,
            sync_every: ia.sync_every,
            photons_per_phase: ia.photons_per_phase.or(desc.render.photons_per_phase),
            radius_scale: ia.radius_scale,
            alpha: ia.alpha,
            pin_threads: !ia.no_pin,
            estimator: ia.estimator.estimator(),
            adapt_emission: ia.light_selection == LightSelectionArg::Adaptive,
        },
    };
    let seed = args.seed.or(desc.render.seed).unwrap_or(1);
    // A halting render stops at the first merge whose bound meets the target: how often
    // snapshots are published and merged is how late it can stop.
    let halting = args.target_error.is_some();
    let job = JobDescription {
        version: JOB_VERSION,
        scene,
        resolution: Some(desc.camera.resolution),
        camera: None,
        method: method_job,
        seed,
        max_depth: args.max_depth.or(desc.render.max_depth),
        nodes,
        quota_per_node: spp.map(|s| (s as u64).div_ceil(nodes as u64)),
        snapshot_interval_ms: args
            .snapshot_interval_ms
            .unwrap_or(if halting { 250 } else { 1000 }),
        first_phase: 1,
        continues: None,
        effects: crate::effects::EffectsChoice::parse(&args.effects).map_err(CliError::input)?,
        sampler: args.sampler.kind(),
        sequence_seed: seed,
    };
    let method_name = match (method, ia.mode) {
        (Method::Path, _) => "path".to_string(),
        (Method::Imphoton, mode) => format!(
            "imphoton {}, estimator {}",
            match mode {
                ModeArg::ThreeLevel => "three-level",
                ModeArg::SingleLevel => "single-level",
            },
            ia.estimator.estimator().name()
        ),
    };
    // The camera override is already applied to the resolution/camera of `desc`; workers get
    // the same override text, or the automatic camera chosen here (so every node frames alike).
    let mut job = job;
    job.camera = match &desc.framing {
        Some(_) => Some(crate::scene::camera_override_text(&desc.camera)),
        None => args.scene.camera.clone(),
    };
    let resume = match resumed {
        None => None,
        Some((c, path)) => {
            // Refuse before touching anything; then fold what killed runs of this render
            // left, and render what the checkpoint lacks (--spp is the total).
            let now = Digest::of(&job).map_err(CliError::input)?;
            c.check_compatible(&now, path).map_err(CliError::input)?;
            let c = fold_orphans(c, path)?;
            if let Some(total) = spp {
                let have = c.work.phases;
                if have >= total as u64 {
                    return Err(CliError::input(format!(
                        "{} already holds {have} phases, --spp {total} asks for no more; raise --spp, \
                         or write its image with `imphoton merge --checkpoint {}`",
                        path.display(),
                        path.display()
                    )));
                }
                job.quota_per_node = Some((total as u64 - have).div_ceil(nodes as u64));
            }
            c.continue_job(&mut job);
            Some(Continuation::of(&c))
        }
    };
    let mut metadata = ImageMetadata::default()
        .with("scene", &desc.name)
        .with("method", method_name)
        .with("seed", job.seed);
    if let Some(framing) = &desc.framing {
        metadata = metadata.with(
            "camera",
            format!(
                "framed from {} (automatic; --camera overrides)",
                framing.view.label()
            ),
        );
    }
    let checkpoint_every = parse_duration(&args.checkpoint_every)
        .map_err(|e| CliError::input(format!("--checkpoint-every: {e}")))?;
    let merge_every = parse_duration(args.merge_every.as_deref().unwrap_or(if halting {
        "250ms"
    } else {
        "500ms"
    }))
    .map_err(|e| CliError::input(format!("--merge-every: {e}")))?
    .max(Duration::from_millis(50));
    let checkpoint = if args.no_checkpoint {
        None
    } else {
        Some(
            args.checkpoint
                .clone()
                .unwrap_or_else(|| args.out.with_extension("ckpt")),
        )
    };
    let exposure = match args.exposure {
        None => Exposure::Auto,
        Some(ev) if ev.is_finite() && ev.abs() <= MAX_STOPS => Exposure::Stops(ev),
        Some(ev) => {
            return Err(CliError::input(format!(
                "--exposure {ev}: expected stops between -{MAX_STOPS} and {MAX_STOPS}"
            )));
        }
    };
    let preview = (!args.no_png).then_some(exposure);
    let preview_every = match &args.preview_every {
        None => None,
        Some(text) => Some(
            parse_duration(text)
                .map_err(|e| CliError::input(format!("--preview-every: {e}")))?
                .max(Duration::from_millis(100)),
        ),
    };
    let target_error = match args.target_error {
        None => None,
        Some(e) if e > 0.0 && e.is_finite() && args.confidence > 0.0 && args.confidence < 1.0 => {
            Some(TargetError {
                error: e,
                confidence: args.confidence,
            })
        }
        Some(_) => {
            return Err(CliError::input(
                "--target-error must be positive and --confidence strictly between 0 and 1",
            ));
        }
    };
    let reference = match &args.reference {
        None => None,
        Some(path) => {
            let image = crate::film::read_exr_rgb(path).map_err(CliError::input)?;
            if [image.width, image.height] != desc.camera.resolution {
                return Err(CliError::input(format!(
                    "{}: reference is {}×{}, the render {}×{}",
                    path.display(),
                    image.width,
                    image.height,
                    desc.camera.resolution[0],
                    desc.camera.resolution[1]
                )));
            }
            let cornell = path.file_name().is_some_and(|n| n == "reference-256.exr");
            let noise = args
                .reference_noise
                .unwrap_or(if cornell { 0.008 } else { 0.0 });
            Some(Reference { image, noise })
        }
    };
    Ok(Prepared {
        job,
        target_error,
        reference,
        time,
        metadata,
        name: desc.name,
        resolution: desc.camera.resolution,
        checkpoint,
        checkpoint_every,
        merge_every,
        resume,
        preview,
        preview_every,
    })
}

/// A progress line from a coordinator status.
pub(super) fn status_line(s: &Status) -> String {
    let secs = s.elapsed.as_secs_f64().max(1e-9);
    let nodes: Vec<String> = s
        .nodes
        .iter()
        .map(|n| {
            let phases = n.info.as_ref().map_or(0, |i| i.live.phases);
            match &n.status {
                NodeStatus::Starting => format!("n{}:start", n.node),
                NodeStatus::Running => format!("n{}:{phases}", n.node),
                NodeStatus::Done => format!("n{}:{phases}✓", n.node),
                NodeStatus::Lost(_) => format!("n{}:lost", n.node),
            }
        })
        .collect();
    let error = match s.error.value() {
        Some(e) if s.phases > 0 => format!("{:.1}%", 100.0 * e),
        _ => "–".to_string(),
    };
    let truth = s
        .true_error
        .map_or(String::new(), |e| format!(" (true {:.1}%)", 100.0 * e));
    let eta = s
        .eta
        .map_or(String::new(), |e| format!("  ETA {}", format_duration(e)));
    format!(
        "{} phases [{}]  {}rays/s  est. error {error}{truth}{eta}{}",
        s.phases,
        nodes.join(" "),
        si(s.rays as f64 / secs),
        s.stop_reason
            .map_or(String::new(), |r| format!("  stopping: {r}"))
    )
}

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    if args.cluster {
        return run_cluster(args);
    }
    let signals = SignalWatcher::install().map_err(CliError::runtime)?;
    let mut machine = Machine::read(None).map_err(CliError::runtime)?;
    if let Some(t) = args.threads {
        machine.restrict_cpus(t.max(1));
    }
    let single_level =
        args.imphoton.mode == ModeArg::SingleLevel && args.method != Some(Method::Path);
    let nodes = if single_level { Some(1) } else { args.nodes };
    let plan = machine
        .plan(
            nodes,
            if single_level {
                Some(1)
            } else {
                args.imphoton.groups
            },
            args.imphoton.threads_per_group,
        )
        .map_err(CliError::input)?;
    let prepared = prepare(args, plan.nodes.len() as u32)?;
    let run = RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?;
    if !args.quiet {
        let [w, h] = prepared.resolution;
        eprintln!("imphoton: {} {w}×{h}, run {run}", prepared.name);
        eprint!("{}", plan.describe());
    }
    let exe = std::env::current_exe()
        .map_err(|e| CliError::runtime(format!("locating this binary: {e}")))?;
    let request = prepared.into_request(
        args,
        run,
        Workers::Spawn {
            exe,
            nodes: plan.nodes,
            bind: !args.no_bind,
        },
    );
    finish(&request, &signals, args.quiet)
}

#[cfg(not(feature = "mpi"))]
fn run_cluster(_: &RenderArgs) -> Result<(), CliError> {
    Err(CliError::input(
        "--cluster: this imphoton was built without the `mpi` feature (cargo build --release --features mpi)",
    ))
}

/// `mpirun -np K imphoton render --cluster …`: rank 0 coordinates, every rank renders.
#[cfg(feature = "mpi")]
fn run_cluster(args: &RenderArgs) -> Result<(), CliError> {
    use crate::coordinator::Cluster;
    let signals = SignalWatcher::install().map_err(CliError::runtime)?;
    let cluster = Cluster::init().map_err(CliError::runtime)?;
    let exe = std::env::current_exe()
        .map_err(|e| CliError::runtime(format!("locating this binary: {e}")))?;
    if cluster.rank() != 0 {
        let job = cluster.share_job(None).map_err(CliError::runtime)?;
        return cluster
            .follow(&job, &exe, !args.no_bind, &signals)
            .map_err(CliError::runtime);
    }
    let ranks = cluster.size();
    // This rank's share of the host, as mpirun bound it: one worker process.
    let planned = Machine::read(None)
        .map_err(CliError::runtime)
        .and_then(|m| {
            m.plan(
                Some(1),
                args.imphoton.groups,
                args.imphoton.threads_per_group,
            )
            .map_err(CliError::input)
        })
        .and_then(|plan| Ok((plan, prepare(args, ranks)?)));
    let (plan, prepared) = match planned {
        Ok(p) => p,
        Err(e) => {
            let _ = cluster.share_job(None);
            return Err(e);
        }
    };
    cluster
        .share_job(Some(prepared.job.encode()))
        .map_err(CliError::runtime)?;
    let run = RunId::random().map_err(|e| CliError::runtime(format!("run id: {e}")))?;
    if !args.quiet {
        let [w, h] = prepared.resolution;
        eprintln!(
            "imphoton: {} {w}×{h}, run {run}, cluster of {ranks} rank(s)",
            prepared.name
        );
        eprint!("{}", plan.describe());
    }
    let mut request = prepared.into_request(
        args,
        run,
        Workers::Cluster {
            exe,
            local: plan.nodes,
            bind: !args.no_bind,
            remote: (1..ranks).collect(),
        },
    );
    // A rank's worker is not rank 0's to restart.
    request.respawn = false;
    finish_with(&request, &signals, args.quiet, |progress| {
        let (outcome, traffic) = cluster
            .lead(&request, &signals, progress)
            .map_err(CliError::runtime)?;
        if !args.quiet {
            let merges = outcome.status.merges.max(1) as f64;
            eprintln!(
                "imphoton: cluster traffic: {}; {} merges, {:.2} ms each",
                traffic.describe(),
                outcome.status.merges,
                1e3 * outcome.status.merge_seconds / merges
            );
        }
        Ok(outcome)
    })
}

impl Prepared {
    /// The coordinator's request for these arguments, run and workers.
    pub(super) fn into_request(
        self,
        args: &RenderArgs,
        run: RunId,
        workers: Workers,
    ) -> RenderRequest {
        RenderRequest {
            run,
            job: self.job,
            workers,
            time: self.time,
            out: args.out.clone(),
            preview: self.preview,
            preview_every: self.preview_every,
            write_every: Some(Duration::from_secs(30)),
            merge_every: self.merge_every,
            respawn: args.respawn,
            metadata: self.metadata,
            keep_segments: args.keep_segments,
            target_error: self.target_error,
            error_metric: args.error_metric,
            reference: self.reference,
            log: args.log.clone(),
            checkpoint: self.checkpoint,
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
        }
    }
}

/// Runs a prepared request and prints its summary.
pub(super) fn finish(
    request: &RenderRequest,
    signals: &SignalWatcher,
    quiet: bool,
) -> Result<(), CliError> {
    finish_with(request, signals, quiet, |progress| {
        coordinate(request, signals, progress).map_err(CliError::runtime)
    })
}

/// Like [`finish`], with `drive` doing the coordination (given the progress display).
pub(super) fn finish_with(
    request: &RenderRequest,
    signals: &SignalWatcher,
    quiet: bool,
    drive: impl FnOnce(&mut (dyn FnMut(&Status) + Send)) -> Result<Outcome, CliError>,
) -> Result<(), CliError> {
    let mut display = ProgressDisplay::new(quiet);
    let quota = request
        .job
        .quota_per_node
        .map(|q| q * request.job.nodes as u64);
    let time = request.time;
    let outcome = drive(&mut |s| {
        let secs = s.elapsed.as_secs_f64();
        let fraction = match (quota, time) {
            (Some(q), Some(t)) => Some((s.phases as f64 / q as f64).max(secs / t.as_secs_f64())),
            (Some(q), None) => Some(s.phases as f64 / q as f64),
            (None, Some(t)) => Some(secs / t.as_secs_f64()),
            (None, None) => None,
        };
        display.update(fraction, &status_line(s));
    });
    display.finish();
    let outcome = outcome?;
    for (node, why) in &outcome.lost {
        eprintln!(
            "imphoton: warning: node {node} was lost ({why}); its last snapshot is in the image"
        );
    }
    let [w, h] = [outcome.merged.film.width, outcome.merged.film.height];
    let secs = outcome.status.elapsed.as_secs_f64();
    let (phases, rays) = outcome.merged.this_run();
    let in_all = if request.resume.is_some() {
        format!(" ({} in all)", outcome.merged.phases())
    } else {
        String::new()
    };
    // Level 3 with nodes part-way through their phases (each renders the whole image, from
    // its own tile k/N of the way round): say first what the merged image holds.
    let fewest = outcome.status.error.min_count;
    let held = if fewest.is_finite() && fewest as u64 > outcome.merged.phases() {
        format!(
            "every pixel has {} or more estimates ({} complete phases{in_all}; the nodes' part phases cover the rest)",
            fewest as u64, phases
        )
    } else {
        format!("{phases} {}{in_all}", plural(phases, "phase", "phases"))
    };
    let camera = request
        .metadata
        .entries
        .iter()
        .find(|(k, _)| k == "camera")
        .map_or(String::new(), |(_, v)| format!(", camera {v}"));
    let preview = outcome.written.preview.map_or(String::new(), |e| {
        format!(", PNG preview at {}", e.describe())
    });
    say!(
        "rendered {w}×{h}: {held} over {} {} in {}, {}rays ({}rays/s), {}{camera} → {}{preview}",
        request.job.nodes,
        plural(request.job.nodes as u64, "process", "processes"),
        format_duration(secs),
        si(rays as f64),
        si(rays as f64 / secs.max(1e-9)),
        outcome.status.error.describe(),
        outcome.written.exr.display()
    );
    if outcome.status.error.black && outcome.merged.phases() > 0 {
        eprintln!(
            "imphoton: warning: the image is black: no light reached the camera{}",
            if request.target_error.is_some() {
                "; --target-error cannot be met (check the camera with --camera and the lights)"
            } else {
                " (check the camera with --camera and the lights)"
            }
        );
    }
    if outcome.checkpoint_failed {
        eprintln!(
            "imphoton: warning: the final checkpoint was not written; run {}'s segments are kept: `imphoton merge {} --checkpoint FILE` saves them",
            request.run, request.run
        );
    } else if let Some(path) = request.checkpoint.as_ref().filter(|p| p.exists())
        && !quiet
    {
        eprintln!(
            "imphoton: checkpoint {} (continue with --resume)",
            path.display()
        );
    }
    if let Some((wanted, why)) = &outcome.written.rescued_from {
        return Err(CliError::runtime(format!(
            "could not write {} ({why}); the render was saved to {}",
            wanted.display(),
            outcome.written.exr.display()
        )));
    }
    if signals.count() > 0 {
        eprintln!(
            "imphoton: interrupted ({}); the image holds everything rendered until then",
            signals.last().unwrap_or("signal")
        );
    }
    Ok(())
}

fn plural<'a>(n: u64, one: &'a str, many: &'a str) -> &'a str {
    if n == 1 { one } else { many }
}
