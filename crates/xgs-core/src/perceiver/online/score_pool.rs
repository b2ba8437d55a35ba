//! The end-of-run scores on worker threads: the caller renders view after view on the GPU
//! while the workers score (PSNR, SSIM) and encode the views before, so the outputs phase
//! costs about the larger of the two instead of their sum.

use crate::{Error, Result};
use std::sync::{Mutex, PoisonError, mpsc};

/// Jobs waiting per worker: enough to keep every worker busy while the producer renders,
/// few enough that the images they hold stay bounded (a 640×480 job holds a few MB).
const QUEUED_PER_WORKER: usize = 2;

/// Runs `produce` on the calling thread; every job it passes to its `send` runs `work` on
/// one of the workers (one per core). Returns the results in the order the jobs were sent,
/// or the first error: `produce`'s own, else the earliest job's.
pub fn pipelined<J: Send, R: Send>(
    produce: impl FnOnce(&mut dyn FnMut(J) -> Result<()>) -> Result<()>,
    work: impl Fn(J) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    pipelined_on(workers, produce, work)
}

/// [`pipelined`] on `workers` threads (at least one).
pub fn pipelined_on<J: Send, R: Send>(
    workers: usize,
    produce: impl FnOnce(&mut dyn FnMut(J) -> Result<()>) -> Result<()>,
    work: impl Fn(J) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let workers = workers.max(1);
    let (tx, rx) = mpsc::sync_channel::<(usize, J)>(QUEUED_PER_WORKER * workers);
    let rx = Mutex::new(rx);
    let done = Mutex::new(Vec::new());
    let produced = std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    // A worker holds the lock only while it waits for the next job.
                    let next = rx.lock().unwrap_or_else(PoisonError::into_inner).recv();
                    let Ok((i, job)) = next else { break };
                    let r = work(job);
                    done.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .push((i, r));
                }
            });
        }
        let mut sent = 0usize;
        let produced = produce(&mut |job| {
            tx.send((sent, job))
                .map_err(|_| Error::Invariant("the scoring workers stopped".into()))?;
            sent += 1;
            Ok(())
        });
        // Closing the channel ends the workers once the queue is drained.
        drop(tx);
        produced
    });
    produced?;
    let mut done = done.into_inner().unwrap_or_else(PoisonError::into_inner);
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_the_order_sent_on_any_number_of_workers() {
        for workers in [1, 2, 7] {
            let got = pipelined_on(
                workers,
                |send| (0..50u64).try_for_each(&mut *send),
                |i| {
                    // Later jobs finish first: the order must not follow completion.
                    std::thread::sleep(std::time::Duration::from_micros(50 - i));
                    Ok(i * i)
                },
            )
            .unwrap();
            assert_eq!(got, (0..50u64).map(|i| i * i).collect::<Vec<_>>());
        }
    }

    #[test]
    fn the_first_error_wins_and_every_worker_stops() {
        let got = pipelined_on(
            3,
            |send| (0..20u32).try_for_each(&mut *send),
            |i| {
                if i == 4 || i == 9 {
                    Err(Error::Config(format!("job {i}")))
                } else {
                    Ok(i)
                }
            },
        );
        assert!(matches!(got, Err(Error::Config(m)) if m == "job 4"));
        let got = pipelined_on(
            2,
            |send| {
                send(1u32)?;
                Err(Error::Config("producer".into()))
            },
            Ok,
        );
        assert!(matches!(got, Err(Error::Config(m)) if m == "producer"));
        let none: Vec<u32> = pipelined_on(2, |_| Ok(()), Ok).unwrap();
        assert!(none.is_empty());
    }
}
