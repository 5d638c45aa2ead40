//! Figures: one style for every plot of `cargo xtask figures` and `flexarm run` (SVG, and PNG
//! and CSV next to it unless turned off), drawn with plotters' primitives and an embedded
//! DejaVu Sans.
//!
//! The style: the Okabe-Ito palette (distinguishable with every common colour-vision
//! deficiency and in greyscale print), 2 px lines, markers for discrete data (iterates,
//! measured points), dashed lines for references, the legend in its own panel right of the
//! plot (it never covers data), axis labels next to their tick labels, and ticks chosen here:
//! steps of 1, 2 or 5 × 10^k on linear axes, 1, 2, 5 × 10^k on log axes, labels printed at the
//! step's precision (never round-off digits) and thinned until no two overlap. Heat maps use a
//! viridis ramp with a labelled colour bar, one cell per grid point centred on its value.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One series: legend label, x, y.
#[derive(Debug, Clone)]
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

/// The Okabe-Ito palette (Okabe & Ito 2008), black last.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

/// Rows of event labels above the frame.
const EVENT_ROWS: usize = 3;

/// Largest number of points drawn per series (the CSV keeps every point).
const MAX_DRAWN: usize = 3000;
const WIDTH: u32 = 900;
const HEIGHT: u32 = 560;
/// Font sizes \[px\]: tick labels, axis labels, title, legend.
pub const TICK_PX: f64 = 13.0;
const DESC_PX: f64 = 15.0;
const TITLE_PX: f64 = 17.0;
const LEGEND_PX: f64 = 13.0;
/// Width of a character as a share of the font size (DejaVu Sans digits are 0.64 em; the
/// overlap test of the figures uses the same estimate).
pub const CHAR_EM: f64 = 0.64;

/// Whether the data files (CSV) and bitmaps (PNG) are written next to each SVG.
static DATA_FILES: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Turns the CSV and PNG files off (for the committed copies under `docs/figures`).
pub fn set_data_files(on: bool) {
    DATA_FILES.store(on, std::sync::atomic::Ordering::Relaxed);
}

fn data_files() -> bool {
    DATA_FILES.load(std::sync::atomic::Ordering::Relaxed)
}

/// A line plot with optional markers, references and vertical event lines.
#[derive(Debug, Clone, Default)]
pub struct Figure<'a> {
    title: String,
    xlabel: String,
    ylabel: String,
    lines: Vec<Series<'a>>,
    markers: Vec<(Series<'a>, usize)>,
    references: Vec<(Series<'a>, usize)>,
    events: Vec<(f64, String)>,
    log: bool,
    integer_x: bool,
}

impl<'a> Figure<'a> {
    /// A figure with its title and axis labels (units in the labels).
    pub fn new(title: &str, xlabel: &str, ylabel: &str) -> Self {
        Self { title: title.into(), xlabel: xlabel.into(), ylabel: ylabel.into(), ..Self::default() }
    }
    /// Lines, coloured in palette order.
    pub fn lines(mut self, series: &[Series<'a>]) -> Self {
        self.lines.extend(series.iter().cloned());
        self
    }
    /// Discrete data as markers, in palette colour `color`.
    pub fn markers(mut self, series: Series<'a>, color: usize) -> Self {
        self.markers.push((series, color));
        self
    }
    /// A dashed reference line in palette colour `color`.
    pub fn reference(mut self, series: Series<'a>, color: usize) -> Self {
        self.references.push((series, color));
        self
    }
    /// Vertical event lines (time, label).
    pub fn events(mut self, events: &[(f64, String)]) -> Self {
        self.events.extend(events.iter().cloned());
        self
    }
    /// Both axes logarithmic.
    pub fn log(mut self, on: bool) -> Self {
        self.log = on;
        self
    }
    /// Integer ticks on x (iteration numbers).
    pub fn integer_x(mut self) -> Self {
        self.integer_x = true;
        self
    }

    fn all(&self) -> impl Iterator<Item = &Series<'a>> {
        self.lines.iter().chain(self.markers.iter().map(|m| &m.0)).chain(self.references.iter().map(|r| &r.0))
    }

    /// Writes `path` (SVG) and, unless turned off, `path.png` and the data as `path.csv`.
    pub fn draw(&self, path: &Path) -> Result<(), String> {
        if let Some(s) = self.all().find(|s| s.x.len() != s.y.len()) {
            return Err(format!("{}: series `{}` has {} abscissae and {} ordinates", path.display(), s.label, s.x.len(), s.y.len()));
        }
        if data_files() {
            let all: Vec<Series> = self.all().cloned().collect();
            write_csv(&path.with_extension("csv"), &self.xlabel, &all)?;
        }
        draw_figure(SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area(), self)?;
        if data_files() {
            draw_figure(BitMapBackend::new(&path.with_extension("png"), (WIDTH, HEIGHT)).into_drawing_area(), self)?;
        }
        Ok(())
    }
}

/// Draws `series` as lines into `path` (SVG) and, unless turned off, `path.png` and `path.csv`.
pub fn line_plot(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], log: bool) -> Result<(), String> {
    Figure::new(title, xlabel, ylabel).lines(series).log(log).draw(path)
}

/// A tick: its value and label.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// Position in data units.
    pub value: f64,
    /// Label.
    pub label: String,
}

/// A step of 1, 2 or 5 × 10^k near `raw`.
fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let n = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    n * p
}

/// `v` printed at the precision of `step` (no round-off digits; scientific beyond 1e5 or below 1e-3).
pub fn format_tick(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-9 { 0.0 } else { (v / step).round() * step };
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs();
    if !(1e-3..1e5).contains(&mag) {
        // Significant digits that the step resolves, at most 4.
        let digits = ((mag.log10().floor() - step.log10().floor()).max(0.0) as usize).min(3);
        let s = format!("{v:.digits$e}");
        return trim_exponent(&s);
    }
    // As many decimals as the step itself has (0.25 → 2, 2.5 → 1, 5 → 0), at most 6.
    let decimals = (0..=6).find(|&d| {
        let scaled = step * 10f64.powi(d);
        (scaled - scaled.round()).abs() <= 1e-9 * scaled.max(1.0)
    });
    let decimals = decimals.unwrap_or(6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

fn trim_exponent(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) => {
            let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
            format!("{m}e{e}")
        }
        None => s.to_string(),
    }
}

/// About `target` ticks of a linear axis over [lo, hi].
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<Tick> {
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|i| i as f64 * step).map(|v| Tick { value: v, label: format_tick(v, step) }).collect()
}

/// Ticks of a log axis over [lo, hi] (lo > 0): 1, 2, 5 × 10^k, or the powers of ten alone when
/// the range spans more than three decades; labels 1e-3, 2e-3, … (plain below 1e4 and from 1e-2).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mantissas: &[f64] = if d1 - d0 > 3 { &[1.0] } else { &[1.0, 2.0, 5.0] };
    let mut out = vec![];
    for d in d0..=d1 {
        for &m in mantissas {
            let v = m * 10f64.powi(d);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                let label = if (-2..4).contains(&d) { format_tick(v, 10f64.powi(d)) } else { format!("{m}e{d}") };
                out.push(Tick { value: v, label });
            }
        }
    }
    out
}

/// Keeps every k-th tick, k the smallest for which neighbouring labels are `min_gap` pixels apart
/// (`extent` gives a label's size along the axis).
fn thin(ticks: Vec<(f64, Tick)>, extent: impl Fn(&Tick) -> f64, min_gap: f64) -> Vec<(f64, Tick)> {
    for k in 1..=ticks.len().max(1) {
        let kept: Vec<&(f64, Tick)> = ticks.iter().step_by(k).collect();
        let ok = kept.windows(2).all(|w| (w[1].0 - w[0].0).abs() >= 0.5 * (extent(&w[0].1) + extent(&w[1].1)) + min_gap);
        if ok {
            return kept.into_iter().cloned().collect();
        }
    }
    ticks.into_iter().take(1).collect()
}

fn text_width(s: &str, px: f64) -> f64 {
    s.chars().count() as f64 * CHAR_EM * px
}

fn font(px: f64) -> TextStyle<'static> {
    ("sans-serif", px).into_font().color(&BLACK)
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Data bounds of the finite (and, on log axes, positive) points.
fn bounds<'b>(series: impl Iterator<Item = &'b Series<'b>>, log: bool) -> (f64, f64, f64, f64) {
    let mut b = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (&x, &y) in s.x.iter().zip(s.y) {
            if x.is_finite() && y.is_finite() && (!log || (x > 0.0 && y > 0.0)) {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
    }
    if !b.0.is_finite() {
        b = if log { (1.0, 10.0, 1.0, 10.0) } else { (0.0, 1.0, 0.0, 1.0) };
    }
    if !(b.1 > b.0) {
        b.1 = if log { b.0 * 10.0 } else { b.0 + 1.0 };
    }
    if !(b.3 > b.2) {
        let d = if b.2 == 0.0 { 1.0 } else { 0.1 * b.2.abs() };
        b = if log { (b.0, b.1, b.2 / 2.0, b.3 * 2.0) } else { (b.0, b.1, b.2 - d, b.3 + d) };
    }
    b
}

/// Pixel mapping of one axis.
#[derive(Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
    log: bool,
}

impl Axis {
    fn map(&self, v: f64) -> f64 {
        let (v, lo, hi) = if self.log { (v.log10(), self.lo.log10(), self.hi.log10()) } else { (v, self.lo, self.hi) };
        self.p0 + (v - lo) / (hi - lo) * (self.p1 - self.p0)
    }
}

/// Where a figure's frame sits and what it spans.
struct Frame {
    /// The x range drawn (the y range is in `ya`).
    x0: f64,
    x1: f64,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    xa: Axis,
    ya: Axis,
    /// The y tick candidates and the width of their widest label.
    yticks: Vec<Tick>,
    ylab_w: f64,
}

impl Frame {
    /// Pixel coordinates of a data point.
    fn px(&self, x: f64, y: f64) -> (i32, i32) {
        (self.xa.map(x).round() as i32, self.ya.map(y).round() as i32)
    }
}

fn draw_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure<'_>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let fr = layout(f);
    draw_axes(&root, f, &fr)?;
    draw_events(&root, f, &fr)?;
    draw_data(&root, f, &fr)?;
    draw_legend(&root, f, &fr)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The data range (padded to whole ticks), the frame's pixels and the legend's room.
fn layout(f: &Figure<'_>) -> Frame {
    let log = f.log;
    let (mut x0, mut x1, mut y0, mut y1) = bounds(f.all(), log);
    if log {
        // Whole 1-2-5 steps around the data, so that the frame starts and ends on a tick.
        let pad = |v: f64, up: bool| {
            let d = 10f64.powf(v.log10().floor());
            let cands = [1.0, 2.0, 5.0, 10.0].map(|m| m * d);
            if up {
                cands.into_iter().find(|c| *c >= v * (1.0 - 1e-12)).unwrap_or(v)
            } else {
                cands.into_iter().rev().find(|c| *c <= v * (1.0 + 1e-12)).unwrap_or(v)
            }
        };
        (x0, x1, y0, y1) = (pad(x0, false), pad(x1, true), pad(y0, false), pad(y1, true));
    } else {
        let pad = 0.05 * (y1 - y0);
        (y0, y1) = (y0 - pad, y1 + pad);
        if f.integer_x {
            (x0, x1) = (x0 - 0.3, x1 + 0.3);
        }
    }
    let yticks = if log { log_ticks(y0, y1) } else { linear_ticks(y0, y1, 6) };
    let ylab_w = yticks.iter().map(|t| text_width(&t.label, TICK_PX)).fold(0.0, f64::max);
    let labels: Vec<String> = f
        .lines
        .iter()
        .map(|s| s.label.clone())
        .chain(f.markers.iter().map(|m| m.0.label.clone()))
        .chain(f.references.iter().map(|r| r.0.label.clone()))
        .filter(|l| !l.is_empty())
        .collect();
    let legend_w = if labels.is_empty() {
        0.0
    } else {
        (labels.iter().map(|l| text_width(l, LEGEND_PX)).fold(0.0, f64::max) + 48.0).clamp(110.0, 330.0)
    };
    let top = if f.events.is_empty() { 44.0 } else { 44.0 + 16.0 * EVENT_ROWS as f64 };
    let (left, right, bottom) = (14.0 + DESC_PX + 10.0 + ylab_w + 8.0, WIDTH as f64 - 14.0 - legend_w, HEIGHT as f64 - 52.0);
    let xa = Axis { lo: x0, hi: x1, p0: left, p1: right, log };
    let ya = Axis { lo: y0, hi: y1, p0: bottom, p1: top, log };
    Frame { x0, x1, left, right, top, bottom, xa, ya, yticks, ylab_w }
}

/// The title, grid, frame, ticks and axis descriptions.
fn draw_axes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Figure<'_>, fr: &Frame) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let &Frame { x0, x1, left, right, top, bottom, xa, ya, ylab_w, .. } = fr;
    let log = f.log;
    let yticks = fr.yticks.clone();
    // Title.
    root.draw(&Text::new(f.title.clone(), ((0.5 * (left + right)) as i32, 12), font(TITLE_PX).pos(Pos::new(HPos::Center, VPos::Top))))
        .map_err(err)?;
    // Grid and ticks.
    let grid = RGBColor(225, 225, 225);
    let xticks = if f.integer_x {
        let step = nice_step(((x1 - x0) / 8.0).max(1.0)).max(1.0);
        let first = (x0 / step).ceil() as i64;
        let last = (x1 / step).floor() as i64;
        (first..=last).map(|i| i as f64 * step).map(|v| Tick { value: v, label: format!("{v:.0}") }).collect()
    } else if log {
        log_ticks(x0, x1)
    } else {
        linear_ticks(x0, x1, 7)
    };
    let xt = thin(xticks.into_iter().map(|t| (xa.map(t.value), t)).collect(), |t| text_width(&t.label, TICK_PX), 12.0);
    let yt = thin(yticks.into_iter().map(|t| (ya.map(t.value), t)).collect(), |_| TICK_PX, 6.0);
    for (p, _) in &xt {
        let p = p.round() as i32;
        root.draw(&PathElement::new(vec![(p, top as i32), (p, bottom as i32)], grid)).map_err(err)?;
    }
    for (p, _) in &yt {
        let p = p.round() as i32;
        root.draw(&PathElement::new(vec![(left as i32, p), (right as i32, p)], grid)).map_err(err)?;
    }
    root.draw(&Rectangle::new([(left as i32, top as i32), (right as i32, bottom as i32)], BLACK.stroke_width(1))).map_err(err)?;
    for (p, t) in &xt {
        let p = p.round() as i32;
        root.draw(&PathElement::new(vec![(p, bottom as i32), (p, bottom as i32 + 5)], BLACK)).map_err(err)?;
        root.draw(&Text::new(t.label.clone(), (p, bottom as i32 + 8), font(TICK_PX).pos(Pos::new(HPos::Center, VPos::Top))))
            .map_err(err)?;
    }
    for (p, t) in &yt {
        let p = p.round() as i32;
        root.draw(&PathElement::new(vec![(left as i32 - 5, p), (left as i32, p)], BLACK)).map_err(err)?;
        root.draw(&Text::new(t.label.clone(), (left as i32 - 8, p), font(TICK_PX).pos(Pos::new(HPos::Right, VPos::Center))))
            .map_err(err)?;
    }
    root.draw(&Text::new(
        f.xlabel.clone(),
        ((0.5 * (left + right)) as i32, bottom as i32 + 28),
        font(DESC_PX).pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(err)?;
    let ydesc = font(DESC_PX).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw(&Text::new(f.ylabel.clone(), ((left - ylab_w - 8.0 - 10.0 - DESC_PX) as i32, (0.5 * (top + bottom)) as i32), ydesc))
        .map_err(err)?;
    Ok(())
}

/// Events: dashed verticals, labels above the frame, each in the lowest row where it does not
/// run into the previous label of that row.
fn draw_events<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Figure<'_>, fr: &Frame) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let &Frame { x0, x1, top, bottom, xa, .. } = fr;
    let mut last_label_end = [f64::NEG_INFINITY; EVENT_ROWS];
    for (t, label) in &f.events {
        if !(*t >= x0 && *t <= x1) {
            continue;
        }
        let p = xa.map(*t);
        let mut y = top as i32;
        while y < bottom as i32 {
            root.draw(&PathElement::new(vec![(p as i32, y), (p as i32, (y + 6).min(bottom as i32))], PALETTE[6].stroke_width(1)))
                .map_err(err)?;
            y += 10;
        }
        let w = text_width(label, TICK_PX);
        let row = (0..EVENT_ROWS)
            .find(|&r| p - 0.5 * w >= last_label_end[r] + 6.0)
            .unwrap_or_else(|| (0..EVENT_ROWS).min_by(|&a, &b| last_label_end[a].total_cmp(&last_label_end[b])).unwrap_or(0));
        last_label_end[row] = p + 0.5 * w;
        root.draw(&Text::new(
            label.clone(),
            (p as i32, (top - 16.0 - 16.0 * row as f64) as i32),
            font(TICK_PX).pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// Lines, dashed references and markers, clipped to the frame.
fn draw_data<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Figure<'_>, fr: &Frame) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let &Frame { left, right, top, bottom, .. } = fr;
    let log = f.log;
    let plot = root.clone().shrink((left as i32, top as i32), ((right - left) as u32 + 1, (bottom - top) as u32 + 1));
    let local = |x: f64, y: f64| {
        let (a, b) = fr.px(x, y);
        (a - left as i32, b - top as i32)
    };
    let ok = |x: f64, y: f64| x.is_finite() && y.is_finite() && (!log || (x > 0.0 && y > 0.0));
    for (i, s) in f.lines.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let step = (s.x.len() / MAX_DRAWN).max(1);
        let pts: Vec<(i32, i32)> = s.x.iter().zip(s.y).step_by(step).filter(|(x, y)| ok(**x, **y)).map(|(&x, &y)| local(x, y)).collect();
        plot.draw(&PathElement::new(pts, c.stroke_width(2))).map_err(err)?;
    }
    for (s, ci) in &f.references {
        let c = PALETTE[ci % PALETTE.len()];
        let pts: Vec<(i32, i32)> = s.x.iter().zip(s.y).filter(|(x, y)| ok(**x, **y)).map(|(&x, &y)| local(x, y)).collect();
        for dash in dashes(&pts, 8.0, 5.0) {
            plot.draw(&PathElement::new(dash, c.stroke_width(2))).map_err(err)?;
        }
    }
    for (s, ci) in &f.markers {
        let c = PALETTE[ci % PALETTE.len()];
        for (&x, &y) in s.x.iter().zip(s.y) {
            if ok(x, y) {
                plot.draw(&Circle::new(local(x, y), 5, c.filled())).map_err(err)?;
            }
        }
    }
    Ok(())
}

/// The legend, in its own panel right of the frame.
fn draw_legend<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Figure<'_>, fr: &Frame) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let &Frame { right, top, .. } = fr;
    let lx = (right + 16.0) as i32;
    let mut ly = top as i32 + 8;
    let entries = f
        .lines
        .iter()
        .enumerate()
        .map(|(i, s)| (s.label.clone(), i % PALETTE.len(), 0))
        .chain(f.markers.iter().map(|(s, c)| (s.label.clone(), *c, 1)))
        .chain(f.references.iter().map(|(s, c)| (s.label.clone(), *c, 2)));
    for (label, ci, kind) in entries {
        if label.is_empty() {
            continue;
        }
        let c = PALETTE[ci % PALETTE.len()];
        match kind {
            0 => root.draw(&PathElement::new(vec![(lx, ly), (lx + 24, ly)], c.stroke_width(2))).map_err(err)?,
            1 => root.draw(&Circle::new((lx + 12, ly), 5, c.filled())).map_err(err)?,
            _ => {
                root.draw(&PathElement::new(vec![(lx, ly), (lx + 9, ly)], c.stroke_width(2))).map_err(err)?;
                root.draw(&PathElement::new(vec![(lx + 15, ly), (lx + 24, ly)], c.stroke_width(2))).map_err(err)?;
            }
        }
        root.draw(&Text::new(label, (lx + 32, ly), font(LEGEND_PX).pos(Pos::new(HPos::Left, VPos::Center)))).map_err(err)?;
        ly += 22;
    }
    Ok(())
}

/// The pieces of a polyline drawn `on` pixels, skipped `off` pixels, alternately.
fn dashes(pts: &[(i32, i32)], on: f64, off: f64) -> Vec<Vec<(i32, i32)>> {
    let mut out = vec![];
    let mut cur: Vec<(i32, i32)> = vec![];
    let (mut drawing, mut left) = (true, on);
    for w in pts.windows(2) {
        let (a, b) = ((w[0].0 as f64, w[0].1 as f64), (w[1].0 as f64, w[1].1 as f64));
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut at = 0.0;
        let point =
            |s: f64| ((a.0 + (b.0 - a.0) * s / len.max(1e-12)).round() as i32, (a.1 + (b.1 - a.1) * s / len.max(1e-12)).round() as i32);
        if drawing && cur.is_empty() {
            cur.push(point(0.0));
        }
        while len - at > left {
            at += left;
            if drawing {
                cur.push(point(at));
                out.push(std::mem::take(&mut cur));
            } else {
                cur.push(point(at));
            }
            drawing = !drawing;
            left = if drawing { on } else { off };
        }
        left -= len - at;
        if drawing {
            cur.push(point(len));
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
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

/// Viridis (van der Walt & Smith), by linear interpolation between five of its colours.
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |u: f64, v: f64| (u + (v - u) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A heat map of `values[i][j]` over the categories x = `xs[i]`, y = `ys[j]`: one cell per grid
/// point centred on its value, the axes spanning the grid only, the value printed in each cell
/// (3 significant digits; `err` for a failed point, grey), and a colour bar labelled `unit`.
/// Values are shown as `scale · value` (e.g. 100 for a fraction shown in %).
pub fn heatmap(path: &Path, spec: &Heat<'_>) -> Result<(), String> {
    draw_heat(SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area(), spec)?;
    if data_files() {
        draw_heat(BitMapBackend::new(&path.with_extension("png"), (WIDTH, HEIGHT)).into_drawing_area(), spec)?;
    }
    Ok(())
}

/// What [`heatmap`] draws.
pub struct Heat<'a> {
    /// The title.
    pub title: &'a str,
    /// The x-axis label.
    pub xlabel: &'a str,
    /// The y-axis label.
    pub ylabel: &'a str,
    /// The x categories.
    pub xs: &'a [f64],
    /// The y categories.
    pub ys: &'a [f64],
    /// `values[i][j]` at `(xs[i], ys[j])`; NaN for a failed point.
    pub values: &'a [Vec<f64>],
    /// The factor a value is shown with.
    pub scale: f64,
    /// The colour bar's label.
    pub unit: &'a str,
}

/// Category labels: each grid value with the fewest decimals (at most 6) that print it exactly.
fn category_labels(v: &[f64]) -> Vec<String> {
    v.iter()
        .map(|&x| {
            let d =
                (0..=6).find(|&d| ((x * 10f64.powi(d)).round() / 10f64.powi(d) - x).abs() <= 1e-9 * x.abs().max(1.0)).unwrap_or(6) as usize;
            format_tick(x, 10f64.powi(-(d as i32)))
        })
        .collect()
}

/// `v` with 3 significant digits.
pub fn format_value(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let step = 10f64.powf(v.abs().log10().floor() - 2.0);
    format_tick(v, step)
}

fn draw_heat<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, h: &Heat<'_>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let shown: Vec<Vec<f64>> = h.values.iter().map(|r| r.iter().map(|v| v * h.scale).collect()).collect();
    let finite: Vec<f64> = shown.iter().flatten().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() { if hi > lo { (lo, hi) } else { (lo - 0.5, hi + 0.5) } } else { (0.0, 1.0) };
    let xl = category_labels(h.xs);
    let yl = category_labels(h.ys);
    let ylab_w = yl.iter().map(|t| text_width(t, TICK_PX)).fold(0.0, f64::max);
    let (top, bottom) = (44.0, HEIGHT as f64 - 52.0);
    let left = 14.0 + DESC_PX + 10.0 + ylab_w + 8.0;
    let bar_w = 22.0;
    let bar_ticks = linear_ticks(lo, hi, 6);
    let bar_lab_w = bar_ticks.iter().map(|t| text_width(&t.label, TICK_PX)).fold(0.0, f64::max);
    let right = WIDTH as f64 - 14.0 - DESC_PX - 14.0 - bar_lab_w - 10.0 - bar_w - 24.0;
    let (nx, ny) = (h.xs.len().max(1), h.ys.len().max(1));
    let cw = (right - left) / nx as f64;
    let ch = (bottom - top) / ny as f64;
    root.draw(&Text::new(h.title.to_string(), ((0.5 * (left + right)) as i32, 12), font(TITLE_PX).pos(Pos::new(HPos::Center, VPos::Top))))
        .map_err(err)?;
    let cell_px = (0.22 * ch).clamp(10.0, 15.0).min(cw / (5.0 * CHAR_EM));
    for i in 0..h.xs.len() {
        for j in 0..h.ys.len() {
            let v = shown[i][j];
            let (x0, x1) = (left + i as f64 * cw, left + (i + 1) as f64 * cw);
            let (y0, y1) = (bottom - (j + 1) as f64 * ch, bottom - j as f64 * ch);
            let t = (v - lo) / (hi - lo);
            let color = if v.is_finite() { viridis(t) } else { RGBColor(170, 170, 170) };
            root.draw(&Rectangle::new([(x0 as i32, y0 as i32), (x1 as i32, y1 as i32)], color.filled())).map_err(err)?;
            let text = if v.is_finite() { format_value(v) } else { "err".into() };
            let ink = if v.is_finite() && t > 0.55 { BLACK } else { WHITE };
            root.draw(&Text::new(
                text,
                ((0.5 * (x0 + x1)) as i32, (0.5 * (y0 + y1)) as i32),
                ("sans-serif", cell_px).into_font().color(&ink).pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
        }
    }
    root.draw(&Rectangle::new([(left as i32, top as i32), (right as i32, bottom as i32)], BLACK.stroke_width(1))).map_err(err)?;
    for (i, l) in xl.iter().enumerate() {
        let p = (left + (i as f64 + 0.5) * cw) as i32;
        root.draw(&PathElement::new(vec![(p, bottom as i32), (p, bottom as i32 + 5)], BLACK)).map_err(err)?;
        root.draw(&Text::new(l.clone(), (p, bottom as i32 + 8), font(TICK_PX).pos(Pos::new(HPos::Center, VPos::Top)))).map_err(err)?;
    }
    for (j, l) in yl.iter().enumerate() {
        let p = (bottom - (j as f64 + 0.5) * ch) as i32;
        root.draw(&PathElement::new(vec![(left as i32 - 5, p), (left as i32, p)], BLACK)).map_err(err)?;
        root.draw(&Text::new(l.clone(), (left as i32 - 8, p), font(TICK_PX).pos(Pos::new(HPos::Right, VPos::Center)))).map_err(err)?;
    }
    root.draw(&Text::new(
        h.xlabel.to_string(),
        ((0.5 * (left + right)) as i32, bottom as i32 + 28),
        font(DESC_PX).pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(err)?;
    let ydesc = font(DESC_PX).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw(&Text::new(h.ylabel.to_string(), ((left - ylab_w - 8.0 - 10.0 - DESC_PX) as i32, (0.5 * (top + bottom)) as i32), ydesc))
        .map_err(err)?;
    // Colour bar.
    let bx = right + 24.0;
    let steps = 64;
    for k in 0..steps {
        let (a, b) = (bottom - (k + 1) as f64 * (bottom - top) / steps as f64, bottom - k as f64 * (bottom - top) / steps as f64);
        root.draw(&Rectangle::new(
            [(bx as i32, a.floor() as i32), ((bx + bar_w) as i32, b.ceil() as i32)],
            viridis((k as f64 + 0.5) / steps as f64).filled(),
        ))
        .map_err(err)?;
    }
    root.draw(&Rectangle::new([(bx as i32, top as i32), ((bx + bar_w) as i32, bottom as i32)], BLACK.stroke_width(1))).map_err(err)?;
    let ba = Axis { lo, hi, p0: bottom, p1: top, log: false };
    let bt = thin(bar_ticks.into_iter().map(|t| (ba.map(t.value), t)).collect(), |_| TICK_PX, 6.0);
    for (p, t) in &bt {
        let p = p.round() as i32;
        root.draw(&PathElement::new(vec![((bx + bar_w) as i32, p), ((bx + bar_w) as i32 + 5, p)], BLACK)).map_err(err)?;
        root.draw(&Text::new(t.label.clone(), ((bx + bar_w) as i32 + 8, p), font(TICK_PX).pos(Pos::new(HPos::Left, VPos::Center))))
            .map_err(err)?;
    }
    let bdesc = font(DESC_PX).transform(FontTransform::Rotate90).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw(&Text::new(h.unit.to_string(), ((WIDTH as f64 - 14.0) as i32, (0.5 * (top + bottom)) as i32), bdesc)).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_have_no_round_off_digits() {
        assert_eq!(format_tick(0.30000000000000004, 0.1), "0.3");
        assert_eq!(format_tick(0.00030000000000000003, 1e-4), "3e-4");
        assert_eq!(format_tick(-0.0000000001, 0.5), "0");
        assert_eq!(format_tick(12.5, 2.5), "12.5");
        assert_eq!(format_tick(150000.0, 50000.0), "1.5e5");
        let t: Vec<String> = linear_ticks(0.0, 1.0, 5).into_iter().map(|t| t.label).collect();
        assert_eq!(t, ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        let l: Vec<String> = log_ticks(2.5e-4, 9e-3).into_iter().map(|t| t.label).collect();
        assert_eq!(l, ["5e-4", "1e-3", "2e-3", "5e-3"]);
        assert_eq!(format_value(0.0123456), "0.0123");
        assert_eq!(format_value(123.456), "123");
        assert_eq!(category_labels(&[0.0, 0.25, 0.5, 1.2]), ["0", "0.25", "0.5", "1.2"]);
    }
}
