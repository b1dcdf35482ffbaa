//! The coordinator (level 3): creates the run's control segment, starts one worker process
//! per planned node (or expects launcher-started ones), merges their snapshots
//! asynchronously, reports progress, writes the image periodically and at the end, survives
//! lost workers, and removes the run's segments when done.

use super::checkpoint::{Checkpoint, Continuation, Digest, Replaced};
use super::merge::{Merged, Merger};
use super::output::{Written, write_final_figures, write_preview};
use super::topology::NodePlan;
use crate::accuracy::{
    ConvergenceFit, ErrorEstimate, ErrorMetric, Metric, error_bound, estimate_error_sampled,
    final_figures, image_error,
};
use crate::film::{Exposure, ImageMetadata};
use crate::runtime::{JobDescription, SignalWatcher};
use crate::shm::{
    ControlSegment, CreateError, NodeInfo, NodeState, NodeView, RunId, process_alive,
    unlink_node_segment, unlink_run,
};
use crate::util::format_cpu_list;
use std::fmt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How workers come to exist.
#[derive(Clone, Debug)]
pub enum Workers {
    /// Spawn `exe worker …` for every planned node, bound to its CPUs and memory.
    Spawn {
        exe: PathBuf,
        nodes: Vec<NodePlan>,
        bind: bool,
    },
    /// Workers are started by someone else (the launcher) for nodes `0..count`.
    Expect { count: u32, wait: Duration },
    /// The cluster: spawn `local` here; the segments of `remote` nodes are published by this
    /// process on behalf of other MPI ranks.
    Cluster {
        exe: PathBuf,
        local: Vec<NodePlan>,
        bind: bool,
        remote: Vec<u32>,
    },
}

/// Everything one coordinated render needs.
#[derive(Clone, Debug)]
pub struct RenderRequest {
    pub run: RunId,
    pub job: JobDescription,
    pub workers: Workers,
    /// Stop after this long (workers finish their interval first).
    pub time: Option<Duration>,
    pub out: PathBuf,
    /// Write a PNG preview beside the EXR, exposed so (`None`: no PNG).
    pub preview: Option<Exposure>,
    /// Rewrite the PNG preview from the merged film this often while rendering (at merges,
    /// atomically), so a viewer can watch the render.
    pub preview_every: Option<Duration>,
    /// Write the image every so often while rendering (as well as at the end).
    pub write_every: Option<Duration>,
    /// Merge snapshots (progress, error estimate) this often.
    pub merge_every: Duration,
    /// Restart a worker that dies (with fresh random streams); otherwise keep its snapshot.
    pub respawn: bool,
    /// Metadata for the output image.
    pub metadata: ImageMetadata,
    /// Keep the segments after the render (for inspection); otherwise they are removed.
    pub keep_segments: bool,
    /// Stop once the error bound at `confidence` is at most `target` (relative, e.g. 0.02).
    pub target_error: Option<TargetError>,
    /// The relative error the estimates, the target and the reference's measure are in.
    pub error_metric: ErrorMetric,
    /// A reference image: every merge also measures the true relative error.
    pub reference: Option<Reference>,
    /// Append one CSV row per merge: time, work, estimated and true error.
    pub log: Option<PathBuf>,
    /// Write a checkpoint here every `checkpoint_every` and whenever the render stops.
    pub checkpoint: Option<PathBuf>,
    pub checkpoint_every: Duration,
    /// Continue a checkpoint: its film is added to every merge, its history to the
    /// convergence fit (the job must already be continued: `Checkpoint::continue_job`).
    pub resume: Option<Continuation>,
}

impl RenderRequest {
    /// A request as measurements want it: the EXR at `out` only (no PNG, no periodic
    /// writes, no checkpoint, no log), merging every `merge_every`.
    pub fn measurement(
        run: RunId,
        job: JobDescription,
        workers: Workers,
        out: PathBuf,
        merge_every: Duration,
    ) -> Self {
        Self {
            run,
            job,
            workers,
            time: None,
            out,
            preview: None,
            preview_every: None,
            write_every: None,
            merge_every,
            respawn: false,
            metadata: ImageMetadata::default(),
            keep_segments: false,
            target_error: None,
            error_metric: ErrorMetric::Rgb,
            reference: None,
            log: None,
            checkpoint: None,
            checkpoint_every: Duration::from_secs(60),
            resume: None,
        }
    }
}

/// A halting target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetError {
    pub error: f64,
    pub confidence: f64,
}

/// A reference image and its own relative noise (subtracted in quadrature from measured
/// errors, as the Cornell reference's README asks).
#[derive(Clone, Debug)]
pub struct Reference {
    pub image: crate::film::RgbImage,
    pub noise: f64,
}

/// One node's state as the coordinator sees it.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeStatus {
    Starting,
    Running,
    Done,
    /// The worker died; its last snapshot (if any) stays in the merge.
    Lost(String),
}

/// A progress report.
#[derive(Clone, Debug)]
pub struct Status {
    pub elapsed: Duration,
    pub nodes: Vec<NodeReport>,
    /// Phases (or samples per pixel) this run merged so far, over all nodes (a resumed
    /// checkpoint's are not counted: these go with `elapsed`).
    pub phases: u64,
    pub rays: u64,
    pub error: ErrorEstimate,
    /// The error bound at the target's confidence (or 95 %).
    pub error_bound: f64,
    /// The measured error against the reference, if one was given.
    pub true_error: Option<f64>,
    /// Seconds until the bound reaches the target, from the fitted error-vs-time slope.
    pub eta: Option<f64>,
    pub stopping: bool,
    /// Why the render is stopping, once it is.
    pub stop_reason: Option<&'static str>,
    /// Merges so far and the time they took (reading every snapshot and adding them).
    pub merges: u64,
    pub merge_seconds: f64,
}

#[derive(Clone, Debug)]
pub struct NodeReport {
    pub node: u32,
    pub segment: u32,
    pub pid: Option<u32>,
    pub status: NodeStatus,
    pub info: Option<NodeInfo>,
}

/// The result of a coordinated render.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub merged: Merged,
    pub written: Written,
    pub status: Status,
    pub lost: Vec<(u32, String)>,
    /// The final checkpoint could not be written: the segments were kept, so the work can
    /// still be folded into a checkpoint (`imphoton merge RUN --checkpoint`).
    pub checkpoint_failed: bool,
}

#[derive(Debug)]
pub enum CoordinatorError {
    Control(CreateError),
    Spawn { node: u32, error: std::io::Error },
    NoWorkers { waited: Duration },
    NothingRendered(String),
    Output(crate::film::ImageError),
}

impl fmt::Display for CoordinatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Control(e) => write!(f, "{e}"),
            Self::Spawn { node, error } => {
                write!(f, "cannot start the worker of node {node}: {error}")
            }
            Self::NoWorkers { waited } => {
                write!(
                    f,
                    "no worker attached within {:.0} s (were they started with the right --run?)",
                    waited.as_secs_f64()
                )
            }
            Self::NothingRendered(why) => write!(f, "no worker produced a snapshot: {why}"),
            Self::Output(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for CoordinatorError {}

/// A worker process and the segment it writes.
struct Slot {
    node: u32,
    segment: u32,
    generation: u32,
    child: Option<Child>,
    pid: Option<u32>,
    view: Option<NodeView>,
    /// The header of the view last held, once the view is let go at the end.
    last_info: Option<NodeInfo>,
    status: NodeStatus,
    started: Instant,
}

pub(super) fn spawn(
    exe: &PathBuf,
    run: RunId,
    plan: &NodePlan,
    segment: u32,
    generation: u32,
    bind: bool,
) -> std::io::Result<Child> {
    let mut cmd = Command::new(exe);
    cmd.arg("worker")
        .arg("--run")
        .arg(run.to_string())
        .arg("--node")
        .arg(plan.index.to_string())
        .arg("--segment")
        .arg(segment.to_string())
        .arg("--generation")
        .arg(generation.to_string())
        .arg("--parent")
        .arg(std::process::id().to_string());
    if bind {
        cmd.arg("--cpus")
            .arg(format_cpu_list(&plan.cpus))
            .arg("--mems")
            .arg(format_cpu_list(&plan.mems));
    }
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    cmd.spawn()
}

/// Runs the render to its end. `signals` (installed by the caller before any thread) turns
/// the first Ctrl-C/SIGTERM into a graceful stop and the second into an immediate one.
pub fn coordinate(
    req: &RenderRequest,
    signals: &SignalWatcher,
    progress: &mut dyn FnMut(&Status),
) -> Result<Outcome, CoordinatorError> {
    let start = Instant::now();
    let desc_size = req.job.load_scene().ok().map(|d| d.camera.resolution);
    let control = ControlSegment::create(req.run, req.job.nodes, &req.job.encode())
        .map_err(CoordinatorError::Control)?;
    control.beat();
    let result = drive(req, &control, signals, progress, start, desc_size);
    let keep = match &result {
        // Kept where they hold work no checkpoint has: `imphoton merge RUN --checkpoint`
        // folds them (the control segment carries the job it needs).
        Ok(outcome) => req.keep_segments || outcome.checkpoint_failed,
        Err(_) => published_anything(req.run),
    };
    if !keep {
        unlink_node_segments(req.run, (0..req.job.nodes).map(|node| (node, None)));
        let _ = unlink_run(req.run);
    }
    result
}

/// Unlinks node segments side by side, each after letting go of its view, if one is given:
/// freeing a segment's memory (two snapshots, ≈ 70 B per pixel) is a seventh of a second per
/// node at 4K.
fn unlink_node_segments(run: RunId, segments: impl IntoIterator<Item = (u32, Option<NodeView>)>) {
    std::thread::scope(|scope| {
        for (segment, view) in segments {
            scope.spawn(move || {
                drop(view);
                let _ = unlink_node_segment(run, segment);
            });
        }
    });
}

/// Whether any node segment of `run` holds a snapshot.
fn published_anything(run: RunId) -> bool {
    crate::shm::list_runs()
        .ok()
        .and_then(|runs| runs.into_iter().find(|r| r.run == run))
        .is_some_and(|r| {
            r.nodes.iter().any(|&k| {
                NodeView::attach(run, k)
                    .ok()
                    .and_then(|v| v.header_info().ok())
                    .is_some_and(|i| i.snapshots_published() > 0)
            })
        })
}

/// Starts the worker of `plan` in its first generation.
fn spawn_slot(
    exe: &PathBuf,
    run: RunId,
    plan: &NodePlan,
    bind: bool,
) -> Result<Slot, CoordinatorError> {
    let child =
        spawn(exe, run, plan, plan.index, 0, bind).map_err(|error| CoordinatorError::Spawn {
            node: plan.index,
            error,
        })?;
    Ok(Slot {
        node: plan.index,
        segment: plan.index,
        generation: 0,
        pid: Some(child.id()),
        child: Some(child),
        view: None,
        last_info: None,
        status: NodeStatus::Starting,
        started: Instant::now(),
    })
}

/// A node whose worker someone else starts (the launcher, another MPI rank).
fn expected_slot(node: u32) -> Slot {
    Slot {
        node,
        segment: node,
        generation: 0,
        child: None,
        pid: None,
        view: None,
        last_info: None,
        status: NodeStatus::Starting,
        started: Instant::now(),
    }
}

fn drive(
    req: &RenderRequest,
    control: &ControlSegment,
    signals: &SignalWatcher,
    progress: &mut dyn FnMut(&Status),
    start: Instant,
    size: Option<[u32; 2]>,
) -> Result<Outcome, CoordinatorError> {
    let mut slots: Vec<Slot> = Vec::new();
    let mut next_segment: u32;
    match &req.workers {
        Workers::Spawn { exe, nodes, bind } => {
            for plan in nodes {
                slots.push(spawn_slot(exe, req.run, plan, *bind)?);
            }
            next_segment = nodes.len() as u32;
        }
        Workers::Cluster {
            exe,
            local,
            bind,
            remote,
        } => {
            for plan in local {
                slots.push(spawn_slot(exe, req.run, plan, *bind)?);
            }
            slots.extend(remote.iter().map(|&k| expected_slot(k)));
            next_segment = slots.iter().map(|s| s.segment + 1).max().unwrap_or(0);
        }
        Workers::Expect { count, .. } => {
            slots.extend((0..*count).map(expected_slot));
            next_segment = *count;
        }
    }

    let mut merger = req
        .resume
        .as_ref()
        .map_or_else(Merger::default, Continuation::merger);
    let digest = match &req.checkpoint {
        None => None,
        Some(_) => match Digest::of(&req.job) {
            Ok(d) => Some(d),
            Err(e) => {
                eprintln!("imphoton: warning: no checkpoints will be written: {e}");
                None
            }
        },
    };
    let mut last_checkpoint = Instant::now();
    let mut last_merge = Instant::now() - req.merge_every;
    let mut last_published: Vec<(u32, u64)> = Vec::new();
    let mut last_write = Instant::now();
    let mut last_preview = Instant::now();
    let mut preview_failed = false;
    let mut stop_sent = false;
    let mut stop_sent_at = Instant::now();
    let mut killed = false;
    let mut lost: Vec<(u32, String)> = Vec::new();
    let mut tracker = Tracker::new(req);
    let (width, height) = size.map_or((0, 0), |[w, h]| (w, h));

    loop {
        control.beat();
        // Attach views of segments that appeared.
        for slot in slots.iter_mut().filter(|s| s.view.is_none()) {
            if let Ok(view) = NodeView::attach(req.run, slot.segment) {
                slot.pid = slot.pid.or(Some(view.worker_pid()));
                slot.view = Some(view);
                if slot.status == NodeStatus::Starting {
                    slot.status = NodeStatus::Running;
                }
            }
        }
        // Notice workers that exited.
        let stop_overdue = stop_sent && stop_sent_at.elapsed() > Duration::from_secs(90);
        let respawns = reap(req, &mut slots, &mut lost, stop_sent, stop_overdue);
        for (node, generation) in respawns {
            if let Workers::Spawn { exe, nodes, bind } = &req.workers
                && let Some(plan) = nodes.iter().find(|p| p.index == node)
            {
                match spawn(exe, req.run, plan, next_segment, generation, *bind) {
                    Ok(child) => {
                        eprintln!(
                            "imphoton: node {node} lost; restarted it (segment {next_segment})"
                        );
                        slots.push(Slot {
                            node,
                            segment: next_segment,
                            generation,
                            pid: Some(child.id()),
                            child: Some(child),
                            view: None,
                            last_info: None,
                            status: NodeStatus::Starting,
                            started: Instant::now(),
                        });
                        next_segment += 1;
                    }
                    Err(e) => lost.push((node, format!("restart failed: {e}"))),
                }
            }
        }
        if let Workers::Expect { wait, .. } = &req.workers
            && slots.iter().all(|s| s.view.is_none())
            && start.elapsed() > *wait
        {
            return Err(CoordinatorError::NoWorkers { waited: *wait });
        }

        // Stop conditions.
        let reason = if signals.count() > 0 {
            Some("interrupted")
        } else if req.time.is_some_and(|t| start.elapsed() >= t) {
            Some("time limit")
        } else if tracker.target_reached() {
            Some("target error reached")
        } else if tracker.target_unreachable() {
            Some("the image is black: there is no relative error to reach")
        } else {
            None
        };
        if !stop_sent && let Some(reason) = reason {
            control.request_stop();
            stop_sent = true;
            stop_sent_at = Instant::now();
            tracker.stop_reason = Some(reason);
        }
        if stop_sent
            && !killed
            && (signals.count() > 1 || stop_sent_at.elapsed() > Duration::from_secs(60))
        {
            // A second Ctrl-C, or workers that do not stop: end them now. Their last
            // snapshots stay in the merge.
            for slot in slots.iter_mut() {
                if let Some(child) = slot.child.as_mut() {
                    let _ = child.kill();
                }
            }
            killed = true;
        }
        let finished = slots
            .iter()
            .all(|s| matches!(s.status, NodeStatus::Done | NodeStatus::Lost(_)));

        if finished || last_merge.elapsed() >= req.merge_every {
            last_merge = Instant::now();
            let views: Vec<(u32, &NodeView)> = slots
                .iter()
                .filter_map(|s| s.view.as_ref().map(|v| (s.segment, v)))
                .collect();
            // A merge reads every snapshot whole (at 4K, 8 M pixels per node) and estimates the
            // error: on few cores that is the workers' time, so merge only what is new.
            let published: Vec<(u32, u64)> = views
                .iter()
                .map(|&(segment, v)| {
                    let count = v.header_info().map_or(0, |i| i.snapshots_published());
                    (segment, count)
                })
                .collect();
            let fresh = published != last_published || merger.latest().is_none();
            // Once the stop is out, every worker's next snapshot is its last: a merge of some
            // of them would be redone at once (a third of a second at 4K, on the cores the
            // others still copy their final snapshots with).
            let awaiting_final = stop_sent && !finished;
            if width > 0 && (fresh || finished) && !awaiting_final {
                last_published = published;
                let t = Instant::now();
                let (m, _errors) = merger.merge(width, height, &views);
                tracker.merges += 1;
                tracker.merge_seconds += t.elapsed().as_secs_f64();
                // The last merge is recorded with the final estimate over every pixel.
                if !finished {
                    let error = estimate_error_sampled(
                        &m.film,
                        ESTIMATE_PIXELS,
                        m.rare_events(),
                        req.error_metric,
                    );
                    tracker.record(m, total_seconds(req, start), error);
                }
            }
            let status = status_of(&slots, merger.latest(), &tracker, start, stop_sent);
            progress(&status);
            if let Some(m) = merger.latest()
                && let Some(digest) = &digest
                && last_checkpoint.elapsed() >= req.checkpoint_every
                && m.has_this_run()
            {
                last_checkpoint = Instant::now();
                let _ = save_checkpoint(req, digest, m, tracker.fit.points(), start);
            }
            if let (Some(every), Some(m)) = (req.write_every, merger.latest())
                && last_write.elapsed() >= every
                && m.has_this_run()
            {
                last_write = Instant::now();
                let figures = final_figures(&m.film, m.rare_events(), req.error_metric);
                let meta = metadata_for(req, m, start, &figures.estimate);
                let _ = write_final_figures(&req.out, &figures, &meta, None);
            }
            if let (Some(every), Some(exposure), Some(m)) =
                (req.preview_every, req.preview, merger.latest())
                && last_preview.elapsed() >= every
                && m.has_this_run()
                && !finished
            {
                last_preview = Instant::now();
                if let Err(e) = write_preview(&req.out, &m.film, exposure)
                    && !preview_failed
                {
                    preview_failed = true;
                    eprintln!("imphoton: warning: live preview not written: {e}");
                }
            }
        }
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }

    let merged = merger
        .into_latest()
        .filter(Merged::has_this_run)
        .ok_or_else(|| {
            CoordinatorError::NothingRendered(
                lost.iter()
                    .map(|(n, why)| format!("node {n}: {why}"))
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
    // The final checkpoint is written beside the final figures and the image: at 4K it is
    // 600 MB whose flush to disk is mostly waiting, while the figures and the EXR keep the
    // cores busy. Once the merged film is safe in it, the node segments are released there
    // too. The nodes' last headers stay for the summary.
    let history = tracker.fit.points().to_vec();
    let mut views = Vec::new();
    for slot in slots.iter_mut() {
        if let Some(view) = slot.view.take() {
            slot.last_info = view.header_info().ok();
            views.push((slot.segment, Some(view)));
        }
    }
    let (checkpoint_failed, figures, written) = std::thread::scope(|scope| {
        let checkpoint = match &digest {
            Some(d) => Some(scope.spawn(|| {
                let saved = save_checkpoint(req, d, &merged, &history, start);
                saved.map(|replaced| {
                    // The checkpoint this one replaced frees its blocks beside the segments'
                    // release and the image (a third of a second at 4K, mostly the disk's).
                    scope.spawn(move || drop(replaced));
                    if !req.keep_segments {
                        unlink_node_segments(req.run, views);
                    }
                })
            })),
            // Without a checkpoint the segments are the only copy of the work until the EXR
            // (or its fallback) is written: `coordinate` unlinks them after it.
            None => {
                drop(views);
                None
            }
        };
        // The final figures over every pixel, not a sample, with the EXR's error layer.
        let figures = final_figures(&merged.film, merged.rare_events(), req.error_metric);
        tracker.record(&merged, total_seconds(req, start), figures.estimate);
        let written = write_final_figures(
            &req.out,
            &figures,
            &metadata_for(req, &merged, start, &figures.estimate),
            req.preview,
        );
        let failed = checkpoint.is_some_and(|h| h.join().unwrap_or(Err(())).is_err());
        (failed, figures, written)
    });
    let written = written.map_err(CoordinatorError::Output)?;
    let final_error = figures.estimate;
    wait_for_children(&mut slots, Duration::from_secs(10));
    let mut status = status_of(&slots, Some(&merged), &tracker, start, stop_sent);
    status.error = final_error;
    status.error_bound = error_bound(&status.error, tracker.confidence());
    Ok(Outcome {
        merged,
        written,
        status,
        lost,
        checkpoint_failed,
    })
}

/// Waits up to `limit` for spawned workers that reported their final snapshot to exit (then
/// ends them), so that none outlives the render and their last lines come before its summary.
/// Their work is in the image whatever their exit status; a failure is only reported.
fn wait_for_children(slots: &mut [Slot], limit: Duration) {
    let deadline = Instant::now() + limit;
    for slot in slots.iter_mut() {
        let Some(child) = slot.child.as_mut() else {
            continue;
        };
        let status = loop {
            match child.try_wait() {
                Ok(Some(status)) => break Some(status),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                Ok(None) => {
                    let _ = child.kill();
                    break child.wait().ok();
                }
                Err(_) => break None,
            }
        };
        if let Some(status) = status.filter(|s| !s.success())
            && slot.status == NodeStatus::Done
        {
            eprintln!(
                "imphoton: warning: node {} {} after its final snapshot (its work is in the image)",
                slot.node,
                describe_exit(status)
            );
        }
        slot.child = None;
    }
}

/// How a worker that did not succeed ended, for messages.
fn describe_exit(status: std::process::ExitStatus) -> String {
    match status.code() {
        Some(code) => format!("exited with status {code}"),
        None => "killed by a signal".to_string(),
    }
}

/// Collects exit statuses; returns the (node, generation) of workers to restart.
fn reap(
    req: &RenderRequest,
    slots: &mut [Slot],
    lost: &mut Vec<(u32, String)>,
    stopping: bool,
    stop_overdue: bool,
) -> Vec<(u32, u32)> {
    let mut restart = Vec::new();
    for slot in slots.iter_mut() {
        if matches!(slot.status, NodeStatus::Done | NodeStatus::Lost(_)) {
            continue;
        }
        let info = slot.view.as_ref().and_then(|v| v.header_info().ok());
        let state_done = info
            .as_ref()
            .is_some_and(|i| i.state == Ok(NodeState::Done));
        let exit = match slot.child.as_mut() {
            Some(child) => match child.try_wait() {
                Ok(Some(status)) => Some(if status.success() && state_done {
                    None
                } else if status.success() {
                    Some("exited before rendering".to_string())
                } else {
                    Some(describe_exit(status))
                }),
                // Its final snapshot is published: the merge need not wait while the process
                // unmaps its film and exits (at 4K a few hundred ms); it is reaped after the
                // write ([`wait_for_children`]).
                Ok(None) if state_done => Some(None),
                _ => None,
            },
            // Launcher-started: judge by the segment (pid gone or state Done).
            None => match (&info, slot.pid) {
                (Some(i), _) if i.state == Ok(NodeState::Done) => Some(None),
                (Some(i), _) if i.state == Ok(NodeState::Failed) => {
                    Some(Some("its worker failed".to_string()))
                }
                // Someone else's worker (launcher, MPI rank) that ignores the stop.
                _ if stop_overdue => Some(Some("did not stop within 90 s of the stop".to_string())),
                (_, Some(pid)) if !process_alive(pid) => {
                    Some(Some("worker process disappeared".to_string()))
                }
                _ => None,
            },
        };
        match exit {
            Some(None) => slot.status = NodeStatus::Done,
            Some(Some(why)) => {
                let why = if slot.view.is_none() {
                    format!("{why}, before publishing anything")
                } else {
                    why
                };
                slot.status = NodeStatus::Lost(why.clone());
                lost.push((slot.node, why));
                if req.respawn && !stopping && slot.started.elapsed() > Duration::from_secs(2) {
                    restart.push((slot.node, slot.generation + 1));
                }
            }
            None => {}
        }
    }
    restart
}

fn status_of(
    slots: &[Slot],
    merged: Option<&Merged>,
    tracker: &Tracker,
    start: Instant,
    stopping: bool,
) -> Status {
    Status {
        elapsed: start.elapsed(),
        nodes: slots
            .iter()
            .map(|s| NodeReport {
                node: s.node,
                segment: s.segment,
                pid: s.pid,
                status: s.status.clone(),
                info: s
                    .view
                    .as_ref()
                    .and_then(|v| v.header_info().ok())
                    .or_else(|| s.last_info.clone()),
            })
            .collect(),
        phases: merged.map_or(0, |m| m.this_run().0),
        rays: merged.map_or(0, |m| m.this_run().1),
        error: tracker.error,
        error_bound: tracker.bound,
        true_error: tracker.true_error,
        eta: tracker.target().and_then(|t| tracker.fit.eta(t)),
        stopping,
        stop_reason: tracker.stop_reason,
        merges: tracker.merges,
        merge_seconds: tracker.merge_seconds,
    }
}

/// What the coordinator learns from each merge: the error estimate and bound, the true
/// error against a reference, the error-vs-time history, and the CSV log.
struct Tracker {
    error: ErrorEstimate,
    bound: f64,
    true_error: Option<f64>,
    fit: ConvergenceFit,
    target: Option<TargetError>,
    reference: Option<Reference>,
    /// The metric the reference measures the true error in (the estimates' own).
    true_metric: Metric,
    log: Option<std::io::BufWriter<std::fs::File>>,
    stop_reason: Option<&'static str>,
    merges: u64,
    merge_seconds: f64,
}

/// Estimates per pixel after which an image that is still black ends a `--target-error`
/// render (light that reaches the camera at all shows in far fewer).
const BLACK_PHASES: f64 = 16.0;

/// Progress estimates look at this many pixels at most (the final one at all of them).
const ESTIMATE_PIXELS: usize = 1 << 18;

impl Tracker {
    fn new(req: &RenderRequest) -> Self {
        let log = req.log.as_ref().and_then(|path| {
            use std::io::Write;
            let file = std::fs::File::create(path).ok()?;
            let mut w = std::io::BufWriter::new(file);
            writeln!(
                w,
                "seconds,phases,camera_paths,light_paths,rays,estimated_error,estimated_noise,estimated_bias,error_bound,true_error"
            )
            .ok()?;
            Some(w)
        });
        if let (Some(path), None) = (&req.log, &log) {
            eprintln!("imphoton: warning: cannot write the log {}", path.display());
        }
        Self {
            error: ErrorEstimate {
                relative: f64::INFINITY,
                ..ErrorEstimate::default()
            },
            bound: f64::INFINITY,
            true_error: None,
            fit: {
                let mut fit = ConvergenceFit::default();
                for &(t, e) in req.resume.as_ref().map_or(&[][..], |c| &c.history[..]) {
                    fit.push(t, e);
                }
                fit
            },
            target: req.target_error,
            reference: req.reference.clone(),
            true_metric: req.error_metric.true_metric(),
            log,
            stop_reason: None,
            merges: 0,
            merge_seconds: 0.0,
        }
    }

    fn confidence(&self) -> f64 {
        self.target.map_or(0.95, |t| t.confidence)
    }

    fn target(&self) -> Option<f64> {
        self.target.map(|t| t.error)
    }

    /// Takes `error`, the estimate of `merged`, as the latest (and logs it).
    fn record(&mut self, merged: &Merged, seconds: f64, error: ErrorEstimate) {
        if !merged.has_this_run() {
            return;
        }
        self.error = error;
        self.bound = error_bound(&self.error, self.confidence());
        self.fit.push(seconds, self.bound);
        self.true_error = self.reference.as_ref().and_then(|r| {
            let e = image_error(&merged.film.to_image(), &r.image, self.true_metric).ok()?;
            Some((e * e - r.noise * r.noise).max(0.0).sqrt())
        });
        if let Some(w) = self.log.as_mut() {
            use std::io::Write;
            let (cam, light) = merged.parts.iter().fold((0, 0), |(c, l), (_, m)| {
                (c + m.camera_paths, l + m.light_paths)
            });
            let _ = writeln!(
                w,
                "{seconds:.3},{},{cam},{light},{},{:.6},{:.6},{:.6},{:.6},{}",
                merged.phases(),
                merged.rays(),
                self.error.relative,
                self.error.relative_noise,
                self.error.relative_bias,
                self.bound,
                self.true_error.map_or(String::new(), |e| format!("{e:.6}"))
            );
            let _ = w.flush();
        }
    }

    fn target_reached(&self) -> bool {
        self.target
            .is_some_and(|t| !self.error.black && self.bound <= t.error)
    }

    /// A target error on an image that is still black after [`BLACK_PHASES`] estimates per
    /// pixel: no light reaches the camera, so no relative error will ever be met.
    fn target_unreachable(&self) -> bool {
        self.target.is_some() && self.error.black && self.error.min_count >= BLACK_PHASES
    }
}

/// Render time of this run plus that of the checkpoint it continues.
fn total_seconds(req: &RenderRequest, start: Instant) -> f64 {
    start.elapsed().as_secs_f64() + req.resume.as_ref().map_or(0.0, |c| c.earlier.work.seconds)
}

/// Writes the checkpoint of `merged` (a failure is reported, not fatal: the render goes on);
/// `Err` if it could not be written, else the checkpoint it replaced (see [`Replaced`]).
fn save_checkpoint(
    req: &RenderRequest,
    digest: &Digest,
    merged: &Merged,
    history: &[(f64, f64)],
    start: Instant,
) -> Result<Option<Replaced>, ()> {
    let Some(path) = &req.checkpoint else {
        return Ok(None);
    };
    let c = Checkpoint::compose(
        digest,
        req.run,
        &req.job,
        merged,
        req.resume.as_ref(),
        total_seconds(req, start),
        history,
    );
    c.write(path).map_err(|e| {
        eprintln!("imphoton: warning: checkpoint not written: {e}");
    })
}

fn metadata_for(
    req: &RenderRequest,
    merged: &Merged,
    start: Instant,
    error: &ErrorEstimate,
) -> ImageMetadata {
    let mut meta = req.metadata.clone();
    meta = meta
        .with("run", req.run)
        .with("nodes", req.job.nodes)
        .with("phases", merged.phases())
        .with("rays", merged.rays())
        .with("seconds", format!("{:.3}", total_seconds(req, start)))
        .with(
            "estimated_relative_error",
            error
                .value()
                .map_or_else(|| "none".to_string(), |e| format!("{e:.5}")),
        );
    meta
}
