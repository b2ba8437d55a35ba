//! `xgs run --view`: the viewer server during a run, following it live.
//!
//! The tracking thread does only what cannot wait: after each frame it looks at the
//! Perceiver's current map version, and on a keyframe or a new version sends the trajectory
//! so far and a handle on the map snapshot (an `Arc`, no copy) to a publisher thread. That
//! thread downloads the snapshot from the GPU, quantises it and publishes it; every open page
//! gets one event per update (Server-Sent Events) and fetches the new Gaussians. Updates that
//! pile up while it works are coalesced: each still sends its event (so a page sees every
//! keyframe), but only the newest map is downloaded, and no more often than every
//! [`MIN_READBACK`].

use std::path::Path;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use xgs_core::perceiver::files::view_source::{Cap, ViewSource, load_scene};
use xgs_core::perceiver::mapping::snapshot::MapSnapshot;
use xgs_core::perceiver::online::run::Progress;
use xgs_core::view::{
    CameraMeta, KeyframeMeta, SceneMeta, ViewScene, encode_chunks, pose_row, subsample,
    trajectory_rows,
};
use xgs_raster::GpuContext;

use super::view::{ServeArgs, ViewServer};

/// One update from the tracking thread.
struct Update {
    trajectory: Vec<[f64; 7]>,
    keyframes: Vec<KeyframeMeta>,
    camera: CameraMeta,
    map: Option<Arc<MapSnapshot>>,
}

/// The live viewer of one run.
pub struct LiveView {
    server: Arc<ViewServer>,
    tx: Option<Sender<Update>>,
    publisher: Option<JoinHandle<()>>,
    last_version: Option<u64>,
    last_sent: Option<Instant>,
    title: String,
}

fn live_meta(title: &str, u: &Update, gaussians: usize, chunks: usize, version: u64) -> SceneMeta {
    SceneMeta {
        title: title.to_string(),
        gaussians,
        total: gaussians,
        chunks,
        version,
        trajectory: u.trajectory.clone(),
        keyframes: u.keyframes.clone(),
        camera: Some(u.camera),
        live: true,
        done: false,
        ..SceneMeta::default()
    }
}

/// The least time between two map read-backs: mapping publishes a snapshot per chunk of
/// iterations, and reading each back would take GPU and CPU time from tracking (on a CPU
/// adapter, most of a core). Keyframe events still go out at once, with the map as last read.
const MIN_READBACK: Duration = Duration::from_secs(2);

fn publish_loop(server: Arc<ViewServer>, gpu: GpuContext, rx: Receiver<Update>, title: String) {
    let (mut version, mut map_version, mut gaussians, mut chunks) = (0u64, None, 0usize, 0usize);
    let mut last_readback: Option<Instant> = None;
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        batch.extend(rx.try_iter());
        let last = batch.len() - 1;
        for (k, u) in batch.iter().enumerate() {
            let mut new_chunks = None;
            let due = last_readback.is_none_or(|t| t.elapsed() >= MIN_READBACK);
            // Nobody watching: nothing to read back (a page that opens later gets the next).
            if k == last
                && due
                && server.has_viewers()
                && let Some(snap) = &u.map
                && map_version != Some(snap.version)
            {
                last_readback = Some(Instant::now());
                match snap.gaussians.download(&gpu) {
                    Ok(g) => {
                        let idx = subsample(&g, usize::MAX);
                        let c = encode_chunks(&g, &idx, None);
                        (gaussians, chunks) = (idx.len(), c.len());
                        new_chunks = Some(c);
                        map_version = Some(snap.version);
                        version += 1;
                    }
                    Err(e) => eprintln!("xgs: live view: cannot read the map back: {e}"),
                }
            }
            server.publish(live_meta(&title, u, gaussians, chunks, version), new_chunks);
        }
    }
}

impl LiveView {
    /// Serves an empty live scene and starts the publisher.
    pub fn start(args: &ServeArgs, out: &Path, gpu: &GpuContext) -> anyhow::Result<LiveView> {
        let title = format!("live run → {}", out.display());
        let scene = ViewScene {
            meta: SceneMeta {
                title: title.clone(),
                live: true,
                done: false,
                ..SceneMeta::default()
            },
            chunks: Vec::new(),
        };
        let server = Arc::new(ViewServer::start(args, Some(out), scene)?);
        let (tx, rx) = channel();
        let publisher = {
            let (server, gpu, title) = (server.clone(), gpu.clone(), title.clone());
            std::thread::Builder::new()
                .name("xgs-live-view".into())
                .spawn(move || publish_loop(server, gpu, rx, title))?
        };
        Ok(LiveView {
            server,
            tx: Some(tx),
            publisher: Some(publisher),
            last_version: None,
            last_sent: None,
            title,
        })
    }

    /// The address to open.
    pub fn url(&self) -> &str {
        self.server.url()
    }

    /// Blocks until a page has opened the viewer.
    pub fn wait_for_viewer(&self) {
        self.server.wait_for_viewer();
    }

    /// The per-frame hook (tracking thread): on a keyframe or a new map version, hands the
    /// trajectory and the snapshot to the publisher. Never waits.
    pub fn on_frame(&mut self, p: &Progress) {
        let map = p.perceiver.current_map();
        let version = map.map(|m| m.version);
        // Every keyframe at once; a map that changed between keyframes no more often than
        // the publisher reads maps back.
        let newer = version != self.last_version
            && self.last_sent.is_none_or(|t| t.elapsed() >= MIN_READBACK);
        if !p.frame.keyframe && !newer {
            return;
        }
        self.last_version = version;
        self.last_sent = Some(Instant::now());
        let update = Update {
            trajectory: trajectory_rows(p.perceiver.trajectory()),
            keyframes: p
                .perceiver
                .keyframes()
                .iter()
                .map(|k| KeyframeMeta {
                    frame: k.frame,
                    pose: pose_row(&k.pose),
                })
                .collect(),
            camera: CameraMeta::from(p.perceiver.intrinsics()),
            map: map.cloned(),
        };
        if let Some(tx) = &self.tx {
            let _ = tx.send(update);
        }
    }

    /// After the run: publishes the final map from `out` (when the run wrote one) marked done,
    /// so open pages show the refined map and close their event streams.
    pub fn finish(mut self, out: &Path) {
        drop(self.tx.take());
        if let Some(h) = self.publisher.take() {
            let _ = h.join();
        }
        let mut meta = self.server.meta();
        let mut chunks = None;
        if let Ok(scene) = load_scene(&ViewSource::Run(out.to_path_buf()), Cap::All) {
            meta = SceneMeta {
                title: self.title.clone(),
                version: meta.version + 1,
                ..scene.meta
            };
            chunks = Some(scene.chunks);
        }
        meta.live = true;
        meta.done = true;
        self.server.publish(meta, chunks);
        // The event threads write on their own: give them a moment before the process ends.
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
}
