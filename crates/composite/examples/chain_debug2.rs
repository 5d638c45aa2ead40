//! Debugging (not shipped).
use composite::chain::*;
use flex_model::{ChainConfig, ChainModel};
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let cfg = ChainConfig::de_luca_siciliano(a[0]);
    let model = ChainModel::new(&cfg).unwrap();
    let k = chain_lqr_gain(&model, &[0.6, 0.4], &[4.0, 4.0, 0.4, 0.4], &[1.0, 1.0]).unwrap();
    let control = ChainControl {
        gain: k,
        fast: ChainFastLaw::DEFAULT,
        setpoints: vec![(0.0, vec![0.6, 0.4])],
        payloads: vec![],
        sample_time_s: 1e-4,
        horizon_s: 10.0,
        integrator: flex_model::sim::Integrator::Rk4 { substeps: 1 },
        record_every: 10,
    };
    let (_m, tr) = chain_run(&cfg, &control).unwrap();
    for w in 0..10 {
        let r = (w * 1000)..((w + 1) * 1000);
        let mx = |v: &Vec<f64>| v[r.clone()].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        println!(
            "t {w}-{}: |wf1| {:.2e} |wf2| {:.2e} |w2| {:.2e} |tf| {:.2e} {:.2e} |q| {:?}",
            w + 1,
            mx(&tr.tip_fast[0]),
            mx(&tr.tip_fast[1]),
            mx(&tr.tip[1]),
            mx(&tr.torque_fast[0]),
            mx(&tr.torque_fast[1]),
            tr.q.iter().map(|q| format!("{:.1e}", mx(q))).collect::<Vec<_>>()
        );
    }
}
