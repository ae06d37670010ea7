//! The particle-filter start: a Rao-Blackwellised bootstrap particle filter over the
//! motion state `[x, vₓ, y, v_y]`, with the vehicle's power offset b marginalised per
//! particle by a scalar Kalman filter, run from a (re)start until its cloud is Gaussian
//! enough to hand over to the iterated EKF ([`crate::ParticleStart`]).
//!
//! # Why
//! Outside the RSUs' hull, in the first seconds, the posterior is not Gaussian: the true
//! track and its mirror behind the first RSU (driving away) fit the readings alike, and a
//! Gaussian — or a bank of five — has to guess which until the geometry decides. A
//! particle cloud carries both, weighted by their likelihood, without a grid of
//! hypotheses.
//!
//! # The model
//! - **Particles** $s^{(j)} = [x, v_x, y, v_y]$ drawn from the start prior around the SDP
//!   fix (the prior of the Gaussian-sum start, [`crate::InitialSigma`]: the fix ± 10 m,
//!   $v_x \sim N(0, 15^2)$, $v_y \sim N(0, 1)$), equal weights.
//! - **Offset, marginalised** (Rao-Blackwellisation; Doucet, de Freitas, Murphy & Russell
//!   2000): b enters every reading of Eq. 1 additively, $z_i = m_i(p) + b + e_i$, so given
//!   a particle's position b is a linear-Gaussian problem. Each particle carries
//!   $b \sim N(\mu_b, s_b^2)$ (the prior of the offset state, or the vehicle's last estimate
//!   on a restart), updated exactly by a scalar Kalman step and drifting with the offset's
//!   random walk.
//! - **Prediction** (bootstrap proposal, Gordon, Salmond & Smith 1993): each particle moves
//!   by the constant-velocity model (Eq. 22–24) with a DWNA acceleration
//!   $a \sim N(0, \sigma_a^2)$ held over the step, per axis — exactly the model whose
//!   covariance is [`crate::model::process_noise`].
//! - **Weight**: the readings' likelihood with b integrated out. For Gaussian readings
//!   (variance $R_i$ of [`crate::model::linearise`], with the se(γ̂ᵢ) term) and residuals
//!   $r_i = z_i - m_i(p) - \mu_b$,
//!   $-2\ln p(z \mid p) = \min_b\big[\sum_i (r_i + \mu_b - b)^2/R_i + (b - \mu_b)^2/s_b^2\big] +
//!   \ln(1 + s_b^2 \sum_i R_i^{-1}) + \sum_i \ln R_i + \text{const}$,
//!   exact (the marginal of $N(m + \mu_b\mathbf 1, R + s_b^2\mathbf 1\mathbf 1^\top)$). With
//!   the Huber likelihood the squared terms are the Huber cost $2\rho_k$ at the IRLS
//!   estimate of b (one reweighting, the weights of the Gaussian estimate's residuals),
//!   the Laplace approximation the iterated EKF's bank weights use too. With the road
//!   prior, $-((|l| - w)/s)^2/2$ outside the corridor (the MAP cost's term).
//! - **Resampling**: systematic (Kitagawa 1996; filterpy `systematic_resample`) when the
//!   effective sample size $1/\sum_j w_j^2$ falls under a fraction of N (STYLE rule 30),
//!   then **regularised** (Musso, Oudjane & Le Gland 2001): each copy is moved by a draw
//!   of the Gaussian kernel $N(0, h^2\hat\Sigma)$, $\hat\Sigma$ the cloud's covariance and
//!   $h = \tfrac12 (4/(N(d+2)))^{1/(d+4)}$ — half the optimal bandwidth for a Gaussian
//!   density, the halving Silverman (1986, §4.2.1) advises for a multimodal one. Without
//!   it the near-deterministic motion (DWNA noise moves a particle by millimetres per
//!   step) would leave copies of a few particles.
//! - **The estimate** while the filter runs is the cloud's moments (the MMSE estimate and
//!   its covariance), b's included: $\mathrm{E}(b) = \sum w_j\mu_{b,j}$,
//!   $\mathrm{Var}(b) = \sum w_j (s_{b,j}^2 + (\mu_{b,j} - \mathrm{E}(b))^2)$, and b's
//!   cross-covariance with the motion state.
//!
//! # Hand-over
//! [`Cloud::gaussian_enough`]: the iterated EKF gets the cloud's moments once (1) the
//! cloud is no wider than one hypothesis of the Gaussian-sum start is when it is started
//! (position σ ≤ [`InitialSigma::position_m`](crate::InitialSigma::position_m) per axis,
//! vₓ σ ≤ [`ParticleStart::max_vx_sigma_mps`](crate::ParticleStart::max_vx_sigma_mps)):
//! the widths at which the IEKF is known to work here; (2) the direction of travel is
//! decided: at least
//! [`ParticleStart::direction_probability`](crate::ParticleStart::direction_probability)
//! of the weight on one sign of vₓ (the mirror is the other direction, and in the first
//! second the two are too close for the cloud to be bimodal); and (3) along every principal axis
//! of the cloud's covariance $\hat\Sigma$, the weighted excess kurtosis of the whitened
//! coordinate $u = e^\top(s - \bar s)/\sqrt\lambda$, $\sum_j w_j u_j^4 - 3$, lies within
//! ±[`ParticleStart::kurtosis_tolerance`](crate::ParticleStart::kurtosis_tolerance)
//! (default 0.5). Why the kurtosis: two modes of equal weight and width, a distance
//! $2a$ component-σ apart, have excess kurtosis $-2a^4/(1 + a^2)^2$ along the line
//! joining them, which is −0.5 at $a = 1$, exactly where the mixture starts being
//! bimodal (separation 2σ; Robertson & Fryer 1969); a small far mode makes it large and
//! positive (weight 1 % at 10σ: +23). So a cloud that holds the true track and its
//! mirror fails whatever its width, a Gaussian one passes (the sampling standard error
//! of the kurtosis of 1000 particles is $\sqrt{24/N} \approx 0.15$). The axes are the
//! principal ones because two modes' separation dominates the covariance, which then
//! has its largest axis along it; a multivariate sum (Mardia's $\beta_2$) would dilute one
//! bimodal axis in three Gaussian ones. A cloud that has not passed after
//! [`ParticleStart::max_duration_s`](crate::ParticleStart::max_duration_s) is handed over
//! anyway.
//!
//! # Reference
//! N. J. Gordon, D. J. Salmond, A. F. M. Smith, "Novel approach to nonlinear/non-Gaussian
//! Bayesian state estimation", IEE Proc. F 140(2), 1993. A. Doucet, N. de Freitas, K.
//! Murphy, S. Russell, "Rao-Blackwellised particle filtering for dynamic Bayesian
//! networks", UAI 2000. G. Kitagawa, "Monte Carlo filter and smoother for non-Gaussian
//! nonlinear state space models", JCGS 5(1), 1996. C. Musso, N. Oudjane, F. Le Gland,
//! "Improving regularised particle filters", in *Sequential Monte Carlo Methods in
//! Practice*, 2001. C. A. Robertson, J. G. Fryer, "Some descriptive properties of normal
//! mixtures", Skand. Aktuarietidskr. 1969.
#![allow(non_snake_case)]

use cv2x_rss_model::{Error, Observation, Position, Result};
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::config::ParticleStart;
use crate::filter::{Gaussian, UpdateSettings, positive_definite};
use crate::model::{OFFSET, has_offset, huber_cost, huber_weight, linearise};

/// One particle: the motion state and the Gaussian of the offset given its history.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Particle {
    s: Vector4<f64>,
    /// $\mu_b$ (dB).
    b: f64,
    /// $s_b^2$ (dB²); 0 without the offset state.
    b_var: f64,
}

/// The particle cloud of a start (module docs).
#[derive(Debug, Clone)]
pub struct Cloud {
    particles: Vec<Particle>,
    log_weights: Vec<f64>,
    rng: ChaCha8Rng,
    settings: ParticleStart,
    /// Whether b is an unknown (the offset state is on).
    offset: bool,
    /// When the cloud was drawn (s).
    started_s: f64,
    /// The road's unit direction of the last prediction (of the start before one), or
    /// `None` for the axes: the frame of the regularisation kernel.
    direction: Option<nalgebra::Vector2<f64>>,
    /// Systematic resamplings so far.
    resamplings: u64,
}

/// The prior a cloud is drawn from.
#[derive(Debug, Clone, Copy)]
pub struct StartPrior {
    /// The mean of `[x, vₓ, y, v_y]` (the SDP fix, zero velocity).
    pub mean: Vector4<f64>,
    /// The standard deviations of the same.
    pub sigma: Vector4<f64>,
    /// The offset's mean and variance (dB, dB²), `None` without the offset state.
    pub offset: Option<(f64, f64)>,
    /// The road's unit direction at the start fix when the start is road-aligned
    /// ([`RssTrackConfig::align_to_road`](crate::RssTrackConfig::align_to_road)): then
    /// `sigma[1]` and `sigma[3]` are the velocity's σ along and across it, and the draw is
    /// rotated into the frame. `None`: along x and y.
    pub direction: Option<nalgebra::Vector2<f64>>,
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

impl Cloud {
    /// Draws `settings.particles` particles from `prior` with the stream `seed`
    /// (ChaCha8, so the draw is the same on every platform and thread count).
    pub fn new(prior: &StartPrior, settings: ParticleStart, seed: u64, time_s: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (b, b_var) = prior.offset.unwrap_or((0.0, 0.0));
        let n = settings.particles;
        let particles = (0..n)
            .map(|_| {
                let mut s = prior.mean;
                let mut z = [0.0; 4];
                // The same four normals in the same order with or without a road, so a
                // road along x draws the axis-aligned cloud bit for bit.
                for (i, zi) in z.iter_mut().enumerate() {
                    *zi = prior.sigma[i] * standard_normal(&mut rng);
                }
                match prior.direction {
                    None => {
                        for i in 0..4 {
                            s[i] += z[i];
                        }
                    }
                    Some(u) => {
                        // Position and velocity drawn along and across the road and
                        // rotated by θ, p = R(θ)(z₀, z₂), v = R(θ)(z₁, z₃): the position
                        // prior is isotropic, but rotating its draw too makes the cloud
                        // of a rotated world the rotated cloud, draw for draw.
                        let (px, py) = rotate(u, z[0], z[2]);
                        let (vx, vy) = rotate(u, z[1], z[3]);
                        s[0] += px;
                        s[1] += vx;
                        s[2] += py;
                        s[3] += vy;
                    }
                }
                Particle { s, b, b_var }
            })
            .collect();
        Cloud {
            particles,
            log_weights: vec![0.0; n],
            rng,
            settings,
            offset: prior.offset.is_some(),
            started_s: time_s,
            resamplings: 0,
            direction: prior.direction,
        }
    }

    /// How long the cloud has run at `time_s` (s).
    pub fn age_s(&self, time_s: f64) -> f64 {
        time_s - self.started_s
    }

    /// The number of particles.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// Whether the cloud has no particle (never, once built with a valid setting).
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// Systematic resamplings so far.
    pub fn resamplings(&self) -> u64 {
        self.resamplings
    }

    /// Moves every particle over `dt_s` with its own DWNA acceleration draw, and lets
    /// each offset Gaussian drift (`drift` dB/√s). The draw is `accel` = (σ_along,
    /// σ_across) along and across the road of unit direction `direction`, rotated into
    /// the frame — a draw of $N(0, \Sigma_a)$ with the road-aligned $\Sigma_a$ of
    /// [`crate::model::process_noise_along`] — or along x and y for `None`. With a
    /// nonzero `turn_rad` (the road's turn over the step at the cloud's mean, see
    /// [`crate::model::road_turn`]) each particle first moves by the road-following
    /// transition [`crate::model::road_transition`]; at 0 by the constant-velocity one.
    pub fn predict(
        &mut self,
        dt_s: f64,
        accel: [f64; 2],
        drift: f64,
        direction: Option<nalgebra::Vector2<f64>>,
        turn_rad: f64,
    ) {
        if dt_s <= 0.0 {
            return;
        }
        self.direction = direction;
        let turn = (turn_rad.abs() > 0.0).then(|| crate::model::road_transition::<4>(dt_s, turn_rad));
        let (g0, g1) = (0.5 * dt_s * dt_s, dt_s);
        for p in &mut self.particles {
            let along = accel[0] * standard_normal(&mut self.rng);
            let across = accel[1] * standard_normal(&mut self.rng);
            let (ax, ay) = match direction {
                None => (along, across),
                Some(u) => rotate(u, along, across),
            };
            match &turn {
                None => {
                    p.s[0] += p.s[1] * dt_s + g0 * ax;
                    p.s[1] += g1 * ax;
                    p.s[2] += p.s[3] * dt_s + g0 * ay;
                    p.s[3] += g1 * ay;
                }
                Some(f) => p.s = f * p.s + Vector4::new(g0 * ax, g1 * ax, g0 * ay, g1 * ay),
            }
            if self.offset {
                p.b_var += drift * drift * dt_s;
            }
        }
    }

    /// Weighs every particle by the readings' likelihood with b marginalised (module
    /// docs), updates its offset Gaussian, and resamples when the effective sample size
    /// falls under its threshold.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (`sigma_db`) for a model with σ = 0;
    /// [`Error::SingularInformation`] when no particle has a finite weight (the caller
    /// restarts from the SDP fix).
    pub fn update(&mut self, readings: &[Observation], s: &UpdateSettings<'_>) -> Result<()> {
        let n = readings.len();
        let mut r = vec![0.0; n];
        let mut var = vec![0.0; n];
        // Looked up once per epoch, not per particle.
        let se: Vec<Option<f64>> = readings.iter().map(|o| s.gamma_std_errors.get(&o.rsu).copied()).collect();
        for (p, lw) in self.particles.iter_mut().zip(&mut self.log_weights) {
            let mut log_r = 0.0;
            for (i, o) in readings.iter().enumerate() {
                let l = linearise::<4>(&p.s, o, se[i])?;
                r[i] = o.rssi_dbm - l.mean_dbm - p.b;
                var[i] = l.variance_db2;
                // ln Rᵢ differs between particles only through the se(γ̂ᵢ) term; without
                // it, it is the same for all and cancels in the normalisation.
                if se[i].is_some() {
                    log_r += l.variance_db2.ln();
                }
            }
            // The Gaussian estimate of b, then one IRLS reweighting for Huber.
            let b_hat = |w: &dyn Fn(usize) -> f64| {
                let (mut info, mut grad) = (0.0, 0.0);
                for i in 0..n {
                    info += w(i) / var[i];
                    grad += w(i) * r[i] / var[i];
                }
                if p.b_var > 0.0 {
                    let post = 1.0 / (1.0 / p.b_var + info);
                    (post * grad, post, info)
                } else {
                    (0.0, 0.0, info)
                }
            };
            let (mut db, mut post, mut info) = b_hat(&|_| 1.0);
            if s.huber_k.is_some() {
                let w: Vec<f64> = (0..n).map(|i| huber_weight((r[i] - db) / var[i].sqrt(), s.huber_k)).collect();
                (db, post, info) = b_hat(&|i| w[i]);
            }
            let mut cost = 0.0;
            for i in 0..n {
                cost += huber_cost((r[i] - db) / var[i].sqrt(), s.huber_k);
            }
            if p.b_var > 0.0 {
                cost += db * db / p.b_var + (1.0 + p.b_var * info).ln();
                p.b += db;
                p.b_var = post;
            }
            if let Some(road) = s.road
                && let Some((e, _)) = road.excess(&Position::new(p.s[0], p.s[2]))
            {
                cost += (e / road.softness_m).powi(2);
            }
            *lw += -0.5 * (cost + log_r);
        }
        let top = self.log_weights.iter().copied().filter(|w| !w.is_nan()).fold(f64::NEG_INFINITY, f64::max);
        if !top.is_finite() {
            return Err(Error::SingularInformation);
        }
        for lw in &mut self.log_weights {
            *lw = if lw.is_nan() { f64::NEG_INFINITY } else { *lw - top };
        }
        if self.ess() < self.settings.resample_below * self.len() as f64 {
            self.resample();
        }
        Ok(())
    }

    /// The normalised weights.
    fn weights(&self) -> Vec<f64> {
        let w: Vec<f64> = self.log_weights.iter().map(|l| l.exp()).collect();
        let total: f64 = w.iter().sum();
        w.into_iter().map(|v| v / total).collect()
    }

    /// The effective sample size $1/\sum_j w_j^2$ (Kish; Liu 1996).
    pub fn ess(&self) -> f64 {
        let w = self.weights();
        1.0 / w.iter().map(|v| v * v).sum::<f64>()
    }

    /// Systematic resampling (one uniform, N evenly spaced pointers into the cumulative
    /// weights), then the regularisation kernel of the module docs.
    fn resample(&mut self) {
        let w = self.weights();
        let n = self.len();
        let u: f64 = self.rng.random::<f64>();
        let mut out = Vec::with_capacity(n);
        let (mut cum, mut j) = (w[0], 0);
        for i in 0..n {
            let pointer = (u + i as f64) / n as f64;
            while pointer > cum && j + 1 < n {
                j += 1;
                cum += w[j];
            }
            out.push(self.particles[j]);
        }
        self.particles = out;
        self.log_weights.iter_mut().for_each(|l| *l = 0.0);
        self.resamplings += 1;
        let Some((_, cov)) = self.motion_moments() else { return };
        // With a road, the kernel's square root is taken in road coordinates,
        // $T\,\mathrm{chol}(T^\top\hat\Sigma T)$ with T the rotation of position and velocity
        // by θ: the same kernel N(0, h²Σ̂), but a rotated world then draws the rotated
        // noise (a Cholesky factor does not rotate with its matrix). At θ = 0, T = I
        // and this is the frame's factor bit for bit.
        let t = self.direction.map(rotation4);
        let cov_road = t.map_or(cov, |t| t.transpose() * cov * t);
        let Some(chol) = positive_definite(&cov_road) else { return };
        let d = 4.0;
        let h = 0.5 * (4.0 / (n as f64 * (d + 2.0))).powf(1.0 / (d + 4.0));
        let l = chol.l() * h;
        let l = t.map_or(l, |t| t * l);
        for p in &mut self.particles {
            let z = Vector4::from_fn(|_, _| standard_normal(&mut self.rng));
            p.s += l * z;
        }
    }

    /// The cloud's weighted mean motion state `[x, vₓ, y, v_y]`, `None` for weights
    /// that are not finite.
    pub fn mean_state(&self) -> Option<Vector4<f64>> {
        let w = self.weights();
        if w.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(self.particles.iter().zip(&w).fold(Vector4::zeros(), |m, (p, w)| m + p.s * *w))
    }

    /// The weighted mean and covariance of the motion states.
    fn motion_moments(&self) -> Option<(Vector4<f64>, Matrix4<f64>)> {
        let w = self.weights();
        if w.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mean = self.particles.iter().zip(&w).fold(Vector4::zeros(), |m, (p, w)| m + p.s * *w);
        let cov = self.particles.iter().zip(&w).fold(Matrix4::zeros(), |c, (p, w)| {
            let d = p.s - mean;
            c + d * d.transpose() * *w
        });
        Some((mean, (cov + cov.transpose()) * 0.5))
    }

    /// The cloud's moments as a `D`-state Gaussian (b's moments and cross-covariance
    /// with the motion state when `D` = 5); `None` if they are not finite and positive
    /// definite (the caller resets: STYLE rule 29).
    pub fn moments<const D: usize>(&self) -> Option<Gaussian<D>> {
        let w = self.weights();
        let (mean4, _) = self.motion_moments()?;
        let mut x = SVector::<f64, D>::zeros();
        for i in 0..4 {
            x[i] = mean4[i];
        }
        if has_offset::<D>() {
            x[OFFSET] = self.particles.iter().zip(&w).map(|(p, w)| p.b * w).sum();
        }
        let mut P = SMatrix::<f64, D, D>::zeros();
        for (p, w) in self.particles.iter().zip(&w) {
            let mut v = SVector::<f64, D>::zeros();
            for i in 0..4 {
                v[i] = p.s[i];
            }
            if has_offset::<D>() {
                v[OFFSET] = p.b;
                P[(OFFSET, OFFSET)] += w * p.b_var;
            }
            let d = v - x;
            P += d * d.transpose() * *w;
        }
        let P = (P + P.transpose()) * 0.5;
        positive_definite(&P)?;
        Some(Gaussian { x, P })
    }

    /// The hand-over test of the module docs for a cloud whose position prior was
    /// `position_sigma_m` per axis. With a road's unit direction `direction` the width
    /// tests are along and across it and the direction of travel is the sign of the
    /// along-road velocity (so the test does not depend on the frame); `None`: x and y,
    /// and the sign of vₓ.
    pub fn gaussian_enough(&self, position_sigma_m: f64, direction: Option<nalgebra::Vector2<f64>>) -> bool {
        let Some((mean, cov)) = self.motion_moments() else { return false };
        // The position and velocity variances along (u) and across (n) the road.
        let (pos_along, pos_across, vel_along, u) = match direction {
            None => (cov[(0, 0)], cov[(2, 2)], cov[(1, 1)], nalgebra::Vector2::new(1.0, 0.0)),
            Some(u) => {
                let n = nalgebra::Vector2::new(-u.y, u.x);
                let pos = nalgebra::Matrix2::new(cov[(0, 0)], cov[(0, 2)], cov[(2, 0)], cov[(2, 2)]);
                let vel = nalgebra::Matrix2::new(cov[(1, 1)], cov[(1, 3)], cov[(3, 1)], cov[(3, 3)]);
                (u.dot(&(pos * u)), n.dot(&(pos * n)), u.dot(&(vel * u)), u)
            }
        };
        if pos_along.sqrt() > position_sigma_m
            || pos_across.sqrt() > position_sigma_m
            || vel_along.sqrt() > self.settings.max_vx_sigma_mps
        {
            return false;
        }
        let w = self.weights();
        let forward: f64 = match direction {
            None => self.particles.iter().zip(&w).filter(|(p, _)| p.s[1] > 0.0).map(|(_, w)| w).sum(),
            Some(_) => {
                self.particles.iter().zip(&w).filter(|(p, _)| p.s[1] * u.x + p.s[3] * u.y > 0.0).map(|(_, w)| w).sum()
            }
        };
        if forward.max(1.0 - forward) < self.settings.direction_probability {
            return false;
        }
        let eigen = nalgebra::SymmetricEigen::new(cov);
        (0..4).all(|axis| {
            let lambda = eigen.eigenvalues[axis];
            if !(lambda.is_finite() && lambda > 0.0) {
                return false;
            }
            let e = eigen.eigenvectors.column(axis);
            let kurtosis: f64 = self
                .particles
                .iter()
                .zip(&w)
                .map(|(p, w)| {
                    let u = e.dot(&(p.s - mean)) / lambda.sqrt();
                    w * u.powi(4)
                })
                .sum();
            (kurtosis - 3.0).abs() <= self.settings.kurtosis_tolerance
        })
    }
}

/// `(along, across)` in road coordinates rotated into the frame by the road's unit
/// direction `u` = (cos θ, sin θ): $R(\theta)(a, c)^\top$.
fn rotate(u: nalgebra::Vector2<f64>, along: f64, across: f64) -> (f64, f64) {
    (u.x * along - u.y * across, u.y * along + u.x * across)
}

/// The rotation of the state `[x, vₓ, y, v_y]` from road coordinates
/// `[a, v_a, c, v_c]` (along, across) to the frame, for the road's unit direction `u`:
/// position and velocity each rotated by θ.
fn rotation4(u: nalgebra::Vector2<f64>) -> Matrix4<f64> {
    let (c, s) = (u.x, u.y);
    #[rustfmt::skip]
    let t = Matrix4::new(
        c, 0.0, -s, 0.0,
        0.0, c, 0.0, -s,
        s, 0.0, c, 0.0,
        0.0, s, 0.0, c,
    );
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    use cv2x_rss_model::{LogDistance, RsuId};

    fn settings() -> ParticleStart {
        ParticleStart::default()
    }

    fn prior(offset: Option<(f64, f64)>) -> StartPrior {
        StartPrior {
            mean: Vector4::new(50.0, 0.0, 5.0, 0.0),
            sigma: Vector4::new(10.0, 15.0, 10.0, 1.0),
            offset,
            direction: None,
        }
    }

    #[test]
    fn the_draw_has_the_prior_moments_and_is_reproducible() {
        let a = Cloud::new(&prior(Some((1.0, 9.0))), settings(), 7, 0.0);
        let g = a.moments::<5>().unwrap();
        // 1000 draws: the sample moments are within a few standard errors of the prior.
        assert!((g.x[0] - 50.0).abs() < 1.5 && (g.x[1]).abs() < 2.0, "{}", g.x);
        assert!((g.P[(0, 0)].sqrt() - 10.0).abs() < 1.0 && (g.P[(1, 1)].sqrt() - 15.0).abs() < 1.5);
        // b is not sampled: every particle carries the prior N(1, 9).
        assert!((g.x[OFFSET] - 1.0).abs() < 1e-12 && (g.P[(OFFSET, OFFSET)] - 9.0).abs() < 1e-9);
        let b = Cloud::new(&prior(Some((1.0, 9.0))), settings(), 7, 0.0);
        assert_eq!(a.particles, b.particles);
        let c = Cloud::new(&prior(Some((1.0, 9.0))), settings(), 8, 0.0);
        assert_ne!(a.particles, c.particles);
    }

    #[test]
    fn the_marginalised_offset_weight_is_the_exact_gaussian_marginal() {
        // Two particles, Gaussian readings: the log-weight difference must equal that of
        // N(z; m(p) + μ_b 1, R + s_b² 1 1ᵀ), computed here with a dense inverse.
        let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let rsus = [Position::new(0.0, -1.0), Position::new(30.0, 15.0), Position::new(60.0, -1.0)];
        let readings: Vec<Observation> = rsus
            .iter()
            .enumerate()
            .map(|(i, &q)| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: q,
                rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&Position::new(20.0, 5.0), &q)) + 2.0,
                path_loss: model,
            })
            .collect();
        let mut cloud = Cloud::new(&prior(Some((0.5, 4.0))), ParticleStart { particles: 2, ..settings() }, 1, 0.0);
        cloud.particles[0].s = Vector4::new(20.0, 0.0, 5.0, 0.0);
        cloud.particles[1].s = Vector4::new(26.0, 0.0, 3.0, 0.0);
        let none = BTreeMap::new();
        let s = UpdateSettings { iterations: 1, huber_k: None, gamma_std_errors: &none, road: None };
        // Without resampling (threshold 0), to read the weights.
        cloud.settings.resample_below = 0.0;
        cloud.update(&readings, &s).unwrap();
        let exact = |p: Position| {
            let m: Vec<f64> = rsus.iter().map(|q| model.mean_rssi_dbm(nalgebra::distance(&p, q)) + 0.5).collect();
            let S = nalgebra::DMatrix::<f64>::from_fn(3, 3, |i, j| if i == j { 4.0 + 4.0 } else { 4.0 });
            let r = nalgebra::DVector::from_iterator(3, readings.iter().zip(&m).map(|(o, m)| o.rssi_dbm - m));
            -0.5 * ((r.transpose() * S.clone().try_inverse().unwrap() * &r)[(0, 0)] + S.determinant().ln())
        };
        let want = exact(Position::new(20.0, 5.0)) - exact(Position::new(26.0, 3.0));
        let got = cloud.log_weights[0] - cloud.log_weights[1];
        assert!((got - want).abs() < 1e-9, "{got} against {want}");
        // The offset posterior of the exact particle: the scalar Kalman update, 0.5 + 4/(1 + 3)·(1.5·3)/… by hand:
        // info = 3/4, post = 1/(1/4 + 3/4) = 1, mean = 0.5 + 1·(3 · 1.5/4) = 1.625.
        assert!((cloud.particles[0].b - 1.625).abs() < 1e-9 && (cloud.particles[0].b_var - 1.0).abs() < 1e-12);
    }

    #[test]
    fn systematic_resampling_keeps_the_heavy_particles() {
        let mut cloud = Cloud::new(&prior(None), ParticleStart { particles: 4, ..settings() }, 3, 0.0);
        for (i, p) in cloud.particles.iter_mut().enumerate() {
            p.s = Vector4::new(i as f64, 0.0, 0.0, 0.0);
        }
        // Weights 0.5, 0.5, 0, 0: systematic resampling gives exactly two copies of each.
        cloud.log_weights = vec![0.0, 0.0, f64::NEG_INFINITY, f64::NEG_INFINITY];
        cloud.resample();
        let mut xs: Vec<f64> = cloud.particles.iter().map(|p| p.s[0].round()).collect();
        xs.sort_by(f64::total_cmp);
        assert_eq!(xs, vec![0.0, 0.0, 1.0, 1.0]);
        assert_eq!(cloud.resamplings(), 1);
    }

    #[test]
    fn a_bimodal_cloud_is_not_gaussian_enough_and_a_gaussian_one_is() {
        let narrow = StartPrior {
            mean: Vector4::new(50.0, 7.0, 5.0, 0.0),
            sigma: Vector4::new(1.0, 1.0, 1.0, 0.3),
            ..prior(None)
        };
        let mut cloud = Cloud::new(&narrow, settings(), 11, 0.0);
        assert!(cloud.gaussian_enough(10.0, None), "a Gaussian draw");
        // Move half the particles 6 m (6σ) along x: the cloud's σx ≈ 3.2 m still passes
        // the width test, but its excess kurtosis along x is −2·3⁴/(1 + 3²)² = −1.62.
        for p in cloud.particles.iter_mut().step_by(2) {
            p.s[0] += 6.0;
        }
        assert!(!cloud.gaussian_enough(10.0, None), "two modes 6 m apart");
        // Too wide in vₓ: the prior.
        let wide = Cloud::new(&prior(None), settings(), 11, 0.0);
        assert!(!wide.gaussian_enough(10.0, None));
        // Narrow, Gaussian, but the direction undecided (vₓ = 1 ± 1 m/s).
        let slow = StartPrior { mean: Vector4::new(50.0, 1.0, 5.0, 0.0), ..narrow };
        assert!(!Cloud::new(&slow, settings(), 11, 0.0).gaussian_enough(10.0, None));
    }
}
