//! The user's pages hold together: `README.md` and every `docs/*.md`.
//!
//! Three rules, read outside code (fenced blocks and inline code spans are skipped, so an STL
//! example such as `always[0,2](x >= 1)` is not taken for a link):
//!
//! 1. **Every relative link resolves.** Each Markdown link `[text](target)` whose target has no
//!    scheme (`https:`, `mailto:`, ...) and is not a bare `#anchor` names a file, relative to
//!    the page, that exists (a `#section` after the path is ignored).
//! 2. **A citation of the semantics links to it.** A block that says "semantics page" or
//!    "mission semantics" (any case, across a line break too) holds a link to `semantics.md`.
//!    A block is a run of lines between blank lines, and every heading, list item and table
//!    row starts a block of its own, so one link cannot cover a whole list or table.
//!    `docs/semantics.md` itself is exempt.
//! 3. **No page cites files users never see**: nothing names `shared/spec` or
//!    `mission-semantics.md`; the project's own statement is `docs/semantics.md`.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `README.md` and every `docs/*.md`, sorted.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// The page's prose lines (1-based line numbers): fenced code blocks dropped, inline code
/// spans blanked.
fn prose(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            out.push((i + 1, String::new()));
            continue;
        }
        if fenced {
            out.push((i + 1, String::new()));
            continue;
        }
        let mut kept = String::new();
        for (k, part) in line.split('`').enumerate() {
            // Even parts are outside backquotes.
            if k % 2 == 0 {
                kept.push_str(part);
            } else {
                kept.push_str(&" ".repeat(part.len() + 2));
            }
        }
        out.push((i + 1, kept));
    }
    out
}

/// The targets of the Markdown links `[text](target)` in `line`.
fn links(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        match after.find(')') {
            Some(j) => {
                out.push(after[..j].trim().to_string());
                rest = &after[j + 1..];
            }
            None => break,
        }
    }
    out
}

/// Whether `target` is a link to another page or file of the repository.
fn is_relative(target: &str) -> bool {
    !(target.is_empty()
        || target.starts_with('#')
        || target.contains("://")
        || target.starts_with("mailto:"))
}

/// Whether a line starts a block of its own: a heading, a list item, a table row.
fn starts_block(line: &str) -> bool {
    let t = line.trim_start();
    let numbered = t
        .split_once(". ")
        .is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    t.starts_with('#')
        || t.starts_with('|')
        || t.starts_with("- ")
        || t.starts_with("* ")
        || numbered
}

/// The page's blocks (rule 2): the first line number and the lines joined by spaces.
fn blocks(lines: &[(usize, String)]) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut open = false;
    for (n, l) in lines {
        if l.trim().is_empty() {
            open = false;
            continue;
        }
        if !open || starts_block(l) {
            out.push((*n, String::new()));
            open = true;
        }
        let b = out.last_mut().expect("a block is open");
        b.1.push(' ');
        b.1.push_str(l.trim());
    }
    out
}

/// Every problem of one page, as `file:line: what`.
fn problems(page: &Path, text: &str) -> Vec<String> {
    let name = page
        .strip_prefix(root())
        .unwrap_or(page)
        .display()
        .to_string();
    let dir = page.parent().expect("a page has a folder");
    let lines = prose(text);
    let mut out = Vec::new();
    for (n, l) in &lines {
        for t in links(l).into_iter().filter(|t| is_relative(t)) {
            let path = t.split('#').next().unwrap_or_default();
            if !dir.join(path).exists() {
                out.push(format!("{name}:{n}: the link `{t}` names no file"));
            }
        }
    }
    if name != "docs/semantics.md" {
        for (n, b) in blocks(&lines) {
            let words = b.split_whitespace().collect::<Vec<_>>().join(" ");
            let lower = words.to_lowercase();
            let cites = lower.contains("semantics page") || lower.contains("mission semantics");
            let linked = links(&words).iter().any(|t| {
                t.split('#')
                    .next()
                    .is_some_and(|p| p.ends_with("semantics.md"))
            });
            if cites && !linked {
                out.push(format!(
                    "{name}:{n}: cites the mission semantics without a link to semantics.md"
                ));
            }
        }
    }
    for (i, line) in text.lines().enumerate() {
        if line.contains("shared/spec") || line.contains("mission-semantics.md") {
            out.push(format!(
                "{name}:{}: names a file outside the repository; link docs/semantics.md",
                i + 1
            ));
        }
    }
    out
}

#[test]
fn every_link_resolves_and_every_citation_of_the_semantics_links_to_it() {
    let mut all = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        all.extend(problems(&page, &text));
    }
    assert!(all.is_empty(), "{}", all.join("\n"));
}

#[test]
fn the_rules_catch_what_they_are_for() {
    let page = root().join("docs/example.md");
    let ok = "See [the mission\nsemantics](semantics.md) and `always[0,2](x)`.\n\n\
              ```text\n[a](missing.md)\n```\n";
    assert_eq!(problems(&page, ok), Vec::<String>::new());
    let broken = "Read [this](no-such-page.md#top).\n";
    assert_eq!(problems(&page, broken).len(), 1);
    let unlinked = "- as the semantics page says\n- [the mission semantics](semantics.md)\n";
    let p = problems(&page, unlinked);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].starts_with("docs/example.md:1:"), "{p:?}");
    assert_eq!(problems(&page, "see shared/spec/x\n").len(), 1);
}
