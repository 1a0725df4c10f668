//! The parser: tokens to a [`Formula`], by recursive descent on the grammar of the module's
//! documentation; each error is a column and a message.

use super::lex::{describe, Tok, KEYWORDS};
use crate::stl::formula::{Formula, Interval, LinExpr, Predicate, VectorRef};

pub(super) struct Parser {
    pub(super) toks: Vec<(Tok, usize)>,
    pub(super) pos: usize,
}

pub(super) type PResult<T> = Result<T, (usize, String)>;

impl Parser {
    pub(super) fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    pub(super) fn col(&self) -> usize {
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

    pub(super) fn formula(&mut self) -> PResult<Formula> {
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

#[cfg(test)]
mod tests {
    use super::super::lex::lex;
    use super::*;

    fn formula(text: &str) -> PResult<Formula> {
        let toks = lex(text).unwrap().toks;
        Parser { toks, pos: 0 }.formula()
    }

    #[test]
    fn and_binds_tighter_than_or_and_implies_is_right_associative() {
        let f = formula("a > 0 or b > 0 and c > 0").unwrap();
        let Formula::Or(parts) = f else {
            panic!("{f:?}")
        };
        assert!(matches!(parts[1], Formula::And(_)), "{parts:?}");
        let f = formula("true implies false implies true").unwrap();
        let Formula::Implies(a, b) = f else {
            panic!("{f:?}")
        };
        assert_eq!(*a, Formula::True);
        assert!(matches!(*b, Formula::Implies(..)));
    }

    #[test]
    fn an_error_names_the_column_where_the_formula_goes_wrong() {
        let (col, message) = formula("always[0,1](x >= )").unwrap_err();
        assert_eq!(col, 18, "{message}");
        let (col, _) = formula("once (x > 0)").unwrap_err();
        assert_eq!(col, 6);
    }
}
