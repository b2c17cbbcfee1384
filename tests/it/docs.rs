//! The documentation a user reads first: the README's length, every relative link and image
//! of the README and the docs resolving (files and heading anchors), and no sentence about
//! earlier versions of the code.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown files a user reads: the README, CONTRIBUTING.md, docs/*.md and the fabric
/// files' README.
fn documents() -> Vec<PathBuf> {
    let root = root();
    let mut files = vec![
        root.join("README.md"),
        root.join("CONTRIBUTING.md"),
        root.join("assets/fabrics/README.md"),
    ];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/ is readable")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The text outside fenced code blocks, line by line with line numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push((i + 1, line));
        }
    }
    out
}

/// Link targets `[..](target)` and `![..](target)` of one line, outside inline code.
fn link_targets(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut code = false;
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '`' {
            code = !code;
        } else if !code && chars[i] == ']' && chars.get(i + 1) == Some(&'(') {
            let rest: String = chars[i + 2..].iter().collect();
            if let Some(end) = rest.find(')') {
                out.push(rest[..end].trim().to_string());
                i += 2 + end;
            }
        }
        i += 1;
    }
    out
}

/// GitHub's anchor of a heading: lower case, spaces to '-', other punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a Markdown file's headings (a repeated heading's as GitHub numbers them).
fn anchors(path: &Path) -> HashSet<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut seen = HashSet::new();
    for (_, line) in prose_lines(&text) {
        let Some(heading) = line.strip_prefix('#') else {
            continue;
        };
        let base = slug(heading.trim_start_matches('#'));
        let mut anchor = base.clone();
        let mut n = 0;
        while seen.contains(&anchor) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
        seen.insert(anchor);
    }
    seen
}

#[test]
fn the_readme_is_short() {
    let text = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let lines = text.lines().count();
    assert!(lines <= 200, "README.md has {lines} lines (at most 200)");
}

#[test]
fn every_link_and_image_of_the_docs_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    let mut headings: std::collections::HashMap<PathBuf, HashSet<String>> = Default::default();
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).expect("a readable document");
        let dir = doc.parent().expect("a document's folder");
        for (line_no, line) in prose_lines(&text) {
            for target in link_targets(line) {
                if target.contains("://") || target.starts_with("mailto:") {
                    continue;
                }
                checked += 1;
                let (file, anchor) = match target.split_once('#') {
                    Some((f, a)) => (f, Some(a)),
                    None => (target.as_str(), None),
                };
                let path = if file.is_empty() {
                    doc.clone()
                } else {
                    dir.join(file)
                };
                let name = format!("{}:{line_no}: {target}", doc.display());
                if !path.exists() {
                    broken.push(format!("{name}: no such file"));
                    continue;
                }
                if let Some(anchor) = anchor {
                    let known = headings
                        .entry(path.clone())
                        .or_insert_with(|| anchors(&path));
                    if !known.contains(anchor) {
                        broken.push(format!("{name}: no heading with that anchor"));
                    }
                }
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} links found: is the parser right?"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_docs_describe_what_is_not_its_history() {
    let phrases = [
        "first round",
        "second round",
        "third round",
        "fourth round",
        "fifth round",
        "sixth round",
        "seventh round",
        "round's",
        "slow day",
        "loaded day",
        "fast spell",
        "slow spell",
        "earlier version",
        "the old fit",
        "first version",
    ];
    let mut found = Vec::new();
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).expect("a readable document");
        for (line_no, line) in text.lines().enumerate() {
            let lower = line.to_lowercase();
            for p in phrases {
                if lower.contains(p) {
                    found.push(format!("{}:{}: {p}", doc.display(), line_no + 1));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "history in the docs:\n{}",
        found.join("\n")
    );
}

#[test]
fn slugs_follow_github() {
    assert_eq!(slug(" render"), "render");
    assert_eq!(slug(" bench frame"), "bench-frame");
    assert_eq!(
        slug(" §3.8 Cost of the shade pass"),
        "38-cost-of-the-shade-pass"
    );
    assert_eq!(
        slug(" Sources of the map (`--sources`)"),
        "sources-of-the-map---sources"
    );
    assert_eq!(
        link_targets("see [a](x.md#b) and `[c](no)` and ![i](p.png)"),
        ["x.md#b", "p.png"]
    );
}
