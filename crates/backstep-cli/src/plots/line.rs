//! Line charts: series, their dash patterns, the legend beside the plot.

use super::*;

/// How a curve is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    /// Continuous.
    Solid,
    /// 12 px dashes, 4 px gaps.
    Long,
    /// 6 px dashes, 4 px gaps (reference values, e.g. a true parameter).
    Dashed,
    /// 3 px dots, 3 px gaps.
    Dotted,
    /// No line: a filled circle at each point (e.g. the steps where something happened).
    Markers,
}

impl Dash {
    /// (dash, gap) in pixels; `None` for a solid line.
    fn pattern(self) -> Option<(u32, u32)> {
        match self {
            Dash::Solid | Dash::Markers => None,
            Dash::Long => Some((12, 4)),
            Dash::Dashed => Some((6, 4)),
            Dash::Dotted => Some((3, 3)),
        }
    }
}

/// One named curve.
pub struct Series {
    /// Legend label.
    pub name: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Index into the palette.
    pub colour: usize,
    /// Stroke pattern; the legend draws the same pattern.
    pub dash: Dash,
    /// Stroke width in pixels.
    pub width: u32,
}

impl Series {
    /// A solid curve, 2 px wide, in palette colour `colour`.
    pub fn solid(name: impl Into<String>, points: Vec<(f64, f64)>, colour: usize) -> Self {
        Self {
            name: name.into(),
            points,
            colour,
            dash: Dash::Solid,
            width: 2,
        }
    }

    /// The same curve with another stroke pattern and width.
    pub fn stroked(mut self, dash: Dash, width: u32) -> Self {
        self.dash = dash;
        self.width = width;
        self
    }

    fn style(&self) -> ShapeStyle {
        ShapeStyle::from(&PALETTE[self.colour % PALETTE.len()]).stroke_width(self.width)
    }
}

/// A vertical line across the whole height of a line chart at `x` (a time of note), with its
/// own legend entry after those of the series.
pub struct Mark {
    /// Legend label.
    pub name: String,
    /// Where the line stands on the x axis; a mark outside the data's x range is not drawn.
    pub x: f64,
    /// Index into the palette.
    pub colour: usize,
    /// Stroke pattern; the legend draws the same pattern.
    pub dash: Dash,
    /// Stroke width in pixels.
    pub width: u32,
}

impl Mark {
    fn style(&self) -> ShapeStyle {
        ShapeStyle::from(&PALETTE[self.colour % PALETTE.len()]).stroke_width(self.width)
    }
}

/// A line chart; with more than one series a legend stands to the right of the plot area, never
/// on the data.
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The x values are integers (e.g. epochs): label only integer ticks, without decimals.
    pub integer_x: bool,
    /// Curves, drawn in order (later ones on top).
    pub series: Vec<Series>,
}

pub(super) fn range(v: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in v.filter(|y| y.is_finite() && (!log || *y > 0.0)) {
        lo = lo.min(y);
        hi = hi.max(y);
    }
    if !lo.is_finite() {
        return (if log { 1e-16 } else { 0.0 }, 1.0);
    }
    if log {
        return (lo / 2.0, hi * 2.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * lo.abs().max(hi.abs()).max(1.0));
    (lo - pad, hi + pad)
}

/// The x range of a line chart: the data's, without padding (curves start at the axes).
pub(super) fn x_range(p: &LinePlot) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)) {
        if x.is_finite() {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

/// Draw a horizontal legend glyph of `dash` from (x, y) to (x + len, y) in pixels.
pub(super) fn glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    len: i32,
    dash: Dash,
    style: ShapeStyle,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    if dash == Dash::Markers {
        return area
            .draw(&Circle::new((x + len / 2, y), 4, style.filled()))
            .map_err(err);
    }
    let pts = vec![(x, y), (x + len, y)];
    match dash.pattern() {
        None => area.draw(&PathElement::new(pts, style)).map_err(err),
        Some((on, off)) => area
            .draw(&plotters::element::DashedPathElement::new(
                pts, on, off, style,
            ))
            .map_err(err),
    }
}

/// Width of a legend for `labels`: glyph, gap, the longest label, padding.
pub(super) fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &[&str],
) -> u32 {
    let font = ("sans-serif", LABEL_FONT).into_text_style(area);
    let text = labels
        .iter()
        .map(|l| {
            area.estimate_text_size(l, &font)
                .map_or(8 * l.len() as u32, |s| s.0)
        })
        .max()
        .unwrap_or(0);
    GLYPH as u32 + 8 + text + 2 * LEGEND_PAD as u32 + MARGIN
}

pub(super) const GLYPH: i32 = 32;
pub(super) const LEGEND_PAD: i32 = 8;
pub(super) const LEGEND_ROW: i32 = 22;

/// One row of a legend: label, stroke pattern, style.
type Entry<'a> = (&'a str, Dash, ShapeStyle);

/// The legend `rows` in `area` (right of the plot): a framed column of glyph + label rows,
/// aligned with the top of the plot area.
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[Entry],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let labels: Vec<&str> = rows.iter().map(|r| r.0).collect();
    let w = legend_width(area, &labels) as i32 - MARGIN as i32;
    let top = MARGIN as i32;
    let h = 2 * LEGEND_PAD + LEGEND_ROW * rows.len() as i32;
    area.draw(&Rectangle::new(
        [(0, top), (w, top + h)],
        ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1),
    ))
    .map_err(err)?;
    let font = ("sans-serif", LABEL_FONT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, &(name, dash, style)) in rows.iter().enumerate() {
        let y = top + LEGEND_PAD + LEGEND_ROW * i as i32 + LEGEND_ROW / 2;
        glyph(area, (LEGEND_PAD, y), GLYPH, dash, style)?;
        area.draw(&Text::new(
            name.to_string(),
            (LEGEND_PAD + GLYPH + 8, y),
            font.clone(),
        ))
        .map_err(err)?;
    }
    Ok(())
}

pub(super) fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &LinePlot,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    draw_marked_lines(root, p, &[])
}

/// [`draw_lines`] with vertical lines `marks` across the plot, after the series.
pub(super) fn draw_marked_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &LinePlot,
    marks: &[Mark],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root
        .margin(TITLE_HEADROOM, 0, 0, 0)
        .titled(&p.title, ("sans-serif", TITLE_FONT))
        .map_err(err)?;
    let (w, _) = root.dim_in_pixel();
    let xs = x_range(p);
    let marks: Vec<&Mark> = marks
        .iter()
        .filter(|m| m.x.is_finite() && (xs.0..=xs.1).contains(&m.x))
        .collect();
    let rows: Vec<Entry> = p
        .series
        .iter()
        .map(|s| (s.name.as_str(), s.dash, s.style()))
        .chain(marks.iter().map(|m| (m.name.as_str(), m.dash, m.style())))
        .collect();
    let plot = if rows.len() > 1 {
        let labels: Vec<&str> = rows.iter().map(|r| r.0).collect();
        let lw = legend_width(&root, &labels).min(w / 3);
        let (plot, legend) = root.split_horizontally(w - lw);
        draw_legend(&legend, &rows)?;
        plot
    } else {
        root
    };
    let ys = range(
        p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)),
        p.log_y,
    );
    let (x_span, y_span) = (xs.1 - xs.0, ys.1 - ys.0);
    let x_fmt = move |v: &f64| {
        if p.integer_x {
            integer_tick_label(*v)
        } else {
            tick_label(*v, x_span)
        }
    };
    let mut b = ChartBuilder::on(&plot);
    b.margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(75);
    macro_rules! body {
        ($chart:expr, $y_fmt:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_label_formatter(&x_fmt)
                .y_label_formatter($y_fmt)
                .x_desc(&p.x_label)
                .y_desc(&p.y_label)
                .label_style(("sans-serif", LABEL_FONT))
                .light_line_style(BLACK.mix(0.04))
                .bold_line_style(BLACK.mix(0.15))
                .draw()
                .map_err(err)?;
            for s in &p.series {
                let style = s.style();
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|q| q.1.is_finite() && (!p.log_y || q.1 > 0.0))
                    .collect();
                if s.dash == Dash::Markers {
                    chart
                        .draw_series(pts.into_iter().map(|q| Circle::new(q, 2, style.filled())))
                        .map_err(err)?;
                    continue;
                }
                match s.dash.pattern() {
                    None => chart
                        .draw_series(LineSeries::new(pts, style))
                        .map_err(err)?,
                    Some((on, off)) => chart
                        .draw_series(DashedLineSeries::new(pts, on, off, style))
                        .map_err(err)?,
                };
            }
            for m in &marks {
                let pts = vec![(m.x, ys.0), (m.x, ys.1)];
                match m.dash.pattern() {
                    None => chart
                        .draw_series(LineSeries::new(pts, m.style()))
                        .map_err(err)?,
                    Some((on, off)) => chart
                        .draw_series(DashedLineSeries::new(pts, on, off, m.style()))
                        .map_err(err)?,
                };
            }
        }};
    }
    if p.log_y {
        body!(
            b.build_cartesian_2d(xs.0..xs.1, (ys.0..ys.1).log_scale())
                .map_err(err)?,
            &|v: &f64| log_tick_label(*v)
        );
    } else {
        body!(
            b.build_cartesian_2d(xs.0..xs.1, ys.0..ys.1).map_err(err)?,
            &|v: &f64| tick_label(*v, y_span)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashed_series_draw_a_dashed_legend_glyph() {
        // The legend glyph of the m̂ plot's "true" lines is dashed: the SVG holds several short
        // segments of the glyph's row, not one 32 px line.
        register_font();
        let p = LinePlot {
            title: "t".into(),
            x_label: "t".into(),
            y_label: "m".into(),
            log_y: false,
            integer_x: false,
            series: vec![
                Series::solid("estimate", vec![(0.0, 0.0), (1.0, 1.0)], 0),
                Series::solid("true", vec![(0.0, 0.5), (1.0, 0.5)], 0).stroked(Dash::Dashed, 1),
            ],
        };
        let mut svg = String::new();
        {
            let area = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            draw_lines(&area, &p).unwrap();
            area.present().unwrap();
        }
        // The legend frame stands right of the plot area, off the data.
        let frame_x: f64 = svg
            .lines()
            .find(|l| l.starts_with("<rect") && l.contains("opacity=\"0.5\""))
            .and_then(|l| l.split("x=\"").nth(1))
            .and_then(|v| v.split('"').next())
            .and_then(|v| v.parse().ok())
            .expect("legend frame");
        let first_x = |l: &str| -> f64 {
            l.split("points=\"")
                .nth(1)
                .and_then(|v| v.split(',').next())
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0)
        };
        let glyphs: Vec<&str> = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && first_x(l) > frame_x)
            .collect();
        // One solid 32 px segment for "estimate", 32 px in 6 px dashes (4 of them) for "true".
        let solid = glyphs
            .iter()
            .filter(|l| l.contains("stroke-width=\"2\""))
            .count();
        let dashes = glyphs
            .iter()
            .filter(|l| l.contains("stroke-width=\"1\""))
            .count();
        assert_eq!(solid, 1, "{glyphs:?}");
        assert!(dashes >= 3, "dashed glyph: {glyphs:?}");
        assert!(frame_x > 0.7 * SIZE.0 as f64, "legend at x = {frame_x}");
    }

    #[test]
    fn marks_stand_across_the_plot_with_a_legend_entry_and_only_within_the_data() {
        register_font();
        let p = LinePlot {
            title: "t".into(),
            x_label: "t".into(),
            y_label: "norm".into(),
            log_y: true,
            integer_x: false,
            series: vec![Series::solid("norm", vec![(0.0, 1.0), (2.0, 1e-3)], 0)],
        };
        let mark = |name: &str, x: f64| Mark {
            name: name.into(),
            x,
            colour: 1,
            dash: Dash::Solid,
            width: 3,
        };
        let mut svg = String::new();
        {
            let area = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            let marks = [mark("kept", 1.5), mark("dropped", 2.5)];
            draw_marked_lines(&area, &p, &marks).unwrap();
            area.present().unwrap();
        }
        assert!(svg.contains("kept") && !svg.contains("dropped"));
        // One vertical 3 px line on the plot (the other 3 px polyline is the legend glyph).
        let vertical = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains("stroke-width=\"3\""))
            .filter_map(|l| l.split("points=\"").nth(1)?.split('"').next())
            .filter(|pts| {
                let xs: Vec<&str> = pts
                    .split_whitespace()
                    .filter_map(|q| q.split(',').next())
                    .collect();
                xs.len() == 2 && xs[0] == xs[1]
            })
            .count();
        assert_eq!(vertical, 1, "{svg}");
    }
}
