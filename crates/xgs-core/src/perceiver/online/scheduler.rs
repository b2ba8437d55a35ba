//! Where mapping runs and when tracking may use its map. Inline, mapping runs each keyframe to
//! the end before the next frame; on a thread it shares the one wgpu device: keyframes go to
//! it over a channel, snapshots come back over another, and the frame loop picks up the newest
//! at the start of each frame — the map crosses threads as a GPU-side copy, never through the
//! host. Bounded lag: a frame is tracked only against a map that owes at most
//! `schedule.max_lag` iterations (the first keyframe: `initial_lag`), so tracking never drifts
//! further ahead of a map still being fitted; with `track_during_insertion` the map before a
//! keyframe serves while that keyframe is inserted.
//!
//! Every call that takes snapshots returns them in order: the frame loop moves the trajectory
//! with each one's bundle-adjusted window.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;

use crate::io::frame::SemanticInput;
use crate::perceiver::config::ScheduleConfig;
use crate::perceiver::mapping::mapper::{Mapper, StoredKeyframe};
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::{Error, Result};

/// Mapping iterations between intermediate snapshots (each is a GPU copy of the map).
const PUBLISH_EVERY: u32 = 20;

/// Mapping iterations the thread runs between looks at its messages: each is still its own
/// submission (a tracking submission queues behind one at most), but the loss, overflow and
/// timer readbacks come once per chunk, not once per iteration.
const CHUNK: u32 = 5;

enum Msg {
    Keyframe(Box<StoredKeyframe>),
    /// A keyframe's semantic input that came after the keyframe.
    Semantics(usize, Box<SemanticInput>),
    Finish,
}

/// What a mapping-thread snapshot reflects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// The keyframe is pruned, inserted and in the window; its optimisation is owed.
    Inserted,
    /// Part of the optimisation is done.
    Progress,
    /// Every owed iteration is done and the mapper is idle: a consistent state to checkpoint.
    Settled,
}

/// A snapshot from the mapping thread, for the `seq`-th keyframe sent (1-based).
struct Update {
    seq: u64,
    stage: Stage,
    /// Iterations the keyframe still owed when the snapshot was taken.
    owed: u32,
    snapshot: Arc<MapSnapshot>,
}

enum Mapping {
    Inline(Box<Mapper>),
    Thread {
        to: Sender<Msg>,
        from: Receiver<Result<Update>>,
        join: JoinHandle<Mapper>,
    },
}

/// Snapshots taken by one call, oldest first.
pub type Taken = Vec<Arc<MapSnapshot>>;

/// The mapper, where it runs, and what tracking knows of its progress.
pub struct Scheduler {
    mapping: Mapping,
    map: Option<Arc<MapSnapshot>>,
    schedule: ScheduleConfig,
    /// A keyframe was sent whose insertion no snapshot reflects yet.
    pending: bool,
    /// Keyframes sent to mapping, and the newest the mapping thread reported settled.
    sent: u64,
    settled: u64,
    /// Iterations the newest keyframe owed at the newest snapshot of it: the map's lag, which
    /// `schedule.max_lag` bounds.
    owed: u32,
}

impl Scheduler {
    /// Runs `mapper` on its own thread with `parallel`, else inline; `map` is the snapshot
    /// tracking starts from (a resumed run's).
    pub fn new(
        mapper: Mapper,
        parallel: bool,
        schedule: &ScheduleConfig,
        map: Option<Arc<MapSnapshot>>,
    ) -> Scheduler {
        let mapping = if parallel {
            spawn(mapper, schedule.max_lag)
        } else {
            Mapping::Inline(Box::new(mapper))
        };
        Scheduler {
            mapping,
            map,
            schedule: schedule.clone(),
            pending: false,
            sent: 0,
            settled: 0,
            owed: 0,
        }
    }

    /// The newest snapshot tracking uses (it may still be optimising).
    pub fn map(&self) -> Option<&Arc<MapSnapshot>> {
        self.map.as_ref()
    }

    /// The newest snapshot, if mapping has caught up with every keyframe.
    pub fn settled_map(&self) -> Option<&Arc<MapSnapshot>> {
        self.map.as_ref().filter(|_| self.settled == self.sent)
    }

    /// Whether a keyframe was sent whose insertion no snapshot reflects yet.
    pub fn pending(&self) -> bool {
        self.pending
    }

    /// Iterations the map tracking uses still owes (0 when settled or inline); meaningful
    /// after [`Scheduler::wait_until_ready`], when no insertion is pending.
    pub fn current_lag(&self) -> u32 {
        if self.settled == self.sent {
            0
        } else {
            self.owed
        }
    }

    /// Hands a keyframe to mapping (inline: maps it at once).
    pub fn send_keyframe(&mut self, kf: StoredKeyframe) -> Result<Taken> {
        match &mut self.mapping {
            Mapping::Inline(m) => {
                let snapshot = m.add_keyframe(kf)?;
                self.map = Some(snapshot.clone());
                Ok(vec![snapshot])
            }
            Mapping::Thread { to, .. } => {
                to.send(Msg::Keyframe(Box::new(kf)))
                    .map_err(|_| Error::Thread("mapping thread".into()))?;
                self.pending = true;
                self.sent += 1;
                Ok(Vec::new())
            }
        }
    }

    /// Hands a keyframe's late semantic input to mapping; a thread's failure with it comes
    /// back from a later call.
    pub fn add_semantics(&mut self, frame: usize, input: SemanticInput) -> Result<()> {
        match &mut self.mapping {
            Mapping::Inline(m) => m.add_semantics(frame, &input),
            Mapping::Thread { to, .. } => to
                .send(Msg::Semantics(frame, Box::new(input)))
                .map_err(|_| Error::Thread("mapping thread".into())),
        }
    }

    /// Takes every snapshot the mapping thread has published, without waiting.
    pub fn poll(&mut self) -> Result<Taken> {
        let mut taken = Vec::new();
        while let Mapping::Thread { from, .. } = &self.mapping {
            match from.try_recv() {
                Ok(u) => taken.push(self.take(u?)),
                Err(_) => break,
            }
        }
        Ok(taken)
    }

    /// Blocks until the newest snapshot may be tracked against (bounded lag).
    pub fn wait_until_ready(&mut self) -> Result<Taken> {
        self.wait_while(|s| !s.ready())
    }

    /// Blocks until mapping has spent every iteration it owes (the mapper is idle).
    pub fn settle(&mut self) -> Result<Taken> {
        self.wait_while(|s| s.settled != s.sent)
    }

    /// Stops the mapping thread and hands the mapper back; call [`Scheduler::settle`] first
    /// (snapshots that come while settling here are dropped).
    pub fn finish(mut self) -> Result<Mapper> {
        self.settle()?;
        let mapper = match self.mapping {
            Mapping::Inline(m) => *m,
            Mapping::Thread { to, join, .. } => {
                let _ = to.send(Msg::Finish);
                join.join()
                    .map_err(|_| Error::Thread("mapping thread (it panicked)".into()))?
            }
        };
        Ok(mapper)
    }

    fn wait_while(&mut self, busy: impl Fn(&Scheduler) -> bool) -> Result<Taken> {
        let mut taken = Vec::new();
        while busy(self) {
            let Mapping::Thread { from, .. } = &self.mapping else {
                break;
            };
            let u = from
                .recv()
                .map_err(|_| Error::Thread("mapping thread".into()))??;
            taken.push(self.take(u));
        }
        Ok(taken)
    }

    fn take(&mut self, u: Update) -> Arc<MapSnapshot> {
        self.map = Some(u.snapshot.clone());
        if u.seq == self.sent {
            self.pending = false;
            self.owed = u.owed;
            if u.stage == Stage::Settled {
                self.settled = u.seq;
            }
        }
        u.snapshot
    }

    /// Whether the newest snapshot may be tracked against (see [`may_track`]).
    fn ready(&self) -> bool {
        may_track(
            &Progress {
                sent: self.sent,
                settled: self.settled,
                pending: self.pending,
                owed: self.owed,
                has_map: self.map.is_some(),
            },
            &self.schedule,
        )
    }
}

/// What tracking knows of mapping when a frame comes.
struct Progress {
    /// Keyframes sent, and the newest reported settled.
    sent: u64,
    settled: u64,
    /// A keyframe was sent whose insertion no snapshot reflects yet.
    pending: bool,
    /// Iterations the newest keyframe owed at its newest snapshot.
    owed: u32,
    has_map: bool,
}

/// Whether a frame may be tracked against the newest snapshot: the newest keyframe owes at
/// most `max_lag` (the first keyframe: `initial_lag`), and its insertion is reflected, unless
/// `track_during_insertion` lets the map before it serve meanwhile (never for the first
/// keyframe: before it there is no map).
fn may_track(p: &Progress, schedule: &ScheduleConfig) -> bool {
    if p.sent == 0 {
        return true;
    }
    if !p.has_map {
        return false;
    }
    if p.pending {
        return p.sent > 1 && schedule.track_during_insertion;
    }
    let bound = if p.sent == 1 {
        schedule.initial_lag
    } else {
        schedule.max_lag
    };
    p.settled == p.sent || p.owed <= bound
}

/// The mapping thread: inserts each keyframe as it arrives and publishes a snapshot at once,
/// then spends the owed iterations one submission at a time, checking for the next keyframe
/// between them, publishing a snapshot every [`PUBLISH_EVERY`] iterations and a settled one
/// when the work is done. A new keyframe takes over the rest of the old one's work
/// ([`Mapper::begin_keyframe`]): the budget is the time until the next keyframe, not a count.
fn spawn(mut mapper: Mapper, max_lag: u32) -> Mapping {
    mapper.run_beside_tracking();
    let (to, rx) = channel::<Msg>();
    let (tx, from) = channel();
    let mut worker = Worker {
        mapper,
        max_lag,
        rx,
        tx,
        seq: 0,
        working: false,
        since_publish: 0,
    };
    let join = std::thread::Builder::new()
        .name("xgs-mapping".into())
        .spawn(move || {
            worker.run();
            worker.mapper
        })
        .expect("spawning a thread only fails when the OS is out of resources");
    Mapping::Thread { to, from, join }
}

/// The mapping thread's state.
struct Worker {
    mapper: Mapper,
    max_lag: u32,
    rx: Receiver<Msg>,
    tx: Sender<Result<Update>>,
    /// Keyframes received so far (the `seq` of their updates).
    seq: u64,
    /// The newest keyframe still owes iterations.
    working: bool,
    since_publish: u32,
}

/// What one turn of the mapping thread did.
enum Turn {
    /// Publish this.
    Publish(Result<Update>),
    /// Nothing to publish yet.
    Quiet,
    /// The Perceiver finished or went away.
    Stop,
}

impl Worker {
    fn run(&mut self) {
        loop {
            let turn = match self.next_message() {
                Err(()) | Ok(Some(Msg::Finish)) => Turn::Stop,
                // Only a failure answers (the tracking side polls it like a snapshot).
                Ok(Some(Msg::Semantics(frame, input))) => {
                    match self.mapper.add_semantics(frame, &input) {
                        Ok(()) => Turn::Quiet,
                        Err(e) => Turn::Publish(Err(e)),
                    }
                }
                Ok(Some(Msg::Keyframe(kf))) => Turn::Publish(self.begin(*kf)),
                Ok(None) => self.iterate(),
            };
            match turn {
                Turn::Stop => break,
                Turn::Quiet => {}
                Turn::Publish(update) => {
                    if self.tx.send(update).is_err() {
                        break;
                    }
                }
            }
        }
    }

    /// The next message: waits while idle, only looks while working. `Err` when the
    /// Perceiver is gone.
    fn next_message(&self) -> std::result::Result<Option<Msg>, ()> {
        if self.working {
            match self.rx.try_recv() {
                Ok(m) => Ok(Some(m)),
                Err(TryRecvError::Empty) => Ok(None),
                Err(TryRecvError::Disconnected) => Err(()),
            }
        } else {
            self.rx.recv().map(Some).map_err(|_| ())
        }
    }

    fn update(
        &self,
        stage: Stage,
        owed: u32,
        snapshot: Result<Arc<MapSnapshot>>,
    ) -> Result<Update> {
        snapshot.map(|snapshot| Update {
            seq: self.seq,
            stage,
            owed,
            snapshot,
        })
    }

    fn begin(&mut self, kf: StoredKeyframe) -> Result<Update> {
        self.seq += 1;
        self.since_publish = 0;
        let r = self.mapper.begin_keyframe(kf);
        self.working = r.is_ok();
        let owed = self.mapper.owed_iterations();
        self.update(Stage::Inserted, owed, r)
    }

    /// A chunk of owed iterations (ending where the lag bound is reached, so tracking waiting
    /// for it hears at once), and the snapshot it calls for.
    fn iterate(&mut self) -> Turn {
        let owed = self.mapper.owed_iterations();
        let n = if owed > self.max_lag {
            CHUNK.min(owed - self.max_lag)
        } else {
            CHUNK
        };
        match self.mapper.optimise_chunk(n) {
            Ok(0) => {
                self.working = false;
                // The geometry is settled: with a semantic phase still to run, tracking need
                // not wait for it (it never reads the logits).
                let semantic = self.mapper.semantic.as_ref().is_some_and(|s| s.active());
                if self.max_lag == 0 && semantic {
                    let early = self.update(Stage::Progress, 0, self.mapper.snapshot());
                    if self.tx.send(early).is_err() {
                        return Turn::Stop;
                    }
                }
                let settled = self.mapper.end_keyframe();
                Turn::Publish(self.update(Stage::Settled, 0, settled))
            }
            Ok(owed) => {
                self.since_publish += n;
                // Tracking may be waiting for the lag bound: publish as the mapper reaches
                // it, and every PUBLISH_EVERY iterations besides.
                if self.since_publish < PUBLISH_EVERY && owed != self.max_lag {
                    return Turn::Quiet;
                }
                self.since_publish = 0;
                Turn::Publish(self.update(Stage::Progress, owed, self.mapper.snapshot()))
            }
            Err(e) => {
                self.working = false;
                Turn::Publish(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(sent: u64, settled: u64, pending: bool, owed: u32) -> Progress {
        Progress {
            sent,
            settled,
            pending,
            owed,
            has_map: sent > 0 && !(sent == 1 && pending),
        }
    }

    #[test]
    fn settled_maps_wait_for_everything() {
        let s = ScheduleConfig::settled();
        assert!(may_track(&progress(0, 0, false, 0), &s));
        // The first keyframe: its insertion, then every initial iteration.
        assert!(!may_track(&progress(1, 0, true, 0), &s));
        assert!(!may_track(&progress(1, 0, false, 1), &s));
        assert!(may_track(&progress(1, 1, false, 0), &s));
        // A later keyframe: inserted and owing, then settled.
        assert!(!may_track(&progress(2, 1, true, 0), &s));
        assert!(!may_track(&progress(2, 1, false, 150), &s));
        assert!(may_track(&progress(2, 2, false, 0), &s));
    }

    #[test]
    fn each_bound_lets_its_own_keyframes_lag() {
        let s = ScheduleConfig {
            max_lag: 10,
            initial_lag: 1000,
            ..ScheduleConfig::settled()
        };
        assert!(may_track(&progress(1, 0, false, 1000), &s));
        assert!(!may_track(&progress(1, 0, false, 1001), &s));
        assert!(may_track(&progress(2, 1, false, 10), &s));
        assert!(!may_track(&progress(2, 1, false, 11), &s));
        // A pending insertion still waits without track_during_insertion.
        assert!(!may_track(&progress(2, 1, true, 0), &s));
    }

    #[test]
    fn the_map_before_an_insertion_serves_when_allowed() {
        let s = ScheduleConfig {
            track_during_insertion: true,
            ..ScheduleConfig::settled()
        };
        assert!(ScheduleConfig::default().track_during_insertion);
        assert!(may_track(&progress(3, 2, true, 0), &s));
        // Never before the first keyframe's map exists.
        assert!(!may_track(&progress(1, 0, true, 0), &s));
    }
}
