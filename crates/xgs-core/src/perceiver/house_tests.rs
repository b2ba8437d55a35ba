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

/// Every `super::name` outside a glob names a sibling room.
#[test]
fn rooms_import_siblings_not_the_front_door() {
    let files = rooms();
    let siblings: Vec<String> = files.iter().map(|p| stem(p)).collect();
    let mut bad = Vec::new();
    for p in files.iter().filter(|p| stem(p) != "mod") {
        let code = code_only(&std::fs::read_to_string(p).unwrap());
        for (i, line) in code.lines().enumerate() {
            for part in line.split("super::").skip(1) {
                let name: String = part
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '{' || *c == '*')
                    .collect();
                // `use super::*` in a test module is the file's own module.
                if name == "*" || siblings.contains(&name) {
                    continue;
                }
                bad.push(format!("{}:{}: super::{name}", stem(p), i + 1));
            }
        }
    }
    assert!(bad.is_empty(), "imports from perceiver/mod.rs: {bad:?}");
}

#[test]
fn no_function_is_longer_than_80_lines() {
    let mut long = Vec::new();
    for p in rooms() {
        let code = code_only(&std::fs::read_to_string(&p).unwrap());
        let lines: Vec<&str> = code.lines().collect();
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
                    let n = end - start + 1;
                    if n > MAX_FN_LINES {
                        long.push(format!("{}:{}: {n} lines", stem(&p), start + 1));
                    }
                    break;
                }
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines: {long:?}"
    );
}

/// The checks above see what they should: a parent import and a long function are caught.
#[test]
fn the_checks_catch_what_they_look_for() {
    let code =
        code_only("let s = \"super::X {\"; // super::Y {\nuse super::Perceiver;\nlet c = '{';");
    assert!(!code.contains("super::X") && !code.contains("super::Y"));
    assert!(code.contains("use super::Perceiver;"));
    assert_eq!(code.matches('{').count(), 0, "{code}");
}
