//! Figures (PNG and SVG) with plotters and a bundled DejaVu Sans, so no system fonts are needed.
//!
//! The drawing primitives have a file each: `line` (line charts with the legend beside the
//! plot), `heat` (heat maps with a colour bar), `surface` (3-D surfaces), `ticks` (tick
//! labels) and [`colour`] (colour maps); the figures of each command are in [`simulate`],
//! [`nm`] (n + m runs) and `training`. This file holds the shared style and the atomic PNG +
//! SVG writer.

pub mod actuator;
pub mod colour;
mod heat;
mod line;
pub mod nm;
pub mod simulate;
mod surface;
mod ticks;
pub mod training;

pub use heat::HeatMap;
use heat::*;
use line::*;
pub use line::{Dash, LinePlot, Mark, Series};
pub use surface::Surface;
use surface::*;
use ticks::*;

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Result};
use backstep::io::{write_atomic_with, AtomicWriteError};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub use colour::{ColourMap, Scale};

const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];
/// Figure size in pixels (PNG) and SVG units.
const SIZE: (u32, u32) = (900, 560);
const TITLE_FONT: u32 = 22;
/// Space above a title, for the marks over its capitals (the hat of β̂).
const TITLE_HEADROOM: u32 = 6;
const LABEL_FONT: u32 = 15;
/// Outer margin of every chart.
const MARGIN: u32 = 15;
/// Height of the x label area (tick labels and axis description).
const X_LABEL_AREA: u32 = 45;

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is valid; a failure here would be a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| ())
            .expect("bundled DejaVu Sans must load");
    });
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Render with `draw` to `dir/stem.png` and `dir/stem.svg`, each written atomically.
fn render(
    dir: &Path,
    stem: &str,
    draw_png: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> Result<()>,
    draw_svg: impl Fn(&DrawingArea<SVGBackend, Shift>) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    register_font();
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    atomic(&png, |tmp| {
        let area = BitMapBackend::new(tmp, SIZE).into_drawing_area();
        draw_png(&area)?;
        area.present().map_err(err)
    })?;
    atomic(&svg, |tmp| {
        let area = SVGBackend::new(tmp, SIZE).into_drawing_area();
        draw_svg(&area)?;
        area.present().map_err(err)
    })?;
    Ok(vec![png, svg])
}

/// [`write_atomic_with`] for a drawing that fails with an [`anyhow::Error`].
fn atomic(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    write_atomic_with(path, draw).map_err(|e| match e {
        AtomicWriteError::Io(p, e) => anyhow!("cannot write {}: {e}", p.display()),
        AtomicWriteError::Write(e) => e,
    })
}

/// Write a line chart as `dir/stem.{png,svg}`.
pub fn line_plot(dir: &Path, stem: &str, p: &LinePlot) -> Result<Vec<PathBuf>> {
    render(dir, stem, |r| draw_lines(r, p), |r| draw_lines(r, p))
}

/// Write a line chart with vertical lines `marks` (each with a legend entry) as
/// `dir/stem.{png,svg}`.
pub fn marked_line_plot(
    dir: &Path,
    stem: &str,
    p: &LinePlot,
    marks: &[Mark],
) -> Result<Vec<PathBuf>> {
    render(
        dir,
        stem,
        |r| draw_marked_lines(r, p, marks),
        |r| draw_marked_lines(r, p, marks),
    )
}

/// Write a heat map as `dir/stem.{png,svg}`.
pub fn heat_map(dir: &Path, stem: &str, h: &HeatMap) -> Result<Vec<PathBuf>> {
    render(dir, stem, |r| draw_heat(r, h), |r| draw_heat(r, h))
}

/// Write a 3-D surface as `dir/stem.{png,svg}`.
pub fn surface(dir: &Path, stem: &str, s: &Surface) -> Result<Vec<PathBuf>> {
    render(dir, stem, |r| draw_surface(r, s), |r| draw_surface(r, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows and columns with ink of `text` drawn at 40 px in the bundled font: (top row,
    /// left column, right column), and the columns with ink above row `above`.
    fn ink(text: &str, above: u32) -> ((u32, u32, u32), Option<(u32, u32)>) {
        register_font();
        let (w, h) = (120u32, 100u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let style = ("sans-serif", 40).into_font().color(&BLACK);
            root.draw(&Text::new(text, (30, 30), style)).unwrap();
            root.present().unwrap();
        }
        let dark = |x: u32, y: u32| buf[((y * w + x) * 3) as usize] < 128;
        let (mut top, mut left, mut right) = (h, w, 0);
        let (mut hat_left, mut hat_right) = (w, 0);
        for y in 0..h {
            for x in 0..w {
                if dark(x, y) {
                    top = top.min(y);
                    left = left.min(x);
                    right = right.max(x);
                    if y < above {
                        hat_left = hat_left.min(x);
                        hat_right = hat_right.max(x);
                    }
                }
            }
        }
        let hat = (hat_right >= hat_left).then_some((hat_left, hat_right));
        ((top, left, right), hat)
    }

    /// A combining circumflex is drawn above its letter, over it, in the PNG path: the ink of
    /// β̂ and α̂ reaches higher than that of β and α, and what lies above the bare letter's
    /// top sits within the letter's columns.
    #[test]
    fn combining_hats_sit_over_their_letters() {
        for letter in ["β", "α", "ψ", "m"] {
            let ((top, left, right), _) = ink(letter, 0);
            let ((hat_top, _, _), above) = ink(&format!("{letter}\u{302}"), top);
            assert!(
                hat_top + 4 < top,
                "{letter}: hat top {hat_top}, letter top {top}"
            );
            let (l, r) = above.expect("ink above the letter");
            assert!(
                l >= left && r <= right + 2,
                "{letter}: hat {l}..{r}, letter {left}..{right}"
            );
        }
    }
}
