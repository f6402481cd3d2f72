//! SVG plots (plotters' SVG backend): line charts on linear or log–log
//! axes, and the stability heat map.
//!
//! Why plotters and not hand-written SVG: axes with readable ticks on log
//! scales, legends and clipping are most of the work of a plot, and
//! plotters does them well; with only its `svg_backend` feature it pulls in
//! no font or image libraries (it estimates text sizes), and it sits behind
//! the `cli` feature, so library users never compile it.
//!
//! Log axes are drawn by plotting `log₁₀` of the values on linear axes and
//! labelling ticks with the powers they stand for, so one code path serves
//! both kinds of axes.

use plotters::prelude::*;
use std::path::Path;

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points, in order.
    pub points: Vec<(f64, f64)>,
    /// Draw markers at the points.
    pub markers: bool,
}

/// A line chart.
#[derive(Clone, Debug)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The lines.
    pub series: Vec<Series>,
}

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of series `i` (shared by charts so integrators keep colours).
pub fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

fn axis(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0 && v.is_finite()).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn tick(v: f64, log: bool) -> String {
    if log {
        let p = 10f64.powf(v);
        if (v - v.round()).abs() < 1e-9 {
            format!("1e{}", v.round() as i64)
        } else {
            format!("{p:.0e}")
        }
    } else if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e4) {
        format!("{v:.1e}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Draw `chart` into the SVG file `path`.
pub fn line_chart(path: &Path, chart: &LineChart) -> Result<(), String> {
    line_chart_marked(path, chart, &Marks::default())
}

/// What a work-precision chart adds to a line chart: hollow markers for
/// some points and a shaded floor.
#[derive(Clone, Debug, Default)]
pub struct Marks {
    /// `hollow[i][k]`: draw point `k` of series `i` as a hollow marker
    /// (missing entries are filled).
    pub hollow: Vec<Vec<bool>>,
    /// Shade the band below this y value (data units), labelled `floor_label`.
    pub floor: Option<f64>,
    /// Legend text of the shaded band.
    pub floor_label: String,
}

/// Draw `chart` with `marks` into the SVG file `path`. The axes span the
/// points given (and the floor), so the caller decides what is drawn.
pub fn line_chart_marked(path: &Path, chart: &LineChart, marks: &Marks) -> Result<(), String> {
    let pts: Vec<Vec<(f64, f64)>> = chart
        .series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .filter_map(|&(x, y)| Some((axis(x, chart.log_x)?, axis(y, chart.log_y)?)))
                .collect()
        })
        .collect();
    let (x0, x1) = range(pts.iter().flatten().map(|p| p.0));
    let floor = marks.floor.and_then(|f| axis(f, chart.log_y));
    let (y0, y1) = range(pts.iter().flatten().map(|p| p.1).chain(floor));
    let root = SVGBackend::new(path, (760, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (lx, ly) = (chart.log_x, chart.log_y);
    c.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .x_label_formatter(&|v| tick(*v, lx))
        .y_label_formatter(&|v| tick(*v, ly))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    if let Some(f) = floor {
        let band = RGBColor(200, 200, 200).mix(0.5);
        c.draw_series(std::iter::once(Rectangle::new(
            [(x0, y0), (x1, f.min(y1))],
            band.filled(),
        )))
        .map_err(err)?
        .label(marks.floor_label.as_str())
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], band.filled()));
    }
    for (i, (s, p)) in chart.series.iter().zip(&pts).enumerate() {
        let col = color(i);
        c.draw_series(LineSeries::new(p.iter().copied(), col.stroke_width(2)))
            .map_err(err)?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
        if s.markers {
            // Hollow flags follow the series' points, skipping those the
            // axes could not show (as `pts` does).
            let flags: Vec<bool> = s
                .points
                .iter()
                .enumerate()
                .filter(|(_, &(x, y))| {
                    axis(x, chart.log_x).is_some() && axis(y, chart.log_y).is_some()
                })
                .map(|(k, _)| marks.hollow.get(i).and_then(|h| h.get(k)).copied() == Some(true))
                .collect();
            c.draw_series(p.iter().zip(flags).map(|(&q, hollow)| {
                if hollow {
                    Circle::new(q, 4, col.stroke_width(2))
                } else {
                    Circle::new(q, 3, col.filled())
                }
            }))
            .map_err(err)?;
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A stability map over a grid of (x = dt, y = ks), log–log: each cell
/// green (stable) or red (unstable), grey when not run, and `limit`
/// drawn as a black line (the theoretical stability limit).
#[derive(Clone, Debug)]
pub struct StabilityMap {
    /// Title.
    pub title: String,
    /// Cell centres along x (sorted, positive).
    pub xs: Vec<f64>,
    /// Cell centres along y (sorted, positive).
    pub ys: Vec<f64>,
    /// `cells[j][i]` for `ys[j]`, `xs[i]`.
    pub cells: Vec<Vec<Option<bool>>>,
    /// The theoretical limit, `(x, y)` points.
    pub limit: Vec<(f64, f64)>,
    /// X label.
    pub x_label: String,
    /// Y label.
    pub y_label: String,
}

fn edges(c: &[f64]) -> Vec<f64> {
    let l: Vec<f64> = c.iter().map(|v| v.log10()).collect();
    let mut e = Vec::with_capacity(l.len() + 1);
    let half = |i: usize| {
        if l.len() > 1 {
            0.5 * (l[i + 1] - l[i])
        } else {
            0.5
        }
    };
    e.push(l[0] - half(0));
    for i in 0..l.len() {
        let h = if i + 1 < l.len() {
            half(i)
        } else {
            half(i.saturating_sub(1))
        };
        e.push(l[i] + h);
    }
    e
}

/// Draw `map` into the SVG file `path`.
pub fn stability_map(path: &Path, map: &StabilityMap) -> Result<(), String> {
    if map.xs.is_empty() || map.ys.is_empty() {
        return Err("empty stability map".into());
    }
    let ex = edges(&map.xs);
    let ey = edges(&map.ys);
    let root = SVGBackend::new(path, (560, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .caption(&map.title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(ex[0]..ex[ex.len() - 1], ey[0]..ey[ey.len() - 1])
        .map_err(err)?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc(map.x_label.as_str())
        .y_desc(map.y_label.as_str())
        .x_label_formatter(&|v| tick(*v, true))
        .y_label_formatter(&|v| tick(*v, true))
        .draw()
        .map_err(err)?;
    let mut rects = Vec::new();
    for (j, row) in map.cells.iter().enumerate() {
        for (i, cell) in row.iter().enumerate() {
            let col = match cell {
                Some(true) => RGBColor(120, 200, 120),
                Some(false) => RGBColor(230, 110, 100),
                None => RGBColor(200, 200, 200),
            };
            rects.push(Rectangle::new(
                [(ex[i], ey[j]), (ex[i + 1], ey[j + 1])],
                col.filled(),
            ));
        }
    }
    c.draw_series(rects).map_err(err)?;
    let limit: Vec<(f64, f64)> = map
        .limit
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.log10(), y.log10()))
        .filter(|(x, y)| {
            *x >= ex[0] && *x <= ex[ex.len() - 1] && *y >= ey[0] && *y <= ey[ey.len() - 1]
        })
        .collect();
    c.draw_series(LineSeries::new(limit, BLACK.stroke_width(2)))
        .map_err(err)?
        .label("theoretical limit")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
