//! Cramér–Rao bounds: the physical limit every method is measured against.
//!
//! (Filled in by the bounds work of issue 2; see the crate README.)
