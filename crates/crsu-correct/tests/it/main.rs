//! Integration tests of `crsu-correct`, one binary: Monte-Carlo accuracy against the
//! theoretical standard errors, degenerate inputs, the receiver gain, and property tests.

mod common;
mod degenerate;
mod gain;
mod monte_carlo;
mod properties;
