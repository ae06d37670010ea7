//! The posterior Cramér–Rao bound that matches the information the tracker uses: the
//! same motion model (DWNA, [`RssTrackConfig::accel_sigma_mps2`]), the same prior at the
//! same start (the first epoch with three readings), the same readings (every epoch
//! with at least [`RssTrackConfig::min_readings`], not only the locatable ones), and the
//! unknown power offset as a fifth state when the tracker estimates it.
//!
//! It is Tichavský's recursion in the form of `cv2x_rss_model::bounds`
//! ($J_{k+1} = (F J_k^{-1} F^\top + Q)^{-1} + \sum_i \nabla\mu_i\nabla\mu_i^\top/\sigma_i^2$,
//! the gradients of Eq. 1 at the true position), extended by the offset b with
//! $\partial\mu_i/\partial b = 1$. The models of the epochs given to it are the ones the
//! bound assumes known: pass epochs resolved with the **true** deployment for the bound
//! of a tracker that knew every γᵢ. With four states and `min_readings = 3` it is
//! exactly [`cv2x_rss_model::bounds::track_posterior_crb`] (tested).
//!
//! # With a road
//! When the tracker aligns its motion to a road
//! ([`RssTrackConfig::align_to_road`] with a [`RssTrackConfig::road`]), so does the bound,
//! with exactly the tracker's matrices: the process noise of each step is
//! [`process_noise_along`] with the road's direction at the **true** position at the
//! step's end (the tracker takes it at its predicted position, the estimate of that
//! point), and the start prior's velocity block is rotated to the road's direction at
//! the true start position (the tracker: at its start fix). The recursion stays the
//! linear-Gaussian one, with the tracker's road-following transition
//! ([`road_transition`]) whose turn is the road's between the true positions of the step's
//! two ends (the tracker: between its position and its constant-velocity prediction); the
//! information carried by the dependence of F and Q on the position
//! (terms in ∂F/∂x and ∂Q/∂x) is left out; on a straight road it is zero, on a curve of radius
//! ρ the direction changes by Δs/ρ over a step of length Δs (2.8 m at 100 km/h and
//! Δt = 0.1 s: 0.5° on ρ = 300 m). Rotating the whole world rotates every matrix of the
//! recursion alike, so the bound's trace does not depend on the frame (tested).
//!
//! # Under correlated shadowing
//! [`matching_shadowed_pcrb`] is the same bound — the same schedule of start, steps and
//! measured epochs, the same transition, process noise, start prior, offset state and
//! gradients, shared with [`matching_pcrb`] — with the shadowing of each heard link as
//! a Gauss–Markov state, in the covariance form of
//! [`cv2x_rss_model::bounds::ShadowedPcrb`] (Gudmundson 1991).
//!
//! # Reference
//! Tichavský, Muravchik & Nehorai, IEEE TSP 46(5), 1998; with the unknown-P0 nuisance
//! information of `cv2x_rss_model::bounds` (Patwari et al. 2003); Gudmundson,
//! Electronics Letters 27(23), 1991.
#![allow(non_snake_case)]

use cv2x_rss_model::bounds::{GaussMarkovShadowing, ShadowedPcrb, ShadowedReading, last_uses};
use cv2x_rss_model::{Epoch, Error, Position, Result};
use nalgebra::{DMatrix, DVector, Matrix2, SMatrix, SVector};

use crate::config::RssTrackConfig;
use crate::filter::positive_definite;
use crate::model::{OFFSET, has_offset, linearise, process_noise_along, road_transition, turn_between};

/// The bound at one epoch.
///
/// # Units
/// m².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundStep {
    /// The epoch's time (s).
    pub time_s: f64,
    /// The bound on the position error covariance (m²).
    pub position_bound: Matrix2<f64>,
    /// Whether the epoch's readings contributed.
    pub measured: bool,
}

impl BoundStep {
    /// The bound on the position mean-square error (m²).
    pub fn mse_m2(&self) -> f64 {
        self.position_bound.trace()
    }
}

/// The matching posterior CRB along one vehicle's epochs (module docs): `None` before
/// the first epoch with three readings, where the tracker has no estimate either.
///
/// # Errors
/// [`Error::InvalidParameter`] (name `truth`) if `truth` and `epochs` differ in length,
/// (name `time_s`) for epoch times that are not finite and non-decreasing; as
/// [`RssTrackConfig::validate`]; [`Error::InvalidParameter`] (`sigma_db`) for a model
/// with σ = 0; [`Error::SingularInformation`] on a numerical failure.
///
/// # Units
/// Positions in m, times in s.
pub fn matching_pcrb(epochs: &[Epoch], truth: &[Position], config: &RssTrackConfig) -> Result<Vec<Option<BoundStep>>> {
    check_inputs(epochs, truth, config)?;
    if config.power_offset.is_some() { run::<5>(epochs, truth, config) } else { run::<4>(epochs, truth, config) }
}

/// [`matching_pcrb`] for a track started from a known state
/// ([`crate::RssTracker::start_from`]): the recursion starts from `prior`'s covariance
/// at its time (the offset's from `prior.offset_db`, else the configured prior, as the
/// tracker does) instead of the cold start's prior at the first epoch with three
/// readings, and every epoch has a bound. For a truth drawn from that prior and the
/// tracker's models it is a lower bound of the mean-square error at every epoch (the
/// Bayesian CRB; Tichavský, Muravchik & Nehorai 1998).
///
/// # Errors
/// As [`matching_pcrb`]; as [`crate::RssTracker::start_from`] for the prior, and
/// [`Error::InvalidParameter`] (`prior time_s`) for a prior after the first epoch.
///
/// # Units
/// Positions in m, times in s.
pub fn matching_pcrb_from(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    prior: &crate::TrackPrior,
) -> Result<Vec<Option<BoundStep>>> {
    check_inputs(epochs, truth, config)?;
    if let Some(first) = epochs.first()
        && prior.time_s > first.time_s
    {
        return Err(Error::invalid(
            "prior time_s",
            prior.time_s,
            "the known start must hold at or before the first epoch",
        ));
    }
    let sigma = config.power_offset.map(|b| b.prior_sigma_db);
    if config.power_offset.is_some() {
        let g = prior.gaussian::<5>(sigma)?;
        run_from::<5>(epochs, truth, config, Some((prior.time_s, g.P)))
    } else {
        let g = prior.gaussian::<4>(sigma)?;
        run_from::<4>(epochs, truth, config, Some((prior.time_s, g.P)))
    }
}

fn run<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
) -> Result<Vec<Option<BoundStep>>> {
    run_from::<D>(epochs, truth, config, None)
}

fn run_from<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    known: Option<(f64, SMatrix<f64, D, D>)>,
) -> Result<Vec<Option<BoundStep>>> {
    Ok(forward_from::<D>(epochs, truth, config, known)?
        .into_iter()
        .map(|s| s.map(|(time_s, b, measured)| BoundStep { time_s, position_bound: position_block(&b), measured }))
        .collect())
}

/// The checks every matching bound makes first: valid settings, one true position per
/// epoch.
fn check_inputs(epochs: &[Epoch], truth: &[Position], config: &RssTrackConfig) -> Result<()> {
    config.validate()?;
    if truth.len() != epochs.len() {
        return Err(Error::invalid("truth", truth.len() as f64, "need exactly one true position per epoch"));
    }
    Ok(())
}

/// What the matching bound does at one epoch: the shared schedule of [`forward`] and
/// [`shadowed`], so that the two bounds start, step and measure at the same epochs.
#[derive(Debug, Clone, Copy)]
struct Visit {
    /// The epoch's time (s) and true position.
    time_s: f64,
    p: Position,
    /// `None`: the track starts here (the first epoch with three readings); else the
    /// step from the previous visited epoch: its Δt and true position.
    from: Option<(f64, Position)>,
    /// Whether the epoch's readings are used (at least `min_readings`).
    measured: bool,
}

/// The schedule of the matching bound: `None` before the start epoch, then one
/// [`Visit`] per epoch.
fn schedule(epochs: &[Epoch], truth: &[Position], config: &RssTrackConfig) -> Result<Vec<Option<Visit>>> {
    schedule_from(epochs, truth, config, None)
}

/// [`schedule`] for a track started from a known state at `known_s` (s) instead of
/// the first locatable epoch: every epoch is visited, the first one from the prior
/// (its step from `known_s`, from the first epoch's true position: the prior's own true
/// position is not known, and it enters the step only through the road's turn).
fn schedule_from(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    known_s: Option<f64>,
) -> Result<Vec<Option<Visit>>> {
    // The previous epoch with a bound (or the known start): its time and true position.
    let mut previous: Option<(f64, Position)> = match (known_s, truth.first()) {
        (Some(t), Some(&p)) => Some((t, p)),
        _ => None,
    };
    let mut out = Vec::with_capacity(epochs.len());
    for (epoch, &p) in epochs.iter().zip(truth) {
        let t = epoch.time_s;
        if !t.is_finite() || previous.is_some_and(|(q, _)| t < q) {
            return Err(Error::invalid("time_s", t, "epoch times must be finite and non-decreasing"));
        }
        let from = match previous {
            Some((q, from)) => Some((t - q, from)),
            None if epoch.is_locatable() => None,
            None => {
                out.push(None);
                continue;
            }
        };
        previous = Some((t, p));
        out.push(Some(Visit { time_s: t, p, from, measured: epoch.observations.len() >= config.min_readings }));
    }
    Ok(out)
}

/// The filtering recursion: per epoch, its time, the full state bound and whether its
/// readings contributed (`None` before the start epoch).
#[allow(clippy::type_complexity)]
fn forward<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
) -> Result<Vec<Option<(f64, SMatrix<f64, D, D>, bool)>>> {
    forward_from::<D>(epochs, truth, config, None)
}

/// [`forward`] from a known start: its time and covariance (the bound's first state
/// is the prior's, predicted to the first epoch).
#[allow(clippy::type_complexity)]
fn forward_from<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    known: Option<(f64, SMatrix<f64, D, D>)>,
) -> Result<Vec<Option<(f64, SMatrix<f64, D, D>, bool)>>> {
    let drift = config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s);
    let mut bound: Option<SMatrix<f64, D, D>> = known.map(|k| k.1);
    let mut out = Vec::with_capacity(epochs.len());
    for (epoch, visit) in epochs.iter().zip(schedule_from(epochs, truth, config, known.map(|k| k.0))?) {
        let Some(Visit { time_s: t, p, from, measured }) = visit else {
            out.push(None);
            continue;
        };
        let predicted = match (bound, from) {
            (Some(b), Some((dt, from))) => {
                let F = step_transition::<D>(config, dt, from, p);
                F * b * F.transpose() + step_noise::<D>(config, dt, p, drift)
            }
            _ => start_covariance::<D>(config, p),
        };
        let b = if measured {
            let mut J = positive_definite(&predicted).ok_or(Error::SingularInformation)?.inverse();
            J += measurement_information::<D>(epoch, p)?;
            positive_definite(&J).ok_or(Error::SingularInformation)?.inverse()
        } else {
            predicted
        };
        let b = (b + b.transpose()) * 0.5;
        bound = Some(b);
        out.push(Some((t, b, measured)));
    }
    Ok(out)
}

/// The state `[x, 0, y, 0(, 0)]` at the true position `p`: where the readings'
/// gradients are evaluated (they depend on the position only).
fn truth_state<const D: usize>(p: Position) -> SVector<f64, D> {
    let mut x = SVector::<f64, D>::zeros();
    x[0] = p.x;
    x[2] = p.y;
    x
}

/// The information of one epoch's readings about the state at the true position:
/// Σᵢ ∇μᵢ∇μᵢᵀ/σᵢ² (Eq. 1's gradients, ∂μᵢ/∂b = 1 with the offset state).
fn measurement_information<const D: usize>(epoch: &Epoch, p: Position) -> Result<SMatrix<f64, D, D>> {
    let x = truth_state::<D>(p);
    let mut J = SMatrix::<f64, D, D>::zeros();
    for o in &epoch.observations {
        let l = linearise(&x, o, None)?;
        J += l.gradient * l.gradient.transpose() / l.variance_db2;
    }
    Ok(J)
}

/// The matching posterior CRB under **correlated** (Gauss–Markov) shadowing: the
/// bound of [`matching_pcrb`] — the same start, steps, readings, motion model, road and
/// offset state, by the same schedule — with the shadowing of every heard link as a
/// first-order Gauss–Markov state ([`cv2x_rss_model::bounds::correlated`]; module docs
/// there for the model, the recursion and its approximations: ρ from the true track's
/// move between consecutive epochs, every link's state entering with
/// $\mathcal N(0, \sigma_s^2)$ at its first reading after the start and dropped after its
/// last).
///
/// **Each observation's `path_loss.sigma_db()` is read as the white part σ_n of that
/// reading** (e.g. the receiver noise, halved when the reading is the mean of two logs'
/// readings); `shadowing` carries σ_s and the decorrelation distance. With d_c → 0 it
/// is [`matching_pcrb`] for epochs whose σ² is σ_s² + σ_n² (tested).
///
/// # Errors
/// As [`matching_pcrb`]; as [`ShadowedPcrb::update`] for a reading's variance.
///
/// # Units
/// Positions in m, times in s.
///
/// # Reference
/// Tichavský, Muravchik & Nehorai (1998); Gudmundson, Electronics Letters 27(23), 1991.
pub fn matching_shadowed_pcrb(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    shadowing: GaussMarkovShadowing,
) -> Result<Vec<Option<BoundStep>>> {
    check_inputs(epochs, truth, config)?;
    if config.power_offset.is_some() {
        shadowed::<5>(epochs, truth, config, shadowing)
    } else {
        shadowed::<4>(epochs, truth, config, shadowing)
    }
}

/// The state-space matrix `m` as the dynamic matrix [`ShadowedPcrb`] takes.
fn dynamic<const D: usize>(m: &SMatrix<f64, D, D>) -> DMatrix<f64> {
    DMatrix::from_column_slice(D, D, m.as_slice())
}

fn shadowed<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
    shadowing: GaussMarkovShadowing,
) -> Result<Vec<Option<BoundStep>>> {
    let drift = config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s);
    let visits = schedule(epochs, truth, config)?;
    let forget = last_uses(epochs, |k| visits[k].is_some_and(|v| v.measured));
    let mut pcrb: Option<ShadowedPcrb> = None;
    let mut out = Vec::with_capacity(epochs.len());
    for (k, (epoch, visit)) in epochs.iter().zip(&visits).enumerate() {
        let Some(Visit { time_s, p, from, measured }) = *visit else {
            out.push(None);
            continue;
        };
        let pcrb = match (&mut pcrb, from) {
            (Some(pcrb), Some((dt, from))) => {
                let F = step_transition::<D>(config, dt, from, p);
                let Q = step_noise::<D>(config, dt, p, drift);
                pcrb.predict(&dynamic(&F), &dynamic(&Q), nalgebra::distance(&from, &p))?;
                pcrb
            }
            (slot, _) => slot.insert(ShadowedPcrb::new(&dynamic(&start_covariance::<D>(config, p)), shadowing)?),
        };
        if measured {
            let x = truth_state::<D>(p);
            let readings = epoch
                .observations
                .iter()
                .map(|o| {
                    let l = linearise(&x, o, None)?;
                    Ok(ShadowedReading {
                        link: o.rsu,
                        gradient: DVector::from_column_slice(l.gradient.as_slice()),
                        white_variance_db2: l.variance_db2,
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            pcrb.update(&readings)?;
            for &link in &forget[k] {
                pcrb.forget(link);
            }
        }
        out.push(Some(BoundStep { time_s, position_bound: pcrb.position_bound(), measured }));
    }
    Ok(out)
}

/// The matching **smoothing** bound along one vehicle's epochs: the Cramér–Rao bound of
/// a fixed-interval smoother that uses every epoch of the vehicle (before and after),
/// for `localize --smooth` ([`crate::RssTracker::with_history`]). `None` where
/// [`matching_pcrb`] has none.
///
/// With linear dynamics, additive Gaussian process noise and the readings' information
/// evaluated at the true states, the information matrix of the whole trajectory is
/// block tridiagonal and its inverse's diagonal blocks are given by the
/// Rauch–Tung–Striebel recursion run on the filtering bound (Šimandl, Královec &
/// Tichavský, Automatica 37(11), 2001, §4):
/// $B_{k|N} = B_{k|k} + C_k (B_{k+1|N} - B_{k+1|k}) C_k^\top$,
/// $C_k = B_{k|k} F_k^\top B_{k+1|k}^{-1}$, where $B_{k|k}$ is [`matching_pcrb`]'s
/// bound and $B_{k+1|k} = F_k B_{k|k} F_k^\top + Q_k$ its prediction. At the last epoch
/// it equals the filtering bound; elsewhere it is never larger. The test checks it
/// against the two-filter (Fraser–Potter) form, computed independently.
///
/// # Errors
/// As [`matching_pcrb`].
///
/// # Units
/// Positions in m, times in s.
pub fn matching_smoothing_pcrb(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
) -> Result<Vec<Option<BoundStep>>> {
    check_inputs(epochs, truth, config)?;
    if config.power_offset.is_some() { smooth::<5>(epochs, truth, config) } else { smooth::<4>(epochs, truth, config) }
}

fn smooth<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
) -> Result<Vec<Option<BoundStep>>> {
    let drift = config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s);
    let filtered = forward::<D>(epochs, truth, config)?;
    let mut out: Vec<Option<BoundStep>> = vec![None; epochs.len()];
    // Backward over the epochs with a bound (one contiguous run from the start epoch).
    // The next epoch's true position gives the step's noise, as in `forward`.
    let mut next: Option<(f64, SMatrix<f64, D, D>, Position)> = None;
    for (k, step) in filtered.iter().enumerate().rev() {
        let Some((time_s, b, measured)) = *step else { continue };
        let smoothed = match next {
            None => b,
            Some((t_next, b_next, p_next)) => {
                let F = step_transition::<D>(config, t_next - time_s, truth[k], p_next);
                let predicted = F * b * F.transpose() + step_noise::<D>(config, t_next - time_s, p_next, drift);
                let predicted = (predicted + predicted.transpose()) * 0.5;
                let inverse = positive_definite(&predicted).ok_or(Error::SingularInformation)?.inverse();
                let C = b * F.transpose() * inverse;
                let s = b + C * (b_next - predicted) * C.transpose();
                (s + s.transpose()) * 0.5
            }
        };
        next = Some((time_s, smoothed, truth[k]));
        out[k] = Some(BoundStep { time_s, position_bound: position_block(&smoothed), measured });
    }
    Ok(out)
}

/// The position block (x, y) of a state covariance (x, vx, y, vy[, b]).
fn position_block<const D: usize>(b: &SMatrix<f64, D, D>) -> Matrix2<f64> {
    Matrix2::new(b[(0, 0)], b[(0, 2)], b[(2, 0)], b[(2, 2)])
}

/// The tracker's transition over a step of `dt_s` from the true position `from` to
/// `to`: the road-following one ([`road_transition`]) with the road's turn between the
/// two when the tracker aligns to a road (module docs), else the constant-velocity one.
fn step_transition<const D: usize>(
    config: &RssTrackConfig,
    dt_s: f64,
    from: Position,
    to: Position,
) -> SMatrix<f64, D, D> {
    let turn = match (config.road_direction(&from), config.road_direction(&to)) {
        (Some(a), Some(b)) => turn_between(&a, &b),
        _ => 0.0,
    };
    road_transition::<D>(dt_s, turn)
}

/// The tracker's process noise over a step of `dt_s` ending at the true position `p`:
/// along the road's direction there when the tracker aligns to a road (module docs).
fn step_noise<const D: usize>(config: &RssTrackConfig, dt_s: f64, p: Position, drift: f64) -> SMatrix<f64, D, D> {
    process_noise_along::<D>(dt_s, config.accel_sigma_mps2, config.road_direction(&p), drift)
}

/// The prior covariance of a started track ([`crate::InitialSigma`], the offset's
/// prior σ) at the true start position `p`: the velocity along/across the road's
/// direction there when the tracker aligns to a road, as the tracker's start does.
fn start_covariance<const D: usize>(config: &RssTrackConfig, p: Position) -> SMatrix<f64, D, D> {
    let s = &config.initial;
    let mut d = SVector::<f64, D>::zeros();
    d[0] = s.position_m * s.position_m;
    d[1] = s.vx_mps * s.vx_mps;
    d[2] = s.position_m * s.position_m;
    d[3] = s.vy_mps * s.vy_mps;
    if has_offset::<D>() {
        d[OFFSET] = config.power_offset.map_or(1.0, |b| b.prior_sigma_db * b.prior_sigma_db);
    }
    let mut P = SMatrix::from_diagonal(&d);
    if let Some(u) = config.road_direction(&p) {
        let v = cv2x_rss_model::motion::along_across_covariance(s.vx_mps, s.vy_mps, u.x, u.y);
        P[(1, 1)] = v[(0, 0)];
        P[(1, 3)] = v[(0, 1)];
        P[(3, 1)] = v[(1, 0)];
        P[(3, 3)] = v[(1, 1)];
    }
    P
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::InitialSigma;
    use approx::assert_relative_eq;
    use cv2x_rss_model::{LogDistance, Observation, RsuId, VehicleId, bounds};

    fn drive(heard: impl Fn(usize) -> usize) -> (Vec<Epoch>, Vec<Position>) {
        let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let rsus: Vec<Position> =
            (0..20).map(|i| Position::new(30.0 * i as f64, if i % 2 == 0 { -1.0 } else { 15.0 })).collect();
        let mut epochs = Vec::new();
        let mut truth = Vec::new();
        for k in 0..60 {
            let t = 0.5 * k as f64;
            let p = Position::new(40.0 + 7.0 * t, 1.75);
            // Each RSU its own id: the shadowed bound keeps one shadow state per RSU.
            let mut near: Vec<(u32, Position)> = (0..).zip(rsus.iter().copied()).collect();
            near.sort_by(|a, b| nalgebra::distance(&a.1, &p).total_cmp(&nalgebra::distance(&b.1, &p)));
            let observations = near[..heard(k)]
                .iter()
                .map(|&(i, q)| Observation { rsu: RsuId::from(i), rsu_position: q, rssi_dbm: -70.0, path_loss: model })
                .collect();
            epochs.push(Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations });
            truth.push(p);
        }
        (epochs, truth)
    }

    #[test]
    fn four_states_and_three_readings_is_the_shared_track_pcrb() {
        let (epochs, truth) = drive(|k| if k % 7 == 3 { 2 } else { 3 });
        let config = RssTrackConfig {
            power_offset: None,
            min_readings: 3,
            initial: InitialSigma { position_m: 3.0, vx_mps: 15.0, vy_mps: 1.0 },
            ..Default::default()
        };
        let ours = matching_pcrb(&epochs, &truth, &config).unwrap();
        let prior = nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0 / 9.0, 1.0 / 225.0, 1.0 / 9.0, 1.0));
        let shared = bounds::track_posterior_crb(&epochs, &truth, &prior, [0.5, 1.0]).unwrap();
        for (a, b) in ours.iter().zip(&shared) {
            let a = a.unwrap();
            assert_eq!(a.measured, b.measured);
            assert_relative_eq!(a.position_bound, b.position_bound(), max_relative = 1e-9);
        }
    }

    #[test]
    fn a_known_start_at_the_first_epoch_with_the_cold_prior_is_the_cold_bound() {
        // The cold bound starts at the first epoch with the configured prior; a known
        // start at that instant with the same covariance must give the same bound.
        let (epochs, truth) = drive(|_| 3);
        let config = RssTrackConfig::default();
        let s = config.initial;
        let covariance = nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(
            s.position_m * s.position_m,
            s.vx_mps * s.vx_mps,
            s.position_m * s.position_m,
            s.vy_mps * s.vy_mps,
        ));
        let prior = crate::TrackPrior {
            time_s: epochs[0].time_s,
            position: truth[0],
            velocity: nalgebra::Vector2::new(7.0, 0.0),
            covariance,
            offset_db: None,
        };
        let cold = matching_pcrb(&epochs, &truth, &config).unwrap();
        let known = matching_pcrb_from(&epochs, &truth, &config, &prior).unwrap();
        for (c, k) in cold.iter().zip(&known) {
            assert_relative_eq!(c.unwrap().position_bound, k.unwrap().position_bound, max_relative = 1e-9);
        }
    }

    #[test]
    fn a_known_start_bounds_the_epochs_before_any_fix_by_the_predicted_prior() {
        // Two epochs with no reading: the cold bound has none; the known start's is its
        // prior predicted by the constant-velocity model, by hand: for a step of Δt from
        // P = diag(px, pv, py, pw), x's variance is px + Δt² pv + the DWNA term Δt⁴σ²/4.
        let (mut epochs, truth) = drive(|_| 0);
        epochs.truncate(2);
        let truth = truth[..2].to_vec();
        let config = RssTrackConfig { power_offset: None, ..Default::default() };
        let (px, pv, py, pw) = (4.0, 1.0, 2.0, 0.25);
        let prior = crate::TrackPrior {
            time_s: epochs[0].time_s - 1.0,
            position: truth[0],
            velocity: nalgebra::Vector2::new(7.0, 0.0),
            covariance: nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(px, pv, py, pw)),
            offset_db: None,
        };
        assert!(matching_pcrb(&epochs, &truth, &config).unwrap().iter().all(Option::is_none));
        let known = matching_pcrb_from(&epochs, &truth, &config, &prior).unwrap();
        let [ax, ay] = config.accel_sigma_mps2;
        let (dt, b0) = (1.0, known[0].unwrap().position_bound);
        assert_relative_eq!(b0[(0, 0)], px + dt * dt * pv + dt.powi(4) * ax * ax / 4.0, max_relative = 1e-12);
        assert_relative_eq!(b0[(1, 1)], py + dt * dt * pw + dt.powi(4) * ay * ay / 4.0, max_relative = 1e-12);
        assert!(!known[0].unwrap().measured && known[1].is_some());
        let late = crate::TrackPrior { time_s: epochs[0].time_s + 0.1, ..prior };
        assert!(matches!(matching_pcrb_from(&epochs, &truth, &config, &late), Err(Error::InvalidParameter { .. })));
    }

    #[test]
    fn the_unknown_offset_and_ignored_readings_only_raise_the_bound() {
        let (epochs, truth) = drive(|k| if k % 5 == 2 { 1 } else { 3 });
        let known = RssTrackConfig { power_offset: None, ..Default::default() };
        let a = matching_pcrb(&epochs, &truth, &known).unwrap();
        let b = matching_pcrb(&epochs, &truth, &RssTrackConfig::default()).unwrap();
        let c = matching_pcrb(&epochs, &truth, &RssTrackConfig { min_readings: 3, ..known }).unwrap();
        for ((a, b), c) in a.iter().zip(&b).zip(&c) {
            let (a, b, c) = (a.unwrap(), b.unwrap(), c.unwrap());
            assert!(b.mse_m2() >= a.mse_m2() * (1.0 - 1e-9));
            assert!(c.mse_m2() >= a.mse_m2() * (1.0 - 1e-9));
        }
        // The single readings carry information: with them the bound is lower.
        assert!(c[2].unwrap().mse_m2() > a[2].unwrap().mse_m2() * 1.001);
    }
    /// The RTS form of the smoothing bound against the two-filter (Fraser–Potter) form,
    /// computed here without it: the forward filtering information plus a backward
    /// information filter over the later readings,
    /// $Y_k = F^\top (I + Z_{k+1} Q)^{-1} Z_{k+1} F$, $Z_k = I_k + Y_k$.
    fn two_filter_check<const D: usize>(config: &RssTrackConfig) {
        let (epochs, truth) = drive(|k| if k % 5 == 2 { 1 } else { 3 });
        let ours = matching_smoothing_pcrb(&epochs, &truth, config).unwrap();
        let filtered = forward::<D>(&epochs, &truth, config).unwrap();
        let drift = config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s);
        let n = epochs.len();
        let mut backward = SMatrix::<f64, D, D>::zeros(); // Y_k
        let mut checked = 0;
        for k in (0..n).rev() {
            let Some((t, b, measured)) = filtered[k] else { continue };
            let smoothed_information = b.try_inverse().unwrap() + backward;
            let expected = position_block(&smoothed_information.try_inverse().unwrap());
            let got = ours[k].unwrap();
            assert_relative_eq!(got.position_bound, expected, max_relative = 1e-7);
            checked += 1;
            // Z_k, then Y_{k-1} for the previous epoch with a bound.
            let z = if measured {
                measurement_information::<D>(&epochs[k], truth[k]).unwrap() + backward
            } else {
                backward
            };
            if let Some(Some((t_prev, _, _))) = filtered.get(k.wrapping_sub(1)) {
                let F = step_transition::<D>(config, t - t_prev, truth[k - 1], truth[k]);
                let Q = crate::model::process_noise_along::<D>(
                    t - t_prev,
                    config.accel_sigma_mps2,
                    config.road_direction(&truth[k]),
                    drift,
                );
                let inner = (SMatrix::<f64, D, D>::identity() + z * Q).try_inverse().unwrap() * z;
                backward = F.transpose() * inner * F;
            }
        }
        assert!(checked > 50, "{checked}");
    }

    /// The drive's epochs with every model's σ set to `sigma`.
    fn with_sigma(epochs: &[Epoch], sigma: f64) -> Vec<Epoch> {
        let mut out = epochs.to_vec();
        for o in out.iter_mut().flat_map(|e| e.observations.iter_mut()) {
            o.path_loss = o.path_loss.with_sigma_db(sigma).unwrap();
        }
        out
    }

    #[test]
    fn without_decorrelation_the_shadowed_bound_is_the_matching_bound_with_the_total_variance() {
        // d_c → 0: every step's shadowing is fresh, each reading's noise white with
        // σ_s² + σ_n². Four and five states, single readings, ≥ 3 readings, and a curved
        // road to which the motion is aligned (road-following transitions and noise).
        let (epochs, truth) = drive(|k| if k % 5 == 2 { 1 } else { 3 });
        let (sigma_s, sigma_n) = (2.0, 0.5);
        let white = with_sigma(&epochs, sigma_n);
        let total = with_sigma(&epochs, f64::hypot(sigma_s, sigma_n));
        let curve: Vec<Position> = (0..60)
            .map(|i| Position::new(10.0 * i as f64, 1.75 + 0.0005 * (10.0 * i as f64 - 150.0).powi(2)))
            .collect();
        let road = crate::Road { centre: curve, ..crate::Road::straight(0.0, 600.0, -5.25, 8.75) };
        let fresh = GaussMarkovShadowing::new(sigma_s, 1e-9).unwrap();
        for config in [
            RssTrackConfig { power_offset: None, ..Default::default() },
            RssTrackConfig::default(),
            RssTrackConfig { min_readings: 3, ..Default::default() },
            RssTrackConfig::default().with_road(road),
        ] {
            let ours = matching_shadowed_pcrb(&white, &truth, &config, fresh).unwrap();
            let iid = matching_pcrb(&total, &truth, &config).unwrap();
            for (a, b) in ours.iter().zip(&iid) {
                let (Some(a), Some(b)) = (a, b) else {
                    assert_eq!(a.is_some(), b.is_some());
                    continue;
                };
                assert_eq!(a.measured, b.measured);
                assert_relative_eq!(a.position_bound, b.position_bound, max_relative = 1e-9);
            }
        }
    }

    #[test]
    fn correlated_shadowing_raises_the_matching_bound_above_the_white_noise_alone() {
        // The genie that knows the shadowing has only σ_n: the shadowed bound is never
        // below it (Loewner order; `cv2x_rss_model::bounds::correlated` for the proof).
        let (epochs, truth) = drive(|k| if k % 5 == 2 { 1 } else { 3 });
        let white = with_sigma(&epochs, 0.5);
        let config = RssTrackConfig::default();
        let genie = matching_pcrb(&white, &truth, &config).unwrap();
        let shadowing = GaussMarkovShadowing::new(2.0, 10.0).unwrap();
        let ours = matching_shadowed_pcrb(&white, &truth, &config, shadowing).unwrap();
        for (a, g) in ours.iter().zip(&genie) {
            let (Some(a), Some(g)) = (a, g) else { continue };
            let eig = (a.position_bound - g.position_bound).symmetric_eigenvalues();
            assert!(eig.min() >= -1e-9 * g.mse_m2(), "{eig}");
        }
        let last = ours.len() - 1;
        assert!(ours[last].unwrap().mse_m2() > 2.0 * genie[last].unwrap().mse_m2());
    }

    #[test]
    fn the_smoothing_bound_is_the_two_filter_bound() {
        two_filter_check::<4>(&RssTrackConfig { power_offset: None, ..Default::default() });
        two_filter_check::<5>(&RssTrackConfig::default());
    }

    #[test]
    fn the_smoothing_bound_is_below_the_filtering_bound_and_equal_at_the_end() {
        let (epochs, truth) = drive(|k| if k % 7 == 3 { 2 } else { 3 });
        let config = RssTrackConfig::default();
        let filtering = matching_pcrb(&epochs, &truth, &config).unwrap();
        let smoothing = matching_smoothing_pcrb(&epochs, &truth, &config).unwrap();
        for (f, s) in filtering.iter().zip(&smoothing) {
            let (Some(f), Some(s)) = (f, s) else {
                assert_eq!(f.is_some(), s.is_some());
                continue;
            };
            assert_eq!(f.time_s.to_bits(), s.time_s.to_bits());
            // Loewner order: f − s is positive semi-definite.
            let eig = (f.position_bound - s.position_bound).symmetric_eigenvalues();
            assert!(eig.min() >= -1e-12 * f.mse_m2(), "{eig}");
        }
        let (f, s) = (filtering.last().unwrap().unwrap(), smoothing.last().unwrap().unwrap());
        assert_relative_eq!(f.position_bound, s.position_bound, max_relative = 1e-12);
        // In the middle of the drive later readings help: strictly lower.
        let mid = epochs.len() / 2;
        assert!(smoothing[mid].unwrap().mse_m2() < 0.9 * filtering[mid].unwrap().mse_m2());
    }
}
