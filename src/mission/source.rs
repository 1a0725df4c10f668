//! Where a problem is: field paths, their place in the file, and the messages a person reads.
//!
//! A [`Diagnostic`] names a field by its path (`operators[1].handover.min`), says what is
//! wrong and how to fix it; [`Source`] finds the path's line and column in the TOML text so
//! that every message reads `file:line:col: field: what` followed by `  fix: ...`.

use super::raw::Keys;
use crate::text::{did_you_mean, line_col};
use std::fmt;
use std::ops::Range;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// One step of a field path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seg {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// A field path such as `operators[1].handover.min`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FieldPath(pub Vec<Seg>);

impl FieldPath {
    /// The path of a top-level key.
    pub fn root(key: &str) -> Self {
        FieldPath(vec![Seg::Key(key.to_string())])
    }

    /// This path followed by a key.
    pub fn key(&self, key: &str) -> Self {
        let mut v = self.0.clone();
        v.push(Seg::Key(key.to_string()));
        FieldPath(v)
    }

    /// This path followed by an array index.
    pub fn index(&self, i: usize) -> Self {
        let mut v = self.0.clone();
        v.push(Seg::Index(i));
        FieldPath(v)
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// A problem in a mission file.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// The field at fault (empty for the file as a whole).
    pub path: FieldPath,
    /// Line and column (1-based) of the field, when known.
    pub at: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
    /// How to fix it, when there is a clear fix.
    pub fix: Option<String>,
}

impl Diagnostic {
    /// A problem at `path` with a message and no fix yet.
    pub fn new(path: FieldPath, message: impl Into<String>) -> Self {
        Diagnostic {
            path,
            at: None,
            message: message.into(),
            fix: None,
        }
    }

    /// The same problem with a suggested fix.
    pub fn fix(mut self, fix: impl Into<String>) -> Self {
        self.fix = Some(fix.into());
        self
    }

    /// Renders the diagnostic as `file:line:col: field: message` plus the fix line.
    pub fn render(&self, file: &str) -> String {
        let mut out = String::from(file);
        if let Some((line, col)) = self.at {
            out.push_str(&format!(":{line}:{col}"));
        }
        out.push_str(": ");
        if !self.path.0.is_empty() {
            out.push_str(&format!("{}: ", self.path));
        }
        out.push_str(&self.message);
        if let Some(fix) = &self.fix {
            out.push_str("\n  fix: ");
            out.push_str(fix);
        }
        out
    }
}

/// The TOML text with its parsed span tree, for locating fields.
pub struct Source<'a> {
    text: &'a str,
    tree: Spanned<DeTable<'a>>,
    /// The same tree as a value, for walks that treat tables and arrays alike.
    root: DeValue<'a>,
}

impl<'a> Source<'a> {
    /// Parses `text` as TOML, keeping spans.
    ///
    /// # Errors
    /// A TOML syntax error, as a diagnostic with its line and column.
    pub fn parse(text: &'a str) -> Result<Self, Diagnostic> {
        match DeTable::parse(text) {
            Ok(tree) => {
                let root = DeValue::Table(tree.get_ref().clone());
                Ok(Source { text, tree, root })
            }
            Err(e) => {
                let mut d = Diagnostic::new(
                    FieldPath::default(),
                    format!("not valid TOML: {}", e.message().trim()),
                );
                d.at = e.span().map(|s| line_col(text, s.start));
                Err(d)
            }
        }
    }

    /// Line and column (1-based) of the deepest part of `path` found in the file.
    pub fn locate(&self, path: &FieldPath) -> (usize, usize) {
        let mut span = self.tree.span();
        let mut table: Option<&DeTable<'a>> = Some(self.tree.get_ref());
        let mut value: Option<&Spanned<DeValue<'a>>> = None;
        for seg in &path.0 {
            let next = match (seg, table, value) {
                (Seg::Key(k), Some(t), _) => t.get(k.as_str()),
                (Seg::Index(i), _, Some(v)) => match v.get_ref() {
                    DeValue::Array(a) => a.get(*i),
                    _ => None,
                },
                _ => None,
            };
            let Some(v) = next else { break };
            span = v.span();
            value = Some(v);
            table = match v.get_ref() {
                DeValue::Table(t) => Some(t),
                _ => None,
            };
        }
        line_col(self.text, span.start)
    }

    /// The path of the innermost field at byte `offset`.
    ///
    /// Values written inline span their text; a `[header]` table or `[[array]]` element spans
    /// only its header, so it is taken to extend to the next header after it.
    pub fn path_at(&self, offset: usize) -> FieldPath {
        fn pick<'v, 'a: 'v>(
            entries: impl Iterator<Item = (Seg, usize, &'v Spanned<DeValue<'a>>)>,
            offset: usize,
        ) -> Option<(Seg, &'v Spanned<DeValue<'a>>)> {
            let mut best: Option<(usize, Seg, &Spanned<DeValue<'a>>)> = None;
            for (seg, start, v) in entries {
                if v.span().contains(&offset) {
                    return Some((seg, v));
                }
                let block = matches!(v.get_ref(), DeValue::Table(_) | DeValue::Array(_));
                if block && start <= offset && best.as_ref().is_none_or(|b| start > b.0) {
                    best = Some((start, seg, v));
                }
            }
            best.map(|(_, s, v)| (s, v))
        }
        let mut path = FieldPath::default();
        let mut current: &DeValue<'a> = &self.root;
        loop {
            let next = match current {
                DeValue::Table(t) => pick(
                    t.iter()
                        .map(|(k, v)| (Seg::Key(k.get_ref().to_string()), k.span().start, v)),
                    offset,
                ),
                DeValue::Array(a) => pick(
                    a.iter()
                        .enumerate()
                        .map(|(i, v)| (Seg::Index(i), v.span().start, v)),
                    offset,
                ),
                _ => None,
            };
            let Some((seg, v)) = next else { return path };
            path.0.push(seg);
            current = v.get_ref();
        }
    }

    /// Line and column of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        line_col(self.text, offset)
    }

    /// Every key the format does not know, with a "did you mean" where one is close.
    pub fn unknown_keys(&self, schema: &Keys) -> Vec<(FieldPath, Diagnostic)> {
        let mut out = Vec::new();
        walk_table(
            self.text,
            self.tree.get_ref(),
            schema,
            &FieldPath::default(),
            &mut out,
        );
        out
    }
}

fn walk_table(
    text: &str,
    table: &DeTable<'_>,
    schema: &Keys,
    path: &FieldPath,
    out: &mut Vec<(FieldPath, Diagnostic)>,
) {
    let Keys::Table(known) = schema else { return };
    for (key, value) in table.iter() {
        let name: &str = key.get_ref();
        let here = path.key(name);
        match known.iter().find(|(k, _)| *k == name) {
            Some((_, sub)) => walk_value(text, value.get_ref(), sub, &here, out),
            None => {
                let place = if path.0.is_empty() {
                    "at the top level".to_string()
                } else {
                    format!("in {path}")
                };
                let mut d = Diagnostic::new(here.clone(), format!("unknown key `{name}` {place}"));
                d.at = Some(line_col(text, key.span().start));
                let names: Vec<&str> = known.iter().map(|(k, _)| *k).collect();
                d = match did_you_mean(name, &names) {
                    Some(s) => d.fix(format!("did you mean `{s}`?")),
                    None => d.fix(format!("the keys allowed here are: {}", names.join(", "))),
                };
                out.push((here, d));
            }
        }
    }
}

fn walk_value(
    text: &str,
    value: &DeValue<'_>,
    schema: &Keys,
    path: &FieldPath,
    out: &mut Vec<(FieldPath, Diagnostic)>,
) {
    match (value, schema) {
        (DeValue::Table(t), Keys::Table(_)) => walk_table(text, t, schema, path, out),
        (DeValue::Array(items), Keys::Array(elem)) => {
            for (i, item) in items.iter().enumerate() {
                walk_value(text, item.get_ref(), elem, &path.index(i), out);
            }
        }
        _ => {}
    }
}

/// A byte range, for callers that carry serde spans.
pub type Span = Range<usize>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_print_like_toml_accessors() {
        let p = FieldPath::root("operators")
            .index(1)
            .key("handover")
            .key("min");
        assert_eq!(p.to_string(), "operators[1].handover.min");
    }

    #[test]
    fn locates_nested_fields() {
        let text = "[timing]\nhorizon = 3\n\n[[operators]]\nname = \"a\"\n[[operators]]\nname = \"b\"\nhandover = { min = [0, 0, 0], max = [1, 1, 1] }\n";
        let s = Source::parse(text).unwrap();
        assert_eq!(s.locate(&FieldPath::root("timing").key("horizon")).0, 2);
        let p = FieldPath::root("operators")
            .index(1)
            .key("handover")
            .key("max");
        assert_eq!(s.locate(&p), (8, 37));
    }
}
