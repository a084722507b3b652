//! # proprio-plot: figures that render anywhere
//!
//! PNG and SVG figures with [plotters], drawn with a font embedded in the binary (DejaVu Sans,
//! `fonts/LICENSE-DejaVu.txt`), so a machine without system fonts renders the same picture.
//! Every file is written to a temporary name beside the target and renamed when complete, so a
//! failed or interrupted plot never leaves a half-written figure.
//!
//! * [`LineChart`]: series of points, each with an optional spread band (mean ± std).
//! * [`Panels`]: several line charts on one page.
//! * [`Heatmap`]: a labelled matrix with its values written in the cells (confusion matrices).
//! * [`draw`]: a bare drawing area for custom pictures (the simulator's hand renderer).
//!
//! ```
//! use proprio_plot::{LineChart, Series};
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("accuracy.png");
//! LineChart::new("Success rate", "fraction of training data", "success rate")
//!     .series(Series::new("RF", vec![(0.1, 0.5), (0.5, 0.8), (1.0, 0.9)]).spread(vec![0.05, 0.03, 0.02]))
//!     .y_range(0.0, 1.0)
//!     .save(&path)
//!     .unwrap();
//! assert!(std::fs::metadata(&path).unwrap().len() > 1000);
//! ```

use std::path::{Path, PathBuf};
use std::sync::Once;

pub use plotters;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// The embedded font: DejaVu Sans (Bitstream Vera license, see `fonts/LICENSE-DejaVu.txt`).
pub static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The font family name every figure uses.
pub const FAMILY: &str = "sans-serif";

/// Errors while drawing or writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: unsupported figure format (expected .png or .svg)")]
    Format { path: PathBuf },
    #[error("figure: {0}")]
    Data(String),
}

/// Registers the embedded font with plotters (once per process).
pub fn init_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded file is a valid TrueType font: a failure here is a build defect.
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("embedded font does not parse"));
        plotters::style::register_font(FAMILY, FontStyle::Bold, FONT)
            .unwrap_or_else(|_| panic!("embedded font does not parse"));
    });
}

/// A categorical palette that stays readable in print (Tableau 10).
pub const PALETTE: [RGBColor; 10] = [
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

/// The colour of series `i`.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A picture that paints itself on any plotters backend; [`save`] writes it as PNG or SVG.
pub trait Figure {
    /// Size in pixels (width, height).
    fn size(&self) -> (u32, u32);
    /// Paints onto `area`, already filled white and with the embedded font registered.
    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

fn temp_path(path: &Path) -> Result<(PathBuf, bool), PlotError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let svg = match ext.as_deref() {
        Some("png") => false,
        Some("svg") => true,
        _ => {
            return Err(PlotError::Format {
                path: path.to_path_buf(),
            })
        }
    };
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("figure");
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // The image encoder picks the format from the extension, so the temporary name keeps it.
    let tmp = dir.join(format!(
        ".{name}.{}.tmp.{}",
        std::process::id(),
        if svg { "svg" } else { "png" }
    ));
    Ok((tmp, svg))
}

fn paint_on<DB: DrawingBackend, F: Figure + ?Sized>(
    root: DrawingArea<DB, Shift>,
    figure: &F,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    figure.paint(&root)?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `figure` to `path` (`.png` or `.svg`): a temporary file beside it, then a rename.
pub fn save<F: Figure + ?Sized>(figure: &F, path: &Path) -> Result<(), PlotError> {
    init_font();
    let (tmp, svg) = temp_path(path)?;
    let size = figure.size();
    let result = if svg {
        paint_on(SVGBackend::new(&tmp, size).into_drawing_area(), figure)
    } else {
        paint_on(BitMapBackend::new(&tmp, size).into_drawing_area(), figure)
    };
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(draw_err(path, e));
    }
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        PlotError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// One line of a [`LineChart`]: points and an optional spread (± band, same length).
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub spread: Option<Vec<f64>>,
    pub dashed: bool,
    /// Markers only, no line (a scatter plot).
    pub points_only: bool,
    /// Palette index of the line (default: the series' position in the chart).
    pub color: Option<usize>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
            spread: None,
            dashed: false,
            points_only: false,
            color: None,
        }
    }

    /// Draws the line in palette colour `i` (so that two series of one thing can share it).
    pub fn color(mut self, i: usize) -> Self {
        self.color = Some(i);
        self
    }

    /// A band of ± `spread[i]` around each point (e.g. the standard deviation over repeats).
    pub fn spread(mut self, spread: Vec<f64>) -> Self {
        self.spread = Some(spread);
        self
    }

    /// Draws the line dashed (e.g. a reference from the paper).
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    /// Draws the markers without a line between them (a scatter plot).
    pub fn points_only(mut self) -> Self {
        self.points_only = true;
        self
    }
}

/// Several line charts on one page, in a grid of `columns` columns, under one title.
#[derive(Debug, Clone)]
pub struct Panels {
    pub title: String,
    pub charts: Vec<LineChart>,
    pub columns: usize,
    pub size: (u32, u32),
}

impl Panels {
    pub fn new(charts: Vec<LineChart>, columns: usize) -> Self {
        Panels {
            title: String::new(),
            charts,
            columns: columns.max(1),
            size: (1400, 900),
        }
    }

    pub fn title(mut self, t: impl Into<String>) -> Self {
        self.title = t.into();
        self
    }

    pub fn size(mut self, w: u32, h: u32) -> Self {
        self.size = (w, h);
        self
    }
}

impl Figure for Panels {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let area = if self.title.is_empty() {
            area.clone()
        } else {
            area.titled(&self.title, (FAMILY, 26)).map_err(s)?
        };
        let rows = self.charts.len().div_ceil(self.columns).max(1);
        for (chart, cell) in self
            .charts
            .iter()
            .zip(area.split_evenly((rows, self.columns)))
        {
            chart.paint(&cell)?;
        }
        Ok(())
    }
}

/// Lines over a numeric x axis, with a legend.
#[derive(Debug, Clone)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub y_range: Option<(f64, f64)>,
    pub size: (u32, u32),
}

impl LineChart {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        LineChart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            y_range: None,
            size: (900, 600),
        }
    }

    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    pub fn size(mut self, w: u32, h: u32) -> Self {
        self.size = (w, h);
        self
    }

    /// Writes the chart (see [`save`]).
    pub fn save(&self, path: &Path) -> Result<(), PlotError> {
        for s in &self.series {
            if let Some(sp) = &s.spread {
                if sp.len() != s.points.len() {
                    return Err(PlotError::Data(format!(
                        "series `{}`: {} spread values for {} points",
                        s.name,
                        sp.len(),
                        s.points.len()
                    )));
                }
            }
        }
        save(self, path)
    }

    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for (i, &(px, py)) in s.points.iter().enumerate() {
                let d = s.spread.as_ref().map_or(0.0, |sp| sp[i]);
                x = (x.0.min(px), x.1.max(px));
                y = (y.0.min(py - d), y.1.max(py + d));
            }
        }
        if !x.0.is_finite() {
            x = (0.0, 1.0);
        }
        if x.0 == x.1 {
            x = (x.0 - 0.5, x.1 + 0.5);
        }
        let y = self.y_range.unwrap_or_else(|| {
            if !y.0.is_finite() {
                (0.0, 1.0)
            } else if y.0 == y.1 {
                (y.0 - 0.5, y.1 + 0.5)
            } else {
                let pad = 0.05 * (y.1 - y.0);
                (y.0 - pad, y.1 + pad)
            }
        });
        (x, y)
    }
}

impl Figure for LineChart {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ((x0, x1), (y0, y1)) = self.bounds();
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FAMILY, 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(s)?;
        chart
            .configure_mesh()
            // Whole numbers (steps, window lengths) without a trailing ".0".
            .x_label_formatter(&|v| tick(*v))
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(s)?;
        for (i, series) in self.series.iter().enumerate() {
            let c = color(series.color.unwrap_or(i));
            if let Some(sp) = &series.spread {
                let mut band: Vec<(f64, f64)> = series
                    .points
                    .iter()
                    .zip(sp)
                    .map(|(&(x, y), d)| (x, (y + d).min(y1)))
                    .collect();
                band.extend(
                    series
                        .points
                        .iter()
                        .zip(sp)
                        .rev()
                        .map(|(&(x, y), d)| (x, (y - d).max(y0))),
                );
                chart
                    .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
                    .map_err(s)?;
            }
            let style = c.stroke_width(2);
            let drawn = if series.points_only {
                chart.draw_series(
                    series
                        .points
                        .iter()
                        .map(|&p| Circle::new(p, 4, c.mix(0.6).filled())),
                )
            } else if series.dashed {
                chart.draw_series(DashedLineSeries::new(
                    series.points.iter().copied(),
                    8,
                    5,
                    style,
                ))
            } else {
                chart.draw_series(LineSeries::new(series.points.iter().copied(), style))
            };
            drawn
                .map_err(s)?
                .label(series.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            if !series.points_only {
                chart
                    .draw_series(series.points.iter().map(|&p| Circle::new(p, 3, c.filled())))
                    .map_err(s)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FAMILY, 15))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(s)?;
        Ok(())
    }
}

/// A labelled matrix with its values in the cells, shaded by value (e.g. a confusion matrix
/// with rows = true class, columns = predicted class, each row summing to 1).
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub title: String,
    pub rows: Vec<String>,
    pub cols: Vec<String>,
    pub values: Vec<Vec<f64>>,
    pub row_label: String,
    pub col_label: String,
}

impl Heatmap {
    pub fn new(
        title: impl Into<String>,
        rows: Vec<String>,
        cols: Vec<String>,
        values: Vec<Vec<f64>>,
    ) -> Self {
        Heatmap {
            title: title.into(),
            rows,
            cols,
            values,
            row_label: "true class".into(),
            col_label: "predicted class".into(),
        }
    }

    /// Writes the heatmap (see [`save`]).
    pub fn save(&self, path: &Path) -> Result<(), PlotError> {
        if self.values.len() != self.rows.len()
            || self.values.iter().any(|r| r.len() != self.cols.len())
        {
            return Err(PlotError::Data(format!(
                "heatmap `{}`: values are not {}×{}",
                self.title,
                self.rows.len(),
                self.cols.len()
            )));
        }
        save(self, path)
    }
}

impl Figure for Heatmap {
    fn size(&self) -> (u32, u32) {
        let n = self.cols.len().max(self.rows.len()) as u32;
        (260 + 70 * n, 160 + 60 * n)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (nr, nc) = (self.rows.len(), self.cols.len());
        let hi = self
            .values
            .iter()
            .flatten()
            .fold(0.0f64, |a, &b| a.max(b))
            .max(1e-12);
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(70)
            .y_label_area_size(130)
            .build_cartesian_2d(
                (0..nc.saturating_sub(1)).into_segmented(),
                (0..nr.saturating_sub(1)).into_segmented(),
            )
            .map_err(s)?;
        let rows = self.rows.clone();
        let cols = self.cols.clone();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nc)
            .y_labels(nr)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => cols.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            // Row 0 at the top, as a table reads.
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => nr
                    .checked_sub(1 + *i)
                    .and_then(|r| rows.get(r).cloned())
                    .unwrap_or_default(),
                _ => String::new(),
            })
            .x_desc(&self.col_label)
            .y_desc(&self.row_label)
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16))
            .draw()
            .map_err(s)?;
        for (r, row) in self.values.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                let t = (v / hi).clamp(0.0, 1.0);
                // White to dark blue.
                let fill = RGBColor(
                    (255.0 - t * 224.0) as u8,
                    (255.0 - t * 136.0) as u8,
                    (255.0 - t * 75.0) as u8,
                );
                let y = nr - 1 - r;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [
                            (SegmentValue::Exact(c), SegmentValue::Exact(y)),
                            (SegmentValue::Exact(c + 1), SegmentValue::Exact(y + 1)),
                        ],
                        fill.filled(),
                    )))
                    .map_err(s)?;
                let text_color = if t > 0.55 { WHITE } else { BLACK };
                let label = format!("{v:.2}");
                let (px, py) =
                    chart.backend_coord(&(SegmentValue::Exact(c), SegmentValue::Exact(y + 1)));
                let (qx, qy) =
                    chart.backend_coord(&(SegmentValue::Exact(c + 1), SegmentValue::Exact(y)));
                let style = TextStyle::from((FAMILY, 15).into_font())
                    .color(&text_color)
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ));
                area.draw(&Text::new(label, ((px + qx) / 2, (py + qy) / 2), style))
                    .map_err(s)?;
            }
        }
        Ok(())
    }
}

/// A tick label: whole numbers as integers, others with up to two decimals.
fn tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}
