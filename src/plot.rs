//! PNG charts of a run's results: x–y plots with axes, units, a legend and a title, drawn with
//! `plotters` into memory and encoded with `png`, so that they go through the output folder's
//! atomic writes like every other result. The text is DejaVu Sans (assets/, its licence beside
//! it), compiled in: no system fonts are needed on a headless machine.

use crate::error::{Error, Result};
use plotters::prelude::*;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
pub const FAMILY: &str = "spall-sans";

/// Registers the compiled-in font (once); every drawing with text calls it first.
pub fn ensure_font() {
    static FONT_ONCE: Once = Once::new();
    FONT_ONCE.call_once(|| {
        // the bytes are compiled in and known good; a failure would leave the text out, not panic
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// The colours of the series, in order (a colour-blind-safe set: Okabe and Ito's).
pub const PALETTE: [(u8, u8, u8); 8] = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (230, 159, 0),
    (86, 180, 233),
    (0, 0, 0),
    (240, 228, 66),
];

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    Line,
    Dots,
    /// A dashed line (an analytical curve beside measured points).
    Dashed,
}

#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
    /// Index into `PALETTE`.
    pub color: usize,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark, color: usize) -> Series {
        Series {
            label: label.into(),
            points,
            mark,
            color,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Axis ranges; `None` fits the data (with a margin).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend: Corner,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Corner {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

impl Chart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Chart {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            legend: Corner::UpperRight,
        }
    }

    pub fn legend(mut self, c: Corner) -> Chart {
        self.legend = c;
        self
    }

    pub fn with(mut self, s: Series) -> Chart {
        self.series.push(s);
        self
    }
}

pub const WIDTH: u32 = 960;
pub const HEIGHT: u32 = 640;

/// The data's range along one axis (finite values only), widened by 5% each side; a single value
/// or no data gives a unit-wide range about it.
fn fit(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

pub fn draw_err(e: impl std::fmt::Display) -> Error {
    Error::corrupt("a plot", format!("cannot be drawn: {e}"))
}

/// The chart as RGB pixels, `WIDTH` × `HEIGHT`.
/// Characters of a title that the caption holds across the picture (24 px type, 960 px wide).
const TITLE_CHARS: usize = 72;

/// The title as the caption shows it: cut with an ellipsis where it would run off the picture
/// (a calibration's or scenario's name is often a sentence).
fn fit_title(t: &str) -> String {
    if t.chars().count() <= TITLE_CHARS {
        t.to_string()
    } else {
        let cut: String = t.chars().take(TITLE_CHARS - 1).collect();
        format!("{}…", cut.trim_end())
    }
}

pub fn render(chart: &Chart) -> Result<Vec<u8>> {
    ensure_font();
    let mut buf = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let pts = || chart.series.iter().flat_map(|s| s.points.iter());
        let (x0, x1) = chart.x_range.unwrap_or_else(|| fit(pts().map(|p| p.0)));
        let (y0, y1) = chart.y_range.unwrap_or_else(|| fit(pts().map(|p| p.1)));
        let mut c = ChartBuilder::on(&root)
            .caption(fit_title(&chart.title), (FAMILY, 24))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(88)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        c.configure_mesh()
            .x_desc(chart.x_label.as_str())
            .y_desc(chart.y_label.as_str())
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(draw_err)?;
        for s in &chart.series {
            let (r, g, b) = PALETTE[s.color % PALETTE.len()];
            let col = RGBColor(r, g, b);
            let data: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
            let anno = match s.mark {
                Mark::Line => c.draw_series(LineSeries::new(data, col.stroke_width(2))).map_err(draw_err)?,
                Mark::Dots => c
                    .draw_series(data.into_iter().map(|p| Circle::new(p, 4, col.filled())))
                    .map_err(draw_err)?,
                Mark::Dashed => c
                    .draw_series(DashedLineSeries::new(data, 10, 6, col.stroke_width(2)))
                    .map_err(draw_err)?,
            };
            if s.label.is_empty() {
                continue;
            }
            let mark = s.mark;
            anno.label(s.label.as_str())
                .legend(move |(x, y)| -> DynElement<'static, BitMapBackend, (i32, i32)> {
                    match mark {
                        Mark::Dots => Circle::new((x + 10, y), 4, col.filled()).into_dyn(),
                        _ => PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)).into_dyn(),
                    }
                });
        }
        if chart.series.iter().any(|s| !s.label.is_empty()) {
            c.configure_series_labels()
                .label_font((FAMILY, 16))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(match chart.legend {
                    Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                    Corner::UpperRight => SeriesLabelPosition::UpperRight,
                    Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
                    Corner::LowerRight => SeriesLabelPosition::LowerRight,
                })
                .draw()
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// PNG bytes of RGB pixels `w` × `h`.
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(draw_err)?;
        wr.write_image_data(rgb).map_err(draw_err)?;
    }
    Ok(bytes)
}

/// The chart as PNG bytes.
pub fn png(chart: &Chart) -> Result<Vec<u8>> {
    encode_png(&render(chart)?, WIDTH, HEIGHT)
}

/// Writes the chart as `name` into the output folder.
pub fn write(out: &crate::output::OutDir, name: &str, chart: &Chart) -> Result<()> {
    out.write(name, &png(chart)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_pads_and_handles_degenerate_data() {
        assert_eq!(fit([0.0, 10.0].into_iter()), (-0.5, 10.5));
        assert_eq!(fit([2.0].into_iter()), (1.0, 3.0));
        assert_eq!(fit(std::iter::empty()), (0.0, 1.0));
        assert_eq!(fit([f64::NAN, 1.0, 3.0].into_iter()), (0.9, 3.1));
    }

    #[test]
    fn a_chart_draws_its_series_in_their_colours() {
        let chart = Chart::new("test", "x [m]", "y [Pa]")
            .with(Series::new("line", vec![(0.0, 0.0), (1.0, 1.0)], Mark::Line, 0))
            .with(Series::new("dots", vec![(0.5, 0.2), (f64::NAN, 1.0)], Mark::Dots, 1));
        let px = render(&chart).unwrap();
        let count = |(r, g, b): (u8, u8, u8)| px.chunks(3).filter(|p| p == &[r, g, b]).count();
        // both series and the text are there: pixels of each colour, and dark text pixels
        assert!(count(PALETTE[0]) > 500, "line pixels {}", count(PALETTE[0]));
        assert!(count(PALETTE[1]) > 60, "dot pixels {}", count(PALETTE[1]));
        assert!(px.chunks(3).filter(|p| p.iter().all(|&c| c < 60)).count() > 1000);
        let bytes = encode_png(&px, WIDTH, HEIGHT).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        if let Ok(p) = std::env::var("SPALL_PLOT_SAMPLE") {
            std::fs::write(p, &bytes).unwrap();
        }
    }

    #[test]
    fn a_title_too_long_for_the_picture_is_cut_with_an_ellipsis() {
        assert_eq!(
            fit_title("triaxial at σ3 = 6.80 MPa: deviator"),
            "triaxial at σ3 = 6.80 MPa: deviator"
        );
        let long = "calibration: SWS to the thesis' Tables 4.2-4.3 (lab) at sigma3 = 6.8 MPa and over the confined set";
        let t = fit_title(long);
        assert!(t.chars().count() <= TITLE_CHARS && t.chars().count() > TITLE_CHARS - 4, "{t}");
        assert!(t.ends_with('…') && long.starts_with(t.trim_end_matches('…')), "{t}");
    }
}
