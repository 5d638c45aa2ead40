//! `docs/scenario_keys.md`, the reference of every one-link scenario key, generated from the
//! types and held current: each key of the resolved default scenario (and each optional key),
//! its default as `flexarm check` resolves it (or the rule that derives it), what the validation
//! accepts (the `expected` of the error a bad value gets) and its description (the doc comment
//! of its field in the source). `FLEXARM_BLESS=1 cargo test --test tests keys` rewrites the file
//! after a change of the types; without it the test fails when the file is out of date.

use flexarm::scenario_file::{parse_scenario, to_toml};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The doc comment of each field of each struct in `file`: (struct, field) → text.
fn field_docs(file: &str, into: &mut BTreeMap<(String, String), String>) {
    let text = std::fs::read_to_string(root().join(file)).unwrap();
    let (mut current, mut doc): (Option<String>, Vec<String>) = (None, vec![]);
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("pub struct ").or_else(|| t.strip_prefix("struct ")) {
            current = Some(rest.split(|c: char| !c.is_alphanumeric() && c != '_').next().unwrap().to_string());
            doc.clear();
        } else if line == "}" {
            current = None;
        } else if let Some(d) = t.strip_prefix("///") {
            doc.push(strip_links(&d.trim().replace("\\[", "[").replace("\\]", "]")));
        } else if t.starts_with("#[") {
            // Attributes sit between a field's doc comment and the field.
        } else if let (Some(s), Some((name, _))) = (&current, t.strip_prefix("pub ").unwrap_or(t).split_once(": ")) {
            let field = line.starts_with("    ") && !line.starts_with("     ");
            if field && !doc.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') {
                into.insert((s.clone(), name.to_string()), doc.join(" "));
            }
            doc.clear();
        } else {
            doc.clear();
        }
    }
}

/// Rustdoc's intra-doc links "[`x`]" and "[`x`](y)" as plain code "`x`".
fn strip_links(d: &str) -> String {
    let mut out = String::new();
    let mut rest = d;
    while let Some(i) = rest.find("[`") {
        let Some(j) = rest[i..].find("`]") else { break };
        out.push_str(&rest[..i]);
        out.push_str(&rest[i + 1..i + j + 1]);
        rest = &rest[i + j + 2..];
        if rest.starts_with('(') {
            rest = rest.find(')').map_or(rest, |k| &rest[k + 1..]);
        }
    }
    out.push_str(rest);
    out
}

/// Tables of the scenario file and the struct that holds each.
const TABLES: [(&str, &str); 18] = [
    ("", "ScenarioSpec"),
    ("arm", "ArmConfig"),
    ("setpoint[]", "SetpointEntry"),
    ("payload[]", "PayloadEntry"),
    ("simulation", "SimulationSpec"),
    ("controller", "ControllerSpec"),
    ("controller.fast", "FastSpec"),
    ("learning", "LearningSpec"),
    ("learning.exploration", "ExplorationSpec"),
    ("learning.filter", "FilterSpec"),
    ("relearning", "RelearningSpec"),
    ("relearning.exploration", "ExplorationSpec"),
    ("relearning.detection", "DetectionSpec"),
    ("relearning.filter", "FilterSpec"),
    ("sensors", "SensorsSpec"),
    ("actuator", "Actuator"),
    ("disturbance", "Disturbance"),
    ("truth", "TruthSpec"),
];

/// Keys that are omitted in the resolved default (optional, or derived from the arm), with
/// what an omission means.
const OPTIONAL: [(&str, &str); 30] = [
    ("arm.youngs_modulus_pa", "omitted (the beam by `density_kg_per_m` and `flexural_rigidity_n_m2`)"),
    ("arm.material_density_kg_m3", "omitted (as `youngs_modulus_pa`)"),
    ("arm.width_m", "omitted (as `youngs_modulus_pa`)"),
    ("arm.thickness_m", "omitted (as `youngs_modulus_pa`)"),
    ("payload[].time_s", "no `[[payload]]` entry"),
    ("payload[].payload_kg", "no `[[payload]]` entry"),
    ("payload[].payload_inertia_kg_m2", "0"),
    ("simulation.substeps", "chosen from the stiffest mode (2 rad per RK4 step)"),
    ("controller.fast.bandwidth_hz", "derived from the arm: 1 Hz·ω_1/ω_10"),
    ("learning.k0", "derived from the arm: [3·√(q1/r)·m², 5·√(J/J_0)·(q1/r)^(1/4)·m]"),
    ("learning.duration_s", "derived from the arm: 10 s/t"),
    ("learning.interval_s", "derived from the arm: 0.05 s/t on the sample grid"),
    ("learning.exploration.amplitude_n_m", "derived from the arm: K_0[0]/3, K_0 the derived one (re-learning: 0.015 times that)"),
    ("learning.exploration.freq_min_rad_s", "derived from the arm: 0.2·t (re-learning: 0.3·t)"),
    ("learning.exploration.freq_max_rad_s", "derived from the arm: 2.2·t (re-learning: 2.0·t)"),
    ("learning.exploration.seed", "omitted: equally spaced frequencies"),
    ("relearning.exploration.amplitude_n_m", "derived from the arm: 0.015·K_0[0]/3, K_0 the derived one (0.015 on the default arm)"),
    ("relearning.exploration.freq_min_rad_s", "derived from the arm: 0.3·t (0.3 on the default arm)"),
    ("relearning.exploration.freq_max_rad_s", "derived from the arm: 2.0·t (2.0 on the default arm)"),
    ("relearning.exploration.seed", "omitted: equally spaced frequencies"),
    ("learning.filter.cutoff_rad_s", "derived from the arm: 10 rad/s·max(t, min(1, ω_1/ω_10)) (10 on the default arm)"),
    ("relearning.filter.cutoff_rad_s", "derived from the arm: 20 rad/s·max(t, min(1, ω_1/ω_10)) (20 on the default arm)"),
    ("relearning.detection.boost_amplitude_n_m", "derived from the arm: 0.2·K_0[0]/3, K_0 the derived one (0.2 on the default arm)"),
    ("relearning.detection.boost_freq_min_rad_s", "derived from the arm: 0.5·min(1, ω_1/ω_10) (0.5 on the default arm)"),
    ("relearning.detection.boost_freq_max_rad_s", "derived from the arm: 2.0·min(1, ω_1/ω_10) (2.0 on the default arm)"),
    ("actuator.torque_limit_n_m", "omitted: no limit"),
    ("actuator.rate_limit_n_m_s", "omitted: no limit"),
    ("disturbance.torque", "omitted: none (a table with `kind` = `step`, `sine` or `noise`)"),
    ("truth.n_modes", "omitted: those of `[arm]`"),
    ("truth.elements", "20 with `model = \"finite-element\"`"),
];

/// The resolved default scenario's keys and values, as `flexarm check` prints them.
fn default_keys() -> BTreeMap<String, String> {
    let spec = parse_scenario("empty.toml", "").unwrap();
    let value: toml::Value = toml::from_str(&to_toml(&spec).unwrap()).unwrap();
    let mut out = BTreeMap::new();
    fn walk(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    walk(&if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, v, out);
                }
            }
            toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
                walk(&format!("{prefix}[]"), &a[0], out);
            }
            v => {
                out.insert(prefix.to_string(), v.to_string());
            }
        }
    }
    walk("", &value, &mut out);
    out
}

/// Keys a probe needs beside the probed one (the valid rest of an entry or a group), so that
/// the error it gets is the probed key's own.
fn probe_context(key: &str) -> &'static str {
    match key {
        k if k.starts_with("setpoint[].") => "time_s = 0.0\ntheta_rad = 1.0\n",
        k if k.starts_with("payload[].") => "time_s = 5.0\npayload_kg = 0.1\n",
        "arm.youngs_modulus_pa" | "arm.material_density_kg_m3" | "arm.width_m" | "arm.thickness_m" => {
            "youngs_modulus_pa = 69e9\nmaterial_density_kg_m3 = 2700.0\nwidth_m = 0.05\nthickness_m = 0.004\n"
        }
        k if k.ends_with("exploration.freq_max_rad_s") => "freq_min_rad_s = 0.2\n",
        k if k.ends_with("exploration.freq_min_rad_s") => "freq_max_rad_s = 2.2\n",
        "truth.elements" => "model = \"finite-element\"\n",
        _ => "",
    }
}

/// What the validation says a key accepts: the `expected` of the error for a value far out of
/// range (NaN for a number, 0 for an integer, an unknown word for a string), or "any" when that
/// value is accepted. A probe refused under another key is a bug of the probe: it panics.
fn accepted(key: &str, default: &str) -> String {
    let bad = if default.starts_with('"') {
        "\"?\"".to_string()
    } else if default == "true" || default == "false" || default.starts_with('[') {
        return String::new();
    } else if default.contains('.') || default.contains('e') || default == "inf" {
        "nan".to_string()
    } else {
        "0".to_string()
    };
    let (table, name) = key.rsplit_once('.').unwrap_or(("", key));
    let table = table.trim_end_matches("[]");
    // The context's line for the probed key is replaced by the bad value.
    let context: String = probe_context(key).lines().filter(|l| !l.starts_with(&format!("{name} ="))).map(|l| format!("{l}\n")).collect();
    let text = if key.contains("[]") {
        format!("[[{table}]]\n{context}{name} = {bad}\n")
    } else if table.is_empty() {
        format!("{name} = {bad}\n")
    } else {
        format!("[{table}]\n{context}{name} = {bad}\n")
    };
    match parse_scenario("k.toml", &text) {
        Ok(_) => "any".to_string(),
        Err(e) if e.path == key.replace("[]", "[0]") => {
            e.message.split_once("expected ").map_or(e.message.clone(), |(_, x)| x.to_string()).replace('|', "\\|")
        }
        // The section's keys are checked on the ρA and EI they set.
        Err(e) if probe_context(key).contains("youngs_modulus_pa") && e.path.starts_with("arm.") => format!(
            "{} (checked on the `{}` it sets)",
            e.message.split_once("expected ").map_or(e.message.clone(), |(_, x)| x.to_string()),
            e.path.trim_start_matches("arm.")
        ),
        Err(e) => panic!("the probe of {key} was refused under {}: {}", e.path, e.message),
    }
}

fn render() -> String {
    let mut docs = BTreeMap::new();
    for f in [
        "crates/composite/src/spec/mod.rs",
        "crates/composite/src/imperfect.rs",
        "crates/composite/src/varying/options.rs",
        "crates/flex-model/src/params.rs",
    ] {
        field_docs(f, &mut docs);
    }
    let mut keys: BTreeMap<String, (String, String)> =
        default_keys().into_iter().map(|(k, v)| (k, (format!("`{v}`"), String::new()))).collect();
    for (k, rule) in OPTIONAL {
        keys.insert(k.to_string(), (rule.to_string(), String::new()));
    }
    let doc_of = |key: &str| -> String {
        let (table, name) = key.rsplit_once('.').unwrap_or(("", key));
        let structs: Vec<&str> = TABLES.iter().filter(|(t, _)| *t == table).map(|(_, s)| *s).collect();
        structs
            .iter()
            .chain(if table == "arm" { ["BeamSection"].iter() } else { [].iter() })
            .find_map(|s| docs.get(&(s.to_string(), name.to_string())).cloned())
            .unwrap_or_else(|| panic!("no doc comment for {key}: document its field"))
    };
    // Every documented field of every table's struct is a rendered key (a new optional key
    // missing from OPTIONAL fails here); the tables themselves and the arm's `section` are not keys.
    for (table, st) in TABLES {
        for ((s, field), _) in docs.iter().filter(|((s, _), _)| s == st) {
            let key = if table.is_empty() { field.clone() } else { format!("{table}.{field}") };
            let is_table = TABLES.iter().any(|(t, _)| t.trim_end_matches("[]") == key);
            if !(is_table || s == "ArmConfig" && field == "section") {
                assert!(keys.contains_key(&key), "{key} ({s}.{field}) is neither a default nor an OPTIONAL key");
            }
        }
    }
    let mut out = String::from(
        "# Scenario keys\n\n\
         Every key of a one-link scenario file (`flexarm run | learn | modes | check`), generated from\n\
         the types by `tests/keys.rs` (which fails when this file is out of date; `FLEXARM_BLESS=1\n\
         cargo test --test tests keys` rewrites it). *Default* is the value `flexarm check` resolves an\n\
         empty file to, or what an omitted key means (the rules derived from the arm are in the\n\
         README, \"Settings derived from your arm\": J, ω_s, ω_1, m and t); *accepts* is what the\n\
         validation asks of a value (from the error a value far out of range gets; blank for\n\
         booleans and arrays, whose type is checked). Units are in the descriptions.\n\
         Unknown keys are refused. The n-link `[[links]]` tables, `[sweep]` files and\n\
         `[monte_carlo]` are described in the README.\n",
    );
    let order = |key: &str| {
        let table = key.rsplit_once('.').map_or("", |(t, _)| t);
        (TABLES.iter().position(|(t, _)| *t == table).unwrap_or_else(|| panic!("{key}: a table not in TABLES")), key.to_string())
    };
    let mut sorted: Vec<(&String, &(String, String))> = keys.iter().collect();
    sorted.sort_by_key(|(k, _)| order(k));
    let mut last_table = None;
    for (key, (default, _)) in sorted {
        let table = key.rsplit_once('.').map_or("", |(t, _)| t).to_string();
        if last_table.as_ref() != Some(&table) {
            let title = if table.is_empty() {
                "top level".to_string()
            } else if let Some(t) = table.strip_suffix("[]") {
                format!("`[[{t}]]`")
            } else {
                format!("`[{table}]`")
            };
            out.push_str(&format!("\n## {title}\n\n| key | default | accepts | description |\n|---|---|---|---|\n"));
            last_table = Some(table);
        }
        let name = key.rsplit_once('.').map_or(key.as_str(), |(_, n)| n);
        let acc = match default.strip_prefix('`') {
            Some(d) => accepted(key, d.trim_end_matches('`')),
            // An optional key: probed as a number, then as an integer (k0 and tables: blank).
            None if key.ends_with("k0") || key == "disturbance.torque" => String::new(),
            None => match accepted(key, "0.0") {
                a if a.contains("integer") || a.contains("u64") || a.contains("usize") => accepted(key, "0"),
                a => a,
            },
        };
        out.push_str(&format!("| `{name}` | {} | {acc} | {} |\n", default.replace('|', "\\|"), doc_of(key).replace('|', "\\|")));
    }
    out
}

#[test]
fn scenario_keys_reference_is_generated_from_the_types_and_current() {
    let path = root().join("docs/scenario_keys.md");
    let text = render();
    // render() panics on a key without a doc comment (a default key or an OPTIONAL one that the
    // types do not have), so an undocumented key fails even when blessing.
    if std::env::var_os("FLEXARM_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(committed == text, "docs/scenario_keys.md is out of date: rerun with FLEXARM_BLESS=1");
}
