//! The kernels against faer (a second implementation of each operation) and closed forms.

use super::MAX_SMALL;
use super::evd::eigenvalues;
use super::householder::householder_r;
use super::jacobi::{singular_values, symmetric_eigenvalues};
use super::lu::invert_in_place;
use super::matmul::{matmul, matmul_tn};
use super::qr_pivoted::{pivoted_lstsq, pivoted_lstsq_multi};
use super::vector::{col_major, norm};

#[test]
fn lstsq_and_singular_values_match_faer() {
    // A second method: faer's column-pivoted QR and SVD on the same seeded 12 × 5 problem,
    // graded so that its condition is ~1e6; agreement to 1e-9 relative (κ·ε ≈ 1e-10).
    let mut rng = crate::radp::SplitMix64::new(3);
    let (rows, cols) = (12, 5);
    let a: Vec<f64> = (0..rows * cols).map(|i| (rng.next_f64() - 0.5) * 10f64.powi(-((i / rows) as i32) * 3 / 2)).collect();
    let b: Vec<f64> = (0..rows).map(|_| rng.next_f64()).collect();
    let fa = faer::Mat::from_fn(rows, cols, |i, j| a[j * rows + i]);
    let fb = faer::Mat::from_fn(rows, 1, |i, _| b[i]);
    use faer::prelude::*;
    let reference = fa.col_piv_qr().solve_lstsq(&fb);
    let (mut a1, mut b1) = (a.clone(), b.clone());
    let ours = pivoted_lstsq(&mut a1, &mut b1, rows, cols).unwrap();
    let scale = (0..cols).map(|j| reference[(j, 0)].abs()).fold(0.0, f64::max);
    for j in 0..cols {
        assert!((ours.y()[j] - reference[(j, 0)]).abs() < 1e-9 * scale, "{j}: {} vs {}", ours.y()[j], reference[(j, 0)]);
    }
    let mut sv = singular_values(&mut a.clone(), rows, cols);
    sv.sort_by(|x, y| y.total_cmp(x));
    let mut svr = fa.singular_values().unwrap();
    svr.sort_by(|x, y| y.total_cmp(x));
    for (x, y) in sv.iter().zip(&svr) {
        assert!((x - y).abs() < 1e-12 * y.max(1e-300) + 1e-15 * svr[0], "{sv:?} vs {svr:?}");
    }
}

#[test]
fn householder_r_matches_faer() {
    // Second method: faer's blocked QR of the same seeded 37 × 6 matrix; R is unique up to
    // the signs of its rows, so |R_ij| agree to a few ε·‖A‖ (1e-13 is ~100ε with ‖A‖ ~ 3).
    let mut rng = crate::radp::SplitMix64::new(5);
    let (rows, cols) = (37, 6);
    let a: Vec<f64> = (0..rows * cols).map(|_| rng.next_f64() - 0.5).collect();
    let mut ours = a.clone();
    householder_r(&mut ours, rows, cols);
    let fa = faer::Mat::from_fn(rows, cols, |i, j| a[j * rows + i]);
    let reference = fa.qr().thin_R().to_owned();
    for j in 0..cols {
        for i in 0..rows {
            let r = if i < cols { reference[(i, j)].abs() } else { 0.0 };
            assert!((ours[j * rows + i].abs() - r).abs() < 1e-13, "R[{i},{j}]: {} vs {r}", ours[j * rows + i]);
        }
    }
}

#[test]
fn symmetric_eigenvalues_match_faer() {
    // Second method: faer's symmetric eigensolver on seeded symmetric matrices of sizes 1-9,
    // one of them indefinite with a tiny eigenvalue; agreement to 1e-13·‖A‖ (backward
    // stable methods on both sides: errors ~ nε‖A‖).
    let mut rng = crate::radp::SplitMix64::new(9);
    for n in 1..10 {
        let b: Vec<f64> = (0..n * n).map(|_| rng.next_f64() - 0.5).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[j * n + i] = 0.5 * (b[j * n + i] + b[i * n + j]);
            }
        }
        let fa = faer::Mat::from_fn(n, n, |i, j| a[j * n + i]);
        let mut reference = fa.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        let mut ours = symmetric_eigenvalues(&mut a.clone(), n);
        reference.sort_by(f64::total_cmp);
        ours.sort_by(f64::total_cmp);
        let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in ours.iter().zip(&reference) {
            assert!((x - y).abs() < 1e-13 * scale, "n = {n}: {ours:?} vs {reference:?}");
        }
    }
}

use crate::radp::SplitMix64;
use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::SolveLstsq;

fn random(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
    (0..n * n).map(|_| rng.next_f64() - 0.5).collect()
}

fn to_faer(a: &[f64], n: usize) -> Mat<f64> {
    Mat::from_fn(n, n, |i, j| a[i + j * n])
}

#[test]
fn inverse_matches_faer_and_the_identity() {
    // Second method: faer's LU inverse. Both are backward stable, so each differs from the
    // exact inverse by ~κ·ε relative; with κ up to ~1e4 for these seeded random matrices
    // (and up to ~1e7 for the graded ones) 1e-16·κ·n bounds both the gap and ‖AX − I‖.
    let mut rng = SplitMix64::new(21);
    let mut work = vec![0.0; 2 * MAX_SMALL];
    for n in 1..=MAX_SMALL {
        for graded in [false, true] {
            let mut a = random(&mut rng, n);
            if graded {
                for (k, v) in a.iter_mut().enumerate() {
                    *v *= 10f64.powf(-3.0 * (k % n) as f64 / n as f64);
                }
            }
            let fa = to_faer(&a, n);
            let reference = fa.partial_piv_lu().inverse();
            let kappa = fa.norm_l2() * reference.norm_l2();
            let mut ours = a.clone();
            let s = invert_in_place(&mut ours, n, &mut work);
            assert!(s.umin > 0.0 && s.umax >= s.umin);
            let det = fa.determinant().abs().ln();
            assert!((s.log_abs_det - det).abs() < 1e-10 * (1.0 + det.abs()), "n = {n}: log|det| {} vs {det}", s.log_abs_det);
            let x = to_faer(&ours, n);
            let tol = 1e-16 * kappa * n as f64 * 10.0;
            assert!((&x - &reference).norm_l2() <= tol * reference.norm_l2(), "n = {n}, graded {graded}: gap to faer");
            let id = Mat::<f64>::identity(n, n);
            assert!((&fa * &x - &id).norm_l2() <= tol * (n as f64).sqrt(), "n = {n}: ‖AX − I‖");
        }
    }
}

#[test]
fn singular_matrix_reports_a_zero_pivot() {
    // Rank 1 (every column a multiple of the first): elimination hits an exact zero.
    let n = 4;
    let a: Vec<f64> = (0..n * n).map(|k| ((k % n) + 1) as f64 * ((k / n) + 1) as f64).collect();
    let s = invert_in_place(&mut a.clone(), n, &mut [0.0; 8]);
    assert_eq!(s.umin, 0.0);
    assert_eq!(s.log_abs_det, f64::NEG_INFINITY);
}

#[test]
fn products_match_faer() {
    // Second method: faer's products; exact up to the order of summation (1e-14 on O(1) data).
    let mut rng = SplitMix64::new(4);
    let (r, k, c) = (7, 5, 3);
    let a: Vec<f64> = (0..r * k).map(|_| rng.next_f64()).collect();
    let b: Vec<f64> = (0..k * c).map(|_| rng.next_f64()).collect();
    let at: Vec<f64> = (0..r * k).map(|i| a[(i % k) * r + i / k]).collect();
    let fa = Mat::from_fn(r, k, |i, j| a[i + j * r]);
    let fb = Mat::from_fn(k, c, |i, j| b[i + j * k]);
    let reference = &fa * &fb;
    let mut ours = vec![0.0; r * c];
    let mut ours_tn = vec![0.0; r * c];
    matmul(&mut ours, &a, &b, r, k);
    matmul_tn(&mut ours_tn, &at, &b, r, k);
    for j in 0..c {
        for i in 0..r {
            assert!((ours[i + j * r] - reference[(i, j)]).abs() < 1e-14);
            assert!((ours_tn[i + j * r] - reference[(i, j)]).abs() < 1e-14);
        }
    }
}

#[test]
fn pivoted_lstsq_matches_faer_with_many_right_hand_sides() {
    // Second method: faer's column-pivoted QR on the same seeded 20 × 10 system with 10
    // right-hand sides and columns graded over 4 decades (κ ~ 1e4): both backward stable,
    // so the solutions agree to ~κε relative (1e-10 leaves a factor 100), and the extreme
    // |R_ii| are those of faer's R (unique up to sign given the same pivot order) to 1e-12.
    let mut rng = SplitMix64::new(17);
    let (rows, cols) = (20, 10);
    let a: Vec<f64> = (0..rows * cols).map(|k| (rng.next_f64() - 0.5) * 10f64.powf(-4.0 * (k / rows) as f64 / cols as f64)).collect();
    let b: Vec<f64> = (0..rows * cols).map(|_| rng.next_f64() - 0.5).collect();
    let fa = Mat::from_fn(rows, cols, |i, j| a[i + j * rows]);
    let fb = Mat::from_fn(rows, cols, |i, j| b[i + j * rows]);
    let qr = fa.col_piv_qr();
    let reference = qr.solve_lstsq(&fb);
    let rd = qr.thin_R();
    let (fmax, fmin) = (0..cols).fold((0.0f64, f64::INFINITY), |(x, y), i| (x.max(rd[(i, i)].abs()), y.min(rd[(i, i)].abs())));
    let (mut a1, mut b1, mut y) = (a.clone(), b.clone(), vec![0.0; cols * cols]);
    let (rmax, rmin) = pivoted_lstsq_multi(&mut a1, &mut b1, &mut y, rows, cols);
    assert!((rmax - fmax).abs() < 1e-12 * fmax && (rmin - fmin).abs() < 1e-12 * fmax, "{rmax} {rmin} vs {fmax} {fmin}");
    let ours = Mat::from_fn(cols, cols, |i, j| y[i + j * cols]);
    assert!((&ours - &reference).norm_l2() < 1e-10 * reference.norm_l2());
    // A zero column is reported, not divided by.
    let mut z = vec![0.0; rows * 2];
    z[..rows].copy_from_slice(&a[..rows]);
    let (_, zmin) = pivoted_lstsq_multi(&mut z, &mut b[..rows].to_vec(), &mut [0.0; 2], rows, 2);
    assert_eq!(zmin, 0.0);
}

#[test]
fn norm_is_the_frobenius_norm_without_overflow() {
    // Analytic: ‖(3, 4)‖ = 5 at any power-of-two scale (exact), including scales where the
    // squares over- or underflow.
    for s in [1.0, 2f64.powi(600), 2f64.powi(-600), 2f64.powi(1000)] {
        assert_eq!(norm(&[3.0 * s, -4.0 * s]), 5.0 * s);
    }
    assert_eq!(norm(&[]), 0.0);
    assert_eq!(norm(&[0.0, 0.0]), 0.0);
}

/// Sorted (re, im) for comparing spectra.
fn sorted(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    v
}

#[test]
fn eigenvalues_of_known_spectra() {
    // Analytic reference: S·blockdiag(λ_i or [[a, b], [−b, a]])·S⁻¹ with a seeded
    // well-conditioned S (I + 0.3·random). The eigenvalues are then known exactly; a backward
    // stable method errs by ~κ(V)·ε‖A‖ for these simple eigenvalues, κ(V) ≲ 1e2 here, so
    // 1e-11·‖A‖ has two orders of margin.
    let mut rng = SplitMix64::new(8);
    for n in 1..=MAX_SMALL {
        let mut d = vec![0.0; n * n];
        let mut exact = vec![];
        let mut i = 0;
        while i < n {
            let re = -3.0 + 6.0 * rng.next_f64();
            if i + 1 < n && i % 3 == 0 {
                let im = 0.2 + 2.0 * rng.next_f64();
                d[i + i * n] = re;
                d[i + 1 + (i + 1) * n] = re;
                d[i + (i + 1) * n] = im;
                d[i + 1 + i * n] = -im;
                exact.extend([(re, im), (re, -im)]);
                i += 2;
            } else {
                d[i + i * n] = re;
                exact.push((re, 0.0));
                i += 1;
            }
        }
        let s = Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } + 0.3 * (rng.next_f64() - 0.5));
        let a = &s * to_faer(&d, n) * s.partial_piv_lu().inverse();
        let mut buf = col_major(a.as_ref());
        let ours = sorted(eigenvalues(&mut buf, n).expect("converged"));
        let exact = sorted(exact);
        let tol = 1e-11 * a.norm_l2();
        for (x, y) in ours.iter().zip(&exact) {
            assert!((x.0 - y.0).abs() < tol && (x.1 - y.1).abs() < tol, "n = {n}: {ours:?} vs {exact:?}");
        }
    }
}

#[test]
fn eigenvalues_match_faer_on_random_and_special_matrices() {
    // Second method: faer's eigenvalues (LAPACK-style Schur). Random matrices have simple,
    // well separated eigenvalues, so both agree to ~1e-12·‖A‖ (κ of the eigenvalues ≲ 1e2).
    // Special cases: the zero matrix, a diagonal with repeats, a badly scaled companion-like
    // matrix (balancing matters), and a nilpotent shift (exact answer 0, computed ~ε^{1/n}).
    let mut rng = SplitMix64::new(13);
    for n in 1..=MAX_SMALL {
        let a = random(&mut rng, n);
        let reference = sorted(to_faer(&a, n).eigenvalues().unwrap().iter().map(|z| (z.re, z.im)).collect());
        let ours = sorted(eigenvalues(&mut a.clone(), n).expect("converged"));
        let tol = 1e-12 * to_faer(&a, n).norm_l2();
        for (x, y) in ours.iter().zip(&reference) {
            assert!((x.0 - y.0).abs() < tol && (x.1 - y.1).abs() < tol, "n = {n}: {ours:?} vs {reference:?}");
        }
    }
    let zero = eigenvalues(&mut [0.0; 9], 3).unwrap();
    assert!(zero.iter().all(|z| *z == (0.0, 0.0)));
    let mut diag = [0.0; 16];
    for (i, v) in [2.0, -1.0, 2.0, 5.0].iter().enumerate() {
        diag[i * 5] = *v;
    }
    assert_eq!(sorted(eigenvalues(&mut diag, 4).unwrap()), vec![(-1.0, 0.0), (2.0, 0.0), (2.0, 0.0), (5.0, 0.0)]);
    // Companion matrix of (s + 1e-3)(s + 1)(s + 1e3): entries spanning 1e0..1e3.
    // Characteristic polynomial s³ + a2 s² + a1 s + a0 with roots −1e-3, −1, −1e3.
    let (a2, a1, a0) = (1e-3 + 1.0 + 1e3, 1e-3 * 1.0 + 1e-3 * 1e3 + 1.0 * 1e3, 1e-3 * 1.0 * 1e3);
    let mut comp = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -a0, -a1, -a2];
    let ev = sorted(eigenvalues(&mut comp, 3).unwrap());
    for (z, root) in ev.iter().zip([-1e3, -1.0, -1e-3]) {
        assert!((z.0 - root).abs() < 1e-9 * root.abs().max(1.0) && z.1.abs() < 1e-9, "{ev:?}");
    }
    let n = 6;
    let mut shift = vec![0.0; n * n];
    for i in 1..n {
        shift[i + (i - 1) * n] = 1.0;
    }
    let ev = eigenvalues(&mut shift, n).unwrap();
    assert!(ev.iter().all(|z| z.0.abs() < 1e-2 && z.1.abs() < 1e-2), "{ev:?}");
}

#[test]
fn eigenvalues_of_cyclic_permutations_need_the_exceptional_shifts() {
    // The cyclic shift C e_j = e_(j+1): eigenvalues the n-th roots of unity. The Francis shifts
    // of an orthogonal Hessenberg C leave it unchanged (the iteration stalls) until EISPACK's
    // exceptional shift at step 10 breaks the symmetry; 1e-13 is a few ε of these unit
    // eigenvalues after ~30 steps.
    for n in 3..=8 {
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            a[(j + 1) % n + j * n] = 1.0;
        }
        let ev = sorted(eigenvalues(&mut a, n).expect("converges"));
        let mut want: Vec<(f64, f64)> =
            (0..n).map(|k| (2.0 * std::f64::consts::PI * k as f64 / n as f64).sin_cos()).map(|(s, c)| (c, s)).collect();
        want = sorted(want);
        for (g, w) in ev.iter().zip(&want) {
            assert!((g.0 - w.0).abs() < 1e-13 && (g.1 - w.1).abs() < 1e-13, "n = {n}: {ev:?}");
        }
    }
}

#[test]
fn balancing_recovers_eigenvalues_of_a_badly_scaled_similarity() {
    // A = D M D⁻¹ with D = diag(2^-30, 1, 2^30, 2^60) has M's eigenvalues exactly, but entries
    // from 2^-90 to 2^90: unbalanced, the QR iteration's errors ~ ε‖A‖ ~ 1e11 would swamp
    // them. Balancing by powers of 2 undoes D exactly, so the eigenvalues match M's (computed
    // the same way, already balanced) to 1e-12 relative.
    let mut rng = SplitMix64::new(77);
    let n = 4;
    let m = random(&mut rng, n);
    let d = [2f64.powi(-30), 1.0, 2f64.powi(30), 2f64.powi(60)];
    let mut a: Vec<f64> = (0..n * n).map(|k| d[k % n] * m[k] / d[k / n]).collect();
    let got = sorted(eigenvalues(&mut a, n).unwrap());
    let want = sorted(eigenvalues(&mut m.clone(), n).unwrap());
    let scale = want.iter().fold(0.0f64, |s, e| s.max(e.0.hypot(e.1)));
    for (g, w) in got.iter().zip(&want) {
        assert!((g.0 - w.0).abs() < 1e-12 * scale && (g.1 - w.1).abs() < 1e-12 * scale, "{got:?} vs {want:?}");
    }
}
