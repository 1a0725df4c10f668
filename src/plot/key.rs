//! The key under a figure's title: what each colour of the views means (every kind of box
//! the site has, each plan version, the flown path) and each halt of the flight with its
//! mark, one entry after the other, wrapped to the width of the picture.

use super::draw::{
    fonts, plan_colour, s, APPROACH, BEHIND, BODY, FLOWN, GREY, HALT, HANDOVER, R, STATION,
};
use super::Figure;
use crate::review::{Halt, HaltKind};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// What an entry shows before its text.
#[derive(Clone, Copy, Debug)]
pub(super) enum Swatch {
    /// A box of this colour, filled with this opacity.
    Fill(RGBColor, f64),
    /// A path of this colour.
    Line(RGBColor),
    /// A halt's mark.
    Mark(HaltKind),
}

/// One entry of the key.
#[derive(Clone, Debug)]
pub(super) struct Entry {
    pub(super) swatch: Swatch,
    pub(super) text: String,
}

/// How a halt reads: what, when, why.
pub(super) fn halt_text(h: &Halt) -> String {
    let what = match h.kind {
        HaltKind::Aborted => "aborted",
        HaltKind::Held => "held",
    };
    let when = match h.t {
        Some(t) => format!("at {t:.2} s"),
        None => "before mission time 0".into(),
    };
    match h.why.as_str() {
        "" => format!("{what} {when}"),
        why => format!("{what} {when}: {why}"),
    }
}

/// The fill of each kind of box the views draw: colour and opacity.
pub(super) mod fill {
    use super::*;
    /// The workspace.
    pub const WORKSPACE: (RGBColor, f64) = (RGBColor(0, 0, 0), 0.03);
    /// An obstacle.
    pub const OBSTACLE: (RGBColor, f64) = (GREY, 0.6);
    /// An operator's body.
    pub const BODY_BOX: (RGBColor, f64) = (BODY, 0.6);
    /// The region behind an operator.
    pub const BEHIND_BOX: (RGBColor, f64) = (BEHIND, 0.15);
    /// An approach box.
    pub const APPROACH_BOX: (RGBColor, f64) = (APPROACH, 0.35);
    /// A handover box.
    pub const HANDOVER_BOX: (RGBColor, f64) = (HANDOVER, 0.45);
    /// A refill station.
    pub const STATION_BOX: (RGBColor, f64) = (STATION, 0.35);
}

/// The entries of `f`'s key, in order: the kinds of box its site has, the plans, the flown
/// path, the halts.
pub(super) fn entries(f: &Figure) -> Vec<Entry> {
    let m = &f.mission;
    let ops = &m.operators;
    let kinds = [
        (true, fill::WORKSPACE, "workspace"),
        (!m.obstacles.is_empty(), fill::OBSTACLE, "obstacle"),
        (
            ops.iter().any(|o| o.body.is_some()),
            fill::BODY_BOX,
            "body of an operator",
        ),
        (
            ops.iter().any(|o| o.behind.is_some()),
            fill::BEHIND_BOX,
            "behind an operator",
        ),
        (!ops.is_empty(), fill::HANDOVER_BOX, "handover box"),
        (
            ops.iter().any(|o| !o.approach.is_empty()),
            fill::APPROACH_BOX,
            "approach box",
        ),
        (!m.stations.is_empty(), fill::STATION_BOX, "refill station"),
    ];
    let mut v: Vec<Entry> = kinds
        .iter()
        .filter(|k| k.0)
        .map(|(_, (c, a), text)| Entry {
            swatch: Swatch::Fill(*c, *a),
            text: text.to_string(),
        })
        .collect();
    v.extend(f.plans.iter().enumerate().map(|(i, p)| Entry {
        swatch: Swatch::Line(plan_colour(i)),
        text: p.label.clone(),
    }));
    if f.flown.is_some() {
        v.push(Entry {
            swatch: Swatch::Line(FLOWN),
            text: "flown".into(),
        });
    }
    if let Some(fl) = &f.fleet {
        let what = if fl.flown { "flown" } else { "plan" };
        for (i, t) in fl.tracks.iter().enumerate() {
            v.push(Entry {
                swatch: Swatch::Line(super::fleet::vehicle_colour(i)),
                text: format!("{} {what}", t.name),
            });
        }
    }
    v.extend(f.halts.iter().map(|h| Entry {
        swatch: Swatch::Mark(h.kind),
        text: halt_text(h),
    }));
    v
}

const FONT: u32 = 14;
const ROW: i32 = 22;
const SWATCH: i32 = 22;
const GAP: i32 = 6;
const SPACE: i32 = 22;
const MARGIN: i32 = 14;

/// The width of `text` in the key's font, pixels.
fn text_width(text: &str) -> i32 {
    let font: FontDesc = ("sans-serif", FONT).into_font();
    font.box_size(text)
        .map_or(text.chars().count() as i32 * 8, |(w, _)| w as i32)
}

/// Where each entry goes on a key `width` pixels wide: (row, x of the swatch).
fn places(entries: &[Entry], width: u32) -> Vec<(i32, i32)> {
    let (mut row, mut x) = (0, MARGIN);
    entries
        .iter()
        .map(|e| {
            let w = SWATCH + GAP + text_width(&e.text);
            if x > MARGIN && x + w > width as i32 - MARGIN {
                row += 1;
                x = MARGIN;
            }
            let at = (row, x);
            x += w + SPACE;
            at
        })
        .collect()
}

/// The height of `f`'s key on a picture `width` pixels wide.
pub(super) fn height(f: &Figure, width: u32) -> u32 {
    fonts();
    let e = entries(f);
    let rows = places(&e, width).last().map_or(0, |p| p.0 + 1);
    (rows * ROW + 8) as u32
}

/// Draws halt mark `kind` centred at `c` on `area`: a cross for an abort, the two bars of a
/// pause for a hold.
pub(super) fn mark<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: (i32, i32),
    kind: HaltKind,
) -> R<()> {
    let st = HALT.stroke_width(3);
    match kind {
        HaltKind::Aborted => {
            for d in [-6, 6] {
                area.draw(&PathElement::new(
                    vec![(c.0 - 6, c.1 - d), (c.0 + 6, c.1 + d)],
                    st,
                ))
                .map_err(s)?;
            }
        }
        HaltKind::Held => {
            for x in [c.0 - 5, c.0 + 2] {
                area.draw(&Rectangle::new(
                    [(x, c.1 - 6), (x + 3, c.1 + 6)],
                    HALT.filled(),
                ))
                .map_err(s)?;
            }
        }
    }
    Ok(())
}

/// Draws the swatch of an entry, its left edge at `x`, centred on `y`.
fn swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    sw: Swatch,
) -> R<()> {
    match sw {
        Swatch::Fill(c, a) => {
            let r = [(x, y - 6), (x + SWATCH - 4, y + 6)];
            area.draw(&Rectangle::new(r, c.mix(a).filled()))
                .map_err(s)?;
            area.draw(&Rectangle::new(r, c.stroke_width(1)))
                .map_err(s)?;
        }
        Swatch::Line(c) => {
            area.draw(&PathElement::new(
                vec![(x, y), (x + SWATCH - 4, y)],
                c.stroke_width(3),
            ))
            .map_err(s)?;
        }
        Swatch::Mark(k) => mark(area, (x + SWATCH / 2 - 2, y), k)?,
    }
    Ok(())
}

/// Draws `f`'s key on `area`.
pub(super) fn draw<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, f: &Figure) -> R<()> {
    let e = entries(f);
    let style = ("sans-serif", FONT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (en, (row, x)) in e.iter().zip(places(&e, area.dim_in_pixel().0)) {
        let y = 4 + row * ROW + ROW / 2;
        swatch(area, (x, y), en.swatch)?;
        area.draw_text(&en.text, &style, (x + SWATCH + GAP, y))
            .map_err(s)?;
    }
    Ok(())
}
