//! The workspace's house rules, checked on its source:
//! - no circle of files: within a crate, no file uses (directly or around a ring) a file that
//!   uses it back; a `mod.rs` that only declares and re-exports is a front door, not a use;
//! - no circle of folders: within each folder of a crate, no entry (a file, or a subfolder with
//!   everything beneath it) uses (directly or around a ring) an entry that uses it back; a
//!   subfolder uses another when any file in it does, a name re-exported by a front door
//!   counting as the folder that defines it;
//! - no file outside tests grows past 600 lines (Rust, WGSL, JavaScript, Python, shell);
//! - no function outside tests grows past 100 lines (a longer one is a sequence of steps that
//!   wants names), except a CPU reference that says it mirrors one WGSL kernel line by line;
//! - the Perceiver's rooms are stricter: they import their siblings, never the folder's front
//!   door, and no function there grows past 80 lines.

mod house {
    pub mod imports;
    pub mod source;
}

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use house::imports::{cycles, file_graph, file_uses, use_leaves};
use house::source::{code_only, long_functions, module_tree, tokens, without_test_modules};

const MAX_FN_LINES: usize = 100;
const MAX_FILE_LINES: usize = 600;
const MAX_PERCEIVER_FN_LINES: usize = 80;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Each crate's root file (`src/lib.rs` or `src/main.rs`).
fn crate_roots() -> Vec<PathBuf> {
    let crates = workspace().join("crates");
    let mut roots: Vec<PathBuf> = std::fs::read_dir(&crates)
        .expect("the crates folder")
        .flat_map(|e| {
            let dir = e.expect("a folder entry").path().join("src");
            ["lib.rs", "main.rs"].map(|f| dir.join(f))
        })
        .filter(|p| p.is_file())
        .collect();
    roots.sort();
    assert!(roots.len() >= 4, "found only {roots:?}");
    roots
}

fn rel(p: &Path) -> String {
    let ws = workspace().canonicalize().unwrap();
    let p = p.canonicalize().unwrap();
    p.strip_prefix(&ws).unwrap_or(&p).display().to_string()
}

#[test]
fn no_file_circles() {
    let mut found = Vec::new();
    for root in crate_roots() {
        let tree = module_tree(&root);
        let graph = file_graph(&tree);
        for cycle in cycles(&graph) {
            // Each use inside the circle, so that the message says where to cut it.
            let uses: Vec<String> = cycle
                .iter()
                .flat_map(|m| {
                    let to = graph[m].iter().filter(|t| cycle.contains(t));
                    to.map(|t| format!("  {} uses {}", rel(&tree[m].path), rel(&tree[t].path)))
                })
                .collect();
            found.push(uses.join("\n"));
        }
    }
    assert!(found.is_empty(), "file circles:\n{}", found.join("\n\n"));
}

/// A crate's folder graphs, one per folder: folder → (entry → (entry used → the "file: path"
/// uses that tie them)). A folder's entries are its files and its subfolders; a subfolder
/// stands for every file beneath it, its front door (`x/mod.rs`, or `x.rs` beside `x/`)
/// included.
type FolderGraphs = BTreeMap<String, BTreeMap<String, BTreeMap<String, BTreeSet<String>>>>;

fn folder_graphs(root: &Path) -> FolderGraphs {
    let src = root.parent().unwrap();
    let tree = module_tree(root);
    // Each module's file as folder names and a file name, `x.rs` beside `x/` as `x/mod.rs`.
    let place = |m: &Vec<String>| -> Vec<String> {
        let path = &tree[m].path;
        let mut parts: Vec<String> = path
            .strip_prefix(src)
            .unwrap()
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        if path.with_extension("").is_dir() {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            *parts.last_mut().unwrap() = stem;
            parts.push("mod.rs".to_string());
        }
        parts
    };
    let mut graphs = FolderGraphs::new();
    for (from, uses) in file_uses(&tree) {
        let a = place(&from);
        let file = a.join("/");
        for (to, paths) in uses {
            let b = place(&to);
            // The deepest folder holding both files: there the two are different entries.
            let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
            let common = common.min(a.len() - 1).min(b.len() - 1);
            let folder = a[..common].join("/");
            let ties = graphs
                .entry(folder)
                .or_default()
                .entry(a[common].clone())
                .or_default()
                .entry(b[common].clone())
                .or_default();
            ties.extend(paths.iter().map(|p| format!("{file}: {p}")));
        }
    }
    graphs
}

/// Each circle among a folder's entries, with every use inside it that ties the circle.
fn folder_circles(graphs: &FolderGraphs) -> Vec<String> {
    let mut out = Vec::new();
    for (folder, graph) in graphs {
        let edges: BTreeMap<String, BTreeSet<String>> = graph
            .iter()
            .map(|(a, to)| (a.clone(), to.keys().cloned().collect()))
            .collect();
        for circle in cycles(&edges) {
            let name = if folder.is_empty() { "src" } else { folder };
            let mut lines = vec![format!("folder circle in {name}/: {}", circle.join(", "))];
            for a in &circle {
                for (b, ties) in graph[a].iter().filter(|(b, _)| circle.contains(b)) {
                    lines.push(format!("  {a} uses {b}:"));
                    lines.extend(ties.iter().map(|t| format!("    {t}")));
                }
            }
            out.push(lines.join("\n"));
        }
    }
    out
}

#[test]
fn no_folder_circles() {
    let mut found = Vec::new();
    for root in crate_roots() {
        for circle in folder_circles(&folder_graphs(&root)) {
            found.push(format!("{}:\n{circle}", rel(&root)));
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n\n"));
}

/// The Perceiver's rooms in the order of the data, as `docs/ARCHITECTURE.md` lists them: each
/// imports only rooms before it.
const PERCEIVER_ROOMS: [&str; 7] = [
    "config", "frame", "files", "semantic", "mapping", "tracking", "online",
];

#[test]
fn perceiver_rooms_import_only_the_rooms_before_them() {
    let dir = workspace().join("crates/xgs-core/src/perceiver");
    let mut rooms: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    rooms.sort();
    let mut listed: Vec<String> = PERCEIVER_ROOMS.iter().map(|r| r.to_string()).collect();
    listed.sort();
    assert_eq!(
        rooms, listed,
        "a room missing from PERCEIVER_ROOMS (and the docs), or gone"
    );
    let graphs = folder_graphs(&workspace().join("crates/xgs-core/src/lib.rs"));
    let at = |r: &str| PERCEIVER_ROOMS.iter().position(|x| *x == r);
    let graph = graphs
        .get("perceiver")
        .expect("the perceiver folder's graph");
    // The loop imports every room before it: a graph without those uses read nothing.
    assert!(
        graph.get("online").is_some_and(|u| u.len() >= 5),
        "{graph:?}"
    );
    let mut bad = Vec::new();
    for (a, uses) in graph {
        for (b, ties) in uses {
            if let (Some(i), Some(j)) = (at(a), at(b))
                && j >= i
            {
                bad.push(format!("{a} uses {b}: {ties:?}"));
            }
        }
    }
    assert!(bad.is_empty(), "rooms out of order:\n{}", bad.join("\n"));
}

/// The source files a build ships: every Rust, WGSL, JavaScript, Python and shell file under
/// `crates/`, `shaders/` and `scripts/`, except test files (`tests/` folders, `*_tests.rs`,
/// `tests.rs`, `conftest.py`, `test_*.py`).
fn shipped_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if !["tests", "target", "node_modules"].contains(&name.as_str())
                && !name.starts_with('.')
            {
                shipped_files(&p, out);
            }
            continue;
        }
        let source = ["rs", "wgsl", "js", "py", "sh"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x));
        let test = name.ends_with("_tests.rs")
            || name == "tests.rs"
            || name == "conftest.py"
            || name.starts_with("test_");
        if source && !test {
            out.push(p);
        }
    }
}

#[test]
fn no_file_outside_tests_is_longer_than_600_lines() {
    let mut files = Vec::new();
    for dir in ["crates", "shaders", "scripts"] {
        shipped_files(&workspace().join(dir), &mut files);
    }
    assert!(files.len() > 100, "found only {} files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|p| {
            let n = std::fs::read_to_string(p).unwrap().lines().count();
            (n > MAX_FILE_LINES).then(|| format!("{}: {n} lines", rel(p)))
        })
        .collect();
    assert!(
        long.is_empty(),
        "files over {MAX_FILE_LINES} lines:\n{}",
        long.join("\n")
    );
}

/// The functions over `max` lines in `path`'s shipped code: "file:line: n lines".
fn long_in(path: &Path, max: usize) -> Vec<String> {
    let raw = std::fs::read_to_string(path).unwrap();
    let code = without_test_modules(&code_only(&raw));
    let raw_lines: Vec<&str> = raw.lines().collect();
    long_functions(&code, max)
        .into_iter()
        .filter(|&(line, _)| !mirrors_a_kernel(&raw_lines, line - 1))
        .map(|(line, n)| format!("{}:{line}: {n} lines", rel(path)))
        .collect()
}

/// The doc comment above `raw[fn_line]` says the function mirrors a WGSL kernel that exists
/// ("Mirrors `shaders/x.wgsl` line by line").
fn mirrors_a_kernel(raw: &[&str], fn_line: usize) -> bool {
    let doc: String = raw[..fn_line]
        .iter()
        .rev()
        .take_while(|l| {
            let t = l.trim_start();
            t.starts_with("///") || t.starts_with("#[")
        })
        .map(|l| l.trim_start().trim_start_matches('/'))
        .collect::<Vec<_>>()
        .join(" ");
    let Some(at) = doc.find("Mirrors `shaders/") else {
        return false;
    };
    let rest = &doc[at + "Mirrors `".len()..];
    let Some(end) = rest.find('`') else {
        return false;
    };
    let shader = &rest[..end];
    shader.ends_with(".wgsl")
        && rest[end..]
            .trim_start_matches('`')
            .trim_start()
            .starts_with("line by line")
        && workspace().join(shader).is_file()
}

#[test]
fn no_function_outside_tests_is_longer_than_100_lines() {
    let mut long = Vec::new();
    for root in crate_roots() {
        for file in module_tree(&root).values().filter(|f| !f.test) {
            long.extend(long_in(&file.path, MAX_FN_LINES));
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

/// Every file of the Perceiver's folder, by folder: (folder under `perceiver/`, stem) → path.
fn perceiver_rooms() -> BTreeMap<(String, String), PathBuf> {
    fn walk(dir: &Path, room: &str, out: &mut BTreeMap<(String, String), PathBuf>) {
        for e in std::fs::read_dir(dir).expect("a perceiver folder") {
            let p = e.expect("a folder entry").path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                walk(&p, &format!("{room}{name}/"), out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
                out.insert((room.to_string(), stem), p);
            }
        }
    }
    let mut rooms = BTreeMap::new();
    walk(
        &workspace().join("crates/xgs-core/src/perceiver"),
        "",
        &mut rooms,
    );
    assert!(rooms.len() > 5, "found only {rooms:?}");
    rooms
}

/// The `super::` names in `code` (already [`code_only`]) that are no sibling: (line, name).
fn parent_imports(code: &str, siblings: &[&String]) -> Vec<(usize, String)> {
    let mut bad = Vec::new();
    for (i, line) in code.lines().enumerate() {
        for part in line.split("super::").skip(1) {
            let name: String = part
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '{' || *c == '*')
                .collect();
            // `use super::*` in a test module is the file's own module.
            if name != "*" && !siblings.contains(&&name) {
                bad.push((i + 1, name));
            }
        }
    }
    bad
}

#[test]
fn perceiver_rooms_import_siblings_not_the_front_door() {
    let rooms = perceiver_rooms();
    let mut bad = Vec::new();
    for ((room, stem), p) in rooms.iter().filter(|((_, s), _)| s != "mod") {
        // A room's `super::` is its folder's front door: only its siblings (files and
        // folders beside it) may be named there.
        let mut siblings: BTreeSet<String> = BTreeSet::new();
        for (r, s) in rooms.keys() {
            if r == room {
                siblings.insert(s.clone());
            } else if let Some(sub) = r.strip_prefix(room.as_str()) {
                siblings.insert(sub.split('/').next().unwrap().to_string());
            }
        }
        let siblings: Vec<&String> = siblings.iter().collect();
        let code = code_only(&std::fs::read_to_string(p).unwrap());
        for (line, name) in parent_imports(&code, &siblings) {
            bad.push(format!("{room}{stem}:{line}: super::{name}"));
        }
    }
    assert!(bad.is_empty(), "imports from a front door: {bad:?}");
}

#[test]
fn no_perceiver_function_is_longer_than_80_lines() {
    let long: Vec<String> = perceiver_rooms()
        .iter()
        .filter(|((_, stem), _)| stem != "tests" && !stem.ends_with("_tests"))
        .flat_map(|(_, p)| long_in(p, MAX_PERCEIVER_FN_LINES))
        .collect();
    assert!(
        long.is_empty(),
        "functions over {MAX_PERCEIVER_FN_LINES} lines: {long:?}"
    );
}

/// A made-up crate in a scratch folder: `files` as (path under src/, text).
fn made_up_crate(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (path, text) in files {
        let p = dir.path().join("src").join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

fn circles_of(files: &[(&str, &str)]) -> Vec<Vec<String>> {
    let dir = made_up_crate(files);
    let tree = module_tree(&dir.path().join("src/lib.rs"));
    cycles(&file_graph(&tree))
        .into_iter()
        .map(|c| c.into_iter().map(|m| m.join("::")).collect())
        .collect()
}

/// The circle check sees what it should: a use in each direction is a circle, directly or
/// through a parent's re-export; a front door that re-exports its children, a child's use of a
/// sibling and a test module's `use super::*` are not.
#[test]
fn the_circle_check_catches_what_it_looks_for() {
    let lib = "mod a;\nmod b;\npub mod kernels;\n";
    let kernels = "mod adam;\nmod buffers;\npub use adam::Adam;\npub(crate) use buffers::upload;\n";
    let adam =
        "use super::upload;\npub struct Adam;\n#[cfg(test)]\nmod tests {\n    use super::*;\n}\n";
    let buffers = "pub fn upload() {}\n";
    let clean = [
        ("lib.rs", lib),
        ("a.rs", "use crate::b::B;\npub struct A(B);\n"),
        (
            "b.rs",
            "pub struct B;\nfn f() { let _ = \"crate::a::A\"; } // crate::a::A\n",
        ),
        ("kernels/mod.rs", kernels),
        ("kernels/adam.rs", adam),
        ("kernels/buffers.rs", buffers),
    ];
    assert!(circles_of(&clean).is_empty(), "{:?}", circles_of(&clean));
    let mut direct = clean;
    direct[2] = ("b.rs", "pub struct B;\nfn f() -> crate::a::A { todo!() }\n");
    assert_eq!(circles_of(&direct), vec![vec!["a", "b"]]);
    // The helper defined in the front door itself, which uses a child: a circle.
    let mut through_parent = clean;
    through_parent[3] = (
        "kernels/mod.rs",
        "mod adam;\nmod buffers;\npub fn upload(_: adam::Adam) {}\n",
    );
    assert_eq!(
        circles_of(&through_parent),
        vec![vec!["kernels", "kernels::adam"]]
    );
    let leaves = use_leaves(&tokens("super::{self, index::{Kind, Track as T}, *}"));
    let paths: Vec<String> = leaves.iter().map(|(p, _)| p.join("::")).collect();
    assert_eq!(
        paths,
        [
            "super",
            "super::index::Kind",
            "super::index::Track",
            "super"
        ]
    );
    assert_eq!(leaves[2].1.as_deref(), Some("T"));
}

/// The length checks see what they should: literals, comments and test modules hide nothing
/// and count nothing; a long function is caught, a short one passes, and a reference that
/// says which kernel it mirrors is let through only when that kernel exists.
#[test]
fn the_length_check_catches_what_it_looks_for() {
    let code = code_only("let s = \"fn x() {\"; /* fn y() { */ // fn z() {\nlet c = '{';");
    assert_eq!(code.matches('{').count(), 0, "{code}");
    let body = |n: usize| format!("pub fn f() {{\n{}}}\n", "    let a = 1;\n".repeat(n - 2));
    assert_eq!(long_functions(&body(101), 100), vec![(1, 101)]);
    assert!(long_functions(&body(100), 100).is_empty());
    assert!(long_functions("fn g();\nfn h() {}\n", 100).is_empty());
    let in_tests = format!("#[cfg(test)]\nmod tests {{\n{}}}\n", body(150));
    assert!(long_functions(&without_test_modules(&code_only(&in_tests)), 100).is_empty());
    let dir = made_up_crate(&[]);
    let doc = |shader: &str| {
        format!(
            "/// A CPU reference.\n/// Mirrors `{shader}` line by line, so it stays one function.\n"
        )
    };
    for (shader, allowed) in [
        ("shaders/project.wgsl", true),
        ("shaders/nothing.wgsl", false),
    ] {
        let p = dir.path().join("reference.rs");
        std::fs::write(&p, doc(shader) + &body(120)).unwrap();
        assert_eq!(long_in(&p, 100).is_empty(), allowed, "{shader}");
    }
    let mapper = "mapper".to_string();
    let siblings = vec![&mapper];
    let found = parent_imports("use super::Perceiver;\nuse super::mapper::M;", &siblings);
    assert_eq!(found, vec![(1, "Perceiver".to_string())]);
}

/// The folder check sees what it should: two folders whose files use each other are a circle
/// though no file circle exists, a name re-exported by a front door counts as the folder that
/// defines it, and a top-level file is a node of its own (a crate root's file that uses a
/// folder which uses another top-level file is no circle).
#[test]
fn the_folder_check_catches_what_it_looks_for() {
    let files = |b_uses: &str| {
        vec![
            ("lib.rs", "mod gpu;\nmod kernels;\nmod renderer;\nmod optim;\n".to_string()),
            ("gpu.rs", "pub struct Gpu;\n".to_string()),
            ("optim.rs", "use crate::renderer::Renderer;\npub struct Optim(Renderer);\n".to_string()),
            ("kernels/mod.rs", "pub mod params;\npub mod project;\n".to_string()),
            (
                "kernels/params.rs",
                format!("use crate::gpu::Gpu;\n{b_uses}\npub fn tile(_: &Gpu) -> u32 {{ 16 }}\n"),
            ),
            ("kernels/project.rs", "pub struct Project;\n".to_string()),
            (
                "renderer/mod.rs",
                "mod gaussians;\npub use gaussians::Gaussians;\nuse crate::kernels::params::tile;\npub struct Renderer;\n".to_string(),
            ),
            ("renderer/gaussians.rs", "pub struct Gaussians;\n".to_string()),
        ]
    };
    let circles = |b_uses: &str| {
        let owned = files(b_uses);
        let borrowed: Vec<(&str, &str)> = owned.iter().map(|(p, t)| (*p, t.as_str())).collect();
        let dir = made_up_crate(&borrowed);
        let root = dir.path().join("src/lib.rs");
        let file_circles = cycles(&file_graph(&module_tree(&root)));
        (folder_circles(&folder_graphs(&root)), file_circles.len())
    };
    let (clean, _) = circles("");
    assert!(clean.is_empty(), "{clean:?}");
    // params takes Gaussians through renderer's front door: no file circle, a folder circle.
    let (found, file_circles) = circles("use crate::renderer::Gaussians;");
    assert_eq!(file_circles, 0);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].starts_with("folder circle in src/: kernels, renderer"),
        "{}",
        found[0]
    );
    assert!(
        found[0].contains("kernels/params.rs: crate::renderer::Gaussians")
            && found[0].contains("renderer/mod.rs: crate::kernels::params::tile"),
        "{}",
        found[0]
    );
}
