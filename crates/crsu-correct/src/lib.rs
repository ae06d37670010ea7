//! Stage 3 of CV2X-LOCA: the environment-parameter correction by cooperative RSUs
//! (C-RSUs, the paper's §III-D, Eq. 16–21).
//!
//! RSUs sit at known positions and hear each other. RSU i receives beacons from its
//! anchors l at the known distance $d_{il}$ (Eq. 17); comparing the received power with
//! the path-loss model gives RSU i its own path-loss exponent γ̂ᵢ, which the coarse
//! positioning stage then uses for the readings of RSU i instead of one nominal γ.
//!
//! # Brief overview
//! - [`Calibrator`] (settings: [`CalibrationConfig`], [`FitMethod`], [`P0Mode`],
//!   [`ReceiverGain`]) turns a
//!   [`Deployment`](cv2x_rss_model::Deployment) and its [`Beacon`](cv2x_rss_model::Beacon)s into
//!   a [`Calibration`]; [`calibrate`] does it with the defaults.
//! - [`Calibration`] holds one [`RsuCalibration`] per RSU (γ̂ᵢ, its standard errors,
//!   the P0 used, the anchors and beacons used or trimmed, [`CalibrationFlags`]),
//!   [`BeaconCounts`] accounting for every input beacon, and
//!   [`Calibration::apply`], which sets the per-RSU models on a deployment.
//!
//! # Example
//! ```
//! use cv2x_crsu_correct::{calibrate, CalibrationFlags};
//! use cv2x_rss_model::{Beacon, Deployment, EstimateFlags, LogDistance, Position, Rsu, RsuId};
//!
//! // Four RSUs on the corners of a 60 m × 16 m block; nominal γ = 2.5.
//! let nominal = LogDistance::new(-40.0, 2.5, LogDistance::D0_M, 2.0)?;
//! let rsus = [(0, 0.0, 0.0), (1, 60.0, 0.0), (2, 0.0, 16.0), (3, 60.0, 16.0)]
//!     .map(|(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) });
//! let mut deployment = Deployment::new(rsus, nominal)?;
//!
//! // RSU 0 sits in a more obstructed spot (γ = 3.4) and hears the three others;
//! // noise-free beacons here, so γ̂ is exact.
//! let truth = nominal.with_exponent(3.4)?;
//! let beacons: Vec<Beacon> = (1..4)
//!     .map(|l| {
//!         let d = nalgebra::distance(&deployment.rsu(RsuId::from(0)).unwrap().position,
//!                                    &deployment.rsu(RsuId::from(l)).unwrap().position);
//!         Beacon { receiver: RsuId::from(0), sender: RsuId::from(l), time_s: 0.0, rssi_dbm: truth.mean_rssi_dbm(d) }
//!     })
//!     .collect();
//!
//! let calibration = calibrate(&deployment, &beacons);
//! let rsu0 = calibration.get(RsuId::from(0)).unwrap();
//! assert!((rsu0.gamma - 3.4).abs() < 1e-9);
//! assert_eq!(rsu0.anchors_used(), 3);
//!
//! // RSUs 1–3 heard nothing: they keep the nominal γ and are flagged.
//! assert!(calibration.get(RsuId::from(1)).unwrap().flags.contains(CalibrationFlags::NOMINAL_GAMMA));
//! assert_eq!(calibration.estimate_flags([RsuId::from(0), RsuId::from(1)]), EstimateFlags::NOMINAL_GAMMA);
//!
//! assert_eq!(calibration.apply(&mut deployment)?, 1);
//! assert!((deployment.path_loss(RsuId::from(0)).exponent() - 3.4).abs() < 1e-9);
//! assert_eq!(deployment.path_loss(RsuId::from(1)), &nominal);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The estimator, and why it is not Eq. 21 by default
//! With $x = 10\log_{10}(d/d_0)$ and $y = P_0 - P$, Eq. 1 for a beacon reads
//! $y = \gamma x - m$, $m \sim \mathcal N(0, \sigma^2)$. The paper divides (Eq. 20,
//! $\hat\gamma_{il} = y_{il}/x_{il}$) and averages over the L anchors (Eq. 21). Since an
//! RSU hears each anchor many times, the time average of each anchor's RSSI goes into
//! Eq. 20 ([`FitMethod::PaperAverage`]). This is unbiased (x is known, y linear in m),
//! with variance
//! $$\mathrm{Var}\,\hat\gamma_{\mathrm{Eq.21}} = \frac{\sigma^2}{L^2}\sum_l \frac{1}{n_l x_l^2}$$
//! for $n_l$ beacons of anchor l. The default [`FitMethod::LeastSquares`] fits the line
//! through the origin, $\hat\gamma = \sum_k x_k y_k / \sum_k x_k^2$ over all beacons:
//! with P0 known and iid Gaussian shadowing it is the maximum-likelihood estimator and,
//! by Gauss–Markov, the best linear unbiased one, with
//! $$\mathrm{Var}\,\hat\gamma_{\mathrm{LS}} = \frac{\sigma^2}{\sum_k x_k^2}
//!   = \left(\frac{\sigma}{10\sqrt{\sum_k \log_{10}^2(d_k/d_0)}}\right)^2 .$$
//! By the Cauchy–Schwarz inequality the first is never smaller; they agree when all
//! anchors are equidistant and equally heard. The plain mean gives a near anchor (small
//! x, so a large noise/x) the same weight as a far one and lets one anchor heard once
//! count as much as one heard a thousand times; least squares weights each beacon by
//! the information it carries, $x_k^2$.
//!
//! **How close, as a function of the number of beacons.** For anchors at 16, 60, 62
//! and 120 m (the neighbours of an RSU in the paper's Table II layout: 60 m spacing,
//! RSUs across a 14 m road), σ = 2 dB and n beacons from each anchor, the standard
//! error is
//!
//! | n per anchor | LS (default) | Eq. 21 | LS, P0 fitted jointly |
//! |---:|---:|---:|---:|
//! | 1 | 0.057 | 0.062 | 0.31 |
//! | 10 | 0.018 | 0.020 | 0.10 |
//! | 100 | 0.0057 | 0.0062 | 0.031 |
//! | 1000 | 0.0018 | 0.0020 | 0.010 |
//!
//! i.e. $0.057/\sqrt n$: a single round of beacons already pins γ to about ±0.06
//! (1σ). The tests check this formula against the Monte-Carlo spread of γ̂ and
//! against the reported standard error. Under iid shadowing, that is. Remark 5 says
//! the beacon noise is small because links between fixed RSUs are static; the other
//! face of the same fact is that the shadowing of a fixed link does **not** average
//! out over time. If it is static, the information is in the number of anchors, not of
//! beacons, which is what [`RsuCalibration::link_std_error`] measures (next section).
//!
//! # P0: given or fitted
//! [`P0Mode::Given`] (the default) takes each beacon's P0 from its **sender**'s model
//! in the deployment (the nominal P0, or a per-RSU known P0 set on the deployment):
//! the power at d0 belongs to the transmitter. [`P0Mode::FitJointly`] fits
//! $P = P_0 - \gamma x$ by ordinary least squares per receiving RSU, when the anchor
//! distances vary enough: at least two distinct distances **and** a beacon-weighted
//! standard deviation of $\log_{10}(d/d_0)$ of at least
//! [`CalibrationConfig::min_log_spread`] (default 0.1 decade), checked before and after
//! trimming. The reason for the threshold: the standard error of the joint γ̂ is
//! $\sigma/(10\,\mathrm{sd}(\log_{10} d)\sqrt K)$, which blows up as the spread goes to
//! zero. Otherwise the RSU uses the given P0, flagged
//! [`CalibrationFlags::P0_FIT_FALLBACK`]. [`Calibration::apply`] sets the fitted P0
//! together with γ̂ (they were estimated together).
//!
//! # Receiver gain (issue 12): when it is identifiable
//! Real receivers differ in gain (about 27 dB across the POWDER testbed's). The beacon
//! model with a gain $G_i$ per receiving RSU i and a power $P_l$ per sender l is
//! $$P_{il,k} = P_l + G_i - 10\gamma_i\log_{10}(d_{il}/d_0) + m_k .$$
//! [`ReceiverGain::Fit`] (opt-in; default [`ReceiverGain::Zero`]) fits $(\gamma_i, G_i)$
//! per receiver by least squares of $y = P_l - P = \gamma_i x - G_i$, the senders'
//! $P_l$ given by the deployment (their models' P0), with the trimming and anchor test
//! above. Results: [`RsuCalibration::receiver_gain_db`] and its standard error
//! $\sigma\sqrt{1/K + \bar x^2/\sum (x - \bar x)^2}$, flag
//! [`CalibrationFlags::RECEIVER_GAIN_FITTED`].
//!
//! What the beacon graph identifies:
//! - **per receiver, the slope against the intercept**: $G_i$ and $\gamma_i$ are separable
//!   only when receiver i's anchors lie at different distances — the spread condition
//!   of [`P0Mode::FitJointly`] (at least two distinct distances and a sd of
//!   $\log_{10}(d/d_0)$ of at least [`CalibrationConfig::min_log_spread`]). An RSU whose
//!   anchors are equidistant measures only $\gamma_i x - G_i$ at one x: it is fitted with
//!   G = 0 and flagged [`CalibrationFlags::RECEIVER_GAIN_FALLBACK`]. A receiver with no
//!   beacons (an RSU that only sends) has no gain estimate at all.
//! - **the gauge**: a beacon sees only the sum $P_l + G_i$. Adding c to every $G_i$ and
//!   subtracting c from every $P_l$ leaves every beacon unchanged (one such freedom per
//!   connected component of the bipartite sender→receiver graph). Fixing the senders'
//!   P0 fixes the gauge, so the gains are absolute *relative to the given P0*: a common
//!   error δ of the given powers moves every $\hat G_i$ by −δ and leaves the
//!   differences $\hat G_i - \hat G_l$ and the exponents unchanged (a property test
//!   checks it). Errors of the given P0 that differ between senders are no gauge:
//!   they enter both $\hat G_i$ and $\hat\gamma_i$ of every receiver that hears the
//!   sender, through the regression (an anchor far from the receiver's mean x moves
//!   $\hat\gamma_i$ most).
//! - **what localization needs**: a vehicle's reading at RSU i carries $G_i$ plus the
//!   vehicle's own transmit offset, which is common to all its readings and which the
//!   trackers estimate. So only the differences $G_i - G_l$ matter for a fix, and those
//!   are what the beacons identify whatever the gauge.
//!
//! [`Calibration::apply`] does not change a model for a fitted gain: where a gain
//! enters (the RSU's received readings, not its transmissions) is the caller's
//! decision; [`Calibration::receiver_gain_db`] gives it per RSU. The gain fit needs
//! [`FitMethod::LeastSquares`] and [`P0Mode::Given`]: a jointly fitted P0 is the same
//! intercept ($P_0 + G_i$), and Eq. 20–21 have no intercept.
//!
//! # Robustness rules (the paper's method has none; users' data needs them)
//! In the order they are applied to each beacon:
//! 1. a beacon naming an RSU missing from the deployment is **counted and skipped**
//!    ([`BeaconCounts::unknown_rsu`], ids in [`Calibration::unknown_rsus`]) — not an
//!    error, so one stale id in a log does not stop a deployment's calibration;
//! 2. a beacon from an RSU to itself is counted and skipped;
//! 3. a non-finite RSSI is counted and skipped;
//! 4. an anchor closer than [`CalibrationConfig::min_distance_m`] (default 5 m), or at
//!    most d0, is skipped: x → 0 there (Eq. 20 divides by it) and the far-field model
//!    does not hold; coincident RSUs (d = 0) land here, never in a division;
//! 5. **an anchor off as a block is rejected** (forged beacons, see the next section)
//!    with all its beacons, flagged [`CalibrationFlags::ANCHOR_REJECTED`] and
//!    [`AnchorUse::rejected`]; its beacons count as trimmed;
//! 6. outliers are trimmed per RSU that has at least
//!    [`CalibrationConfig::trim_min_beacons`] (10) usable beacons: from a robust line
//!    (least absolute deviations through the origin — the x-weighted median of
//!    $y_k/x_k$ — or, for a joint fit, Theil–Sen through the anchors' median RSSI), a
//!    beacon is trimmed if its residual lies more than `trim_k` (3.5) robust standard
//!    deviations from the median residual, the robust standard deviation being
//!    1.4826·MAD of all the RSU's residuals, floored at 1 dB; the final fit uses the
//!    kept beacons. This is one hard-rejection reweighting step (Rousseeuw & Leroy's
//!    reweighted least squares): the robust start has a 50 % breakdown point, so
//!    outliers cannot mask each other, and, unlike "fit, trim, refit" iterated, it
//!    cannot cycle. With trimming off (`trim_k: None`) it is plain least squares;
//! 7. a γ̂ outside `[gamma_min, gamma_max]` = [1.5, 8] is clamped, flagged
//!    [`CalibrationFlags::CLAMPED`], the raw value kept in
//!    [`RsuCalibration::unclamped_gamma`];
//! 8. an RSU with no usable anchor (or fewer than `min_beacons`/`min_anchors`) keeps
//!    its deployment γ, flagged [`CalibrationFlags::NOMINAL_GAMMA`] — the pipeline maps
//!    this to [`EstimateFlags::NOMINAL_GAMMA`](cv2x_rss_model::EstimateFlags::NOMINAL_GAMMA)
//!    with [`Calibration::estimate_flags`].
//!
//! # Forged beacons: the anchor consistency test, and what it tolerates
//! A forger who sends beacons *as* RSU l with a shifted RSSI (issue 15) hits every
//! receiver that hears l. Within one receiver, the forged beacons are all of one
//! anchor: a **block** of up to 1/L of its beacons with a common offset. The
//! beacon-level MAD trim of rule 6 does not see a block: it is a quarter of the data of
//! a 4-anchor receiver, so it pulls both the robust start and the MAD scale, and a
//! +10 dB forgery of all of l's beacons moved γ̂ by 0.13 (5 %) in the simulator. Rule 5
//! tests anchors, not beacons ([`CalibrationConfig::anchor_k`]):
//! - the anchor-level start is the least-absolute-deviation line over the anchors'
//!   **median** y (the $x_l$-weighted median of the ratios $\tilde y_l/x_l$), or
//!   Theil–Sen through the anchors' median RSSI for a joint fit;
//! - anchor l's offset $o_l$ is the median residual of its beacons from that line, its
//!   noise the within-anchor robust scale $s$ (1.4826·MAD of the residuals about each
//!   anchor's own median — a block offset does not inflate it — floored at
//!   `trim_floor_db`): $\mathrm{sd}(o_l) \approx 1.2533\,s/\sqrt{n_l}$;
//! - l is rejected when $|o_l| > k\sqrt{(1.2533\,s)^2/n_l + \tau^2}$, k = 3.5, τ =
//!   [`CalibrationConfig::anchor_floor_db`] = 2 dB, the block offset a genuine link may
//!   carry (static shadowing). With many beacons the threshold is about kτ = 7 dB.
//!
//! Then rule 6 runs on the kept anchors. When no anchor is rejected the answer is
//! bit-identical to the fit without the test (a unit test checks it), so clean data give
//! the answers they gave before.
//!
//! **Breakdown.** Per receiver, with $L$ anchors of at least 5 beacons each:
//! - **whole anchors**: fewer than half of the anchors' x-weight may be forged (the
//!   weighted median's breakdown): 1 of 3 or 4 anchors, 2 of 5 (for a joint fit, the
//!   29 % of Theil–Sen: 1 of 4, the test needs 4 anchors). A rejection that would leave
//!   no majority is refused: then the data contradict the model, not one forger. With 2
//!   anchors nothing can be told;
//! - **within an anchor**: a forged fraction below ½ leaves the anchor's median short
//!   of the threshold, the anchor is kept, and the beacon trim of rule 6 removes most
//!   forged beacons (at +10 dB, γ̂'s error stays within 2× the fault-free error up to
//!   30 %); above about ½ the median moves past the threshold and the anchor is
//!   rejected;
//! - **the shift**: an offset below about kτ ≈ 7 dB is *not* rejected. It is
//!   tolerated, not detected: a fully forged anchor at +6 dB moves γ̂ by about 0.09.
//!
//! Measured in the simulator (`cargo run --release -p cv2x-integrity --example
//! crsu_breakdown -- --runs 20`, environment (i), RSU 5's beacons forged by +10 dB,
//! mean |γ̂ − γ| at its hearers; fault-free 0.005):
//!
//! | forged fraction | 0.3 | 0.5 | 0.7 | 0.9 | 1.0 |
//! |---|---:|---:|---:|---:|---:|
//! | beacon trim only (`anchor_k: None`) | 0.009 | 0.021 | 0.050 | 0.097 | 0.125 |
//! | default (anchor test) | 0.009 | 0.017 | 0.006 | 0.006 | 0.006 |
//!
//! Why not a redescending M-estimator or least trimmed squares over the beacons: both
//! weigh beacons, and a forged block of a quarter of them is within their breakdown only
//! in count, not in leverage: the block is coherent, so it shifts the fit it is part of
//! and keeps most of its weight. The anchor is the unit the forger controls, so the
//! test is over anchors.
//!
//! # Standard errors
//! [`RsuCalibration::std_error`] is the classical one: $\hat s$ times the method's
//! standard error per unit σ (the formulas above; $1/\sqrt{\sum (x-\bar x)^2}$ for the
//! joint fit), with $\hat s^2 = \mathrm{RSS}/(K - p)$ from the residuals of the final,
//! trimmed fit (K kept beacons, p = 1 or 2 parameters). Without residual degrees of
//! freedom (one beacon; two for a joint fit) σ̂ is the deployment's σ, flagged
//! [`CalibrationFlags::NOMINAL_SIGMA_SE`]. [`RsuCalibration::link_std_error`] clusters
//! by anchor link: for least squares the CR1 sandwich estimator
//! $\frac{G}{G-1}\sum_l \big(\sum_{k\in l} x_k r_k\big)^2 / \big(\sum_k x_k^2\big)^2$
//! (G anchors; the design (1, x) and the factor $\frac{G}{G-1}\frac{K-1}{K-2}$ for the
//! joint fit), for Eq. 21 the standard error of a mean of the L per-anchor ratios. It
//! stays honest when each link has its own static shadowing, at the price of being
//! noisy with few anchors (it needs at least 2, or 3 for the joint fit).
//!
//! # Which γ a beacon measures
//! A beacon from l to i is attributed to the receiver i, as in the paper (γ̂ᵢ from "the
//! received signal power measured by" RSU i). Beacons where i is the sender are not
//! used for γ̂ᵢ. Timestamps are not used either; filter the beacons of a detection
//! period beforehand.
//!
//! # Reference
//! The paper's §III-D: Eq. 17 (anchor distances), Eq. 19–20 (inversion and per-pair
//! exponent), Eq. 21 (average over anchors), Remark 5 (the assumptions). Trimming rule:
//! B. Iglewicz and D. Hoaglin, *How to Detect and Handle Outliers*, ASQC 1993.
//! Cluster-robust variance: A. C. Cameron and D. L. Miller, "A practitioner's guide to
//! cluster-robust inference", J. Human Resources 50(2), 2015.

mod calibration;
mod config;
mod error;
mod fit;
mod stats;

pub use calibration::{AnchorUse, BeaconCounts, Calibration, CalibrationFlags, Calibrator, RsuCalibration, calibrate};
pub use config::{CalibrationConfig, FitMethod, P0Mode, ReceiverGain};
pub use error::{Error, Result};

/// The README's example, compiled and run as a doctest.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
