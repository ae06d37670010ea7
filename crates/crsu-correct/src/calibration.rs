//! The calibrator, its per-RSU result, and applying the result to a deployment.

use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::fmt;

use cv2x_rss_model::{Beacon, Deployment, EstimateFlags, LogDistance, RsuId};

use crate::config::{CalibrationConfig, ReceiverGain};
use crate::error::{Error, Result};
use crate::fit::{self, Kind, Outcome, Sample};

bitflags::bitflags! {
    /// How one RSU's entry of a [`Calibration`] was obtained. Empty means "γ̂ estimated
    /// from its anchors with the requested method, within the physical range".
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct CalibrationFlags: u32 {
        /// No usable anchor (or fewer beacons/anchors than configured): the entry holds
        /// the deployment's γ and P0 for this RSU, [`Calibration::apply`] leaves it
        /// alone, and a fix using it should carry [`EstimateFlags::NOMINAL_GAMMA`].
        const NOMINAL_GAMMA = 1 << 0;
        /// The estimate fell outside `[gamma_min, gamma_max]` and was clamped; the raw
        /// value is in [`RsuCalibration::unclamped_gamma`].
        const CLAMPED = 1 << 1;
        /// P0 was fitted jointly with γ ([`P0Mode::FitJointly`](crate::P0Mode::FitJointly)).
        const P0_FITTED = 1 << 2;
        /// A joint P0 fit was requested but the anchor distances did not vary enough
        /// (before or after trimming): the given P0 was used.
        const P0_FIT_FALLBACK = 1 << 3;
        /// Too few beacons for residual degrees of freedom: the standard error uses the
        /// deployment's σ for this RSU instead of the fit's residuals.
        const NOMINAL_SIGMA_SE = 1 << 4;
        /// The anchor consistency test rejected at least one anchor as a block outlier
        /// (forged beacons, a wrong anchor position or power): see
        /// [`AnchorUse::rejected`] and [`CalibrationConfig::anchor_k`].
        const ANCHOR_REJECTED = 1 << 5;
        /// The receiver gain G was fitted ([`ReceiverGain::Fit`](crate::ReceiverGain::Fit)):
        /// [`RsuCalibration::receiver_gain_db`].
        const RECEIVER_GAIN_FITTED = 1 << 6;
        /// A receiver-gain fit was requested but the anchor distances did not vary enough
        /// to separate G from γ (before or after trimming): fitted with G = 0.
        const RECEIVER_GAIN_FALLBACK = 1 << 7;
    }
}

impl CalibrationFlags {
    /// The flags as `|`-separated lower-case names (`"clamped|p0_fitted"`), empty for
    /// none — the same form as [`EstimateFlags::names`].
    pub fn names(&self) -> String {
        self.iter_names().map(|(n, _)| n.to_ascii_lowercase()).collect::<Vec<_>>().join("|")
    }
}

impl serde::Serialize for CalibrationFlags {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.names())
    }
}

/// The beacons one anchor contributed to an RSU's estimate.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AnchorUse {
    /// The anchor (sending RSU).
    pub rsu: RsuId,
    /// Its distance from the receiver (m), from the deployment's positions (Eq. 17).
    pub distance_m: f64,
    /// Its beacons used in the final fit.
    pub beacons_used: usize,
    /// Its beacons trimmed as outliers.
    pub beacons_trimmed: usize,
    /// The mean RSSI of its used beacons (dBm); `None` if all were trimmed.
    pub mean_rssi_dbm: Option<f64>,
    /// Whether the anchor consistency test rejected the anchor as a whole (its
    /// beacons are then all counted in `beacons_trimmed`).
    pub rejected: bool,
}

/// The calibration of one RSU (the paper's γ̂ᵢ, Eq. 21).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RsuCalibration {
    /// The receiving RSU.
    pub rsu: RsuId,
    /// The path-loss exponent to use for this RSU: γ̂ᵢ (clamped to the physical range),
    /// or the deployment's γ if flagged [`CalibrationFlags::NOMINAL_GAMMA`].
    pub gamma: f64,
    /// γ̂ᵢ before clamping; `None` for a fallback entry.
    pub unclamped_gamma: Option<f64>,
    /// The standard error of γ̂ᵢ under iid shadowing: σ̂·(SE per unit σ of the method),
    /// σ̂ the residual standard deviation of the final (trimmed) fit, or the
    /// deployment's σ when flagged [`CalibrationFlags::NOMINAL_SIGMA_SE`]. `None` for
    /// a fallback entry.
    pub std_error: Option<f64>,
    /// The link-clustered standard error (see the crate docs): honest when the
    /// shadowing of a fixed RSU-to-RSU link does not average out over time. `None`
    /// with fewer than 2 anchors (3 for a joint fit).
    pub link_std_error: Option<f64>,
    /// The residual standard deviation of the final fit (dB); `None` without residual
    /// degrees of freedom.
    pub residual_sigma_db: Option<f64>,
    /// The P0 the estimate used (dBm): fitted, or the mean given P0 of the used
    /// beacons' senders (the common P0 when they agree), or the deployment's for a
    /// fallback entry.
    pub p0_dbm: f64,
    /// The standard error of a fitted P0 (dBm); `None` when P0 was given.
    pub p0_std_error: Option<f64>,
    /// The fitted receiver gain $G_i$ (dB) of this RSU (issue 12), relative to the
    /// senders' given P0: every beacon it received read $G_i$ above the model. `None`
    /// unless flagged [`CalibrationFlags::RECEIVER_GAIN_FITTED`].
    pub receiver_gain_db: Option<f64>,
    /// The standard error of [`RsuCalibration::receiver_gain_db`] (dB, iid shadowing).
    pub receiver_gain_std_error: Option<f64>,
    /// The anchors with usable beacons, by id.
    pub anchors: Vec<AnchorUse>,
    /// Beacons used in the final fit.
    pub beacons_used: usize,
    /// Beacons trimmed as outliers.
    pub beacons_trimmed: usize,
    /// Beacons skipped because the anchor is closer than the minimum distance
    /// (including coincident RSUs).
    pub beacons_too_close: usize,
    /// Beacons rejected for a non-finite RSSI.
    pub beacons_non_finite: usize,
    /// Usable beacons left unused because the RSU fell back (fewer than `min_beacons`
    /// or `min_anchors`).
    pub beacons_unused: usize,
    /// How the entry was obtained.
    pub flags: CalibrationFlags,
}

impl RsuCalibration {
    /// Whether the entry is the nominal fallback (no usable anchor).
    pub fn is_fallback(&self) -> bool {
        self.flags.contains(CalibrationFlags::NOMINAL_GAMMA)
    }

    /// The number of anchors that contributed at least one used beacon.
    pub fn anchors_used(&self) -> usize {
        self.anchors.iter().filter(|a| a.beacons_used > 0).count()
    }

    /// The flags a position fix using this RSU should carry:
    /// [`EstimateFlags::NOMINAL_GAMMA`] for a fallback entry, else none.
    pub fn estimate_flags(&self) -> EstimateFlags {
        if self.is_fallback() { EstimateFlags::NOMINAL_GAMMA } else { EstimateFlags::empty() }
    }
}

/// Where every input beacon went. `total` equals the sum of the other fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct BeaconCounts {
    /// All beacons given to [`Calibrator::calibrate`].
    pub total: usize,
    /// Used in a final fit.
    pub used: usize,
    /// Trimmed as outliers.
    pub trimmed: usize,
    /// Anchor closer than the minimum distance (coincident RSUs included).
    pub too_close: usize,
    /// Non-finite RSSI.
    pub non_finite_rssi: usize,
    /// Receiver and sender are the same RSU.
    pub self_addressed: usize,
    /// Receiver or sender not in the deployment (listed in [`Calibration::unknown_rsus`]).
    pub unknown_rsu: usize,
    /// Usable, but their receiver fell back to the nominal γ.
    pub unused: usize,
}

/// The per-RSU path-loss exponents of a deployment, estimated from C-RSU beacons.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// One entry per RSU of the deployment, by increasing id.
    pub rsus: Vec<RsuCalibration>,
    /// Where the beacons went.
    pub beacons: BeaconCounts,
    /// RSU ids named by beacons but absent from the deployment.
    pub unknown_rsus: BTreeSet<RsuId>,
    /// The settings used.
    pub config: CalibrationConfig,
}

impl Calibration {
    /// The entry of RSU `id`.
    pub fn get(&self, id: RsuId) -> Option<&RsuCalibration> {
        self.rsus.binary_search_by_key(&id, |e| e.rsu).ok().map(|i| &self.rsus[i])
    }

    /// The exponent to use for RSU `id` (γ̂ᵢ or its nominal fallback).
    pub fn gamma(&self, id: RsuId) -> Option<f64> {
        self.get(id).map(|e| e.gamma)
    }

    /// The fitted receiver gain of RSU `id` (dB; [`ReceiverGain::Fit`]), `None` when
    /// it was not fitted (not requested, not identifiable, or no such RSU).
    pub fn receiver_gain_db(&self, id: RsuId) -> Option<f64> {
        self.get(id).and_then(|e| e.receiver_gain_db)
    }

    /// The RSUs that fell back to the nominal γ.
    pub fn fallback_rsus(&self) -> impl Iterator<Item = RsuId> + '_ {
        self.rsus.iter().filter(|e| e.is_fallback()).map(|e| e.rsu)
    }

    /// The flags a fix using `rsus` should carry: [`EstimateFlags::NOMINAL_GAMMA`] if
    /// any of them fell back or is not in the calibration at all.
    pub fn estimate_flags(&self, rsus: impl IntoIterator<Item = RsuId>) -> EstimateFlags {
        let mut flags = EstimateFlags::empty();
        for id in rsus {
            flags |= self.get(id).map_or(EstimateFlags::NOMINAL_GAMMA, RsuCalibration::estimate_flags);
        }
        flags
    }

    /// Sets each calibrated RSU's path-loss model on `deployment`: its current model
    /// (`deployment.path_loss(id)`) with γ̂ᵢ as exponent, and with the fitted P0 when
    /// P0 was fitted jointly (γ̂ and P0 fitted together belong together). Fallback
    /// RSUs keep whatever model the deployment gives them — the nominal one unless
    /// the caller set another. Returns the number of RSUs set.
    ///
    /// # Errors
    /// [`Error::UnknownRsu`] if `deployment` lacks an RSU with an estimate (checked
    /// before anything is changed); [`Error::Model`] if a model is rejected (not
    /// reachable with values this crate produces).
    pub fn apply(&self, deployment: &mut Deployment) -> Result<usize> {
        let calibrated: Vec<&RsuCalibration> = self.rsus.iter().filter(|e| !e.is_fallback()).collect();
        if let Some(e) = calibrated.iter().find(|e| deployment.rsu(e.rsu).is_none()) {
            return Err(Error::UnknownRsu(e.rsu));
        }
        let models = calibrated
            .iter()
            .map(|e| {
                let base = *deployment.path_loss(e.rsu);
                let p0 = if e.flags.contains(CalibrationFlags::P0_FITTED) { e.p0_dbm } else { base.p0_dbm() };
                Ok((e.rsu, LogDistance::new(p0, e.gamma, base.d0_m(), base.sigma_db())?))
            })
            .collect::<Result<Vec<_>>>()?;
        for (id, model) in &models {
            deployment.set_path_loss(*id, *model)?;
        }
        Ok(models.len())
    }

    /// A copy of `deployment` with the calibration applied (see [`Calibration::apply`]).
    ///
    /// # Errors
    /// As [`Calibration::apply`].
    pub fn applied_to(&self, deployment: &Deployment) -> Result<Deployment> {
        let mut d = deployment.clone();
        self.apply(&mut d)?;
        Ok(d)
    }
}

impl fmt::Display for Calibration {
    /// The per-RSU table printed by `cv2x-loca calibrate`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |v: Option<f64>, prec: usize| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.prec$}"));
        // The receiver-gain columns only when a gain was fitted, so that the default
        // table stays as it was.
        let gains = self.rsus.iter().any(|e| e.receiver_gain_db.is_some());
        let gain_header = if gains { format!(" {:>8} {:>7}", "gain_db", "gain_se") } else { String::new() };
        writeln!(
            f,
            "{:>6} {:>7} {:>7} {:>8} {:>9}{gain_header} {:>7} {:>7} {:>5} {:>7}  flags",
            "rsu", "gamma", "se", "link_se", "p0_dbm", "sigma", "anchors", "used", "trimmed"
        )?;
        for e in &self.rsus {
            let gain = if gains {
                format!(" {:>8} {:>7}", opt(e.receiver_gain_db, 2), opt(e.receiver_gain_std_error, 2))
            } else {
                String::new()
            };
            writeln!(
                f,
                "{:>6} {:>7.3} {:>7} {:>8} {:>9.2}{gain} {:>7} {:>7} {:>5} {:>7}  {}",
                e.rsu,
                e.gamma,
                opt(e.std_error, 3),
                opt(e.link_std_error, 3),
                e.p0_dbm,
                opt(e.residual_sigma_db, 2),
                e.anchors_used(),
                e.beacons_used,
                e.beacons_trimmed,
                e.flags.names()
            )?;
        }
        let b = &self.beacons;
        write!(
            f,
            "beacons: {} total, {} used, {} trimmed, {} too close, {} non-finite RSSI, {} self-addressed, \
             {} unknown RSU, {} unused (fallback)",
            b.total, b.used, b.trimmed, b.too_close, b.non_finite_rssi, b.self_addressed, b.unknown_rsu, b.unused
        )?;
        if !self.unknown_rsus.is_empty() {
            let ids: Vec<String> = self.unknown_rsus.iter().map(ToString::to_string).collect();
            write!(f, "\nunknown RSU ids: {}", ids.join(", "))?;
        }
        Ok(())
    }
}

/// Estimates per-RSU path-loss exponents from C-RSU beacons (Eq. 17–21).
///
/// # Examples
/// ```
/// use cv2x_crsu_correct::{CalibrationConfig, Calibrator, P0Mode};
/// use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Rsu, RsuId};
///
/// // Three RSUs; the true exponent around RSU 0 is 3.2, the nominal one 2.5.
/// let nominal = LogDistance::new(-40.0, 2.5, 1.0, 2.0)?;
/// let rsus = [(0, 0.0, 0.0), (1, 60.0, 0.0), (2, 0.0, 150.0)]
///     .map(|(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) });
/// let deployment = Deployment::new(rsus, nominal)?;
/// let truth = nominal.with_exponent(3.2)?;
/// let beacons: Vec<Beacon> = [(1, 60.0), (2, 150.0)]
///     .map(|(l, d)| Beacon { receiver: RsuId::from(0), sender: RsuId::from(l), time_s: 0.0, rssi_dbm: truth.mean_rssi_dbm(d) })
///     .to_vec();
///
/// let calibration = Calibrator::new(CalibrationConfig::default())?.calibrate(&deployment, &beacons);
/// assert!((calibration.gamma(RsuId::from(0)).unwrap() - 3.2).abs() < 1e-9);
/// assert!(calibration.get(RsuId::from(1)).unwrap().is_fallback()); // RSU 1 heard nothing
///
/// // Jointly fitted P0 (the two distances differ by a factor 2.5, 0.2 decades of spread).
/// let joint = Calibrator::new(CalibrationConfig { p0: P0Mode::FitJointly, ..Default::default() })?;
/// let e = joint.calibrate(&deployment, &beacons).rsus[0].clone();
/// assert!((e.p0_dbm + 40.0).abs() < 1e-9 && (e.gamma - 3.2).abs() < 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// Only [`Calibrator::new`] fails (an invalid configuration).
/// [`Calibrator::calibrate`] never fails: bad beacons are counted in
/// [`BeaconCounts`], RSUs without usable anchors are flagged fallbacks.
///
/// # Units
/// RSSI and P0 in dBm, distances in metres (from the deployment's positions, Eq. 17),
/// γ dimensionless, standard errors in the unit of their estimate.
///
/// # Reference
/// Eq. 17 (anchor distances), Eq. 20 (per-pair γ̂), Eq. 21 (average over anchors),
/// Remark 5; the least-squares and joint-P0 forms are this crate's (see the crate docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibrator {
    config: CalibrationConfig,
}

/// The beacons of one receiver, gathered before fitting.
#[derive(Debug, Default)]
struct Received {
    samples: Vec<Sample>,
    distances: BTreeMap<RsuId, f64>,
    too_close: usize,
    non_finite: usize,
}

impl Calibrator {
    /// A calibrator with validated settings.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter), as [`CalibrationConfig::validate`].
    pub fn new(config: CalibrationConfig) -> Result<Self> {
        config.validate()?;
        Ok(Calibrator { config })
    }

    /// The settings.
    pub fn config(&self) -> &CalibrationConfig {
        &self.config
    }

    /// Calibrates every RSU of `deployment` from `beacons`.
    ///
    /// Beacon order does not matter: each RSU's beacons are sorted (by sender, then
    /// RSSI) before any sum, so any permutation gives a bit-identical result.
    /// Timestamps are not used (the estimate averages over all the beacons given;
    /// select a detection period by filtering beforehand).
    ///
    /// A beacon's P0 (when given) and d0 are those of its sender's model in
    /// `deployment`; the fallback γ of an RSU is its own model's exponent.
    pub fn calibrate(&self, deployment: &Deployment, beacons: &[Beacon]) -> Calibration {
        let config = &self.config;
        let mut counts = BeaconCounts { total: beacons.len(), ..BeaconCounts::default() };
        let mut unknown = BTreeSet::new();
        let mut received: BTreeMap<RsuId, Received> = BTreeMap::new();
        for b in beacons {
            let (Some(rx), Some(tx)) = (deployment.rsu(b.receiver), deployment.rsu(b.sender)) else {
                counts.unknown_rsu += 1;
                for id in [b.receiver, b.sender] {
                    if deployment.rsu(id).is_none() {
                        unknown.insert(id);
                    }
                }
                continue;
            };
            if rx.id == tx.id {
                counts.self_addressed += 1;
                continue;
            }
            let acc = received.entry(rx.id).or_default();
            if !b.rssi_dbm.is_finite() {
                counts.non_finite_rssi += 1;
                acc.non_finite += 1;
                continue;
            }
            let model = deployment.path_loss(tx.id);
            let d = nalgebra::distance(&rx.position, &tx.position);
            if d < config.min_distance_m || d <= model.d0_m() {
                counts.too_close += 1;
                acc.too_close += 1;
                continue;
            }
            acc.distances.insert(tx.id, d);
            acc.samples.push(Sample {
                sender: tx.id,
                x: 10.0 * (d / model.d0_m()).log10(),
                rssi: b.rssi_dbm,
                p0: model.p0_dbm(),
            });
        }
        let rsus = deployment
            .rsus()
            .map(|rsu| {
                let mut acc = received.remove(&rsu.id).unwrap_or_default();
                acc.samples.sort_by(|a, b| a.sender.cmp(&b.sender).then(a.rssi.total_cmp(&b.rssi)));
                let entry = self.calibrate_one(rsu.id, deployment.path_loss(rsu.id), &acc);
                counts.used += entry.beacons_used;
                counts.trimmed += entry.beacons_trimmed;
                counts.unused += entry.beacons_unused;
                entry
            })
            .collect();
        Calibration { rsus, beacons: counts, unknown_rsus: unknown, config: *config }
    }

    fn calibrate_one(&self, rsu: RsuId, own: &LogDistance, acc: &Received) -> RsuCalibration {
        let config = &self.config;
        let samples = &acc.samples;
        let fallback = || RsuCalibration {
            rsu,
            gamma: own.exponent(),
            unclamped_gamma: None,
            std_error: None,
            link_std_error: None,
            residual_sigma_db: None,
            p0_dbm: own.p0_dbm(),
            p0_std_error: None,
            receiver_gain_db: None,
            receiver_gain_std_error: None,
            anchors: anchor_uses(acc, None, &[]),
            beacons_used: 0,
            beacons_trimmed: 0,
            beacons_too_close: acc.too_close,
            beacons_non_finite: acc.non_finite,
            beacons_unused: samples.len(),
            flags: CalibrationFlags::NOMINAL_GAMMA,
        };
        if samples.len() < config.min_beacons || acc.distances.len() < config.min_anchors {
            return fallback();
        }
        let mut flags = CalibrationFlags::empty();
        let requested = Kind::requested(config);
        let mut gain_fitted = false;
        let outcome = if config.receiver_gain == ReceiverGain::Fit {
            // With y = P0(sender) − P the gain model is y = γx − G: the joint fit of
            // P' = P − P0(sender) = G − γx, whose intercept is G. P0 is constant within
            // a sender, so the (sender, RSSI) order of the samples is preserved.
            let shifted: Vec<Sample> = samples.iter().map(|s| Sample { rssi: s.rssi - s.p0, p0: 0.0, ..*s }).collect();
            match fit::fit(Kind::Joint, &shifted, config) {
                Some(o) => {
                    gain_fitted = true;
                    Some(o)
                }
                None => {
                    flags |= CalibrationFlags::RECEIVER_GAIN_FALLBACK;
                    fit::fit(Kind::Origin, samples, config)
                }
            }
        } else {
            match fit::fit(requested, samples, config) {
                Some(o) => Some(o),
                None if requested == Kind::Joint => {
                    flags |= CalibrationFlags::P0_FIT_FALLBACK;
                    fit::fit(Kind::Origin, samples, config)
                }
                None => None,
            }
        };
        let Some(o) = outcome else {
            return fallback();
        };
        let used = o.keep.iter().filter(|k| **k).count();
        let anchors = anchor_uses(acc, Some(&o.keep), &o.rejected);
        let anchors_used = anchors.iter().filter(|a| a.beacons_used > 0).count();
        if used < config.min_beacons || anchors_used < config.min_anchors {
            return fallback();
        }
        let Outcome { kind, gamma, p0, residual_sigma, se_per_sigma, p0_se_per_sigma, link_std_error, .. } = o;
        if gain_fitted {
            flags |= CalibrationFlags::RECEIVER_GAIN_FITTED;
        } else if kind == Kind::Joint {
            flags |= CalibrationFlags::P0_FITTED;
        }
        if !o.rejected.is_empty() {
            flags |= CalibrationFlags::ANCHOR_REJECTED;
        }
        let sigma = residual_sigma.unwrap_or_else(|| {
            flags |= CalibrationFlags::NOMINAL_SIGMA_SE;
            own.sigma_db()
        });
        let clamped = gamma.clamp(config.gamma_min, config.gamma_max);
        if clamped.to_bits() != gamma.to_bits() {
            flags |= CalibrationFlags::CLAMPED;
        }
        // A fitted intercept is P0 for a joint fit and G for a gain fit (whose P0 is the
        // senders' given one).
        let (p0_dbm, p0_std_error, receiver_gain_db, receiver_gain_std_error) = if gain_fitted {
            (given_p0(samples, &o.keep), None, p0, p0_se_per_sigma.map(|f| f * sigma))
        } else {
            (p0.unwrap_or_else(|| given_p0(samples, &o.keep)), p0_se_per_sigma.map(|f| f * sigma), None, None)
        };
        RsuCalibration {
            rsu,
            gamma: clamped,
            unclamped_gamma: Some(gamma),
            std_error: Some(sigma * se_per_sigma),
            link_std_error,
            residual_sigma_db: residual_sigma,
            p0_dbm,
            p0_std_error,
            receiver_gain_db,
            receiver_gain_std_error,
            anchors,
            beacons_used: used,
            beacons_trimmed: samples.len() - used,
            beacons_too_close: acc.too_close,
            beacons_non_finite: acc.non_finite,
            beacons_unused: 0,
            flags,
        }
    }
}

/// The mean given P0 of the kept beacons (exactly the common value when all agree).
fn given_p0(samples: &[Sample], keep: &[bool]) -> f64 {
    let p0s: Vec<f64> = samples.iter().zip(keep).filter(|(_, k)| **k).map(|(s, _)| s.p0).collect();
    match p0s.first() {
        Some(first) if p0s.iter().all(|p| p.to_bits() == first.to_bits()) => *first,
        _ => p0s.iter().sum::<f64>() / p0s.len() as f64,
    }
}

/// Per-anchor usage of the samples under a keep mask (`None`: nothing used, nothing
/// trimmed — a fallback), with the anchors the consistency test rejected.
fn anchor_uses(acc: &Received, keep: Option<&[bool]>, rejected: &[RsuId]) -> Vec<AnchorUse> {
    acc.distances
        .iter()
        .map(|(&id, &distance_m)| {
            let (mut used, mut trimmed, mut sum) = (0, 0, 0.0);
            for (s, k) in acc.samples.iter().zip(keep.unwrap_or_default()) {
                if s.sender == id {
                    if *k {
                        used += 1;
                        sum += s.rssi;
                    } else {
                        trimmed += 1;
                    }
                }
            }
            AnchorUse {
                rsu: id,
                distance_m,
                beacons_used: used,
                beacons_trimmed: trimmed,
                mean_rssi_dbm: (used > 0).then(|| sum / used as f64),
                rejected: rejected.contains(&id),
            }
        })
        .collect()
}

/// Calibrates `deployment` from `beacons` with the default settings
/// ([`CalibrationConfig::default`]): least squares, given P0, MAD trimming at 3.5.
pub fn calibrate(deployment: &Deployment, beacons: &[Beacon]) -> Calibration {
    Calibrator { config: CalibrationConfig::default() }.calibrate(deployment, beacons)
}
