//! probe (temporary)
use composite::*;
fn main() {
    let file = std::env::var("FILE").unwrap_or("scenarios/grasp_release.toml".into());
    let text = std::fs::read_to_string(&file).unwrap();
    let spec = flexarm::scenario_file::parse_scenario(&file, &text).unwrap();
    let env = |k: &str, d: f64| std::env::var(k).map_or(d, |s| s.parse().unwrap());
    let mut sc = spec.varying();
    sc.measurement_noise_rad = env("NOISE", sc.measurement_noise_rad);
    sc.noise_seed = env("SEED", 0.0) as u64;
    if std::env::var("QUIET").is_ok() { sc.switches.clear(); }
    let k0 = learn(&spec.scenario(), &spec.learning_options()).unwrap().k_learned;
    let mut relearn = spec.relearn_options();
    if std::env::var("NODET").is_ok() { relearn.detection.enabled = false; }
    relearn.detection.threshold = env("THR", relearn.detection.threshold);
    relearn.detection.rows = env("ROWS", relearn.detection.rows as f64) as usize;
    if std::env::var("QAMP").is_ok() { relearn.exploration = adp::radp::SumOfSines::sines(10, env("QAMP", 0.015), 0.3, 2.0); }
    let fixed = RelearnOptions { enabled: false, ..relearn.clone() };
    let fast = spec.fast_law();
    let on = run_varying(&sc, k0, fast, &relearn).unwrap();
    let off = run_varying(&sc, k0, fast, &fixed).unwrap();
    println!("detections {:?}", on.detections);
    for e in on.events.iter().filter(|e| e.accepted || std::env::var("ALL").is_ok()) {
        println!("{:7.2} acc {} rank {} err_before {:.2e} err_learned {:.2e} {}", e.time_s, e.accepted, e.rank, e.error_before, e.error_learned, e.reason);
    }
    let a_on = adaptation(&on, &sc, relearn.q, relearn.r).unwrap();
    let a_off = adaptation(&off, &sc, relearn.q, relearn.r).unwrap();
    let ex = longest_excess_s(&on.times, &a_on, &a_off, 0.01);
    print!("{}", adaptation_table(sc.horizon_s, &a_on, &a_off, ex));
    let mx = on.detection_statistic.iter().fold(0.0f64, |m, x| m.max(x.1));
    println!("max stat {mx:.2}; steps on {:?}\n steps off {:?}", on.steps, off.steps);
}
