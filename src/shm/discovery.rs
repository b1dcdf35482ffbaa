//! Finding runs by their segments in `/dev/shm`, deciding whether a run's processes are gone,
//! and removing a run's segments.

use std::collections::BTreeMap;

use nix::errno::Errno;
use nix::sys::signal::kill;
use nix::unistd::Pid;

use super::control::ControlView;
use super::error::{AttachError, ListError, UnlinkError};
use super::mapping::unlink_name;
use super::node::NodeView;
use super::run_id::{RunId, SHM_DIR, SegmentFile, parse_segment_file};

/// The segments one run has in `/dev/shm`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSegments {
    pub run: RunId,
    pub control: bool,
    /// Node indices with a segment, ascending.
    pub nodes: Vec<u32>,
}

impl RunSegments {
    /// Every segment's POSIX shm name.
    pub fn segment_names(&self) -> Vec<String> {
        let control = self.control.then(|| self.run.control_segment_name());
        control
            .into_iter()
            .chain(
                self.nodes
                    .iter()
                    .map(|&node| self.run.node_segment_name(node)),
            )
            .collect()
    }
}

fn scan(dir: &str) -> Result<Vec<SegmentFile>, std::io::Error> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if let Some(segment) = entry.file_name().to_str().and_then(parse_segment_file) {
            found.push(segment);
        }
    }
    Ok(found)
}

/// Every run with at least one segment in `/dev/shm`, ordered by run id. Files whose names
/// merely resemble ours are skipped.
pub fn list_runs() -> Result<Vec<RunSegments>, ListError> {
    let found = scan(SHM_DIR).map_err(|source| ListError::ReadDir {
        dir: SHM_DIR.to_string(),
        source,
    })?;
    let mut runs: BTreeMap<RunId, RunSegments> = BTreeMap::new();
    for segment in found {
        let run = match segment {
            SegmentFile::Control(run) | SegmentFile::Node(run, _) => run,
        };
        let entry = runs.entry(run).or_insert_with(|| RunSegments {
            run,
            control: false,
            nodes: Vec::new(),
        });
        match segment {
            SegmentFile::Control(_) => entry.control = true,
            SegmentFile::Node(_, node) => entry.nodes.push(node),
        }
    }
    let mut runs: Vec<RunSegments> = runs.into_values().collect();
    for run in &mut runs {
        run.nodes.sort_unstable();
    }
    Ok(runs)
}

/// Removes every segment of `run` found in `/dev/shm`; returns how many names were removed.
/// Processes that still map them keep their memory until they unmap.
pub fn unlink_run(run: RunId) -> Result<usize, UnlinkError> {
    let found = scan(SHM_DIR).map_err(|source| UnlinkError::List {
        dir: SHM_DIR.to_string(),
        source,
    })?;
    let mut removed = 0;
    for segment in found {
        let name = match segment {
            SegmentFile::Control(found) if found == run => run.control_segment_name(),
            SegmentFile::Node(found, node) if found == run => run.node_segment_name(node),
            _ => continue,
        };
        unlink_name(&name).map_err(|errno| UnlinkError::Unlink {
            segment: name,
            errno,
        })?;
        removed += 1;
    }
    Ok(removed)
}

/// Removes node segment `node` of `run` if it exists (its memory is freed once no process maps
/// it).
pub fn unlink_node_segment(run: RunId, node: u32) -> Result<(), UnlinkError> {
    let name = run.node_segment_name(node);
    unlink_name(&name).map_err(|errno| UnlinkError::Unlink {
        segment: name,
        errno,
    })
}

/// Whether a process with this pid exists (`kill(pid, 0)`; EPERM means it exists but belongs
/// to someone else). Pids read from a segment are untrusted: 0 and values that are not
/// positive `pid_t`s would address process groups, so they count as not alive. A zombie
/// (exited, not yet reaped: a killed coordinator's workers until init collects them) counts
/// as dead: it maps nothing and writes nothing. A recycled pid makes a dead process look
/// alive; pids from another pid namespace are meaningless here.
pub fn process_alive(pid: u32) -> bool {
    let Ok(raw) = i32::try_from(pid) else {
        return false;
    };
    if raw <= 0 {
        return false;
    }
    match kill(Pid::from_raw(raw), None) {
        Ok(()) | Err(Errno::EPERM) => !is_zombie(pid),
        Err(_) => false,
    }
}

/// Whether /proc says `pid` is a zombie (false where /proc cannot tell).
fn is_zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        // The state follows the parenthesised command name, which may itself hold ") ".
        stat.rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z'))
    })
}

/// The verdict of [`run_liveness`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// Some segment's owner process exists.
    Alive,
    /// Every segment was readable and none of their owners exists: safe to unlink.
    Dead,
    /// No owner found alive, but some segment could not be read (not ready, corrupt, foreign
    /// version), so its owner is unknown. Left to the user (e.g. `inspect --gc --force`).
    Undetermined,
}

/// One segment's owner, as found by [`run_liveness`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentOwner {
    pub segment: String,
    pub pid: u32,
    pub alive: bool,
}

/// What `imphoton inspect --gc` needs to decide whether a run's segments can go.
#[derive(Debug)]
pub struct RunLiveness {
    pub run: RunId,
    pub verdict: Liveness,
    pub owners: Vec<SegmentOwner>,
    /// Segments whose owner could not be read, with the reason.
    pub unreadable: Vec<AttachError>,
}

/// Reads the owner pid (coordinator or worker) of each of the run's segments and checks
/// whether it still runs. A run is `Dead` only when every segment was readable and every owner
/// is gone; snapshots of a dead run can still be merged before it is unlinked.
pub fn run_liveness(segments: &RunSegments) -> RunLiveness {
    let mut owners = Vec::new();
    let mut unreadable = Vec::new();
    let mut record = |segment: String, pid: u32| {
        owners.push(SegmentOwner {
            segment,
            pid,
            alive: process_alive(pid),
        })
    };
    if segments.control {
        match ControlView::attach(segments.run) {
            Ok(view) => record(view.name().to_string(), view.coordinator_pid()),
            Err(error) => unreadable.push(error),
        }
    }
    for &node in &segments.nodes {
        match NodeView::attach(segments.run, node) {
            Ok(view) => record(view.name().to_string(), view.worker_pid()),
            Err(error) => unreadable.push(error),
        }
    }
    let verdict = if owners.iter().any(|owner| owner.alive) {
        Liveness::Alive
    } else if unreadable.is_empty() {
        Liveness::Dead
    } else {
        Liveness::Undetermined
    };
    RunLiveness {
        run: segments.run,
        verdict,
        owners,
        unreadable,
    }
}

#[cfg(test)]
mod tests {
    use super::super::layout::Prefix;
    use super::super::node::{NodeLayout, NodeSegment};
    use super::super::test_support::{RawSegment, RunGuard};
    use super::super::{ControlSegment, layout::CPU_BITMAP_WORDS};
    use super::*;
    use std::mem::offset_of;

    fn small_layout() -> NodeLayout {
        NodeLayout {
            width: 4,
            height: 2,
            values_per_pixel: 3,
            cpus: [0; CPU_BITMAP_WORDS],
            groups: 1,
            threads_per_group: 1,
        }
    }

    /// A pid that existed a moment ago and has been reaped, so nothing (barring reuse) has it.
    fn reaped_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn own_process_is_alive_and_reaped_child_or_bogus_pids_are_not() {
        assert!(process_alive(std::process::id()));
        assert!(!process_alive(reaped_pid()));
        assert!(!process_alive(0));
        assert!(!process_alive(u32::MAX));
        assert!(!process_alive(i32::MAX as u32 + 1));
    }

    #[test]
    fn list_runs_finds_created_segments_and_unlink_run_removes_them() {
        let guard = RunGuard::new();
        let _control = ControlSegment::create(guard.run, 2, b"job").unwrap();
        let _node0 = NodeSegment::create(guard.run, 0, small_layout()).unwrap();
        let _node1 = NodeSegment::create(guard.run, 1, small_layout()).unwrap();
        let listed = list_runs().unwrap();
        let ours = listed.iter().find(|r| r.run == guard.run).unwrap();
        assert_eq!(
            ours,
            &RunSegments {
                run: guard.run,
                control: true,
                nodes: vec![0, 1]
            }
        );
        assert_eq!(ours.segment_names().len(), 3);
        assert_eq!(unlink_run(guard.run).unwrap(), 3);
        assert!(!list_runs().unwrap().iter().any(|r| r.run == guard.run));
        assert_eq!(unlink_run(guard.run).unwrap(), 0);
    }

    #[test]
    fn run_with_live_owner_is_alive() {
        let guard = RunGuard::new();
        let _control = ControlSegment::create(guard.run, 1, b"").unwrap();
        let _node = NodeSegment::create(guard.run, 0, small_layout()).unwrap();
        let run = list_runs()
            .unwrap()
            .into_iter()
            .find(|r| r.run == guard.run)
            .unwrap();
        let liveness = run_liveness(&run);
        assert_eq!(liveness.verdict, Liveness::Alive);
        assert_eq!(liveness.owners.len(), 2);
    }

    #[test]
    fn run_whose_owners_are_gone_is_dead_and_unreadable_one_is_undetermined() {
        let guard = RunGuard::new();
        let dead = reaped_pid();
        let _control = ControlSegment::create(guard.run, 1, b"").unwrap();
        let _node = NodeSegment::create(guard.run, 0, small_layout()).unwrap();
        for name in [
            guard.run.control_segment_name(),
            guard.run.node_segment_name(0),
        ] {
            RawSegment::open(&name).write_u32(offset_of!(Prefix, owner_pid), dead);
        }
        let segments = RunSegments {
            run: guard.run,
            control: true,
            nodes: vec![0],
        };
        assert_eq!(run_liveness(&segments).verdict, Liveness::Dead);

        RawSegment::open(&guard.run.node_segment_name(0)).write_u64(offset_of!(Prefix, magic), 7);
        let liveness = run_liveness(&segments);
        assert_eq!(liveness.verdict, Liveness::Undetermined);
        assert_eq!(liveness.unreadable.len(), 1);
    }
}
