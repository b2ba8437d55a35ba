//! What a running [`super::run::run`] is doing, shared with whoever shows progress, and the
//! request to stop early (Ctrl-C): plain atomics, so a signal handler or a ticker thread can
//! touch them while the run goes on.

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

/// The phases of a run, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// Opening the sequence and the GPU, reading frames up to a checkpoint.
    Starting = 0,
    /// The first keyframe is being mapped from nothing (`mapping.initial_iterations`): no
    /// frame can be tracked before it is done.
    FirstKeyframe = 1,
    /// Tracking frames (mapping keyframes alongside).
    Tracking = 2,
    /// The end-of-run colour refinement (`color_refinement_iterations`).
    Refinement = 3,
    /// Evaluating keyframes and writing the map, renders and report.
    WritingOutputs = 4,
    /// The run is over.
    Done = 5,
}

impl Phase {
    /// The label progress output shows.
    pub fn label(self) -> &'static str {
        match self {
            Phase::Starting => "starting",
            Phase::FirstKeyframe => "first-keyframe mapping",
            Phase::Tracking => "tracking",
            Phase::Refinement => "refinement",
            Phase::WritingOutputs => "writing outputs",
            Phase::Done => "done",
        }
    }

    fn from_u8(v: u8) -> Phase {
        match v {
            0 => Phase::Starting,
            1 => Phase::FirstKeyframe,
            2 => Phase::Tracking,
            3 => Phase::Refinement,
            4 => Phase::WritingOutputs,
            _ => Phase::Done,
        }
    }
}

/// Shared between the run and its observers.
#[derive(Debug, Default)]
pub struct RunStatus {
    phase: AtomicU8,
    stop: AtomicBool,
}

impl RunStatus {
    /// The phase the run is in now.
    pub fn phase(&self) -> Phase {
        Phase::from_u8(self.phase.load(Ordering::Relaxed))
    }

    /// Enters phase `p`.
    pub fn set_phase(&self, p: Phase) {
        self.phase.store(p as u8, Ordering::Relaxed);
    }

    /// Asks the run to stop after the current frame, keeping a checkpoint and writing partial
    /// outputs.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Whether [`RunStatus::request_stop`] was called.
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// Moves a [`RunStatus`] from phase to phase and totals the wall time spent in each.
pub struct PhaseClock<'a> {
    status: &'a RunStatus,
    since: std::time::Instant,
    totals: Vec<(String, f64)>,
}

impl<'a> PhaseClock<'a> {
    /// Starts the clock in [`Phase::Starting`].
    pub fn new(status: &'a RunStatus) -> Self {
        status.set_phase(Phase::Starting);
        PhaseClock {
            status,
            since: std::time::Instant::now(),
            totals: Vec::new(),
        }
    }

    /// Ends the current phase (adding its time) and starts `p`; nothing if already in `p`.
    pub fn enter(&mut self, p: Phase) {
        let current = self.status.phase();
        if p == current {
            return;
        }
        let dt = self.since.elapsed().as_secs_f64();
        let label = current.label();
        match self.totals.iter_mut().find(|(l, _)| l == label) {
            Some((_, t)) => *t += dt,
            None => self.totals.push((label.to_string(), dt)),
        }
        self.since = std::time::Instant::now();
        self.status.set_phase(p);
    }

    /// The totals so far, the current phase included up to now.
    pub fn totals(&self) -> Vec<(String, f64)> {
        let mut t = self.totals.clone();
        let label = self.status.phase().label();
        let dt = self.since.elapsed().as_secs_f64();
        match t.iter_mut().find(|(l, _)| l == label) {
            Some((_, s)) => *s += dt,
            None => t.push((label.to_string(), dt)),
        }
        t
    }
}
