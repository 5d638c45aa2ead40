//! Debugging (not shipped).
use composite::chain::*;
use flex_model::ChainConfig;
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let cfg = ChainConfig::de_luca_siciliano(0.1);
    let fast = if a[0] > 0.0 { ChainFastLaw::Reaching { bandwidth_hz: a[0], tanh: false } } else { ChainFastLaw::None };
    let control = ChainControl { gain: vec![1.0, 0.0, 0.6, 0.0, 0.0, 1.0, 0.0, 0.6], fast, setpoints: vec![(0.0, vec![0.6, 0.4])], payloads: vec![], sample_time_s: 1e-4, horizon_s: 10.0, integrator: flex_model::sim::Integrator::Rk4 { substeps: 1 }, record_every: 10 };
    let (_m, tr) = chain_run(&cfg, &control).unwrap();
    for w in 0..10 {
        let r = (w * 1000)..((w + 1) * 1000);
        let mx = |v: &Vec<f64>| v[r.clone()].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        println!("t {w}-{}: |w1| {:.2e} |w2| {:.2e} |tf1| {:.2e} |tf2| {:.2e} |s1| {:.2e} |s2| {:.2e} |q| {:?}", w + 1, mx(&tr.tip[0]), mx(&tr.tip[1]), mx(&tr.torque_fast[0]), mx(&tr.torque_fast[1]), mx(&tr.sliding[0]), mx(&tr.sliding[1]), tr.q.iter().map(|q| format!("{:.1e}", mx(q))).collect::<Vec<_>>());
    }
}
