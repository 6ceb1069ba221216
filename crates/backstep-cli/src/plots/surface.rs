//! 3-D surfaces of u(x, t), drawn back to front.

use super::*;

/// A 3-D surface u(x, t) over the (t, x) plane, coloured by height with a colour bar, seen at
/// an angle from above (as the paper's figures).
pub struct Surface {
    /// Title.
    pub title: String,
    /// Label of the time axis.
    pub t_label: String,
    /// Label of the space axis.
    pub x_label: String,
    /// Label of the vertical axis and the colour bar.
    pub value_label: String,
    /// Times (rows of `values`), increasing.
    pub t: Vec<f64>,
    /// Grid points (columns of `values`), increasing.
    pub x: Vec<f64>,
    /// `values[k][j]` = u(x_j, t_k).
    pub values: Vec<Vec<f64>>,
    /// Colour map choice.
    pub scale: Scale,
}

pub(super) fn draw_surface<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &Surface,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    if s.t.len() < 2 || s.x.len() < 2 {
        return Err(anyhow!(
            "plotting failed: surface {} needs 2×2 points",
            s.title
        ));
    }
    let map = ColourMap::for_values(s.values.iter().flatten().copied(), s.scale);
    let root = root
        .margin(TITLE_HEADROOM, 0, 0, 0)
        .titled(&s.title, ("sans-serif", TITLE_FONT))
        .map_err(err)?;
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w - BAR_AREA);
    draw_colour_bar(&bar, &map, &s.value_label, (60, 80))?;
    let (t0, t1) = axis_range(&s.t);
    let (x0, x1) = axis_range(&s.x);
    let (v0, v1) = {
        let (lo, hi) = range(s.values.iter().flatten().copied(), false);
        // The vertical axis includes 0 so the decay to rest reads off the floor.
        (lo.min(0.0), hi.max(0.0))
    };
    // The front corner's x = 1 tick sits lowest: leave it room below.
    let mut chart = ChartBuilder::on(&main)
        .margin(10)
        .margin_bottom(40)
        .build_cartesian_3d(t0..t1, v0..v1, x0..x1)
        .map_err(err)?;
    // Seen from the corner (t = 0, x = 1), from above: t runs to the right, x into the page.
    chart.with_projection(|mut pb| {
        pb.yaw = -0.5;
        pb.pitch = 0.4;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    let (ft, fv, fx) = (
        // No label at t = t0: it would sit on the x = 1 label at the front corner.
        move |v: &f64| {
            if (*v - t0).abs() < 1e-9 * (t1 - t0) {
                String::new()
            } else {
                tick_label(*v, t1 - t0)
            }
        },
        move |v: &f64| tick_label(*v, v1 - v0),
        move |v: &f64| tick_label(*v, x1 - x0),
    );
    chart
        .configure_axes()
        .label_style(("sans-serif", 13))
        .x_formatter(&ft)
        .y_formatter(&fv)
        .z_formatter(&fx)
        .x_labels(6)
        .y_labels(6)
        .z_labels(6)
        .max_light_lines(1)
        .axis_panel_style(BLACK.mix(0.03))
        .bold_grid_style(BLACK.mix(0.15))
        .light_grid_style(BLACK.mix(0.05))
        .draw()
        .map_err(err)?;
    // Quads, far ones first (painter's algorithm), each coloured by its mean value.
    let coord = chart.as_coord_spec();
    let mut quads = Vec::new();
    for k in 0..s.t.len() - 1 {
        for j in 0..s.x.len() - 1 {
            let corners = [(k, j), (k, j + 1), (k + 1, j + 1), (k + 1, j)];
            let vals = corners.map(|(a, b)| s.values[a][b]);
            if vals.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let mean = vals.iter().sum::<f64>() / 4.0;
            let (tc, xc) = (0.5 * (s.t[k] + s.t[k + 1]), 0.5 * (s.x[j] + s.x[j + 1]));
            let depth = coord.projected_depth(&tc, &mean, &xc);
            let pts: Vec<(f64, f64, f64)> = corners
                .iter()
                .zip(vals)
                .map(|(&(a, b), v)| (s.t[a], v, s.x[b]))
                .collect();
            quads.push((depth, pts, mean));
        }
    }
    quads.sort_by_key(|q| std::cmp::Reverse(q.0));
    let edge = ShapeStyle::from(&BLACK.mix(0.12)).stroke_width(1);
    for (_, pts, mean) in quads {
        let mut outline = pts.clone();
        outline.push(pts[0]);
        chart
            .draw_series([Polygon::new(pts, map.colour(mean).filled()).into_dyn()])
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(outline, edge)))
            .map_err(err)?;
    }
    // Axis titles at the ends of the axes.
    let font = ("sans-serif", LABEL_FONT).into_font().color(&BLACK);
    chart
        .draw_series([
            Text::new(
                s.t_label.clone(),
                (0.5 * (t0 + t1), v0, x1 + 0.25 * (x1 - x0)),
                font.clone(),
            ),
            Text::new(
                s.x_label.clone(),
                (t0 - 0.15 * (t1 - t0), v0, 0.5 * (x0 + x1)),
                font.clone(),
            ),
            Text::new(s.value_label.clone(), (t1, v1 + 0.08 * (v1 - v0), x1), font),
        ])
        .map_err(err)?;
    Ok(())
}
