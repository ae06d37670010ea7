//! Coarse positioning for CV2X-LOCA (stage 2, §III-C): the convex relaxation of the
//! RSS maximum-likelihood position, solved by a dedicated solver (default; for ℓ∞ an
//! exact active-set method, a dense interior-point method behind it) or by
//! [Clarabel](https://clarabel.org).
//!
//! For one snapshot of N ≥ 3 readings (RSU position φᵢ, RSSI Pᵢ, path-loss model with
//! its own γᵢ) the estimator solves the relaxation of Eq. 14/15,
//!
//! $$\min_{\theta,X,\mu} f(\mu)\ \text{ s.t. }\ s_i \le \beta_i^2\mu_i,\
//!   \begin{bmatrix}s_i & \beta_i\\ \beta_i & \mu_i\end{bmatrix} \succeq 0,\
//!   \begin{bmatrix}X & \theta\\ \theta^T & 1\end{bmatrix} \succeq 0,\qquad
//!   s_i = \operatorname{tr}X - 2\phi_i^T\theta + \|\phi_i\|^2,$$
//!
//! and reports the position θ̂ with the solver's diagnostics.
//!
//! # Brief overview
//! - [`SdpEstimator`] — the estimator; [`SdpEstimator::solve`] returns an [`SdpFix`],
//!   and it implements [`cv2x_rss_model::PositionEstimator`] (position and flags only).
//! - [`SdpConfig`] — validated configuration: the [`Penalty`] f (ℓ∞ by default, the
//!   paper's derivation; ℓ2, what the authors' released code minimizes and SDP-ML-KF
//!   uses; ℓ1), the [`Formulation`], the solver tolerance and iteration cap, solver reuse
//!   and the method name.
//! - [`SdpFix`] — θ̂ with the status ([`SolverStatus`]), iterations, f(μ̂) (Remark 4's
//!   lower bound of Eq. 9), the Eq. 9 objective at θ̂ (an upper bound), the relaxation
//!   gap tr(X̂) − ‖θ̂‖² and μ̂.
//! - [`Error`] — one enum: bad input (fewer than 3 readings, non-finite values, a
//!   squared range that over- or underflows), bad configuration, or a solve that did not
//!   reach `Solved`/`AlmostSolved` ([`Error::NotSolved`]: the caller picks the fallback).
//!
//! # What is fed to the solver: β², the squared range
//! Eq. 14 compares $s_i \approx \|\theta-\phi_i\|^2$, a **squared** distance, with
//! $\beta_i^2\mu_i$, so βᵢ² must be the squared-range estimate of Eq. 8,
//! $\beta_i^2 = d_0^2\,10^{(P_0 - P_i)/(5\gamma_i)}$ ([`cv2x_rss_model::Observation::squared_range_m2`];
//! the exponent has 5γ, not 10γ). The authors' released MATLAB code feeds
//! $10^{(|P|-P_0)/(10A)}$ instead, which is the range d, not d²: with it the constraints
//! ask for ‖θ − φᵢ‖² ≈ dᵢ, a different and dimensionally inconsistent program. This
//! crate follows the paper's equation. (Eq. 8 prints $P - P_0$ in the exponent because
//! the paper's Eq. 1 has the sign of the path-loss term flipped; with the workspace's
//! convention $P = P_0 - 10\gamma\log_{10}(d/d_0)$ it is $P_0 - P$.)
//!
//! # Formulations and solvers
//! The relaxation is solved in its exact second-order-cone form: each 2×2 LMI is a
//! rotated second-order cone, and since X enters only through tr(X) the 3×3 LMI is the
//! rotated cone τ ≥ ‖θ‖² with τ = tr(X) (for a given θ, tr(X) under X ⪰ θθᵀ ranges over
//! exactly [‖θ‖², ∞)). For ℓ∞ the N rotated cones further merge into one (see the
//! `socp` module), so the ℓ∞ program has 5 variables and three cone blocks whatever N.
//! - [`Formulation::Dedicated`] (default): that program solved by this crate's own
//!   solvers. ℓ∞ snapshots of up to 16 readings are solved **exactly, without
//!   iterations**, on stack arrays: a cutting-plane method over the readings finds the
//!   at most four active constraints, each candidate optimum comes in closed form (a
//!   vertex of four rows, three rows or two rows on the paraboloid τ = ‖θ‖², a flat
//!   optimum of collinear RSUs) and is accepted only once the KKT conditions certify
//!   it (`active_set`, `zero_gap`); the tie-break program is solved the same way.
//!   ℓ2 snapshots (and their tie-break programs) likewise, by an active-set Newton
//!   method in (θ, τ) accepted only with a KKT certificate (`l2`).
//!   Otherwise, and for ℓ1, a small dense primal–dual interior-point method
//!   (Nesterov–Todd scaling, Mehrotra predictor–corrector, normal equations of size 5
//!   for ℓ∞; fixed-shape stack arrays for ℓ∞, a per-thread workspace for ℓ1 and the
//!   ℓ2 fallbacks, no allocation after the first fix of a shape). If that solver
//!   stops without a fix, the program is solved by Clarabel instead (the fallback;
//!   [`SdpFix::formulation`] then says `SecondOrderCone`).
//! - [`Formulation::SecondOrderCone`]: the same program, entry for entry, solved by
//!   Clarabel (the cross-check reference; `tests/crosscheck.rs`).
//! - [`Formulation::PsdCone`]: the literal SDP with Clarabel's PSD cone, behind the
//!   `psd-cone` cargo feature (BLAS/LAPACK: `apt-get install -y libopenblas-dev
//!   libgfortran-12-dev pkg-config`); a test checks it agrees.
//!
//! # The tie-break
//! The optimum of Eq. 14 is not always unique: when the readings that set the optimal
//! value come from RSUs on one line (three RSUs on one side of a road), the optimal set
//! is a segment across the line, metres long, and each solver stops at its own point of
//! it. [`TieBreak::MaxGap`] (default) reports the point of the optimal set with the
//! largest relaxation gap tr X − ‖θ‖², a unique point (the gap is strictly concave in
//! θ) found by a second small program that both solvers solve. The second program is
//! skipped when the first solution shows the optimal set to be a single point (a gap of
//! zero, or for ℓ∞ a certificate from the constraints active at it: `unique` module).
//!
//! # Numerics
//! - **Normalization.** Coordinates are centred on the RSUs' centroid c and divided by
//!   $L = \sqrt{\tfrac1N\sum_i(\|\phi_i - c\|^2 + \beta_i^2)}$ before solving, and mapped
//!   back after; the ratios μ and f(μ) are dimensionless and unchanged. Without this,
//!   UTM coordinates (‖φ‖² ≈ 10¹³ m²) drown the ranges and Clarabel reports feasible
//!   problems as infeasible.
//! - **Tolerance.** [`SdpConfig::tolerance`] (default 1e-8, Clarabel's) sets the gap and
//!   feasibility tolerances. Noise-free ℓ∞ fixes are within about 10 µm of the truth at
//!   the default and 0.1 µm at 1e-10 (ℓ1 and ℓ2 about ten times less precise). With noisy readings the optimum can be flat along a
//!   curved cone boundary, so two solutions within the tolerance ε of the optimal value
//!   can lie up to ~√ε·L apart (millimetres at the default): compare fixes by their
//!   value f(μ̂), which agrees to ~ε.
//! - **Status.** `Solved` is a fix; `AlmostSolved` is a fix flagged
//!   [`cv2x_rss_model::EstimateFlags::ALMOST_SOLVED`]; anything else is [`Error::NotSolved`].
//!   A fix never carries a NaN.
//! - **Collinear RSUs.** The position across the RSUs' line is then not determined; the
//!   relaxation returns the point on the line and a relaxation gap equal to the squared
//!   distance to the line, which is how the caller can tell.
//! - **ℓ∞ and heterogeneous γ.** With one γ, ℓ∞ on the ratio residuals (Eq. 7) is
//!   equivalent to the Chebyshev fit of the dB residuals (Eq. 6, Appendix A). With
//!   per-reading γᵢ the ratio of reading i is the dB residual divided by 5γᵢ, so Eq. 9
//!   weighs readings by 1/γᵢ; the bound still holds for Eq. 9 as stated.
//!
//! # Speed and threads
//! Each thread keeps one Clarabel solver per problem shape (formulation, penalty, N,
//! tolerance, iteration cap) and overwrites its data in place (`update_A`, `update_b`),
//! skipping the set-up of a fresh solver. Clarabel's data equilibration, the only state
//! a reused solver would carry from earlier problems, is disabled (the normalization
//! above does its job), so a fix is bit-for-bit the same whatever the thread solved
//! before, in any thread; a test checks it. Timings: `docs/performance.md`.
//!
//! # Example
//! ```
//! use cv2x_rss_model::{Deployment, LogDistance, MethodId, PositionEstimator, Position, Reading, Rsu, RsuId, Snapshot};
//! use cv2x_sdp_coarse::{Penalty, SdpConfig, SdpEstimator};
//!
//! // Three RSUs beside a road; the vehicle at (20, 5) hears them at their mean power.
//! let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
//! let rsus = [(0, 0.0, -1.0), (1, 60.0, -1.0), (2, 30.0, 15.0)]
//!     .map(|(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) });
//! let deployment = Deployment::new(rsus, model)?;
//! let vehicle = Position::new(20.0, 5.0);
//! let readings = deployment
//!     .rsus()
//!     .map(|r| Reading { rsu: r.id, rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&vehicle, &r.position)) })
//!     .collect();
//! let snapshot = Snapshot { vehicle: "00:16:EA:AE:3C:30".parse()?, time_s: 0.0, readings };
//! let epoch = deployment.resolve(&snapshot)?;
//!
//! let sdp = SdpEstimator::new(SdpConfig::default())?;
//! let fix = sdp.solve(&epoch)?;
//! assert!(nalgebra::distance(&fix.position, &vehicle) < 1e-4);
//! // Exact ranges: every ratio residual is 1, and the relaxation is tight.
//! assert!((fix.lower_bound - 1.0).abs() < 1e-6);
//! assert!(fix.relaxation_gap_m2.abs() < 1e-3);
//!
//! // The same estimator through the common trait, with the ℓ2 penalty.
//! let l2 = SdpEstimator::new(SdpConfig { method: MethodId::SdpMl, ..SdpConfig::with_penalty(Penalty::L2) })?;
//! let estimate = l2.estimate(&epoch)?;
//! assert_eq!(estimate.method, MethodId::SdpMl);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod active_set;
mod config;
mod conic;
mod dedicated;
mod error;
mod estimator;
mod instance;
mod ipm;
mod l2;
mod linf;
#[cfg(feature = "psd-cone")]
mod psd;
mod socp;
mod unique;
mod zero_gap;

pub use clarabel::solver::SolverStatus;
pub use config::{Formulation, Penalty, SdpConfig, TieBreak};
/// The input types a fix takes, re-exported so that a crate depending on this one alone
/// can compute a fix.
pub use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
pub use error::{Error, Result};
pub use estimator::{SdpEstimator, SdpFix};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
