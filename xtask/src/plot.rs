//! Line plots (plotters, SVG, embedded DejaVu Sans) and CSV files.

use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// One line: legend label, x, y.
pub struct Series<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
}

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

/// Draws `series` into `path` (SVG) and writes the same data to `path.csv`.
pub fn line_plot(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], log: bool) -> Result<(), String> {
    write_csv(&path.with_extension("csv"), xlabel, series)?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (&x, &y) in s.x.iter().zip(s.y) {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK, RGBColor(255, 140, 0)];
    macro_rules! draw {
        ($chart:expr, $tx:expr, $ty:expr) => {{
            let mut chart = $chart;
            chart.configure_mesh().x_desc(xlabel).y_desc(ylabel).draw().map_err(|e| e.to_string())?;
            for (i, s) in series.iter().enumerate() {
                let c = colors[i % colors.len()];
                chart
                    .draw_series(LineSeries::new(
                        s.x.iter().zip(s.y).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(&x, &y)| ($tx(x), $ty(y))),
                        c.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
            chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
        }};
    }
    macro_rules! builder {
        ($root:expr) => {{
            let mut b = ChartBuilder::on($root);
            b.caption(title, ("sans-serif", 22)).margin(12).x_label_area_size(45).y_label_area_size(80);
            b
        }};
    }
    if log {
        let chart = builder!(&root).build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| e.to_string())?;
        draw!(chart, |x| x, |y| y);
    } else {
        let chart = builder!(&root).build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad)).map_err(|e| e.to_string())?;
        draw!(chart, |x| x, |y| y);
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// CSV with one x column per series (series may have different grids).
pub fn write_csv(path: &Path, xlabel: &str, series: &[Series<'_>]) -> Result<(), String> {
    let mut out = String::new();
    let header: Vec<String> = series.iter().flat_map(|s| [format!("{xlabel} ({})", s.label), s.label.clone()]).collect();
    writeln!(out, "{}", header.join(",")).unwrap();
    let rows = series.iter().map(|s| s.x.len()).max().unwrap_or(0);
    for r in 0..rows {
        let cells: Vec<String> = series
            .iter()
            .flat_map(|s| if r < s.x.len() { [format!("{}", s.x[r]), format!("{}", s.y[r])] } else { [String::new(), String::new()] })
            .collect();
        writeln!(out, "{}", cells.join(",")).unwrap();
    }
    std::fs::write(path, out).map_err(|e| format!("{}: {e}", path.display()))
}
