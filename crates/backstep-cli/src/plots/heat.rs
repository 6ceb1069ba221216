//! Heat maps with a colour bar.

use super::*;

/// A heat map of u(x, t) (or of a kernel on the triangle) with a colour bar; NaN cells are left
/// blank.
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Colour bar label (the quantity shown).
    pub value_label: String,
    /// Horizontal coordinates (times of the rows of `values`).
    pub t: Vec<f64>,
    /// Vertical coordinates (grid points of the columns of `values`).
    pub x: Vec<f64>,
    /// `values[k][j]` = u(x_j, t_k).
    pub values: Vec<Vec<f64>>,
    /// Colour map choice.
    pub scale: Scale,
    /// A given colour map (e.g. one shared by a kernel and its approximation); overrides
    /// `scale`.
    pub colours: Option<ColourMap>,
}

/// Width of the colour bar column (bar, tick labels, label).
pub(super) const BAR_AREA: u32 = 105;
/// Top margin of heat maps (room for the colour bar's label).
pub(super) const HEAT_TOP: u32 = 32;

/// A vertical colour bar for `map` in `area`, its ends aligned with a plot whose area starts
/// `top` px below and ends `bottom` px above the edges of `area`; tick labels and `label` on the
/// right.
pub(super) fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &ColourMap,
    label: &str,
    (top, bottom): (u32, u32),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let span = map.hi - map.lo;
    let fmt = move |v: &f64| tick_label(*v, span);
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_left(10)
        .margin_right(5)
        .set_label_area_size(LabelAreaPosition::Right, 65)
        .build_cartesian_2d(0.0..1.0, map.lo..map.hi)
        .map_err(err)?;
    const STEPS: usize = 256;
    chart
        .draw_series((0..STEPS).map(|i| {
            let a = map.lo + span * i as f64 / STEPS as f64;
            let b = map.lo + span * (i + 1) as f64 / STEPS as f64;
            Rectangle::new([(0.0, a), (1.0, b)], map.colour(0.5 * (a + b)).filled())
        }))
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .set_all_tick_mark_size(4)
        .y_label_formatter(&fmt)
        .label_style(("sans-serif", LABEL_FONT))
        .draw()
        .map_err(err)?;
    // The quantity's name above the bar.
    let plot = chart.plotting_area();
    let (px, py) = plot.get_pixel_range();
    let (ax, ay) = area.get_base_pixel();
    area.draw(&Text::new(
        label.to_string(),
        ((px.start + px.end) / 2 - ax, py.start - ay - 6),
        ("sans-serif", LABEL_FONT)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Bottom)),
    ))
    .map_err(err)?;
    chart
        .plotting_area()
        .draw(&Rectangle::new(
            [(0.0, map.lo), (1.0, map.hi)],
            ShapeStyle::from(&BLACK).stroke_width(1),
        ))
        .map_err(err)?;
    Ok(())
}

/// The extent of cell `i` of the centres `v`: halfway to the neighbours, the ends at the ends.
pub(super) fn cell(v: &[f64], i: usize) -> (f64, f64) {
    let lo = if i == 0 {
        v[0]
    } else {
        0.5 * (v[i - 1] + v[i])
    };
    let hi = if i + 1 == v.len() {
        v[i]
    } else {
        0.5 * (v[i] + v[i + 1])
    };
    (lo, hi)
}

pub(super) fn axis_range(v: &[f64]) -> (f64, f64) {
    let (lo, hi) = (v[0], v[v.len() - 1]);
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    }
}

pub(super) fn draw_heat<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    h: &HeatMap,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    if h.t.is_empty() || h.x.is_empty() {
        return Err(anyhow!("plotting failed: empty heat map {}", h.title));
    }
    let map = h
        .colours
        .unwrap_or_else(|| ColourMap::for_values(h.values.iter().flatten().copied(), h.scale));
    let root = root
        .margin(TITLE_HEADROOM, 0, 0, 0)
        .titled(&h.title, ("sans-serif", TITLE_FONT))
        .map_err(err)?;
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w - BAR_AREA);
    draw_colour_bar(
        &bar,
        &map,
        &h.value_label,
        (HEAT_TOP, MARGIN + X_LABEL_AREA),
    )?;
    let (t0, t1) = axis_range(&h.t);
    let (x0, x1) = axis_range(&h.x);
    let fx = move |v: &f64| tick_label(*v, t1 - t0);
    let fy = move |v: &f64| tick_label(*v, x1 - x0);
    let mut chart = ChartBuilder::on(&main)
        .margin(MARGIN)
        .margin_top(HEAT_TOP)
        .margin_right(0)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, x0..x1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(&h.x_label)
        .y_desc(&h.y_label)
        .label_style(("sans-serif", LABEL_FONT))
        .draw()
        .map_err(err)?;
    let (nt, nx) = (h.t.len(), h.x.len());
    chart
        .draw_series((0..nt).flat_map(|k| {
            let (ta, tb) = cell(&h.t, k);
            let map = &map;
            (0..nx)
                .filter(move |&j| h.values[k][j].is_finite())
                .map(move |j| {
                    let (xa, xb) = cell(&h.x, j);
                    Rectangle::new([(ta, xa), (tb, xb)], map.colour(h.values[k][j]).filled())
                })
        }))
        .map_err(err)?;
    Ok(())
}
