//! The text syntax: a parser with errors that point at the column, and a printer.
//!
//! ```text
//! formula  := implies
//! implies  := or ( "implies" implies )?                 right associative
//! or       := and ( "or" and )*
//! and      := until ( "and" until )*
//! until    := unary ( "until" interval unary )*           left associative
//! unary    := "not" unary
//!           | ( "always" | "eventually" ) interval? unary  no interval: to the end of the trace
//!           | ( "once" | "historically" ) interval unary
//!           | "next" unary
//!           | primary
//! primary  := "(" formula ")" | "true" | "false" | in_box | linear CMP linear
//! in_box   := "in_box" "(" vector "," list "," list ( "," number )? ")"
//! vector   := name | "[" name ( "," name )* "]"
//! linear   := term ( ( "+" | "-" ) term )*      term := "-"? ( number "*" name | name | number )
//! interval := "[" number "," number "]"         seconds
//! CMP      := "<=" | "<" | ">=" | ">"
//! ```
//!
//! `#` starts a comment that runs to the end of the line.
//!
//! For example `always[0,23](x >= -3.5 and x <= 3.5)` or
//! `eventually[0,20](always[0,3](in_box(p, [1,-0.2,1.1], [1.4,0.2,1.5])))`.
//! The printer writes every compound subformula in parentheses, so that
//! `parse(&print(f)) == f` for every formula whose `and`/`or` have at least two operands.

use super::formula::{Cmp, Formula, Interval, LinExpr, Predicate, VectorRef};
use std::fmt;

/// A syntax error at a column of the formula text.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("column {column}: {message}\n  {text}\n  {caret}", caret = caret(*.column))]
pub struct ParseError {
    /// 1-based column (in characters) where the problem starts.
    pub column: usize,
    /// What is wrong.
    pub message: String,
    /// The formula text (its line containing the error).
    pub text: String,
}

fn caret(column: usize) -> String {
    format!("{}^", " ".repeat(column.saturating_sub(1)))
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    Num(f64),
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
    Plus,
    Minus,
    Star,
    Cmp(Cmp),
    End,
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Ident(s) => format!("`{s}`"),
        Tok::Num(n) => format!("the number {n}"),
        Tok::LParen => "`(`".into(),
        Tok::RParen => "`)`".into(),
        Tok::LBracket => "`[`".into(),
        Tok::RBracket => "`]`".into(),
        Tok::Comma => "`,`".into(),
        Tok::Plus => "`+`".into(),
        Tok::Minus => "`-`".into(),
        Tok::Star => "`*`".into(),
        Tok::Cmp(c) => format!("`{}`", c.symbol()),
        Tok::End => "the end of the formula".into(),
    }
}

const KEYWORDS: [&str; 12] = [
    "not",
    "and",
    "or",
    "implies",
    "always",
    "eventually",
    "until",
    "next",
    "once",
    "historically",
    "true",
    "false",
];

struct Lexer {
    toks: Vec<(Tok, usize)>,
}

fn lex(text: &str) -> Result<Lexer, (usize, String)> {
    let chars: Vec<char> = text.chars().collect();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c == '#' {
            // A comment runs to the end of the line.
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
            continue;
        }
        let single = match c {
            '(' => Some(Tok::LParen),
            ')' => Some(Tok::RParen),
            '[' => Some(Tok::LBracket),
            ']' => Some(Tok::RBracket),
            ',' => Some(Tok::Comma),
            '+' => Some(Tok::Plus),
            '-' => Some(Tok::Minus),
            '*' => Some(Tok::Star),
            _ => None,
        };
        if let Some(t) = single {
            toks.push((t, col));
            i += 1;
            continue;
        }
        if c == '<' || c == '>' {
            let eq = chars.get(i + 1) == Some(&'=');
            let cmp = match (c, eq) {
                ('<', true) => Cmp::Le,
                ('<', false) => Cmp::Lt,
                (_, true) => Cmp::Ge,
                (_, false) => Cmp::Gt,
            };
            toks.push((Tok::Cmp(cmp), col));
            i += if eq { 2 } else { 1 };
            continue;
        }
        if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let s: String = chars[start..i].iter().collect();
            let n: f64 = s
                .parse()
                .map_err(|_| (col, format!("`{s}` is not a number")))?;
            toks.push((Tok::Num(n), col));
            continue;
        }
        if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len()
                && (chars[i].is_alphanumeric() || chars[i] == '_' || chars[i] == '.')
            {
                i += 1;
            }
            toks.push((Tok::Ident(chars[start..i].iter().collect()), col));
            continue;
        }
        return Err((col, format!("unexpected character `{c}`")));
    }
    toks.push((Tok::End, chars.len() + 1));
    Ok(Lexer { toks })
}

struct Parser {
    toks: Vec<(Tok, usize)>,
    pos: usize,
}

type PResult<T> = Result<T, (usize, String)>;

impl Parser {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn col(&self) -> usize {
        self.toks[self.pos].1
    }

    fn bump(&mut self) -> Tok {
        let t = self.toks[self.pos].0.clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn is_kw(&self, kw: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == kw)
    }

    fn expect(&mut self, want: Tok, what: &str) -> PResult<()> {
        if *self.peek() == want {
            self.bump();
            Ok(())
        } else {
            Err((
                self.col(),
                format!("expected {what}, found {}", describe(self.peek())),
            ))
        }
    }

    fn formula(&mut self) -> PResult<Formula> {
        let lhs = self.or()?;
        if self.is_kw("implies") {
            self.bump();
            let rhs = self.formula()?;
            return Ok(Formula::Implies(Box::new(lhs), Box::new(rhs)));
        }
        Ok(lhs)
    }

    fn or(&mut self) -> PResult<Formula> {
        let mut fs = vec![self.and()?];
        while self.is_kw("or") {
            self.bump();
            fs.push(self.and()?);
        }
        Ok(if fs.len() == 1 {
            fs.pop().expect("one operand")
        } else {
            Formula::Or(fs)
        })
    }

    fn and(&mut self) -> PResult<Formula> {
        let mut fs = vec![self.until()?];
        while self.is_kw("and") {
            self.bump();
            fs.push(self.until()?);
        }
        Ok(if fs.len() == 1 {
            fs.pop().expect("one operand")
        } else {
            Formula::And(fs)
        })
    }

    fn until(&mut self) -> PResult<Formula> {
        let mut lhs = self.unary()?;
        while self.is_kw("until") {
            self.bump();
            let iv = self.interval()?;
            let rhs = self.unary()?;
            lhs = Formula::Until(iv, Box::new(lhs), Box::new(rhs));
        }
        Ok(lhs)
    }

    fn unary(&mut self) -> PResult<Formula> {
        let Tok::Ident(word) = self.peek().clone() else {
            return self.primary();
        };
        match word.as_str() {
            "not" => {
                self.bump();
                Ok(Formula::Not(Box::new(self.unary()?)))
            }
            "next" => {
                self.bump();
                Ok(Formula::Next(Box::new(self.unary()?)))
            }
            "always" | "eventually" => {
                self.bump();
                let iv = if *self.peek() == Tok::LBracket {
                    Some(self.interval()?)
                } else {
                    None
                };
                let f = Box::new(self.unary()?);
                Ok(if word == "always" {
                    Formula::Always(iv, f)
                } else {
                    Formula::Eventually(iv, f)
                })
            }
            "once" | "historically" => {
                self.bump();
                if *self.peek() != Tok::LBracket {
                    return Err((
                        self.col(),
                        format!("`{word}` needs an interval such as [0,2]"),
                    ));
                }
                let iv = self.interval()?;
                let f = Box::new(self.unary()?);
                Ok(if word == "once" {
                    Formula::Once(iv, f)
                } else {
                    Formula::Historically(iv, f)
                })
            }
            _ => self.primary(),
        }
    }

    fn primary(&mut self) -> PResult<Formula> {
        match self.peek().clone() {
            Tok::LParen => {
                self.bump();
                let f = self.formula()?;
                self.expect(Tok::RParen, "`)`")?;
                Ok(f)
            }
            Tok::Ident(w) if w == "true" => {
                self.bump();
                Ok(Formula::True)
            }
            Tok::Ident(w) if w == "false" => {
                self.bump();
                Ok(Formula::False)
            }
            Tok::Ident(w) if w == "in_box" => self.in_box(),
            Tok::Ident(w) if KEYWORDS.contains(&w.as_str()) => Err((
                self.col(),
                format!("`{w}` cannot start a formula here; expected a predicate or `(`"),
            )),
            Tok::Ident(_) | Tok::Num(_) | Tok::Minus => {
                let lhs = self.linear()?;
                let Tok::Cmp(cmp) = self.peek().clone() else {
                    return Err((
                        self.col(),
                        format!(
                            "expected a comparison (<=, <, >=, >), found {}",
                            describe(self.peek())
                        ),
                    ));
                };
                self.bump();
                let rhs = self.linear()?;
                Ok(Formula::Atom(Predicate::Linear { lhs, cmp, rhs }))
            }
            t => Err((
                self.col(),
                format!("expected a formula, found {}", describe(&t)),
            )),
        }
    }

    fn linear(&mut self) -> PResult<LinExpr> {
        let mut e = LinExpr::default();
        let mut sign = 1.0;
        if *self.peek() == Tok::Minus {
            self.bump();
            sign = -1.0;
        }
        loop {
            self.term(sign, &mut e)?;
            sign = match self.peek() {
                Tok::Plus => 1.0,
                Tok::Minus => -1.0,
                _ => return Ok(e),
            };
            self.bump();
        }
    }

    fn term(&mut self, sign: f64, e: &mut LinExpr) -> PResult<()> {
        match self.bump() {
            Tok::Num(n) => {
                if *self.peek() == Tok::Star {
                    self.bump();
                    let name = self.name()?;
                    e.terms.push((sign * n, name));
                } else {
                    e.constant += sign * n;
                }
                Ok(())
            }
            Tok::Ident(name) if !KEYWORDS.contains(&name.as_str()) && name != "in_box" => {
                e.terms.push((sign, name));
                Ok(())
            }
            t => {
                self.pos -= 1;
                Err((
                    self.col(),
                    format!("expected a number or a signal name, found {}", describe(&t)),
                ))
            }
        }
    }

    fn name(&mut self) -> PResult<String> {
        match self.peek().clone() {
            Tok::Ident(n) if !KEYWORDS.contains(&n.as_str()) => {
                self.bump();
                Ok(n)
            }
            t => Err((
                self.col(),
                format!("expected a signal name, found {}", describe(&t)),
            )),
        }
    }

    fn number(&mut self) -> PResult<f64> {
        let neg = if *self.peek() == Tok::Minus {
            self.bump();
            true
        } else {
            false
        };
        match self.peek().clone() {
            Tok::Num(n) => {
                self.bump();
                Ok(if neg { -n } else { n })
            }
            t => Err((
                self.col(),
                format!("expected a number, found {}", describe(&t)),
            )),
        }
    }

    fn interval(&mut self) -> PResult<Interval> {
        let open = self.col();
        self.expect(Tok::LBracket, "`[` to open an interval")?;
        let lo = self.number()?;
        self.expect(Tok::Comma, "`,` between the interval's bounds")?;
        let hi = self.number()?;
        self.expect(Tok::RBracket, "`]` to close the interval")?;
        if !(lo >= 0.0 && hi >= lo && hi.is_finite()) {
            return Err((
                open,
                format!("the interval [{lo},{hi}] must have 0 <= lo <= hi"),
            ));
        }
        Ok(Interval::new(lo, hi))
    }

    fn list(&mut self) -> PResult<Vec<f64>> {
        self.expect(Tok::LBracket, "`[` to open a list of numbers")?;
        let mut v = vec![self.number()?];
        while *self.peek() == Tok::Comma {
            self.bump();
            v.push(self.number()?);
        }
        self.expect(Tok::RBracket, "`]` to close the list")?;
        Ok(v)
    }

    fn in_box(&mut self) -> PResult<Formula> {
        let start = self.col();
        self.bump();
        self.expect(Tok::LParen, "`(` after in_box")?;
        let vector = if *self.peek() == Tok::LBracket {
            self.bump();
            let mut names = vec![self.name()?];
            while *self.peek() == Tok::Comma {
                self.bump();
                names.push(self.name()?);
            }
            self.expect(Tok::RBracket, "`]` to close the channel list")?;
            VectorRef::Channels(names)
        } else {
            VectorRef::Named(self.name()?)
        };
        self.expect(Tok::Comma, "`,` after the vector")?;
        let lo = self.list()?;
        self.expect(Tok::Comma, "`,` between the corners")?;
        let hi = self.list()?;
        let yaw = if *self.peek() == Tok::Comma {
            self.bump();
            self.number()?
        } else {
            0.0
        };
        self.expect(Tok::RParen, "`)` to close in_box")?;
        if lo.len() != hi.len() {
            return Err((
                start,
                format!(
                    "in_box corners have {} and {} components",
                    lo.len(),
                    hi.len()
                ),
            ));
        }
        if let VectorRef::Channels(c) = &vector {
            if c.len() != lo.len() {
                return Err((
                    start,
                    format!(
                        "in_box tests {} channels against {}-component corners",
                        c.len(),
                        lo.len()
                    ),
                ));
            }
        }
        Ok(Formula::Atom(Predicate::InBox {
            vector,
            lo,
            hi,
            yaw,
        }))
    }
}

/// Parses a formula.
///
/// # Errors
/// A [`ParseError`] naming the column of the first problem.
pub fn parse(text: &str) -> Result<Formula, ParseError> {
    let err = |(column, message): (usize, String)| {
        // Report the line containing the column, with the column inside that line.
        let mut col = column;
        let mut line_text = text;
        let mut offset = 0;
        for line in text.split('\n') {
            let n = line.chars().count() + 1;
            if col <= offset + n {
                line_text = line;
                col -= offset;
                break;
            }
            offset += n;
        }
        ParseError {
            column: col,
            message,
            text: line_text.to_string(),
        }
    };
    let lexer = lex(text).map_err(err)?;
    let mut p = Parser {
        toks: lexer.toks,
        pos: 0,
    };
    let f = p.formula().map_err(err)?;
    if *p.peek() != Tok::End {
        return Err(err((
            p.col(),
            format!("unexpected {} after a complete formula", describe(p.peek())),
        )));
    }
    Ok(f)
}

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
