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
//!
//! The lexer (`lex`), the parser (`parse`) and the printer (`print`) are a file each.

mod lex;
mod parse;
mod print;

pub use print::{pretty, print};

use super::formula::Formula;
use lex::{describe, lex, Tok};
use parse::Parser;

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
