//! A worker thread that runs an iterator a few items ahead of its consumer, through a bounded
//! channel, so decoding the next frames overlaps with work on the current one while at most
//! `depth` decoded frames are in memory. Every reader streams through this.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::Result;
use crate::camera::Intrinsics;
use crate::io::{Frame, Layout, Sequence};

/// Default number of items decoded ahead.
pub const DEFAULT_DEPTH: usize = 3;

/// An iterator whose items are produced on a worker thread.
pub struct Prefetch<T> {
    rx: Option<Receiver<T>>,
    worker: Option<JoinHandle<()>>,
}

impl<T: Send + 'static> Prefetch<T> {
    /// Starts `iter` on a worker thread, at most `depth` items (≥ 1) ahead. A panic in the
    /// iterator is turned into one last item by `on_panic` (given the panic message), so the
    /// consumer sees an error instead of a silently short stream.
    pub fn spawn<I, P>(iter: I, depth: usize, on_panic: P) -> Self
    where
        I: Iterator<Item = T> + Send + 'static,
        P: FnOnce(String) -> T + Send + 'static,
    {
        // A rendezvous channel (0) would give no look-ahead; the worker also holds one item
        // while blocked in `send`, so depth − 1 slots make `depth` items ahead in all.
        let (tx, rx) = sync_channel(depth.max(1) - 1);
        let worker = std::thread::Builder::new()
            .name("xgs-prefetch".into())
            .spawn(move || run(iter, tx, on_panic))
            .ok();
        Prefetch {
            rx: Some(rx),
            worker,
        }
    }
}

fn run<T, I: Iterator<Item = T>, P: FnOnce(String) -> T>(
    mut iter: I,
    tx: SyncSender<T>,
    on_panic: P,
) {
    loop {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| iter.next())) {
            Ok(Some(item)) => {
                // The consumer hung up: stop decoding.
                if tx.send(item).is_err() {
                    return;
                }
            }
            Ok(None) => return,
            Err(payload) => {
                let msg = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                let _ = tx.send(on_panic(msg));
                return;
            }
        }
    }
}

impl<T> Iterator for Prefetch<T> {
    type Item = T;
    fn next(&mut self) -> Option<T> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl<T> Drop for Prefetch<T> {
    fn drop(&mut self) {
        // Close the channel first so a worker blocked in `send` wakes up and exits.
        self.rx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// A [`Sequence`] streaming frames from a prefetch worker; what every reader returns.
pub struct Streamed {
    frames: Prefetch<Result<Frame>>,
    intrinsics: Intrinsics,
    layout: Layout,
    len: usize,
}

impl Streamed {
    pub fn new(
        frames: Prefetch<Result<Frame>>,
        intrinsics: Intrinsics,
        layout: Layout,
        len: usize,
    ) -> Self {
        Streamed {
            frames,
            intrinsics,
            layout,
            len,
        }
    }
}

impl Iterator for Streamed {
    type Item = Result<Frame>;
    fn next(&mut self) -> Option<Result<Frame>> {
        self.frames.next()
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        (0, Some(self.len))
    }
}

impl Sequence for Streamed {
    fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }
    fn layout(&self) -> Layout {
        self.layout
    }
    fn len_hint(&self) -> Option<usize> {
        Some(self.len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn yields_all_in_order_and_stays_bounded() {
        let produced = Arc::new(AtomicUsize::new(0));
        let p2 = produced.clone();
        let it = (0..100).inspect(move |_| {
            p2.fetch_add(1, Ordering::SeqCst);
        });
        let mut pf = Prefetch::spawn(it, 3, |_| -1);
        assert_eq!(pf.next(), Some(0));
        // Wait (generously: the CI box is loaded) for the worker to fill its look-ahead, then
        // check it stops there: item 0 consumed, 1 and 2 queued, 3 held in a blocked send.
        let t0 = std::time::Instant::now();
        while produced.load(Ordering::SeqCst) < 4 && t0.elapsed().as_secs() < 10 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
        assert_eq!(produced.load(Ordering::SeqCst), 4, "look-ahead is not 3");
        let rest: Vec<i32> = pf.collect();
        assert_eq!(rest, (1..100).collect::<Vec<_>>());
    }

    #[test]
    fn early_drop_stops_the_worker() {
        let produced = Arc::new(AtomicUsize::new(0));
        let p2 = produced.clone();
        let it = (0..1_000_000).inspect(move |_| {
            p2.fetch_add(1, Ordering::SeqCst);
        });
        let mut pf = Prefetch::spawn(it, 2, |_| -1);
        assert_eq!(pf.next(), Some(0));
        drop(pf);
        let n = produced.load(Ordering::SeqCst);
        std::thread::sleep(std::time::Duration::from_millis(50));
        assert_eq!(
            produced.load(Ordering::SeqCst),
            n,
            "worker kept running after drop"
        );
        assert!(n < 10);
    }

    #[test]
    fn panic_becomes_last_item() {
        let it = (0..5).map(|i| if i == 2 { panic!("boom at {i}") } else { i });
        let got: Vec<i32> =
            Prefetch::spawn(it, 3, |msg| if msg.contains("boom at 2") { -7 } else { -1 }).collect();
        assert_eq!(got, vec![0, 1, -7]);
    }
}
