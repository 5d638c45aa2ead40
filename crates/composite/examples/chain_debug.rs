//! Debugging the two-link design (not shipped).
use composite::chain::*;
use flex_model::{ChainConfig, ChainModel};
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (qt, qw) = (a[0], a[1]);
    let payload = a.get(2).copied().unwrap_or(0.1);
    let cfg = ChainConfig::de_luca_siciliano(payload);
    let model = ChainModel::new(&cfg).unwrap();
    let sp = vec![0.6, 0.4];
    let k = chain_lqr_gain(&model, &sp, &[qt, qt, qw, qw], &[1.0, 1.0]).unwrap();
    for fast in [
        ChainFastLaw::None,
        ChainFastLaw::DEFAULT,
        ChainFastLaw::Lq { r: 1.0 },
        ChainFastLaw::Lq { r: 0.1 },
        ChainFastLaw::Lq { r: 0.03 },
        ChainFastLaw::Lq { r: 0.01 },
    ] {
        let c = ChainController::new(&model, &k, fast, &sp, None).unwrap();
        let acl = chain_linear_closed_loop(&model, &c).unwrap();
        let mut ev: Vec<(f64, f64)> = acl.complex_eigenvalues().iter().map(|z| (z.re, z.im)).filter(|z| z.1 >= 0.0).collect();
        ev.sort_by(|a, b| a.1.total_cmp(&b.1));
        let modal: Vec<String> = {
            let m = model.mass_matrix(&[0.6, 0.4, 0.0, 0.0, 0.0, 0.0]).unwrap();
            let kk = model.stiffness_matrix();
            // Generalised eigenvectors of (K, M): participation of the joints in each mode.
            let l = m.clone().cholesky().unwrap().l();
            let li = l.clone().try_inverse().unwrap();
            let a = &li * kk * li.transpose();
            let e = a.symmetric_eigen();
            let mut v: Vec<(f64, String)> = (0..6)
                .map(|i| {
                    let phi = li.transpose() * e.eigenvectors.column(i);
                    let th = (phi[0].powi(2) + phi[1].powi(2)).sqrt();
                    let d = phi.rows(2, 4).norm();
                    (
                        e.eigenvalues[i],
                        format!("ω {:.1}: |φθ|/|φδ| {:.2e} Bᵀφ {:.2e} {:.2e}", e.eigenvalues[i].max(0.0).sqrt(), th / d, phi[0], phi[1]),
                    )
                })
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v.into_iter().map(|x| x.1).collect()
        };
        if fast == ChainFastLaw::None {
            println!("{modal:#?}");
        }
        println!(
            "{fast:?}: {}",
            ev.iter().map(|(r, i)| format!("{:.2}{:+.2}i (ζ {:.2})", r, i, -r / (r * r + i * i).sqrt())).collect::<Vec<_>>().join("  ")
        );
    }
}
