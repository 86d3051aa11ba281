//! Evaluates a list of independent, similarly costly jobs (gait executions,
//! maze episodes) on several threads and returns the results in the list's
//! order, so what a run computes never depends on how many threads ran it.
//!
//! The work queue is the list itself with an atomic cursor: each worker takes
//! the next job when it finishes one, so no thread idles while another holds
//! a backlog, without the locking of a shared channel (crossbeam's queues
//! add nothing for a list known in advance). Each worker owns a state built
//! once (a learner, a scratch buffer), so jobs need not allocate it.
//!
//! It knows nothing of what the jobs are.

use std::sync::atomic::{AtomicUsize, Ordering};

/// The default thread count of every command that runs jobs: all the cores
/// this process may use (1 if that cannot be told). Results never depend on
/// it ([`map_ordered`]).
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}

/// `job(state, index, item)` for every item of `items`, on at most `threads`
/// threads (at least one), each with its own `state` from `init`. Returns
/// the results in the order of `items`, or an error once every worker has
/// stopped: the earliest in item order of the failed jobs (a failure stops
/// the workers at their next job, so later jobs may not run), or `init`'s.
///
/// # Panics
///
/// If a job panics, the panic is resumed on the caller's thread.
pub fn map_ordered<T, S, R, E>(
    items: &[T],
    threads: usize,
    init: impl Fn() -> Result<S, E> + Sync,
    job: impl Fn(&mut S, usize, &T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E>
where
    T: Sync,
    R: Send,
    E: Send,
{
    let next = AtomicUsize::new(0);
    // A job that failed stops the others at their next job.
    let failed = std::sync::atomic::AtomicBool::new(false);
    let worker = || -> Result<Vec<(usize, R)>, (usize, E)> {
        let mut state = init().map_err(|e| (0, e))?;
        let mut done = Vec::new();
        while !failed.load(Ordering::Relaxed) {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { break };
            match job(&mut state, i, item) {
                Ok(r) => done.push((i, r)),
                Err(e) => {
                    failed.store(true, Ordering::Relaxed);
                    return Err((i, e));
                }
            }
        }
        Ok(done)
    };
    let threads = threads.clamp(1, items.len().max(1));
    let outcomes: Vec<_> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
        workers
            .into_iter()
            .map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    let mut results = Vec::with_capacity(items.len());
    let mut first_error: Option<(usize, E)> = None;
    for outcome in outcomes {
        match outcome {
            Ok(done) => results.extend(done),
            Err((i, e)) => {
                if first_error.as_ref().is_none_or(|(j, _)| i < *j) {
                    first_error = Some((i, e));
                }
            }
        }
    }
    if let Some((_, e)) = first_error {
        return Err(e);
    }
    results.sort_unstable_by_key(|(i, _)| *i);
    Ok(results.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_input_order_on_any_thread_count() {
        let items: Vec<u64> = (0..200).collect();
        let expected: Vec<u64> = items.iter().map(|x| x * x + 1).collect();
        for threads in [0, 1, 2, 3, 8, 500] {
            let got = map_ordered(
                &items,
                threads,
                || Ok::<_, ()>(0u64),
                |calls, i, x| {
                    *calls += 1;
                    assert_eq!(items[i], *x);
                    Ok(x * x + 1)
                },
            )
            .unwrap();
            assert_eq!(got, expected, "{threads} threads");
        }
        let empty: Vec<u64> = Vec::new();
        assert!(
            map_ordered(&empty, 4, || Ok::<_, ()>(()), |_, _, x| Ok(*x))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn the_first_error_by_item_order_is_returned() {
        let items: Vec<u32> = (0..100).collect();
        for threads in [1, 4] {
            let err = map_ordered(
                &items,
                threads,
                || Ok(()),
                |_, _, &x| if x % 10 == 7 { Err(x) } else { Ok(x) },
            )
            .unwrap_err();
            // Workers stop once one fails, so a later failure may be the only
            // one seen; never one before the first.
            assert!(err % 10 == 7, "{err}");
            if threads == 1 {
                assert_eq!(err, 7);
            }
        }
        let init_fails = map_ordered(&items, 2, || Err::<(), _>("no state"), |_, _, &x| Ok(x));
        assert_eq!(init_fails.unwrap_err(), "no state");
    }
}
