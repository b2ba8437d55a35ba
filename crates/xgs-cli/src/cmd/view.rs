//! `xgs view PATH`: the splat viewer over HTTP for a run folder, a map folder or any 3DGS PLY
//! (xgs's or another tool's in the Inria layout), and the server `xgs run --view` shares.
//!
//! The map is read and checked before the server starts, so a bad PLY is an error naming the
//! file and nothing is served. The page (`/`) fetches `/_xgs/meta.json`, then the quantised
//! Gaussians chunk by chunk (`/_xgs/chunk/N`, progress bar); a live run pushes updates on
//! `/_xgs/events` (Server-Sent Events). Any other path is a file of the served folder: the
//! path is percent-decoded, must be relative without `..`, and must still lie inside the
//! folder once symlinks are resolved; anything else is a 404, so the server never shows a
//! file from outside. It binds 127.0.0.1 unless `--host` says otherwise.

use std::io::Write as _;
use std::path::{Component, Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use anyhow::Context;
use tiny_http::{Header, Method, Request, Response, Server};
use xgs_core::perceiver::files::view_source::{Cap, ViewSource, load_scene};
use xgs_core::view::{SceneMeta, ViewScene, server_page_html};

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// A run folder (as `xgs run` writes), a map folder (map.json, map.ply) or a .ply file
    /// (3DGS / Inria layout).
    pub path: PathBuf,
    #[command(flatten)]
    pub server: ServeArgs,
    /// Draw at most this many Gaussians (those of largest opacity × size²); default: all.
    #[arg(long, value_name = "N")]
    pub max_gaussians: Option<usize>,
}

/// Where the viewer is served (`xgs view`, `xgs run --view`).
#[derive(clap::Args, Debug, Clone)]
pub struct ServeArgs {
    /// Port to listen on (0: any free one; the URL printed says which).
    #[arg(long, default_value_t = 8123)]
    pub port: u16,
    /// Address to bind. The default serves this machine only; give 0.0.0.0 to let others
    /// connect (anyone who can reach the port then sees the map and the folder's files).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
}

/// Worker threads answering requests (event streams get a thread of their own).
const WORKERS: usize = 4;
/// An idle event stream sends a comment this often, so proxies and browsers keep it open and a
/// closed one is noticed.
const KEEPALIVE: Duration = Duration::from_secs(15);

/// What the server hands out now: the meta as JSON and the chunks of one version.
struct Current {
    meta: SceneMeta,
    meta_json: String,
    chunks: Arc<Vec<Vec<u8>>>,
}

struct Shared {
    current: RwLock<Current>,
    subscribers: Mutex<Vec<Sender<String>>>,
    /// Served files must lie under this folder (canonical).
    root: Option<PathBuf>,
    page: String,
    /// Event streams opened so far (`--view-wait` waits for the first).
    streams: Mutex<usize>,
}

/// A running viewer server; dropped, it stops accepting requests.
pub struct ViewServer {
    server: Arc<Server>,
    shared: Arc<Shared>,
    url: String,
}

fn meta_json(meta: &SceneMeta) -> String {
    serde_json::to_string(meta).unwrap_or_else(|_| "{}".into())
}

impl ViewServer {
    /// Binds `args.host:args.port` and serves `scene` (and the files of `root`, if given).
    pub fn start(
        args: &ServeArgs,
        root: Option<&Path>,
        scene: ViewScene,
    ) -> anyhow::Result<ViewServer> {
        let addr = format!("{}:{}", args.host, args.port);
        let server =
            Server::http(&addr).map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))?;
        let port = server.server_addr().to_ip().map_or(args.port, |a| a.port());
        let root = root
            .map(|r| r.canonicalize().with_context(|| format!("{}", r.display())))
            .transpose()?;
        let host = if args.host == "0.0.0.0" || args.host == "::" {
            "127.0.0.1"
        } else {
            args.host.as_str()
        };
        let url = format!("http://{host}:{port}/");
        let shared = Arc::new(Shared {
            page: server_page_html(&scene.meta.title),
            current: RwLock::new(Current {
                meta_json: meta_json(&scene.meta),
                meta: scene.meta,
                chunks: Arc::new(scene.chunks),
            }),
            subscribers: Mutex::new(Vec::new()),
            root,
            streams: Mutex::new(0),
        });
        let server = Arc::new(server);
        for _ in 0..WORKERS {
            let (server, shared) = (server.clone(), shared.clone());
            std::thread::spawn(move || {
                while let Ok(rq) = server.recv() {
                    handle(rq, &shared);
                }
            });
        }
        Ok(ViewServer {
            server,
            shared,
            url,
        })
    }

    /// The address to open.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Replaces what is served: `scene`'s Gaussians when given (a new version), else only the
    /// meta (trajectory, keyframes); then tells every open event stream.
    pub fn publish(&self, meta: SceneMeta, chunks: Option<Vec<Vec<u8>>>) {
        let json = meta_json(&meta);
        if let Ok(mut c) = self.shared.current.write() {
            if let Some(ch) = chunks {
                c.chunks = Arc::new(ch);
            }
            c.meta = meta;
            c.meta_json = json.clone();
        }
        if let Ok(mut subs) = self.shared.subscribers.lock() {
            subs.retain(|s| s.send(json.clone()).is_ok());
        }
    }

    /// The meta served now.
    pub fn meta(&self) -> SceneMeta {
        self.shared
            .current
            .read()
            .map(|c| c.meta.clone())
            .unwrap_or_default()
    }

    /// Whether any page follows the event stream now.
    pub fn has_viewers(&self) -> bool {
        self.shared.subscribers.lock().is_ok_and(|mut subs| {
            // A closed stream's receiver is gone: drop its sender before counting.
            subs.retain(|s| s.send(String::new()).is_ok());
            !subs.is_empty()
        })
    }

    /// Blocks until a page has opened the event stream.
    pub fn wait_for_viewer(&self) {
        while self.shared.streams.lock().map_or(0, |n| *n) == 0 {
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Serves until the process ends.
    pub fn serve_forever(&self) -> ! {
        loop {
            std::thread::park();
        }
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        // Closes every open event stream (their senders go) and wakes the workers.
        if let Ok(mut subs) = self.shared.subscribers.lock() {
            subs.clear();
        }
        self.server.unblock();
    }
}

fn header(k: &str, v: &str) -> Header {
    Header::from_bytes(k.as_bytes(), v.as_bytes()).expect("ASCII header")
}

fn not_found(rq: Request) {
    let _ = rq.respond(Response::from_string("not found\n").with_status_code(404));
}

fn content_type(path: &Path) -> &'static str {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("html" | "htm") => "text/html; charset=utf-8",
        Some("js") => "text/javascript",
        Some("json") => "application/json",
        Some("png") => "image/png",
        Some("jpg" | "jpeg") => "image/jpeg",
        Some("svg") => "image/svg+xml",
        Some("txt" | "toml" | "csv") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// `%XX`-decoded bytes of a URL path as UTF-8; `None` when malformed.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The file under `root` that URL path `url_path` names, or `None` (→ 404) when it would lie
/// outside: `..` anywhere, an absolute or drive path, a NUL or backslash, or a symlink that
/// resolves outside `root`.
pub fn resolve(root: &Path, url_path: &str) -> Option<PathBuf> {
    let decoded = percent_decode(url_path)?;
    let rel = decoded.strip_prefix('/')?;
    if rel.is_empty() || rel.contains('\0') || rel.contains('\\') {
        return None;
    }
    let rel = Path::new(rel);
    if !rel
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return None;
    }
    let full = root.join(rel).canonicalize().ok()?;
    (full.starts_with(root) && full.is_file()).then_some(full)
}

fn handle(rq: Request, shared: &Arc<Shared>) {
    if !matches!(rq.method(), Method::Get | Method::Head) {
        let _ = rq.respond(Response::from_string("GET only\n").with_status_code(405));
        return;
    }
    let url = rq.url().to_string();
    let (path, query) = url.split_once('?').unwrap_or((&url, ""));
    match path {
        "/" | "/index.html" => {
            let _ = rq.respond(
                Response::from_string(shared.page.clone())
                    .with_header(header("Content-Type", "text/html; charset=utf-8"))
                    .with_header(header("Cache-Control", "no-store")),
            );
        }
        "/_xgs/meta.json" => {
            let json = shared
                .current
                .read()
                .map(|c| c.meta_json.clone())
                .unwrap_or_default();
            let _ = rq.respond(
                Response::from_string(json)
                    .with_header(header("Content-Type", "application/json"))
                    .with_header(header("Cache-Control", "no-store")),
            );
        }
        "/_xgs/events" => stream_events(rq, shared.clone()),
        p if p.starts_with("/_xgs/chunk/") => {
            let (version, chunks) = match shared.current.read() {
                Ok(c) => (c.meta.version, c.chunks.clone()),
                Err(_) => return not_found(rq),
            };
            // A page fetching the chunks of an older version starts over with the new one.
            let wanted = query
                .split('&')
                .find_map(|kv| kv.strip_prefix("v="))
                .and_then(|v| v.parse::<u64>().ok());
            if wanted.is_some_and(|v| v != version) {
                let _ = rq.respond(Response::from_string("stale version\n").with_status_code(409));
                return;
            }
            match p["/_xgs/chunk/".len()..]
                .parse::<usize>()
                .ok()
                .and_then(|i| chunks.get(i))
            {
                Some(c) => {
                    let _ = rq.respond(
                        Response::from_data(c.clone())
                            .with_header(header("Content-Type", "application/octet-stream"))
                            .with_header(header("Cache-Control", "no-store"))
                            .with_header(header("X-Xgs-Version", &version.to_string())),
                    );
                }
                None => not_found(rq),
            }
        }
        p => {
            let Some(file) = shared.root.as_deref().and_then(|r| resolve(r, p)) else {
                return not_found(rq);
            };
            match std::fs::File::open(&file) {
                Ok(f) => {
                    let _ = rq.respond(
                        Response::from_file(f)
                            .with_header(header("Content-Type", content_type(&file))),
                    );
                }
                Err(_) => not_found(rq),
            }
        }
    }
}

/// Server-Sent Events: the current meta at once, then one event per update. Written straight
/// to the socket, flushed per event (a chunked response would hold them in its buffer).
fn stream_events(rq: Request, shared: Arc<Shared>) {
    let (tx, rx): (Sender<String>, Receiver<String>) = channel();
    let first = shared
        .current
        .read()
        .map(|c| c.meta_json.clone())
        .unwrap_or_default();
    if let Ok(mut subs) = shared.subscribers.lock() {
        subs.push(tx);
    }
    if let Ok(mut n) = shared.streams.lock() {
        *n += 1;
    }
    std::thread::spawn(move || {
        let mut w = rq.into_writer();
        let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
        let send = |w: &mut dyn std::io::Write, data: &str| -> std::io::Result<()> {
            write!(w, "data: {data}\n\n")?;
            w.flush()
        };
        if w.write_all(head.as_bytes()).is_err() || send(&mut w, &first).is_err() {
            return;
        }
        loop {
            match rx.recv_timeout(KEEPALIVE) {
                Ok(data) if data.is_empty() => {}
                Ok(data) => {
                    if send(&mut w, &data).is_err() {
                        return;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if w.write_all(b": keep-alive\n\n")
                        .and_then(|_| w.flush())
                        .is_err()
                    {
                        return;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return,
            }
        }
    });
}

pub fn run(a: &ViewArgs) -> anyhow::Result<()> {
    let source = ViewSource::detect(&a.path)?;
    let cap = a.max_gaussians.map_or(Cap::All, Cap::Max);
    let scene = load_scene(&source, cap)?;
    let n = scene.meta.gaussians;
    let server = ViewServer::start(&a.server, Some(&source.root()), scene)?;
    crate::outln!(
        "xgs view: {} ({n} Gaussians) at {}  (Ctrl-C to stop)",
        a.path.display(),
        server.url()
    )?;
    crate::out::flush()?;
    server.serve_forever()
}
