//! A figure to a file: SVG or PNG by the file's extension, or both beside each other.

use super::draw::{self, size, DrawError, Layout, Target};
use super::Figure;
use plotters::prelude::*;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The file could not be drawn (or written).
    #[error("cannot draw {}: {source}", .path.display())]
    Draw {
        /// The file.
        path: PathBuf,
        /// What the backend said.
        #[source]
        source: DrawError,
    },
    /// The file's extension names no format a picture is drawn in.
    #[error(
        "{}: a picture is written as .svg or .png (no extension: both), not .{extension}",
        .path.display()
    )]
    Extension {
        /// The file.
        path: PathBuf,
        /// Its extension.
        extension: String,
    },
}

/// A picture's file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics: sharp at any size, the text searchable.
    Svg,
    /// A bitmap.
    Png,
}

impl Format {
    /// The format `path`'s extension names (any case): `.svg` or `.png`; `None` when it has
    /// no extension.
    ///
    /// # Errors
    /// Any other extension.
    pub fn of(path: &Path) -> Result<Option<Format>, PlotError> {
        let Some(ext) = path.extension() else {
            return Ok(None);
        };
        match ext.to_string_lossy().to_ascii_lowercase().as_str() {
            "svg" => Ok(Some(Format::Svg)),
            "png" => Ok(Some(Format::Png)),
            _ => Err(PlotError::Extension {
                path: path.to_path_buf(),
                extension: ext.to_string_lossy().into_owned(),
            }),
        }
    }
}

fn err(path: &Path) -> impl Fn(DrawError) -> PlotError + '_ {
    move |source| PlotError::Draw {
        path: path.to_path_buf(),
        source,
    }
}

/// Draws `f` to an SVG file.
fn svg(f: &Figure, path: &Path) -> Result<(), PlotError> {
    let root = SVGBackend::new(path, size(f)).into_drawing_area();
    draw::figure(root, f, Target { raster: false }).map_err(err(path))?;
    Ok(())
}

/// Draws `f` to a PNG file.
fn png(f: &Figure, path: &Path) -> Result<(), PlotError> {
    let r = raster(f).map_err(err(path))?;
    encode_png(&r.rgb, r.size, path).map_err(err(path))
}

/// A figure drawn into a bitmap.
pub(super) struct Raster {
    /// 8-bit RGB, row after row.
    pub rgb: Vec<u8>,
    /// Width and height, pixels.
    pub size: (u32, u32),
    /// Where the panels and the key are (what the tests check the pixels against).
    #[cfg_attr(not(test), allow(dead_code))]
    pub layout: Layout,
}

/// Draws `f` into a bitmap.
pub(super) fn raster(f: &Figure) -> Result<Raster, DrawError> {
    let (w, h) = size(f);
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    let layout = {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw::figure(root, f, Target { raster: true })?
    };
    Ok(Raster {
        rgb,
        size: (w, h),
        layout,
    })
}

/// Writes an 8-bit RGB buffer of `size` pixels as a PNG file.
pub(super) fn encode_png(rgb: &[u8], (w, h): (u32, u32), path: &Path) -> Result<(), DrawError> {
    let file = std::fs::File::create(path).map_err(DrawError::new)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut out = enc.write_header().map_err(DrawError::new)?;
    out.write_image_data(rgb).map_err(DrawError::new)?;
    out.finish().map_err(DrawError::new)
}

/// `stem` with `.ext` added (a stem's own dots stay: `run.2` gives `run.2.svg`).
fn with_added(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Draws `f` to `STEM.svg` and `STEM.png`; returns both paths.
///
/// # Errors
/// A file cannot be written.
pub fn write_both(f: &Figure, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let svg_path = with_added(stem, "svg");
    let png_path = with_added(stem, "png");
    svg(f, &svg_path)?;
    png(f, &png_path)?;
    Ok(vec![svg_path, png_path])
}

/// Draws `f` to `out` in the format its extension names (`.svg`, `.png`), or to `OUT.svg`
/// and `OUT.png` when it has none; returns the files written.
///
/// # Errors
/// Another extension ([`Format::of`]), or a file cannot be written.
pub fn write(f: &Figure, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    match Format::of(out)? {
        Some(Format::Svg) => svg(f, out).map(|()| vec![out.to_path_buf()]),
        Some(Format::Png) => png(f, out).map(|()| vec![out.to_path_buf()]),
        None => write_both(f, out),
    }
}
