//! Parallel execution inside one process: the path tracer's tile scheduler, the imphoton
//! levels 1 and 2, the single-level baseline and the worker main. The only room that spawns
//! threads.

mod affinity;
mod barrier;
mod batches;
mod chunks;
mod imphoton_render;
mod job;
mod path_render;
mod signals;
mod worker;

pub use affinity::{Affinity, ProcessBinding, bind_process};
pub use chunks::{MIN_CHUNK, over_chunks};
pub use job::{JOB_VERSION, JobDescription, JobError, MethodJob, SceneRef, default_layout};
pub use signals::SignalWatcher;
pub use worker::{WorkerError, WorkerOptions, WorkerReport, run_worker};

use std::sync::atomic::{AtomicBool, Ordering};

/// How the outside asks a render to end: `stop` finishes the current interval (or tile pass)
/// and keeps it; `abort` ends within one work unit and drops an unfinished phase.
#[derive(Default)]
pub struct RenderControl {
    pub stop: AtomicBool,
    pub abort: AtomicBool,
    /// A stop asked from outside the process (a worker's control segment), read by every
    /// [`Self::stop_requested`]: render threads then see it at their next batch or tile, not
    /// at the monitor's next 200 ms report.
    pub external_stop: Option<Box<dyn Fn() -> bool + Send + Sync>>,
}

impl std::fmt::Debug for RenderControl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RenderControl")
            .field("stop", &self.stop)
            .field("abort", &self.abort)
            .field("external_stop", &self.external_stop.is_some())
            .finish()
    }
}

impl RenderControl {
    /// A control that also stops when `external` says so.
    pub fn with_external_stop(external: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Self {
            external_stop: Some(Box::new(external)),
            ..Self::default()
        }
    }

    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
            || self.abort_requested()
            || self.external_stop.as_ref().is_some_and(|f| f())
    }

    pub fn abort_requested(&self) -> bool {
        self.abort.load(Ordering::Relaxed)
    }
}
pub use barrier::PhaseBarrier;
pub use imphoton_render::{
    BATCH_TILE_CAP, DEFAULT_BATCH_TILES, ImphotonJob, ImphotonProgress, Mode, render_imphoton,
};
pub use path_render::{PathJob, PathProgress, render_path};
