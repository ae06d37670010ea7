//! The per-RSU health monitor: a two-sided CUSUM on each RSU's normalised residuals,
//! pooled over every vehicle that hears it.
//!
//! A fault of RSU i (displacement, power bias, spoofer) shifts the mean of its
//! normalised residuals $z$ (N(0, 1) fault-free) away from 0, with a sign fixed by the
//! fault; geometry changes from vehicle to vehicle and instant to instant, so the shift
//! follows the faulty RSU while the neighbours it pulls see it only on the epochs they
//! share. The statistics $S^+_k = \max(0, S^+_{k-1} + z_k - k)$ and
//! $S^-_k = \max(0, S^-_{k-1} - z_k - k)$ alarm at h; the onset estimate is the time of
//! the statistic's last zero before the alarm (Page 1954; Basseville & Nikiforov,
//! *Detection of Abrupt Changes*, 1993, §2.2).
//!
//! # Threshold
//! [`CusumConfig::for_false_alarm_rate`] sets h from the wanted false alarms per
//! RSU-hour and the samples one RSU receives per hour, with Siegmund's approximation of
//! the in-control average run length of a one-sided CUSUM with N(0, 1) increments,
//! $ARL_0 \approx (e^{2kb} - 2kb - 1)/(2k^2)$, $b = h + 1.166$; the two sides halve it.
//! It assumes independent samples: with shadowing correlated along the road (the
//! `decorrelation_m` scenarios) consecutive samples of one link are not, and the rate
//! is higher than stated.

use std::collections::BTreeMap;

use cv2x_rss_model::RsuId;

use crate::error::{Error, Result};
use crate::raim::FixIntegrity;

/// CUSUM settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CusumConfig {
    /// Reference value k (σ units; half the smallest shift to detect fast). Default 0.5.
    pub drift: f64,
    /// Decision threshold h (σ units). Default 15.
    pub threshold: f64,
}

impl Default for CusumConfig {
    fn default() -> Self {
        CusumConfig { drift: 0.5, threshold: 15.0 }
    }
}

/// Siegmund's in-control ARL of a one-sided CUSUM with N(0, 1) samples.
pub fn siegmund_arl(drift: f64, threshold: f64) -> f64 {
    let b = threshold + 1.166;
    let x = 2.0 * drift * b;
    (x.exp() - x - 1.0) / (2.0 * drift * drift)
}

impl CusumConfig {
    /// The threshold that gives `alarms_per_hour` false alarms of one RSU (both sides)
    /// when it receives `samples_per_hour` independent N(0, 1) residuals.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a non-positive or non-finite
    /// argument.
    ///
    /// # Example
    /// ```
    /// let c = cv2x_integrity::CusumConfig::for_false_alarm_rate(0.5, 3600.0, 0.01)?;
    /// // ARL₀ per side = 2 · 3600 / 0.01 samples.
    /// assert!((cv2x_integrity::siegmund_arl(0.5, c.threshold) - 7.2e5).abs() < 1.0);
    /// # Ok::<(), cv2x_integrity::Error>(())
    /// ```
    pub fn for_false_alarm_rate(drift: f64, samples_per_hour: f64, alarms_per_hour: f64) -> Result<Self> {
        for (name, v) in
            [("drift", drift), ("samples_per_hour", samples_per_hour), ("alarms_per_hour", alarms_per_hour)]
        {
            cv2x_rss_model::param::positive(name, v)?;
        }
        let target = 2.0 * samples_per_hour / alarms_per_hour;
        let (mut lo, mut hi) = (0.0, 1.0);
        while siegmund_arl(drift, hi) < target {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if siegmund_arl(drift, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(CusumConfig { drift, threshold: 0.5 * (lo + hi) })
    }
}

/// One RSU's state and, once suspected, the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuHealth {
    /// The RSU.
    pub rsu: RsuId,
    /// Samples seen.
    pub samples: u64,
    /// Mean normalised residual so far.
    pub mean_z: f64,
    /// Current S⁺ and S⁻.
    pub statistic: (f64, f64),
    /// Time of the first alarm (s); `None` while healthy.
    pub alarm_s: Option<f64>,
    /// Onset estimate: the time of the alarming statistic's last zero (s).
    pub since_s: Option<f64>,
    /// Sign of the shift that alarmed: +1 (readings stronger than the model) or −1.
    pub direction: i8,
}

impl RsuHealth {
    /// The RSU has alarmed.
    pub fn suspected(&self) -> bool {
        self.alarm_s.is_some()
    }
}

/// Which residuals feed the monitor: only those of fixes whose fault-free protection
/// level is at most [`MonitorGate::max_fault_free_pl_m`], each clipped to
/// ±[`MonitorGate::z_clip`]. The integrity table (`cargo xtask reproduce-tables --only
/// integrity`) and `cv2x-loca localize --integrity` feed their monitors through this
/// one gate.
///
/// Why a gate: a poorly conditioned fix (the road's ends, a mirror-image minimum)
/// carries a nonlinear bias in its residuals that repeats for every vehicle at that
/// place, and the CUSUM adds it up like a fault; without the gate the monitor raised
/// 5–13 false alarms per handful of clean runs, whatever its drift. Why a clip: one
/// wild fix must not raise an alarm alone. The default 40 m was chosen on 6–8 simulated
/// runs (15 m loses detection; 25 and 40 m give no clean alarms): tuning on the
/// simulator, to be read as such (`docs/integrity.md` §3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorGate {
    /// The largest fault-free protection level (m) of a fix whose residuals are fed.
    /// Default 40 m.
    pub max_fault_free_pl_m: f64,
    /// Normalised residuals are clipped to ±this (σ units). Default 4.
    pub z_clip: f64,
}

impl Default for MonitorGate {
    fn default() -> Self {
        MonitorGate::DEFAULT
    }
}

impl MonitorGate {
    /// The default gate: fault-free PL ≤ 40 m, z clipped to ±4.
    pub const DEFAULT: MonitorGate = MonitorGate { max_fault_free_pl_m: 40.0, z_clip: 4.0 };

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a non-positive or non-finite
    /// value.
    pub fn validate(&self) -> Result<()> {
        cv2x_rss_model::param::positive("max_fault_free_pl_m", self.max_fault_free_pl_m)?;
        cv2x_rss_model::param::positive("z_clip", self.z_clip)?;
        Ok(())
    }

    /// Whether the residuals of `check` feed the monitor.
    pub fn admits(&self, check: &FixIntegrity) -> bool {
        check.fault_free_pl_m <= self.max_fault_free_pl_m
    }

    /// The monitor's samples of one checked fix: (RSU, clipped normalised residual) of
    /// the full fix's readings, in their order, or none when the fix is not admitted.
    pub fn samples<'a>(&self, check: &'a FixIntegrity) -> impl Iterator<Item = (RsuId, f64)> + 'a {
        let clip = self.z_clip;
        let admitted = self.admits(check);
        check
            .full
            .rsus
            .iter()
            .zip(&check.full.normalized)
            .filter(move |_| admitted)
            .map(move |(&r, &z)| (r, z.clamp(-clip, clip)))
    }
}

#[derive(Debug, Clone, Copy)]
struct State {
    hi: f64,
    lo: f64,
    hi_zero: f64,
    lo_zero: f64,
    last: f64,
    samples: u64,
    sum: f64,
    alarm: Option<(f64, f64, i8)>,
}

/// The monitor of every RSU (deterministic: a `BTreeMap` by id, no global state).
#[derive(Debug, Clone)]
pub struct RsuMonitor {
    config: CusumConfig,
    states: BTreeMap<RsuId, State>,
}

impl RsuMonitor {
    /// A monitor with no RSU seen yet.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a negative drift or a
    /// non-positive threshold.
    pub fn new(config: CusumConfig) -> Result<Self> {
        cv2x_rss_model::param::non_negative("drift", config.drift)?;
        cv2x_rss_model::param::positive("threshold", config.threshold)?;
        Ok(RsuMonitor { config, states: BTreeMap::new() })
    }

    /// Feeds one normalised residual `z` of `rsu` at `time_s`; returns the RSU's health
    /// when this sample raises its first alarm.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time or residual; [`Error::TimeOrder`] for a
    /// sample older than the RSU's last one.
    pub fn observe(&mut self, time_s: f64, rsu: RsuId, z: f64) -> Result<Option<RsuHealth>> {
        self.step(time_s, rsu, z, true)
    }

    /// [`RsuMonitor::observe`] for a stream that is not in time order per RSU: a log
    /// localized vehicle by vehicle (`cv2x-loca localize` streams its rows in (vehicle,
    /// time) order, so an RSU's samples go back in time at every new vehicle). The CUSUM
    /// runs over the samples in the order given; the times are recorded, not checked, so
    /// [`RsuHealth::alarm_s`] and [`RsuHealth::since_s`] are the times of the samples at
    /// which, *in that order*, the statistic crossed h and last left zero — not the
    /// earliest time the fault is visible. With independent samples the false-alarm
    /// rate per sample is that of [`CusumConfig::for_false_alarm_rate`] in any order.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time or residual.
    pub fn observe_in_stream_order(&mut self, time_s: f64, rsu: RsuId, z: f64) -> Result<Option<RsuHealth>> {
        self.step(time_s, rsu, z, false)
    }

    fn step(&mut self, time_s: f64, rsu: RsuId, z: f64, ordered: bool) -> Result<Option<RsuHealth>> {
        if !time_s.is_finite() {
            return Err(Error::NonFinite { what: "time" });
        }
        if !z.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        let k = self.config.drift;
        let h = self.config.threshold;
        let s = self.states.entry(rsu).or_insert(State {
            hi: 0.0,
            lo: 0.0,
            hi_zero: time_s,
            lo_zero: time_s,
            last: time_s,
            samples: 0,
            sum: 0.0,
            alarm: None,
        });
        if ordered && time_s < s.last {
            return Err(Error::TimeOrder { rsu, time_s, last_s: s.last });
        }
        s.last = s.last.max(time_s);
        s.samples += 1;
        s.sum += z;
        s.hi = (s.hi + z - k).max(0.0);
        s.lo = (s.lo - z - k).max(0.0);
        if s.hi <= 0.0 {
            s.hi_zero = time_s;
        }
        if s.lo <= 0.0 {
            s.lo_zero = time_s;
        }
        if s.alarm.is_none() {
            if s.hi > h {
                s.alarm = Some((time_s, s.hi_zero, 1));
            } else if s.lo > h {
                s.alarm = Some((time_s, s.lo_zero, -1));
            } else {
                return Ok(None);
            }
            return Ok(Some(health(rsu, s)));
        }
        Ok(None)
    }

    /// The health of one RSU (`None` if never seen).
    pub fn health(&self, rsu: RsuId) -> Option<RsuHealth> {
        self.states.get(&rsu).map(|s| health(rsu, s))
    }

    /// The health report: every RSU seen, by id.
    pub fn report(&self) -> Vec<RsuHealth> {
        self.states.iter().map(|(&r, s)| health(r, s)).collect()
    }
}

fn health(rsu: RsuId, s: &State) -> RsuHealth {
    RsuHealth {
        rsu,
        samples: s.samples,
        mean_z: if s.samples > 0 { s.sum / s.samples as f64 } else { 0.0 },
        statistic: (s.hi, s.lo),
        alarm_s: s.alarm.map(|a| a.0),
        since_s: s.alarm.map(|a| a.1),
        direction: s.alarm.map_or(0, |a| a.2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// 2·10⁶ clean samples over 10 RSUs (2·10⁵ each) at a design ARL of 10⁷ samples per
    /// side: 0.4 alarms expected in all; a Poisson(0.4) exceeds 3 with probability 8e-4.
    #[test]
    fn clean_residuals_do_not_alarm_at_the_design_rate() {
        let c = CusumConfig::for_false_alarm_rate(0.5, 1e6, 0.2).unwrap();
        let mut m = RsuMonitor::new(c).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut alarms = 0;
        for k in 0..2_000_000_u64 {
            let z: f64 = StandardNormal.sample(&mut rng);
            alarms += usize::from(m.observe(k as f64 * 1e-3, RsuId::from((k % 10) as u32), z).unwrap().is_some());
        }
        assert!(alarms <= 3, "{alarms} alarms");
    }

    #[test]
    fn a_one_sigma_shift_is_detected_with_its_onset() {
        let mut m = RsuMonitor::new(CusumConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut alarm = None;
        for k in 0..2000 {
            let t = f64::from(k);
            let shift = if k >= 1000 { -1.0 } else { 0.0 };
            let z: f64 = StandardNormal.sample(&mut rng);
            if let Some(h) = m.observe(t, RsuId::from(4), z + shift).unwrap() {
                alarm = Some(h);
                break;
            }
        }
        let h = alarm.expect("the shift must alarm");
        assert_eq!(h.direction, -1);
        let since = h.since_s.unwrap();
        assert!((950.0..=1060.0).contains(&since), "onset estimate {since}");
        assert!(h.alarm_s.unwrap() - 1000.0 < 120.0);
    }

    #[test]
    fn samples_out_of_order_and_nan_are_refused() {
        let mut m = RsuMonitor::new(CusumConfig::default()).unwrap();
        m.observe(5.0, RsuId::from(1), 0.1).unwrap();
        assert!(matches!(m.observe(4.0, RsuId::from(1), 0.1), Err(Error::TimeOrder { .. })));
        assert!(m.observe(6.0, RsuId::from(1), f64::NAN).is_err());
        assert!(m.observe(4.0, RsuId::from(2), 0.1).is_ok());
    }

    #[test]
    fn samples_in_stream_order_may_go_back_in_time() {
        let mut m = RsuMonitor::new(CusumConfig { drift: 0.5, threshold: 3.0 }).unwrap();
        let mut alarm = None;
        // Two vehicles pass RSU 3 one after the other in the stream, the second earlier.
        for (k, t) in (0..10).chain(0..10).enumerate() {
            if let Some(h) =
                m.observe_in_stream_order(f64::from(t) + 0.5 * (k / 10) as f64, RsuId::from(3), 1.5).unwrap()
            {
                alarm = alarm.or(Some(h));
            }
        }
        let h = alarm.expect("a 1.5 σ shift alarms");
        assert_eq!((h.direction, h.samples, h.alarm_s), (1, 4, Some(3.0)));
        assert_eq!(m.health(RsuId::from(3)).unwrap().samples, 20);
        assert!(m.observe_in_stream_order(f64::NAN, RsuId::from(3), 0.0).is_err());
    }

    #[test]
    fn siegmund_matches_a_tabulated_arl() {
        // Montgomery, Introduction to Statistical Quality Control, Table 9.3: k = 0.5,
        // h = 4 gives ARL₀ = 168 (one-sided Siegmund value 336 ... two-sided 168).
        let two_sided = siegmund_arl(0.5, 4.0) / 2.0;
        assert!((two_sided - 168.0).abs() < 3.0, "{two_sided}");
    }
}
