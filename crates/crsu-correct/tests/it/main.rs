//! Integration tests of `crsu-correct`, one binary: Monte-Carlo accuracy against the
//! theoretical standard errors, degenerate inputs, and property tests.

mod common;
mod degenerate;
mod monte_carlo;
mod properties;
