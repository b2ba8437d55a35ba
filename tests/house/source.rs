//! Rust source read the way the house rules need it: code without literals and comments, test
//! modules dropped, tokens, the module tree of a crate and the functions of a file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `text` with string and character literals emptied and comments dropped, line for line, so
/// that braces, `use` and `super::` are only seen in code.
pub fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_block = false;
    for line in text.lines() {
        let (mut in_str, mut chars) = (false, line.chars().peekable());
        while let Some(c) = chars.next() {
            match (in_block, in_str, c) {
                (true, _, '*') if chars.peek() == Some(&'/') => {
                    chars.next();
                    in_block = false;
                }
                (true, _, _) => {}
                (_, true, '\\') => {
                    chars.next();
                }
                (_, true, '"') => in_str = false,
                (_, true, _) => {}
                (_, false, '"') => in_str = true,
                (_, false, '/') if chars.peek() == Some(&'/') => break,
                (_, false, '/') if chars.peek() == Some(&'*') => {
                    chars.next();
                    in_block = true;
                }
                (_, false, '\'') => {
                    // A char literal ('{', '\n') or a lifetime ('a).
                    let rest: String = chars.clone().take(3).collect();
                    if rest.starts_with('\\') {
                        chars.nth(2);
                    } else if rest.chars().nth(1) == Some('\'') {
                        chars.nth(1);
                    }
                }
                (_, false, _) => out.push(c),
            }
        }
        out.push('\n');
    }
    out
}

/// `code` (already [`code_only`]) with every `#[cfg(test)]` inline module blanked, line for
/// line: what is left is the code a build ships.
pub fn without_test_modules(code: &str) -> String {
    let mut lines: Vec<String> = code.lines().map(str::to_string).collect();
    let mut i = 0;
    while i < lines.len() {
        let is_cfg_test = lines[i].trim() == "#[cfg(test)]";
        let opens_mod = |l: &str| {
            let t = l.trim_start();
            let t = t.strip_prefix("pub ").unwrap_or(t);
            t.starts_with("mod ") && t.trim_end().ends_with('{')
        };
        if is_cfg_test && i + 1 < lines.len() && opens_mod(&lines[i + 1]) {
            let mut depth = 0i64;
            let mut j = i + 1;
            while j < lines.len() {
                depth += lines[j].matches('{').count() as i64;
                depth -= lines[j].matches('}').count() as i64;
                lines[j].clear();
                if depth <= 0 {
                    break;
                }
                j += 1;
            }
            i = j;
        }
        i += 1;
    }
    lines.join("\n")
}

/// Identifiers, `::` and single punctuation characters of `code`.
pub fn tokens(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let chars: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(chars[start..i].iter().collect());
            continue;
        }
        if c == ':' && chars.get(i + 1) == Some(&':') {
            out.push("::".to_string());
            i += 2;
            continue;
        }
        if !c.is_whitespace() {
            out.push(c.to_string());
        }
        i += 1;
    }
    out
}

/// One source file of a crate's module tree.
#[derive(Debug)]
pub struct ModuleFile {
    pub path: PathBuf,
    /// Declared under `#[cfg(test)]` (itself or an ancestor).
    pub test: bool,
}

/// The module tree of the crate whose root file is `root` (`lib.rs` or `main.rs`), followed
/// from its `mod` declarations (`#[path]` included): module path → file.
pub fn module_tree(root: &Path) -> BTreeMap<Vec<String>, ModuleFile> {
    let mut tree = BTreeMap::new();
    let mut todo = vec![(Vec::new(), root.to_path_buf(), false)];
    while let Some((module, path, test)) = todo.pop() {
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for decl in mod_declarations(&code_only(&text)) {
            let file = child_file(&path, &decl);
            let mut child = module.clone();
            child.push(decl.name);
            todo.push((child, file, test || decl.test));
        }
        tree.insert(module, ModuleFile { path, test });
    }
    tree
}

/// A `mod name;` line with its attributes.
pub struct ModDecl {
    pub name: String,
    pub path_attr: Option<String>,
    pub test: bool,
}

/// The out-of-line `mod` declarations of a file (already [`code_only`]); `#[path = "…"]`'s
/// string is read from the raw attribute, which [`code_only`] empties, so it is re-read here.
fn mod_declarations(code: &str) -> Vec<ModDecl> {
    let mut out = Vec::new();
    let (mut test, mut path_attr) = (false, None);
    for line in code.lines() {
        let t = line.trim();
        if t == "#[cfg(test)]" {
            test = true;
            continue;
        }
        if t.starts_with("#[path") {
            path_attr = Some(String::new());
            continue;
        }
        if t.starts_with("#[") {
            continue;
        }
        let decl = t
            .strip_prefix("pub(crate) ")
            .or(t.strip_prefix("pub "))
            .unwrap_or(t);
        if let Some(name) = decl.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
            out.push(ModDecl {
                name: name.trim().to_string(),
                path_attr: path_attr.take(),
                test,
            });
        }
        test = false;
        path_attr = None;
    }
    out
}

/// Where `decl`, declared in `parent`, lives on disk.
fn child_file(parent: &Path, decl: &ModDecl) -> PathBuf {
    let dir = parent.parent().expect("a source file has a folder");
    if decl.path_attr.is_some() {
        // The attribute's string is gone from code_only's text: read it from the raw file.
        let raw = std::fs::read_to_string(parent).unwrap();
        let lines: Vec<&str> = raw.lines().collect();
        let at = lines
            .iter()
            .position(|l| {
                let t = l.trim();
                t.ends_with(&format!("mod {};", decl.name))
            })
            .expect("the declaration");
        let attr = lines[..at]
            .iter()
            .rev()
            .find(|l| l.trim().starts_with("#[path"))
            .expect("the path attribute");
        let file = attr.split('"').nth(1).expect("a quoted path");
        return dir.join(file);
    }
    let stem = parent.file_stem().unwrap().to_string_lossy();
    let base = if ["lib", "main", "mod"].contains(&stem.as_ref()) {
        dir.to_path_buf()
    } else {
        dir.join(stem.as_ref())
    };
    let flat = base.join(format!("{}.rs", decl.name));
    if flat.is_file() {
        flat
    } else {
        base.join(&decl.name).join("mod.rs")
    }
}

/// The functions in `code` (already [`code_only`]) longer than `max` lines: (first line, lines).
pub fn long_functions(code: &str, max: usize) -> Vec<(usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut long = Vec::new();
    for (start, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        let t = t
            .strip_prefix("pub(crate) ")
            .or(t.strip_prefix("pub(super) "))
            .or(t.strip_prefix("pub "))
            .unwrap_or(t);
        let t = t.strip_prefix("const ").unwrap_or(t);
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
