//! The filter's two steps on a `D`-state Gaussian: the constant-velocity prediction, and
//! the robust iterated-EKF update on the stacked raw RSS of one epoch.
//!
//! # The update is Gauss–Newton on the MAP cost
//! The iterated EKF is Gauss–Newton on the negative log-posterior (Bell & Cathey 1993),
//!
//! $$C(\mathbf x) = (\mathbf x - \bar{\mathbf x})^\top \bar P^{-1} (\mathbf x - \bar{\mathbf x})
//!   + \sum_i 2\rho_k\!\Big(\frac{z_i - h_i(\mathbf x)}{\sqrt{R_i}}\Big),$$
//!
//! with $\rho_k$ the Huber loss (the Gaussian $e^2/2$ without robustification). Each
//! iteration linearises every reading at the current iterate $\mathbf x_j$ and solves, in
//! information form (no N × N innovation matrix, so the cost is the same for any N),
//!
//! $$A_j = \bar P^{-1} + \sum_i \frac{w_i}{R_i} \nabla h_i \nabla h_i^\top,\qquad
//!   g_j = \bar P^{-1}(\bar{\mathbf x} - \mathbf x_j) + \sum_i \frac{w_i}{R_i}\nabla h_i\,(z_i - h_i(\mathbf x_j)),$$
//!
//! $\delta = A_j^{-1} g_j$, with the IRLS weights $w_i = \psi(e_i)/e_i$ of the current
//! standardised residuals. A step is accepted when it lowers $C$ (halved up to six
//! times otherwise), so the iteration cannot run away on a strongly curved Eq. 1 near an
//! RSU. With one iteration and $w_i = 1$ this is exactly the EKF update; the posterior
//! covariance is $A^{-1}$ at the final iterate.
//!
//! # The innovation test
//! At the prediction, the normalised innovation squared $\nu^\top S^{-1}\nu$ with
//! $S = H\bar P H^\top + R$ is, by the matrix-inversion lemma,
//! $\nu^\top R^{-1}\nu - u^\top A_0^{-1} u$ with $u = H^\top R^{-1}\nu$: computed from the
//! same D × D system.
//!
//! # Reference
//! B. M. Bell, F. W. Cathey, "The iterated Kalman filter update as a Gauss–Newton
//! method", IEEE TAC 38(2), 1993. P. J. Huber, "Robust estimation of a location
//! parameter", Ann. Math. Stat. 35(1), 1964.
#![allow(non_snake_case)]

use std::collections::BTreeMap;

use cv2x_rss_model::{Error, Observation, Position, Result, RsuId};
use nalgebra::{Cholesky, SMatrix, SVector};

use crate::config::Road;
use crate::model::{
    huber_cost, huber_weight, linearise, process_noise, process_noise_along, road_transition, road_turn, transition,
};

/// A Gaussian state estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian<const D: usize> {
    /// The mean.
    pub x: SVector<f64, D>,
    /// The covariance (symmetric positive definite).
    pub P: SMatrix<f64, D, D>,
}

impl<const D: usize> Gaussian<D> {
    /// The position part of the mean, `(x, y)` (states 0 and 2 of `[x, vₓ, y, v_y, …]`).
    pub fn position(&self) -> Position {
        Position::new(self.x[0], self.x[2])
    }

    /// The position block of the covariance (states 0 and 2).
    pub fn position_covariance(&self) -> nalgebra::Matrix2<f64> {
        nalgebra::Matrix2::new(self.P[(0, 0)], self.P[(0, 2)], self.P[(2, 0)], self.P[(2, 2)])
    }
}

/// The settings the update needs.
#[derive(Debug, Clone, Copy)]
pub struct UpdateSettings<'a> {
    /// Maximum Gauss–Newton iterations.
    pub iterations: usize,
    /// Huber threshold.
    pub huber_k: Option<f64>,
    /// Standard errors of γ̂ᵢ by RSU.
    pub gamma_std_errors: &'a BTreeMap<RsuId, f64>,
    /// The road prior.
    pub road: Option<&'a Road>,
}

/// What an update produced.
#[derive(Debug, Clone, Copy)]
pub struct Updated<const D: usize> {
    /// The posterior.
    pub posterior: Gaussian<D>,
    /// The normalised innovation squared at the prediction ($\nu^\top S^{-1}\nu$).
    pub nis: f64,
    /// Gauss–Newton iterations done.
    pub iterations: usize,
    /// Whether the last step was below the tolerance (else the cap stopped it).
    pub converged: bool,
    /// How many readings ended with a Huber weight below one.
    pub downweighted: usize,
    /// The log marginal likelihood of the readings under the prior, up to a constant
    /// that depends only on the number of readings: the Laplace approximation at the
    /// final iterate x̂, $-\tfrac12[C(\hat{\mathbf x}) + \ln\det(\bar P A) + \sum_i \ln R_i]$
    /// (exact for a linear model with Gaussian noise). Used to weigh the hypotheses of a
    /// Gaussian-sum start.
    pub log_likelihood: f64,
}

/// Position step (m) below which the iteration stops.
const STEP_TOL_M: f64 = 1e-3;
/// Step halvings tried before the iteration gives up improving.
const MAX_HALVINGS: usize = 6;

fn symmetrize<const D: usize>(m: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    (m + m.transpose()) * 0.5
}

/// The Cholesky factor of a symmetric matrix, or `None` unless it is finite and
/// positive definite (the test of STYLE rule 29).
pub fn positive_definite<const D: usize>(m: &SMatrix<f64, D, D>) -> Option<Cholesky<f64, nalgebra::Const<D>>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let c = Cholesky::new(symmetrize(m))?;
    // Cholesky accepts a matrix whose pivots underflow to tiny positives; require every
    // pivot to be a meaningful fraction of the largest so that the inverse is usable.
    let l = c.l_dirty();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..D {
        let p = l[(i, i)];
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (lo > 1e-9 * hi).then_some(c)
}

/// The prediction over `dt_s`: $F\mathbf x$, $F P F^\top + Q$.
///
/// # Errors
/// [`Error::SingularInformation`] if the predicted covariance is not positive definite
/// (the caller resets the track, never propagates it: STYLE rule 29).
pub fn predict<const D: usize>(g: &Gaussian<D>, dt_s: f64, accel: [f64; 2], drift: f64) -> Result<Gaussian<D>> {
    let F = transition::<D>(dt_s);
    let P = symmetrize(&(F * g.P * F.transpose() + process_noise::<D>(dt_s, accel, drift)));
    positive_definite(&P).ok_or(Error::SingularInformation)?;
    Ok(Gaussian { x: F * g.x, P })
}

/// [`predict`] with the motion aligned to a road: the road-following transition
/// ([`road_transition`]) with the road's turn over the
/// step from the prior mean ([`road_turn`]), and the process
/// noise along the road ([`process_noise_along`]) at
/// the **predicted** position (the position the acceleration acts towards over the
/// step; on a straight road any position gives the same). `direction(p)` is the road's
/// unit direction at p, `None` for the axis-aligned model; without a road this is
/// [`predict`] exactly. Returns the prediction and the turn used (the smoother needs its
/// F).
///
/// # Errors
/// As [`predict`].
pub fn predict_along<const D: usize>(
    g: &Gaussian<D>,
    dt_s: f64,
    accel: [f64; 2],
    drift: f64,
    direction: impl Fn(&cv2x_rss_model::Position) -> Option<nalgebra::Vector2<f64>>,
) -> Result<(Gaussian<D>, f64)> {
    let turn = road_turn(&g.x, dt_s, &direction);
    let F = road_transition::<D>(dt_s, turn);
    let x = F * g.x;
    let u = direction(&cv2x_rss_model::Position::new(x[0], x[2]));
    let P = symmetrize(&(F * g.P * F.transpose() + process_noise_along::<D>(dt_s, accel, u, drift)));
    positive_definite(&P).ok_or(Error::SingularInformation)?;
    Ok((Gaussian { x, P }, turn))
}

/// One pass over the readings at iterate `x`: the information matrix and gradient of
/// the module docs (weights of the residuals at `x`), and the number of down-weighted
/// readings.
struct Pass<const D: usize> {
    info: SMatrix<f64, D, D>,
    grad: SVector<f64, D>,
    downweighted: usize,
}

fn pass<const D: usize>(
    x: &SVector<f64, D>,
    readings: &[Observation],
    s: &UpdateSettings<'_>,
    huber_k: Option<f64>,
) -> Result<Pass<D>> {
    let mut info = SMatrix::<f64, D, D>::zeros();
    let mut grad = SVector::<f64, D>::zeros();
    let mut downweighted = 0;
    for o in readings {
        let l = linearise(x, o, s.gamma_std_errors.get(&o.rsu).copied())?;
        let r = o.rssi_dbm - l.mean_dbm;
        let e = r / l.variance_db2.sqrt();
        let w = huber_weight(e, huber_k);
        if w < 1.0 {
            downweighted += 1;
        }
        let a = w / l.variance_db2;
        info += l.gradient * l.gradient.transpose() * a;
        grad += l.gradient * (a * r);
    }
    // The road: a pseudo-reading 0 of the excess distance e(p), variance s², active
    // outside the corridor (its Gauss–Newton terms; the cost is in `data_cost`).
    if let Some(road) = s.road
        && let Some((e, n)) = road.excess(&cv2x_rss_model::Position::new(x[0], x[2]))
    {
        let mut h = SVector::<f64, D>::zeros();
        h[0] = n.x;
        h[2] = n.y;
        let a = 1.0 / (road.softness_m * road.softness_m);
        info += h * h.transpose() * a;
        grad -= h * (a * e);
    }
    Ok(Pass { info, grad, downweighted })
}

fn data_cost<const D: usize>(x: &SVector<f64, D>, readings: &[Observation], s: &UpdateSettings<'_>) -> Result<f64> {
    let mut c = 0.0;
    for o in readings {
        let l = linearise(x, o, s.gamma_std_errors.get(&o.rsu).copied())?;
        c += huber_cost((o.rssi_dbm - l.mean_dbm) / l.variance_db2.sqrt(), s.huber_k);
    }
    if let Some(road) = s.road
        && let Some((e, _)) = road.excess(&cv2x_rss_model::Position::new(x[0], x[2]))
    {
        c += (e / road.softness_m).powi(2);
    }
    Ok(c)
}

/// The robust iterated-EKF update of `prior` on `readings` (module docs).
///
/// # Errors
/// [`Error::NonFinite`] for a non-finite RSSI or RSU coordinate;
/// [`Error::InvalidParameter`] (`sigma_db`) for σ = 0; [`Error::SingularInformation`]
/// if the prior or the posterior is not positive definite (the caller resets).
pub fn update<const D: usize>(
    prior: &Gaussian<D>,
    readings: &[Observation],
    s: &UpdateSettings<'_>,
) -> Result<Updated<D>> {
    for o in readings {
        if !o.rssi_dbm.is_finite() {
            return Err(Error::NonFinite { name: "rssi_dbm" });
        }
        if !(o.rsu_position.x.is_finite() && o.rsu_position.y.is_finite()) {
            return Err(Error::NonFinite { name: "rsu_position" });
        }
    }
    let prior_chol = positive_definite(&prior.P).ok_or(Error::SingularInformation)?;
    let prior_info = prior_chol.inverse();
    let prior_info = symmetrize(&prior_info);
    let prior_cost = |x: &SVector<f64, D>| {
        let d = x - prior.x;
        (d.transpose() * prior_info * d)[(0, 0)]
    };

    // The innovation test at the prediction, Gaussian weights (module docs).
    let no_road = UpdateSettings { road: None, ..*s };
    let at_prior = pass(&prior.x, readings, &no_road, None)?;
    let mut nu_r_nu = 0.0;
    for o in readings {
        let l = linearise(&prior.x, o, s.gamma_std_errors.get(&o.rsu).copied())?;
        let r = o.rssi_dbm - l.mean_dbm;
        nu_r_nu += r * r / l.variance_db2;
    }
    let a0 = positive_definite(&(prior_info + at_prior.info)).ok_or(Error::SingularInformation)?;
    let nis = (nu_r_nu - at_prior.grad.dot(&a0.solve(&at_prior.grad))).max(0.0);

    let mut x = prior.x;
    let mut cost = data_cost(&x, readings, s)?;
    let mut iterations = 0;
    let mut converged = false;
    for _ in 0..s.iterations {
        iterations += 1;
        let p = pass(&x, readings, s, s.huber_k)?;
        let a = positive_definite(&(prior_info + p.info)).ok_or(Error::SingularInformation)?;
        let g = prior_info * (prior.x - x) + p.grad;
        let delta = a.solve(&g);
        if delta.iter().any(|v| !v.is_finite()) {
            return Err(Error::SingularInformation);
        }
        // Backtracking: accept the first step that does not raise the MAP cost.
        let mut step = delta;
        let mut accepted = None;
        for _ in 0..=MAX_HALVINGS {
            let candidate = x + step;
            let c = data_cost(&candidate, readings, s)? + prior_cost(&candidate);
            if c <= cost + prior_cost(&x) + 1e-12 * (1.0 + cost) {
                accepted = Some((candidate, c - prior_cost(&candidate)));
                break;
            }
            step *= 0.5;
        }
        let Some((next, next_cost)) = accepted else {
            converged = true; // no descent left along the Gauss–Newton direction
            break;
        };
        let moved = step[0].hypot(step[2]);
        x = next;
        cost = next_cost;
        if moved < STEP_TOL_M {
            converged = true;
            break;
        }
    }
    // The posterior covariance: A⁻¹ linearised (and weighted) at the final iterate,
    // without the road's penalty: an inequality constraint is not a measurement, and
    // counting its curvature as information would make the track certain of its
    // lateral position whenever the iterate ends a hair outside the corridor.
    let p = pass(&x, readings, &no_road, s.huber_k)?;
    let a = positive_definite(&(prior_info + p.info)).ok_or(Error::SingularInformation)?;
    let P = symmetrize(&a.inverse());
    positive_definite(&P).ok_or(Error::SingularInformation)?;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::SingularInformation);
    }
    let log_det = |l: &SMatrix<f64, D, D>| (0..D).map(|i| 2.0 * l[(i, i)].ln()).sum::<f64>();
    let mut log_r = 0.0;
    for o in readings {
        log_r += linearise(&x, o, s.gamma_std_errors.get(&o.rsu).copied())?.variance_db2.ln();
    }
    let total = data_cost(&x, readings, s)? + prior_cost(&x);
    let log_likelihood = -0.5 * (total + log_det(prior_chol.l_dirty()) + log_det(a.l_dirty()) + log_r);
    Ok(Updated {
        posterior: Gaussian { x, P },
        nis,
        iterations,
        converged,
        downweighted: p.downweighted,
        log_likelihood,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use cv2x_rss_model::{LogDistance, Position};

    fn readings(truth: Position, model: LogDistance, rsus: &[Position]) -> Vec<Observation> {
        rsus.iter()
            .enumerate()
            .map(|(i, &p)| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: p,
                rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)),
                path_loss: model,
            })
            .collect()
    }

    #[test]
    fn one_iteration_without_robustness_is_the_textbook_ekf_update() {
        // The EKF in covariance form, K = P̄Hᵀ(HP̄Hᵀ + R)⁻¹, computed independently.
        let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let rsus = [Position::new(0.0, -1.0), Position::new(30.0, 15.0), Position::new(60.0, -1.0)];
        let mut obs = readings(Position::new(20.0, 5.0), model, &rsus);
        obs[1].rssi_dbm += 1.3;
        let prior = Gaussian {
            x: SVector::<f64, 4>::new(22.0, 6.0, 4.0, 0.0),
            P: SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(9.0, 4.0, 9.0, 1.0)),
        };
        let none = BTreeMap::new();
        let s = UpdateSettings { iterations: 1, huber_k: None, gamma_std_errors: &none, road: None };
        let got = update(&prior, &obs, &s).unwrap();
        let mut H = nalgebra::DMatrix::<f64>::zeros(3, 4);
        let mut nu = nalgebra::DVector::<f64>::zeros(3);
        for (i, o) in obs.iter().enumerate() {
            let l = linearise(&prior.x, o, None).unwrap();
            H.row_mut(i).copy_from(&l.gradient.transpose());
            nu[i] = o.rssi_dbm - l.mean_dbm;
        }
        let P = nalgebra::DMatrix::from_iterator(4, 4, prior.P.iter().copied());
        let S = &H * &P * H.transpose() + nalgebra::DMatrix::<f64>::identity(3, 3) * 4.0;
        let Si = S.clone().try_inverse().unwrap();
        let K = &P * H.transpose() * &Si;
        let x = nalgebra::DVector::from_iterator(4, prior.x.iter().copied()) + &K * &nu;
        let Pp = (nalgebra::DMatrix::<f64>::identity(4, 4) - &K * &H) * &P;
        // The Gauss–Newton step equals the Kalman gain step (same linearisation).
        for i in 0..4 {
            assert_relative_eq!(got.posterior.x[i], x[i], epsilon = 1e-9);
        }
        // The covariance is linearised at the new iterate, so it differs at second order;
        // the NIS is the one at the prediction exactly.
        assert_relative_eq!(got.nis, (nu.transpose() * &Si * &nu)[(0, 0)], max_relative = 1e-9);
        assert!((got.posterior.P[(0, 0)] - Pp[(0, 0)]).abs() < 0.2 * Pp[(0, 0)]);
    }

    #[test]
    fn iterating_recovers_a_noise_free_position_from_a_poor_prior() {
        let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let rsus = [Position::new(0.0, -1.0), Position::new(30.0, 15.0), Position::new(60.0, -1.0)];
        let truth = Position::new(20.0, 5.0);
        let obs = readings(truth, model, &rsus);
        // A wide prior 12 m off: the MAP is then within centimetres of the truth.
        let prior = Gaussian {
            x: SVector::<f64, 4>::new(31.0, 0.0, 0.0, 0.0),
            P: SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(1e4, 1.0, 1e4, 1.0)),
        };
        let none = BTreeMap::new();
        let s = UpdateSettings { iterations: 30, huber_k: None, gamma_std_errors: &none, road: None };
        let got = update(&prior, &obs, &s).unwrap();
        assert!(got.converged);
        let err = (got.posterior.x[0] - truth.x).hypot(got.posterior.x[2] - truth.y);
        assert!(err < 0.05, "error {err}");
        let ekf = update(&prior, &obs, &UpdateSettings { iterations: 1, ..s }).unwrap();
        let err1 = (ekf.posterior.x[0] - truth.x).hypot(ekf.posterior.x[2] - truth.y);
        assert!(err1 > 5.0 * err, "one linearisation is not enough from 12 m: {err1}");
    }
}
