//! adp
