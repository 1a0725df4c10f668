//! The house (`docs/architecture.md`): every edge between the library's modules is an allowed
//! one, or one of the few listed for removal. A source scan: every `crate::MODULE` path outside
//! comments and test modules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Which modules each may use (the table of `docs/architecture.md`).
const ALLOWED: &[(&str, &[&str])] = &[
    ("stl", &[]),
    ("mission", &[]),
    ("spec", &["mission", "stl"]),
    ("tour", &["mission"]),
    ("traj", &["mission", "spec", "stl", "tour"]),
    ("monitor", &["mission", "spec", "traj"]),
    ("link", &[]),
    ("autopilot", &["link"]),
    ("flightlog", &["exit", "mission", "spec", "traj", "monitor"]),
    (
        "flight",
        &[
            "autopilot",
            "exit",
            "flightlog",
            "mission",
            "monitor",
            "spec",
            "traj",
        ],
    ),
    ("plot", &["flightlog", "mission", "spec", "traj"]),
    ("sim", &["link"]),
    ("exit", &[]),
];

/// Edges in the code today that the house does not allow ("Edges to remove").
const TO_REMOVE: &[(&str, &str)] = &[
    ("sim", "mission"),
    ("flight", "link"),
    ("flightlog", "monitor"),
    ("plot", "traj"),
];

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
        if from == "main" || from == "lib" {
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
    let allowed: BTreeMap<&str, BTreeSet<&str>> = ALLOWED
        .iter()
        .map(|(m, to)| (*m, to.iter().copied().collect()))
        .collect();
    let found = edges();
    let mut bad = Vec::new();
    for ((from, to), at) in &found {
        let Some(ok) = allowed.get(from.as_str()) else {
            bad.push(format!(
                "{from} is not in docs/architecture.md's table ({at})"
            ));
            continue;
        };
        if !ok.contains(to.as_str()) && !TO_REMOVE.contains(&(from.as_str(), to.as_str())) {
            bad.push(format!("{from} -> {to} at {at}"));
        }
    }
    assert!(
        bad.is_empty(),
        "edges the house does not allow:\n{}",
        bad.join("\n")
    );
    // An edge listed for removal that is gone must leave the list too.
    for (from, to) in TO_REMOVE {
        assert!(
            found.contains_key(&(from.to_string(), to.to_string())),
            "{from} -> {to} is gone: delete it from TO_REMOVE and docs/architecture.md"
        );
    }
}

#[test]
fn the_architecture_page_lists_every_module_of_the_library() {
    let page =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md"))
            .unwrap();
    for (m, to) in ALLOWED {
        let row = page
            .lines()
            .find(|l| l.starts_with(&format!("| `{m}` |")))
            .unwrap_or_else(|| panic!("docs/architecture.md has no row for {m}"));
        for t in *to {
            assert!(
                row.contains(&format!("`{t}`")),
                "{m}'s row lacks {t}: {row}"
            );
        }
    }
    for (from, to) in TO_REMOVE {
        assert!(
            page.contains(&format!("`{from}` → `{to}`")),
            "docs/architecture.md does not list {from} -> {to} for removal"
        );
    }
}
