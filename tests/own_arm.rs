//! Your own arm (README, "Settings derived from your arm"; issue 29): three shipped arms unlike the default one (1/45, 3.1
//! and 10 times its rigid inertia; two given by material and section), each at three payloads,
//! with no learning or fast-law key in the file, run through `flexarm run`: the learning and
//! fast-law settings are derived from the arm. The table in README.md ("Three arms unlike the
//! default") is what this test measures.

use crate::common::assert_docs_say;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// (shipped file, label, payloads \[kg\]).
const ARMS: [(&str, &str, [f64; 3]); 3] = [
    ("light_strip.toml", "light aluminium strip", [0.0, 0.02, 0.05]),
    ("medium_link.toml", "medium link", [0.0, 0.25, 0.5]),
    ("heavy_steel_link.toml", "heavy steel link", [0.0, 1.0, 2.0]),
];

/// The default arm's learning and fast-law settings, written out (what every arm got before
/// the settings were derived).
const DEFAULT_ARM_SETTINGS: &str = "[learning]\nk0 = [3.0, 5.0]\nduration_s = 10.0\ninterval_s = 0.05\n\
    [learning.exploration]\namplitude_n_m = 1.0\nfreq_min_rad_s = 0.2\nfreq_max_rad_s = 2.2\n\
    [controller.fast]\nbandwidth_hz = 1.0\n";

/// The shipped file with its payload set to `payload` and `extra` appended.
fn arm_file(file: &str, payload: f64, extra: &str) -> String {
    let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(file)).unwrap();
    let lines: Vec<String> =
        text.lines().map(|l| if l.starts_with("payload_kg") { format!("payload_kg = {payload}") } else { l.to_string() }).collect();
    format!("{}\n{extra}", lines.join("\n"))
}

/// `flexarm run` on `text`: `Ok(summary.json)` on exit 0, else `Err(stderr)`.
fn run(text: &str, tag: &str) -> Result<Value, String> {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("own-arm-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("arm.toml");
    std::fs::write(&file, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_flexarm"))
        .args(["run", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()])
        .output()
        .unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap())
}

#[test]
fn three_arms_unlike_the_default_learn_within_one_percent_with_derived_settings() {
    for (file, _, _) in ARMS {
        let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(file)).unwrap();
        for key in ["[learning", "[controller.fast", "k0", "exploration", "bandwidth_hz"] {
            assert!(!text.contains(key), "{file} sets {key}: the arms must run on derived settings");
        }
    }
    let mut rows = vec![];
    for (file, label, payloads) in ARMS {
        for p in payloads {
            let s = run(&arm_file(file, p, ""), &format!("{file}-{p}")).unwrap_or_else(|e| panic!("{label} at {p} kg: {e}"));
            let error = s["gain_error"].as_f64().unwrap();
            let m = &s["metrics"];
            // Issue 29's bar: within 1 % of the slow LQR gain of the design arm at this payload.
            assert!(error < 0.01, "{label} at {p} kg: learned gain {:.3} % off", 100.0 * error);
            // Settled (into the 2 % band before the horizon) and the vibration decayed (below
            // 1 % of its peak): a metric the run did not reach is null, and then a warning.
            let settling = m["settling_time_s"].as_f64().unwrap_or_else(|| panic!("{label} at {p} kg: never settles"));
            let decay = m["vibration_decay_time_s"].as_f64().unwrap_or_else(|| panic!("{label} at {p} kg: vibration never decays"));
            assert_eq!(s["warnings"].as_array().unwrap().len(), 0, "{label} at {p} kg: {}", s["warnings"]);
            // Settling and decay times lie on the 5 ms record grid: 3 decimals print them
            // exactly (2 would round a tie such as 1.285 by the last bit of the JSON parse).
            rows.push(format!(
                "| {label} | {p} | {:.3} | {settling:.3} | {:.2} | {decay:.3} |",
                100.0 * error,
                m["overshoot_percent"].as_f64().unwrap()
            ));
        }
    }
    assert_docs_say(&rows.join(" "));
}

#[test]
fn the_default_arms_settings_fail_on_the_light_and_heavy_arms() {
    // Before the settings were derived, every arm got the default arm's: the light strip is
    // refused at every payload and the heavy link is off by more than 1 % or refused. This is
    // what the derivation fixes (and shows that the test above can fail).
    let mut said = vec![];
    for (file, label, payloads) in [ARMS[0], ARMS[2]] {
        let outcomes: Vec<String> = payloads
            .iter()
            .map(|&p| match run(&arm_file(file, p, DEFAULT_ARM_SETTINGS), &format!("old-{file}-{p}")) {
                Ok(s) => {
                    let e = s["gain_error"].as_f64().unwrap();
                    assert!(e > 0.01, "{label} at {p} kg learns within 1 % on the default arm's settings ({e})");
                    format!("{:.2} % off at {p} kg", 100.0 * e)
                }
                Err(e) => {
                    assert!(e.contains("data do not fit") || e.contains("not positive definite"), "{label} at {p} kg: {e}");
                    format!("refused at {p} kg")
                }
            })
            .collect();
        said.push(format!("the {label} is {}", outcomes.join(", ")));
    }
    assert_docs_say(&format!("With the default arm's settings written into the files, {}.", said.join("; ")));
}

#[test]
fn the_light_strip_learns_at_controller_rates_of_1_to_10_ms_and_on_an_eight_mode_truth() {
    // Issue 29 found the light arm refused at 4-5 ms ("P_k is not positive definite") and
    // diverging at 10 ms with the default arm's settings; on its derived settings (the rows a
    // whole number of samples, the RK4 substeps from the stiffest mode) it learns at every rate
    // a real loop runs, with the 2-mode design or an 8-mode plant (the README states the worst).
    let mut worst: f64 = 0.0;
    for (dt, truth) in [(1e-3, ""), (4e-3, ""), (1e-2, ""), (5e-3, "[truth]\nn_modes = 8\n")] {
        let text = arm_file("light_strip.toml", 0.02, &format!("[simulation]\nsample_time_s = {dt}\nrecord_every = 1\n{truth}"));
        let s = run(&text, &format!("rate-{dt}-{}", truth.len())).unwrap_or_else(|e| panic!("{dt} s: {e}"));
        let error = s["gain_error"].as_f64().unwrap();
        assert!(error < 0.01, "{dt} s {truth}: {error}");
        assert!(s["metrics"]["settling_time_s"].as_f64().is_some(), "{dt} s {truth}: never settles");
        worst = worst.max(error);
    }
    assert_docs_say(&format!("and at 5 ms on an 8-mode plant, within {:.3} %", 100.0 * worst));
}

/// `flexarm learn` on `text`: (stdout JSON, stderr) on exit 0.
fn learn(text: &str, tag: &str) -> (Value, String) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("own-arm-learn-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("arm.toml");
    std::fs::write(&file, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_flexarm")).args(["learn", file.to_str().unwrap()]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

#[test]
fn a_bias_of_the_data_model_is_reported_and_told_from_noise() {
    // Issue 29: on a light hub the learned gain did not move (to 1e-7) when the exploration
    // changed 50-fold, and nothing said the error was a bias. The light strip at 0 kg with a
    // fast K_0 = [1, 0.5] (the derived one is [0.024, 0.067]) learns 2.2 % off on exact data.
    let k0 = "[learning]\nk0 = [1.0, 0.5]\n";
    let (ideal, stderr) = learn(&arm_file("light_strip.toml", 0.0, k0), "bias-ideal");
    let bias = ideal["data_model_bias"].as_f64().unwrap();
    // The plant is the ideal one of the design arm: the bias is the gain error itself (a value
    // check of the definition; the noisy case below is the one that tells the twin apart).
    assert_eq!(bias, ideal["gain_error"].as_f64().unwrap());
    assert!(bias > 0.02 && bias < 0.025, "{bias}");
    assert!(stderr.contains("warning: light aluminium strip: the learned gain carries a bias of the data model"), "{stderr}");
    assert!(stderr.contains("to reduce it: learning.k0 = [1, 0.5] to about [0.0241, 0.0668]"), "{stderr}");
    assert_eq!(ideal["warnings"].as_array().unwrap().len(), 1);
    // It is a bias, not noise: the exploration's amplitude, 0.002 to 0.2 N m (θ moved 2e-3 to
    // 0.2 rad), moves it by at most 0.1 % of itself (measured 3e-4 relative, the arm's
    // nonlinearity at 0.2 rad); a noise-driven error would scale as 1/amplitude.
    for a in [0.002, 0.2] {
        let (l, _) = learn(&arm_file("light_strip.toml", 0.0, &format!("{k0}[learning.exploration]\namplitude_n_m = {a}\n")), "bias-amp");
        let b = l["data_model_bias"].as_f64().unwrap();
        assert!((b - bias).abs() <= 1e-3 * bias, "amplitude {a}: {b} against {bias}");
    }
    // With 1e-4 rad θ noise the learning runs on filtered samples (the derived 5.6 rad/s filter,
    // which also attenuates the vibration in the data: measured 1.07 %) while the reported bias
    // is the ideal twin's, to the bit: the twin is the exact-integral run of the design arm, not
    // the noisy run itself.
    let (noisy, _) = learn(&arm_file("light_strip.toml", 0.0, &format!("{k0}[sensors]\ntheta_noise_rad = 1e-4\n")), "bias-noise");
    assert_eq!(noisy["data_model_bias"].as_f64().unwrap(), bias);
    let e = noisy["gain_error"].as_f64().unwrap();
    assert!((e - bias).abs() > 0.1 * bias, "noisy {e} against bias {bias}");
    // `measure_bias = false` skips the second run on such a plant (the bias is then unknown).
    let text = arm_file("light_strip.toml", 0.0, "[learning]\nk0 = [1.0, 0.5]\nmeasure_bias = false\n[sensors]\ntheta_noise_rad = 1e-4\n");
    let (off, _) = learn(&text, "bias-off");
    assert!(off["data_model_bias"].is_null() && off["gain_error"].as_f64().unwrap() == e, "{off}");
    // On the arm's derived settings the bias is small and nothing is warned.
    let (own, stderr) = learn(&arm_file("light_strip.toml", 0.0, ""), "bias-own");
    assert!(own["data_model_bias"].as_f64().unwrap() < 1e-3, "{own}");
    assert!(!stderr.contains("warning"), "{stderr}");
}

/// The `[arm]` table of a shipped file (up to the next table).
fn arm_table(file: &str) -> String {
    let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(file)).unwrap();
    let start = text.find("[arm]").unwrap();
    let end = text[start + 5..].find("\n[").map_or(text.len(), |i| start + 5 + i + 1);
    text[start..end].to_string()
}

#[test]
fn re_learning_on_the_light_and_heavy_arms_follows_a_grasp_with_derived_settings() {
    // Issue 29: the re-learning exploration (0.015 N m), the boost (0.2 N m over 0.5-2 rad/s)
    // and the data filters (10 and 20 rad/s) were the default arm's whatever the arm; 0.015 N m
    // moves the light strip's θ by about 0.6 rad. Derived (README table), a grasp from 0 kg
    // with a step back 3 s (light) or 10 s (heavy) later, `[relearning] enabled = true` and
    // no other re-learning key: the first accepted gain after the detection is within 1 % of
    // the slow LQR gain at the new payload within 3 s of the switch, each step settles and its
    // vibration decays. Measured: light 1.75 s (0.023 %), heavy 1.75 s (0.60 %); with the
    // default arm's values written in, the light strip's first step left its band at the grasp
    // and settled only at 32.12 s, and the heavy link's vibration stayed above 1 % of its peak
    // until 60.59 s.
    let mut said = vec![];
    for (file, label, grasp, back, horizon, mass) in
        [("light_strip.toml", "light strip", 30.0, 33.0, 60.0, 0.05), ("heavy_steel_link.toml", "heavy steel link", 60.0, 70.0, 120.0, 2.0)]
    {
        let arm = arm_table(file).replace("payload_kg = 1.0", "payload_kg = 0.0").replace("payload_kg = 0.02", "payload_kg = 0.0");
        assert!(arm.contains("payload_kg = 0.0"), "{arm}");
        let text = format!(
            "name = \"{label} grasp\"\n{arm}\n[[payload]]\ntime_s = {grasp:.1}\npayload_kg = {mass}\n[[setpoint]]\ntime_s = 0.0\n\
             theta_rad = 1.0\n[[setpoint]]\ntime_s = {back:.1}\ntheta_rad = 0.0\n[simulation]\nhorizon_s = {horizon:.1}\n\
             record_every = 100\n[relearning]\nenabled = true\n"
        );
        let s = run(&text, &format!("relearn-{file}")).unwrap_or_else(|e| panic!("{label}: {e}"));
        let detection = s["detections"][0].as_f64().unwrap_or_else(|| panic!("{label}: no detection: {}", s["detections"]));
        assert!(detection > grasp && detection < grasp + 1.0, "{label}: detected at {detection}");
        let first = s["relearn_events"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["time_s"].as_f64().unwrap() >= detection && e["decision"]["decision"] == "accepted")
            .unwrap_or_else(|| panic!("{label}: nothing accepted after the detection"));
        let (at, error) = (first["time_s"].as_f64().unwrap() - grasp, first["error_learned"].as_f64().unwrap());
        assert!(at <= 3.0 && error < 0.01, "{label}: first accepted {at} s after the grasp, {error} off");
        for (i, step) in s["steps"].as_array().unwrap().iter().enumerate() {
            let (settle, decay) = (step["settling_time_s"].as_f64().unwrap(), step["vibration_decay_time_s"].as_f64().unwrap());
            assert!(settle.is_finite() && decay.is_finite(), "{label}: {step}");
            // The first step's times run over the grasp: it stays settled and quiet through it.
            assert!(i > 0 || (settle < grasp && decay < grasp), "{label}: {step}");
        }
        assert!(s["closed_loop_failure"].is_null(), "{label}: {}", s["closed_loop_failure"]);
        said.push(format!("the {label} {at:.2} s after the grasp ({:.3} % off)", 100.0 * error));
    }
    assert_docs_say(&format!(
        "With re-learning on and no re-learning key, the first gain accepted after the change is within 1 % of the new payload's LQR gain for {}.",
        said.join(" and ")
    ));
}
