//! The printer: a [`Formula`] back to text, every compound subformula in parentheses (so
//! that `parse(&print(f)) == f`), on one line or indented to a width.

use crate::stl::formula::{Formula, Interval, LinExpr, Predicate, VectorRef};
use std::fmt;

fn num(x: f64) -> String {
    format!("{x}")
}

fn linear(e: &LinExpr) -> String {
    let mut s = String::new();
    for (i, (c, name)) in e.terms.iter().enumerate() {
        let (neg, mag) = (c.is_sign_negative(), c.abs());
        let body = if mag == 1.0 {
            name.clone()
        } else {
            format!("{}*{name}", num(mag))
        };
        match (i, neg) {
            (0, false) => s.push_str(&body),
            (0, true) => s.push_str(&format!("-{body}")),
            (_, false) => s.push_str(&format!(" + {body}")),
            (_, true) => s.push_str(&format!(" - {body}")),
        }
    }
    if e.terms.is_empty() {
        s.push_str(&num(e.constant));
    } else if e.constant != 0.0 {
        let sign = if e.constant < 0.0 { " - " } else { " + " };
        s.push_str(&format!("{sign}{}", num(e.constant.abs())));
    }
    s
}

fn list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
    )
}

fn interval(iv: &Interval) -> String {
    format!("[{},{}]", num(iv.lo), num(iv.hi))
}

fn atom(p: &Predicate) -> String {
    match p {
        Predicate::Linear { lhs, cmp, rhs } => {
            format!("{} {} {}", linear(lhs), cmp.symbol(), linear(rhs))
        }
        Predicate::InBox {
            vector,
            lo,
            hi,
            yaw,
        } => {
            let v = match vector {
                VectorRef::Named(n) => n.clone(),
                VectorRef::Channels(c) => format!("[{}]", c.join(", ")),
            };
            let yaw = if *yaw != 0.0 {
                format!(", {}", num(*yaw))
            } else {
                String::new()
            };
            format!("in_box({v}, {}, {}{yaw})", list(lo), list(hi))
        }
    }
}

/// Prints a formula on one line in the text syntax.
pub fn print(f: &Formula) -> String {
    pretty(f, usize::MAX)
}

/// Prints a formula, breaking any compound subformula longer than `width` characters over
/// several indented lines. The result parses back to the same formula.
pub fn pretty(f: &Formula, width: usize) -> String {
    let mut out = String::new();
    write_node(f, width, 0, &mut out);
    out
}

fn write_node(f: &Formula, width: usize, indent: usize, out: &mut String) {
    let flat = flat(f);
    if flat.len() <= width.saturating_sub(indent) {
        out.push_str(&flat);
        return;
    }
    let pad = |n: usize| "  ".repeat(n);
    let none = String::new;
    let (open, parts, sep): (String, Vec<&Formula>, String) = match f {
        Formula::And(fs) => (none(), fs.iter().collect(), "and".into()),
        Formula::Or(fs) => (none(), fs.iter().collect(), "or".into()),
        Formula::Implies(a, b) => (none(), vec![a, b], "implies".into()),
        Formula::Until(iv, a, b) => (none(), vec![a, b], format!("until{}", interval(iv))),
        Formula::Not(g) => ("not ".into(), vec![g], none()),
        Formula::Next(g) => ("next ".into(), vec![g], none()),
        Formula::Always(iv, g) => (
            format!("always{} ", iv.as_ref().map_or(none(), interval)),
            vec![g],
            none(),
        ),
        Formula::Eventually(iv, g) => (
            format!("eventually{} ", iv.as_ref().map_or(none(), interval)),
            vec![g],
            none(),
        ),
        Formula::Once(iv, g) => (format!("once{} ", interval(iv)), vec![g], none()),
        Formula::Historically(iv, g) => (format!("historically{} ", interval(iv)), vec![g], none()),
        Formula::True | Formula::False | Formula::Atom(_) => {
            out.push_str(&flat);
            return;
        }
    };
    out.push('(');
    out.push_str(open.trim_end());
    for (i, p) in parts.iter().enumerate() {
        out.push('\n');
        out.push_str(&pad(indent + 1));
        if i > 0 && !sep.is_empty() {
            out.push_str(&sep);
            out.push(' ');
        }
        write_node(p, width, indent + 1, out);
    }
    out.push('\n');
    out.push_str(&pad(indent));
    out.push(')');
}

fn flat(f: &Formula) -> String {
    let join = |fs: &[Formula], sep: &str| {
        format!(
            "({})",
            fs.iter()
                .map(flat)
                .collect::<Vec<_>>()
                .join(&format!(" {sep} "))
        )
    };
    let opt = |iv: &Option<Interval>| iv.as_ref().map_or(String::new(), interval);
    match f {
        Formula::True => "true".into(),
        Formula::False => "false".into(),
        Formula::Atom(p) => atom(p),
        Formula::Not(g) => format!("(not {})", flat(g)),
        Formula::And(fs) => join(fs, "and"),
        Formula::Or(fs) => join(fs, "or"),
        Formula::Implies(a, b) => format!("({} implies {})", flat(a), flat(b)),
        Formula::Always(iv, g) => format!("(always{} {})", opt(iv), flat(g)),
        Formula::Eventually(iv, g) => format!("(eventually{} {})", opt(iv), flat(g)),
        Formula::Until(iv, a, b) => format!("({} until{} {})", flat(a), interval(iv), flat(b)),
        Formula::Next(g) => format!("(next {})", flat(g)),
        Formula::Once(iv, g) => format!("(once{} {})", interval(iv), flat(g)),
        Formula::Historically(iv, g) => format!("(historically{} {})", interval(iv), flat(g)),
    }
}

impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&print(self))
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse;
    use super::*;

    #[test]
    fn printed_formulas_parse_back_to_themselves() {
        for text in [
            "always[0,23](x >= -3.5 and x <= 3.5)",
            "eventually[0,20](always[0,3](in_box(p, [1,-0.2,1.1], [1.4,0.2,1.5])))",
            "not (a > 1 or 2 * b - c < 0.5) implies next historically[0,1] true",
            "(x > 0) until[1,2] (y <= 0)",
        ] {
            let f = parse(text).unwrap();
            assert_eq!(parse(&print(&f)).unwrap(), f, "{}", print(&f));
            assert_eq!(parse(&pretty(&f, 20)).unwrap(), f, "{}", pretty(&f, 20));
            assert_eq!(f.to_string(), print(&f));
        }
    }

    #[test]
    fn pretty_breaks_a_long_formula_over_lines_and_keeps_a_short_one_on_one() {
        let f = parse("always[0,23](x >= -3.5 and x <= 3.5 and y >= -2 and y <= 2)").unwrap();
        assert!(pretty(&f, 20).lines().count() > 1, "{}", pretty(&f, 20));
        assert_eq!(pretty(&f, 200).lines().count(), 1);
    }
}
