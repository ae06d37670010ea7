//! The ML fix of Eq. 2 and its residuals: a few damped Gauss–Newton steps from a start
//! (the SDP fix, a tracker's prediction), the fix covariance from the Fisher information,
//! and the normalised residuals.
//!
//! # Model
//! Reading i of RSU i at $\varphi_i$ has mean
//! $\mu_i(\theta) = P_{0,i} - 10\gamma_i \log_{10}(\max(\lVert\theta-\varphi_i\rVert, d_0)/d_0)$
//! and variance $\sigma_i^2$ = the model's σ² plus `extra_noise_db`² (the receivers'
//! noise the snapshot averages, for instance). The residual is $r_i = P_i - \mu_i(\hat\theta)$.
//! With $H$ the Jacobian of μ at the fix and $W = \mathrm{diag}(1/\sigma_i^2)$, the fix
//! covariance is $(H^\top W H)^{-1}$ and, whitened, the residual vector has covariance
//! $S = I - W^{1/2} H (H^\top W H)^{-1} H^\top W^{1/2}$ (rank N − 2), so the normalised
//! residual $z_i = (r_i/\sigma_i)/\sqrt{S_{ii}}$ is N(0, 1) without a fault, to first order.
//!
//! # Reference
//! Eq. 1–2 of the paper (path loss, ML estimator); the residual covariance is the
//! least-squares one (Brown, "A baseline GPS RAIM scheme", 1992).

use cv2x_rss_model::{Observation, Position, RsuId};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

use crate::error::{Error, Result};

/// The ML fix of one set of readings.
#[derive(Debug, Clone, PartialEq)]
pub struct MlFix {
    /// θ̂ (m).
    pub position: Position,
    /// The fix covariance (H^T W H)^{-1} (m²).
    pub covariance: Matrix2<f64>,
    /// The RSUs of the readings, in input order.
    pub rsus: Vec<RsuId>,
    /// Residuals r_i (dB).
    pub residuals: Vec<f64>,
    /// σ_i (dB).
    pub sigmas: Vec<f64>,
    /// Normalised residuals z_i (N(0, 1) fault-free).
    pub normalized: Vec<f64>,
    /// Σ (r_i/σ_i)², the residual test statistic (χ²(N − 2) fault-free).
    pub chi2: f64,
    /// Gauss–Newton iterations run.
    pub iterations: u32,
    /// The first-order gain of the normalised residuals on the path-loss exponents the
    /// readings were resolved with, row-major N × N: entry (i, j) is
    /// $\partial z_i/\partial\hat\gamma_j = S_{ij}\,(10\log_{10}(d_j/d_0)/\sigma_j)/\sqrt{S_{ii}}$,
    /// $d_j$ the fix's distance to RSU j. An error ε_j of γ̂_j shifts r_j by
    /// $10\log_{10}(d_j/d_0)\,\varepsilon_j$; the fix absorbs the part of that shift
    /// along the position directions (the projection S), and what is left reaches every
    /// reading's z, not only reading j's. [`MlFix::gamma_gain`] reads one entry; the
    /// monitor's γ̂ allowance ([`crate::GammaAllowance`]) is built on it.
    pub gamma_gains: Vec<f64>,
    /// The second-order expected value of each normalised residual at the fix, in σ
    /// units: the bias the ML fix's nonlinearity gives a fault-free z (Cook, Tsai & Wei
    /// 1986, "Bias in nonlinear regression", Biometrika 73): whitened,
    /// $\mathrm{E}\[r\] \approx -\tfrac12 S a$ with $a_i = \mathrm{tr}(\nabla^2\mu_i\,P)/\sigma_i$,
    /// $\nabla^2\mu_i = -\frac{10\gamma_i}{\ln 10}\,(I - 2u_iu_i^\top)/d_i^2$ ($u_i$ the unit
    /// vector from RSU i to the fix), P the fix covariance and S the residual projection
    /// above; divided by $\sqrt{S_{ii}}$ like z. Near a close pass it reaches +0.5–0.8 σ at
    /// N = 3 (`examples/residual_bias.rs`), which a monitor adding up z over every
    /// vehicle that passes the RSU would take for a fault; [`crate::MonitorGate::samples`]
    /// subtracts it.
    pub curvature_bias: Vec<f64>,
    /// Each reading's fault signature, whitened and normalised like z: reading i's
    /// $w_i = \sqrt{S_{ii}}\,(1,\ \partial\mu_i/\partial\varphi_{i,x},\ \partial\mu_i/\partial\varphi_{i,y})/\sigma_i$,
    /// the change of $\mathrm{E}\[z_i\]$ per dB of power bias of RSU i and per metre of
    /// its displacement (the RSU standing at surveyed + δ). A fault β = (bias, δx, δy)
    /// of RSU i shifts the whitened residual vector by $S e_i\, x_i^\top\beta$ and so
    /// $\mathrm{E}\[z_i\]$ by $w_i^\top\beta$ to first order; the other readings' z move
    /// too, but their shift is not needed for RSU i's likelihood ratio
    /// ([`crate::SignatureMonitor`]). $\partial\mu_i/\partial\varphi_i = -\nabla_\theta\mu_i$
    /// (the mean depends on θ − φ); 0 inside d0, where the model is flat.
    pub fault_signatures: Vec<[f64; 3]>,
}

impl MlFix {
    /// Degrees of freedom of the residual test, N − 2.
    pub fn dof(&self) -> usize {
        self.rsus.len().saturating_sub(2)
    }

    /// $\partial z_i/\partial\hat\gamma_j$ (σ units per unit of exponent), from
    /// [`MlFix::gamma_gains`]; 0 outside the readings.
    pub fn gamma_gain(&self, i: usize, j: usize) -> f64 {
        let n = self.rsus.len();
        if i < n && j < n { self.gamma_gains[i * n + j] } else { 0.0 }
    }
}

const LN10: f64 = std::f64::consts::LN_10;

fn sigma(o: &Observation, extra_noise_db: f64) -> f64 {
    (o.path_loss.sigma_db().powi(2) + extra_noise_db * extra_noise_db).sqrt()
}

fn mean_and_gradient(o: &Observation, theta: Position) -> (f64, Vector2<f64>) {
    let m = &o.path_loss;
    let diff = theta - o.rsu_position;
    let d = diff.norm();
    let ten_g = 10.0 * m.exponent();
    if d <= m.d0_m() {
        // Inside d0 the model is flat (the clamp of the simulator and of Eq. 1).
        (m.p0_dbm(), Vector2::zeros())
    } else {
        (m.p0_dbm() - ten_g * (d / m.d0_m()).log10(), -ten_g / LN10 * diff / (d * d))
    }
}

fn cost(obs: &[&Observation], sig: &[f64], theta: Position) -> f64 {
    obs.iter().zip(sig).map(|(o, s)| ((o.rssi_dbm - mean_and_gradient(o, theta).0) / s).powi(2)).sum()
}

/// Directions searched by [`likelihood_ratio_radius`] (every 22.5°).
const LR_DIRECTIONS: usize = 16;

/// Beyond this radius (m) the likelihood-ratio region is treated as unbounded: the
/// search stops and returns it (an honest, useless level).
pub(crate) const LR_MAX_RADIUS_M: f64 = 2000.0;

/// The radius of the likelihood-ratio confidence region of a fix: the largest distance
/// from `center` (the ML fix) to the boundary of
/// $\{\theta : C(\theta) - C(\hat\theta) \le k^2\}$, $C$ the cost of Eq. 2 (the
/// χ² of the readings), searched along [`LR_DIRECTIONS`] rays (doubling, then
/// bisection to 1 mm). The first crossing along each ray is taken, so the region is
/// that of the fix's own minimum; a mirror minimum is the ambiguity term's job.
///
/// Why: the fault-free level $\sqrt{\lambda_{\max}(P)\,k^2}$ is the radius of the
/// Wald ellipse, which linearises the model at the fix. A log-distance reading's error
/// is multiplicative in range, so near an RSU P is very thin in one direction and the
/// ellipse misses the truth far more often than α. The likelihood-ratio region follows
/// the cost's real shape (Bates & Watts, *Nonlinear Regression Analysis*, 1988, §6.1:
/// its coverage is much closer to nominal than the linearised region's).
pub(crate) fn likelihood_ratio_radius(
    observations: &[&Observation],
    extra_noise_db: f64,
    center: Position,
    k2: f64,
) -> f64 {
    let sig: Vec<f64> = observations.iter().map(|o| sigma(o, extra_noise_db)).collect();
    let c0 = cost(observations, &sig, center);
    let inside = |p: Position| cost(observations, &sig, p) - c0 <= k2;
    let mut worst: f64 = 0.0;
    for k in 0..LR_DIRECTIONS {
        let angle = k as f64 * std::f64::consts::TAU / LR_DIRECTIONS as f64;
        let u = Vector2::new(angle.cos(), angle.sin());
        let (mut lo, mut hi) = (0.0, 1.0);
        while inside(center + u * hi) {
            if hi >= LR_MAX_RADIUS_M {
                return LR_MAX_RADIUS_M;
            }
            lo = hi;
            hi *= 2.0;
        }
        while hi - lo > 1e-3 {
            let mid = 0.5 * (lo + hi);
            if inside(center + u * mid) { lo = mid } else { hi = mid }
        }
        worst = worst.max(hi);
    }
    worst
}

/// Refines `start` to the ML fix of `observations` (Levenberg–Marquardt on Eq. 2, at
/// most `max_iterations` steps) and returns it with its covariance and residuals.
///
/// # Errors
/// [`Error::TooFewReadings`] below 3 readings; [`Error::NonFinite`] for a non-finite
/// RSSI, RSU position or start; [`Error::SingularGeometry`] when the information at the
/// fix is singular.
///
/// # Units
/// dBm, metres.
pub fn ml_fix(
    observations: &[&Observation],
    start: Position,
    extra_noise_db: f64,
    max_iterations: u32,
) -> Result<MlFix> {
    let n = observations.len();
    if n < 3 {
        return Err(Error::TooFewReadings { found: n, needed: 3 });
    }
    if !(start.x.is_finite() && start.y.is_finite()) {
        return Err(Error::NonFinite { what: "start position" });
    }
    for o in observations {
        if !o.rssi_dbm.is_finite() {
            return Err(Error::NonFinite { what: "RSSI" });
        }
        if !(o.rsu_position.x.is_finite() && o.rsu_position.y.is_finite()) {
            return Err(Error::NonFinite { what: "RSU position" });
        }
    }
    let sig: Vec<f64> = observations.iter().map(|o| sigma(o, extra_noise_db)).collect();
    let mut theta = start;
    let mut lambda = 1e-3;
    let mut c = cost(observations, &sig, theta);
    let mut iterations = 0;
    for _ in 0..max_iterations {
        iterations += 1;
        let (mut a, mut g) = (Matrix2::zeros(), Vector2::zeros());
        for (o, s) in observations.iter().zip(&sig) {
            let (mu, h) = mean_and_gradient(o, theta);
            let w = 1.0 / (s * s);
            a += w * h * h.transpose();
            g += w * h * (o.rssi_dbm - mu);
        }
        let mut stepped = false;
        for _ in 0..30 {
            let damped = a + lambda * Matrix2::from_diagonal(&a.diagonal().map(|v| v.max(1e-12)));
            let Some(inv) = damped.try_inverse() else {
                lambda *= 10.0;
                continue;
            };
            let delta = inv * g;
            let cand = theta + delta;
            let cc = cost(observations, &sig, cand);
            if cc <= c {
                theta = cand;
                c = cc;
                lambda = (lambda * 0.3).max(1e-9);
                stepped = delta.norm() > 1e-6;
                break;
            }
            lambda *= 10.0;
        }
        if !stepped {
            break;
        }
    }
    finish(observations, &sig, theta, iterations)
}

fn finish(observations: &[&Observation], sig: &[f64], theta: Position, iterations: u32) -> Result<MlFix> {
    let n = observations.len();
    let mut h = DMatrix::<f64>::zeros(n, 2);
    let mut r = DVector::<f64>::zeros(n);
    for (i, (o, s)) in observations.iter().zip(sig).enumerate() {
        let (mu, grad) = mean_and_gradient(o, theta);
        h[(i, 0)] = grad.x / s;
        h[(i, 1)] = grad.y / s;
        r[i] = (o.rssi_dbm - mu) / s;
    }
    let info: Matrix2<f64> = {
        let m = h.transpose() * &h;
        Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)])
    };
    // A relative conditioning floor: a near-singular information has no usable inverse.
    let tr = info.trace();
    if !(tr.is_finite() && tr > 0.0 && info.determinant() > 1e-12 * tr * tr) {
        return Err(Error::SingularGeometry);
    }
    let covariance = info.try_inverse().ok_or(Error::SingularGeometry)?;
    let cov_d = DMatrix::from_row_slice(2, 2, covariance.as_slice());
    // Column-major slice of a symmetric matrix: the transpose is itself.
    let s = DMatrix::<f64>::identity(n, n) - &h * cov_d * h.transpose();
    let normalized = (0..n).map(|i| r[i] / s[(i, i)].max(1e-12).sqrt()).collect();
    // ∂r_j/∂γ̂_j = 10 log10(d_j/d0) (the prediction falls by that much per unit of
    // exponent); whitened by σ_j, projected by S, normalised like z_i. Inside d0 the
    // model is flat and the exponent does not enter.
    let lever: Vec<f64> = observations
        .iter()
        .zip(sig)
        .map(|(o, s)| {
            let d = nalgebra::distance(&theta, &o.rsu_position).max(o.path_loss.d0_m());
            10.0 * (d / o.path_loss.d0_m()).log10() / s
        })
        .collect();
    let mut gamma_gains = Vec::with_capacity(n * n);
    for i in 0..n {
        let norm = s[(i, i)].max(1e-12).sqrt();
        gamma_gains.extend((0..n).map(|j| s[(i, j)] * lever[j] / norm));
    }
    // The second-order residual bias −½ S a (whitened), a_i = tr(∇²μ_i P)/σ_i; inside
    // d0 the model is flat and has no curvature.
    let curvature = DVector::<f64>::from_iterator(
        n,
        observations.iter().zip(sig).map(|(o, sd)| {
            let diff = theta - o.rsu_position;
            let d2 = diff.norm_squared();
            if d2.sqrt() <= o.path_loss.d0_m() {
                return 0.0;
            }
            let u = diff / d2.sqrt();
            let hessian =
                -(10.0 * o.path_loss.exponent() / LN10) * (Matrix2::identity() - 2.0 * u * u.transpose()) / d2;
            (hessian * covariance).trace() / sd
        }),
    );
    let expected = -0.5 * &s * curvature;
    let curvature_bias = (0..n).map(|i| expected[i] / s[(i, i)].max(1e-12).sqrt()).collect();
    // h holds ∇_θ μ_i / σ_i; a displacement of RSU i moves μ_i by −∇_θ μ_i · δ.
    let fault_signatures = (0..n)
        .map(|i| {
            let root = s[(i, i)].max(0.0).sqrt();
            [root / sig[i], -root * h[(i, 0)], -root * h[(i, 1)]]
        })
        .collect();
    Ok(MlFix {
        position: theta,
        covariance,
        rsus: observations.iter().map(|o| o.rsu).collect(),
        residuals: (0..n).map(|i| r[i] * sig[i]).collect(),
        sigmas: sig.to_vec(),
        normalized,
        chi2: r.norm_squared(),
        iterations,
        gamma_gains,
        curvature_bias,
        fault_signatures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::LogDistance;

    fn obs(id: u32, x: f64, y: f64, rssi: f64) -> Observation {
        Observation {
            rsu: RsuId::from(id),
            rsu_position: Position::new(x, y),
            rssi_dbm: rssi,
            path_loss: LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap(),
        }
    }

    #[test]
    fn noise_free_readings_give_the_true_position_and_zero_residuals() {
        let truth = Position::new(20.0, 5.0);
        let pts = [(0.0, 0.0), (60.0, 0.0), (30.0, 15.0), (10.0, 15.0)];
        let o: Vec<Observation> = pts
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let d: f64 = nalgebra::distance(&truth, &Position::new(x, y));
                obs(i as u32, x, y, -40.0 - 30.0 * d.log10())
            })
            .collect();
        let refs: Vec<&Observation> = o.iter().collect();
        let f = ml_fix(&refs, Position::new(25.0, 8.0), 0.0, 50).unwrap();
        assert!(nalgebra::distance(&f.position, &truth) < 1e-6);
        assert!(f.chi2 < 1e-12);
        assert_eq!(f.dof(), 2);
    }

    /// A hand-computed residual: at θ = (10, 0) an RSU at the origin, P0 = −40 dBm, γ = 3,
    /// predicts −40 − 30 log10(10) = −70 dBm; a reading of −66 dBm leaves r = +4 dB.
    #[test]
    fn the_residual_at_a_given_fix_is_the_hand_computed_one() {
        let o = [obs(0, 0.0, 0.0, -66.0), obs(1, 20.0, 0.0, -70.0), obs(2, 10.0, 10.0, -70.0)];
        let refs: Vec<&Observation> = o.iter().collect();
        let sig = [2.0, 2.0, 2.0];
        let f = finish(&refs, &sig, Position::new(10.0, 0.0), 0).unwrap();
        assert!((f.residuals[0] - 4.0).abs() < 1e-12);
        assert!(f.residuals[1].abs() < 1e-12 && f.residuals[2].abs() < 1e-12);
        assert!((f.chi2 - 4.0).abs() < 1e-12);
    }

    /// The gain against an independent computation: refit with γ̂_j moved by ±δ and
    /// difference the normalised residuals (central differences, so the error is O(δ²)
    /// plus the refit's convergence). The readings are noise-free: the gain is the
    /// first-order term, and the change of S with γ̂ multiplies the residuals, which
    /// vanish there (with 1 dB of noise the two differ by about 1.5 %).
    #[test]
    fn the_gamma_gain_is_the_finite_difference_of_the_refitted_residuals() {
        let truth = Position::new(22.0, 4.0);
        let pts = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0), (-10.0, 13.0)];
        let noise = [0.0; 4];
        let build = |j: usize, dg: f64| -> Vec<Observation> {
            pts.iter()
                .enumerate()
                .map(|(i, &(x, y))| {
                    let d: f64 = nalgebra::distance(&truth, &Position::new(x, y));
                    let mut o = obs(i as u32, x, y, -40.0 - 30.0 * d.log10() + noise[i]);
                    if i == j {
                        o.path_loss = o.path_loss.with_exponent(3.0 + dg).unwrap();
                    }
                    o
                })
                .collect()
        };
        let fit = |o: &[Observation]| {
            let refs: Vec<&Observation> = o.iter().collect();
            ml_fix(&refs, truth, 0.0, 100).unwrap()
        };
        let base = fit(&build(0, 0.0));
        let delta = 1e-4;
        for j in 0..pts.len() {
            let up = fit(&build(j, delta));
            let down = fit(&build(j, -delta));
            for i in 0..pts.len() {
                let fd = (up.normalized[i] - down.normalized[i]) / (2.0 * delta);
                let g = base.gamma_gain(i, j);
                assert!((fd - g).abs() < 1e-3 * (1.0 + g.abs()), "dz{i}/dγ{j}: {fd} vs {g}");
            }
        }
        // Own-reading gains are positive (a larger γ̂ predicts a weaker reading, so the
        // residual grows) and at least one cross gain is not negligible: the fix spreads
        // one RSU's γ̂ error over the others' residuals.
        assert!((0..4).all(|i| base.gamma_gain(i, i) > 0.0));
        assert!(base.gamma_gain(0, 1).abs() > 0.1 * base.gamma_gain(0, 0));
        assert!(base.gamma_gain(4, 0).abs() < f64::EPSILON);
    }

    /// The fault signature against an independent computation: noise-free readings with
    /// RSU j's *true* position moved by a small δ (or its power by a small b), refitted
    /// from the truth; the change of z_j over the step is wᵀβ to first order (central
    /// differences). Only reading j's own z is the signature's (the others move too).
    #[test]
    fn the_fault_signature_is_the_finite_difference_of_the_refitted_residual() {
        let truth = Position::new(22.0, 4.0);
        let pts = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0), (-10.0, 13.0)];
        // beta = (bias dB, dx m, dy m) applied to RSU j's link.
        let build = |j: usize, beta: [f64; 3]| -> Vec<Observation> {
            pts.iter()
                .enumerate()
                .map(|(i, &(x, y))| {
                    let (bias, at) = if i == j {
                        (beta[0], Position::new(x + beta[1], y + beta[2]))
                    } else {
                        (0.0, Position::new(x, y))
                    };
                    let d: f64 = nalgebra::distance(&truth, &at);
                    obs(i as u32, x, y, -40.0 - 30.0 * d.log10() + bias)
                })
                .collect()
        };
        let fit = |o: &[Observation]| {
            let refs: Vec<&Observation> = o.iter().collect();
            ml_fix(&refs, truth, 0.0, 100).unwrap()
        };
        let base = fit(&build(0, [0.0; 3]));
        let h = 1e-4;
        for j in 0..pts.len() {
            for k in 0..3 {
                let mut up = [0.0; 3];
                up[k] = h;
                let down = up.map(|v| -v);
                let fd = (fit(&build(j, up)).normalized[j] - fit(&build(j, down)).normalized[j]) / (2.0 * h);
                let w = base.fault_signatures[j][k];
                assert!((fd - w).abs() < 1e-4 * (1.0 + w.abs()), "dz{j}/dβ{k}: {fd} vs {w}");
            }
        }
        // A stronger reading (a positive bias) raises z; moving the RSU towards the
        // vehicle does too (RSU 0 at (0, −3) moved in +x approaches (22, 4)).
        assert!(base.fault_signatures[0][0] > 0.0 && base.fault_signatures[0][1] > 0.0);
    }

    #[test]
    fn two_readings_are_refused_and_nan_is_refused() {
        let o = [obs(0, 0.0, 0.0, -66.0), obs(1, 20.0, 0.0, -70.0)];
        let refs: Vec<&Observation> = o.iter().collect();
        assert!(matches!(ml_fix(&refs, Position::origin(), 0.0, 10), Err(Error::TooFewReadings { .. })));
        let o = [obs(0, 0.0, 0.0, f64::NAN), obs(1, 20.0, 0.0, -70.0), obs(2, 10.0, 10.0, -70.0)];
        let refs: Vec<&Observation> = o.iter().collect();
        assert!(matches!(ml_fix(&refs, Position::origin(), 0.0, 10), Err(Error::NonFinite { .. })));
    }

    #[test]
    fn the_likelihood_ratio_radius_is_the_wald_radius_when_the_model_is_locally_linear() {
        // With σ = 0.01 dB the region is a few cm across, where the log-distance model
        // is linear: the LR region is then the Wald ellipse, and its largest radius is
        // √(λmax(P)·k²). Two independent computations: the cost searched along rays
        // against the covariance from the Jacobian.
        let model = LogDistance::new(-40.0, 2.7, 1.0, 0.01).unwrap();
        let truth = Position::new(20.0, 4.0);
        let obs: Vec<Observation> = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0), (-10.0, 13.0)]
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let p = Position::new(x, y);
                Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: p,
                    path_loss: model,
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)),
                }
            })
            .collect();
        let refs: Vec<&Observation> = obs.iter().collect();
        let fix = ml_fix(&refs, truth, 0.0, 20).unwrap();
        let k2 = -2.0 * 1e-3f64.ln();
        let p = fix.covariance;
        let lmax = 0.5 * (p[(0, 0)] + p[(1, 1)]) + (0.25 * (p[(0, 0)] - p[(1, 1)]).powi(2) + p[(0, 1)].powi(2)).sqrt();
        let wald = (lmax * k2).sqrt();
        let lr = likelihood_ratio_radius(&refs, 0.0, fix.position, k2);
        // 16 rays sample the ellipse's boundary every 22.5°: the sampled maximum is at
        // least cos(11.25°)-ish of the true one for this near-isotropic case.
        assert!(lr <= wald * 1.001 && lr >= wald * 0.95, "LR {lr} vs Wald {wald}");
    }

    #[test]
    fn the_curvature_bias_is_the_monte_carlo_mean_of_the_residuals() {
        // Three staggered RSUs, the vehicle in lane 0 10 m past the near one (the
        // integrity table's layout): the ML fix's z has a clear positive mean there
        // (≈ +0.6), which its second-order expected value accounts for. Reference: the
        // mean over 3000 seeded noise draws, an independent estimate of E[z].
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let truth = Position::new(130.0, 1.75);
        let rsus = [Position::new(120.0, -1.0), Position::new(150.0, 15.0), Position::new(90.0, 15.0)];
        let noise = Normal::new(0.0, (4.0f64 + 0.125).sqrt()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut raw, mut corrected, mut n) = ([0.0; 3], [0.0; 3], 0.0);
        for _ in 0..3000 {
            let o: Vec<Observation> = rsus
                .iter()
                .enumerate()
                .map(|(i, q)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: *q,
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(q, &truth)) + noise.sample(&mut rng),
                    path_loss: model,
                })
                .collect();
            let refs: Vec<&Observation> = o.iter().collect();
            let Ok(f) = ml_fix(&refs, truth, 0.5, 20) else { continue };
            for k in 0..3 {
                raw[k] += f.normalized[k];
                corrected[k] += f.normalized[k] - f.curvature_bias[k];
            }
            n += 1.0;
        }
        assert!(n > 2900.0, "{n} fixes");
        // The near RSU's z is biased (the monitor's false alarms at N = 3) ...
        assert!(raw[0] / n > 0.3, "mean z of the near RSU {}", raw[0] / n);
        // ... and less its curvature bias it is centred, on every reading (the standard
        // error of a mean of 3000 draws of a unit variance is 0.018).
        for (k, c) in corrected.iter().enumerate() {
            assert!((c / n).abs() < 0.1, "reading {k}: mean corrected z {}", c / n);
        }
    }
}
