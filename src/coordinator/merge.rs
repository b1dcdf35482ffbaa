//! Reading workers' snapshots out of their node segments and merging them by sample weight
//! (films add: every estimate is independent of every other process's).

use crate::accuracy::RareEvents;
use crate::film::{FilmData, VALUES_PER_PIXEL};
use crate::runtime::over_chunks;
use crate::shm::{NodeView, ReadError, SnapshotMeta};
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

fn bits_to_f64(out: &mut [f64], words: &[AtomicU32]) {
    for (o, w) in out.iter_mut().zip(words) {
        *o = f32::from_bits(w.load(Relaxed)) as f64;
    }
}

fn bits_to_f32(out: &mut [f32], words: &[AtomicU32]) {
    for (o, w) in out.iter_mut().zip(words) {
        *o = f32::from_bits(w.load(Relaxed));
    }
}

fn add_f32(acc: &mut [f64], values: &[f32]) {
    for (a, &v) in acc.iter_mut().zip(values) {
        *a += v as f64;
    }
}

/// The latest snapshot of each node segment folded into one film, with their metadata.
#[derive(Clone, Debug)]
pub struct Merged {
    pub film: FilmData,
    /// (segment index, metadata of the snapshot merged), for every segment that had one.
    pub parts: Vec<(u32, SnapshotMeta)>,
}

impl Merged {
    pub fn phases(&self) -> u64 {
        self.parts.iter().map(|(_, m)| m.phases).sum()
    }

    pub fn rays(&self) -> u64 {
        self.parts.iter().map(|(_, m)| m.rays).sum()
    }

    /// Whether this run's workers contributed anything (beyond a resumed checkpoint's base).
    pub fn has_this_run(&self) -> bool {
        self.parts.iter().any(|(s, _)| *s != BASE_PART)
    }

    /// Whether this run's estimates can hold rare events, as its workers' effects analyses say:
    /// absent only where every worker of this run reported smooth light (a resumed
    /// checkpoint's base part was rendered with the same settings and is not asked).
    pub fn rare_events(&self) -> RareEvents {
        let mut this_run = self
            .parts
            .iter()
            .filter(|(s, _)| *s != BASE_PART)
            .peekable();
        if this_run.peek().is_some() && this_run.all(|(_, m)| m.smooth_light()) {
            RareEvents::Absent
        } else {
            RareEvents::Possible
        }
    }

    /// Phases and rays of this run alone (without a resumed checkpoint's base part).
    pub fn this_run(&self) -> (u64, u64) {
        self.parts
            .iter()
            .filter(|(s, _)| *s != BASE_PART)
            .fold((0, 0), |(p, r), (_, m)| (p + m.phases, r + m.rays))
    }
}

/// Reusable state for merging: the merged film and a staging buffer survive between merges,
/// so a merge allocates nothing once warm.
#[derive(Default)]
pub struct Merger {
    staging: Vec<f32>,
    merged: Option<Merged>,
    /// Earlier work (a resumed checkpoint) added to every merge.
    base: Option<(FilmData, SnapshotMeta)>,
}

/// Segment index under which a merge lists the base film's part.
pub const BASE_PART: u32 = u32::MAX;

impl Merger {
    /// A merger that adds `film` (with the work `meta` describes) to every merge.
    pub fn with_base(film: FilmData, meta: SnapshotMeta) -> Self {
        Self {
            base: Some((film, meta)),
            ..Self::default()
        }
    }

    /// Merges the latest snapshot of every view whose size matches `width × height`: the
    /// first is converted straight into the film, the others staged and added. Segments
    /// without a snapshot yet are skipped; other read errors are returned beside.
    pub fn merge(
        &mut self,
        width: u32,
        height: u32,
        views: &[(u32, &NodeView)],
    ) -> (&Merged, Vec<(u32, ReadError)>) {
        let mut film = match self.merged.take() {
            Some(m) if (m.film.width, m.film.height) == (width, height) => m.film,
            _ => FilmData::new(width, height),
        };
        let mut parts = Vec::new();
        let mut errors = Vec::new();
        for &(segment, view) in views {
            if (view.width(), view.height(), view.values_per_pixel())
                != (width, height, VALUES_PER_PIXEL as u32)
            {
                continue;
            }
            // Sizes match, so the film and the staging buffer hold a snapshot's values.
            let read = if parts.is_empty() {
                view.read_snapshot_by(|words| over_chunks(&mut film.values, words, bits_to_f64))
            } else {
                self.staging.resize(film.values.len(), 0.0);
                let staging = &mut self.staging;
                view.read_snapshot_by(|words| over_chunks(staging, words, bits_to_f32))
                    .inspect(|_| {
                        over_chunks(&mut film.values, &self.staging, add_f32);
                    })
            };
            match read {
                Ok(meta) => parts.push((segment, meta)),
                Err(ReadError::NoSnapshot { .. }) => {}
                Err(e) => errors.push((segment, e)),
            }
        }
        if parts.is_empty() {
            film.values.fill(0.0);
        }
        if let Some((base, meta)) = &self.base
            && base.values.len() == film.values.len()
        {
            for (acc, &v) in film.values.iter_mut().zip(&base.values) {
                *acc += v;
            }
            parts.push((BASE_PART, *meta));
        }
        let merged = self.merged.insert(Merged { film, parts });
        (merged, errors)
    }

    /// The result of the last merge, if any.
    pub fn latest(&self) -> Option<&Merged> {
        self.merged.as_ref()
    }

    /// Takes the result of the last merge out.
    pub fn into_latest(self) -> Option<Merged> {
        self.merged
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shm::{CPU_BITMAP_WORDS, NodeLayout, NodeSegment, RunId, unlink_run};

    /// Unlinks the run's segments however the test ends.
    struct Cleanup(RunId);

    impl Drop for Cleanup {
        fn drop(&mut self) {
            let _ = unlink_run(self.0);
        }
    }

    #[test]
    fn snapshots_larger_than_a_thread_share_merge_to_the_exact_sum_of_every_node() {
        // 301 × 203 pixels: a chunk per core on two or more cores; on three or four the
        // chunks are the shortest allowed and the last one shorter still.
        let (width, height) = (301u32, 203u32);
        let values = width as usize * height as usize * VALUES_PER_PIXEL;
        assert!(
            values > 2 * crate::runtime::MIN_CHUNK
                && values < 4 * crate::runtime::MIN_CHUNK
                && !values.is_multiple_of(crate::runtime::MIN_CHUNK)
        );
        let run = RunId::random().unwrap();
        let _cleanup = Cleanup(run);
        let layout = NodeLayout {
            width,
            height,
            values_per_pixel: VALUES_PER_PIXEL as u32,
            cpus: [0; CPU_BITMAP_WORDS],
            groups: 1,
            threads_per_group: 1,
        };
        let node_values = |node: u32| -> Vec<f32> {
            (0..values)
                .map(|i| ((i as u64 * 2_654_435_761 + node as u64 * 97) % 1_000_003) as f32 * 0.25)
                .collect()
        };
        let segments: Vec<NodeSegment> = (0..3)
            .map(|node| {
                let segment = NodeSegment::create(run, node, layout.clone()).unwrap();
                let meta = SnapshotMeta {
                    phases: 1 + node as u64,
                    ..SnapshotMeta::default()
                };
                segment.publish(&node_values(node), &meta).unwrap();
                segment
            })
            .collect();
        let views: Vec<NodeView> = (0..3).map(|n| NodeView::attach(run, n).unwrap()).collect();
        let listed: Vec<(u32, &NodeView)> = views.iter().zip(0..).map(|(v, n)| (n, v)).collect();
        let mut merger = Merger::default();
        // Twice: the second merge reuses the film and staging buffer of the first.
        for _ in 0..2 {
            let (merged, errors) = merger.merge(width, height, &listed);
            assert!(errors.is_empty());
            assert_eq!(merged.phases(), 1 + 2 + 3);
            let all: Vec<Vec<f32>> = (0..3).map(node_values).collect();
            for (i, &v) in merged.film.values.iter().enumerate() {
                let expected: f64 = all.iter().map(|a| a[i] as f64).sum();
                assert_eq!(v, expected, "value {i}");
            }
        }
        drop(segments);
    }
}
