//! The lexer: formula text to tokens, each with its 1-based column; `#` starts a comment
//! that runs to the end of the line.

use crate::stl::formula::Cmp;

#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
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

pub(super) fn describe(t: &Tok) -> String {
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

pub(super) const KEYWORDS: [&str; 12] = [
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

pub(super) struct Lexer {
    pub(super) toks: Vec<(Tok, usize)>,
}

pub(super) fn lex(text: &str) -> Result<Lexer, (usize, String)> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(text: &str) -> Vec<(Tok, usize)> {
        lex(text).unwrap().toks
    }

    #[test]
    fn tokens_carry_their_column_and_comments_are_skipped() {
        let t = toks("always[0,2.5e1](x >= -3) # the rest\n");
        let kinds: Vec<&Tok> = t.iter().map(|(t, _)| t).collect();
        assert_eq!(
            kinds,
            [
                &Tok::Ident("always".into()),
                &Tok::LBracket,
                &Tok::Num(0.0),
                &Tok::Comma,
                &Tok::Num(25.0),
                &Tok::RBracket,
                &Tok::LParen,
                &Tok::Ident("x".into()),
                &Tok::Cmp(Cmp::Ge),
                &Tok::Minus,
                &Tok::Num(3.0),
                &Tok::RParen,
                &Tok::End,
            ]
        );
        let cols: Vec<usize> = t.iter().map(|(_, c)| *c).collect();
        assert_eq!(&cols[..3], [1, 7, 8]);
        assert_eq!(describe(&Tok::End), "the end of the formula");
    }

    #[test]
    fn a_character_outside_the_grammar_is_an_error_at_its_column() {
        let (col, message) = lex("x >= 1 & y").err().unwrap();
        assert_eq!((col, message.as_str()), (8, "unexpected character `&`"));
        assert_eq!(
            lex("x >= 1.2.3").err().unwrap().1,
            "`1.2.3` is not a number"
        );
    }
}
