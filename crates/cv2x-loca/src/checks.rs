//! The integrity layer on a localization run (issue 15): every track row with a
//! position gets the per-fix check of [`cv2x_integrity`] — a residual test, exclusion
//! of one RSU when N ≥ 4, a protection level — and every RSU a CUSUM health monitor
//! over all vehicles.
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
//! the same result); the monitor ([`HealthMonitor`]) is fed in the order rows are
//! emitted, (vehicle, time), so it holds one CUSUM per RSU whatever the length of the
//! log — and sees an RSU's samples vehicle after vehicle, not in global time order
//! ([`RsuMonitor::observe_in_stream_order`]).
//!
//! # The γ̂ allowance
//! With a C-RSU calibration (stage 3 with beacons), each monitor sample's CUSUM
//! reference is raised by its [`GammaAllowance`]: the calibration's standard errors of
//! γ̂ propagated through the fix, in the form [`IntegrityOptions::gamma_allowance`]
//! (`docs/integrity.md` §3). Without a calibration the exponents are taken as given and
//! every allowance is 0.

use cv2x_crsu_correct::Calibration;
use cv2x_integrity::{
    AllowanceChoice, CusumConfig, FixIntegrity, FixStatus, GammaAllowance, Integrity, IntegrityConfig, MonitorGate,
    RsuHealth, RsuMonitor,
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

    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::Integrity`](crate::Error::Integrity) naming the invalid parameter.
    pub fn validate(&self) -> Result<()> {
        Integrity::new(self.config)?;
        RsuMonitor::new(self.cusum)?;
        self.gate.validate()?;
        self.gamma_allowance.allowance(&self.cusum)?;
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
    /// Samples fed to the monitor (after the [`MonitorGate`]).
    pub monitor_samples: u64,
    /// The monitor's settings.
    pub cusum: CusumConfig,
    /// Every RSU the monitor saw, by id.
    pub health: Vec<RsuHealth>,
    /// The γ̂ allowance the monitor used (`None` for [`AllowanceChoice::Off`]; empty
    /// without a C-RSU calibration).
    pub gamma_allowance: Option<GammaAllowance>,
    /// The suspected RSUs in the order they alarmed in the stream (the rows' (vehicle,
    /// time) order; within one row, the readings' order). A fault pulls the fixes, so
    /// the residuals of its neighbours are pulled too and they may alarm as well. The
    /// integrity table, in time order, identifies the faulty RSU as the first to alarm
    /// (`docs/integrity.md` §3); in this stream order the first is the faulty one less
    /// often (§6: 10 of 20 simulated runs of a displaced RSU at N = 3).
    pub alarm_order: Vec<RsuId>,
}

impl IntegrityReport {
    /// The health of the suspected RSUs, in [`IntegrityReport::alarm_order`].
    pub fn suspected(&self) -> Vec<&RsuHealth> {
        self.alarm_order.iter().filter_map(|r| self.health.iter().find(|h| h.rsu == *r)).collect()
    }
}

/// The per-RSU health monitor of a run, fed with the checked rows in the order they are
/// emitted (O(RSUs) memory).
#[derive(Debug, Clone)]
pub struct HealthMonitor {
    monitor: RsuMonitor,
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
    /// An invalid CUSUM or gate setting, named.
    pub fn new(options: &IntegrityOptions) -> Result<Self> {
        options.gate.validate()?;
        let allowance = options.gamma_allowance.allowance(&options.cusum)?;
        Ok(HealthMonitor {
            monitor: RsuMonitor::new(options.cusum)?,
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

    /// Counts one row and feeds its gated residuals to the monitor.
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
            health: self.monitor.report(),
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
    }

    #[test]
    fn the_checker_types_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<IntegrityOptions>();
        check::<CheckedRow>();
        check::<HealthMonitor>();
        check::<IntegrityReport>();
    }
}
