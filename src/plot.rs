//! Line plots (plotters, SVG, embedded DejaVu Sans) and CSV files.

use plotters::prelude::*;
use std::path::Path;

/// One line: legend label, x, y.
pub struct Series<'a> {
    /// Legend label.
    pub label: String,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates.
    pub y: &'a [f64],
}

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans as `sans-serif` (once per process is enough).
pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

/// Largest number of points drawn per series (the CSV keeps every point).
const MAX_DRAWN: usize = 3000;

/// Whether the data files (CSV) and bitmaps (PNG) are written next to each SVG.
static DATA_FILES: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Turns the CSV and PNG files off (for the committed copies under `docs/figures`).
pub fn set_data_files(on: bool) {
    DATA_FILES.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Files written per figure.
pub fn files_per_figure() -> usize {
    if DATA_FILES.load(std::sync::atomic::Ordering::Relaxed) { 3 } else { 1 }
}

/// Draws `series` into `path` (SVG) and, unless turned off, `path.png` and the data as `path.csv`.
pub fn line_plot(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], log: bool) -> Result<(), String> {
    let data = DATA_FILES.load(std::sync::atomic::Ordering::Relaxed);
    if data {
        write_csv(&path.with_extension("csv"), xlabel, series)?;
    }
    let mut bounds = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (&x, &y) in s.x.iter().zip(s.y) {
            if x.is_finite() && y.is_finite() && (!log || (x > 0.0 && y > 0.0)) {
                bounds = (bounds.0.min(x), bounds.1.max(x), bounds.2.min(y), bounds.3.max(y));
            }
        }
    }
    if !(bounds.3 > bounds.2) {
        bounds.3 = bounds.2 + 1.0;
    }
    if !(bounds.1 > bounds.0) {
        bounds.1 = bounds.0 + 1.0;
    }
    let spec = Spec { title, xlabel, ylabel, series, log, bounds };
    draw(SVGBackend::new(path, (900, 560)).into_drawing_area(), &spec)?;
    if data {
        draw(BitMapBackend::new(&path.with_extension("png"), (900, 560)).into_drawing_area(), &spec)?;
    }
    Ok(())
}

struct Spec<'a> {
    title: &'a str,
    xlabel: &'a str,
    ylabel: &'a str,
    series: &'a [Series<'a>],
    log: bool,
    bounds: (f64, f64, f64, f64),
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, spec: &Spec<'_>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (x0, x1, y0, y1) = spec.bounds;
    let pad = 0.05 * (y1 - y0);
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK, RGBColor(255, 140, 0)];
    let mut builder = ChartBuilder::on(&root);
    builder.caption(spec.title, ("sans-serif", 20)).margin(12).x_label_area_size(45).y_label_area_size(80);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart.configure_mesh().x_desc(spec.xlabel).y_desc(spec.ylabel).draw().map_err(|e| e.to_string())?;
            for (i, s) in spec.series.iter().enumerate() {
                let c = colors[i % colors.len()];
                let step = (s.x.len() / MAX_DRAWN).max(1);
                let points =
                    s.x.iter()
                        .zip(s.y)
                        .step_by(step)
                        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!spec.log || (**x > 0.0 && **y > 0.0)))
                        .map(|(&x, &y)| (x, y));
                chart
                    .draw_series(LineSeries::new(points, c.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
            chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
        }};
    }
    if spec.log {
        body!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| e.to_string())?);
    } else {
        body!(builder.build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad)).map_err(|e| e.to_string())?);
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// A CSV table through the `csv` crate (cells with commas or quotes are quoted).
pub fn write_table(path: &Path, header: &[&str], rows: &[Vec<String>]) -> Result<(), String> {
    let err = |e: csv::Error| format!("{}: {e}", path.display());
    let mut w = csv::Writer::from_writer(vec![]);
    w.write_record(header).map_err(err)?;
    for r in rows {
        w.write_record(r).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// CSV with one x column per series (series may have different grids), through the `csv`
/// crate so that labels with commas or quotes stay one column.
pub fn write_csv(path: &Path, xlabel: &str, series: &[Series<'_>]) -> Result<(), String> {
    let header: Vec<String> = series.iter().flat_map(|s| [format!("{xlabel} ({})", s.label), s.label.clone()]).collect();
    let rows = series.iter().map(|s| s.x.len()).max().unwrap_or(0);
    let mut w = csv::Writer::from_writer(vec![]);
    let err = |e: csv::Error| format!("{}: {e}", path.display());
    w.write_record(&header).map_err(err)?;
    for r in 0..rows {
        let cells: Vec<String> = series
            .iter()
            .flat_map(|s| if r < s.x.len() { [format!("{}", s.x[r]), format!("{}", s.y[r])] } else { [String::new(), String::new()] })
            .collect();
        w.write_record(&cells).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// A heat map of `values[i][j]` over x = `xs[i]`, y = `ys[j]` (SVG, and PNG unless turned off),
/// NaN cells drawn grey; the colour scale spans [min, max] of the finite values.
pub fn heatmap(path: &Path, title: &str, xlabel: &str, ylabel: &str, xs: &[f64], ys: &[f64], values: &[Vec<f64>]) -> Result<(), String> {
    let finite: Vec<f64> = values.iter().flatten().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let draw_map = |root: DrawingArea<SVGBackend<'_>, plotters::coord::Shift>| -> Result<(), String> {
        heat_body(root, title, xlabel, ylabel, xs, ys, values, lo, span)
    };
    draw_map(SVGBackend::new(path, (900, 560)).into_drawing_area())?;
    if DATA_FILES.load(std::sync::atomic::Ordering::Relaxed) {
        heat_body(
            BitMapBackend::new(&path.with_extension("png"), (900, 560)).into_drawing_area(),
            title,
            xlabel,
            ylabel,
            xs,
            ys,
            values,
            lo,
            span,
        )?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn heat_body<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<f64>],
    lo: f64,
    span: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let half = |v: &[f64]| if v.len() > 1 { 0.5 * (v[1] - v[0]).abs() } else { 0.5 };
    let (hx, hy) = (half(xs), half(ys));
    let (x0, x1) = (xs[0] - hx, xs[xs.len() - 1] + hx);
    let (y0, y1) = (ys[0] - hy, ys[ys.len() - 1] + hy);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title} (blue {lo:.3} … red {:.3})", lo + span), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc(xlabel).y_desc(ylabel).disable_mesh().draw().map_err(|e| e.to_string())?;
    for (i, &x) in xs.iter().enumerate() {
        for (j, &y) in ys.iter().enumerate() {
            let v = values[i][j];
            let color = if v.is_finite() {
                let t = ((v - lo) / span).clamp(0.0, 1.0);
                RGBColor((255.0 * t) as u8, 60, (255.0 * (1.0 - t)) as u8)
            } else {
                RGBColor(160, 160, 160)
            };
            chart
                .draw_series(std::iter::once(Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], color.filled())))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    if v.is_finite() { format!("{v:.3}") } else { "err".into() },
                    (x - 0.5 * hx, y),
                    ("sans-serif", 14),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
