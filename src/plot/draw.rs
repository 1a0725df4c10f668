//! Drawing a [`Figure`] on any plotters backend (SVG for files that stay sharp, a bitmap for
//! PNG), with DejaVu Sans embedded so that text looks the same on every machine: the title,
//! the key under it, then the panels three to a row (the views in [`super::view`], the time
//! plots in [`super::series`]).

use super::{key, series, view, Figure};
use plotters::coord::Shift;
use plotters::prelude::*;

pub(super) const GREY: RGBColor = RGBColor(120, 120, 120);
pub(super) const BODY: RGBColor = RGBColor(150, 100, 60);
pub(super) const BEHIND: RGBColor = RGBColor(220, 60, 60);
pub(super) const HANDOVER: RGBColor = RGBColor(40, 160, 60);
pub(super) const APPROACH: RGBColor = RGBColor(140, 210, 120);
pub(super) const STATION: RGBColor = RGBColor(50, 90, 220);
pub(super) const FLOWN: RGBColor = RGBColor(240, 130, 20);
pub(super) const LIMIT: RGBColor = RGBColor(128, 128, 128);
/// Where a flight was aborted or held.
pub(super) const HALT: RGBColor = RGBColor(215, 0, 75);
/// The names of the boxes.
pub(super) const LABEL: RGBColor = RGBColor(40, 40, 40);
pub(super) const AXES: [RGBColor; 3] = [
    RGBColor(200, 40, 40),
    RGBColor(40, 150, 40),
    RGBColor(40, 70, 200),
];

/// The plans' colours, one per version: the first plan near black, the replans each its own.
const PLANS: [RGBColor; 8] = [
    RGBColor(20, 20, 20),
    RGBColor(150, 40, 170),
    RGBColor(0, 150, 160),
    RGBColor(225, 0, 140),
    RGBColor(130, 110, 0),
    RGBColor(90, 60, 210),
    RGBColor(0, 105, 60),
    RGBColor(160, 60, 20),
];

/// The colour of the figure's `i`-th plan (0: the first). Past the eight of the palette,
/// hues a golden angle apart, so that no two versions share a colour.
pub(super) fn plan_colour(i: usize) -> RGBColor {
    if let Some(c) = PLANS.get(i) {
        return *c;
    }
    let h = (i as f64 * 0.618_033_988_75).fract() * 6.0;
    let x = 1.0 - ((h % 2.0) - 1.0).abs();
    let (r, g, b) = match h as u8 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    // Value 0.7: dark enough on white, never the near black of the first plan.
    let c = |v: f64| (v * 178.0).round() as u8;
    RGBColor(c(r), c(g), c(b))
}

/// One curve: name (empty: no legend entry), points, colour, width, and whether it is drawn
/// from the flight.
pub struct Line {
    pub(super) name: String,
    pub(super) pts: Vec<(f64, f64)>,
    pub(super) color: RGBColor,
    pub(super) width: u32,
    pub(super) flight: bool,
}

/// A curve drawn from a plan.
pub(super) fn line(name: &str, pts: Vec<(f64, f64)>, color: RGBColor, width: u32) -> Line {
    Line {
        name: name.to_string(),
        pts,
        color,
        width,
        flight: false,
    }
}

/// The same curve, drawn from the flight.
pub(super) fn flight(l: Line) -> Line {
    Line { flight: true, ..l }
}

/// Registers the embedded font once (plotters looks fonts up by family name).
pub fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are DejaVu Sans, a valid TrueType font.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// A drawing backend's error, in its words (each backend has an error type of its own: the
/// SVG one an I/O error, the bitmap one its encoder's).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(String);

impl DrawError {
    /// An error in the backend's words.
    pub(super) fn new(e: impl std::fmt::Display) -> Self {
        DrawError(e.to_string())
    }
}

/// A drawing's result.
pub(super) type R<T> = Result<T, DrawError>;

/// A backend's error as a [`DrawError`].
pub(super) fn s<E: std::fmt::Display>(e: E) -> DrawError {
    DrawError(e.to_string())
}

/// A rectangle of the picture, in pixels: `x` and `y` ranges (ends exclusive).
pub type Area = (std::ops::Range<i32>, std::ops::Range<i32>);

/// Where a drawn figure put things (what the tests check the pixels against).
#[derive(Clone, Debug)]
#[cfg_attr(not(test), allow(dead_code))]
pub struct Layout {
    /// Each panel's plotting area (inside its axes), in the figure's order.
    pub panels: Vec<Area>,
    /// The key under the title.
    pub key: Area,
}

/// How the target draws: a bitmap strokes a wide polyline badly (see
/// [`super::clip::stroke`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct Target {
    /// Drawing to a bitmap.
    pub raster: bool,
}

/// A panel of the figure: draws itself on its cell, and says where its plotting area is.
type Panel<'a, DB> = Box<dyn Fn(&DrawingArea<DB, Shift>) -> R<Area> + 'a>;

/// Panels in a row.
const COLUMNS: usize = 3;
/// A panel's size, pixels.
const CELL: (u32, u32) = (500, 500);
/// The title's height, pixels.
const TITLE: u32 = 34;

/// The number of panels of `f`: three views, then its time plots.
fn panel_count(f: &Figure) -> usize {
    3 + series::time_panels(f).len()
}

/// The picture's size: the title, the key, and the panels three to a row.
pub(super) fn size(f: &Figure) -> (u32, u32) {
    let rows = panel_count(f).div_ceil(COLUMNS) as u32;
    let w = CELL.0 * COLUMNS as u32;
    (w, TITLE + key::height(f, w) + CELL.1 * rows)
}

/// Draws `f` on `root` for `target`; says where the panels and the key are.
pub(super) fn figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &Figure,
    target: Target,
) -> R<Layout> {
    fonts();
    root.fill(&WHITE).map_err(s)?;
    let (top, rest) = root.split_vertically(TITLE);
    top.titled(&f.title, ("sans-serif", 22)).map_err(s)?;
    let (key_area, cells_area) = rest.split_vertically(key::height(f, root.dim_in_pixel().0));
    key::draw(&key_area, f)?;
    let ctx = series::Context::of(f);
    let mut panels: Vec<Panel<'_, DB>> = Vec::new();
    for v in view::VIEWS {
        panels.push(Box::new(move |a| view::view(a, f, &v, target)));
    }
    for p in series::time_panels(f) {
        let ctx = &ctx;
        panels.push(Box::new(move |a| series::series(a, &p, ctx, target)));
    }
    let rows = panels.len().div_ceil(COLUMNS);
    let cells = cells_area.split_evenly((rows, COLUMNS));
    let mut areas = Vec::new();
    for (p, c) in panels.iter().zip(cells.iter()) {
        areas.push(p(c)?);
    }
    root.present().map_err(s)?;
    Ok(Layout {
        panels: areas,
        key: key_area.get_pixel_range(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_plan_version_has_a_colour_of_its_own() {
        let c: Vec<RGBColor> = (0..40).map(plan_colour).collect();
        for (i, a) in c.iter().enumerate() {
            for b in &c[i + 1..] {
                assert_ne!((a.0, a.1, a.2), (b.0, b.1, b.2), "{i}");
            }
            assert_ne!((a.0, a.1, a.2), (FLOWN.0, FLOWN.1, FLOWN.2), "{i}");
            assert_ne!((a.0, a.1, a.2), (HALT.0, HALT.1, HALT.2), "{i}");
        }
    }
}
