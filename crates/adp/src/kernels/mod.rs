//! Dense kernels for the small problems of this crate, where a general library's per-call
//! set-up and blocking cost more than the arithmetic; faer takes over beyond the cut-offs
//! below. One operation per file:
//!
//! | file | operation | used by |
//! |---|---|---|
//! | [`vector`] | dot, y ← y − f·x, ‖v‖₂, column-major copy, symmetrisation | all |
//! | [`householder`] | the Householder reflector; R of a tall narrow matrix | QR, Hessenberg, RADP |
//! | [`qr_pivoted`] | least squares by column-pivoted QR (one core, stack or many right-hand sides) | RADP, care's subspace |
//! | [`lu`] | the inverse by LU with partial pivoting (LAPACK getf2/trti2/getri) | the sign iterations |
//! | [`matmul`] | C = AB, C = AᵀB (faer's product from n = 3) | lyap, care's residual |
//! | [`jacobi`] | one-sided Jacobi singular values, cyclic Jacobi symmetric eigenvalues | RADP's rank, definiteness checks |
//! | [`evd`] | eigenvalues: balance, Hessenberg, EISPACK's hqr | every stability check |
//! | [`twofold`] | sums of products in twice the working precision | care's twofold refinement |
//!
//! Storage: column-major throughout, entry (i, j) of an r × c matrix at `a[i + j * r]`;
//! [`vector::col_major`] converts from faer at the boundary. Each kernel's shapes are an internal
//! invariant (checked by `assert!` under `#[track_caller]`; the public functions of the crate
//! check the user's shapes first and return errors).
//!
//! ## The cut-offs, in one place
//!
//! Each is where the kernel here stops being faster than faer's general routine, or the size of
//! its stack buffers where it is still faster there. Both sides are timed by the `adp/cutoffs`
//! group of `cargo bench` (through `crate::cutoffs`, feature `bench-internals`); the figures
//! below are from its run of 2026-12-17 (README.md, "Speed").

pub(crate) mod evd;
pub(crate) mod householder;
pub(crate) mod jacobi;
pub(crate) mod lu;
pub(crate) mod matmul;
pub(crate) mod qr_pivoted;
pub(crate) mod twofold;
pub(crate) mod vector;

#[cfg(test)]
mod tests;

/// Largest order of the square kernels [`lu`] and [`evd`]: the 2n × 2n Hamiltonian of a CARE
/// with n ≤ 16 and its eigenvalue checks; faer beyond. Both kernels are still faster than faer
/// here (measured by `adp/cutoffs`: the inverse 9.0 against 12.4 µs, the eigenvalues 96 against
/// 253 µs at n = 32), so the cut-off is the kernels' stack buffers, not a crossover.
pub(crate) const MAX_SMALL: usize = 32;

/// Largest order of the unblocked square product in [`matmul::square_product`]: faer's product is
/// faster from n = 3 (measured by `adp/cutoffs/product` in two runs: 57-70 against 46-56 ns at
/// n = 3, 0.21-0.22 against 0.10 µs at n = 8, 7.0-7.9 against 1.8-1.9 µs at n = 32). At n = 2 the
/// two are level (36-39 against 33-179 ns); the kernel is kept there, which leaves every result
/// of the one-link arm (slow subsystem n = 2) bit for bit as it was.
pub(crate) const MAX_SMALL_PRODUCT: usize = 2;

/// Largest number of unknowns of the stack least squares [`qr_pivoted::pivoted_lstsq`] and of
/// the Jacobi kernels on RADP's rank block and the definiteness checks (RADP with n ≤ 4 states
/// and one input: 10 + 4 unknowns); faer's column-pivoted QR and SVD beyond. The stack kernel is
/// 5× faster than faer's at the cut-off (`adp/cutoffs/lstsq`: 3.3 against 17.4 µs at 16
/// unknowns), which is its buffers' size.
pub(crate) const MAX_COLS: usize = 16;

/// Largest number of columns of [`qr_pivoted::pivoted_qr_solve`] (its stack buffers): care's
/// subspace solve has n ≤ `MAX_SMALL` columns.
pub(crate) const MAX_QR_COLS: usize = MAX_SMALL;

/// Widest data matrix whose R factor RADP takes from the unblocked [`householder::householder_r`]
/// (n ≤ 3 states with one input: 6 + 6 + 3 = 15 columns; n = 4 gives 24); faer's blocked QR
/// beyond. At 200 rows the unblocked factor is 4-9× faster up to the cut-off
/// (`adp/cutoffs/r_factor`: 1.6 against 15 µs at 6 columns, 22 against 88 µs at 24); beyond,
/// faer's blocking pays as the matrix widens (RADP with n ≥ 5 states).
pub(crate) const MAX_UNBLOCKED_QR_COLS: usize = 24;

pub(crate) use evd::eigenvalues_of;
pub(crate) use householder::householder_r;
pub(crate) use jacobi::{singular_values, symmetric_eigenvalues};
pub(crate) use lu::inverse_into;
pub(crate) use matmul::square_product;
pub(crate) use qr_pivoted::{pivoted_lstsq, pivoted_lstsq_multi, pivoted_qr_solve};
pub(crate) use vector::{col_major, dot, norm, symmetrize_in_place};
