//! The integrity layer on a localization run (issue 15): every track row with a
//! position gets the per-fix check of [`cv2x_integrity`] — a residual test, exclusion
//! of one RSU when N ≥ 4, a protection level — and every RSU two health monitors over
//! all vehicles: a CUSUM of its normalised residuals and a fault-signature test.
//!
//! # What is checked, and what the level protects
//! The check works on the row's own readings (after the run's
//! [`ReadingSelection`](crate::ReadingSelection)), resolved with the deployment the
//! method localizes with ([`Prepared::deployment`](crate::Prepared::deployment): C-RSU's
//! γ̂ for a pipeline with stage 3). It refines its own **ML snapshot fix** of Eq. 2,
//! started from the row's estimate and its coarse fix (the start of least cost wins),
//! and the protection level bounds the error of *that* fix. The row's estimate stays
//! the method's: the level is not a bound on a filtered track (usually conservative for
//! a tracker that follows the road, not covering one that lags a manoeuvre).
//!
//! # Memory and order
//! Rows are checked where they are localized (in parallel with the `parallel` feature,
//! the same result); the monitors ([`HealthMonitor`]) are fed in the order rows are
//! emitted, (vehicle, time), so they hold one CUSUM and one signature block per RSU
//! whatever the length of the log — and see an RSU's samples vehicle after vehicle, not
//! in global time order ([`RsuMonitor::observe_in_stream_order`]; the signature test
//! cuts its blocks by sample count, so it needs no time order either).
//!
//! # Two tests per RSU
//! Both monitors take the same samples ([`MonitorGate`]: the gated, curvature-corrected,
//! clipped z of each checked fix, in the same order).
//! - The **CUSUM** ([`RsuMonitor`]) tests the *mean* of an RSU's z: a power bias moves
//!   it, a displacement hardly does (its residuals change sign along a pass), and a
//!   faulty RSU's neighbours, whose fixes it pulls, alarm too.
//! - The **signature test** ([`SignatureMonitor`], on by default,
//!   [`IntegrityOptions::signature`]) tests, block by block, a power bias *and* a 2-D
//!   displacement of the RSU against their residual signature, and estimates them
//!   ([`FaultEstimate`]: dB, metres, with a covariance). It sees the displaced RSU
//!   itself (`cv2x_integrity::signature`, module docs).
//!
//! An RSU is **suspected** when either test alarmed ([`RsuVerdict::suspected`]); which
//! one did stays visible ([`RsuVerdict::cusum_alarmed`],
//! [`RsuVerdict::signature_alarmed`]). [`IntegrityReport::suspected`] lists them most
//! likely faulty first: those the signature test suspects, by their largest block
//! statistic relative to its threshold ([`SignatureHealth::worst_block_ratio`]), then
//! those only the CUSUM suspects, in the order they alarmed. Why: the signature test
//! asks "is *this* RSU off by a bias or a displacement?", the CUSUM "is this RSU's mean
//! residual off?", which a neighbour's fault also makes true; and the first CUSUM alarm
//! in (vehicle, time) order is the faulty RSU in only half the displaced runs at N = 3
//! (`docs/integrity.md` §6).
//!
//! # The γ̂ allowance
//! With a C-RSU calibration (stage 3 with beacons), each monitor sample's CUSUM
//! reference is raised by its [`GammaAllowance`]: the calibration's standard errors of
//! γ̂ propagated through the fix, in the form [`IntegrityOptions::gamma_allowance`]
//! (`docs/integrity.md` §3). Without a calibration the exponents are taken as given and
//! every allowance is 0.

use cv2x_crsu_correct::Calibration;
use cv2x_integrity::{
    AllowanceChoice, CusumConfig, FaultEstimate, FixIntegrity, FixStatus, GammaAllowance, Integrity, IntegrityConfig,
    MonitorGate, RsuHealth, RsuMonitor, SignatureConfig, SignatureHealth, SignatureMonitor,
};
use cv2x_rss_model::{Epoch, RsuId, TrackPoint};

use crate::error::Result;
use crate::stream::TrackRow;

/// Settings of the integrity layer of a run ([`localize_logs_checked`](crate::localize_logs_checked)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrityOptions {
    /// The per-fix checks: false-alarm probability `p_fa` and integrity risk (both 10⁻³
    /// by default), extra noise, iterations.
    pub config: IntegrityConfig,
    /// The health monitor's CUSUM (default [`IntegrityOptions::default_cusum`]).
    pub cusum: CusumConfig,
    /// Which fixes feed the monitor (default [`MonitorGate::DEFAULT`]).
    pub gate: MonitorGate,
    /// The monitor's γ̂ allowance (default [`AllowanceChoice::ExpectedRate`]: the
    /// false-alarm rate averaged over calibrations is the design's;
    /// [`AllowanceChoice::Off`] is the monitor before it, whose rate the γ̂ errors raise).
    pub gamma_allowance: AllowanceChoice,
    /// The fault-signature test beside the CUSUM (default
    /// [`IntegrityOptions::default_signature`]); `None` runs the CUSUM alone.
    pub signature: Option<SignatureConfig>,
}

impl IntegrityOptions {
    /// The CUSUM reference value k of the default monitor (σ units), as in the
    /// integrity table.
    pub const DEFAULT_DRIFT: f64 = 1.0;
    /// Samples one RSU receives per hour, assumed by the default threshold: the middle
    /// of the 27 000–41 000 the integrity table's traffic gives (15 vehicles one every
    /// 2 s, Δt = 0.5 s, N = 3–5). Denser traffic alarms more often than designed;
    /// set [`IntegrityOptions::cusum`] for another rate.
    pub const DEFAULT_SAMPLES_PER_RSU_HOUR: f64 = 36_000.0;
    /// The default monitor's design false-alarm rate per RSU-hour (as in the table:
    /// ten times below a target of 1 per 100 RSU-hours).
    pub const DEFAULT_ALARMS_PER_RSU_HOUR: f64 = 1e-3;

    /// The default CUSUM: k = [`IntegrityOptions::DEFAULT_DRIFT`], h from
    /// [`CusumConfig::for_false_alarm_rate`] at the default sample and alarm rates
    /// (h ≈ 8.2).
    pub fn default_cusum() -> CusumConfig {
        CusumConfig::for_false_alarm_rate(
            Self::DEFAULT_DRIFT,
            Self::DEFAULT_SAMPLES_PER_RSU_HOUR,
            Self::DEFAULT_ALARMS_PER_RSU_HOUR,
        )
        // The three constants are positive, the only condition of an error.
        .unwrap_or(CusumConfig { drift: Self::DEFAULT_DRIFT, threshold: 8.2 })
    }

    /// The signature test with blocks of `block_samples` at the default sample and
    /// alarm rates ([`IntegrityOptions::DEFAULT_SAMPLES_PER_RSU_HOUR`],
    /// [`IntegrityOptions::DEFAULT_ALARMS_PER_RSU_HOUR`], the default CUSUM's): each
    /// block's false-alarm probability is the rate per RSU-hour spread over the blocks
    /// of an RSU-hour, and the model-error allowance is
    /// [`SignatureConfig::DEFAULT_MODEL_ERROR`].
    ///
    /// # Errors
    /// [`Error::Integrity`](crate::Error::Integrity) naming `block_samples` for a block
    /// of fewer than 3 samples, or `block_false_alarm` for one so long that its
    /// probability is not below 1.
    pub fn signature_with_block(block_samples: usize) -> Result<SignatureConfig> {
        Ok(SignatureConfig::for_false_alarm_rate(
            block_samples,
            Self::DEFAULT_SAMPLES_PER_RSU_HOUR,
            Self::DEFAULT_ALARMS_PER_RSU_HOUR,
        )?)
    }

    /// The default signature test: [`IntegrityOptions::signature_with_block`] at
    /// [`SignatureConfig::DEFAULT_BLOCK_SAMPLES`] (100 samples, a block probability of
    /// 2.8·10⁻⁶, a block threshold of T ≈ 106 at rank 3).
    pub fn default_signature() -> SignatureConfig {
        Self::signature_with_block(SignatureConfig::DEFAULT_BLOCK_SAMPLES)
            // The default block (100 ≥ 3, a probability far below 1) is valid, the only
            // condition of an error; the fallback is the same configuration by hand.
            .unwrap_or(SignatureConfig {
                block_samples: SignatureConfig::DEFAULT_BLOCK_SAMPLES,
                block_false_alarm: Self::DEFAULT_ALARMS_PER_RSU_HOUR * SignatureConfig::DEFAULT_BLOCK_SAMPLES as f64
                    / Self::DEFAULT_SAMPLES_PER_RSU_HOUR,
                model_error: SignatureConfig::DEFAULT_MODEL_ERROR,
            })
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::Integrity`](crate::Error::Integrity) naming the invalid parameter.
    pub fn validate(&self) -> Result<()> {
        Integrity::new(self.config)?;
        RsuMonitor::new(self.cusum)?;
        self.gate.validate()?;
        self.gamma_allowance.allowance(&self.cusum)?;
        if let Some(signature) = self.signature {
            signature.validate()?;
        }
        Ok(())
    }
}

impl Default for IntegrityOptions {
    fn default() -> Self {
        IntegrityOptions {
            config: IntegrityConfig::default(),
            cusum: Self::default_cusum(),
            gate: MonitorGate::DEFAULT,
            gamma_allowance: AllowanceChoice::ExpectedRate,
            signature: Some(Self::default_signature()),
        }
    }
}

/// One output row with the integrity layer's check of it.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedRow {
    /// The row, exactly as without the integrity layer.
    pub row: TrackRow,
    /// The check of the row's readings; `None` for a row without a position and for an
    /// epoch without a checkable fix (fewer than 3 readings, a singular geometry).
    pub integrity: Option<FixIntegrity>,
}

impl CheckedRow {
    /// The protection level (m) of the integrity layer's ML snapshot fix, if finite.
    pub fn protection_level_m(&self) -> Option<f64> {
        self.integrity.as_ref().map(|c| c.protection_level_m).filter(|pl| pl.is_finite())
    }

    /// The per-fix decision, if a check ran.
    pub fn status(&self) -> Option<FixStatus> {
        self.integrity.as_ref().map(|c| c.status)
    }
}

/// Checks one row with a position: the ML fix of `epoch` (the row's readings, resolved
/// with the method's deployment) started from the row's estimate and coarse fix. `None`
/// when the epoch has no checkable fix.
pub fn check_point(integrity: &Integrity, epoch: &Epoch, point: &TrackPoint) -> Option<FixIntegrity> {
    let mut starts = Vec::with_capacity(2);
    starts.push(point.estimate.position);
    starts.extend(point.coarse);
    integrity.check_from(epoch, &starts).ok()
}

/// Both monitors' verdict on one RSU: its CUSUM and, when the signature test runs, its
/// signature test. The RSU is suspected when either alarmed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuVerdict {
    /// The RSU.
    pub rsu: RsuId,
    /// The CUSUM's health (mean z, S⁺, S⁻, alarm, onset, direction, γ̂ allowance).
    pub cusum: RsuHealth,
    /// The signature test's health (blocks, alarm, the fault's estimate); `None` when
    /// the test is off ([`IntegrityOptions::signature`]).
    pub signature: Option<SignatureHealth>,
}

impl RsuVerdict {
    /// The CUSUM alarmed.
    pub fn cusum_alarmed(&self) -> bool {
        self.cusum.suspected()
    }

    /// The signature test alarmed (a block's statistic over its threshold).
    pub fn signature_alarmed(&self) -> bool {
        self.signature.is_some_and(|s| s.suspected())
    }

    /// Either test alarmed.
    pub fn suspected(&self) -> bool {
        self.cusum_alarmed() || self.signature_alarmed()
    }

    /// The signature test's estimate over every sample of the RSU (`None` without the
    /// test or before its first sample with a signature).
    pub fn estimate(&self) -> Option<FaultEstimate> {
        self.signature.and_then(|s| s.overall)
    }
}

/// What the integrity layer found over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegrityReport {
    /// Rows with a check (a position and a checkable fix).
    pub checked: u64,
    /// Rows with a position but no checkable fix (no level).
    pub unchecked: u64,
    /// Checked rows flagged [`FixStatus::Alarm`].
    pub alarms: u64,
    /// Checked rows repaired by an exclusion ([`FixStatus::Excluded`]).
    pub exclusions: u64,
    /// Samples fed to the monitors (after the [`MonitorGate`]; each monitor gets every
    /// one).
    pub monitor_samples: u64,
    /// The CUSUM's settings.
    pub cusum: CusumConfig,
    /// The signature test's settings (`None`: off).
    pub signature: Option<SignatureConfig>,
    /// Every RSU the monitors saw, by id: both tests' health.
    pub health: Vec<RsuVerdict>,
    /// The γ̂ allowance the CUSUM used (`None` for [`AllowanceChoice::Off`]; empty
    /// without a C-RSU calibration).
    pub gamma_allowance: Option<GammaAllowance>,
    /// The RSUs the CUSUM suspects, in the order they alarmed in the stream (the rows'
    /// (vehicle, time) order; within one row, the readings' order). A fault pulls the
    /// fixes, so the residuals of its neighbours are pulled too and they may alarm as
    /// well. The integrity table, in time order, identifies the faulty RSU as the first
    /// to alarm (`docs/integrity.md` §3); in this stream order the first is the faulty
    /// one less often (§6: 12 of 20 simulated runs of a displaced RSU at N = 3).
    pub alarm_order: Vec<RsuId>,
}

impl IntegrityReport {
    /// The suspected RSUs (either test alarmed), most likely faulty first: those the
    /// signature test suspects, by [`SignatureHealth::worst_block_ratio`] (largest
    /// first), then those only the CUSUM suspects, in [`IntegrityReport::alarm_order`]
    /// (module docs, "Two tests per RSU").
    pub fn suspected(&self) -> Vec<&RsuVerdict> {
        let cusum_rank = |r: RsuId| self.alarm_order.iter().position(|&a| a == r).unwrap_or(usize::MAX);
        let mut by_signature: Vec<&RsuVerdict> = self.health.iter().filter(|v| v.signature_alarmed()).collect();
        by_signature.sort_by(|a, b| {
            let ratio = |v: &RsuVerdict| v.signature.map_or(0.0, |s| s.worst_block_ratio);
            ratio(b).total_cmp(&ratio(a)).then_with(|| cusum_rank(a.rsu).cmp(&cusum_rank(b.rsu)))
        });
        let cusum_only = self
            .alarm_order
            .iter()
            .filter_map(|r| self.health.iter().find(|v| v.rsu == *r))
            .filter(|v| !v.signature_alarmed());
        by_signature.into_iter().chain(cusum_only).collect()
    }

    /// The verdict on one RSU (`None` if the monitors never saw it).
    pub fn rsu(&self, rsu: RsuId) -> Option<&RsuVerdict> {
        self.health.iter().find(|v| v.rsu == rsu)
    }
}

/// The per-RSU health monitor of a run, fed with the checked rows in the order they are
/// emitted (O(RSUs) memory).
#[derive(Debug, Clone)]
pub struct HealthMonitor {
    monitor: RsuMonitor,
    /// `None` when the signature test is off.
    signature: Option<SignatureMonitor>,
    gate: MonitorGate,
    cusum: CusumConfig,
    /// Empty (every allowance 0) until [`HealthMonitor::use_calibration`]; `None` for
    /// [`AllowanceChoice::Off`].
    allowance: Option<GammaAllowance>,
    checked: u64,
    unchecked: u64,
    alarms: u64,
    exclusions: u64,
    samples: u64,
    alarm_order: Vec<RsuId>,
}

impl HealthMonitor {
    /// A monitor with no RSU seen yet.
    ///
    /// # Errors
    /// An invalid CUSUM, signature-test or gate setting, named.
    pub fn new(options: &IntegrityOptions) -> Result<Self> {
        options.gate.validate()?;
        let allowance = options.gamma_allowance.allowance(&options.cusum)?;
        Ok(HealthMonitor {
            monitor: RsuMonitor::new(options.cusum)?,
            signature: options.signature.map(SignatureMonitor::new).transpose()?,
            gate: options.gate,
            cusum: options.cusum,
            allowance,
            checked: 0,
            unchecked: 0,
            alarms: 0,
            exclusions: 0,
            samples: 0,
            alarm_order: Vec::new(),
        })
    }

    /// Takes the standard errors of γ̂ from `calibration` (the one the method's
    /// deployment applies) for the γ̂ allowance; RSUs without one (fallbacks) get none.
    /// Call before the first row. Nothing changes with [`AllowanceChoice::Off`].
    ///
    /// # Errors
    /// A standard error that is negative or not finite (not expected from C-RSU).
    pub fn use_calibration(&mut self, calibration: &Calibration) -> Result<()> {
        let Some(allowance) = self.allowance.as_mut() else { return Ok(()) };
        for e in &calibration.rsus {
            if let Some(se) = e.std_error {
                allowance.insert(e.rsu, se)?;
            }
        }
        Ok(())
    }

    /// Counts one row and feeds its gated residuals to the monitors: the CUSUM, then the
    /// signature test, each in the readings' order.
    ///
    /// # Errors
    /// A non-finite time or residual (not expected from a check that succeeded).
    pub fn observe(&mut self, row: &CheckedRow) -> Result<()> {
        let Some(check) = &row.integrity else {
            self.unchecked += u64::from(matches!(row.row, TrackRow::Point(_)));
            return Ok(());
        };
        self.checked += 1;
        match check.status {
            FixStatus::Nominal => {}
            FixStatus::Alarm => self.alarms += 1,
            FixStatus::Excluded(_) => self.exclusions += 1,
        }
        match &self.allowance {
            Some(allowance) => {
                for (rsu, z, a) in self.gate.samples_allowing(check, allowance) {
                    self.samples += 1;
                    if self.monitor.observe_in_stream_order_allowing(check.time_s, rsu, z, a)?.is_some() {
                        self.alarm_order.push(rsu);
                    }
                }
            }
            None => {
                for (rsu, z) in self.gate.samples(check) {
                    self.samples += 1;
                    if self.monitor.observe_in_stream_order(check.time_s, rsu, z)?.is_some() {
                        self.alarm_order.push(rsu);
                    }
                }
            }
        }
        if let Some(signature) = self.signature.as_mut() {
            // The same samples as the CUSUM's (the gate keeps all of a fix's readings or
            // none), with their fault signatures.
            for (rsu, z, w) in self.gate.signature_samples(check) {
                signature.observe(check.time_s, rsu, z, w)?;
            }
        }
        Ok(())
    }

    /// The report so far.
    pub fn report(&self) -> IntegrityReport {
        IntegrityReport {
            checked: self.checked,
            unchecked: self.unchecked,
            alarms: self.alarms,
            exclusions: self.exclusions,
            monitor_samples: self.samples,
            cusum: self.cusum,
            signature: self.signature.as_ref().map(|m| *m.config()),
            health: self
                .monitor
                .report()
                .into_iter()
                .map(|cusum| RsuVerdict {
                    rsu: cusum.rsu,
                    cusum,
                    signature: self.signature.as_ref().and_then(|m| m.health(cusum.rsu)),
                })
                .collect(),
            gamma_allowance: self.allowance.clone(),
            alarm_order: self.alarm_order.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_options_are_valid_and_bad_ones_are_named() {
        let o = IntegrityOptions::default();
        o.validate().unwrap();
        assert!((8.0..8.5).contains(&o.cusum.threshold), "{}", o.cusum.threshold);
        let bad = IntegrityOptions { config: IntegrityConfig { p_fa: 1.0, ..o.config }, ..o };
        assert!(bad.validate().unwrap_err().to_string().contains("p_fa"));
        let bad = IntegrityOptions { gate: MonitorGate { z_clip: 0.0, ..o.gate }, ..o };
        assert!(bad.validate().unwrap_err().to_string().contains("z_clip"));
        let bad = IntegrityOptions { gamma_allowance: AllowanceChoice::Quantile { risk: 1.5 }, ..o };
        assert!(bad.validate().unwrap_err().to_string().contains("risk"));
        assert_eq!(o.gamma_allowance, AllowanceChoice::ExpectedRate);
        let bad =
            IntegrityOptions { signature: Some(SignatureConfig { model_error: -1.0, ..o.signature.unwrap() }), ..o };
        assert!(bad.validate().unwrap_err().to_string().contains("model_error"));
        IntegrityOptions { signature: None, ..o }.validate().unwrap();
    }

    /// The default signature test uses the default CUSUM's rates: 360 blocks of 100
    /// samples per RSU-hour at 36 000 samples, 10⁻³ alarms per RSU-hour over them.
    #[test]
    fn the_default_signature_test_shares_the_cusums_rates() {
        let s = IntegrityOptions::default().signature.unwrap();
        assert_eq!(s, IntegrityOptions::default_signature());
        assert_eq!(s.block_samples, SignatureConfig::DEFAULT_BLOCK_SAMPLES);
        assert!((s.block_false_alarm - 1e-3 / 360.0).abs() < 1e-15, "{}", s.block_false_alarm);
        assert!((s.model_error - SignatureConfig::DEFAULT_MODEL_ERROR).abs() < f64::EPSILON);
        // (√100 · 0.5 + √χ²₃(2.8e-6))² ≈ 106 (signature.rs module docs).
        let t = s.threshold(3, 100).unwrap();
        assert!((100.0..112.0).contains(&t), "{t}");
        let e = IntegrityOptions::signature_with_block(2).unwrap_err();
        assert!(e.to_string().contains("block_samples"), "{e}");
        assert_eq!(IntegrityOptions::signature_with_block(50).unwrap().block_samples, 50);
    }

    fn verdict(rsu: u32, cusum_alarm: Option<f64>, ratio: Option<f64>) -> RsuVerdict {
        let rsu = RsuId::from(rsu);
        RsuVerdict {
            rsu,
            cusum: RsuHealth {
                rsu,
                samples: 10,
                mean_z: 0.0,
                statistic: (0.0, 0.0),
                alarm_s: cusum_alarm,
                since_s: cusum_alarm,
                direction: i8::from(cusum_alarm.is_some()),
                mean_allowance: 0.0,
            },
            signature: ratio.map(|r| SignatureHealth {
                rsu,
                samples: 10,
                blocks: 1,
                alarmed_blocks: u64::from(r > 1.0),
                alarm_s: (r > 1.0).then_some(5.0),
                since_s: (r > 1.0).then_some(1.0),
                at_alarm: None,
                overall: None,
                worst_block_ratio: r,
            }),
        }
    }

    /// Signature suspects come first, by their worst block ratio; then the CUSUM-only
    /// suspects in the order the CUSUM alarmed; an RSU neither test suspects is left out.
    #[test]
    fn suspects_are_ordered_signature_first_then_by_cusum_alarm_order() {
        let report = IntegrityReport {
            checked: 0,
            unchecked: 0,
            alarms: 0,
            exclusions: 0,
            monitor_samples: 0,
            cusum: CusumConfig::default(),
            signature: Some(IntegrityOptions::default_signature()),
            health: vec![
                verdict(1, Some(3.0), Some(0.9)),
                verdict(2, None, Some(1.5)),
                verdict(3, Some(1.0), Some(2.5)),
                verdict(4, None, Some(0.99)),
                verdict(5, Some(2.0), None),
            ],
            gamma_allowance: None,
            alarm_order: [3, 5, 1].map(RsuId::from).to_vec(),
        };
        let order: Vec<RsuId> = report.suspected().iter().map(|v| v.rsu).collect();
        assert_eq!(order, [3, 2, 5, 1].map(RsuId::from).to_vec());
        let three = report.rsu(RsuId::from(3)).unwrap();
        assert!(three.cusum_alarmed() && three.signature_alarmed() && three.suspected());
        let four = report.rsu(RsuId::from(4)).unwrap();
        assert!(!four.suspected());
        assert!(report.rsu(RsuId::from(9)).is_none());
    }

    #[test]
    fn the_checker_types_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<IntegrityOptions>();
        check::<CheckedRow>();
        check::<HealthMonitor>();
        check::<IntegrityReport>();
        check::<RsuVerdict>();
    }
}
