//! PNG plots for the studies: line and marker series in one or several panels, and a heatmap with a
//! colour bar and marked points.
//!
//! Text is drawn with plotters' `ttf` feature, which finds a system font ("sans-serif") through
//! fontconfig: on Debian that needs `libfontconfig1-dev` (build) and a font such as `fonts-dejavu-core`.

use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};
use std::path::Path;

/// Default figure size: legible at a glance.
pub const FIGURE_PX: (u32, u32) = (1200, 800);

/// Colours that stay apart from each other and from a white background.
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const CYAN: RGBColor = RGBColor(23, 190, 207);
pub const GREY: RGBColor = RGBColor(110, 110, 110);

const FONT: &str = "sans-serif";

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    Line,
    Dashed,
    /// Markers only: an X at each point.
    Cross,
    /// A line with a small circle at each point.
    LineDot,
}

/// One labelled series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    pub color: RGBColor,
}

impl Series {
    pub fn new(label: &str, points: Vec<(f64, f64)>, style: Style, color: RGBColor) -> Self {
        Series {
            label: label.to_string(),
            points,
            style,
            color,
        }
    }
}

/// One chart: a title, axis labels (with units) and its series.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Where the legend goes: pick the corner the data leave empty.
    pub legend: Legend,
}

/// A corner of a panel for its legend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Legend {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

impl Legend {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::UpperRight => SeriesLabelPosition::UpperRight,
            Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

impl Panel {
    /// A panel with its legend in the upper right corner.
    pub fn new(title: &str, x_label: &str, y_label: &str, series: Vec<Series>) -> Self {
        Panel {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            series,
            legend: Legend::UpperRight,
        }
    }

    pub fn legend_at(mut self, corner: Legend) -> Self {
        self.legend = corner;
        self
    }
}

/// A heatmap over a regular grid: `z[ix][iy]` is the value of the cell centred on (x[ix], y[iy]).
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub z_label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<Vec<f64>>,
    /// Points drawn on top, with a legend entry each.
    pub marks: Vec<Marked>,
    /// Colour by log10(z) (values ≤ 0 are drawn grey): for surfaces spanning decades.
    pub log_z: bool,
}

/// A point marked on a heatmap.
#[derive(Debug, Clone)]
pub struct Marked {
    pub label: String,
    pub x: f64,
    pub y: f64,
    pub color: RGBColor,
}

/// A plotting failure, as text: drawing errors carry backend types that callers do not need.
#[derive(Debug)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// Several panels stacked vertically under an optional overall title.
pub fn panels_png(
    path: &Path,
    title: &str,
    panels: &[Panel],
    size_px: (u32, u32),
) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError("no panel to draw".into()));
    }
    let root = BitMapBackend::new(path, size_px).into_drawing_area();
    draw_panels(&root, title, panels)?;
    root.present().map_err(err)?;
    Ok(())
}

/// [`panels_png`] into an RGB buffer, for the tests that look at the pixels.
#[cfg(test)]
fn panels_rgb(panels: &[Panel], size_px: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    let mut buf = vec![0u8; size_px.0 as usize * size_px.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size_px).into_drawing_area();
        draw_panels(&root, "", panels)?;
        root.present().map_err(err)?;
    }
    Ok(buf)
}

fn draw_panels(
    root: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let body = if title.is_empty() {
        root.clone()
    } else {
        root.titled(title, (FONT, 30)).map_err(err)?
    };
    let areas = body.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

/// The smallest range holding every finite value, padded by 5 % so nothing sits on the frame.
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn draw_panel(area: &DrawingArea<BitMapBackend, Shift>, panel: &Panel) -> Result<(), PlotError> {
    let all = || panel.series.iter().flat_map(|s| s.points.iter().copied());
    let (x0, x1) = padded_range(all().map(|p| p.0));
    let (y0, y1) = padded_range(all().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 24))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for s in &panel.series {
        draw_series(&mut chart, s)?;
    }
    chart
        .configure_series_labels()
        .position(panel.legend.position())
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A line through data points, stroked one straight piece at a time.
///
/// plotters strokes a wide polyline (`LineSeries`, `DashedLineSeries`) as one polygon with mitred
/// joins, and at a near-reversal of a dense series (a chattering current: many samples per
/// pixel) the inner mitre point lands far from the data: the polygon then reached across the
/// panel and beyond it, and its self-overlaps left gaps (the "u commanded" dip that was not in
/// the recording). A two-point path has no join, so each piece is drawn exactly where its data
/// are; the pieces' ends overlap by the line's width, which hides the missing joins.
struct Stroke {
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    /// (on, off) lengths in pixels for a dashed line, along the whole line.
    dash_px: Option<(f64, f64)>,
}

impl<'a> PointCollection<'a, (f64, f64)> for &'a Stroke {
    type Point = &'a (f64, f64);
    type IntoIter = &'a [(f64, f64)];
    fn point_iter(self) -> Self::IntoIter {
        &self.points
    }
}

impl<DB: DrawingBackend> Drawable<DB> for Stroke {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let mut dash = DashWalker::new(self.dash_px);
        let mut last: Option<BackendCoord> = None;
        for p in pos {
            if let Some(a) = last.filter(|a| *a != p) {
                for (from, to) in dash.pieces(a, p) {
                    backend.draw_path([from, to], &self.style)?;
                }
            }
            if last != Some(p) {
                last = Some(p);
            }
        }
        Ok(())
    }
}

/// Where a dash pattern is along a line: splits each straight piece into its drawn parts.
struct DashWalker {
    pattern: Option<(f64, f64)>,
    /// Distance into the current period (on, then off), in pixels.
    phase: f64,
}

impl DashWalker {
    fn new(pattern: Option<(f64, f64)>) -> Self {
        Self {
            pattern,
            phase: 0.0,
        }
    }

    /// The drawn parts of the piece from `a` to `b` (all of it without a pattern).
    fn pieces(&mut self, a: BackendCoord, b: BackendCoord) -> Vec<(BackendCoord, BackendCoord)> {
        let Some((on, off)) = self.pattern else {
            return vec![(a, b)];
        };
        let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
        let len = dx.hypot(dy);
        let at = |d: f64| {
            let t = d / len;
            (a.0 + (dx * t).round() as i32, a.1 + (dy * t).round() as i32)
        };
        let mut out = Vec::new();
        let mut d = 0.0;
        while d < len {
            let (edge, drawn) = if self.phase < on {
                (on, true)
            } else {
                (on + off, false)
            };
            let step = (edge - self.phase).min(len - d);
            if drawn {
                out.push((at(d), at(d + step)));
            }
            d += step;
            self.phase += step;
            if self.phase >= on + off {
                self.phase = 0.0;
            }
        }
        out
    }
}

fn draw_series<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, s: &Series) -> Result<(), PlotError> {
    let color = s.color;
    let line = ShapeStyle::from(&color).stroke_width(2);
    let pts = s
        .points
        .iter()
        .copied()
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let stroke = |dash_px| Stroke {
        points: pts.clone().collect(),
        style: line,
        dash_px,
    };
    let ann = match s.style {
        Style::Line => chart.draw_series(std::iter::once(stroke(None))),
        Style::Dashed => chart.draw_series(std::iter::once(stroke(Some((10.0, 6.0))))),
        Style::Cross => chart.draw_series(pts.map(|p| Cross::new(p, 6, color.stroke_width(2)))),
        Style::LineDot => {
            chart
                .draw_series(std::iter::once(stroke(None)))
                .map_err(err)?;
            chart.draw_series(pts.map(|p| Circle::new(p, 3, color.filled())))
        }
    }
    .map_err(err)?;
    if s.label.is_empty() {
        return Ok(());
    }
    let ann = ann.label(&s.label);
    match s.style {
        Style::Cross => ann.legend(move |(x, y)| Cross::new((x + 10, y), 6, color.stroke_width(2))),
        _ => ann.legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
        }),
    };
    Ok(())
}

/// A heatmap with a colour bar on the right and the marked points on top.
pub fn heatmap_png(path: &Path, map: &Heatmap) -> Result<(), PlotError> {
    check_grid(map)?;
    let root = BitMapBackend::new(path, FIGURE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (main, bar) = root.split_horizontally(FIGURE_PX.0 - 170);
    let z: Vec<Vec<f64>> = if map.log_z {
        let log = |v: f64| if v > 0.0 { v.log10() } else { f64::NAN };
        map.z
            .iter()
            .map(|col| col.iter().map(|&v| log(v)).collect())
            .collect()
    } else {
        map.z.clone()
    };
    let (z0, z1) = z_range(&z);
    draw_cells(&main, map, &z, z0, z1)?;
    let fmt = |v: &f64| {
        if map.log_z {
            format!("{:.0e}", 10f64.powf(*v))
        } else {
            tick_label(*v)
        }
    };
    draw_colour_bar(&bar, &map.z_label, z0, z1, &fmt)?;
    root.present().map_err(err)?;
    Ok(())
}

fn check_grid(map: &Heatmap) -> Result<(), PlotError> {
    if map.x.len() < 2 || map.y.len() < 2 {
        return Err(PlotError("heatmap needs at least 2×2 cells".into()));
    }
    if map.z.len() != map.x.len() || map.z.iter().any(|col| col.len() != map.y.len()) {
        return Err(PlotError("heatmap z does not match the x/y grid".into()));
    }
    Ok(())
}

/// One point per hop on the hop axis (hop i at x = i, 1-based), y from the hop's record.
pub fn per_hop<T>(hops: &[T], y: impl Fn(&T) -> f64) -> Vec<(f64, f64)> {
    hops.iter()
        .enumerate()
        .map(|(i, h)| ((i + 1) as f64, y(h)))
        .collect()
}

/// The terrain under each hop as a step line over the hop axis (hop i at x = i, 1-based), raised
/// by L0: the hip height at touchdown, as the paper's apex figures draw it.
pub fn terrain_steps(ground_m: impl Iterator<Item = f64>, l0_m: f64) -> Vec<(f64, f64)> {
    ground_m
        .enumerate()
        .flat_map(|(i, g)| {
            let hop = (i + 1) as f64;
            [(hop - 0.5, g + l0_m), (hop + 0.5, g + l0_m)]
        })
        .collect()
}

/// An axis tick: plain decimals in the usual range, scientific notation for tiny or huge values,
/// and never "-0".
pub fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

fn z_range(z: &[Vec<f64>]) -> (f64, f64) {
    let (lo, hi) = z
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

/// Half a cell on each side of the outer centres, so every cell is drawn whole; an axis whose
/// centres are all ≥ 0 (a friction) does not run below 0, its first cell is then half as wide.
fn cell_edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    let mut e = Vec::with_capacity(n + 1);
    let first = c[0] - 0.5 * (c[1] - c[0]);
    e.push(if c[0] >= 0.0 { first.max(0.0) } else { first });
    for i in 0..n - 1 {
        e.push(0.5 * (c[i] + c[i + 1]));
    }
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

/// Viridis-like map from 0..1: dark blue through green to yellow, monotone in lightness.
pub fn colour_of(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (STOPS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(STOPS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn draw_cells(
    area: &DrawingArea<BitMapBackend, Shift>,
    map: &Heatmap,
    z: &[Vec<f64>],
    z0: f64,
    z1: f64,
) -> Result<(), PlotError> {
    let xe = cell_edges(&map.x);
    let ye = cell_edges(&map.y);
    let mut chart = ChartBuilder::on(area)
        .caption(&map.title, (FONT, 26))
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(xe[0]..xe[xe.len() - 1], ye[0]..ye[ye.len() - 1])
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(&map.x_label)
        .y_desc(&map.y_label)
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(err)?;
    let cells = (0..map.x.len()).flat_map(|ix| (0..map.y.len()).map(move |iy| (ix, iy)));
    chart
        .draw_series(cells.map(|(ix, iy)| {
            let v = z[ix][iy];
            let fill = if v.is_finite() {
                colour_of((v - z0) / (z1 - z0)).filled()
            } else {
                GREY.filled()
            };
            Rectangle::new([(xe[ix], ye[iy]), (xe[ix + 1], ye[iy + 1])], fill)
        }))
        .map_err(err)?;
    for m in &map.marks {
        let color = m.color;
        chart
            .draw_series(std::iter::once(Circle::new(
                (m.x, m.y),
                9,
                ShapeStyle::from(&color).filled(),
            )))
            .map_err(err)?
            .label(&m.label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, color.filled()));
        chart
            .draw_series(std::iter::once(Circle::new(
                (m.x, m.y),
                9,
                WHITE.stroke_width(2),
            )))
            .map_err(err)?;
    }
    if !map.marks.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn draw_colour_bar(
    area: &DrawingArea<BitMapBackend, Shift>,
    label: &str,
    z0: f64,
    z1: f64,
    fmt: &dyn Fn(&f64) -> String,
) -> Result<(), PlotError> {
    const STEPS: usize = 200;
    let mut chart = ChartBuilder::on(area)
        .margin_top(60)
        .margin_bottom(70)
        .margin_right(10)
        .y_label_area_size(95)
        .build_cartesian_2d(0.0..1.0, z0..z1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(fmt)
        .y_desc(label)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(err)?;
    let dz = (z1 - z0) / STEPS as f64;
    chart
        .draw_series((0..STEPS).map(|i| {
            let lo = z0 + i as f64 * dz;
            let colour = colour_of((i as f64 + 0.5) / STEPS as f64);
            Rectangle::new([(0.0, lo), (1.0, lo + dz)], colour.filled())
        }))
        .map_err(err)?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn terrain_steps_span_each_hop_at_its_ground_plus_l0() {
        let steps = terrain_steps([0.01, -0.02].into_iter(), 0.5);
        assert_eq!(steps, [(0.5, 0.51), (1.5, 0.51), (1.5, 0.48), (2.5, 0.48)]);
    }

    #[test]
    fn cell_edges_bracket_every_centre_by_half_a_step() {
        let e = cell_edges(&[1.0, 2.0, 3.0]);
        assert_eq!(e, vec![0.5, 1.5, 2.5, 3.5]);
        let e = cell_edges(&[-1.0, 0.0, 1.0]);
        assert_eq!(e, vec![-1.5, -0.5, 0.5, 1.5]);
    }

    #[test]
    fn a_non_negative_axis_does_not_run_below_zero() {
        // The robustness map's b1 starts at 0: its axis starts there too.
        let e = cell_edges(&[0.0, 1.0, 2.0]);
        assert_eq!(e, vec![0.0, 0.5, 1.5, 2.5]);
    }

    #[test]
    fn colour_map_ends_are_its_first_and_last_stops() {
        assert_eq!(colour_of(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour_of(1.0), RGBColor(253, 231, 37));
        assert_eq!(colour_of(f64::NAN), colour_of(0.0));
    }

    #[test]
    fn tick_labels_are_short_and_never_negative_zero() {
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(30.0), "30");
        assert_eq!(tick_label(0.00007), "7.0e-5");
    }

    #[test]
    fn padded_range_ignores_non_finite_and_pads() {
        let (lo, hi) = padded_range([1.0, f64::NAN, 3.0].into_iter());
        assert!((lo - 0.9).abs() < 1e-12 && (hi - 3.1).abs() < 1e-12);
    }

    #[test]
    fn mismatched_heatmap_is_refused() {
        let map = Heatmap {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            z_label: String::new(),
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0],
            z: vec![vec![0.0, 1.0]],
            marks: vec![],
            log_z: false,
        };
        assert!(check_grid(&map).is_err());
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("hopper-plot-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn is_png(path: &Path) -> bool {
        let bytes = std::fs::read(path).unwrap();
        bytes.len() > 5_000 && bytes.starts_with(&[0x89, b'P', b'N', b'G'])
    }

    /// Rows of the `(w, h)` RGB image `buf` holding pixels of exactly `c`: (first, last, count).
    fn rows_of(buf: &[u8], (w, h): (u32, u32), c: RGBColor) -> Vec<(usize, usize)> {
        let mut rows = Vec::new();
        for y in 0..h as usize {
            let row = &buf[y * w as usize * 3..(y + 1) * w as usize * 3];
            let n = row
                .chunks(3)
                .filter(|p| (p[0], p[1], p[2]) == (c.0, c.1, c.2))
                .count();
            if n > 0 {
                rows.push((y, n));
            }
        }
        rows
    }

    /// The row where most pixels have colour `c` (a horizontal reference line).
    fn line_row(buf: &[u8], size: (u32, u32), c: RGBColor) -> usize {
        rows_of(buf, size, c)
            .into_iter()
            .max_by_key(|&(_, n)| n)
            .unwrap()
            .0
    }

    #[test]
    fn a_dash_pattern_runs_on_across_pieces() {
        let mut w = DashWalker::new(Some((10.0, 6.0)));
        assert_eq!(
            w.pieces((0, 0), (40, 0)),
            [((0, 0), (10, 0)), ((16, 0), (26, 0)), ((32, 0), (40, 0))]
        );
        // The next piece goes on with the dash begun at 32: 2 px more, then a gap.
        assert_eq!(
            w.pieces((40, 0), (40, 20)),
            [((40, 0), (40, 2)), ((40, 8), (40, 18))]
        );
        assert_eq!(
            DashWalker::new(None).pieces((1, 2), (3, 4)),
            [((1, 2), (3, 4))]
        );
    }

    /// A long recording's current: 20 000 samples on a 1400 px wide figure, jumping between 5
    /// and 15 from one sample to the next (a saturating, chattering current), between two
    /// reference lines at 4 and 16. Nothing of the series may be drawn beyond them (plotters
    /// joins a wide polyline's segments with mitres; at a near-reversal the inner mitre point
    /// lies far from the data, which drew a "u commanded" dip that was not in the recording).
    #[test]
    fn a_chattering_series_is_drawn_within_its_values() {
        let mut state = 1u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<(f64, f64)> = (0..20_000)
            .map(|i| (f64::from(i) * 1e-3, 5.0 + 10.0 * next()))
            .collect();
        let flat = |y: f64| vec![(0.0, y), (20.0, y)];
        let panel = Panel::new(
            "current",
            "t (s)",
            "u (A)",
            vec![
                Series::new("u", pts, Style::Line, BLUE),
                Series::new("", flat(4.0), Style::Line, GREEN),
                Series::new("", flat(16.0), Style::Line, GREY),
            ],
        );
        let size = (1400, 400);
        let buf = panels_rgb(&[panel], size).unwrap();
        let (below, above) = (line_row(&buf, size, GREEN), line_row(&buf, size, GREY));
        assert!(above + 50 < below, "the reference lines: {above} {below}");
        let outside: Vec<(usize, usize)> = rows_of(&buf, size, BLUE)
            .into_iter()
            .filter(|&(y, _)| y > below + 1 || y + 1 < above)
            .collect();
        assert!(
            outside.is_empty(),
            "series pixels beyond its values (rows {above}..{below}): {outside:?}"
        );
    }

    #[test]
    fn panels_and_heatmap_write_png_files() {
        let sine: Vec<_> = (0..50)
            .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()))
            .collect();
        let marks = sine.iter().step_by(5).copied().collect();
        let series = vec![
            Series::new("line", sine.clone(), Style::Line, BLUE),
            Series::new("marks", marks, Style::Cross, RED),
        ];
        let panel = Panel::new("sine", "t (s)", "y (m)", series);
        let lines = scratch("lines.png");
        panels_png(&lines, "two panels", &[panel.clone(), panel], FIGURE_PX).unwrap();
        assert!(is_png(&lines));
        let map = Heatmap {
            title: "z = x·y".into(),
            x_label: "x (N)".into(),
            y_label: "y (N·s/m)".into(),
            z_label: "z".into(),
            x: (0..4).map(f64::from).collect(),
            y: (0..3).map(f64::from).collect(),
            z: (0..4)
                .map(|i| (0..3).map(|j| f64::from(i * j)).collect())
                .collect(),
            marks: vec![Marked {
                label: "here".into(),
                x: 1.0,
                y: 1.0,
                color: RED,
            }],
            log_z: true,
        };
        let heat = scratch("heat.png");
        heatmap_png(&heat, &map).unwrap();
        assert!(is_png(&heat));
        if std::env::var_os("HOPPER_KEEP_PLOTS").is_none() {
            std::fs::remove_dir_all(heat.parent().unwrap()).unwrap();
        } else {
            eprintln!("kept {}", heat.parent().unwrap().display());
        }
    }
}
