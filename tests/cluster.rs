//! The cluster extension over MPI (feature `mpi`; `mpirun` from OpenMPI): a 2-rank render
//! matches a single-process render statistically, and killing one rank ends the job within
//! bounds, leaving rank 0's checkpoint to resume from. Both run on localhost.
#![cfg(feature = "mpi")]

mod common;

use common::processes::{EXE, wait_bounded};
use imphoton::accuracy::compare_films;
use imphoton::coordinator::Checkpoint;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("imphoton-cluster-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// `mpirun -np RANKS imphoton render --cluster ARGS…` (root allowed, oversubscribed).
fn mpirun(ranks: u32, args: &[&str]) -> Child {
    let mut cmd = Command::new("mpirun");
    if is_root() {
        cmd.arg("--allow-run-as-root");
    }
    cmd.args([
        "--oversubscribe",
        "-np",
        &ranks.to_string(),
        EXE,
        "render",
        "--cluster",
    ])
    .args(args)
    .args(["--no-png", "-q"])
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .expect("mpirun (install openmpi-bin)")
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status").is_ok_and(|st| {
        st.lines()
            .find_map(|l| l.strip_prefix("Uid:"))
            .and_then(|ids| ids.split_whitespace().nth(1).map(|e| e == "0"))
            .unwrap_or(false)
    })
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[test]
fn two_rank_render_matches_a_single_process_render_statistically() {
    let dir = temp_dir("match");
    let (cluster, single) = (dir.join("cluster.exr"), dir.join("single.exr"));
    let c = s(&cluster);
    let mut child = mpirun(2, &["--resolution", "64x64", "--spp", "256", "--out", &c]);
    let status = wait_bounded(&mut child, Duration::from_secs(120), "mpirun");
    let err = child
        .wait_with_output()
        .map(|o| o.stderr)
        .unwrap_or_default();
    assert!(status.success(), "{}", String::from_utf8_lossy(&err));
    let out = Command::new(EXE)
        .args([
            "render",
            "--resolution",
            "64x64",
            "--spp",
            "256",
            "--seed",
            "9",
            "--no-png",
            "-q",
        ])
        .args(["--out", &s(&single)])
        .output()
        .expect("single-process render");
    assert!(out.status.success());
    let a = Checkpoint::read(&cluster.with_extension("ckpt")).expect("cluster checkpoint");
    let b = Checkpoint::read(&single.with_extension("ckpt")).expect("single checkpoint");
    assert_eq!(a.work.phases, 256, "both ranks' phases are merged");
    assert_eq!(a.job.nodes, 2);
    let same = compare_films(&a.film, &b.film).expect("comparable");
    assert!(same.consistent(4.0), "{same:?}");
    assert!(imphoton::film::read_exr_rgb(&cluster).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

/// The pid of the rank `rank` process of a running `render --cluster` writing to `out`.
fn rank_pid(rank: u32, out: &str) -> Option<u32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd);
        if !(cmd.contains("--cluster") && cmd.contains(out)) || cmd.starts_with("mpirun") {
            continue;
        }
        let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        let wanted = format!("OMPI_COMM_WORLD_RANK={rank}");
        if env.split(|&b| b == 0).any(|v| v == wanted.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

#[test]
fn killing_one_rank_ends_the_job_and_rank_zeros_checkpoint_resumes() {
    let dir = temp_dir("kill");
    let out = dir.join("k.exr");
    let o = s(&out);
    let ckpt = out.with_extension("ckpt");
    let mut child = mpirun(
        2,
        &[
            "--resolution",
            "32x32",
            "--time",
            "120s",
            "--checkpoint-every",
            "300ms",
            "--out",
            &o,
        ],
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    while Checkpoint::read(&ckpt).map_or(true, |c| c.work.phases == 0) {
        assert!(Instant::now() < deadline, "no checkpoint within 60 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    let victim = rank_pid(1, &o).expect("rank 1's process");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(victim as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .expect("SIGKILL rank 1");
    // The job ends (mpirun aborts it) instead of hanging.
    let status = wait_bounded(
        &mut child,
        Duration::from_secs(60),
        "mpirun after a lost rank",
    );
    assert!(!status.success(), "a lost rank fails the job");
    let saved = Checkpoint::read(&ckpt).expect("rank 0's checkpoint survives");
    assert!(saved.work.phases > 0);
    // It resumes, here in one process. The resume first folds what rank 0 rendered after its
    // last checkpoint and before mpirun ended it (its segments outlive it): any number of
    // phases, so the resume is asked for time, not for a phase count past the saved one.
    let resumed = Command::new(EXE)
        .args([
            "render",
            "--resolution",
            "32x32",
            "--time",
            "1s",
            "--no-png",
            "-q",
        ])
        .args(["--out", &o, "--resume", &s(&ckpt)])
        .output()
        .expect("resume");
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let done = Checkpoint::read(&ckpt).expect("resumed checkpoint");
    assert!(
        done.work.phases > saved.work.phases && done.resumes == saved.resumes + 1,
        "{} phases after resuming {}",
        done.work.phases,
        saved.work.phases
    );
    // What the killed rank left on this host is dead and collectable.
    let gc = Command::new(EXE)
        .args(["inspect", "--gc"])
        .output()
        .expect("inspect --gc");
    assert!(gc.status.success());
    std::fs::remove_dir_all(&dir).ok();
}
