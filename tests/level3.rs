//! Level 3 with real processes: workers bound to virtual nodes, merged images, faults (a
//! worker or the coordinator killed, Ctrl-C), recovery with `imphoton merge`, the launcher.
//! Every child runs under a watchdog; after every test no segment and no process of its run
//! is left.

mod common;

use common::processes::*;
use common::*;
use imphoton::coordinator::{Machine, RenderRequest, Workers, coordinate};
use imphoton::runtime::{JOB_VERSION, JobDescription, MethodJob, Mode, SceneRef, SignalWatcher};
use imphoton::scene::builtin_cornell_box;
use imphoton::shm::{RunId, list_runs};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Small, fast renders that publish often (not quiet: the tests read the run id).
const SMALL: [&str; 6] = [
    "--resolution",
    "32x32",
    "--snapshot-interval-ms",
    "100",
    "--no-png",
    "--no-checkpoint",
];

#[test]
fn two_virtual_nodes_run_as_two_processes_each_bound_to_its_cpu() {
    let cpus = Machine::read(None).expect("topology").cpu_count();
    if cpus < 2 {
        eprintln!("skipped: needs 2 CPUs, this machine has {cpus}");
        return;
    }
    let out = temp("two-nodes.exr");
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec!["--nodes", "2", "--time", "60s", "--out", &out_s];
    args.extend(SMALL);
    let (mut child, run, _log) = start_render(&args);
    let pids = wait_for_snapshots(&run, 2);
    let mut bound: Vec<String> = pids.iter().map(|&p| cpus_allowed(p)).collect();
    bound.sort();
    assert_eq!(
        bound,
        vec!["0".to_string(), "1".to_string()],
        "workers {pids:?} of run {run}"
    );
    // Ctrl-C: a graceful stop that still writes the merged image.
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let status = wait_bounded(&mut child, Duration::from_secs(30), "render after Ctrl-C");
    assert!(status.success(), "render exited with {status:?}");
    assert!(
        imphoton::film::read_exr_rgb(&out).is_ok(),
        "the image must be written"
    );
    std::fs::remove_file(&out).ok();
    assert_nothing_left(&run);
}

#[test]
fn killed_worker_is_reported_lost_and_the_render_still_finishes() {
    let out = temp("lost.exr");
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec!["--nodes", "2", "--time", "3s", "--out", &out_s];
    args.extend(SMALL);
    let (mut child, run, log) = start_render(&args);
    let pids = wait_for_snapshots(&run, 2);
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pids[1] as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .expect("kill");
    let status = wait_bounded(
        &mut child,
        Duration::from_secs(30),
        "render with a lost worker",
    );
    assert!(status.success(), "render exited with {status:?}");
    let stderr: Vec<String> = log.try_iter().collect();
    assert!(
        stderr.iter().any(|l| l.contains("node 1 was lost")),
        "stderr: {stderr:?}"
    );
    let image = imphoton::film::read_exr_rgb(&out).expect("image written");
    assert!(image.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())));
    std::fs::remove_file(&out).ok();
    assert_nothing_left(&run);
}

#[test]
fn killed_worker_is_restarted_with_respawn() {
    let out = temp("respawn.exr");
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec!["--nodes", "2", "--time", "6s", "--respawn", "--out", &out_s];
    args.extend(SMALL);
    let (mut child, run, log) = start_render(&args);
    let pids = wait_for_snapshots(&run, 2);
    // The coordinator restarts workers that lived at least 2 s.
    std::thread::sleep(Duration::from_millis(2200));
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pids[0] as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .expect("kill");
    let status = wait_bounded(&mut child, Duration::from_secs(40), "render with a respawn");
    assert!(status.success(), "render exited with {status:?}");
    let stderr: Vec<String> = log.try_iter().collect();
    assert!(
        stderr.iter().any(|l| l.contains("node 0 lost; restarted")),
        "stderr: {stderr:?}"
    );
    std::fs::remove_file(&out).ok();
    assert_nothing_left(&run);
}

#[test]
fn killed_coordinator_stops_every_worker_and_merge_recovers_the_image() {
    let out = temp("orphan.exr");
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec!["--nodes", "2", "--time", "60s", "--out", &out_s];
    args.extend(SMALL);
    let (mut child, run, _log) = start_render(&args);
    let pids = wait_for_snapshots(&run, 2);
    child.kill().expect("SIGKILL the coordinator");
    let _ = child.wait();
    let killed = Instant::now();
    // Every worker notices (parent-death signal) and exits after a final snapshot.
    while pids.iter().any(|&p| processes_of_run(&run).contains(&p)) {
        assert!(
            killed.elapsed() < Duration::from_secs(2),
            "workers alive 2 s after the coordinator died"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!out.exists(), "the coordinator died before writing");
    let merged = temp("recovered.exr");
    let status = Command::new(EXE)
        .args([
            "merge",
            &run,
            "--out",
            &merged.to_string_lossy(),
            "--no-png",
            "--remove",
        ])
        .status()
        .expect("imphoton merge");
    assert!(status.success());
    let image = imphoton::film::read_exr_rgb(&merged).expect("recovered image");
    assert_eq!((image.width, image.height), (32, 32));
    assert!(
        image.pixels.iter().any(|p| p[0] > 0.0),
        "the recovered image holds the render"
    );
    std::fs::remove_file(&merged).ok();
    assert_nothing_left(&run);
}

#[test]
fn merged_processes_match_a_single_process_render_statistically() {
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [32, 32];
    let job = JobDescription {
        version: JOB_VERSION,
        scene: SceneRef::Builtin,
        resolution: Some([32, 32]),
        camera: None,
        method: MethodJob::Imphoton {
            single_level: false,
            groups: Some(1),
            threads_per_group: Some(1),
            sync_every: 2,
            photons_per_phase: None,
            radius_scale: Some(2.0),
            alpha: 2.0 / 3.0,
            pin_threads: false,
            estimator: imphoton::integrator::Estimator::Mis,
            adapt_emission: true,
        },
        seed: 21,
        max_depth: None,
        nodes: 2,
        quota_per_node: Some(48),
        snapshot_interval_ms: 200,
        first_phase: 1,
        continues: None,
        effects: imphoton::effects::EffectsChoice::Auto,
        sampler: common::test_sampler(),
        sequence_seed: 21,
    };
    let machine = Machine::read(None).expect("topology");
    let plan = machine
        .plan(Some(2.min(machine.cpu_count())), Some(1), Some(1))
        .expect("plan");
    let run = RunId::random().expect("run id");
    let out = temp("merged.exr");
    let request = RenderRequest::measurement(
        run,
        JobDescription {
            nodes: plan.nodes.len() as u32,
            quota_per_node: Some(96 / plan.nodes.len() as u64),
            ..job
        },
        Workers::Spawn {
            exe: EXE.into(),
            nodes: plan.nodes,
            bind: false,
        },
        out.clone(),
        Duration::from_millis(200),
    );
    let outcome =
        coordinate(&request, &SignalWatcher::default(), &mut |_| {}).expect("coordinated render");
    std::fs::remove_file(&out).ok();
    let merged = outcome.merged.film;
    let single = render_imphoton_film(&desc, imphoton_job(1, 2, 96, 22, Mode::ThreeLevel));
    for i in 0..merged.pixel_count() {
        assert_eq!(
            merged.count(i),
            96.0,
            "pixel {i} must have 96 phase estimates"
        );
    }
    let mut z2 = Vec::new();
    for i in 0..merged.pixel_count() {
        let (va, vb) = (merged.estimate_variance(i), single.estimate_variance(i));
        for c in 0..3 {
            let v = va[c] / merged.count(i) + vb[c] / single.count(i);
            if v > 0.0 {
                z2.push((merged.mean(i)[c] as f64 - single.mean(i)[c] as f64).powi(2) / v);
            }
        }
    }
    let (m, se) = mean_and_standard_error(&z2);
    eprintln!("merged vs single process: mean z² {m:.3} ± {se:.3}");
    // One-sided, as in tests/levels.rs (phase colour stratification makes agreeing renders
    // read below 1).
    assert!(m < 1.0 + 5.0 * se, "mean z² {m} ± {se}");
    assert_nothing_left(run.as_str());
}

#[test]
fn launcher_runs_with_numactl_on_virtual_nodes_and_prints_synthetic_plans() {
    let launcher = concat!(env!("CARGO_MANIFEST_DIR"), "/launcher/imphoton-numa");
    let dry = Command::new("sh")
        .args([
            launcher,
            "--dry-run",
            "--synthetic",
            "pack:2 [numa] core:8 pu:2",
            "--imphoton",
            EXE,
            "--",
            "--spp",
            "4",
        ])
        .output()
        .expect("launcher dry run");
    assert!(
        dry.status.success(),
        "{}",
        String::from_utf8_lossy(&dry.stderr)
    );
    let text = String::from_utf8_lossy(&dry.stdout);
    assert!(
        text.contains("coordinate --run") && text.contains("--workers 2"),
        "{text}"
    );
    assert!(
        text.contains("numactl --physcpubind=0-15 --membind=0"),
        "{text}"
    );
    assert!(
        text.contains("numactl --physcpubind=16-31 --membind=1"),
        "{text}"
    );

    if Command::new("numactl").arg("--hardware").output().is_err() {
        panic!("numactl missing: the test setup (scripts/ensure-deps.sh) installs it");
    }
    let cpus = Machine::read(None).expect("topology").cpu_count();
    let nodes = cpus.min(2).to_string();
    let out = temp("launcher.exr");
    let mut child = Command::new("sh")
        .args([
            launcher,
            "--virtual-nodes",
            &nodes,
            "--imphoton",
            EXE,
            "--",
            "--spp",
            "8",
        ])
        .args(SMALL)
        .args(["--out", &out.to_string_lossy()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("launcher");
    let status = wait_bounded(&mut child, Duration::from_secs(60), "launcher");
    assert!(status.success(), "launcher exited with {status:?}");
    assert!(imphoton::film::read_exr_rgb(&out).is_ok());
    std::fs::remove_file(&out).ok();
    // The launcher removes its run's segments on the way out.
    let leftover: Vec<_> = list_runs()
        .unwrap_or_default()
        .into_iter()
        .filter(|r| !r.control && r.nodes.is_empty())
        .collect();
    assert!(leftover.is_empty());
}

#[test]
fn a_final_checkpoint_that_cannot_be_written_keeps_the_segments_for_merge() {
    // The checkpoint's directory is a file: the temp file beside it cannot be created.
    let blocker = temp("not-a-dir");
    std::fs::write(&blocker, b"in the way").expect("blocker");
    let checkpoint = blocker.join("render.ckpt");
    let out = temp("unsaved.exr");
    let (out_s, checkpoint_s) = (
        out.to_string_lossy().into_owned(),
        checkpoint.to_string_lossy().into_owned(),
    );
    let args = [
        "--resolution",
        "32x32",
        "--snapshot-interval-ms",
        "100",
        "--no-png",
        "--spp",
        "8",
        "--out",
        &out_s,
        "--checkpoint",
        &checkpoint_s,
    ];
    let (mut child, run, log) = start_render(&args);
    let status = wait_bounded(&mut child, Duration::from_secs(60), "render");
    let lines: Vec<String> = log.try_iter().collect();
    assert!(status.success(), "render exited with {status:?}: {lines:?}");
    assert!(
        lines.iter().any(|l| l.contains("segments are kept")),
        "no word of the kept segments: {lines:?}"
    );
    assert!(
        imphoton::film::read_exr_rgb(&out).is_ok(),
        "the image is written"
    );
    // The segments hold the work: `imphoton merge RUN --checkpoint` saves it.
    assert!(!segments_of_run(&run).is_empty(), "segments of {run} gone");
    let saved = temp("saved.ckpt");
    let status = Command::new(EXE)
        .args(["merge", &run, "--checkpoint", &saved.to_string_lossy()])
        .args([
            "--out",
            &temp("saved.exr").to_string_lossy(),
            "--no-png",
            "--remove",
        ])
        .status()
        .expect("imphoton merge");
    assert!(status.success());
    let folded = imphoton::coordinator::Checkpoint::read(&saved).expect("folded checkpoint");
    assert_eq!((folded.film.width, folded.film.height), (32, 32));
    for path in [out, saved, temp("saved.exr"), blocker] {
        std::fs::remove_file(path).ok();
    }
    assert_nothing_left(&run);
}
