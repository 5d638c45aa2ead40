//! sp-decompose
