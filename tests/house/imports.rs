//! Which file of a crate uses which: every `use` leaf and every inline `crate::`, `super::` or
//! `self::` path, resolved through re-exports to the file that defines the item. A `pub use`
//! is a front door, not a use: it is followed when resolving, never an edge of its own.

use std::collections::{BTreeMap, BTreeSet};

use super::source::{ModuleFile, code_only, tokens, without_test_modules};

type Module = Vec<String>;

/// What one file defines and names.
#[derive(Default)]
struct FileFacts {
    /// Items defined here (functions, types, constants, modules, macros).
    items: BTreeSet<String>,
    /// Re-exported and imported names: local name → path.
    imports: BTreeMap<String, Vec<String>>,
    /// Paths this file uses (not counting its `pub use` re-exports).
    used: Vec<Vec<String>>,
    /// `#[macro_export]` macros defined here: they are named at the crate root.
    exported_macros: BTreeSet<String>,
}

const ITEM_KEYWORDS: [&str; 9] = [
    "fn", "struct", "enum", "trait", "type", "const", "static", "union", "mod",
];

fn is_ident(t: &str) -> bool {
    t.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

fn facts(tokens: &[String]) -> FileFacts {
    let mut f = FileFacts::default();
    let mut i = 0;
    while i < tokens.len() {
        let t = tokens[i].as_str();
        if t == "use" {
            let end = (i..tokens.len())
                .find(|&j| tokens[j] == ";")
                .unwrap_or(tokens.len());
            let public = is_public(tokens, i);
            for leaf in use_leaves(&tokens[i + 1..end]) {
                let (path, alias) = leaf;
                if !public {
                    f.used.push(path.clone());
                }
                if let Some(alias) = alias {
                    f.imports.insert(alias, path);
                }
            }
            i = end + 1;
            continue;
        }
        if ITEM_KEYWORDS.contains(&t) && tokens.get(i + 1).is_some_and(|n| is_ident(n)) {
            f.items.insert(tokens[i + 1].clone());
        }
        let macro_name = tokens
            .get(i + 2)
            .filter(|_| t == "macro_rules" && tokens[i + 1] == "!");
        if let Some(name) = macro_name {
            f.items.insert(name.clone());
            if i >= 2 && tokens[i - 2] == "macro_export" {
                f.exported_macros.insert(name.clone());
            }
        }
        // An inline path: `crate::`, `super::`, `self::` or a child module's or import's name
        // (the resolver drops those into other crates).
        let starts_path = is_ident(t) && (i == 0 || tokens[i - 1] != "::");
        if starts_path && tokens.get(i + 1).is_some_and(|n| n == "::") {
            let mut path = vec![t.to_string()];
            let mut j = i + 1;
            while j + 1 < tokens.len() && tokens[j] == "::" && is_ident(&tokens[j + 1]) {
                path.push(tokens[j + 1].clone());
                j += 2;
            }
            if path.len() > 1 {
                f.used.push(path);
            }
            i = j;
            continue;
        }
        i += 1;
    }
    f
}

/// `use` at `tokens[at]` is `pub` or `pub(…)`.
fn is_public(tokens: &[String], at: usize) -> bool {
    if at >= 1 && tokens[at - 1] == "pub" {
        return true;
    }
    at >= 2 && tokens[at - 1] == ")" && {
        let open = (0..at).rev().find(|&k| tokens[k] == "(");
        open.is_some_and(|k| k >= 1 && tokens[k - 1] == "pub")
    }
}

/// The leaves of a use tree: (path, the name it binds; `None` for a glob).
pub fn use_leaves(tree: &[String]) -> Vec<(Vec<String>, Option<String>)> {
    let mut out = Vec::new();
    leaves(tree, &[], &mut out);
    out
}

fn leaves(tree: &[String], prefix: &[String], out: &mut Vec<(Vec<String>, Option<String>)>) {
    let mut path = prefix.to_vec();
    let mut i = 0;
    while i < tree.len() {
        match tree[i].as_str() {
            "::" => i += 1,
            "{" => {
                let close = matching(tree, i);
                for part in split_top_level(&tree[i + 1..close]) {
                    leaves(part, &path, out);
                }
                return;
            }
            "*" => {
                out.push((path, None));
                return;
            }
            "as" => {
                let alias = tree.get(i + 1).cloned().filter(|a| a != "_");
                out.push((path, alias));
                return;
            }
            "self" if i > 0 || !prefix.is_empty() => i += 1,
            t => {
                path.push(t.to_string());
                i += 1;
            }
        }
    }
    let name = path.last().cloned();
    if !path.is_empty() {
        out.push((path, name));
    }
}

fn matching(tree: &[String], open: usize) -> usize {
    let mut depth = 0;
    for (k, t) in tree.iter().enumerate().skip(open) {
        match t.as_str() {
            "{" => depth += 1,
            "}" => {
                depth -= 1;
                if depth == 0 {
                    return k;
                }
            }
            _ => {}
        }
    }
    tree.len()
}

fn split_top_level(tree: &[String]) -> Vec<&[String]> {
    let (mut parts, mut depth, mut start) = (Vec::new(), 0, 0);
    for (k, t) in tree.iter().enumerate() {
        match t.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "," if depth == 0 => {
                parts.push(&tree[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    parts.push(&tree[start..]);
    parts.into_iter().filter(|p| !p.is_empty()).collect()
}

/// The crate's file graph: module → the modules whose files its (non-test) code uses.
pub fn file_graph(tree: &BTreeMap<Module, ModuleFile>) -> BTreeMap<Module, BTreeSet<Module>> {
    file_uses(tree)
        .into_iter()
        .map(|(m, uses)| (m, uses.into_keys().collect()))
        .collect()
}

/// What each file uses of the others: module → (module used → the paths it names there, as
/// written in the using file).
pub fn file_uses(
    tree: &BTreeMap<Module, ModuleFile>,
) -> BTreeMap<Module, BTreeMap<Module, BTreeSet<String>>> {
    let facts: BTreeMap<Module, FileFacts> = tree
        .iter()
        .filter(|(_, f)| !f.test)
        .map(|(m, f)| {
            let text = std::fs::read_to_string(&f.path).unwrap();
            let code = without_test_modules(&code_only(&text));
            (m.clone(), facts(&tokens(&code)))
        })
        .collect();
    let resolver = Resolver { facts: &facts };
    facts
        .iter()
        .map(|(m, f)| {
            let mut uses: BTreeMap<Module, BTreeSet<String>> = BTreeMap::new();
            for p in &f.used {
                let Some(t) = resolver.resolve(m, p, 0) else {
                    continue;
                };
                if &t != m && facts.contains_key(&t) {
                    uses.entry(t).or_default().insert(p.join("::"));
                }
            }
            (m.clone(), uses)
        })
        .collect()
}

struct Resolver<'a> {
    facts: &'a BTreeMap<Module, FileFacts>,
}

impl Resolver<'_> {
    /// The module whose file defines what `path`, named in module `from`, names; `None` for
    /// another crate's item or the standard library's.
    fn resolve(&self, from: &Module, path: &[String], depth: usize) -> Option<Module> {
        let (mut module, rest) = self.anchor(from, path)?;
        let mut rest = rest.as_slice();
        while let Some(first) = rest.first() {
            let mut child = module.clone();
            child.push(first.clone());
            if !self.facts.contains_key(&child) {
                break;
            }
            module = child;
            rest = &rest[1..];
        }
        let Some(name) = rest.first() else {
            return Some(module);
        };
        let facts = self.facts.get(&module)?;
        if facts.items.contains(name) || depth > 16 {
            return Some(module);
        }
        if module.is_empty() {
            let exported = self
                .facts
                .iter()
                .find(|(_, f)| f.exported_macros.contains(name));
            if let Some((m, _)) = exported {
                return Some(m.clone());
            }
        }
        match facts.imports.get(name) {
            Some(target) => {
                let mut full = target.clone();
                full.extend_from_slice(&rest[1..]);
                self.resolve(&module, &full, depth + 1).or(Some(module))
            }
            None => Some(module),
        }
    }

    /// The module a path starts from and the segments after it; `None` for a path into
    /// another crate.
    fn anchor(&self, from: &Module, path: &[String]) -> Option<(Module, Vec<String>)> {
        let first = path.first()?;
        match first.as_str() {
            "crate" => Some((Vec::new(), path[1..].to_vec())),
            "self" | "super" => {
                let mut module = from.clone();
                let mut k = 0;
                while k < path.len() && (path[k] == "self" || path[k] == "super") {
                    if path[k] == "super" {
                        module.pop();
                    }
                    k += 1;
                }
                Some((module, path[k..].to_vec()))
            }
            _ => {
                // A 2018 path: a child module, an item or import of this file, or another crate.
                let mut child = from.clone();
                child.push(first.clone());
                let local = self
                    .facts
                    .get(from)
                    .is_some_and(|f| f.items.contains(first) || f.imports.contains_key(first));
                (self.facts.contains_key(&child) || local).then(|| (from.clone(), path.to_vec()))
            }
        }
    }
}

/// The cycles of `graph`: its strongly connected components of more than one module.
pub fn cycles<N: Ord + Clone>(graph: &BTreeMap<N, BTreeSet<N>>) -> Vec<Vec<N>> {
    let reaches = |from: &N| -> BTreeSet<N> {
        let (mut seen, mut todo) = (BTreeSet::new(), vec![from.clone()]);
        while let Some(m) = todo.pop() {
            for n in graph.get(&m).into_iter().flatten() {
                if seen.insert(n.clone()) {
                    todo.push(n.clone());
                }
            }
        }
        seen
    };
    let reach: BTreeMap<&N, BTreeSet<N>> = graph.keys().map(|m| (m, reaches(m))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for m in graph.keys() {
        if done.contains(m) || !reach[m].contains(m) {
            continue;
        }
        let component: Vec<N> = graph
            .keys()
            .filter(|n| reach[m].contains(*n) && reach[*n].contains(m))
            .cloned()
            .collect();
        done.extend(component.iter().cloned());
        out.push(component);
    }
    out
}
