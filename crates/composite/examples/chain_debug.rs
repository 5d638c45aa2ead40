//! Debugging the two-link design (not shipped).
use composite::chain::*;
use flex_model::{ChainConfig, ChainModel};
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (qt, qw) = (a[0], a[1]);
    let cfg = ChainConfig::de_luca_siciliano(0.1);
    let model = ChainModel::new(&cfg).unwrap();
    let sp = vec![0.6, 0.4];
    let k = chain_lqr_gain(&model, &sp, &[qt, qt, qw, qw], &[1.0, 1.0]).unwrap();
    for fast in [ChainFastLaw::None, ChainFastLaw::Reaching { bandwidth_hz: 0.3, tanh: false }, ChainFastLaw::Reaching { bandwidth_hz: 1.0, tanh: false }, ChainFastLaw::Reaching { bandwidth_hz: 3.0, tanh: false }, ChainFastLaw::Reaching { bandwidth_hz: 10.0, tanh: false }, ChainFastLaw::Lq { r: 1.0 }, ChainFastLaw::Lq { r: 0.1 }] {
        let c = ChainController::new(&model, &k, fast, &sp, None).unwrap();
        let acl = chain_linear_closed_loop(&model, &c).unwrap();
        let mut ev: Vec<(f64, f64)> = acl.complex_eigenvalues().iter().map(|z| (z.re, z.im)).filter(|z| z.1 >= 0.0).collect();
        ev.sort_by(|a, b| a.1.total_cmp(&b.1));
        println!("{fast:?}: {}", ev.iter().map(|(r, i)| format!("{:.2}{:+.2}i (ζ {:.2})", r, i, -r / (r * r + i * i).sqrt())).collect::<Vec<_>>().join("  "));
    }
}
