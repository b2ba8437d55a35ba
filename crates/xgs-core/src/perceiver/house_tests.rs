//! The folder's house rules, checked on its source: every room imports its siblings, never
//! the folder's front door (`mod.rs` only declares and re-exports), and no function grows past
//! 80 lines (a longer one is a sequence of steps that wants names).

use std::path::{Path, PathBuf};

const MAX_FN_LINES: usize = 80;

fn rooms() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/perceiver");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("the perceiver folder")
        .map(|e| e.expect("a folder entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .collect();
    files.sort();
    assert!(files.len() > 5, "found only {files:?} in {}", dir.display());
    files
}

fn stem(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}

/// `text` with string and character literals emptied and `//` comments dropped, so that
/// braces and `super::` are only counted in code.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let (mut in_str, mut chars) = (false, line.chars().peekable());
        while let Some(c) = chars.next() {
            match (in_str, c) {
                (true, '\\') => {
                    chars.next();
                }
                (true, '"') => in_str = false,
                (true, _) => {}
                (false, '"') => in_str = true,
                (false, '/') if chars.peek() == Some(&'/') => break,
                (false, '\'') => {
                    // A char literal ('{', '\n') or a lifetime ('a).
                    let rest: String = chars.clone().take(3).collect();
                    if rest.starts_with('\\') {
                        chars.nth(2);
                    } else if rest.chars().nth(1) == Some('\'') {
                        chars.nth(1);
                    }
                }
                (false, _) => out.push(c),
            }
        }
        out.push('\n');
    }
    out
}

/// The `super::` names in `code` (already [`code_only`]) that are no sibling: (line, name).
fn parent_imports(code: &str, siblings: &[String]) -> Vec<(usize, String)> {
    let mut bad = Vec::new();
    for (i, line) in code.lines().enumerate() {
        for part in line.split("super::").skip(1) {
            let name: String = part
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '{' || *c == '*')
                .collect();
            // `use super::*` in a test module is the file's own module.
            if name != "*" && !siblings.contains(&name) {
                bad.push((i + 1, name));
            }
        }
    }
    bad
}

/// The functions in `code` (already [`code_only`]) longer than `max` lines: (first line, lines).
fn long_functions(code: &str, max: usize) -> Vec<(usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut long = Vec::new();
    for (start, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        let t = t
            .strip_prefix("pub(crate) ")
            .or(t.strip_prefix("pub "))
            .unwrap_or(t);
        if !t.starts_with("fn ") {
            continue;
        }
        let (mut depth, mut opened) = (0i64, false);
        for (end, l) in lines.iter().enumerate().skip(start) {
            for c in l.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if !opened && l.trim_end().ends_with(';') {
                break;
            }
            if opened && depth <= 0 {
                if end - start + 1 > max {
                    long.push((start + 1, end - start + 1));
                }
                break;
            }
        }
    }
    long
}

#[test]
fn rooms_import_siblings_not_the_front_door() {
    let files = rooms();
    let siblings: Vec<String> = files.iter().map(|p| stem(p)).collect();
    let mut bad = Vec::new();
    for p in files.iter().filter(|p| stem(p) != "mod") {
        let code = code_only(&std::fs::read_to_string(p).unwrap());
        for (line, name) in parent_imports(&code, &siblings) {
            bad.push(format!("{}:{line}: super::{name}", stem(p)));
        }
    }
    assert!(bad.is_empty(), "imports from perceiver/mod.rs: {bad:?}");
}

#[test]
fn no_function_is_longer_than_80_lines() {
    let mut long = Vec::new();
    for p in rooms() {
        let code = code_only(&std::fs::read_to_string(&p).unwrap());
        for (line, n) in long_functions(&code, MAX_FN_LINES) {
            long.push(format!("{}:{line}: {n} lines", stem(&p)));
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines: {long:?}"
    );
}

/// The checks see what they should: literals and comments hide nothing, a parent import and
/// a long function are caught, a sibling import and a short function pass.
#[test]
fn the_checks_catch_what_they_look_for() {
    let code =
        code_only("let s = \"super::X {\"; // super::Y {\nuse super::Perceiver;\nlet c = '{';");
    assert!(!code.contains("super::X") && !code.contains("super::Y"));
    assert_eq!(code.matches('{').count(), 0, "{code}");
    let siblings = vec!["mapper".to_string()];
    let found = parent_imports(&code, &siblings);
    assert_eq!(found, vec![(2, "Perceiver".to_string())]);
    assert!(parent_imports("use super::mapper::Mapper;\nuse super::*;", &siblings).is_empty());
    assert_eq!(
        parent_imports("use super::{Mapper, x};", &siblings).len(),
        1
    );
    let body = |n: usize| format!("pub fn f() {{\n{}}}\n", "    let a = 1;\n".repeat(n - 2));
    assert_eq!(long_functions(&body(81), 80), vec![(1, 81)]);
    assert!(long_functions(&body(80), 80).is_empty());
    assert!(long_functions("fn g();\nfn h() {}\n", 80).is_empty());
}
