//! `xgs run`'s progress line on stderr: phase, elapsed, FPS, ETA, redrawn by a ticker thread
//! (one line per phase and every few seconds in a log), and with --verbose a line per frame.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use xgs_core::perceiver::online::results::FrameResult;
use xgs_core::perceiver::online::status::{Phase, RunStatus};

use crate::cmd::progress::{fmt_duration, fmt_fps};

/// What the per-frame callback shares with the ticker that draws the progress line.
#[derive(Default)]
struct Shown {
    keyframes: usize,
    gaussians: usize,
    lost: bool,
}

/// The progress line on stderr: the bar, the ticker thread that redraws it, and what the
/// per-frame callback hands the ticker.
pub struct ProgressLine {
    bar: ProgressBar,
    status: Arc<RunStatus>,
    done: Arc<AtomicUsize>,
    shown: Arc<Mutex<Shown>>,
    /// When the bar was drawn: the start of the run's wall time.
    pub started: Instant,
    ticker: std::thread::JoinHandle<()>,
    verbose: bool,
}

impl ProgressLine {
    /// Draws the bar (hidden when `quiet`) for `total` frames and starts its ticker; `verbose`
    /// adds a line per frame.
    pub fn start(
        total: Option<usize>,
        status: &Arc<RunStatus>,
        quiet: bool,
        verbose: bool,
    ) -> ProgressLine {
        let done = Arc::new(AtomicUsize::new(0));
        let shown = Arc::new(Mutex::new(Shown::default()));
        let started = Instant::now();
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            match total {
                Some(n) => ProgressBar::new(n as u64),
                None => ProgressBar::new_spinner(),
            }
        };
        bar.set_style(
            ProgressStyle::with_template("{prefix:<22} {elapsed:>4} {bar:16} {pos}/{len} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let ticker = spawn_ticker(
            bar.clone(),
            status.clone(),
            done.clone(),
            shown.clone(),
            total,
            started,
            quiet,
        );
        ProgressLine {
            bar,
            status: status.clone(),
            done,
            shown,
            started,
            ticker,
            verbose,
        }
    }

    /// With --verbose, the frame's line, printed above the bar.
    pub fn print_frame(&self, f: &FrameResult) {
        if !self.verbose {
            return;
        }
        self.bar.suspend(|| {
            eprintln!(
                "frame {:5}  {:3} iterations{}{}{}  {} Gaussians",
                f.index,
                f.iterations,
                if f.converged { " (converged)" } else { "" },
                if f.keyframe { "  keyframe" } else { "" },
                if f.lost {
                    format!("  LOST: {}", f.lost_reason)
                } else {
                    String::new()
                },
                f.gaussians
            )
        });
    }

    /// Hands the frame's counts to the ticker.
    pub fn record_frame(&self, f: &FrameResult) {
        self.done.store(f.index + 1, Ordering::Relaxed);
        if let Ok(mut s) = self.shown.lock() {
            *s = Shown {
                keyframes: f.keyframes,
                gaussians: f.gaussians,
                lost: f.lost,
            };
        }
    }

    /// Stops the ticker (it ends at `Phase::Done`) and clears the bar.
    pub fn finish(self) {
        self.status.set_phase(Phase::Done);
        let _ = self.ticker.join();
        self.bar.finish_and_clear();
    }
}

/// Longest gap between progress lines in a log (the ticker wakes every 200 ms).
const LOG_EVERY: Duration = Duration::from_secs(9);

/// Redraws the progress line a few times a second, so phase, elapsed time and ETA move even
/// while one long step (the first keyframe, the refinement) runs. Without a terminal, prints
/// one line per phase and one at least every 10 s instead.
fn spawn_ticker(
    bar: ProgressBar,
    status: Arc<RunStatus>,
    done: Arc<AtomicUsize>,
    shown: Arc<Mutex<Shown>>,
    total: Option<usize>,
    started: Instant,
    quiet: bool,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut last_phase = None;
        let mut last_line = Instant::now();
        let mut tracking_start: Option<(Instant, usize)> = None;
        loop {
            let phase = status.phase();
            let n = done.load(Ordering::Relaxed);
            let elapsed = started.elapsed().as_secs_f64();
            if phase == Phase::Tracking && tracking_start.is_none() {
                tracking_start = Some((Instant::now(), n));
            }
            // Frames per wall second over the whole run so far.
            let fps = n as f64 / elapsed.max(1e-9);
            // ETA from the tracking rate alone: the first keyframe is a one-off cost.
            let eta = match (total, tracking_start, phase) {
                (Some(t), Some((t0, n0)), Phase::Tracking) if n > n0 => {
                    let rate = (n - n0) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
                    Some(format!(
                        ", ETA {}",
                        fmt_duration((t - n.min(t)) as f64 / rate)
                    ))
                }
                _ => None,
            };
            let (kf, g, lost) = shown
                .lock()
                .map(|s| (s.keyframes, s.gaussians, s.lost))
                .unwrap_or_default();
            bar.set_prefix(phase.label());
            bar.set_position(n as u64);
            bar.set_message(format!(
                "{} FPS{}, {kf} keyframes, {g} Gaussians{}",
                fmt_fps(fps),
                eta.unwrap_or_default(),
                if lost { ", LOST" } else { "" }
            ));
            // A log has no redrawn line: one line per phase and one every LOG_EVERY, so a
            // reader (or a watchdog) sees the run alive through minutes-long phases.
            let due = last_line.elapsed() >= LOG_EVERY;
            if !quiet
                && bar.is_hidden()
                && (last_phase != Some(phase) || due)
                && phase != Phase::Done
            {
                eprintln!(
                    "[{}] {}: {n}{} frames, {}",
                    fmt_duration(elapsed),
                    phase.label(),
                    total.map_or(String::new(), |t| format!("/{t}")),
                    bar.message()
                );
                last_line = Instant::now();
            }
            last_phase = Some(phase);
            if phase == Phase::Done {
                break;
            }
            bar.tick();
            std::thread::sleep(Duration::from_millis(200));
        }
    })
}
