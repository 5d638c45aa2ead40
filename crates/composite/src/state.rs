//! The shared views of composite: a one-link state as [`ArmState`], and the one conversion
//! between nalgebra (the model side) and faer (the solver side). A module of its own, below
//! every other, so that the modules that use them need not import each other.

use flex_model::ArmState;

/// The view of a one-link state inside composite (the simulator's and the projections' states,
/// of even length ≥ 2 by construction).
///
/// # Panics
/// If `x` has an odd length or fewer than 2 entries (internal invariant).
#[track_caller]
pub(crate) fn one_link(x: &[f64]) -> ArmState<'_> {
    match ArmState::one_link_of(x) {
        Ok(v) => v,
        Err(e) => panic!("internal invariant: {e}"),
    }
}

/// The mutable view of a one-link state inside composite (see [`one_link`]).
///
/// # Panics
/// If `x` has an odd length or fewer than 2 entries (internal invariant).
#[track_caller]
pub(crate) fn one_link_mut(x: &mut [f64]) -> flex_model::ArmStateMut<'_> {
    let modes = (x.len() / 2).saturating_sub(1);
    match flex_model::ArmStateMut::one_link(x, modes) {
        Ok(v) => v,
        Err(e) => panic!("internal invariant: {e}"),
    }
}

/// A nalgebra matrix (the model side: sp-decompose) as a faer matrix (the solver side: adp):
/// the one place where composite converts between them.
pub(crate) fn to_faer(m: &nalgebra::DMatrix<f64>) -> faer::Mat<f64> {
    faer::Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}
