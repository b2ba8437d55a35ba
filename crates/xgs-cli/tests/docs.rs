//! The README and the guides in docs/: every relative link and anchor resolves, the README
//! stays a front page (≤ 300 lines) with the test command CI reads from it, and the guides
//! speak about the software, not about how it was made.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// README.md and every docs/*.md.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// The lines outside fenced code blocks.
fn prose(text: &str) -> Vec<&str> {
    let mut fenced = false;
    text.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect()
}

/// GitHub's anchor of a heading: lower case, spaces to '-', only letters, digits, '-' and '_'
/// kept; repeated headings get "-1", "-2", ….
fn anchors(text: &str) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::new();
    for l in prose(text) {
        let Some(h) = l.strip_prefix('#') else {
            continue;
        };
        let h = h.trim_start_matches('#').trim();
        let slug: String = h
            .to_lowercase()
            .chars()
            .filter_map(|c| match c {
                ' ' => Some('-'),
                c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
                _ => None,
            })
            .collect();
        let n = seen.entry(slug.clone()).or_insert(0);
        out.push(if *n == 0 {
            slug.clone()
        } else {
            format!("{slug}-{n}")
        });
        *n += 1;
    }
    out
}

/// The targets of the Markdown links (`[text](target)`, images too) outside code.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for l in prose(text) {
        // Inline code can hold "](" too: drop it first.
        let mut plain = String::new();
        for (i, part) in l.split('`').enumerate() {
            if i % 2 == 0 {
                plain.push_str(part);
            }
        }
        let mut rest = plain.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(j) = after.find(')') else { break };
            out.push(after[..j].trim().to_string());
            rest = &after[j..];
        }
    }
    out
}

#[test]
fn relative_links_and_anchors_resolve() {
    let mut bad = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in links(&text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with("mailto:")
            {
                continue;
            }
            checked += 1;
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let file = if path.is_empty() {
                page.clone()
            } else {
                page.parent().unwrap().join(path)
            };
            if !file.exists() {
                bad.push(format!("{}: {target}: no such file", page.display()));
                continue;
            }
            if let Some(a) = anchor {
                let t = std::fs::read_to_string(&file).unwrap_or_default();
                if !anchors(&t).iter().any(|h| h == a) {
                    bad.push(format!("{}: {target}: no such heading", page.display()));
                }
            }
        }
    }
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
    assert!(
        checked > 50,
        "only {checked} relative links found: is the parser right?"
    );
}

#[test]
fn the_readme_is_a_front_page_with_the_test_command() {
    let text = std::fs::read_to_string(root().join("README.md")).unwrap();
    let n = text.lines().count();
    assert!(n <= 300, "README.md has {n} lines; details belong in docs/");
    // What .ci/run extracts: the first ```bash block after the marker.
    let after = text
        .split_once("<!-- test-command -->")
        .expect("README has the test-command marker")
        .1;
    let block = after
        .split_once("```bash\n")
        .expect("a bash block follows the marker")
        .1
        .split_once("\n```")
        .unwrap()
        .0;
    assert!(
        !after.split_once("```bash\n").unwrap().0.contains("```"),
        "nothing fenced between the marker and the test command"
    );
    assert!(
        block.contains("cargo test --workspace") && block.contains("test-python.sh"),
        "{block}"
    );
}

#[test]
fn the_guides_speak_about_the_software() {
    let mut bad = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for (i, l) in text.lines().enumerate() {
            let low = l.to_lowercase();
            let issue_number = low
                .match_indices("issue ")
                .any(|(k, _)| low[k + 6..].starts_with(|c: char| c.is_ascii_digit()));
            if issue_number || low.contains("this session") || low.contains("issue's") {
                bad.push(format!("{}:{}: {l}", page.display(), i + 1));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "work history in the docs:\n{}",
        bad.join("\n")
    );
}

#[test]
fn anchors_follow_github() {
    assert_eq!(
        anchors("## Online SLAM: `xgs run`\n## What a run leaves in `--out`\n## A\n## A\n"),
        [
            "online-slam-xgs-run",
            "what-a-run-leaves-in---out",
            "a",
            "a-1"
        ]
    );
    assert_eq!(
        anchors("## Perceiver on TUM fr1/xyz (H100)"),
        ["perceiver-on-tum-fr1xyz-h100"]
    );
    assert_eq!(
        links("see [a](b.md#c) and `[x](y)` ![i](p.png)"),
        ["b.md#c", "p.png"]
    );
}
