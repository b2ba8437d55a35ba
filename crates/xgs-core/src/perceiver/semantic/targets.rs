//! Grid-sampled supervision targets (the paper's appendix "Grid-Sampled Semantic Supervision"):
//! a keyframe's semantic input as a table of D-dimensional rows plus, per grid, one row index
//! per sample, and the pool of worker threads that builds them ahead of the optimiser.
//!
//! Region-indexed inputs: the table is the region-feature table Φ and sample (u, v) takes row
//! S(u, v), masked on background. Dense inputs (D × H_f × W_f): the table holds the cells
//! row-major and sample (u, v) takes cell (round(u·(H_f−1)/max(H−1,1)), round(v·(W_f−1)/
//! max(W−1,1))), mask 1. Samples outside the image are masked. Row indices instead of copied
//! features keep a target at 4 bytes per sample; the features themselves are uploaded once per
//! keyframe.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use xgs_raster::semantic::NO_TARGET;
use xgs_raster::semantic::SampleGrid;

use crate::io::frame::SemanticInput;

enum Kind {
    Regions { rw: u32, rh: u32, ids: Vec<u16> },
    Dense { wf: u32, hf: u32 },
}

/// One keyframe's targets at image size `width × height`.
pub struct TargetSource {
    width: u32,
    height: u32,
    dim: usize,
    table: Vec<f32>,
    kind: Kind,
}

impl TargetSource {
    /// From a frame's semantic input; region maps of another size than the image (a
    /// downscaled run) are sampled at the scaled position.
    pub fn new(input: &SemanticInput, width: u32, height: u32) -> TargetSource {
        match input {
            SemanticInput::Regions {
                width: rw,
                height: rh,
                region_ids,
                dim,
                features,
            } => TargetSource {
                width,
                height,
                dim: *dim,
                table: features.clone(),
                kind: Kind::Regions {
                    rw: *rw,
                    rh: *rh,
                    ids: region_ids.clone(),
                },
            },
            SemanticInput::Dense {
                width: wf,
                height: hf,
                dim,
                features,
            } => Self::dense(width, height, *wf, *hf, *dim, features),
        }
    }

    /// A dense `dim × hf × wf` map (channel-major, as the `.npy` stores it).
    pub fn dense(width: u32, height: u32, wf: u32, hf: u32, dim: usize, features: &[f32]) -> Self {
        let cells = (wf * hf) as usize;
        let mut table = vec![0.0f32; cells * dim];
        for d in 0..dim {
            for c in 0..cells {
                table[c * dim + d] = features.get(d * cells + c).copied().unwrap_or(0.0);
            }
        }
        TargetSource {
            width,
            height,
            dim,
            table,
            kind: Kind::Dense { wf, hf },
        }
    }

    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The rows (`R × D`) sample indices refer to.
    pub fn table(&self) -> &[f32] {
        &self.table
    }

    /// The table row of full-resolution pixel `(u, v)`, `None` when masked.
    pub fn row_at(&self, u: u32, v: u32) -> Option<u32> {
        match &self.kind {
            Kind::Regions { rw, rh, ids } => {
                let ru = (u64::from(u) * u64::from(*rh) / u64::from(self.height)) as u32;
                let rv = (u64::from(v) * u64::from(*rw) / u64::from(self.width)) as u32;
                let id = *ids.get((ru * rw + rv) as usize)?;
                (id != SemanticInput::BACKGROUND).then_some(u32::from(id))
            }
            Kind::Dense { wf, hf } => {
                let cell = |x: u32, n: u32, nf: u32| {
                    (x as f64 * (nf - 1) as f64 / (n.max(2) - 1) as f64).round() as u32
                };
                let uu = cell(u, self.height, *hf).min(hf - 1);
                let vv = cell(v, self.width, *wf).min(wf - 1);
                Some(uu * wf + vv)
            }
        }
    }

    /// One row index per sample of `grid` (compact row-major), [`NO_TARGET`] where masked.
    pub fn rows(&self, grid: SampleGrid) -> Vec<u32> {
        let (ow, oh) = grid.size(self.width, self.height);
        let mut out = Vec::with_capacity((ow * oh) as usize);
        for m in 0..oh {
            for n in 0..ow {
                out.push(
                    grid.pixel(m, n, self.width, self.height)
                        .and_then(|(u, v)| self.row_at(u, v))
                        .unwrap_or(NO_TARGET),
                );
            }
        }
        out
    }

    /// Observed features for the codebook: every dense cell, or the region rows of the pixels
    /// of a regular grid (area-weighted); at most about `max` of them.
    pub fn observations(&self, max: usize) -> Vec<f32> {
        let d = self.dim;
        match &self.kind {
            Kind::Dense { .. } => {
                let cells = self.table.len() / d.max(1);
                let step = cells.div_ceil(max.max(1)).max(1);
                (0..cells)
                    .step_by(step)
                    .flat_map(|c| self.table[c * d..(c + 1) * d].iter().copied())
                    .collect()
            }
            Kind::Regions { .. } => {
                let px = (self.width * self.height) as usize;
                let s = ((px as f64 / max.max(1) as f64).sqrt().ceil() as u32).max(1);
                let grid = SampleGrid {
                    stride: s,
                    offset: [s / 2, s / 2],
                };
                self.rows(grid)
                    .into_iter()
                    .filter(|&r| r != NO_TARGET)
                    .flat_map(|r| {
                        let r = r as usize;
                        self.table[r * d..(r + 1) * d].iter().copied()
                    })
                    .collect()
            }
        }
    }
}

struct Job {
    id: u64,
    source: Arc<TargetSource>,
    grid: SampleGrid,
}

/// Worker threads building target rows ahead of the optimiser (offsets are independent).
pub struct TargetPool {
    jobs: Option<Sender<Job>>,
    results: Receiver<(u64, Vec<u32>, Duration)>,
    workers: Vec<JoinHandle<()>>,
    ready: HashMap<u64, Vec<u32>>,
    next_id: u64,
    /// Time the workers spent building targets.
    pub build_time: Duration,
    /// Time the optimiser spent waiting for a target.
    pub wait_time: Duration,
}

impl TargetPool {
    /// Starts `workers` threads building grid targets.
    pub fn new(workers: usize) -> TargetPool {
        let (jobs, rx) = channel::<Job>();
        let rx = Arc::new(std::sync::Mutex::new(rx));
        let (tx, results) = channel();
        let workers = (0..workers.max(1))
            .map(|i| {
                let rx = Arc::clone(&rx);
                let tx = tx.clone();
                std::thread::Builder::new()
                    .name(format!("xgs-targets-{i}"))
                    .spawn(move || {
                        loop {
                            // The lock is held only to take one job.
                            let job = match rx.lock() {
                                Ok(r) => r.recv(),
                                Err(_) => break,
                            };
                            let Ok(job) = job else { break };
                            let t0 = Instant::now();
                            let rows = job.source.rows(job.grid);
                            if tx.send((job.id, rows, t0.elapsed())).is_err() {
                                break;
                            }
                        }
                    })
                    .expect("spawning a thread only fails when the OS is out of resources")
            })
            .collect();
        TargetPool {
            jobs: Some(jobs),
            results,
            workers,
            ready: HashMap::new(),
            next_id: 0,
            build_time: Duration::ZERO,
            wait_time: Duration::ZERO,
        }
    }

    /// Queues one target; returns the ticket [`TargetPool::take`] redeems.
    pub fn submit(&mut self, source: Arc<TargetSource>, grid: SampleGrid) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        if let Some(j) = &self.jobs {
            // Workers only stop when the pool is dropped.
            let _ = j.send(Job { id, source, grid });
        }
        id
    }

    /// The rows of ticket `id`, waiting (timed) if the workers are not done with it.
    pub fn take(&mut self, id: u64) -> Option<Vec<u32>> {
        let t0 = Instant::now();
        let mut waited = false;
        let out = loop {
            if let Some(r) = self.ready.remove(&id) {
                break Some(r);
            }
            let got = match self.results.try_recv() {
                Ok(r) => Some(r),
                Err(_) => {
                    waited = true;
                    self.results.recv().ok()
                }
            };
            let Some((k, rows, t)) = got else {
                break None;
            };
            self.build_time += t;
            self.ready.insert(k, rows);
        };
        if waited {
            self.wait_time += t0.elapsed();
        }
        out
    }
}

impl Drop for TargetPool {
    fn drop(&mut self) {
        self.jobs = None;
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_rows_follow_the_paper_rounding() {
        // 2 channels, 3×2 cells; image 7×5.
        let f: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let t = TargetSource::dense(7, 5, 3, 2, 2, &f);
        // ũ = round(u·1/4), ṽ = round(v·2/6).
        assert_eq!(t.row_at(0, 0), Some(0));
        assert_eq!(t.row_at(1, 1), Some(0));
        assert_eq!(t.row_at(2, 2), Some(3 + 1));
        assert_eq!(t.row_at(4, 6), Some(3 + 2));
        // Cell 4 = (1, 1): channel 0 value 4, channel 1 value 10.
        assert_eq!(&t.table()[8..10], &[4.0, 10.0]);
        let rows = t.rows(SampleGrid {
            stride: 4,
            offset: [3, 3],
        });
        // 2×2 compact grid; (7, 3) and (3, 7), (7, 7) are outside.
        assert_eq!(
            rows,
            vec![t.row_at(3, 3).unwrap(), NO_TARGET, NO_TARGET, NO_TARGET]
        );
    }

    #[test]
    fn region_rows_mask_background_and_pool_returns_every_ticket() {
        let input = SemanticInput::Regions {
            width: 4,
            height: 2,
            region_ids: vec![0, 1, SemanticInput::BACKGROUND, 1, 0, 0, 1, 1],
            dim: 1,
            features: vec![5.0, 7.0],
        };
        let t = Arc::new(TargetSource::new(&input, 4, 2));
        let full = SampleGrid {
            stride: 1,
            offset: [0, 0],
        };
        assert_eq!(t.rows(full), vec![0, 1, NO_TARGET, 1, 0, 0, 1, 1]);
        assert_eq!(t.observations(100).len(), 7);
        let mut pool = TargetPool::new(3);
        let ids: Vec<u64> = (0..20)
            .map(|i| {
                pool.submit(
                    Arc::clone(&t),
                    SampleGrid {
                        stride: 2,
                        offset: [i % 2, (i / 2) % 2],
                    },
                )
            })
            .collect();
        for (i, id) in ids.into_iter().enumerate().rev() {
            let i = i as u32;
            let want = t.rows(SampleGrid {
                stride: 2,
                offset: [i % 2, (i / 2) % 2],
            });
            assert_eq!(pool.take(id).unwrap(), want);
        }
    }
}
