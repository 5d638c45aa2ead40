//! Scenario and sweep files (DESIGN.md §11): TOML text into [`ScenarioSpec`], with every error
//! located as `FILE:LINE:COLUMN: key.path: found …, expected …`.
//!
//! Three kinds of mistakes are caught, each with the span of the offending key or value:
//! TOML syntax (the parser's span), unknown keys and wrong types (serde with
//! `deny_unknown_fields`, the key path from `serde_path_to_error`, the span from toml), and
//! values out of range or bad schedules ([`ScenarioSpec::validate`], whose key path is looked up
//! in the spanned document).

use composite::chain_spec::{ChainSetpointEntry, ChainSpec};
use composite::spec::{ScenarioSpec, SpecError};
use serde::de::DeserializeOwned;
use std::fmt;
use std::ops::Range;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A located error in a scenario or sweep file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    /// The file as named by the user.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
    /// The dotted key path (`arm.length_m`), or `toml` for a syntax error.
    pub path: String,
    /// `found …, expected …`.
    pub message: String,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}: {}", self.file, self.line, self.column, self.path, self.message)
    }
}

impl std::error::Error for FileError {}

/// A TOML document with the text it came from, for locating key paths.
pub struct Located<'a> {
    file: &'a str,
    text: &'a str,
    root: Spanned<DeTable<'a>>,
}

impl<'a> Located<'a> {
    /// Parses `text` (named `file` in messages) as TOML.
    pub fn parse(file: &'a str, text: &'a str) -> Result<Self, FileError> {
        match DeTable::parse(text) {
            Ok(root) => Ok(Self { file, text, root }),
            Err(e) => {
                let at = e.span().map_or(0, |s| s.start);
                Err(error_at(file, text, at, "toml", &format!("found a syntax error, expected valid TOML ({})", e.message().trim())))
            }
        }
    }

    /// An error at the span of `path` (the deepest part of it present in the file).
    pub fn error(&self, path: &str, message: &str) -> FileError {
        error_at(self.file, self.text, self.span_of(path).start, path, message)
    }

    /// An error at the span of `parts`, shown as `shown`.
    pub fn error_parts(&self, parts: &[PathPart], shown: &str, message: &str) -> FileError {
        error_at(self.file, self.text, self.span_of_parts(parts).start, shown, message)
    }

    /// The span of the value at a dotted path (`a.b[2].c`), or of its deepest present parent.
    pub fn span_of(&self, path: &str) -> Range<usize> {
        self.span_of_parts(&split_path(path))
    }

    /// [`Self::span_of`] on a split path.
    pub fn span_of_parts(&self, parts: &[PathPart]) -> Range<usize> {
        let mut span = 0..0;
        let mut table: Option<&DeTable<'_>> = Some(self.root.get_ref());
        let mut value: Option<&Spanned<DeValue<'_>>> = None;
        for part in parts {
            let next = match (part, table, value.map(|v| v.get_ref())) {
                (PathPart::Key(k), Some(t), _) => t.iter().find(|(key, _)| key.get_ref() == k).map(|(key, v)| {
                    span = key.span();
                    v
                }),
                (PathPart::Index(i), _, Some(DeValue::Array(a))) => a.get(*i),
                _ => None,
            };
            let Some(v) = next else { break };
            span = v.span();
            value = Some(v);
            table = match v.get_ref() {
                DeValue::Table(t) => Some(t),
                _ => None,
            };
        }
        span
    }

    /// Deserialises the document into `T`, locating unknown keys and wrong types.
    pub fn deserialize<T: DeserializeOwned>(&self) -> Result<T, FileError> {
        let root = DeTable::parse(self.text).map_err(|e| error_at(self.file, self.text, 0, "toml", e.message()))?;
        let de = toml::Deserializer::from(root);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let message = serde_message(inner.message());
            let path = if path == "." || path.is_empty() { String::from("(top level)") } else { path };
            match inner.span() {
                Some(s) => error_at(self.file, self.text, s.start, &path, &message),
                None => self.error(&path, &message),
            }
        })
    }

    /// Whether the top-level table has `key`.
    pub fn has_top_level(&self, key: &str) -> bool {
        self.root.get_ref().iter().any(|(k, _)| k.get_ref() == key)
    }
}

/// Reads a scenario file's text: unknown keys, wrong types, out-of-range values and bad
/// schedules are [`FileError`]s.
pub fn parse_scenario(file: &str, text: &str) -> Result<ScenarioSpec, FileError> {
    let doc = Located::parse(file, text)?;
    for key in ["links", "tip"] {
        if doc.has_top_level(key) {
            return Err(doc.error(key, &format!("found a `{key}` table (an n-link arm), expected a one-link scenario here")));
        }
    }
    let spec: ScenarioSpec = doc.deserialize()?;
    spec.validate().map_err(|e| locate_spec_error(&doc, &e))?;
    Ok(spec)
}

/// A scenario file of either kind: one link (`[arm]`) or n links (`[[links]]`, DESIGN.md §12).
#[derive(Debug, Clone)]
pub enum AnyScenario {
    /// One link.
    One(Box<ScenarioSpec>),
    /// n links.
    Chain(Box<ChainSpec>),
}

/// Reads a scenario file of either kind: a top-level `[[links]]` makes it an n-link scenario
/// (`[arm]` is then an error, as are the one-link-only tables).
pub fn parse_any(file: &str, text: &str) -> Result<AnyScenario, FileError> {
    let doc = Located::parse(file, text)?;
    if !doc.has_top_level("links") {
        if doc.has_top_level("tip") {
            return Err(
                doc.error("tip", "found a [tip] table without [[links]], expected the payload in [arm] (one link) or [[links]] tables")
            );
        }
        return parse_scenario(file, text).map(|s| AnyScenario::One(Box::new(s)));
    }
    for key in ["arm", "relearning", "sensors", "actuator", "disturbance"] {
        if doc.has_top_level(key) {
            return Err(doc.error(
                key,
                &format!("found [{key}] in an n-link scenario, expected only name, [[links]], [tip], [[payload]], [[setpoint]], [simulation], [controller], [learning], [truth]"),
            ));
        }
    }
    let spec: ChainSpec = doc.deserialize()?;
    spec.validate().map_err(|e| locate_spec_error(&doc, &e))?;
    Ok(AnyScenario::Chain(Box::new(spec)))
}

/// The resolved n-link scenario as TOML (`flexarm check`), with the defaults that depend on
/// the number of links (setpoint, Q, R, K_0) written out.
pub fn chain_to_toml(spec: &ChainSpec) -> Result<String, String> {
    let mut s = spec.clone();
    s.setpoint = spec.setpoints().into_iter().map(|(time_s, theta_rad)| ChainSetpointEntry { time_s, theta_rad }).collect();
    s.controller.q = Some(spec.q());
    s.controller.r = Some(spec.r());
    s.learning.k0 = Some(spec.k0());
    for l in &mut s.links {
        if !l.rigid {
            l.flexural_rigidity_n_m2 = Some(l.rigidity());
        }
        l.n_modes = Some(l.modes());
    }
    let text = toml::to_string(&s).map_err(|e| format!("cannot write the scenario as TOML: {e}"))?;
    Ok(with_substeps_comment(text, spec.simulation.substeps, spec.substeps_in_force()))
}

/// Tables the file gives that the run will not use, as warnings: `[learning.filter]` with ideal
/// sensors (no `theta_noise_rad`, no encoder), whose learning data are exact integrals of the
/// simulated state, not filtered samples. `text` is the file, `spec` what it parsed to.
pub fn unused_keys(text: &str, spec: &ScenarioSpec) -> Vec<String> {
    let given = text.parse::<toml::Table>().ok().and_then(|t| t.get("learning")?.get("filter").cloned()).is_some();
    let ideal = spec.sensors.theta_noise_rad == 0.0 && spec.sensors.encoder_counts_per_rev == 0;
    if given && ideal && spec.controller.kind.learns() {
        vec![
            "[learning.filter] is not used: with ideal sensors the learning data are exact integrals of the simulated \
              state, not filtered samples (set [sensors] theta_noise_rad or encoder_counts_per_rev to learn from measured samples)"
                .to_string(),
        ]
    } else {
        vec![]
    }
}

/// Reads and parses the scenario file at `path`, of either kind (a sweep's `base`).
pub fn load_any(path: &std::path::Path) -> Result<AnyScenario, FileError> {
    let file = path.display().to_string();
    let text = read_scenario_text(path)?;
    parse_any(&file, &text)
}

fn read_scenario_text(path: &std::path::Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|e| FileError {
        file: path.display().to_string(),
        line: 1,
        column: 1,
        path: "(file)".into(),
        message: format!("found an unreadable file ({e}), expected a UTF-8 scenario file"),
    })
}

/// Reads and parses the one-link scenario file at `path`.
pub fn load_scenario(path: &std::path::Path) -> Result<ScenarioSpec, FileError> {
    let file = path.display().to_string();
    let text = read_scenario_text(path)?;
    parse_scenario(&file, &text)
}

/// Locates a [`SpecError`] in the document it came from.
pub fn locate_spec_error(doc: &Located<'_>, e: &SpecError) -> FileError {
    doc.error(&e.path, &format!("found {}, expected {}", e.found, e.expected))
}

/// An omitted `simulation.substeps` shown as a comment with the count chosen from the stiffest
/// mode (the key stays omitted, so that the output reads back to the same scenario).
fn with_substeps_comment(text: String, given: Option<usize>, in_force: Option<usize>) -> String {
    match (given, in_force) {
        (None, Some(n)) => text.replacen(
            "[simulation]\n",
            &format!("[simulation]\n# substeps omitted: {n} RK4 step(s) per sample, chosen from the stiffest mode\n"),
            1,
        ),
        _ => text,
    }
}

/// The omitted keys that are derived from the arm (`composite::spec::DerivedSettings`), each
/// shown as a comment with its value under its table (the keys stay omitted, so that the output
/// reads back to the same scenario and re-derives them for another arm in a sweep).
fn with_derived_comments(mut text: String, spec: &ScenarioSpec) -> String {
    let d = spec.derived();
    let e = spec.learning_exploration();
    let (l, x) = (&spec.learning, &spec.learning.exploration);
    let (re, rx) = (spec.relearning_exploration(), &spec.relearning.exploration);
    let (rd, dd) = (&spec.relearning.detection, spec.relearning.detection.in_force(&d));
    let omitted = |given: bool, key: &str, value: String| (!given).then(|| format!("{key} = {value}"));
    let tables = [
        (
            "[learning]\n",
            vec![
                omitted(l.k0.is_some(), "k0", format!("[{}, {}]", d.k0[0], d.k0[1])),
                omitted(l.duration_s.is_some(), "duration_s", d.duration_s.to_string()),
                omitted(l.interval_s.is_some(), "interval_s", d.interval_s.to_string()),
            ],
        ),
        (
            "[learning.exploration]\n",
            vec![
                omitted(x.amplitude_n_m.is_some(), "amplitude_n_m", e.amplitude_n_m.to_string()),
                // An edge beside a given one follows it, not the arm.
                omitted(
                    x.freq_min_rad_s.is_some(),
                    "freq_min_rad_s",
                    format!("{}{}", e.freq_min_rad_s, if x.freq_max_rad_s.is_some() { " (freq_max_rad_s / 11)" } else { "" }),
                ),
                omitted(
                    x.freq_max_rad_s.is_some(),
                    "freq_max_rad_s",
                    format!("{}{}", e.freq_max_rad_s, if x.freq_min_rad_s.is_some() { " (11 · freq_min_rad_s)" } else { "" }),
                ),
            ],
        ),
        ("[controller.fast]\n", vec![omitted(spec.controller.fast.bandwidth_hz.is_some(), "bandwidth_hz", d.bandwidth_hz.to_string())]),
        ("[learning.filter]\n", vec![omitted(l.filter.cutoff_rad_s.is_some(), "cutoff_rad_s", d.filter_cutoff_rad_s.to_string())]),
        (
            "[relearning.filter]\n",
            vec![omitted(spec.relearning.filter.cutoff_rad_s.is_some(), "cutoff_rad_s", d.relearning_filter_cutoff_rad_s.to_string())],
        ),
        (
            "[relearning.detection]\n",
            vec![
                omitted(rd.boost_amplitude_n_m.is_some(), "boost_amplitude_n_m", dd.boost_amplitude_n_m.to_string()),
                omitted(rd.boost_freq_min_rad_s.is_some(), "boost_freq_min_rad_s", dd.boost_freq_min_rad_s.to_string()),
                omitted(rd.boost_freq_max_rad_s.is_some(), "boost_freq_max_rad_s", dd.boost_freq_max_rad_s.to_string()),
            ],
        ),
        (
            "[relearning.exploration]\n",
            vec![
                omitted(rx.amplitude_n_m.is_some(), "amplitude_n_m", re.amplitude_n_m.to_string()),
                omitted(rx.freq_min_rad_s.is_some(), "freq_min_rad_s", re.freq_min_rad_s.to_string()),
                omitted(rx.freq_max_rad_s.is_some(), "freq_max_rad_s", re.freq_max_rad_s.to_string()),
            ],
        ),
    ];
    for (header, keys) in tables {
        let keys: Vec<String> = keys.into_iter().flatten().collect();
        if !keys.is_empty() {
            let comment = format!(
                "{header}# derived from the arm (J = {:.4} kg m², ω_s = {:.4} rad/s, ω_1 = {:.4} rad/s): {}\n",
                d.rigid_inertia_kg_m2,
                d.slow_omega_rad_s,
                d.first_mode_rad_s,
                keys.join(", ")
            );
            text = text.replacen(header, &comment, 1);
        }
    }
    text
}

/// The resolved scenario (every default filled) as TOML, as `flexarm check` prints it. An arm
/// given by material and section keeps that form (so that the output reads back to the same
/// scenario) and shows the ρA and EI they set as a comment under `[arm]`.
pub fn to_toml(spec: &ScenarioSpec) -> Result<String, String> {
    let text = toml::to_string(spec).map_err(|e| format!("cannot write the scenario as TOML: {e}"))?;
    let text = with_substeps_comment(text, spec.simulation.substeps, spec.substeps_in_force());
    let text = with_derived_comments(text, spec);
    Ok(match spec.arm.section_in_force() {
        Some(s) => text.replacen(
            "[arm]\n",
            &format!(
                "[arm]\n# from the material and section: density_kg_per_m = {}, flexural_rigidity_n_m2 = {}\n",
                s.density_kg_per_m(),
                s.flexural_rigidity_n_m2()
            ),
            1,
        ),
        None => text,
    })
}

fn error_at(file: &str, text: &str, offset: usize, path: &str, message: &str) -> FileError {
    let (line, column) = line_column(text, offset);
    FileError { file: file.to_string(), line, column, path: path.to_string(), message: message.to_string() }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

/// serde's "invalid type: string \"a\", expected f64" as "found string \"a\", expected f64".
fn serde_message(m: &str) -> String {
    let m = m.trim();
    let m = m.strip_prefix("invalid type: ").or_else(|| m.strip_prefix("invalid value: ")).unwrap_or(m);
    if let Some(rest) = m.strip_prefix("unknown field ") {
        return match rest.split_once(", expected ") {
            Some((key, expected)) => format!("found unknown key {key}, expected {expected}"),
            None => format!("found unknown key {rest}, expected no other keys"),
        };
    }
    if let Some(rest) = m.strip_prefix("unknown variant ") {
        return match rest.split_once(", expected ") {
            Some((v, expected)) => format!("found {v}, expected {expected}"),
            None => format!("found {rest}, expected a known value"),
        };
    }
    if let Some(rest) = m.strip_prefix("invalid length ") {
        return match rest.split_once(", expected ") {
            Some((n, expected)) => format!("found an array of {n}, expected {expected}"),
            None => format!("found an array of {rest}, expected another length"),
        };
    }
    if let Some(rest) = m.strip_prefix("missing field ") {
        return format!("found no {rest}, expected a {rest} key in this table");
    }
    match m.split_once(", expected ") {
        Some((found, expected)) => format!("found {found}, expected {expected}"),
        None => format!("found {m}, expected a valid value"),
    }
}

/// One part of a dotted key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PathPart {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Splits `a.b[2].c` into keys and indices (a key that is not a number in brackets stays a key).
pub fn split_path(path: &str) -> Vec<PathPart> {
    let mut out = vec![];
    for seg in path.split('.') {
        let mut rest = seg;
        if let Some(open) = rest.find('[') {
            if open > 0 {
                out.push(PathPart::Key(rest[..open].to_string()));
            }
            rest = &rest[open..];
            while let Some(stripped) = rest.strip_prefix('[') {
                let Some(close) = stripped.find(']') else {
                    out.push(PathPart::Key(rest.to_string()));
                    rest = "";
                    break;
                };
                match stripped[..close].parse() {
                    Ok(i) => out.push(PathPart::Index(i)),
                    Err(_) => out.push(PathPart::Key(stripped[..close].to_string())),
                }
                rest = &stripped[close + 1..];
            }
            if !rest.is_empty() {
                out.push(PathPart::Key(rest.to_string()));
            }
        } else if !seg.is_empty() {
            out.push(PathPart::Key(seg.to_string()));
        }
    }
    out
}
