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
//! # Reference
//! Tichavský, Muravchik & Nehorai, IEEE TSP 46(5), 1998; with the unknown-P0 nuisance
//! information of `cv2x_rss_model::bounds` (Patwari et al. 2003).
#![allow(non_snake_case)]

use cv2x_rss_model::{Epoch, Error, Position, Result};
use nalgebra::{Matrix2, SMatrix, SVector};

use crate::config::RssTrackConfig;
use crate::filter::positive_definite;
use crate::model::{OFFSET, has_offset, linearise, process_noise, transition};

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
    config.validate()?;
    if truth.len() != epochs.len() {
        return Err(Error::invalid("truth", truth.len() as f64, "need exactly one true position per epoch"));
    }
    if config.power_offset.is_some() { run::<5>(epochs, truth, config) } else { run::<4>(epochs, truth, config) }
}

fn run<const D: usize>(
    epochs: &[Epoch],
    truth: &[Position],
    config: &RssTrackConfig,
) -> Result<Vec<Option<BoundStep>>> {
    let drift = config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s);
    let mut bound: Option<SMatrix<f64, D, D>> = None;
    let mut previous: Option<f64> = None;
    let mut out = Vec::with_capacity(epochs.len());
    for (epoch, &p) in epochs.iter().zip(truth) {
        let t = epoch.time_s;
        if !t.is_finite() || previous.is_some_and(|q| t < q) {
            return Err(Error::invalid("time_s", t, "epoch times must be finite and non-decreasing"));
        }
        let predicted = match (bound, previous) {
            (Some(b), Some(q)) => {
                let F = transition::<D>(t - q);
                Some(F * b * F.transpose() + process_noise::<D>(t - q, config.accel_sigma_mps2, drift))
            }
            _ if epoch.is_locatable() => Some(start_covariance::<D>(config)),
            _ => None,
        };
        let Some(predicted) = predicted else {
            out.push(None);
            continue;
        };
        previous = Some(t);
        let measured = epoch.observations.len() >= config.min_readings;
        let b = if measured {
            let mut J = positive_definite(&predicted).ok_or(Error::SingularInformation)?.inverse();
            let mut x = SVector::<f64, D>::zeros();
            x[0] = p.x;
            x[2] = p.y;
            for o in &epoch.observations {
                let l = linearise(&x, o, None)?;
                J += l.gradient * l.gradient.transpose() / l.variance_db2;
            }
            positive_definite(&J).ok_or(Error::SingularInformation)?.inverse()
        } else {
            predicted
        };
        let b = (b + b.transpose()) * 0.5;
        bound = Some(b);
        out.push(Some(BoundStep {
            time_s: t,
            position_bound: Matrix2::new(b[(0, 0)], b[(0, 2)], b[(2, 0)], b[(2, 2)]),
            measured,
        }));
    }
    Ok(out)
}

/// The prior covariance of a started track ([`crate::InitialSigma`], the offset's
/// prior σ).
fn start_covariance<const D: usize>(config: &RssTrackConfig) -> SMatrix<f64, D, D> {
    let s = &config.initial;
    let mut d = SVector::<f64, D>::zeros();
    d[0] = s.position_m * s.position_m;
    d[1] = s.vx_mps * s.vx_mps;
    d[2] = s.position_m * s.position_m;
    d[3] = s.vy_mps * s.vy_mps;
    if has_offset::<D>() {
        d[OFFSET] = config.power_offset.map_or(1.0, |b| b.prior_sigma_db * b.prior_sigma_db);
    }
    SMatrix::from_diagonal(&d)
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
            let mut near: Vec<Position> = rsus.clone();
            near.sort_by(|a, b| nalgebra::distance(a, &p).total_cmp(&nalgebra::distance(b, &p)));
            let observations = near[..heard(k)]
                .iter()
                .map(|&q| Observation { rsu: RsuId::from(0), rsu_position: q, rssi_dbm: -70.0, path_loss: model })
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
}
