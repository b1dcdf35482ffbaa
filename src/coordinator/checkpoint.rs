//! Checkpoints: everything needed to continue a render later — the merged film accumulators,
//! the work counters, the error history, where the phase schedule stands — with a digest of
//! the scene and the settings that must not change, written atomically (temp file, fsync,
//! rename). Also the continuation rule (phase numbers, seeds) and the folding of an orphaned
//! run's segments into a checkpoint. Encoded with bincode behind a magic and a version.

use super::merge::{BASE_PART, Merged, Merger};
use crate::film::FilmData;
use crate::runtime::{JobDescription, MethodJob};
use crate::shm::{ControlView, NodeView, RunId, SnapshotMeta, list_runs};
use crate::util::hash_u64s;
use std::fmt;
use std::path::{Path, PathBuf};

const MAGIC: [u8; 8] = *b"IMPHCKPT";
// 3: the job it holds names its sampler and sequence seed.
// 4: film accumulators as chunks of little-endian bytes.
// 5: ten accumulators per pixel (the green values with alternating signs).
// 6: the film holds radius-bias samples (κ·δ, κ by the scene) where it held δ.
const VERSION: u32 = 7;
/// No length inside a checkpoint may ask for more than this (an 8K film with its earlier
/// part is under 5 GiB).
const DECODE_LIMIT: usize = 1 << 34;

/// Work behind a film.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Work {
    pub phases: u64,
    pub camera_paths: u64,
    pub light_paths: u64,
    pub rays: u64,
    /// Render time, seconds.
    pub seconds: f64,
}

impl Work {
    /// As snapshot metadata, for a merger's base part.
    pub fn as_meta(&self) -> SnapshotMeta {
        SnapshotMeta {
            phases: self.phases,
            camera_paths: self.camera_paths,
            light_paths: self.light_paths,
            rays: self.rays,
            elapsed_ns: (self.seconds * 1e9) as u64,
            ..SnapshotMeta::default()
        }
    }
}

/// The part of a checkpoint that runs before the one that wrote it contributed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Earlier {
    pub film: FilmData,
    pub work: Work,
}

/// A render's state at some moment.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    pub magic: [u8; 8],
    pub version: u32,
    /// Unique per checkpoint written: a run continuing it records it (`JobDescription::
    /// continues`), which is how its orphaned segments are recognised later.
    pub id: u64,
    /// Digest of the scene and of the settings a continuation must keep.
    pub digest: u64,
    /// What the digest covers, for the refusal message.
    pub digest_of: String,
    /// The run that wrote this checkpoint.
    pub run: String,
    /// Everything rendered so far (earlier runs included).
    pub film: FilmData,
    pub work: Work,
    /// What of `film` and `work` came from runs before `run`: folding `run`'s segments
    /// later replaces the rest.
    pub earlier: Option<Earlier>,
    /// First phase number a continuation may use (numbers are never reused: random streams
    /// and the gather radius are keyed by them).
    pub next_first_phase: u64,
    /// How many resumes led to this checkpoint.
    pub resumes: u32,
    /// (seconds, error bound) of every merge so far.
    pub history: Vec<(f64, f64)>,
    /// The job of the run that wrote it.
    pub job: JobDescription,
}

#[derive(Debug)]
pub enum CheckpointError {
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    Format {
        path: PathBuf,
        detail: String,
    },
    NotACheckpoint {
        path: PathBuf,
    },
    Version {
        path: PathBuf,
        found: u32,
    },
    Mismatch {
        path: PathBuf,
        checkpoint: String,
        now: String,
    },
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Format { path, detail } => {
                write!(f, "{}: not a readable checkpoint: {detail}", path.display())
            }
            Self::NotACheckpoint { path } => {
                write!(f, "{}: not an imphoton checkpoint", path.display())
            }
            Self::Version { path, found } => write!(
                f,
                "{}: checkpoint format version {found}, this binary reads version {VERSION}",
                path.display()
            ),
            Self::Mismatch {
                path,
                checkpoint,
                now,
            } => write!(
                f,
                "{}: the checkpoint belongs to another render and cannot be continued by this one\n  checkpoint: {checkpoint}\n  now:        {now}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for CheckpointError {}

/// FNV-1a over bytes: a stable digest (not a security measure).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The digest of what a continuation must share with the render it continues: the scene as
/// loaded (geometry, materials, camera, resolution), the method and its radius schedule, the
/// path depth and the effects simulated. Seeds, process counts and limits may differ.
#[derive(Clone, Debug, PartialEq)]
pub struct Digest {
    pub value: u64,
    pub text: String,
    pub resolution: [u32; 2],
}

impl Digest {
    pub fn of(job: &JobDescription) -> Result<Self, String> {
        let scene = job.load_scene().map_err(|e| e.to_string())?;
        // What the image depends on: geometry, materials, camera. Not where the file lies,
        // what it is called, its default limits and seed, or the loader's warnings.
        let mut image_defining = scene.clone();
        image_defining.name.clear();
        image_defining.source.clear();
        image_defining.warnings.clear();
        image_defining.render = Default::default();
        let mut bytes = bincode::serde::encode_to_vec(&image_defining, bincode::config::standard())
            .map_err(|e| e.to_string())?;
        let method = match &job.method {
            MethodJob::Path => "path".to_string(),
            MethodJob::Imphoton {
                radius_scale,
                alpha,
                single_level,
                estimator,
                ..
            } => format!(
                "imphoton (radius scale {}, alpha {alpha}{}{})",
                radius_scale.map_or("by scene".to_string(), |s| s.to_string()),
                if *single_level { ", single-level" } else { "" },
                // The paper's estimator keeps the digest of checkpoints written before `mis`;
                // the emitter choice changes only how fast, not what, a render converges to.
                match estimator {
                    crate::integrator::Estimator::Seed => String::new(),
                    e => format!(", estimator {}", e.name()),
                }
            ),
        };
        let [w, h] = scene.camera.resolution;
        // A continuation extends the render's sequences, which a different sampler would not.
        let settings = format!(
            "{method}, max depth {}, effects {:?}, sampler {}",
            job.max_depth
                .map_or("default".to_string(), |d| d.to_string()),
            job.effects,
            job.sampler.name()
        );
        bytes.extend_from_slice(settings.as_bytes());
        let text = format!(
            "scene {:?} ({} triangles, {w}×{h}), {settings}",
            scene.name,
            scene.triangle_count(),
        );
        Ok(Self {
            value: fnv1a(&bytes),
            text,
            resolution: [w, h],
        })
    }
}

/// The totals of a merge.
fn work_of(merged: &Merged, seconds: f64) -> Work {
    let sum = |f: fn(&SnapshotMeta) -> u64| merged.parts.iter().map(|(_, m)| f(m)).sum::<u64>();
    Work {
        phases: sum(|m| m.phases),
        camera_paths: sum(|m| m.camera_paths),
        light_paths: sum(|m| m.light_paths),
        rays: sum(|m| m.rays),
        seconds,
    }
}

/// What a run continuing a checkpoint inherits from it.
#[derive(Clone, Debug)]
pub struct Continuation {
    pub earlier: Earlier,
    pub resumes: u32,
    pub history: Vec<(f64, f64)>,
}

impl Continuation {
    pub fn of(c: &Checkpoint) -> Self {
        Self {
            earlier: Earlier {
                film: c.film.clone(),
                work: c.work,
            },
            resumes: c.resumes + 1,
            history: c.history.clone(),
        }
    }

    /// A merger that adds the earlier film to every merge.
    pub fn merger(&self) -> Merger {
        Merger::with_base(self.earlier.film.clone(), self.earlier.work.as_meta())
    }
}

/// A checkpoint as it is written: [`Checkpoint`]'s fields in its order, the image-sized ones
/// borrowed. bincode encodes `&T` as `T`, `&str` as `String` and `&[T]` as `Vec<T>`, so the
/// bytes are those of the owned checkpoint (test
/// `a_borrowed_checkpoint_writes_the_bytes_of_the_owned_one`), and writing one copies no film
/// (600 MB at 4K: a clone and an encoded copy were a second of every 4K render's end).
#[derive(serde::Serialize)]
pub struct CheckpointView<'a> {
    magic: [u8; 8],
    version: u32,
    id: u64,
    digest: u64,
    digest_of: &'a str,
    run: String,
    film: &'a FilmData,
    work: Work,
    earlier: Option<&'a Earlier>,
    next_first_phase: u64,
    resumes: u32,
    history: &'a [(f64, f64)],
    job: &'a JobDescription,
}

/// The checkpoint a write replaced, still open: its blocks are freed when this drops (a third
/// of a second for 600 MB on a disk mounted with `discard`), so a caller can let that happen
/// beside other work instead of inside the rename.
pub struct Replaced {
    _open: std::fs::File,
}

/// Bytes encoded between two flushes to disk on the flushing thread.
const FLUSH_EVERY: u64 = 64 << 20;

/// A file written on one thread while another flushes what is already written to disk, so
/// that the last flush waits for the tail only, not for the whole file (600 MB at 4K: a
/// second of the disk's time).
struct FlushingWriter {
    file: std::fs::File,
    written: u64,
    flushed_at: u64,
    flush: std::sync::mpsc::SyncSender<()>,
}

impl std::io::Write for FlushingWriter {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(bytes)?;
        self.written += n as u64;
        if self.written - self.flushed_at >= FLUSH_EVERY {
            self.flushed_at = self.written;
            // A flush still running covers this one's bytes soon enough: never wait for it.
            let _ = self.flush.try_send(());
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// Writes `value` (a [`Checkpoint`] or its [`CheckpointView`]) atomically: a temp file beside
/// `path`, encoded straight into it and flushed to disk as it grows, renamed over `path`.
/// Returns the checkpoint it replaced, if any, still open (see [`Replaced`]).
fn write_encoded(
    value: &impl serde::Serialize,
    path: &Path,
) -> Result<Option<Replaced>, CheckpointError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    remove_stale_temps(path, &name);
    let io = |error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    };
    let result = (|| {
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let flusher = file.try_clone().map_err(io)?;
        let (flush, flushes) = std::sync::mpsc::sync_channel::<()>(1);
        let (encoded, flushed) = std::thread::scope(|scope| {
            // A flush's error goes to this handle only (the two share one open file), so the
            // thread hands it back rather than letting the last `sync_all` miss it.
            let flushing =
                scope.spawn(move || flushes.iter().try_for_each(|()| flusher.sync_data()));
            let encoded = (|| {
                let writer = FlushingWriter {
                    file,
                    written: 0,
                    flushed_at: 0,
                    flush,
                };
                let mut out = std::io::BufWriter::with_capacity(1 << 20, writer);
                bincode::serde::encode_into_std_write(value, &mut out, bincode::config::standard())
                    .map_err(|e| match e {
                        bincode::error::EncodeError::Io { inner, .. } => io(inner),
                        e => CheckpointError::Format {
                            path: path.to_path_buf(),
                            detail: e.to_string(),
                        },
                    })?;
                out.into_inner()
                    .map_err(|e| io(e.into_error()))
                    .map(|w| w.file)
            })();
            // The writer, and with it the channel's sender, is gone: the thread ends.
            let flushed = flushing
                .join()
                .unwrap_or_else(|_| Err(std::io::Error::other("the flushing thread panicked")));
            (encoded, flushed)
        });
        let file = encoded?;
        flushed.map_err(io)?;
        file.sync_all().map_err(io)?;
        // Held open across the rename (see [`Replaced`]); only a regular file: opening a FIFO
        // in the way would block.
        let replaced = match std::fs::symlink_metadata(path) {
            Ok(m) if m.is_file() => std::fs::File::open(path)
                .ok()
                .map(|_open| Replaced { _open }),
            _ => None,
        };
        std::fs::rename(&tmp, path).map_err(io)?;
        // Make the rename itself durable.
        let _ = std::fs::File::open(parent_dir(path)).and_then(|d| d.sync_all());
        Ok(replaced)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

impl CheckpointView<'_> {
    /// Writes atomically: see [`write_encoded`].
    pub fn write(&self, path: &Path) -> Result<Option<Replaced>, CheckpointError> {
        write_encoded(self, path)
    }

    /// The owned checkpoint (what reading the written file gives).
    pub fn to_owned(&self) -> Checkpoint {
        Checkpoint {
            magic: self.magic,
            version: self.version,
            id: self.id,
            digest: self.digest,
            digest_of: self.digest_of.to_string(),
            run: self.run.clone(),
            film: self.film.clone(),
            work: self.work,
            earlier: self.earlier.cloned(),
            next_first_phase: self.next_first_phase,
            resumes: self.resumes,
            history: self.history.to_vec(),
            job: self.job.clone(),
        }
    }
}

impl Checkpoint {
    /// The checkpoint of `merged` (which holds `earlier`'s film as its base part, if any),
    /// written by `run` rendering `job`, borrowing the films.
    pub fn compose<'a>(
        digest: &'a Digest,
        run: RunId,
        job: &'a JobDescription,
        merged: &'a Merged,
        continued: Option<&'a Continuation>,
        seconds: f64,
        history: &'a [(f64, f64)],
    ) -> CheckpointView<'a> {
        // Past every phase number this run could have used (node k of N takes
        // first + k, first + k + N, …; a respawned node starts its schedule again).
        let most = merged
            .parts
            .iter()
            .filter(|(s, _)| *s != BASE_PART)
            .map(|(_, m)| m.phases)
            .max()
            .unwrap_or(0);
        let id = hash_u64s(&[
            fnv1a(run.to_string().as_bytes()),
            crate::shm::monotonic_ns(),
            std::process::id() as u64,
            most,
        ]);
        CheckpointView {
            magic: MAGIC,
            version: VERSION,
            id,
            digest: digest.value,
            digest_of: &digest.text,
            run: run.to_string(),
            film: &merged.film,
            work: work_of(merged, seconds),
            earlier: continued.map(|c| &c.earlier),
            next_first_phase: job.first_phase.max(1) + (most + 1) * job.nodes.max(1) as u64,
            resumes: continued.map_or(0, |c| c.resumes),
            history,
            job,
        }
    }

    /// Writes atomically: see [`write_encoded`]; the checkpoint it replaced is freed before
    /// it returns.
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        write_encoded(self, path).map(drop)
    }

    /// Reads and checks a checkpoint.
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|error| CheckpointError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        let format = |detail: String| CheckpointError::Format {
            path: path.to_path_buf(),
            detail,
        };
        if bytes.len() < 12 || bytes[..8] != MAGIC {
            return Err(CheckpointError::NotACheckpoint {
                path: path.to_path_buf(),
            });
        }
        // The version sits right after the magic (bincode varint of a u32 < 251 is one byte);
        // check it before decoding the rest, whose layout may differ.
        if bytes[8] as u32 != VERSION {
            return Err(CheckpointError::Version {
                path: path.to_path_buf(),
                found: bytes[8] as u32,
            });
        }
        let (c, _): (Self, usize) = bincode::serde::decode_from_slice(
            &bytes,
            bincode::config::standard().with_limit::<DECODE_LIMIT>(),
        )
        .map_err(|e| format(e.to_string()))?;
        let consistent = |f: &FilmData| {
            f.values.len() == f.pixel_count() * crate::film::VALUES_PER_PIXEL
                && f.width == c.film.width
                && f.height == c.film.height
        };
        if !consistent(&c.film) || c.earlier.as_ref().is_some_and(|e| !consistent(&e.film)) {
            return Err(format("film size does not match its resolution".into()));
        }
        Ok(c)
    }

    /// Refuses to continue a render with digest `now` from this checkpoint unless they agree.
    pub fn check_compatible(&self, now: &Digest, path: &Path) -> Result<(), CheckpointError> {
        if now.value != self.digest || [self.film.width, self.film.height] != now.resolution {
            return Err(CheckpointError::Mismatch {
                path: path.to_path_buf(),
                checkpoint: self.digest_of.clone(),
                now: now.text.clone(),
            });
        }
        Ok(())
    }

    /// Makes `job` continue this checkpoint: phase numbers after the ones used, fresh
    /// independent streams, and the same Sobol scrambles (the phase numbers continue their
    /// sequences).
    pub fn continue_job(&self, job: &mut JobDescription) {
        job.first_phase = self.next_first_phase;
        job.seed = hash_u64s(&[self.job.seed, self.id]);
        job.sequence_seed = self.job.sequence_seed;
        job.continues = Some(self.id);
    }
}

/// Removes temp files of checkpoint writers that died mid-write (a SIGKILLed coordinator).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn remove_stale_temps(path: &Path, name: &str) {
    let dir = parent_dir(path);
    let prefix = format!(".{name}.tmp-");
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let file = entry.file_name();
        let Some(pid) = file
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !crate::shm::process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[derive(Debug)]
pub enum FoldError {
    NoSegments(RunId),
    NoControl(RunId, String),
    Job(RunId, String),
    Scene(String),
    /// The run continued a checkpoint that was not given.
    NeedsBase {
        run: RunId,
        first_phase: u64,
    },
    /// The checkpoint given is neither the run's own nor the one it continued.
    Unrelated {
        run: RunId,
        path: PathBuf,
    },
    Incompatible(CheckpointError),
    NothingPublished(RunId),
    /// Some of the run's segments could not be read: nothing is folded.
    Unreadable(RunId, String),
}

impl fmt::Display for FoldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSegments(run) => write!(f, "no segments of run {run} in /dev/shm"),
            Self::NoControl(run, e) => write!(
                f,
                "run {run}: its control segment is gone ({e}), so its job is unknown; \
                 `imphoton merge {run} --out FILE` still writes its image"
            ),
            Self::Job(run, e) => write!(f, "run {run}: {e}"),
            Self::Scene(e) => write!(f, "{e}"),
            Self::NeedsBase { run, first_phase } => write!(
                f,
                "run {run} continued a checkpoint (it starts at phase {first_phase}); pass that \
                 checkpoint with --checkpoint so its work is kept"
            ),
            Self::Unrelated { run, path } => write!(
                f,
                "{}: neither written by run {run} nor the checkpoint it continued",
                path.display()
            ),
            Self::Incompatible(e) => write!(f, "{e}"),
            Self::NothingPublished(run) => {
                write!(f, "run {run}: no node segment holds a snapshot")
            }
            Self::Unreadable(run, why) => write!(
                f,
                "run {run}: not folded, some segments are unreadable ({why}); `imphoton merge {run} --out FILE` writes the image of the readable ones"
            ),
        }
    }
}

impl std::error::Error for FoldError {}

/// Folds the segments of `run` (typically orphaned by a killed coordinator) into a checkpoint.
/// `existing` is the checkpoint the run wrote (its earlier part is kept, the rest replaced by
/// the segments) or the one it continued (kept whole); `None` for a run that started fresh.
pub fn fold_run(
    run: RunId,
    existing: Option<(&Checkpoint, &Path)>,
) -> Result<(Checkpoint, Merged), FoldError> {
    let runs = list_runs().map_err(|e| FoldError::Job(run, e.to_string()))?;
    let segments = runs
        .into_iter()
        .find(|r| r.run == run)
        .ok_or(FoldError::NoSegments(run))?;
    let control = ControlView::attach(run).map_err(|e| FoldError::NoControl(run, e.to_string()))?;
    let job =
        JobDescription::decode(control.job()).map_err(|e| FoldError::Job(run, e.to_string()))?;
    let digest = Digest::of(&job).map_err(FoldError::Scene)?;
    let continued = match existing {
        Some((c, path)) => {
            c.check_compatible(&digest, path)
                .map_err(FoldError::Incompatible)?;
            if c.run == run.to_string() {
                c.earlier.as_ref().map(|earlier| Continuation {
                    earlier: earlier.clone(),
                    resumes: c.resumes,
                    history: c.history.clone(),
                })
            } else if job.continues == Some(c.id) {
                Some(Continuation::of(c))
            } else {
                return Err(FoldError::Unrelated {
                    run,
                    path: path.to_path_buf(),
                });
            }
        }
        None if job.continues.is_some() => {
            return Err(FoldError::NeedsBase {
                run,
                first_phase: job.first_phase,
            });
        }
        None => None,
    };
    let mut views = Vec::new();
    let mut unreadable = Vec::new();
    for &k in &segments.nodes {
        match NodeView::attach(run, k) {
            Ok(v) => views.push((k, v)),
            Err(e) => unreadable.push(e.to_string()),
        }
    }
    let refs: Vec<(u32, &NodeView)> = views.iter().map(|(k, v)| (*k, v)).collect();
    let (width, height) = job
        .load_scene()
        .map(|d| (d.camera.resolution[0], d.camera.resolution[1]))
        .map_err(|e| FoldError::Scene(e.to_string()))?;
    let mut merger = continued
        .as_ref()
        .map_or_else(Merger::default, Continuation::merger);
    let (merged, errors) = merger.merge(width, height, &refs);
    unreadable.extend(errors.iter().map(|(k, e)| format!("node segment {k}: {e}")));
    if !unreadable.is_empty() {
        // Folding without them and then removing the run would lose their work.
        return Err(FoldError::Unreadable(run, unreadable.join("; ")));
    }
    if !merged.parts.iter().any(|(s, _)| *s != BASE_PART) {
        return Err(FoldError::NothingPublished(run));
    }
    let merged = merged.clone();
    let run_seconds = merged
        .parts
        .iter()
        .filter(|(s, _)| *s != BASE_PART)
        .map(|(_, m)| m.elapsed_ns as f64 * 1e-9)
        .fold(0.0, f64::max);
    let seconds = run_seconds + continued.as_ref().map_or(0.0, |c| c.earlier.work.seconds);
    let history = continued
        .as_ref()
        .map_or_else(Vec::new, |c| c.history.clone());
    let checkpoint = Checkpoint::compose(
        &digest,
        run,
        &job,
        &merged,
        continued.as_ref(),
        seconds,
        &history,
    )
    .to_owned();
    Ok((checkpoint, merged))
}

/// Dead runs whose segments continue `c` or were written by its run: work a killed
/// coordinator left behind, to fold before resuming.
pub fn orphans_of(c: &Checkpoint) -> Vec<RunId> {
    let Ok(runs) = list_runs() else {
        return Vec::new();
    };
    runs.iter()
        .filter(|r| crate::shm::run_liveness(r).verdict == crate::shm::Liveness::Dead)
        .filter(|r| {
            let Ok(control) = ControlView::attach(r.run) else {
                return false;
            };
            let Ok(job) = JobDescription::decode(control.job()) else {
                return false;
            };
            r.run.to_string() == c.run || job.continues == Some(c.id)
        })
        .map(|r| r.run)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::{JOB_VERSION, SceneRef};

    fn job() -> JobDescription {
        JobDescription {
            version: JOB_VERSION,
            scene: SceneRef::Builtin,
            resolution: Some([8, 8]),
            camera: None,
            method: MethodJob::Path,
            seed: 3,
            max_depth: None,
            nodes: 2,
            quota_per_node: Some(4),
            snapshot_interval_ms: 100,
            first_phase: 1,
            continues: None,
            effects: crate::effects::EffectsChoice::Auto,
            sampler: crate::sampling::SamplerKind::Sobol,
            sequence_seed: 3,
        }
    }

    fn checkpoint() -> Checkpoint {
        let job = job();
        let mut film = FilmData::new(8, 8);
        film.values
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = i as f64);
        let merged = Merged {
            film,
            parts: vec![
                (
                    0,
                    SnapshotMeta {
                        phases: 5,
                        ..SnapshotMeta::default()
                    },
                ),
                (
                    1,
                    SnapshotMeta {
                        phases: 4,
                        ..SnapshotMeta::default()
                    },
                ),
            ],
        };
        let digest = Digest::of(&job).unwrap();
        Checkpoint::compose(
            &digest,
            RunId::random().unwrap(),
            &job,
            &merged,
            None,
            1.5,
            &[(1.0, 0.5)],
        )
        .to_owned()
    }

    #[test]
    fn a_borrowed_checkpoint_writes_the_bytes_of_the_owned_one() {
        let c = checkpoint();
        // Every optional part present: the earlier film too.
        let continued = Continuation {
            earlier: Earlier {
                film: c.film.clone(),
                work: c.work,
            },
            resumes: 2,
            history: c.history.clone(),
        };
        let merged = Merged {
            film: c.film.clone(),
            parts: vec![(0, c.work.as_meta())],
        };
        let digest = Digest::of(&c.job).unwrap();
        let view = Checkpoint::compose(
            &digest,
            RunId::random().unwrap(),
            &c.job,
            &merged,
            Some(&continued),
            2.5,
            &continued.history,
        );
        let config = bincode::config::standard();
        let borrowed = bincode::serde::encode_to_vec(&view, config).unwrap();
        let owned = view.to_owned();
        assert!(owned.earlier.is_some());
        assert_eq!(
            bincode::serde::encode_to_vec(&owned, config).unwrap(),
            borrowed
        );
        let (decoded, _): (Checkpoint, usize) =
            bincode::serde::decode_from_slice(&borrowed, config).unwrap();
        assert_eq!(decoded, owned);
    }

    #[test]
    fn a_checkpoint_replaces_the_old_one_and_a_fifo_in_its_place_without_blocking() {
        let dir = std::env::temp_dir().join(format!("imphoton-ckpt-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (old, fifo) = (dir.join("old.ckpt"), dir.join("fifo.ckpt"));
        let c = checkpoint();
        std::fs::write(&old, b"the previous checkpoint").unwrap();
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
        let (done, finished) = std::sync::mpsc::channel();
        let written = c.clone();
        let (o, f) = (old.clone(), fifo.clone());
        std::thread::spawn(move || {
            let replaced = write_encoded(&written, &o).map(|r| r.is_some());
            let fifo_written = write_encoded(&written, &f).map(|r| r.is_some());
            let _ = done.send((replaced, fifo_written));
        });
        let (replaced, fifo_written) = finished
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("writing over a FIFO blocked");
        assert!(replaced.unwrap(), "the old checkpoint is handed back open");
        assert!(
            !fifo_written.unwrap(),
            "a FIFO is not opened, only replaced"
        );
        assert_eq!(Checkpoint::read(&old).unwrap(), c);
        assert_eq!(Checkpoint::read(&fifo).unwrap(), c);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn checkpoints_round_trip_and_leave_no_temp_file() {
        let dir = std::env::temp_dir().join(format!("imphoton-ckpt-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.ckpt");
        let c = checkpoint();
        c.write(&path).unwrap();
        assert_eq!(Checkpoint::read(&path).unwrap(), c);
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("c.ckpt")]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn work_adds_up_and_the_next_phase_is_past_every_node_schedule() {
        let c = checkpoint();
        assert_eq!(c.work.phases, 9);
        // Node 0 of 2 used phases 1, 3, …, 9; node 1 used 2, …, 8.
        assert!(c.next_first_phase > 9);
    }

    #[test]
    fn a_continuation_uses_new_phase_numbers_and_new_random_streams() {
        let c = checkpoint();
        let mut next = job();
        c.continue_job(&mut next);
        assert_eq!(next.first_phase, c.next_first_phase);
        assert_ne!(next.seed, c.job.seed);
        assert_eq!(next.continues, Some(c.id));
        // Another checkpoint gives yet other streams.
        let mut later = c.clone();
        later.id ^= 1;
        let mut third = job();
        later.continue_job(&mut third);
        assert_ne!(third.seed, next.seed);
    }

    #[test]
    fn another_resolution_changes_the_digest() {
        let a = Digest::of(&job()).unwrap();
        let mut other = job();
        other.resolution = Some([8, 9]);
        let b = Digest::of(&other).unwrap();
        assert_ne!(a.value, b.value);
        let mut reseeded = job();
        reseeded.seed = 99;
        reseeded.nodes = 5;
        assert_eq!(Digest::of(&reseeded).unwrap(), a);
    }

    #[test]
    fn resuming_with_another_sampler_is_refused_and_names_both() {
        let c = checkpoint();
        let mut other = job();
        other.sampler = crate::sampling::SamplerKind::Independent;
        let now = Digest::of(&other).unwrap();
        let err = c
            .check_compatible(&now, Path::new("x.ckpt"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("sampler sobol"), "{err}");
        assert!(err.contains("sampler independent"), "{err}");
        assert!(
            c.check_compatible(&Digest::of(&job()).unwrap(), Path::new("x.ckpt"))
                .is_ok()
        );
    }

    #[test]
    fn continuations_keep_the_sequence_seed_and_change_the_padding_seed() {
        let c = checkpoint();
        let mut next = job();
        next.sequence_seed = 12345;
        c.continue_job(&mut next);
        assert_eq!(next.sequence_seed, c.job.sequence_seed);
        assert_ne!(next.seed, c.job.seed);
    }
}
