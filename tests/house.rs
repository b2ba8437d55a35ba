//! The workspace's house rules, checked on its source:
//! - no circle of files: within a crate, no file uses (directly or around a ring) a file that
//!   uses it back; a `mod.rs` that only declares and re-exports is a front door, not a use;
//! - no function outside tests grows past 100 lines (a longer one is a sequence of steps that
//!   wants names), except a CPU reference that says it mirrors one WGSL kernel line by line;
//! - the Perceiver's rooms are stricter: they import their siblings, never the folder's front
//!   door, and no function there grows past 80 lines.

mod house {
    pub mod imports;
    pub mod source;
}

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use house::imports::{cycles, file_graph, use_leaves};
use house::source::{code_only, long_functions, module_tree, tokens, without_test_modules};

const MAX_FN_LINES: usize = 100;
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

fn perceiver_rooms() -> BTreeMap<String, PathBuf> {
    let dir = workspace().join("crates/xgs-core/src/perceiver");
    let rooms: BTreeMap<String, PathBuf> = std::fs::read_dir(&dir)
        .expect("the perceiver folder")
        .map(|e| e.expect("a folder entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .map(|p| (p.file_stem().unwrap().to_string_lossy().into_owned(), p))
        .collect();
    assert!(rooms.len() > 5, "found only {rooms:?} in {}", dir.display());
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
    let siblings: Vec<&String> = rooms.keys().collect();
    let mut bad = Vec::new();
    for (stem, p) in rooms.iter().filter(|(s, _)| *s != "mod") {
        let code = code_only(&std::fs::read_to_string(p).unwrap());
        for (line, name) in parent_imports(&code, &siblings) {
            bad.push(format!("{stem}:{line}: super::{name}"));
        }
    }
    assert!(bad.is_empty(), "imports from perceiver/mod.rs: {bad:?}");
}

#[test]
fn no_perceiver_function_is_longer_than_80_lines() {
    let long: Vec<String> = perceiver_rooms()
        .values()
        .flat_map(|p| long_in(p, MAX_PERCEIVER_FN_LINES))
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
