//! The job a worker process renders: what the coordinator writes (bincode) into the control
//! segment, and how a worker turns it into a scene and a renderer configuration.

use super::{ImphotonJob, Mode, PathJob};
use crate::effects::{EffectPlan, EffectsChoice, analyse};
use crate::integrator::{Estimator, PathSettings, RadiusSchedule, Transport, initial_radius};
use crate::sampling::SamplerKind;
use crate::scene::{SceneDesc, builtin_cornell_box, load_scene, parse_camera_override};
use crate::util::hash_u64s;
use crate::world::World;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Bumped whenever the encoded form changes; a worker refuses other versions.
pub const JOB_VERSION: u32 = 5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SceneRef {
    /// The embedded Cornell box.
    Builtin,
    /// A scene file (absolute path, so workers started elsewhere find it).
    File(String),
}

/// Which method, with its parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum MethodJob {
    Imphoton {
        single_level: bool,
        groups: Option<usize>,
        threads_per_group: Option<usize>,
        sync_every: u64,
        photons_per_phase: Option<u64>,
        /// Initial gather radius in pixel footprints; `None`: by scene
        /// ([`crate::integrator::default_radius_scale`]).
        radius_scale: Option<f32>,
        alpha: f32,
        pin_threads: bool,
        estimator: Estimator,
        /// Light paths pick emitters by what their merges carried (else by power).
        adapt_emission: bool,
    },
    Path,
}

/// Everything a worker needs, the same for every node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobDescription {
    pub version: u32,
    pub scene: SceneRef,
    pub resolution: Option<[u32; 2]>,
    pub camera: Option<String>,
    pub method: MethodJob,
    pub seed: u64,
    pub max_depth: Option<u32>,
    /// Processes in the run: node k takes phases k, k + nodes, k + 2·nodes, …
    pub nodes: u32,
    /// Phases (path tracing: samples per pixel) each node renders, or until stopped.
    pub quota_per_node: Option<u64>,
    /// How often a worker publishes a snapshot, milliseconds.
    pub snapshot_interval_ms: u64,
    /// First phase number of this run (resuming continues a schedule).
    pub first_phase: u64,
    /// The id of the checkpoint this run continues, if it resumes one.
    pub continues: Option<u64>,
    /// Which effects to simulate: all, what the scene needs, or a given set.
    pub effects: EffectsChoice,
    /// Which sequence paths draw their samples from.
    pub sampler: SamplerKind,
    /// Keys the Sobol scrambles: kept by every node and every resumed run of a render (unlike
    /// `seed`), so their phase or sample numbers index one sequence per pixel.
    pub sequence_seed: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum JobError {
    Decode(String),
    Version { found: u32, expected: u32 },
    Scene(String),
    Override(String),
}

impl fmt::Display for JobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Decode(e) => write!(f, "job description unreadable: {e}"),
            Self::Version { found, expected } => {
                write!(
                    f,
                    "job description version {found}, this binary reads version {expected}"
                )
            }
            Self::Scene(e) => write!(f, "{e}"),
            Self::Override(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for JobError {}

/// Groups × threads per group for a process with `threads` CPUs: groups of up to 4 threads
/// and at least 2 groups when there are 2 CPUs or more, unless fixed by the caller.
pub fn default_layout(
    threads: usize,
    groups: Option<usize>,
    threads_per_group: Option<usize>,
) -> (usize, usize) {
    let threads = threads.max(1);
    match (groups, threads_per_group) {
        (Some(g), Some(t)) => (g.max(1), t.max(1)),
        (Some(g), None) => (g.max(1), (threads / g.max(1)).max(1)),
        (None, Some(t)) => ((threads / t.max(1)).max(1), t.max(1)),
        (None, None) => {
            let t = (threads / 2).clamp(1, 4);
            (threads / t, t)
        }
    }
}

impl JobDescription {
    pub fn encode(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(self, bincode::config::standard()).unwrap_or_default()
    }

    /// Decodes untrusted bytes (a segment's job blob); no length in them can make it allocate
    /// more than a job could need.
    pub fn decode(bytes: &[u8]) -> Result<Self, JobError> {
        let (job, _): (Self, usize) = bincode::serde::decode_from_slice(
            bytes,
            bincode::config::standard().with_limit::<{ 1 << 20 }>(),
        )
        .map_err(|e| JobError::Decode(e.to_string()))?;
        if job.version != JOB_VERSION {
            return Err(JobError::Version {
                found: job.version,
                expected: JOB_VERSION,
            });
        }
        Ok(job)
    }

    /// Loads the scene and applies the camera and resolution overrides.
    pub fn load_scene(&self) -> Result<SceneDesc, JobError> {
        let mut desc = match &self.scene {
            SceneRef::Builtin => builtin_cornell_box(),
            SceneRef::File(path) => load_scene(std::path::Path::new(path))
                .map_err(|e| JobError::Scene(e.to_string()))?,
        };
        if let Some(text) = &self.camera {
            desc.camera = parse_camera_override(text, &desc.camera)
                .map_err(|e| JobError::Override(e.to_string()))?;
            // The coordinator chose this camera (or the user did): it is not reframed.
            desc.framing = None;
        }
        if let Some([w, h]) = self.resolution {
            if !(1..=16384).contains(&w)
                || !(1..=16384).contains(&h)
                || (w as u64 * h as u64) > 1 << 26
            {
                return Err(JobError::Override(format!(
                    "resolution {w}x{h}: each side 1..=16384, at most 67108864 pixels"
                )));
            }
            desc.camera.resolution = [w, h];
        }
        Ok(desc)
    }

    /// The seed of node `node`'s `generation`-th process (a respawned worker must not repeat
    /// the random streams of the one it replaces).
    pub fn node_seed(&self, node: u32, generation: u32) -> u64 {
        if generation == 0 {
            self.seed
        } else {
            hash_u64s(&[self.seed, node as u64, generation as u64])
        }
    }

    /// The scramble key of node `node`'s `generation`-th process: the render's own for the
    /// first generation; a respawned worker renders phase numbers its predecessor may have
    /// rendered too, so it must not repeat their points.
    pub fn node_sequence_seed(&self, node: u32, generation: u32) -> u64 {
        if generation == 0 {
            self.sequence_seed
        } else {
            hash_u64s(&[
                self.sequence_seed,
                node as u64,
                generation as u64,
                0x0053_4551,
            ])
        }
    }

    /// The transport to simulate in `world`: everything, or what the effects analysis finds.
    pub fn transport(&self, world: &World) -> Transport {
        self.transport_with(|| analyse(world))
    }

    /// [`Self::transport`], the analysis asked of `plan` only if the choice needs it.
    fn transport_with<P: std::borrow::Borrow<EffectPlan>>(
        &self,
        plan: impl FnOnce() -> P,
    ) -> Transport {
        match &self.effects {
            EffectsChoice::All => Transport::ALL,
            choice => choice.resolve(plan().borrow()),
        }
    }

    /// The imphoton renderer configuration of node `node` on `threads` CPUs.
    pub fn imphoton_job(
        &self,
        world: &World,
        node: u32,
        generation: u32,
        threads: usize,
    ) -> Option<ImphotonJob> {
        let MethodJob::Imphoton {
            single_level,
            groups,
            threads_per_group,
            sync_every,
            photons_per_phase,
            radius_scale,
            alpha,
            pin_threads,
            estimator,
            adapt_emission,
        } = &self.method
        else {
            return None;
        };
        let (g, t) = if *single_level {
            (1, threads.max(1))
        } else {
            default_layout(threads, *groups, *threads_per_group)
        };
        let (w, h) = (world.camera.width as u64, world.camera.height as u64);
        // The effects analysis (tens of thousands of probe paths) serves both the transport
        // and the default radius, run once and only if either needs it.
        let plan = std::cell::OnceCell::new();
        let plan = || plan.get_or_init(|| analyse(world));
        Some(ImphotonJob {
            mode: if *single_level {
                Mode::SingleLevel
            } else {
                Mode::ThreeLevel
            },
            groups: g,
            threads_per_group: t,
            sync_every: (*sync_every).max(1),
            photons_per_phase: photons_per_phase
                .unwrap_or(w * h * crate::integrator::default_light_paths_per_pixel(*estimator))
                .max(1),
            camera_paths: 1,
            max_depth: self.max_depth.unwrap_or(PathSettings::default().max_depth),
            seed: self.node_seed(node, generation),
            radius: RadiusSchedule {
                initial: initial_radius(
                    world,
                    radius_scale.unwrap_or_else(|| {
                        crate::integrator::default_radius_scale(plan().transport.caustics)
                    }),
                ),
                alpha: *alpha,
            },
            first_phase: self.first_phase.max(1),
            phase_stride: self.nodes.max(1) as u64,
            phase_offset: node as u64,
            phases: self.quota_per_node,
            time: None,
            pin_threads: *pin_threads,
            transport: self.transport_with(plan),
            estimator: *estimator,
            adapt_emission: *adapt_emission,
            batch_tiles: super::DEFAULT_BATCH_TILES,
            sampler: self.sampler,
            sequence_seed: self.node_sequence_seed(node, generation),
        })
    }

    /// The path-tracer configuration of node `node` on `threads` CPUs in `world`.
    pub fn path_job(&self, world: &World, node: u32, generation: u32, threads: usize) -> PathJob {
        PathJob {
            settings: PathSettings {
                max_depth: self.max_depth.unwrap_or(PathSettings::default().max_depth),
                transport: self.transport(world),
                sampler: self.sampler,
                sequence_seed: self.node_sequence_seed(node, generation),
                ..PathSettings::default()
            },
            threads: threads.max(1),
            // Each node (and each respawn) has its own independent streams.
            seed: hash_u64s(&[self.node_seed(node, generation), node as u64]),
            spp: self.quota_per_node.map(|q| q.min(u32::MAX as u64) as u32),
            time: None,
            spp_per_pass: 1,
            // Node k of N takes the render's sample numbers k, k + N, … after those of the
            // runs it continues (`first_phase` counts samples here), as phases do.
            first_sample: self.first_phase.max(1) - 1 + node as u64,
            sample_stride: self.nodes.max(1) as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job() -> JobDescription {
        JobDescription {
            version: JOB_VERSION,
            scene: SceneRef::Builtin,
            resolution: Some([32, 16]),
            camera: None,
            method: MethodJob::Path,
            seed: 9,
            max_depth: None,
            nodes: 2,
            quota_per_node: Some(8),
            snapshot_interval_ms: 500,
            first_phase: 1,
            continues: None,
            effects: EffectsChoice::Auto,
            sampler: SamplerKind::Sobol,
            sequence_seed: 9,
        }
    }

    #[test]
    fn job_descriptions_round_trip_and_refuse_garbage() {
        let j = job();
        assert_eq!(JobDescription::decode(&j.encode()).unwrap(), j);
        assert!(JobDescription::decode(b"\x05garbage").is_err());
        let mut other = j.clone();
        other.version = 99;
        assert!(matches!(
            JobDescription::decode(&other.encode()),
            Err(JobError::Version { .. })
        ));
        assert_eq!(j.load_scene().unwrap().camera.resolution, [32, 16]);
    }

    #[test]
    fn default_layouts_use_every_cpu_in_groups_of_up_to_four() {
        assert_eq!(default_layout(1, None, None), (1, 1));
        assert_eq!(default_layout(2, None, None), (2, 1));
        assert_eq!(default_layout(16, None, None), (4, 4));
        assert_eq!(default_layout(8, Some(1), None), (1, 8));
        assert_eq!(default_layout(8, None, Some(2)), (4, 2));
    }
}
