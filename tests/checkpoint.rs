//! Checkpoints and resume: a resumed render is statistically the render it continues run to
//! the same total work; checkpoints of other scenes or settings, and damaged files, are
//! refused; work a killed coordinator left in shared memory is folded in, not lost.
//! Every child runs under a watchdog.

mod common;

use common::processes::*;
use imphoton::accuracy::compare_films;
use imphoton::coordinator::Checkpoint;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("imphoton-ckpt-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs `imphoton render ARGS` to its end (at most two minutes).
fn render(args: &[&str]) -> Output {
    let mut child = Command::new(EXE)
        .arg("render")
        .args(args)
        .args(["--no-png", "-q"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn imphoton render");
    wait_bounded(&mut child, Duration::from_secs(120), "imphoton render");
    child.wait_with_output().expect("render output")
}

fn rendered(args: &[&str]) {
    let out = render(args);
    assert!(
        out.status.success(),
        "render {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

const SMALL: [&str; 4] = ["--resolution", "64x64", "--nodes", "2"];

#[test]
fn resumed_render_matches_an_uninterrupted_one_of_the_same_total_work() {
    let dir = temp_dir("equivalence");
    let (whole, half) = (dir.join("whole.exr"), dir.join("split.exr"));
    let (whole_ck, split_ck) = (whole.with_extension("ckpt"), half.with_extension("ckpt"));
    let mut args = SMALL.to_vec();
    let (w, h) = (s(&whole), s(&half));
    args.extend(["--spp", "256", "--seed", "7", "--out", &w]);
    rendered(&args);
    let mut first = SMALL.to_vec();
    first.extend(["--spp", "128", "--seed", "1", "--out", &h]);
    rendered(&first);
    let before = Checkpoint::read(&split_ck).expect("first half's checkpoint");
    assert_eq!(before.work.phases, 128);
    let ck = s(&split_ck);
    let mut second = SMALL.to_vec();
    second.extend(["--spp", "256", "--out", &h, "--resume", &ck]);
    rendered(&second);
    let after = Checkpoint::read(&split_ck).expect("resumed checkpoint");
    let reference = Checkpoint::read(&whole_ck).expect("uninterrupted checkpoint");

    // The same work, and the first half kept exactly as it was.
    assert_eq!(after.work.phases, 256);
    assert_eq!(after.resumes, 1);
    let earlier = after
        .earlier
        .as_ref()
        .expect("the resumed part is recorded");
    assert_eq!(earlier.film, before.film);
    assert_eq!(earlier.work, before.work);
    let counts = |c: &Checkpoint| {
        (0..c.film.pixel_count())
            .map(|i| c.film.count(i))
            .sum::<f64>()
    };
    assert_eq!(counts(&after), counts(&reference));
    // Fresh random streams and phase numbers past the first half's.
    assert!(after.job.first_phase >= before.next_first_phase);
    assert_ne!(after.job.seed, before.job.seed);

    // The same image, within what the noise allows...
    let same = compare_films(&reference.film, &after.film).expect("comparable");
    assert!(
        same.consistent(4.0),
        "resumed differs from uninterrupted: {same:?}"
    );
    // ... while the test does see a render that lost a few per cent of the light (paths cut
    // at three bounces), so passing means something.
    let shallow = dir.join("shallow.exr");
    let sh = s(&shallow);
    let mut cut = SMALL.to_vec();
    cut.extend([
        "--spp",
        "256",
        "--seed",
        "3",
        "--max-depth",
        "3",
        "--out",
        &sh,
    ]);
    rendered(&cut);
    let shallow = Checkpoint::read(&shallow.with_extension("ckpt")).expect("checkpoint");
    let differ = compare_films(&reference.film, &shallow.film).expect("comparable");
    assert!(
        !differ.consistent(4.0),
        "max depth 3 not detected: {differ:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn checkpoints_of_other_scenes_settings_or_damaged_files_are_refused() {
    let dir = temp_dir("refusal");
    let out = dir.join("a.exr");
    let o = s(&out);
    rendered(&["--resolution", "32x32", "--spp", "8", "--out", &o]);
    let ck = s(&out.with_extension("ckpt"));
    let refused = |extra: &[&str], why: &str| {
        let mut args = vec!["--spp", "16", "--out", &o, "--resume", &ck];
        args.extend(extra);
        let r = render(&args);
        let text = String::from_utf8_lossy(&r.stderr).into_owned();
        assert_eq!(r.status.code(), Some(2), "{extra:?} not refused: {text}");
        assert!(text.contains(why), "{extra:?}: {text}");
        assert!(!text.contains("panicked"), "{text}");
    };
    let other = "belongs to another render";
    refused(&["--resolution", "48x48"], other);
    refused(&["--resolution", "32x32", "--radius-scale", "4"], other);
    refused(&["--resolution", "32x32", "--max-depth", "2"], other);
    refused(&["--resolution", "32x32", "--method", "path"], other);
    refused(&["--resolution", "32x32", "--effects", "direct"], other);
    // Seeds and process counts may change.
    rendered(&[
        "--resolution",
        "32x32",
        "--spp",
        "16",
        "--nodes",
        "2",
        "--seed",
        "5",
        "--out",
        &o,
        "--resume",
        &ck,
    ]);
    refused(&["--resolution", "32x32"], "already holds 16 phases");

    let bytes = std::fs::read(&ck).expect("checkpoint bytes");
    let damaged = dir.join("damaged.ckpt");
    std::fs::write(&damaged, &bytes[..bytes.len() / 2]).unwrap();
    let d = s(&damaged);
    let garbage = dir.join("garbage.ckpt");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    let g = s(&garbage);
    let mut newer = bytes.clone();
    newer[8] = 99;
    let future = dir.join("future.ckpt");
    std::fs::write(&future, &newer).unwrap();
    let f = s(&future);
    for (file, why) in [
        (&d, "not a readable checkpoint"),
        (&g, "not an imphoton checkpoint"),
        (&f, "format version 99"),
    ] {
        let r = render(&[
            "--resolution",
            "32x32",
            "--spp",
            "32",
            "--out",
            &o,
            "--resume",
            file,
        ]);
        let text = String::from_utf8_lossy(&r.stderr).into_owned();
        assert_eq!(r.status.code(), Some(2), "{text}");
        assert!(text.contains(why) && text.contains(file.as_str()), "{text}");
    }
    // A refused resume leaves the checkpoint as it was.
    assert_eq!(std::fs::read(&ck).unwrap(), bytes);
    assert_eq!(Checkpoint::read(Path::new(&ck)).unwrap().work.phases, 16);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn checkpoint_digest_ignores_where_the_scene_file_lies_but_not_what_it_holds() {
    let dir = temp_dir("digest");
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box");
    let first = dir.join("a");
    std::fs::create_dir_all(&first).unwrap();
    for f in [
        "scene.toml",
        "cornell-box.obj",
        "cornell-box.mtl",
        "spectra.csv",
    ] {
        std::fs::copy(source.join(f), first.join(f)).expect("copy the Cornell box");
    }
    let out = s(&dir.join("r.exr"));
    let ck = s(&dir.join("r.ckpt"));
    let a = s(&first.join("scene.toml"));
    rendered(&[&a, "--resolution", "32x32", "--spp", "8", "--out", &out]);
    // Moved, renamed, and given other render defaults: still the same image.
    let moved = dir.join("b");
    std::fs::rename(&first, &moved).unwrap();
    let scene = moved.join("scene.toml");
    let renamed = moved.join("box.toml");
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(
        &renamed,
        format!("{text}\n[render]\nseed = 5\ntime = \"1h\"\n"),
    )
    .unwrap();
    let b = s(&renamed);
    rendered(&[
        &b,
        "--resolution",
        "32x32",
        "--spp",
        "16",
        "--out",
        &out,
        "--resume",
        &ck,
    ]);
    // A different material is a different image.
    let edited = text.replace("reflectance = \"white\"", "reflectance = 0.5");
    assert_ne!(edited, text);
    std::fs::write(&renamed, edited).unwrap();
    let r = render(&[
        &b,
        "--resolution",
        "32x32",
        "--spp",
        "32",
        "--out",
        &out,
        "--resume",
        &ck,
    ]);
    let why = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{why}");
    assert!(why.contains("belongs to another render"), "{why}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Starts an endless render, waits for its snapshots (and a checkpoint if `every` is short),
/// SIGKILLs the coordinator and waits for its workers to go.
fn render_then_kill_coordinator(out: &Path, every: &str, resume: Option<&Path>) -> String {
    let o = s(out);
    let r = resume.map(s);
    let mut args = vec![
        "--resolution",
        "32x32",
        "--nodes",
        "2",
        "--time",
        "120s",
        "--snapshot-interval-ms",
        "100",
        "--no-png",
        "--checkpoint-every",
        every,
        "--out",
        &o,
    ];
    if let Some(r) = &r {
        args.extend(["--resume", r.as_str()]);
    }
    let (mut child, run, _log) = start_render(&args);
    wait_for_snapshots(&run, 2);
    if every != "60s" {
        let ck = out.with_extension("ckpt");
        let deadline = Instant::now() + Duration::from_secs(30);
        while Checkpoint::read(&ck).map_or(true, |c| c.run != run) {
            assert!(
                Instant::now() < deadline,
                "no checkpoint of run {run} within 30 s"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    child.kill().expect("SIGKILL the coordinator");
    let _ = child.wait();
    let killed = Instant::now();
    while !processes_of_run(&run).is_empty() {
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "workers outlived their coordinator"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    run
}

#[test]
fn work_of_a_killed_coordinator_is_folded_into_the_checkpoint_and_resumed() {
    let dir = temp_dir("fold");
    let out = dir.join("r.exr");
    let ck = out.with_extension("ckpt");

    // Killed before its first checkpoint: `merge --checkpoint` folds the segments into one.
    let first = render_then_kill_coordinator(&out, "60s", None);
    assert!(!ck.exists());
    let status = Command::new(EXE)
        .args([
            "merge",
            &first,
            "--checkpoint",
            &s(&ck),
            "--out",
            &s(&dir.join("m.exr")),
        ])
        .args(["--no-png", "--remove"])
        .status()
        .expect("imphoton merge");
    assert!(status.success());
    let folded = Checkpoint::read(&ck).expect("folded checkpoint");
    assert!(folded.work.phases > 0);
    assert!(folded.earlier.is_none());
    assert_nothing_left(&first);

    // Resumed, killed again after a checkpoint: the next resume folds what the segments hold
    // beyond that checkpoint by itself.
    let second = render_then_kill_coordinator(&out, "200ms", Some(&ck));
    let periodic = Checkpoint::read(&ck).expect("periodic checkpoint");
    assert_eq!(periodic.run, second);
    assert_eq!(
        periodic.earlier.as_ref().map(|e| e.work.phases),
        Some(folded.work.phases)
    );
    let total = periodic.work.phases + 1000;
    let spp = total.to_string();
    let resumed = render(&[
        "--resolution",
        "32x32",
        "--nodes",
        "2",
        "--spp",
        &spp,
        "--out",
        &s(&out),
        "--resume",
        &s(&ck),
    ]);
    let text = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{text}");
    assert!(text.contains(&format!("folded run {second}")), "{text}");
    assert_nothing_left(&second);
    let done = Checkpoint::read(&ck).expect("final checkpoint");
    // Two nodes split the remaining phases, rounding up.
    assert!(
        (total..=total + 1).contains(&done.work.phases),
        "{} phases for --spp {total}",
        done.work.phases
    );
    // The folded run's work beyond its last checkpoint is in the earlier part.
    let earlier = done.earlier.as_ref().expect("earlier part");
    assert!(
        earlier.work.phases >= periodic.work.phases,
        "{} < {}",
        earlier.work.phases,
        periodic.work.phases
    );
    assert_eq!(done.resumes, 2);
    std::fs::remove_dir_all(&dir).ok();
}
