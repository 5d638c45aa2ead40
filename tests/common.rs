//! Shared helpers of the integration tests: reference data loading.

use serde_json::Value;
use std::path::PathBuf;

/// Loads `tests/data/<name>` as JSON.
pub fn load(name: &str) -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A JSON array of numbers as a Vec.
pub fn vec_f64(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// Holds `model`'s first two clamped-mass modes against De Luca & Siciliano's printed link-2 data
/// (`tests/data/modal_anchors.json`). Their modes have modal mass ρL instead of 1, so
/// φ_DS = √(ρL)·φ; printed to 3 significant digits (2 decimals for the frequencies, 3 for the
/// shapes): half a unit of the last printed digit, plus 1e-9 for our own round-off.
pub fn assert_dls_link2(model: &flex_model::ArmModel) {
    let anchors = load("modal_anchors.json");
    let ds = &anchors["de_luca_siciliano_link2"];
    let s = ds["normalisation_mass_kg"].as_f64().unwrap().sqrt();
    let ints = model.integrals();
    let freq: Vec<f64> = model.omegas_rad_s().iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
    let check = |name: &str, ours: &[f64], scale: f64, half_ulp: f64| {
        for (o, p) in ours.iter().zip(&vec_f64(&ds[name])) {
            assert!((o * scale - p).abs() <= half_ulp + 1e-9, "{name}: {} vs printed {p}", o * scale);
        }
    };
    check("frequency_hz", &freq, 1.0, 0.005);
    check("phi_tip", &ints.phi_tip, s, 0.0005);
    check("dphi_tip", &ints.dphi_tip, s, 0.0005);
    check("int_rho_phi", &ints.int_rho_phi, s, 0.0005);
    check("int_rho_x_phi", &ints.int_rho_x_phi, s, 0.0005);
}

/// Holds a claim of the documentation against the value computed by the test that calls it:
/// `claim` is the docs' wording with the computed numbers formatted to the digits they print
/// (so the tolerance is half a unit of the last printed digit), and README.md or a page of
/// docs/ must contain it (line breaks and repeated spaces count as one space). A change of the
/// code that moves a headline number fails the suite, and the docs cannot drift from the code.
#[track_caller]
pub fn assert_docs_say(claim: &str) {
    let norm = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(norm(docs_text()).contains(&norm(claim)), "neither README.md nor docs/*.md says what the code measures: «{claim}»");
}

/// The project's own documentation: README.md and every `docs/*.md` (not `docs/figures/`, which
/// `cargo xtask figures` writes), one after the other; read once per test run.
pub fn docs_text() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(read_docs)
}

fn read_docs() -> String {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(root.join("README.md")).unwrap();
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    pages.sort();
    for p in pages {
        text.push_str("\n\n");
        text.push_str(&std::fs::read_to_string(p).unwrap());
    }
    text
}

/// "a-b" of the smallest and the largest value at `digits` decimals, or one value when they
/// print the same.
pub fn range(values: &[f64], digits: usize) -> String {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (a, b) = (format!("{lo:.digits$}"), format!("{hi:.digits$}"));
    if a == b { a } else { format!("{a}-{b}") }
}
