//! Integration tests of `ukf-track`, in one binary (ripgrep/nalgebra style) so that the
//! crate's `cargo test` links only once.

mod authors;
mod common;
mod consistency;
mod equivalence;
mod gaps;
mod gate;
mod predict;
mod robustness;
mod tracker;
