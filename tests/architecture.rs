//! The house (`docs/architecture.md`): every edge between the library's modules is an allowed
//! one, or one of the few listed for removal. A source scan: every `crate::MODULE` path outside
//! comments and test modules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The page the house is written on: its module table is the list of allowed edges.
fn page() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md"))
        .unwrap()
}

/// The backquoted words of a table cell.
fn names(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// Which modules each may use: the rows `| \`module\` | its job | may use |` of the page.
fn allowed(page: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut out = BTreeMap::new();
    for line in page.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // ["", module, job, may use, ""]
        if cells.len() == 5 && cells[1].starts_with('`') && !cells[1].contains('→') {
            let m = names(cells[1]);
            if m.len() == 1 {
                out.insert(m[0].clone(), names(cells[3]).into_iter().collect());
            }
        }
    }
    out
}

/// Edges in the code today that the house does not allow: the rows `| \`a\` → \`b\` | ...`
/// of the page's "Edges to remove".
fn to_remove(page: &str) -> BTreeSet<(String, String)> {
    page.lines()
        .filter(|l| l.starts_with("| `") && l.contains("` → `"))
        .filter_map(|l| {
            let n = names(l.split('|').nth(1)?);
            Some((n.first()?.clone(), n.get(1)?.clone()))
        })
        .collect()
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The edges of the library: `from -> to -> first place seen`.
fn edges() -> BTreeMap<(String, String), String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut out = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let from = first.trim_end_matches(".rs").to_string();
        // The binary (`main.rs` and its `cli`) uses the library through `handover::`.
        if from == "main" || from == "lib" || from == "cli" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap_or_default();
        for (n, line) in code.lines().enumerate() {
            let line = line.trim_start();
            if line.starts_with("//") {
                continue;
            }
            // `autopilot::link` is an edge to `link`, whatever re-exports it.
            let line = line.replace("autopilot::link", "link");
            for (i, _) in line.match_indices("crate::") {
                let rest = &line[i + "crate::".len()..];
                let to: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                    .collect();
                if !to.is_empty() && to != from {
                    out.entry((from.clone(), to))
                        .or_insert_with(|| format!("{}:{}", rel.display(), n + 1));
                }
            }
            if from != "link" && !line.contains("crate::") && line.contains("link::") {
                if let Some(pos) = line.find("link::") {
                    let before = &line[..pos];
                    if before.ends_with("super::") || before.ends_with("autopilot::") {
                        out.entry((from.clone(), "link".into()))
                            .or_insert_with(|| format!("{}:{}", rel.display(), n + 1));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn every_edge_between_modules_is_one_the_house_allows() {
    let page = page();
    let allowed = allowed(&page);
    let to_remove = to_remove(&page);
    let found = edges();
    let mut bad = Vec::new();
    for ((from, to), at) in &found {
        let Some(ok) = allowed.get(from) else {
            bad.push(format!(
                "{from} is not in docs/architecture.md's table ({at})"
            ));
            continue;
        };
        if !ok.contains(to) && !to_remove.contains(&(from.clone(), to.clone())) {
            bad.push(format!("{from} -> {to} at {at}"));
        }
    }
    assert!(
        bad.is_empty(),
        "edges the house does not allow:\n{}",
        bad.join("\n")
    );
    // The page shows every edge there is and nothing else: an allowed edge nobody uses, or one
    // listed for removal that is gone, leaves the page too.
    for (from, tos) in &allowed {
        for to in tos {
            assert!(
                found.contains_key(&(from.clone(), to.clone())),
                "{from} -> {to} is allowed but unused: delete it from docs/architecture.md"
            );
        }
    }
    for (from, to) in &to_remove {
        assert!(
            found.contains_key(&(from.clone(), to.clone())),
            "{from} -> {to} is gone: delete it from docs/architecture.md's edges to remove"
        );
    }
}

#[test]
fn the_architecture_page_lists_every_module_of_the_library() {
    let allowed = allowed(&page());
    let lib =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let modules: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').to_string())
        .collect();
    let listed: BTreeSet<String> = allowed.keys().cloned().collect();
    assert_eq!(
        modules, listed,
        "src/lib.rs's modules and docs/architecture.md's table"
    );
}

#[test]
fn the_binary_dispatches_and_uses_the_library_as_any_program_would() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let main = std::fs::read_to_string(src.join("main.rs")).unwrap();
    // `main.rs` is a dispatcher: one function, `main`, that hands each subcommand on.
    let fns: Vec<&str> = main
        .lines()
        .map(str::trim_start)
        .filter(|l| l.starts_with("fn ") || l.starts_with("pub fn ") || l.starts_with("async fn "))
        .collect();
    assert_eq!(
        fns,
        ["fn main() -> ExitCode {"],
        "main.rs holds more than main"
    );
    let mut files = vec![src.join("main.rs")];
    sources(&src.join("cli"), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim_start();
            assert!(
                line.starts_with("//") || !line.contains("crate::"),
                "{}:{}: the binary names a library module by crate:: ({line})",
                f.display(),
                n + 1
            );
        }
    }
}
