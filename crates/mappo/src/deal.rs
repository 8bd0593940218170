//! Fixed chunks of work dealt over threads, their results back in chunk order: how the
//! rollout's forward, the old values and each minibatch's gradients use several cores with the
//! bits of one (`mappo.threads`). The chunks are cut by the caller, never by the thread count,
//! and each is computed alone; so any thread count gives every chunk's result bit for bit, and
//! the caller combines them in chunk order as one thread would.

use crate::error::{Error, Result};

/// The thread count `mappo.threads` asks for: `0` is one per core.
pub(crate) fn thread_count(threads: usize) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// `f` of every chunk, in chunk order, on up to `threads` threads (this one when 1). Dealt
/// round-robin, thread `t` taking chunks `t`, `t + T`, ...: the threads' shares differ by at
/// most one chunk. (Contiguous runs gave 7 against 5.5 of the MAPPO preset's 12.5 minibatch
/// chunks on 2 threads.) A chunk's error, or a panicking thread's, is the result.
pub(crate) fn deal<C: Sync, T: Send>(
    threads: usize,
    chunks: &[C],
    f: impl Fn(&C) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    let threads = threads.min(chunks.len()).max(1);
    if threads == 1 {
        return chunks.iter().map(f).collect();
    }
    let f = &f;
    let share = |t: usize| -> Result<Vec<T>> { chunks.iter().skip(t).step_by(threads).map(f).collect() };
    // This thread computes share 0 while the others run theirs.
    let dealt: Vec<Result<Vec<T>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads).map(|t| scope.spawn(move || share(t))).collect();
        let first = share(0);
        std::iter::once(first)
            .chain(
                handles
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|_| Err(Error::Thread("a worker thread panicked")))),
            )
            .collect()
    });
    let mut shares = Vec::with_capacity(threads);
    for share in dealt {
        shares.push(share?.into_iter());
    }
    // Chunk `c` is the `c / T`-th result of thread `c % T`.
    (0..chunks.len())
        .map(|c| shares[c % threads].next().ok_or(Error::Thread("a worker thread returned too few results")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_thread_count_gives_the_results_in_chunk_order() {
        let chunks: Vec<u64> = (0..13).collect();
        let one = deal(1, &chunks, |&c| Ok(c * c)).unwrap();
        assert_eq!(one, chunks.iter().map(|c| c * c).collect::<Vec<_>>());
        for threads in [2, 3, 4, 13, 64] {
            assert_eq!(deal(threads, &chunks, |&c| Ok(c * c)).unwrap(), one, "{threads} threads");
        }
        assert!(deal(3, &[] as &[u64], |&c| Ok(c)).unwrap().is_empty());
    }

    #[test]
    fn a_chunks_error_is_the_result() {
        let chunks: Vec<u64> = (0..8).collect();
        let f =
            |&c: &u64| if c == 5 || c == 6 { Err(Error::Thread(if c == 5 { "five" } else { "six" })) } else { Ok(c) };
        for threads in [1, 2, 3] {
            match deal(threads, &chunks, f) {
                Err(Error::Thread(m)) => assert!(m == "five" || m == "six", "{m}"),
                other => panic!("{threads} threads: {:?}", other.map(|v| v.len())),
            }
        }
    }

    #[test]
    fn a_panicking_chunk_is_an_error() {
        let chunks: Vec<u64> = (0..4).collect();
        let r = deal(2, &chunks, |&c| if c == 3 { panic!("chunk 3") } else { Ok(c) });
        assert!(matches!(r, Err(Error::Thread(_))));
    }
}
