//! LS-EKF: an extended Kalman filter on the raw RSS vector, started from an LS fix
//! (Page & Wickramarathne 2019).
#![allow(non_snake_case)] // F, Q, P, H, R, S, K: the Kalman filter's own names.

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, Plausibility, PositionEstimator, Snapshot, Tracker};
use nalgebra::{DMatrix, DVector, Matrix2, Matrix4, Vector4};

use crate::error::{Error, Result, at_least_one, non_negative, positive, positive_or_infinite};
use crate::ls_ts::{LsTs, LsTsConfig};

/// Configuration of [`LsEkf`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LsEkfConfig {
    /// Standard deviation of the white-noise acceleration of the CV model (m/s²;
    /// default 1.0 — a car cruising at constant speed with mild corrections).
    pub accel_sigma_mps2: f64,
    /// Standard deviation of the initial position, around the LS fix (m; default 5 m,
    /// the order of an LS fix's error at σ = 2 dB in Table III).
    pub initial_position_sigma_m: f64,
    /// Standard deviation of the initial velocity, around zero (m/s; default 30 m/s,
    /// which covers 100 km/h).
    pub initial_speed_sigma_mps: f64,
    /// Lower limit of the RSS measurement standard deviation (dB; default 0.5 dB): each
    /// reading's R is max(σᵢ, this)², so a noise-free model (σ = 0) cannot make the
    /// innovation covariance singular.
    pub min_rss_sigma_db: f64,
    /// Fewest readings an epoch needs for a measurement update (default 3, the contract
    /// of [`Tracker`]); 1 or 2 let the EKF use partial epochs, which its RSS observation
    /// model permits. Epochs with fewer readings are predict-only steps.
    pub min_update_readings: usize,
    /// The LS fix that initialises the track (default [`LsTsConfig::default`]: Gauss–Newton
    /// from LLS).
    pub init: LsTsConfig,
    /// The innovation gate and the restart of a lost track (default
    /// [`InnovationGate::default`]); `None` gives the plain EKF, which applies every
    /// update and never restarts.
    pub gate: Option<InnovationGate>,
    /// The longest time (s) without an applied update (or the start) across which the
    /// track is predicted; the first epoch after a longer gap restarts the track from its
    /// LS fix, flagged `INITIALISED | RESTARTED` (default
    /// [`cv2x_ukf_track::tracker::DEFAULT_MAX_GAP_S`] = 3 s, the same limit and reasons
    /// as the UKF trackers; `f64::INFINITY`: never).
    pub max_gap_s: f64,
    /// The longest time (s) after the last applied update for which a predict-only or
    /// gated step reports the prediction; later ones fail with
    /// [`cv2x_ukf_track::Error::PredictionHorizon`] (wrapped in [`Error::Track`]; the
    /// state still predicts). Default
    /// [`cv2x_ukf_track::tracker::DEFAULT_PREDICT_HORIZON_S`] = 2 s; `f64::INFINITY`:
    /// every prediction is reported.
    pub predict_horizon_s: f64,
    /// The plausibility check of the LS fix that starts or restarts the track: a fix
    /// that fails it does not start one (the step fails with
    /// [`cv2x_ukf_track::Error::NoFixYet`]). Default `Some(Plausibility::default())`;
    /// `None` starts from any LS fix.
    pub plausibility: Option<Plausibility>,
}

/// The innovation gate of [`LsEkf`] and its recovery rule.
///
/// Each update's normalised innovation squared, NIS = νᵀS⁻¹ν (ν the RSS innovation, S its
/// predicted covariance), is χ²-distributed with N degrees of freedom (N readings) when
/// the filter is consistent (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications
/// to Tracking and Navigation*, 2001, §5.4.2). An update whose NIS exceeds the
/// `probability` quantile of χ²(N) is rejected (the step is the prediction, flagged
/// `GATED | PREDICT_ONLY`); after `reinitialise_after` consecutive rejected updates the
/// track is taken as lost and restarted from the epoch's LS fix (flagged `INITIALISED`).
///
/// Why both: an EKF on the log-distance model linearises h(θ) around its prediction, and
/// where that prediction is far from the truth (a bad first fix, a mirror solution across
/// an RSU row) the linearisation is wrong, the gain can throw the state further away, and
/// the plain filter has no way back; a consistent filter, by contrast, produces gated
/// updates only at the rate 1 − `probability`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnovationGate {
    /// The χ² probability of the gate (default 0.999: a consistent filter loses one good
    /// update in a thousand).
    pub probability: f64,
    /// Consecutive gated updates after which the track restarts from a fresh LS fix
    /// (default 5: a consistent filter gates five independent updates in a row with
    /// probability 10⁻¹⁵, so restarts are for lost tracks only; 0.5 s at the paper's
    /// Δt = 0.1 s, short against a drive, yet long enough that a brief burst of gated
    /// readings does not discard a good track). Epochs too short to update neither count
    /// nor break the run.
    pub reinitialise_after: usize,
}

impl Default for InnovationGate {
    fn default() -> Self {
        InnovationGate { probability: 0.999, reinitialise_after: 5 }
    }
}

impl Default for LsEkfConfig {
    fn default() -> Self {
        LsEkfConfig {
            accel_sigma_mps2: 1.0,
            initial_position_sigma_m: 5.0,
            initial_speed_sigma_mps: 30.0,
            min_rss_sigma_db: 0.5,
            min_update_readings: Snapshot::MIN_READINGS_FOR_FIX,
            init: LsTsConfig::default(),
            gate: Some(InnovationGate::default()),
            max_gap_s: cv2x_ukf_track::tracker::DEFAULT_MAX_GAP_S,
            predict_horizon_s: cv2x_ukf_track::tracker::DEFAULT_PREDICT_HORIZON_S,
            plausibility: Some(Plausibility::default()),
        }
    }
}

/// Whether `s` is finite with a positive-definite covariance.
fn positive_definite(s: &State) -> bool {
    s.x.iter().chain(s.P.iter()).all(|v| v.is_finite()) && s.P.cholesky().is_some()
}

/// The filter's state: `[x, vₓ, y, v_y]` (the order of Eq. 22) and its covariance.
#[derive(Debug, Clone, Copy)]
struct State {
    time_s: f64,
    x: Vector4<f64>,
    P: Matrix4<f64>,
}

/// EKF tracking on raw RSS (Table III "LS-EKF"); a [`Tracker`].
///
/// State $[x, v_x, y, v_y]^T$ (Eq. 22) with the constant-velocity model
/// $x \leftarrow x + v_x\Delta t$, $y \leftarrow y + v_y\Delta t$ (Eq. 23–24), Δt from
/// the timestamps, and the white-noise-acceleration process noise
/// $Q = \sigma_a^2 \begin{bmatrix}\Delta t^4/4 & \Delta t^3/2\\ \Delta t^3/2 & \Delta t^2\end{bmatrix}$
/// per axis. The observation is the epoch's raw RSS vector, of whatever length the
/// epoch has, with the path-loss model of Eq. 1 (each reading its own P0, γᵢ, d0):
///
/// $$h_i(\theta) = P_{0,i} - 10\gamma_i\log_{10}\frac{\|\theta-\phi_i\|}{d_0},\qquad
/// \frac{\partial h_i}{\partial\theta} = -\frac{10\gamma_i}{\ln 10}\frac{(\theta-\phi_i)^T}{\|\theta-\phi_i\|^2},$$
///
/// $R = \operatorname{diag}(\max(\sigma_i, \sigma_{\min})^2)$. The track starts at the
/// first epoch an [`LsTs`] fix succeeds on (position from the fix, velocity zero, the
/// configured initial spreads; that estimate is flagged
/// [`EstimateFlags::INITIALISED`]). Epochs with fewer than
/// [`LsEkfConfig::min_update_readings`] readings are predictions, flagged
/// [`EstimateFlags::PREDICT_ONLY`]. The distance in the Jacobian is kept ≥ d0 (Eq. 1 does
/// not hold closer, and this keeps H finite when the state passes an RSU).
///
/// **Innovation gate and restart** ([`LsEkfConfig::gate`], on by default): an update whose
/// normalised innovation squared νᵀS⁻¹ν exceeds the χ²(N) quantile of
/// [`InnovationGate::probability`] (0.999) is not applied — the estimate is the
/// prediction, flagged [`EstimateFlags::GATED`] | [`EstimateFlags::PREDICT_ONLY`] — and
/// after [`InnovationGate::reinitialise_after`] (5) consecutive gated updates the track
/// restarts from that epoch's LS fix, flagged [`EstimateFlags::INITIALISED`] (if the fix
/// fails, the next epoch tries again). This is part of the method as configured here, not
/// of the cited paper: linearised around a prediction far from the truth (a bad first fix,
/// or a track that slid to a wrong solution), the EKF's gain can push the state further
/// off, and the plain filter has no way back — in environment (i) it started from a
/// Gauss–Newton fix 4.4 km off and never recovered. `gate: None` is the plain EKF.
/// [`LsEkf::last_nis`] reports the statistic.
///
/// At high speed with Δt = 0.1 s the linearisation of the log-distance model around a
/// poor prediction can still lose the track for a while (the paper's Table III reports
/// LS-EKF degrading at 100 km/h); the gate bounds how long.
///
/// # Units
/// Metres, seconds, dBm.
///
/// # Errors
/// [`Error::Model`] ([`TimeReversed`](cv2x_rss_model::Error::TimeReversed)) for an epoch earlier than the previous one; before the track
/// starts, the errors of [`LsTs`] (the epoch cannot initialise it); [`Error::Model`] for a
/// non-finite reading; [`Error::Numerical`] if the innovation covariance is not positive
/// definite or the state stops being finite (the track is then reset). A failed step
/// leaves the state as it was.
///
/// # Reference
/// M. Page, T. L. Wickramarathne, "Enhanced situational awareness with signals of
/// opportunity: RSS-based localization and tracking", Proc. IEEE Intell. Transp. Syst.
/// Conf. (ITSC), 3833–3838, 2019 — the paper's `[page2019enhanced]`; complexity
/// O(D^2.4 + D'^2) (§VI).
///
/// # Examples
/// ```
/// use cv2x_baselines::{LsEkf, LsEkfConfig};
/// use cv2x_rss_model::Tracker;
/// let mut ekf = LsEkf::new(LsEkfConfig::default())?;
/// assert_eq!(ekf.method(), cv2x_rss_model::MethodId::LsEkf);
/// ekf.reset();
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct LsEkf {
    config: LsEkfConfig,
    init: LsTs,
    state: Option<State>,
    /// χ² thresholds of the gate for 1, 2, … degrees of freedom (the common epoch sizes;
    /// larger ones are computed when needed).
    thresholds: Vec<f64>,
    /// Consecutive gated updates so far.
    gated: usize,
    /// The NIS of the last update (applied or gated) and its degrees of freedom.
    last_nis: Option<(f64, usize)>,
    /// The instant of the last applied update or (re)start.
    last_update_s: Option<f64>,
    /// The track was dropped (gap, covariance): the next start is a restart.
    restart_pending: bool,
}

/// Degrees of freedom whose gate thresholds are computed up front.
const CACHED_DOF: usize = 8;

impl LsEkf {
    /// The Table III name.
    pub const ID: MethodId = MethodId::LsEkf;

    /// An LS-EKF tracker with no track yet.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming `accel_sigma_mps2` (finite, ≥ 0),
    /// `initial_position_sigma_m`, `initial_speed_sigma_mps`, `min_rss_sigma_db` (finite and
    /// positive), `min_update_readings` (≥ 1), `gate.probability` (in (0, 1)),
    /// `gate.reinitialise_after` (≥ 1) or a field of `init`.
    pub fn new(config: LsEkfConfig) -> Result<Self> {
        non_negative("accel_sigma_mps2", config.accel_sigma_mps2)?;
        positive("initial_position_sigma_m", config.initial_position_sigma_m)?;
        positive("initial_speed_sigma_mps", config.initial_speed_sigma_mps)?;
        positive("min_rss_sigma_db", config.min_rss_sigma_db)?;
        at_least_one("min_update_readings", config.min_update_readings)?;
        let mut thresholds = Vec::new();
        if let Some(g) = config.gate {
            cv2x_rss_model::param::open_probability("gate.probability", g.probability)?;
            at_least_one("gate.reinitialise_after", g.reinitialise_after)?;
            for dof in 1..=CACHED_DOF {
                thresholds.push(cv2x_ukf_track::chi2::chi2_quantile(g.probability, dof)?);
            }
        }
        positive_or_infinite("max_gap_s", config.max_gap_s)?;
        positive_or_infinite("predict_horizon_s", config.predict_horizon_s)?;
        if let Some(check) = &config.plausibility {
            check.validate()?;
        }
        Ok(LsEkf {
            config,
            init: LsTs::new(config.init)?,
            state: None,
            thresholds,
            gated: 0,
            last_nis: None,
            last_update_s: None,
            restart_pending: false,
        })
    }

    /// The normalised innovation squared νᵀS⁻¹ν of the last measurement update (applied
    /// or gated) and its degrees of freedom (the number of readings); `None` before the
    /// first update or after a (re)start. A consistent filter's NIS is χ²(N)-distributed.
    pub fn last_nis(&self) -> Option<(f64, usize)> {
        self.last_nis
    }

    /// The gate's NIS threshold for `dof` degrees of freedom.
    fn threshold(&self, gate: &InnovationGate, dof: usize) -> Result<f64> {
        match self.thresholds.get(dof.wrapping_sub(1)) {
            Some(t) => Ok(*t),
            None => Ok(cv2x_ukf_track::chi2::chi2_quantile(gate.probability, dof)?),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &LsEkfConfig {
        &self.config
    }

    fn estimate_of(&self, s: &State, flags: EstimateFlags) -> Estimate {
        let mut e = Estimate::fix(s.time_s, cv2x_rss_model::Position::new(s.x[0], s.x[2]), Self::ID);
        e.covariance = Some(Matrix2::new(s.P[(0, 0)], s.P[(0, 2)], s.P[(2, 0)], s.P[(2, 2)]));
        e.flags = flags;
        e
    }

    fn initialise(&mut self, epoch: &Epoch) -> Result<Estimate> {
        let fix = self.init.estimate(epoch)?;
        if let Some(check) = &self.config.plausibility
            && !check.is_plausible(epoch, &fix.position)
        {
            return Err(cv2x_ukf_track::Error::NoFixYet { time_s: epoch.time_s }.into());
        }
        let (sp, sv) = (self.config.initial_position_sigma_m, self.config.initial_speed_sigma_mps);
        let s = State {
            time_s: epoch.time_s,
            x: Vector4::new(fix.position.x, 0.0, fix.position.y, 0.0),
            P: Matrix4::from_diagonal(&Vector4::new(sp * sp, sv * sv, sp * sp, sv * sv)),
        };
        self.state = Some(s);
        self.gated = 0;
        self.last_nis = None;
        self.last_update_s = Some(epoch.time_s);
        let restarted =
            if std::mem::take(&mut self.restart_pending) { EstimateFlags::RESTARTED } else { EstimateFlags::empty() };
        Ok(self.estimate_of(&s, EstimateFlags::INITIALISED | restarted | (fix.flags & EstimateFlags::NOT_CONVERGED)))
    }

    /// Drops the track (a gap, a covariance that is not positive definite) and tries to
    /// restart it from `epoch`'s LS fix.
    fn restart(&mut self, epoch: &Epoch) -> Result<Estimate> {
        self.state = None;
        self.gated = 0;
        self.last_nis = None;
        self.last_update_s = None;
        self.restart_pending = true;
        self.initialise(epoch)
    }

    /// The predicted estimate `s` with `flags`, or the prediction-horizon error.
    fn prediction(&self, s: &State, flags: EstimateFlags) -> Result<Estimate> {
        if let Some(t1) = self.last_update_s
            && s.time_s - t1 > self.config.predict_horizon_s
        {
            return Err(cv2x_ukf_track::Error::PredictionHorizon {
                time_s: s.time_s,
                since_fix_s: s.time_s - t1,
                horizon_s: self.config.predict_horizon_s,
            }
            .into());
        }
        Ok(self.estimate_of(s, flags))
    }

    fn predict(&self, s: &State, time_s: f64) -> State {
        let dt = time_s - s.time_s;
        // The project's one CV model, the same acceleration σ on both axes.
        let F = cv2x_rss_model::motion::cv_transition(dt);
        let block = cv2x_rss_model::motion::dwna_axis_block(self.config.accel_sigma_mps2, dt);
        let Q = cv2x_rss_model::motion::per_axis(&block, &block);
        State { time_s, x: F * s.x, P: F * s.P * F.transpose() + Q }
    }

    /// The measurement update and its NIS.
    fn update(&self, s: &State, epoch: &Epoch) -> Result<(State, f64)> {
        let n = epoch.observations.len();
        let mut H = DMatrix::zeros(n, 4);
        let mut innovation = DVector::zeros(n);
        let mut R = DMatrix::zeros(n, n);
        for (i, o) in epoch.observations.iter().enumerate() {
            let pl = &o.path_loss;
            let v = nalgebra::Vector2::new(s.x[0] - o.rsu_position.x, s.x[2] - o.rsu_position.y);
            let d2 = v.norm_squared().max(pl.d0_m() * pl.d0_m());
            let h = pl.p0_dbm() - 5.0 * pl.exponent() * (d2 / (pl.d0_m() * pl.d0_m())).log10();
            let g = -10.0 * pl.exponent() / std::f64::consts::LN_10 / d2;
            H[(i, 0)] = g * v.x;
            H[(i, 2)] = g * v.y;
            innovation[i] = o.rssi_dbm - h;
            R[(i, i)] = pl.sigma_db().max(self.config.min_rss_sigma_db).powi(2);
        }
        let P = DMatrix::from_column_slice(4, 4, s.P.as_slice());
        let S = &H * &P * H.transpose() + &R;
        let numerical = Error::Numerical { method: Self::ID, reason: "innovation covariance not positive definite" };
        let chol = S.cholesky().ok_or(numerical)?;
        let nis = innovation.dot(&chol.solve(&innovation));
        // K = P Hᵀ S⁻¹, via the Cholesky factor (S symmetric positive definite).
        let K = chol.solve(&(&H * &P)).transpose();
        let x = DVector::from_column_slice(s.x.as_slice()) + &K * innovation;
        // Joseph form: keeps P symmetric positive semidefinite under rounding.
        let I_KH = DMatrix::identity(4, 4) - &K * &H;
        let P = &I_KH * P * I_KH.transpose() + &K * R * K.transpose();
        let out = State {
            time_s: s.time_s,
            x: Vector4::from_column_slice(x.as_slice()),
            P: Matrix4::from_column_slice(P.as_slice()),
        };
        if nis.is_finite() && out.x.iter().chain(out.P.iter()).all(|v| v.is_finite()) {
            Ok((out, nis))
        } else {
            Err(Error::Numerical { method: Self::ID, reason: "the state stopped being finite" })
        }
    }
}

impl Tracker for LsEkf {
    type Error = Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        if !epoch.time_s.is_finite() {
            return Err(cv2x_rss_model::Error::NonFinite { name: "time_s" }.into());
        }
        let Some(prev) = self.state else {
            return self.initialise(epoch);
        };
        if epoch.time_s < prev.time_s {
            return Err(cv2x_rss_model::Error::TimeReversed { previous_s: prev.time_s, time_s: epoch.time_s }.into());
        }
        // A gap longer than the limit: restart instead of predicting across it.
        if self.last_update_s.is_some_and(|t1| epoch.time_s - t1 > self.config.max_gap_s) {
            return self.restart(epoch);
        }
        let predicted = self.predict(&prev, epoch.time_s);
        if !positive_definite(&predicted) {
            return self.restart(epoch);
        }
        if epoch.observations.len() < self.config.min_update_readings {
            self.state = Some(predicted);
            return self.prediction(&predicted, EstimateFlags::PREDICT_ONLY);
        }
        epoch.require(self.config.min_update_readings)?;
        match self.update(&predicted, epoch) {
            Ok((s, nis)) => {
                let dof = epoch.observations.len();
                self.last_nis = Some((nis, dof));
                if let Some(gate) = self.config.gate
                    && nis > self.threshold(&gate, dof)?
                {
                    self.gated += 1;
                    if self.gated >= gate.reinitialise_after {
                        // The track is lost: restart it from this epoch's LS fix. If the
                        // fix fails, keep predicting and try again at the next epoch.
                        if let Ok(estimate) = self.initialise(epoch) {
                            return Ok(estimate);
                        }
                    }
                    self.state = Some(predicted);
                    return self.prediction(&predicted, EstimateFlags::GATED | EstimateFlags::PREDICT_ONLY);
                }
                if !positive_definite(&s) {
                    return self.restart(epoch);
                }
                self.gated = 0;
                self.state = Some(s);
                self.last_update_s = Some(epoch.time_s);
                Ok(self.estimate_of(&s, EstimateFlags::empty()))
            }
            // An innovation covariance that cannot be factored, a state that stopped
            // being finite: the track is reset, never propagated.
            Err(Error::Numerical { .. }) => self.restart(epoch),
            Err(e) => Err(e),
        }
    }

    fn reset(&mut self) {
        self.state = None;
        self.gated = 0;
        self.last_nis = None;
        self.last_update_s = None;
        self.restart_pending = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{noise_free_epoch, noisy_epoch, rng};
    use cv2x_rss_model::Position;

    const RSUS: [(f64, f64); 6] = [(0.0, -1.0), (60.0, -1.0), (120.0, -1.0), (30.0, 15.0), (90.0, 15.0), (150.0, 15.0)];

    /// The three RSUs nearest to `p`, in id order.
    fn nearest3(p: &Position) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = RSUS.to_vec();
        v.sort_by(|a, b| {
            let da = (a.0 - p.x).hypot(a.1 - p.y);
            let db = (b.0 - p.x).hypot(b.1 - p.y);
            da.total_cmp(&db)
        });
        v.truncate(3);
        v
    }

    #[test]
    fn noise_free_constant_velocity_track_converges_to_the_truth() {
        let mut ekf = LsEkf::new(LsEkfConfig::default()).unwrap();
        let mut last = None;
        for k in 0..150 {
            let t = 0.1 * f64::from(k);
            let truth = Position::new(10.0 + 7.0 * t, 5.25);
            let mut e = noise_free_epoch(&nearest3(&truth), truth, 3.0);
            e.time_s = t;
            let est = ekf.step(&e).unwrap();
            if k == 0 {
                assert!(est.flags.contains(EstimateFlags::INITIALISED));
            }
            last = Some((est, truth));
        }
        let (est, truth) = last.unwrap();
        assert!(nalgebra::distance(&est.position, &truth) < 0.05, "{} vs {truth}", est.position);
    }

    #[test]
    fn short_epochs_are_predictions_and_time_must_not_go_back() {
        let mut ekf = LsEkf::new(LsEkfConfig::default()).unwrap();
        let truth = Position::new(40.0, 5.0);
        let e = noise_free_epoch(&nearest3(&truth), truth, 3.0);
        ekf.step(&e).unwrap();
        let mut short = e.clone();
        short.observations.truncate(2);
        short.time_s = 0.1;
        let p = ekf.step(&short).unwrap();
        assert!(p.flags.contains(EstimateFlags::PREDICT_ONLY));
        let mut back = e.clone();
        back.time_s = 0.05;
        assert!(matches!(ekf.step(&back), Err(Error::Model(cv2x_rss_model::Error::TimeReversed { .. }))));
        ekf.reset();
        assert!(ekf.step(&back).unwrap().flags.contains(EstimateFlags::INITIALISED));
    }

    #[test]
    fn filtering_beats_the_per_snapshot_ls_fix_on_a_slow_track() {
        // A correct motion model fuses many epochs, so after the transient the filter
        // must be more accurate than the single-epoch LS-TS fixes it started from.
        let model = crate::test_support::model(3.0);
        let mut r = rng(8);
        let mut ekf = LsEkf::new(LsEkfConfig::default()).unwrap();
        let ls = LsTs::default();
        let (mut se_ekf, mut se_ls, mut n) = (0.0, 0.0, 0);
        for k in 0..300 {
            let t = 0.1 * f64::from(k);
            let truth = Position::new(5.0 + 25.0 / 3.6 * t * 0.6, 5.25);
            let mut e = noisy_epoch(&nearest3(&truth), truth, &model, &mut r);
            e.time_s = t;
            let est = ekf.step(&e).unwrap();
            if k >= 50 {
                se_ekf += (est.position - truth).norm_squared();
                se_ls += (ls.estimate(&e).unwrap().position - truth).norm_squared();
                n += 1;
            }
        }
        let (rmse_ekf, rmse_ls) = ((se_ekf / f64::from(n)).sqrt(), (se_ls / f64::from(n)).sqrt());
        assert!(rmse_ekf < 0.7 * rmse_ls, "EKF {rmse_ekf} vs LS {rmse_ls}");
    }

    /// A 25 km/h drive along y = 5.25 m from x = 30 m (σ = 2 dB, γ = 3, 10 Hz) whose first
    /// epoch carries the readings of a vehicle at (30, 200) instead: the track starts from
    /// an LS fix about 195 m off, as it did in environment (i) from a diverged Gauss–Newton
    /// fix. Returns the estimates and truths of steps 0..300.
    fn run_from_a_wrong_start(config: LsEkfConfig) -> Vec<(Estimate, Position)> {
        let model = crate::test_support::model(3.0);
        let mut r = rng(11);
        let mut ekf = LsEkf::new(config).unwrap();
        (0..300)
            .map(|k| {
                let t = 0.1 * f64::from(k);
                let truth = Position::new(30.0 + 25.0 / 3.6 * t, 5.25);
                let mut e = if k == 0 {
                    noise_free_epoch(&nearest3(&truth), Position::new(30.0, 200.0), 3.0)
                } else {
                    noisy_epoch(&nearest3(&truth), truth, &model, &mut r)
                };
                e.time_s = t;
                (ekf.step(&e).unwrap(), truth)
            })
            .collect()
    }

    #[test]
    fn a_track_started_from_a_wrong_fix_is_gated_then_restarted() {
        let gate = InnovationGate::default();
        let out = run_from_a_wrong_start(LsEkfConfig::default());
        let err = |k: usize| nalgebra::distance(&out[k].0.position, &out[k].1);
        assert!(out[0].0.flags.contains(EstimateFlags::INITIALISED) && err(0) > 150.0);
        // Readings 25 dB stronger than the wrong state predicts: NIS in the hundreds
        // against χ²₃(0.999) = 16.3. The first k − 1 are gated (the state is the
        // prediction), the k-th restarts the track from that epoch's LS fix.
        for (k, (e, _)) in out.iter().enumerate().take(gate.reinitialise_after).skip(1) {
            assert_eq!(e.flags, EstimateFlags::GATED | EstimateFlags::PREDICT_ONLY, "step {k}");
        }
        let k = gate.reinitialise_after;
        assert!(out[k].0.flags.contains(EstimateFlags::INITIALISED), "step {k}: {:?}", out[k].0.flags);
        assert!(err(k) < 30.0, "restart {} m off", err(k));
        // From then on a normal track: after 3 s it never leaves the neighbourhood of the
        // RSUs it hears (half an RSU spacing), and fusing the epochs of this
        // constant-velocity drive it beats the single-epoch Cramér–Rao bound, which no
        // per-snapshot fix can.
        let tail: Vec<f64> = (30..out.len()).map(err).collect();
        assert!(tail.iter().all(|e| *e < 30.0), "max {}", tail.iter().copied().fold(0.0, f64::max));
        let rmse = (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt();
        let model = crate::test_support::model(3.0);
        let crlb_mse = out[30..]
            .iter()
            .map(|(_, truth)| {
                let rsus: Vec<Position> = nearest3(truth).iter().map(|&(x, y)| Position::new(x, y)).collect();
                cv2x_rss_model::bounds::crlb_for_rsus(*truth, &rsus, &model).unwrap().mse_m2()
            })
            .sum::<f64>()
            / tail.len() as f64;
        assert!(rmse < crlb_mse.sqrt(), "EKF {rmse} vs single-epoch √CRLB {}", crlb_mse.sqrt());
    }

    /// A noise-free epoch at `t` of a vehicle at `truth`, hearing its three nearest RSUs
    /// (or only two).
    fn epoch_at_time(t: f64, truth: Position, readings: usize) -> Epoch {
        let mut e = noise_free_epoch(&nearest3(&truth), truth, 3.0);
        e.observations.truncate(readings);
        e.time_s = t;
        e
    }

    #[test]
    fn a_one_day_gap_restarts_the_track_from_the_next_ls_fix() {
        const DAY: f64 = 86_400.0;
        let before = |t: f64| Position::new(10.0 + 7.0 * t, 5.25);
        for gap in [DAY, 1e12] {
            let mut ekf = LsEkf::new(LsEkfConfig::default()).unwrap();
            for k in 0..50 {
                let t = 0.1 * f64::from(k);
                ekf.step(&epoch_at_time(t, before(t), 3)).unwrap();
            }
            for k in 0..30 {
                let t = gap + 0.1 * f64::from(k);
                let truth = Position::new(140.0 - 7.0 * (t - gap), 5.25);
                let e = ekf.step(&epoch_at_time(t, truth, 3)).unwrap();
                assert_eq!(k == 0, e.flags.contains(EstimateFlags::RESTARTED | EstimateFlags::INITIALISED), "{k}");
                let err = nalgebra::distance(&e.position, &truth);
                assert!(err < 5.0, "gap {gap} step {k}: {} is {err} m off", e.position);
                let c = e.covariance.unwrap();
                assert!(c[(0, 0)] > 0.0 && c[(0, 0)] * c[(1, 1)] > c[(0, 1)] * c[(1, 0)] && c[(0, 0)] < 100.0);
            }
        }
    }

    #[test]
    fn predict_only_output_ends_at_the_horizon() {
        let truth = |t: f64| Position::new(10.0 + 7.0 * t, 5.25);
        let config = LsEkfConfig::default();
        let mut ekf = LsEkf::new(config).unwrap();
        for k in 0..30 {
            let t = 0.1 * f64::from(k);
            ekf.step(&epoch_at_time(t, truth(t), 3)).unwrap();
        }
        let last = 2.9;
        for k in 30..150 {
            let t = 0.1 * f64::from(k);
            match ekf.step(&epoch_at_time(t, truth(t), 2)) {
                Ok(e) => {
                    assert!(t - last <= config.predict_horizon_s + 1e-9, "a prediction at {t}");
                    assert!(e.flags.contains(EstimateFlags::PREDICT_ONLY));
                }
                Err(Error::Track(cv2x_ukf_track::Error::PredictionHorizon { since_fix_s, .. })) => {
                    assert!(since_fix_s > config.predict_horizon_s && since_fix_s <= config.max_gap_s + 1e-9);
                }
                // After the gap limit the track is dropped; two readings cannot restart it.
                Err(Error::Model(cv2x_rss_model::Error::TooFewReadings { .. })) => {
                    assert!(t - last > config.max_gap_s, "dropped at {t}");
                }
                Err(e) => panic!("at {t}: {e}"),
            }
        }
        let e = ekf.step(&epoch_at_time(15.0, truth(15.0), 3)).unwrap();
        assert!(e.flags.contains(EstimateFlags::RESTARTED | EstimateFlags::INITIALISED), "{:?}", e.flags);
        assert!(nalgebra::distance(&e.position, &truth(15.0)) < 1.0);
    }

    #[test]
    fn an_implausible_ls_fix_does_not_start_the_track() {
        // A check so strict that no LS fix passes (1 m from an RSU): no track starts.
        let strict = Plausibility { max_range_m: 1.0, hull_margin_m: 1.0 };
        let mut ekf = LsEkf::new(LsEkfConfig { plausibility: Some(strict), ..LsEkfConfig::default() }).unwrap();
        let truth = Position::new(40.0, 5.25);
        assert!(matches!(
            ekf.step(&epoch_at_time(0.0, truth, 3)),
            Err(Error::Track(cv2x_ukf_track::Error::NoFixYet { .. }))
        ));
        // The default check lets the fix on the road start it.
        let mut ekf = LsEkf::new(LsEkfConfig::default()).unwrap();
        assert!(ekf.step(&epoch_at_time(0.0, truth, 3)).unwrap().flags.contains(EstimateFlags::INITIALISED));
        for (name, config) in [
            ("max_gap_s", LsEkfConfig { max_gap_s: 0.0, ..LsEkfConfig::default() }),
            ("predict_horizon_s", LsEkfConfig { predict_horizon_s: f64::NAN, ..LsEkfConfig::default() }),
        ] {
            assert!(matches!(
                LsEkf::new(config),
                Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: n, .. })) if n == name
            ));
        }
    }

    #[test]
    fn invalid_configuration_is_rejected_by_name() {
        let bad = LsEkfConfig { min_rss_sigma_db: 0.0, ..LsEkfConfig::default() };
        assert!(matches!(
            LsEkf::new(bad),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "min_rss_sigma_db", .. }))
        ));
        let bad = LsEkfConfig { accel_sigma_mps2: -1.0, ..LsEkfConfig::default() };
        assert!(matches!(
            LsEkf::new(bad),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "accel_sigma_mps2", .. }))
        ));
        for p in [0.0, 1.0, f64::NAN] {
            let bad = LsEkfConfig {
                gate: Some(InnovationGate { probability: p, ..InnovationGate::default() }),
                ..LsEkfConfig::default()
            };
            assert!(matches!(
                LsEkf::new(bad),
                Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "gate.probability", .. }))
            ));
        }
        let bad = LsEkfConfig {
            gate: Some(InnovationGate { reinitialise_after: 0, ..InnovationGate::default() }),
            ..LsEkfConfig::default()
        };
        assert!(matches!(
            LsEkf::new(bad),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "gate.reinitialise_after", .. }))
        ));
    }
}
