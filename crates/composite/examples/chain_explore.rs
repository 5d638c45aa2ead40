//! Exploration of the two-link composite controller's settings (not shipped).
use composite::chain::*;
use flex_model::{ChainConfig, ChainModel};
fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (qt, qw, bw) = (args[0], args[1], args[2]);
    for payload in [0.0, 0.1, 0.2] {
        let cfg = ChainConfig::de_luca_siciliano(payload);
        let model = ChainModel::new(&cfg).unwrap();
        let sp = vec![0.6, 0.4];
        let mut opts = ChainLearning::default_for(2);
        opts.q = vec![qt, qt, qw, qw];
        let t = std::time::Instant::now();
        let mut rigid = cfg.clone();
        for l in &mut rigid.links {
            l.rigid = true;
        }
        let mut ro = opts.clone();
        ro.fast = ChainFastLaw::None;
        match chain_learn(&ChainModel::new(&rigid).unwrap(), &sp, &ro) {
            Ok(l) => println!("rigid: learned {:?} lqr {:?} err {:.3e}", l.k_learned, l.k_lqr, l.relative_error),
            Err(e) => println!("rigid: {e}"),
        }
        let l = match chain_learn(&model, &sp, &opts) {
            Ok(l) => l,
            Err(e) => {
                println!("flexible: {e}");
                continue;
            }
        };
        println!(
            "m_p {payload}: err {:.3e} rank {} cond {:.2e} iters {} ({:?})",
            l.relative_error,
            l.radp.rank,
            l.radp.condition,
            l.radp.iterates.gains.len(),
            t.elapsed()
        );
        for fast in [ChainFastLaw::Reaching { r: bw, torque_bound_n_m: 1.0, boundary_width: 1.0, switching: 0 }, ChainFastLaw::None] {
            let control = ChainControl {
                gain: l.k_learned.clone(),
                fast,
                setpoints: vec![(0.0, sp.clone())],
                payloads: vec![],
                sample_time_s: 1e-4,
                horizon_s: 10.0,
                integrator: flex_model::sim::Integrator::Rk4 { substeps: 1 },
                record_every: 10,
            };
            let t = std::time::Instant::now();
            match chain_run(&cfg, &control) {
                Ok((m, _)) => println!(
                    "  {}: settle {:?} over {:?} vib decay {:?} defl decay {:?} peak vib {:?} peak tau {:?} ({:?})",
                    if fast == ChainFastLaw::None { "none" } else { "fast" },
                    m.settling_time_s,
                    m.overshoot_percent,
                    m.vibration_decay_time_s,
                    m.deflection_decay_time_s,
                    m.peak_vibration_m,
                    m.peak_torque_n_m,
                    t.elapsed()
                ),
                Err(e) => println!("  {fast:?}: {e}"),
            }
        }
    }
}
