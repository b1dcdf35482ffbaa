//! Data-parallel passes over large flat arrays outside a render (the coordinator's merge of
//! node snapshots): a contiguous run of elements per core.

/// Fewest elements one thread takes: below this, starting a thread costs more than it saves.
pub const MIN_CHUNK: usize = 1 << 18;

/// `f` over matching chunks of `out` and `input` (their common length), a contiguous run per
/// core, the first on the calling thread. Returns how many elements it covered.
pub fn over_chunks<T: Send, U: Sync>(
    out: &mut [T],
    input: &[U],
    f: impl Fn(&mut [T], &[U]) + Sync,
) -> usize {
    let n = out.len().min(input.len());
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let chunk = n.div_ceil(threads).max(MIN_CHUNK);
    let f = &f;
    std::thread::scope(|scope| {
        let mut pieces = out[..n].chunks_mut(chunk).zip(input[..n].chunks(chunk));
        let first = pieces.next();
        for (o, i) in pieces {
            scope.spawn(move || f(o, i));
        }
        if let Some((o, i)) = first {
            f(o, i);
        }
    });
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_element_is_visited_once_whatever_the_length() {
        for n in [
            0,
            1,
            MIN_CHUNK - 1,
            MIN_CHUNK,
            2 * MIN_CHUNK + 1,
            5 * MIN_CHUNK + 3,
        ] {
            let input: Vec<u32> = (0..n as u32).collect();
            let mut out = vec![0u64; n + 7];
            let covered = over_chunks(&mut out, &input, |o, i| {
                for (o, &i) in o.iter_mut().zip(i) {
                    *o += i as u64 + 1;
                }
            });
            assert_eq!(covered, n);
            assert!(out[..n].iter().enumerate().all(|(k, &v)| v == k as u64 + 1));
            assert!(out[n..].iter().all(|&v| v == 0));
        }
    }
}
