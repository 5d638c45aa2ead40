//! Sweep files (DESIGN.md §11, §15): a base scenario of one link or of n links, a `[grid]` or a
//! seeded `[monte_carlo]` over any scenario key by dotted path (arrays of tables by a 0-based
//! index: `links[1].flexural_rigidity_n_m2`), shards, and the rows of `sweep.csv`.
//!
//! Point `i` of a sweep gets the seed [`point_seed`]`(seed, i)`: it depends on the sweep's seed
//! and the index only, so a shard computes exactly the rows the unsharded run computes, and
//! merged shards sorted by index are byte for byte the unsharded `sweep.csv`. The seed draws
//! the point's Monte Carlo values and, for one link, is written to `sensors.seed` (unless the
//! sweep varies that key itself), so noisy points get independent noise.
//!
//! The metric columns of a one-link sweep are [`metric_columns`]; those of an n-link sweep
//! [`chain_metric_columns`]: the gain K (`k{i}_{j}`, row i, column j, 1-based) and the LQR gain
//! (`k_lqr{i}_{j}`), `gain_error`, every [`ChainMetrics`] value per joint or link
//! (`settling_time_s_1`, …) and `error`.

use crate::scenario_file::{AnyScenario, FileError, Located, PathPart, locate_spec_error, split_path};
use adp::radp::SplitMix64;
use composite::chain::ChainMetrics;
use composite::chain_spec::ChainSpec;
use composite::spec::{ScenarioSpec, run_scenario};
use serde::Deserialize;
use toml::Value;

/// A Monte Carlo distribution of one key.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Uniform on [lo, hi].
    Uniform(f64, f64),
    /// Normal with mean and standard deviation.
    Normal(f64, f64),
    /// One of the listed values, each equally likely.
    Choice(Vec<Value>),
}

/// How the points of a sweep are made.
#[derive(Debug, Clone, PartialEq)]
pub enum Design {
    /// Every combination of the listed values (the first key varies slowest).
    Grid(Vec<(String, Vec<Value>)>),
    /// `samples` seeded draws of every key.
    MonteCarlo {
        /// Number of points.
        samples: usize,
        /// Per-key distributions.
        keys: Vec<(String, Distribution)>,
    },
}

/// A parsed sweep file.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// A label.
    pub name: String,
    /// The resolved base scenario (one link or n links).
    pub base: AnyScenario,
    /// The design.
    pub design: Design,
    /// The sweep seed.
    pub seed: u64,
}

/// One point: its index, seed, the varied values (in key order) and its scenario, or the
/// reason the values make no valid scenario (a Monte Carlo draw out of range).
#[derive(Debug, Clone)]
pub struct Point {
    /// 0-based index.
    pub index: usize,
    /// The point's seed.
    pub seed: u64,
    /// The varied values, in the order of [`Sweep::keys`].
    pub values: Vec<Value>,
    /// The scenario (of the base's kind), or why there is none.
    pub scenario: Result<AnyScenario, String>,
    /// The number of metric columns of its row ([`Sweep::metric_columns`]).
    pub n_metrics: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    base: Option<String>,
    #[serde(default)]
    scenario: Option<toml::Table>,
    #[serde(default)]
    grid: Option<toml::Table>,
    #[serde(default)]
    monte_carlo: Option<toml::Table>,
    #[serde(default)]
    seed: Option<u64>,
}

/// The seed of point `index` of a sweep seeded with `seed` (splitmix64 of both).
pub fn point_seed(seed: u64, index: usize) -> u64 {
    SplitMix64::new(seed ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// Parses a sweep file; `load_base` reads the `base` scenario (a path relative to the sweep file)
/// and returns it parsed, or its located error.
pub fn parse_sweep(file: &str, text: &str, load_base: &dyn Fn(&str) -> Result<AnyScenario, FileError>) -> Result<Sweep, FileError> {
    let doc = Located::parse(file, text)?;
    let raw: RawSweep = doc.deserialize()?;
    let base = base_scenario(&doc, raw.base.as_deref(), raw.scenario, load_base)?;
    let name = raw.name.unwrap_or_else(|| base_name(&base).to_string());
    match (raw.grid, raw.monte_carlo) {
        (Some(_), Some(_)) => Err(doc.error("monte_carlo", "found both `[grid]` and `[monte_carlo]`, expected one of them")),
        (None, None) => Err(doc.error("", "found neither `[grid]` nor `[monte_carlo]`, expected one of them")),
        (Some(grid), None) => {
            let sweep = Sweep { name, base, design: Design::Grid(grid_keys(&doc, grid)?), seed: raw.seed.unwrap_or(0) };
            check_grid(&doc, &sweep)?;
            Ok(sweep)
        }
        (None, Some(mc)) => {
            let (samples, keys, seed) = monte_carlo_keys(&doc, mc)?;
            if raw.seed.is_some() {
                return Err(doc.error("seed", "found a top-level `seed` with `[monte_carlo]`, expected the seed in `[monte_carlo]`"));
            }
            let sweep = Sweep { name, base, design: Design::MonteCarlo { samples, keys }, seed: seed.unwrap_or(0) };
            check_monte_carlo(&doc, &sweep)?;
            Ok(sweep)
        }
    }
}

/// The name of a scenario of either kind.
fn base_name(s: &AnyScenario) -> &str {
    match s {
        AnyScenario::One(s) => &s.name,
        AnyScenario::Chain(s) => &s.name,
    }
}

/// The base scenario: `base` (a file, read by `load_base`) or an inline `[scenario]`, exactly one.
/// An inline scenario with `links` is an n-link one.
fn base_scenario(
    doc: &Located<'_>,
    base: Option<&str>,
    scenario: Option<toml::Table>,
    load_base: &dyn Fn(&str) -> Result<AnyScenario, FileError>,
) -> Result<AnyScenario, FileError> {
    match (base, scenario) {
        (Some(_), Some(_)) => Err(doc.error("scenario", "found both `base` and `[scenario]`, expected one of them")),
        (None, None) => Err(doc.error("", "found neither `base` nor `[scenario]`, expected a base scenario")),
        (Some(path), None) => load_base(path).map_err(|e| {
            let mut outer = doc.error("base", &format!("found an invalid base scenario, expected a valid one ({e})"));
            outer.message = format!("found an invalid base scenario: {e}");
            outer
        }),
        (None, Some(table)) => {
            let located = |e: composite::spec::SpecError| {
                let mut e = e;
                e.path = format!("scenario.{}", e.path);
                locate_spec_error(doc, &e)
            };
            let typed = |e: String| doc.error("scenario", &format!("found {e}"));
            if table.contains_key("links") {
                let spec: ChainSpec = deserialize(Value::Table(table)).map_err(typed)?;
                spec.validate().map_err(located)?;
                Ok(AnyScenario::Chain(Box::new(spec)))
            } else {
                let spec: ScenarioSpec = deserialize(Value::Table(table)).map_err(typed)?;
                spec.validate().map_err(located)?;
                Ok(AnyScenario::One(Box::new(spec)))
            }
        }
    }
}

/// A scenario of type `T` from a TOML value; the error names the key path.
fn deserialize<T: serde::de::DeserializeOwned>(root: Value) -> Result<T, String> {
    serde_path_to_error::deserialize(root).map_err(|e| {
        let path = e.path().to_string();
        format!("{path}: found {}", e.into_inner().message().trim_start_matches("invalid type: "))
    })
}

fn grid_keys(doc: &Located<'_>, grid: toml::Table) -> Result<Vec<(String, Vec<Value>)>, FileError> {
    let mut keys = vec![];
    for (k, v) in grid {
        match v {
            Value::Array(a) if !a.is_empty() => keys.push((k, a)),
            other => {
                return Err(located(doc, &["grid", &k], &format!("found {}, expected a non-empty array of values", describe(&other))));
            }
        }
    }
    if keys.is_empty() {
        return Err(doc.error("grid", "found an empty [grid], expected at least one key"));
    }
    Ok(keys)
}

/// The varied keys of a grid sweep. A value of the wrong type or for an unknown key is the
/// file's mistake: say where. Then every combination must make a valid scenario (values may be
/// valid only together).
fn check_grid(doc: &Located<'_>, sweep: &Sweep) -> Result<(), FileError> {
    let Design::Grid(keys) = &sweep.design else { return Ok(()) };
    for (k, values) in keys {
        for (i, v) in values.iter().enumerate() {
            if let Err(m) = sweep.apply_unchecked(&[(k.clone(), v.clone())]) {
                let parts = [PathPart::Key("grid".into()), PathPart::Key(k.clone()), PathPart::Index(i)];
                return Err(doc.error_parts(&parts, &format!("grid.\"{k}\"[{i}]"), &m));
            }
        }
    }
    let points = keys.iter().try_fold(1usize, |n, (_, v)| n.checked_mul(v.len()).filter(|&n| n <= MAX_POINTS));
    let Some(points) = points else {
        let sizes: Vec<String> = keys.iter().map(|(_, v)| v.len().to_string()).collect();
        return Err(doc.error(
            "grid",
            &format!(
                "found {} combinations ({}), expected at most {MAX_POINTS} points: split the sweep into several files or use [monte_carlo]",
                pretty_product(keys),
                sizes.join(" × ")
            ),
        ));
    };
    for index in 0..points {
        let p = sweep.point(index);
        if let Err(m) = &p.scenario {
            // A value invalid on its own is located at the value; a combination of valid
            // values that is invalid together, at the [grid] table.
            for ((k, v), (_, values)) in sweep.keys().iter().zip(&p.values).zip(keys) {
                if let Err(alone) = sweep.apply(&[(k.clone(), v.clone())], 0) {
                    let i = values.iter().position(|x| x == v).unwrap_or(0);
                    let parts = [PathPart::Key("grid".into()), PathPart::Key(k.clone()), PathPart::Index(i)];
                    return Err(doc.error_parts(&parts, &format!("grid.\"{k}\"[{i}]"), &alone));
                }
            }
            let at: Vec<String> = sweep.keys().iter().zip(&p.values).map(|(k, v)| format!("{k} = {v}")).collect();
            return Err(doc.error("grid", &format!("found point {index} ({}) invalid: {m}", at.join(", "))));
        }
    }
    Ok(())
}

/// The most points one sweep file may have (a grid's combinations or Monte Carlo samples); every
/// grid combination is validated before the first point runs.
pub const MAX_POINTS: usize = 1_000_000;

/// The number of a grid's combinations as text, exact or, past `u128`, as a power of ten.
fn pretty_product(keys: &[(String, Vec<Value>)]) -> String {
    match keys.iter().try_fold(1u128, |n, (_, v)| n.checked_mul(v.len() as u128)) {
        Some(n) => n.to_string(),
        None => format!("about 1e{:.0}", keys.iter().map(|(_, v)| (v.len() as f64).log10()).sum::<f64>()),
    }
}

/// A Monte Carlo design's keys.
type MonteCarloKeys = (usize, Vec<(String, Distribution)>, Option<u64>);

/// `[monte_carlo]`: `samples`, an optional `seed` and the varied keys with their distributions.
fn monte_carlo_keys(doc: &Located<'_>, mc: toml::Table) -> Result<MonteCarloKeys, FileError> {
    let mut samples = None;
    let mut keys = vec![];
    let mut seed = None;
    for (k, v) in mc {
        match k.as_str() {
            "samples" => match v.as_integer() {
                Some(n) if n >= 1 && n as u64 <= MAX_POINTS as u64 => samples = Some(n as usize),
                _ => {
                    return Err(located(
                        doc,
                        &["monte_carlo", "samples"],
                        &format!("found {}, expected an integer from 1 to {MAX_POINTS}", describe(&v)),
                    ));
                }
            },
            "seed" => match v.as_integer() {
                Some(n) if n >= 0 => seed = Some(n as u64),
                _ => return Err(located(doc, &["monte_carlo", "seed"], &format!("found {}, expected an integer >= 0", describe(&v)))),
            },
            _ => keys.push((k.clone(), distribution(&v).map_err(|m| located(doc, &["monte_carlo", &k], &m))?)),
        }
    }
    let Some(samples) = samples else {
        return Err(doc.error("monte_carlo", "found no `samples`, expected a `samples` key"));
    };
    if keys.is_empty() {
        return Err(doc.error("monte_carlo", "found no varied key, expected at least one `\"key.path\" = { uniform = [lo, hi] }`"));
    }
    Ok((samples, keys, seed))
}

/// Every Monte Carlo key must exist and take the distribution's values: try a typical value of
/// each (the middle of a uniform, the mean of a normal, every choice). Draws that fall out of
/// range stay per-point errors (their row's `error` column).
fn check_monte_carlo(doc: &Located<'_>, sweep: &Sweep) -> Result<(), FileError> {
    let Design::MonteCarlo { keys, .. } = &sweep.design else { return Ok(()) };
    for (k, d) in keys {
        let tries: Vec<Value> = match d {
            Distribution::Uniform(lo, hi) => vec![Value::Float(0.5 * (lo + hi))],
            Distribution::Normal(m, _) => vec![Value::Float(m.to_owned())],
            Distribution::Choice(c) => c.clone(),
        };
        for v in tries {
            if let Err(m) = sweep.apply_unchecked(&[(k.clone(), v)]) {
                return Err(located(doc, &["monte_carlo", k], &m));
            }
        }
    }
    Ok(())
}

fn located(doc: &Located<'_>, keys: &[&str], message: &str) -> FileError {
    let parts: Vec<PathPart> = keys.iter().map(|k| PathPart::Key(k.to_string())).collect();
    let shown = keys.iter().map(|k| if k.contains('.') { format!("\"{k}\"") } else { k.to_string() }).collect::<Vec<_>>().join(".");
    doc.error_parts(&parts, &shown, message)
}

fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("the string {s:?}"),
        Value::Integer(i) => format!("the integer {i}"),
        Value::Float(f) => format!("the float {f}"),
        Value::Boolean(b) => format!("the boolean {b}"),
        Value::Datetime(d) => format!("the datetime {d}"),
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Table(_) => "a table".into(),
    }
}

fn distribution(v: &Value) -> Result<Distribution, String> {
    let expected = "expected { uniform = [lo, hi] }, { normal = [mean, sd] } or { choice = [a, b, …] }";
    let Value::Table(t) = v else { return Err(format!("found {}, {expected}", describe(v))) };
    if t.len() != 1 {
        return Err(format!("found a table with {} keys, {expected}", t.len()));
    }
    let (kind, args) = t.iter().next().map(|(k, v)| (k.as_str(), v)).ok_or_else(|| format!("found an empty table, {expected}"))?;
    let pair = || -> Result<(f64, f64), String> {
        let a = args
            .as_array()
            .filter(|a| a.len() == 2)
            .ok_or_else(|| format!("found {} for `{kind}`, expected two numbers", describe(args)))?;
        let num = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        match (num(&a[0]), num(&a[1])) {
            (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Ok((x, y)),
            _ => Err(format!("found {} for `{kind}`, expected two finite numbers", describe(args))),
        }
    };
    match kind {
        "uniform" => {
            let (lo, hi) = pair()?;
            if !(hi >= lo) {
                return Err(format!("found uniform = [{lo}, {hi}], expected lo <= hi"));
            }
            Ok(Distribution::Uniform(lo, hi))
        }
        "normal" => {
            let (m, sd) = pair()?;
            if !(sd >= 0.0) {
                return Err(format!("found normal = [{m}, {sd}], expected a standard deviation >= 0"));
            }
            Ok(Distribution::Normal(m, sd))
        }
        "choice" => match args.as_array() {
            Some(a) if !a.is_empty() => Ok(Distribution::Choice(a.clone())),
            _ => Err(format!("found {} for `choice`, expected a non-empty array", describe(args))),
        },
        other => Err(format!("found `{other}`, {expected}")),
    }
}

impl Sweep {
    /// The varied keys, in order.
    pub fn keys(&self) -> Vec<String> {
        match &self.design {
            Design::Grid(k) => k.iter().map(|(k, _)| k.clone()).collect(),
            Design::MonteCarlo { keys, .. } => keys.iter().map(|(k, _)| k.clone()).collect(),
        }
    }

    /// A fingerprint of the sweep (its resolved base, design and seed; FNV-1a, hex): shards of
    /// one sweep share it, so `merge` refuses shards of different sweeps.
    pub fn id(&self) -> String {
        let text = format!("{:?}|{:?}|{}|{}", self.base, self.design, self.seed, self.name);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        format!("{h:016x}")
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        match &self.design {
            // Saturating: a parsed sweep has at most MAX_POINTS; a hand-built one may not.
            Design::Grid(k) => k.iter().try_fold(1usize, |n, (_, v)| n.checked_mul(v.len())).unwrap_or(usize::MAX),
            Design::MonteCarlo { samples, .. } => *samples,
        }
    }

    /// Whether the sweep has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `index` (0-based, `< len()`).
    pub fn point(&self, index: usize) -> Point {
        let seed = point_seed(self.seed, index);
        let values: Vec<Value> = match &self.design {
            Design::Grid(keys) => {
                let mut rest = index;
                let mut vals = vec![Value::Boolean(false); keys.len()];
                for (slot, (_, v)) in vals.iter_mut().zip(keys).rev() {
                    *slot = v[rest % v.len()].clone();
                    rest /= v.len();
                }
                vals
            }
            Design::MonteCarlo { keys, .. } => {
                let mut rng = SplitMix64::new(seed);
                keys.iter()
                    .map(|(_, d)| match d {
                        Distribution::Uniform(lo, hi) => Value::Float(lo + (hi - lo) * rng.next_f64()),
                        Distribution::Normal(m, sd) => Value::Float(m + sd * rng.next_gaussian()),
                        Distribution::Choice(c) => c[((rng.next_f64() * c.len() as f64) as usize).min(c.len() - 1)].clone(),
                    })
                    .collect()
            }
        };
        let overrides: Vec<(String, Value)> = self.keys().into_iter().zip(values.iter().cloned()).collect();
        Point { index, seed, scenario: self.apply(&overrides, seed), values, n_metrics: self.metric_columns().len() }
    }

    /// The base scenario with `overrides` applied, deserialised (unknown keys and wrong types
    /// are errors) but not range-checked.
    pub fn apply_unchecked(&self, overrides: &[(String, Value)]) -> Result<AnyScenario, String> {
        self.applied(overrides, None)
    }

    /// The base scenario with `overrides` applied (and, for one link, `sensors.seed` set to
    /// `seed` unless overridden), checked.
    pub fn apply(&self, overrides: &[(String, Value)], seed: u64) -> Result<AnyScenario, String> {
        let spec = self.applied(overrides, Some(seed))?;
        match &spec {
            AnyScenario::One(s) => s.validate().map_err(|e| e.to_string())?,
            AnyScenario::Chain(s) => s.validate().map_err(|e| e.to_string())?,
        }
        Ok(spec)
    }

    fn applied(&self, overrides: &[(String, Value)], seed: Option<u64>) -> Result<AnyScenario, String> {
        let mut root = match &self.base {
            AnyScenario::One(s) => Value::try_from(s.as_ref()),
            AnyScenario::Chain(s) => Value::try_from(s.as_ref()),
        }
        .map_err(|e| e.to_string())?;
        if let (Some(seed), AnyScenario::One(_)) = (seed, &self.base)
            && !overrides.iter().any(|(k, _)| k == "sensors.seed")
        {
            set_path(&mut root, &split_path("sensors.seed"), Value::Integer(seed as i64 & i64::MAX))?;
        }
        for (k, v) in overrides {
            set_path(&mut root, &split_path(k), v.clone()).map_err(|m| format!("{k}: {m}"))?;
        }
        Ok(match &self.base {
            AnyScenario::One(_) => AnyScenario::One(Box::new(deserialize(root)?)),
            AnyScenario::Chain(base) => {
                let spec: ChainSpec = deserialize(root)?;
                // The rows' columns follow the number of links: a sweep varies values, not it.
                if spec.links.len() != base.links.len() {
                    return Err(format!(
                        "links: found {} links, expected the base scenario's {} (a sweep varies the links' values, not their number)",
                        spec.links.len(),
                        base.links.len()
                    ));
                }
                AnyScenario::Chain(Box::new(spec))
            }
        })
    }

    /// The metric columns of this sweep's `sweep.csv` (after `index`, `seed` and the keys).
    pub fn metric_columns(&self) -> Vec<String> {
        match &self.base {
            AnyScenario::One(_) => metric_columns().into_iter().map(String::from).collect(),
            AnyScenario::Chain(s) => chain_metric_columns(s.links.len()),
        }
    }
}

fn set_path(root: &mut Value, parts: &[PathPart], value: Value) -> Result<(), String> {
    let Some((last, init)) = parts.split_last() else { return Err("found an empty key path, expected a dotted key".into()) };
    let mut cur = root;
    for p in init {
        cur = match (p, cur) {
            (PathPart::Key(k), Value::Table(t)) => t.entry(k.clone()).or_insert_with(|| Value::Table(toml::Table::new())),
            (PathPart::Index(i), Value::Array(a)) => {
                let n = a.len();
                a.get_mut(*i).ok_or_else(|| format!("found index {i}, expected an index below {n}"))?
            }
            (p, _) => return Err(format!("found {p:?}, expected a key of a table or an index of an array")),
        };
    }
    match (last, cur) {
        (PathPart::Key(k), Value::Table(t)) => {
            t.insert(k.clone(), value);
            Ok(())
        }
        (PathPart::Index(i), Value::Array(a)) => {
            let n = a.len();
            *a.get_mut(*i).ok_or_else(|| format!("found index {i}, expected an index below {n}"))? = value;
            Ok(())
        }
        (p, _) => Err(format!("found {p:?}, expected a key of a table or an index of an array")),
    }
}

/// A value as it appears in a CSV cell.
pub fn cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(f) => num(*f),
        other => other.to_string(),
    }
}

/// A number as written in CSV cells: the shortest text that reads back to the same f64.
pub fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The metric columns of a one-link `sweep.csv`, after `index`, `seed` and the varied keys.
pub fn metric_columns() -> Vec<&'static str> {
    let mut c = vec!["k1", "k2", "k_lqr1", "k_lqr2", "gain_error"];
    c.extend(composite::Metrics::default_names());
    c.push("error");
    c
}

/// The metric columns of an n-link `sweep.csv` (module docs).
pub fn chain_metric_columns(n: usize) -> Vec<String> {
    let gains = |prefix: &str| (1..=n).flat_map(move |i| (1..=2 * n).map(move |j| format!("{prefix}{i}_{j}"))).collect::<Vec<_>>();
    let mut c = gains("k");
    c.extend(gains("k_lqr"));
    c.push("gain_error".into());
    c.extend(ChainMetrics::names(n));
    c.push("error".into());
    c
}

/// Where the metric columns of a `sweep.csv` header start (after `index`, `seed` and the keys),
/// for a one-link or an n-link sweep; `None` if the header ends with neither.
pub fn metric_start(header: &[String]) -> Option<usize> {
    let ends_with = |cols: &[String]| header.len() >= 2 + cols.len() && header[header.len() - cols.len()..] == cols[..];
    let one: Vec<String> = metric_columns().into_iter().map(String::from).collect();
    if ends_with(&one) {
        return Some(header.len() - one.len());
    }
    (1..=flex_model::chain::MAX_LINKS).map(chain_metric_columns).find(|c| ends_with(c)).map(|c| header.len() - c.len())
}

impl Sweep {
    /// What the sweep will cost with `jobs` points at once, for one shard of `shards`: the
    /// costliest of the base scenario and of every single varied value applied to it
    /// (a horizon or a sample time may be a varied key), times `jobs`, plus its rows in memory.
    pub fn budget(&self, shards: usize, jobs: usize) -> composite::budget::Resources {
        let resources = |s: &AnyScenario| match s {
            AnyScenario::One(s) => s.resources(),
            AnyScenario::Chain(s) => s.resources(),
        };
        let mut worst = resources(&self.base);
        let mut consider = |k: &str, v: &Value| {
            if let Ok(spec) = self.apply_unchecked(&[(k.to_string(), v.clone())]) {
                let r = resources(&spec);
                if r.bytes > worst.bytes {
                    worst = r;
                }
            }
        };
        match &self.design {
            Design::Grid(keys) => keys.iter().for_each(|(k, vals)| vals.iter().for_each(|v| consider(k, v))),
            Design::MonteCarlo { keys, .. } => {
                for (k, d) in keys {
                    match d {
                        Distribution::Uniform(lo, hi) => [*lo, *hi].iter().for_each(|v| consider(k, &Value::Float(*v))),
                        Distribution::Normal(m, sd) => [m - 3.0 * sd, m + 3.0 * sd].iter().for_each(|v| consider(k, &Value::Float(*v))),
                        Distribution::Choice(c) => c.iter().for_each(|v| consider(k, v)),
                    }
                }
            }
        }
        let rows = (self.len() / shards.max(1) + 1) as u64;
        let row_bytes = 32 * (2 + self.keys().len() + self.metric_columns().len()) as u64;
        worst.concurrent(jobs.min(self.len().max(1)), rows.saturating_mul(row_bytes))
    }
}

/// The row of a point that produced no result, with `error` as its reason.
pub fn failed_row(point: &Point, error: &str) -> Vec<String> {
    let mut row = vec![point.index.to_string(), point.seed.to_string()];
    row.extend(point.values.iter().map(cell));
    row.extend(std::iter::repeat_n(String::new(), point.n_metrics - 1));
    row.push(error.to_string());
    row
}

/// Runs one point and returns its CSV row; a point whose run panics (a bug of flexarm) gets
/// its row with the panic as its error, so that one point never takes the sweep down.
pub fn run_point(point: &Point) -> Vec<String> {
    std::panic::catch_unwind(|| run_point_unguarded(point)).unwrap_or_else(|p| {
        let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_default();
        failed_row(point, &format!("internal error (a bug of flexarm, please report it): {what}"))
    })
}

fn run_point_unguarded(point: &Point) -> Vec<String> {
    let n_metrics = point.n_metrics;
    let mut row = vec![point.index.to_string(), point.seed.to_string()];
    row.extend(point.values.iter().map(cell));
    let result = match point.scenario.clone() {
        Err(e) => Err(e),
        Ok(AnyScenario::One(s)) => run_scenario(&s).map_err(|e| e.to_string()).map(|r| {
            let mut cells = r.k_learned.map_or([String::new(), String::new()], |k| [num(k[0]), num(k[1])]).to_vec();
            cells.extend([num(r.k_lqr[0]), num(r.k_lqr[1]), r.gain_error.map_or(String::new(), num)]);
            cells.extend(r.metrics.named().iter().map(|(_, v)| num(*v)));
            cells
        }),
        Ok(AnyScenario::Chain(s)) => s.run().map_err(|e| e.to_string()).map(|r| {
            let n = s.links.len();
            let mut cells: Vec<String> = match &r.k_learned {
                Some(k) => k.iter().flatten().map(|v| num(*v)).collect(),
                None => vec![String::new(); 2 * n * n],
            };
            cells.extend(r.k_lqr.iter().flatten().map(|v| num(*v)));
            cells.push(r.gain_error.map_or(String::new(), num));
            cells.extend(r.metrics.named().iter().map(|(_, v)| num(*v)));
            cells
        }),
    };
    match result {
        Ok(cells) => {
            debug_assert_eq!(cells.len(), n_metrics - 1);
            row.extend(cells);
            row.push(String::new());
        }
        Err(e) => {
            row.extend(std::iter::repeat_n(String::new(), n_metrics - 1));
            row.push(e);
        }
    }
    row
}
