//! The docs' tables of what a user sees on bad input (docs/guide.md), computed: each row is the
//! error that the call (or the scenario file) produces, and the docs must print exactly that
//! message; and README.md's TOML examples, run.

use adp::radp::{RadpData, SumOfSines};
use adp::{care, lyap, mat_from_row_major};
use composite::{CompositeController, FastLaw, SlowLaw};
use flex_model::{ArmConfig, ArmModel, ArmParams};
use nalgebra::DVector;
use smc::{ReachingLaw, SlidingSurface, SuperTwisting, Switching};
use sp_decompose::Decomposition;

/// The rows (call, message) of the library's bad-input table.
fn library_rows() -> Vec<(String, String)> {
    let m = |d: &[f64], r, c| mat_from_row_major(d, r, c);
    let (a, b, q, r) = (m(&[0.0, 1.0, 0.0, 0.0], 2, 2), m(&[0.0, 1.0], 2, 1), m(&[1.0, 0.0, 0.0, 1.0], 2, 2), m(&[1.0], 1, 1));
    let dec = Decomposition::new(&ArmModel::new(&ArmParams::default_arm(0.1).unwrap()).unwrap()).unwrap();
    let surface = {
        let (g, _, _) = smc::PaperLaw::paper_parameters();
        SlidingSurface::new(g, dec.fast().A.clone(), DVector::from_column_slice(dec.fast().B.as_slice())).unwrap()
    };
    let rows: Vec<(&str, String)> = vec![
        ("care(A 2×2, B 3×1, Q, R)", care(a.as_ref(), m(&[0.0; 3], 3, 1).as_ref(), q.as_ref(), r.as_ref()).unwrap_err().to_string()),
        (
            "care with A[0][1] = NaN",
            care(m(&[0.0, f64::NAN, 0.0, 0.0], 2, 2).as_ref(), b.as_ref(), q.as_ref(), r.as_ref()).unwrap_err().to_string(),
        ),
        (
            "care with B = 0 (ẋ = Ax, A unstable)",
            care(m(&[1.0, 0.0, 0.0, -1.0], 2, 2).as_ref(), m(&[0.0, 1.0], 2, 1).as_ref(), q.as_ref(), r.as_ref()).unwrap_err().to_string(),
        ),
        ("care with R = 0", care(a.as_ref(), b.as_ref(), q.as_ref(), m(&[0.0], 1, 1).as_ref()).unwrap_err().to_string()),
        ("lyap of a 0 × 0 A", lyap(m(&[], 0, 0).as_ref(), m(&[], 0, 0).as_ref()).unwrap_err().to_string()),
        (
            "kleinman from K0 = [0, 0] (A − BK0 not Hurwitz)",
            adp::kleinman(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), m(&[0.0, 0.0], 1, 2).as_ref(), &adp::KleinmanOptions::default())
                .unwrap_err()
                .to_string(),
        ),
        (
            "RadpData::from_samples with times 0, 0.1, 0.1",
            RadpData::from_samples(1, 1, &[0.0, 0.1, 0.1], &[0.0, 1.0, 2.0], &[0.0, 0.0, 0.0], &[0, 2]).unwrap_err().to_string(),
        ),
        (
            "SumOfSines with no channel",
            SumOfSines { frequencies_rad_s: vec![], phases_rad: vec![], amplitude_per_term: 0.1 }.validate().unwrap_err().to_string(),
        ),
        (
            "CompositeController::split(t, x) with 5 of the 6 states",
            CompositeController::new(dec.clone(), SlowLaw::Gain([1.0, 2.0]), FastLaw::DEFAULT, 1.0, None)
                .unwrap()
                .split(0.0, &[0.0; 5])
                .unwrap_err()
                .to_string(),
        ),
        (
            "CompositeController::split(t, x) with θ̇ = NaN",
            CompositeController::new(dec.clone(), SlowLaw::Gain([1.0, 2.0]), FastLaw::DEFAULT, 1.0, None)
                .unwrap()
                .split(0.0, &[0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0])
                .unwrap_err()
                .to_string(),
        ),
        ("SlidingSurface::s(x) with x of length 3", surface.s(&DVector::zeros(3)).unwrap_err().to_string()),
        ("ReachingLaw::new(surface, k = NaN, sgn)", ReachingLaw::new(surface.clone(), f64::NAN, Switching::Sign).unwrap_err().to_string()),
        (
            "SuperTwisting::control(x, dt = −1e-3)",
            SuperTwisting::new(surface, 4.0, 2.0, 0.9).unwrap().control(&DVector::zeros(4), -1e-3).unwrap_err().to_string(),
        ),
        ("relative_gain_error(K, [0, 0])", composite::relative_gain_error([1.0, 2.0], [0.0, 0.0]).unwrap_err().to_string()),
        (
            "ArmParams::new with length_m = −1",
            ArmParams::new(ArmConfig { length_m: -1.0, ..ArmConfig::default_arm(0.1) }).unwrap_err().to_string(),
        ),
    ];
    rows.into_iter().map(|(c, e)| (c.to_string(), e)).collect()
}

#[test]
fn readme_bad_input_table_prints_the_errors_the_library_returns() {
    let docs = crate::common::docs_text();
    let mut missing = vec![];
    for (call, err) in library_rows() {
        let row = format!("| `{call}` | {err} |");
        if !docs.contains(&row) {
            missing.push(row);
        }
    }
    assert!(missing.is_empty(), "the API bad-input table (docs/guide.md) differs; the rows are:\n{}", missing.join("\n"));
}

/// The fenced blocks of README.md in `lang`, in order.
fn readme_blocks(lang: &str) -> Vec<String> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut blocks = vec![];
    let mut current: Option<String> = None;
    for line in readme.lines() {
        match (&mut current, line.strip_prefix("```")) {
            (None, Some(l)) if l.trim() == lang => current = Some(String::new()),
            (Some(b), Some(_)) => {
                blocks.push(std::mem::take(b));
                current = None;
            }
            (Some(b), None) => {
                b.push_str(line);
                b.push('\n');
            }
            _ => {}
        }
    }
    blocks
}

#[test]
fn readme_toml_examples_run() {
    let blocks = readme_blocks("toml");
    assert_eq!(blocks.len(), 2, "the README's TOML examples: your own arm and the sweep");
    // "Your own arm": through `flexarm run`, as a user would, on settings derived from the arm
    // (its file has no learning key). It learns within 1 % of the slow LQR gain, settles, and
    // the vibration decays; before the settings were derived it was refused ("RADP did not
    // converge in 30 iterations").
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("readme-own-arm");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("my_arm.toml"), &blocks[0]).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flexarm"))
        .args(["run", dir.join("my_arm.toml").to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    assert!(s["gain_error"].as_f64().unwrap() < 0.01, "{}", s["gain_error"]);
    assert!(s["metrics"]["settling_time_s"].as_f64().is_some() && s["metrics"]["vibration_decay_time_s"].as_f64().is_some());
    assert_eq!(s["warnings"].as_array().map(Vec::len), Some(0), "{}", s["warnings"]);
    // The sweep: its base is relative to the sweep file, here scenarios/; 1000 points, the
    // first of which runs.
    let scenarios = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let load = |rel: &str| flexarm::scenario_file::parse_any(rel, &std::fs::read_to_string(scenarios.join(rel)).unwrap());
    let sweep = flexarm::sweep::parse_sweep("readme_sweep.toml", &blocks[1], &load).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sweep.len(), 1000);
    let mut p = sweep.point(0);
    if let Ok(flexarm::scenario_file::AnyScenario::One(s)) = p.scenario.as_mut() {
        s.simulation.horizon_s = 2.0;
        s.simulation.record_every = 1000;
    }
    assert_eq!(flexarm::sweep::run_point(&p).last().map(String::as_str), Some(""));
}
