//! The posterior Cramér–Rao bound of a constant-velocity track under **correlated**
//! shadowing: the shadowing of every heard link as a first-order Gauss–Markov state
//! ([`GaussMarkovShadowing`], [`ShadowedPcrb`], [`track_posterior_crb_shadowed`]).
//!
//! # Model
//! Reading $k$ of link $i$ (vehicle ↔ RSU $\varphi_i$) is
//!
//! $$y_{i,k} = \mu_i(\theta_k) + s_{i,k} + n_{i,k},\qquad n_{i,k} \sim \mathcal N(0, \sigma_{n,i,k}^2)\ \text{white},$$
//!
//! with $\mu_i$ Eq. 1 of the paper and $s_{i,k}$ the link's shadowing, Gudmundson's
//! exponentially correlated process along the vehicle's path (Gudmundson 1991): over a
//! step in which the vehicle moves $\Delta s_k$ metres,
//!
//! $$s_{i,k+1} = \rho_k\, s_{i,k} + w_{i,k},\qquad \rho_k = e^{-\Delta s_k / d_c},\qquad
//!   w_{i,k} \sim \mathcal N\big(0, \sigma_s^2 (1 - \rho_k^2)\big),$$
//!
//! stationary with variance $\sigma_s^2$, so $\operatorname{cov}(s_{i,k}, s_{i,l}) =
//! \sigma_s^2 \prod_{m=k}^{l-1}\rho_m$; links are independent of each other and of the
//! motion. A link's state enters with its stationary prior $\mathcal N(0, \sigma_s^2)$ the
//! first time it is heard; a link not heard at a step only propagates. The white part
//! $\sigma_n^2$ is a per-reading input (the receiver noise; in this project's simulator
//! it is halved when the snapshot reading is the mean of both logs' readings).
//!
//! # Augmented state and recursion
//! The state is $[\,x_{\text{kin}},\ s_1, \dots, s_M\,]$, where $x_{\text{kin}}$ is the
//! kinematic state (`[x, vx, y, vy]`, optionally followed by nuisance states such as a
//! power offset) with the linear-Gaussian transition $x_{k+1} = F_k x_k + v_k$,
//! $v_k \sim \mathcal N(0, Q_k)$. The augmented transition is block diagonal,
//! $A_k = \operatorname{diag}(F_k, \rho_k I_M)$, with noise
//! $\operatorname{diag}(Q_k, \sigma_s^2(1-\rho_k^2) I_M)$, and reading $(i,k)$ has the
//! Jacobian row $[\,\nabla_{x}\mu_i(\theta_k)^\top,\ e_i^\top\,]$.
//!
//! Tichavský, Muravchik & Nehorai's (1998) recursion for the Bayesian information $J_k$ of
//! the state at step $k$ is, for linear-Gaussian dynamics and by the matrix-inversion
//! lemma (module docs of [`crate::bounds::pcrb`]),
//! $J_{k+1} = (A_k J_k^{-1} A_k^\top + \tilde Q_k)^{-1} + E[\tilde H^\top R^{-1} \tilde H]$.
//! The DWNA $Q_k$ is singular and so, at ρ = 1 (a static vehicle), is the shadow block of
//! $\tilde Q_k$; this module therefore runs the recursion in **covariance** form,
//! $B_k = J_k^{-1}$:
//!
//! $$B^-_{k+1} = A_k B_k A_k^\top + \tilde Q_k,\qquad
//!   B_{k+1} = B^-_{k+1} - B^-_{k+1}\tilde H^\top \big(\tilde H B^-_{k+1}\tilde H^\top + R\big)^{-1} \tilde H B^-_{k+1},$$
//!
//! which is the same matrix (Woodbury) and needs neither $Q^{-1}$ nor $B^{-1}$: only the
//! innovation covariance $S = \tilde H B^- \tilde H^\top + R$ (one row per reading of the
//! epoch, $R \succ 0$) is factored, by Cholesky, and the update is written
//! $B - V^\top V$ with $V = L^{-1}\tilde H B^-$, symmetric by construction. It is the
//! covariance recursion of the (extended) Kalman filter evaluated at the truth, which is
//! what the PCRB is for a linear-Gaussian transition. The prediction is applied by
//! blocks: $F B_{xx} F^\top + Q$, $\rho F B_{xs}$, $\rho^2 B_{ss} + \sigma_s^2(1-\rho^2) I$.
//!
//! # Approximations (stated)
//! - As in [`crate::bounds::pcrb`], the expectation over the state of the measurement
//!   information is replaced by its value along the given **true** trajectory: the
//!   Jacobians are evaluated at the true positions.
//! - ρₖ is **conditioned on the true track**: it is computed from the distance the true
//!   trajectory moves between consecutive steps, $\Delta s_k = \lVert\theta_{k+1} -
//!   \theta_k\rVert$, so the bound does not carry the information the dependence of ρ on
//!   the (unknown) position would add. Every link propagates with the same ρₖ at every
//!   step, heard or not, so across a gap the correlation is $e^{-L/d_c}$ with $L$ the path
//!   length of the true track over the gap; a simulator that decays by the straight-line
//!   distance since the link's last sample (as `cv2x-scenario` does) agrees exactly on a
//!   straight drive and decays slightly less on a curve.
//! - A link's state is dropped (marginalised: in covariance form, its row and column are
//!   deleted) after the last epoch that uses it ([`ShadowedPcrb::forget`]); that is exact,
//!   as no later reading depends on it.
//!
//! # Properties (tested)
//! - As ρ → 0 (decorrelation distance → 0) the shadow states are fresh at every step and
//!   the bound equals the i.i.d. PCRB ([`crate::bounds::track_posterior_crb`]) with
//!   σ² = σ_s² + σ_n².
//! - It equals the marginal, at the last step, of the batch Bayesian information of the
//!   whole trajectory with the readings' full covariance
//!   $\Sigma_{(i,k),(j,l)} = \delta_{ij}\,\sigma_s^2 \prod\rho + \delta_{ij}\delta_{kl}\,\sigma_n^2$.
//! - It is never below the i.i.d. bound with the white variance σ_n² alone (a genie that
//!   knew the shadowing), and it does not decrease as σ_s grows. It can be **below** the
//!   i.i.d. bound with the same total variance σ_s² + σ_n²: with slowly varying shadowing
//!   and little white noise, differences of a link's consecutive readings cancel the
//!   shadowing and carry the change of the range.
//!
//! # Reference
//! P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér–Rao bounds for
//! discrete-time nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1998.
//! M. Gudmundson, "Correlation model for shadow fading in mobile radio systems",
//! Electronics Letters 27(23), 1991 (the exponential autocorrelation
//! $R(\Delta s) = \sigma^2 e^{-\Delta s/d_c}$, AR(1) when sampled).

use nalgebra::{Cholesky, DMatrix, DVector, Matrix2, Matrix4, SymmetricEigen};

use crate::bounds::fisher::{Link, mean_gradient};
use crate::bounds::pcrb::{PcrbStep, check_track_times, invert_spd4};
use crate::deployment::Epoch;
use crate::error::{Error, Result};
use crate::motion::dwna_process_noise;
use crate::types::{Position, RsuId};

/// Relative tolerance for the symmetry of user-supplied matrices (covariance, noise).
const SYMMETRY_TOL: f64 = 1e-9;

/// The state indices of x and y in the kinematic order `[x, vx, y, vy, …]`.
const POS: [usize; 2] = [0, 2];

/// Gudmundson's first-order Gauss–Markov shadowing: standard deviation σ_s and
/// decorrelation distance d_c (module docs).
///
/// # Units
/// σ_s in dB, d_c in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMarkovShadowing {
    sigma_db: f64,
    decorrelation_m: f64,
}

impl GaussMarkovShadowing {
    /// Shadowing of standard deviation `sigma_db` (≥ 0) that decorrelates over
    /// `decorrelation_m` (> 0; `f64::INFINITY` is static shadowing, ρ = 1).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `shadowing_sigma_db` or `decorrelation_m`.
    pub fn new(sigma_db: f64, decorrelation_m: f64) -> Result<Self> {
        crate::param::non_negative("shadowing_sigma_db", sigma_db)?;
        if decorrelation_m.is_nan() || decorrelation_m <= 0.0 {
            return Err(Error::invalid("decorrelation_m", decorrelation_m, "must be > 0 (∞: static shadowing)"));
        }
        Ok(GaussMarkovShadowing { sigma_db, decorrelation_m })
    }

    /// σ_s (dB).
    pub fn sigma_db(&self) -> f64 {
        self.sigma_db
    }

    /// d_c (m).
    pub fn decorrelation_m(&self) -> f64 {
        self.decorrelation_m
    }

    /// $\rho = e^{-\Delta s/d_c}$, the correlation of a link's shadowing across a move of
    /// `moved_m` metres (Gudmundson 1991).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (name `moved_m`) unless `moved_m` is finite and ≥ 0.
    pub fn correlation(&self, moved_m: f64) -> Result<f64> {
        crate::param::non_negative("moved_m", moved_m)?;
        Ok((-moved_m / self.decorrelation_m).exp())
    }
}

/// One reading as the shadowed bound needs it: the link it belongs to, the gradient of
/// its mean with respect to the kinematic state at the true state, and the variance of
/// its white (non-shadowing) noise.
///
/// # Units
/// Gradient in dB per state unit (dB/m for positions); variance in dB².
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowedReading {
    /// The link's RSU: readings of the same RSU share one shadow state.
    pub link: RsuId,
    /// $\nabla_{x}\mu_i$, one entry per kinematic state.
    pub gradient: DVector<f64>,
    /// $\sigma_n^2$ of this reading (> 0).
    pub white_variance_db2: f64,
}

/// The posterior CRB with one Gauss–Markov shadow state per live link, advanced one step
/// at a time in covariance form (module docs).
///
/// # Examples
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use cv2x_rss_model::RsuId;
/// use cv2x_rss_model::bounds::{GaussMarkovShadowing, ShadowedPcrb, ShadowedReading};
///
/// // A static vehicle (ρ = 1) hears two RSUs, along x and along y, ten times: each
/// // link's shadowing is a constant bias, so the ten readings of a link are worth one
/// // reading of variance σ_s² + σ_n²/10, not ten of σ_s² + σ_n².
/// let prior = DMatrix::from_diagonal(&DVector::from_vec(vec![1e6, 0.0, 1e6, 0.0]));
/// let mut pcrb = ShadowedPcrb::new(&prior, GaussMarkovShadowing::new(2.0, 10.0)?)?;
/// let reading = |rsu: u32, gx: f64, gy: f64| ShadowedReading {
///     link: RsuId::from(rsu),
///     gradient: DVector::from_vec(vec![gx, 0.0, gy, 0.0]),
///     white_variance_db2: 1.0,
/// };
/// let (f, q) = (DMatrix::identity(4, 4), DMatrix::zeros(4, 4));
/// for k in 0..10 {
///     if k > 0 {
///         pcrb.predict(&f, &q, 0.0)?;
///     }
///     pcrb.update(&[reading(1, 1.0, 0.0), reading(2, 0.0, 1.0)])?;
/// }
/// let per_axis = 1.0 / (1e-6 + 1.0 / (4.0 + 0.1));
/// assert!((pcrb.position_bound()[(0, 0)] - per_axis).abs() < 1e-9);
/// # Ok::<(), cv2x_rss_model::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowedPcrb {
    /// $B_k$ over `[kinematic, shadows of `links` in order]`.
    covariance: DMatrix<f64>,
    /// The number of kinematic states.
    kinematic: usize,
    /// The link of each shadow state, in state order.
    links: Vec<RsuId>,
    shadowing: GaussMarkovShadowing,
}

/// Checks that `m` is `n` × `n`, finite, symmetric and positive semi-definite.
fn check_covariance(m: &DMatrix<f64>, n: usize, name: &'static str) -> Result<()> {
    if m.nrows() != n || m.ncols() != n {
        return Err(Error::invalid(name, m.nrows() as f64, format!("must be {n} × {n} (the kinematic states)")));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { name });
    }
    let scale = m.amax();
    if (m - m.transpose()).amax() > SYMMETRY_TOL * scale {
        return Err(Error::invalid(name, (m - m.transpose()).amax(), "the matrix is not symmetric"));
    }
    let min_eig = SymmetricEigen::new(symmetrize(m)).eigenvalues.min();
    if min_eig < -SYMMETRY_TOL * scale {
        return Err(Error::invalid(
            name,
            min_eig,
            "the matrix is not positive semi-definite (value: its smallest eigenvalue)",
        ));
    }
    Ok(())
}

fn symmetrize(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

impl ShadowedPcrb {
    /// A recursion started from the prior covariance of the kinematic state
    /// (`[x, vx, y, vy, …]`, at least four states), with no link yet: each link enters
    /// with its stationary prior $\mathcal N(0, \sigma_s^2)$ when first heard.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] or [`Error::NonFinite`] (name `prior_covariance`)
    /// unless it is at least 4 × 4, finite, symmetric and positive semi-definite.
    pub fn new(prior_covariance: &DMatrix<f64>, shadowing: GaussMarkovShadowing) -> Result<Self> {
        let n = prior_covariance.nrows();
        if n < 4 {
            return Err(Error::invalid("prior_covariance", n as f64, "needs at least the four states [x, vx, y, vy]"));
        }
        check_covariance(prior_covariance, n, "prior_covariance")?;
        Ok(ShadowedPcrb { covariance: symmetrize(prior_covariance), kinematic: n, links: Vec::new(), shadowing })
    }

    /// The shadowing model.
    pub fn shadowing(&self) -> GaussMarkovShadowing {
        self.shadowing
    }

    /// The links with a shadow state, in state order.
    pub fn links(&self) -> &[RsuId] {
        &self.links
    }

    /// Advances one step: the kinematic state by `transition` $F$ with `process_noise`
    /// $Q$, every shadow state by ρ = [`GaussMarkovShadowing::correlation`]`(moved_m)`
    /// (`moved_m`: the distance the true track moves over the step):
    /// $B^- = A B A^\top + \operatorname{diag}(Q, \sigma_s^2(1-\rho^2) I)$, $A = \operatorname{diag}(F, \rho I)$.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite `transition`; [`Error::InvalidParameter`] or
    /// [`Error::NonFinite`] for a matrix of the wrong size (names `transition`,
    /// `process_noise`), a `process_noise` that is not symmetric positive semi-definite,
    /// or a negative `moved_m`. A failed step leaves the recursion unchanged.
    ///
    /// # Reference
    /// Tichavský, Muravchik & Nehorai (1998), linear-dynamics case; Gudmundson (1991).
    pub fn predict(&mut self, transition: &DMatrix<f64>, process_noise: &DMatrix<f64>, moved_m: f64) -> Result<()> {
        let n = self.kinematic;
        if transition.nrows() != n || transition.ncols() != n {
            return Err(Error::invalid("transition", transition.nrows() as f64, "must match the kinematic states"));
        }
        if transition.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name: "transition" });
        }
        check_covariance(process_noise, n, "process_noise")?;
        let rho = self.shadowing.correlation(moved_m)?;
        let innovation = self.shadowing.sigma_db * self.shadowing.sigma_db * (1.0 - rho * rho);
        let m = self.links.len();
        let p = &self.covariance;
        let mut next = DMatrix::zeros(n + m, n + m);
        let kk = transition * p.view((0, 0), (n, n)) * transition.transpose() + process_noise;
        next.view_mut((0, 0), (n, n)).copy_from(&kk);
        if m > 0 {
            let ks = transition * p.view((0, n), (n, m)) * rho;
            next.view_mut((0, n), (n, m)).copy_from(&ks);
            next.view_mut((n, 0), (m, n)).copy_from(&ks.transpose());
            let mut ss = p.view((n, n), (m, m)) * (rho * rho);
            for i in 0..m {
                ss[(i, i)] += innovation;
            }
            next.view_mut((n, n), (m, m)).copy_from(&ss);
        }
        self.covariance = symmetrize(&next);
        Ok(())
    }

    /// Adds the readings of the current step (any number, any links; an empty slice
    /// changes nothing): links not yet in the state enter with $\mathcal N(0, \sigma_s^2)$,
    /// then $B \leftarrow B - B\tilde H^\top S^{-1}\tilde H B$, $S = \tilde H B \tilde H^\top + R$.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (name `gradient`) for a gradient whose length is not
    /// the number of kinematic states, (name `white_variance_db2`) for a variance that is
    /// not finite and > 0; [`Error::NonFinite`] (name `gradient`);
    /// [`Error::SingularInformation`] if $S$ cannot be factored. A failed update leaves
    /// the recursion unchanged.
    pub fn update(&mut self, readings: &[ShadowedReading]) -> Result<()> {
        let n = self.kinematic;
        for r in readings {
            if r.gradient.len() != n {
                return Err(Error::invalid("gradient", r.gradient.len() as f64, "needs one entry per kinematic state"));
            }
            if r.gradient.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite { name: "gradient" });
            }
            if !(r.white_variance_db2.is_finite() && r.white_variance_db2 > 0.0) {
                return Err(Error::invalid(
                    "white_variance_db2",
                    r.white_variance_db2,
                    "must be finite and > 0 (a reading without white noise would fix its shadowed range)",
                ));
            }
        }
        if readings.is_empty() {
            return Ok(());
        }
        let mut links = self.links.clone();
        for r in readings {
            if !links.contains(&r.link) {
                links.push(r.link);
            }
        }
        let size = n + links.len();
        let mut p = self.covariance.clone().resize(size, size, 0.0);
        let prior = self.shadowing.sigma_db * self.shadowing.sigma_db;
        for i in n + self.links.len()..size {
            p[(i, i)] = prior;
        }
        let rows = readings.len();
        let mut h = DMatrix::zeros(rows, size);
        let mut r_diag = DVector::zeros(rows);
        for (row, r) in readings.iter().enumerate() {
            h.view_mut((row, 0), (1, n)).copy_from(&r.gradient.transpose());
            if let Some(k) = links.iter().position(|l| *l == r.link) {
                h[(row, n + k)] = 1.0;
            }
            r_diag[row] = r.white_variance_db2;
        }
        let hp = &h * &p;
        let s = &hp * h.transpose() + DMatrix::from_diagonal(&r_diag);
        let chol = Cholesky::new(symmetrize(&s)).ok_or(Error::SingularInformation)?;
        let v = chol.l().solve_lower_triangular(&hp).ok_or(Error::SingularInformation)?;
        let updated = symmetrize(&(p - v.transpose() * v));
        if updated.iter().any(|x| !x.is_finite()) {
            return Err(Error::SingularInformation);
        }
        self.covariance = updated;
        self.links = links;
        Ok(())
    }

    /// Drops the shadow state of `link` (marginalises it out: exact for every later step
    /// if no later reading uses the link). Returns whether it had one.
    pub fn forget(&mut self, link: RsuId) -> bool {
        let Some(k) = self.links.iter().position(|l| *l == link) else { return false };
        let i = self.kinematic + k;
        let c = std::mem::replace(&mut self.covariance, DMatrix::zeros(0, 0));
        self.covariance = c.remove_row(i).remove_column(i);
        self.links.remove(k);
        true
    }

    /// The bound on the kinematic state's error covariance (the leading block of $B_k$).
    pub fn kinematic_bound(&self) -> DMatrix<f64> {
        self.covariance.view((0, 0), (self.kinematic, self.kinematic)).into_owned()
    }

    /// The bound on the position error covariance (x, y), m².
    pub fn position_bound(&self) -> Matrix2<f64> {
        let c = &self.covariance;
        Matrix2::new(c[(POS[0], POS[0])], c[(POS[0], POS[1])], c[(POS[1], POS[0])], c[(POS[1], POS[1])])
    }

    /// The bound on the error variance of `link`'s shadowing (dB²), if it has a state.
    pub fn shadow_bound_db2(&self, link: RsuId) -> Option<f64> {
        let k = self.links.iter().position(|l| *l == link)?;
        let i = self.kinematic + k;
        Some(self.covariance[(i, i)])
    }

    /// The full augmented bound $B_k$ (kinematic states, then [`ShadowedPcrb::links`]).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.covariance
    }
}

/// For each epoch index, the links whose last measured epoch it is (after which their
/// shadow states can be dropped exactly). `measured[k]` says whether epoch k's readings
/// are used.
pub fn last_uses(epochs: &[Epoch], measured: impl Fn(usize) -> bool) -> Vec<Vec<RsuId>> {
    let mut last = std::collections::BTreeMap::new();
    for (k, e) in epochs.iter().enumerate() {
        if measured(k) {
            for o in &e.observations {
                last.insert(o.rsu, k);
            }
        }
    }
    let mut out = vec![Vec::new(); epochs.len()];
    for (rsu, k) in last {
        out[k].push(rsu);
    }
    out
}

/// The readings of an epoch at the true position `truth` for the `[x, vx, y, vy]`
/// state: the gradient of Eq. 1 ([`crate::bounds::position_information`]'s, zero inside
/// the d0 disc) and, as the white variance, **the square of each observation's
/// `path_loss.sigma_db()`**.
///
/// # Errors
/// As [`crate::bounds::position_information`].
pub fn epoch_shadowed_readings(epoch: &Epoch, truth: Position) -> Result<Vec<ShadowedReading>> {
    epoch
        .observations
        .iter()
        .map(|o| {
            let g = mean_gradient(&truth, &Link::from(o))?;
            let sigma = o.path_loss.sigma_db();
            Ok(ShadowedReading {
                link: o.rsu,
                gradient: DVector::from_vec(vec![g.x, 0.0, g.y, 0.0]),
                white_variance_db2: sigma * sigma,
            })
        })
        .collect()
}

/// [`crate::bounds::track_posterior_crb`] under Gauss–Markov shadowing: the same steps
/// (start from `prior_information` at the first epoch, DWNA steps, readings only at
/// locatable epochs), with one shadow state per heard link (module docs) and ρ from the
/// true track's move between consecutive epochs.
///
/// **Each observation's `path_loss.sigma_db()` is read as the white part σ_n of that
/// reading**; the shadowing's σ_s and d_c are `shadowing`. Resolve the epochs with models
/// that carry σ_n (e.g. [`crate::LogDistance::with_sigma_db`]).
///
/// `information` of each [`PcrbStep`] is the inverse of its (kinematic) bound.
///
/// # Errors
/// As [`crate::bounds::track_posterior_crb`]; [`Error::SingularInformation`] if a
/// bound cannot be inverted for its `information`.
///
/// # Units
/// Positions in metres, times in seconds, `accel_sigma_mps2` = (σ_ax, σ_ay) in m/s².
///
/// # Reference
/// Tichavský, Muravchik & Nehorai (1998); Gudmundson (1991); SPEC §2 and §6.
pub fn track_posterior_crb_shadowed(
    epochs: &[Epoch],
    truth: &[Position],
    prior_information: &Matrix4<f64>,
    accel_sigma_mps2: [f64; 2],
    shadowing: GaussMarkovShadowing,
) -> Result<Vec<PcrbStep>> {
    check_track_times(epochs, truth)?;
    let prior = invert_spd4(prior_information)?;
    let mut pcrb = ShadowedPcrb::new(&DMatrix::from_column_slice(4, 4, prior.as_slice()), shadowing)?;
    let forget = last_uses(epochs, |k| epochs[k].is_locatable());
    let mut out = Vec::with_capacity(epochs.len());
    for (k, (epoch, &position)) in epochs.iter().zip(truth).enumerate() {
        if k > 0 {
            let dt = epoch.time_s - epochs[k - 1].time_s;
            let q = dwna_process_noise(dt, accel_sigma_mps2[0], accel_sigma_mps2[1])?;
            let f = crate::motion::cv_transition(dt);
            let moved = nalgebra::distance(&truth[k - 1], &position);
            pcrb.predict(
                &DMatrix::from_column_slice(4, 4, f.as_slice()),
                &DMatrix::from_column_slice(4, 4, q.as_slice()),
                moved,
            )?;
        }
        let measured = epoch.is_locatable();
        if measured {
            pcrb.update(&epoch_shadowed_readings(epoch, position)?)?;
            for &link in &forget[k] {
                pcrb.forget(link);
            }
        }
        let bound = Matrix4::from_iterator(pcrb.kinematic_bound().iter().copied());
        let information = invert_spd4(&bound)?;
        out.push(PcrbStep { bound, information, measured });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::pcrb::track_posterior_crb;
    use crate::bounds::test_support::model;
    use crate::deployment::Observation;
    use crate::motion::cv_transition;
    use crate::types::VehicleId;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// A drive along y = 2 m past RSUs on both sides of the road every 40 m, hearing the
    /// three nearest (two at every fifth epoch: predict-only there), with the path-loss
    /// σ of every observation `sigma` (the white part for the shadowed bound, the total
    /// for the i.i.d. one). Returns the epochs and the true positions.
    fn drive(steps: usize, dt: f64, speed: f64, sigma: f64) -> (Vec<Epoch>, Vec<Position>) {
        let m = model(3.0, sigma);
        let rsus: Vec<Position> =
            (0..16).map(|i| Position::new(40.0 * f64::from(i / 2), if i % 2 == 0 { -6.0 } else { 12.0 })).collect();
        let mut epochs = Vec::new();
        let mut truth = Vec::new();
        for k in 0..steps {
            let t = dt * k as f64;
            let p = Position::new(30.0 + speed * t, 2.0);
            let mut near: Vec<(f64, usize)> =
                rsus.iter().enumerate().map(|(i, q)| (nalgebra::distance(&p, q), i)).collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let heard = if k % 5 == 4 { 2 } else { 3 };
            let mut observations: Vec<Observation> = near[..heard]
                .iter()
                .map(|&(_, i)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: -80.0,
                    path_loss: m,
                })
                .collect();
            observations.sort_by_key(|o| o.rsu);
            epochs.push(Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations });
            truth.push(p);
        }
        (epochs, truth)
    }

    fn prior() -> Matrix4<f64> {
        Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0 / 9.0, 1.0 / 225.0, 1.0 / 9.0, 1.0))
    }

    fn dyn4(m: &Matrix4<f64>) -> DMatrix<f64> {
        DMatrix::from_column_slice(4, 4, m.as_slice())
    }

    /// The smallest eigenvalue of `a − b`, relative to the trace of `b`.
    fn loewner_gap(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
        SymmetricEigen::new(a - b).eigenvalues.min() / b.trace()
    }

    #[test]
    fn as_the_decorrelation_vanishes_the_bound_is_the_iid_pcrb_with_the_total_variance() {
        // ρ = e^{−Δs/d_c} = 0 for any move when d_c → 0: every step's shadowing is a
        // fresh N(0, σ_s²) draw independent of the rest, so each reading's noise is white
        // with variance σ_s² + σ_n². Heard sets change along the drive and every fifth
        // epoch is predict-only.
        let (sigma_s, sigma_n) = (3.0, 1.0);
        let (white, _) = drive(80, 0.1, 27.8, sigma_n);
        let (total, truth) = drive(80, 0.1, 27.8, f64::hypot(sigma_s, sigma_n));
        let shadowing = GaussMarkovShadowing::new(sigma_s, 1e-9).unwrap();
        let ours = track_posterior_crb_shadowed(&white, &truth, &prior(), [0.5, 1.0], shadowing).unwrap();
        let iid = track_posterior_crb(&total, &truth, &prior(), [0.5, 1.0]).unwrap();
        assert_eq!(ours.len(), iid.len());
        for (a, b) in ours.iter().zip(&iid) {
            assert_eq!(a.measured, b.measured);
            assert_relative_eq!(a.bound, b.bound, max_relative = 1e-9, epsilon = 1e-12);
        }
        // Not a vacuous comparison: at 10 m decorrelation the bound is different.
        let ten = GaussMarkovShadowing::new(sigma_s, 10.0).unwrap();
        let correlated = track_posterior_crb_shadowed(&white, &truth, &prior(), [0.5, 1.0], ten).unwrap();
        let last = correlated.len() - 1;
        assert!(correlated[last].position_mse_m2() > 1.05 * iid[last].position_mse_m2());
    }

    #[test]
    fn a_static_vehicle_sees_a_constant_bias_per_link() {
        // Hand computation. A vehicle that does not move (Δs = 0, so ρ = 1) with its
        // velocity known (prior variance 1e-20) and no process noise hears the same three
        // RSUs K times. Link i's shadowing is one constant s_i ~ N(0, σ_s²), so the K
        // readings y_{i,k} = μ_i(θ) + s_i + n_{i,k} are worth their mean, of variance
        // σ_s² + σ_n²/K, and the links are independent:
        //   B_pos = (J_prior,pos + Σ_i ∇μ_i ∇μ_iᵀ / (σ_s² + σ_n²/K))⁻¹.
        let (sigma_s, sigma_n, k_max) = (2.5, 1.5, 7usize);
        let (mut epochs, _) = drive(1, 0.1, 0.0, sigma_n);
        let still = epochs[0].clone();
        epochs = (0..k_max).map(|k| Epoch { time_s: 0.1 * k as f64, ..still.clone() }).collect();
        let truth = vec![Position::new(30.0, 2.0); k_max];
        let prior = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 1e20, 1e-4, 1e20));
        let shadowing = GaussMarkovShadowing::new(sigma_s, 10.0).unwrap();
        let steps = track_posterior_crb_shadowed(&epochs, &truth, &prior, [0.0, 0.0], shadowing).unwrap();
        let mut info = Matrix2::identity() * 1e-4;
        let per_link = sigma_s * sigma_s + sigma_n * sigma_n / k_max as f64;
        for o in &still.observations {
            let g = mean_gradient(&truth[0], &Link::from(o)).unwrap();
            info += g * g.transpose() / per_link;
        }
        let expected = info.try_inverse().unwrap();
        let last = steps.last().unwrap();
        assert_relative_eq!(last.position_bound(), expected, max_relative = 1e-9);
        // K i.i.d. readings of variance σ_s² + σ_n² would claim K times less.
        let iid = (info - Matrix2::identity() * 1e-4) * per_link / (sigma_s * sigma_s + sigma_n * sigma_n);
        assert!(last.position_mse_m2() > 3.0 * (iid * k_max as f64).try_inverse().unwrap().trace());
    }

    /// One reading of the batch model: step, link, gradient over that step's
    /// `[x, vx, y, vy]`, white variance.
    type BatchReading = (usize, RsuId, nalgebra::Vector4<f64>, f64);

    /// The batch reference: the Bayesian information of the whole trajectory
    /// u = (x_0, …, x_K), J = P_X⁻¹ + Hᵀ Σ⁻¹ H, with P_X the motion prior's covariance
    /// (x_{k+1} = F_k x_k + w_k, built from x_0 and the w's) and Σ the readings' full
    /// covariance Σ_{(i,k),(j,l)} = δ_ij σ_s² Π_{m=k}^{l−1} ρ_m + δ_ij δ_kl σ_n²,
    /// inverted by brute force; returns the last step's 4 × 4 block of J⁻¹.
    fn batch_last_block(
        p0: &Matrix4<f64>,
        steps: &[(Matrix4<f64>, Matrix4<f64>)],
        rho: &[f64],
        sigma_s: f64,
        readings: &[BatchReading],
    ) -> Matrix4<f64> {
        let k = steps.len();
        let n = 4 * (k + 1);
        // x = T u with u = (x_0, w_0, …, w_{K−1}), cov(u) = diag(P_0, Q_0, …).
        let mut t = DMatrix::<f64>::zeros(n, n);
        let mut cov_u = DMatrix::<f64>::zeros(n, n);
        t.view_mut((0, 0), (4, 4)).copy_from(&Matrix4::identity());
        cov_u.view_mut((0, 0), (4, 4)).copy_from(p0);
        for (j, (f, q)) in steps.iter().enumerate() {
            let prev = t.view((4 * j, 0), (4, n)).into_owned();
            let row = dyn4(f) * prev;
            t.view_mut((4 * (j + 1), 0), (4, n)).copy_from(&row);
            t.view_mut((4 * (j + 1), 4 * (j + 1)), (4, 4)).copy_from(&Matrix4::identity());
            cov_u.view_mut((4 * (j + 1), 4 * (j + 1)), (4, 4)).copy_from(q);
        }
        let p_x = &t * cov_u * t.transpose();
        let m = readings.len();
        let mut h = DMatrix::<f64>::zeros(m, n);
        let mut sigma = DMatrix::<f64>::zeros(m, m);
        for (a, &(ka, la, ref ga, va)) in readings.iter().enumerate() {
            h.view_mut((a, 4 * ka), (1, 4)).copy_from(&ga.transpose());
            for (b, &(kb, lb, _, _)) in readings.iter().enumerate() {
                if la == lb {
                    let (lo, hi) = (ka.min(kb), ka.max(kb));
                    sigma[(a, b)] = sigma_s * sigma_s * rho[lo..hi].iter().product::<f64>();
                }
            }
            sigma[(a, a)] += va;
        }
        let j = p_x.try_inverse().unwrap() + h.transpose() * sigma.try_inverse().unwrap() * h;
        let b = j.try_inverse().unwrap();
        Matrix4::from_iterator(b.view((4 * k, 4 * k), (4, 4)).iter().copied())
    }

    #[test]
    fn the_recursion_is_the_marginal_of_the_batch_information() {
        // Variable steps, a regular Q (so that the batch prior is invertible), links that
        // enter and leave (and are forgotten after their last use), a step without
        // readings, two readings of one link in one step with different white variances;
        // ρ from a drive at 15 m/s, from a static vehicle (ρ = 1), and nearly white.
        let rsus: Vec<Position> = [(0.0, -5.0), (40.0, 12.0), (80.0, -5.0), (120.0, 12.0)]
            .iter()
            .map(|&(x, y)| Position::new(x, y))
            .collect();
        let heard: [&[usize]; 7] = [&[0, 1, 2], &[0, 1], &[], &[1, 2, 2], &[1, 2, 3], &[2, 3], &[3, 1]];
        for (speed, d_c) in [(15.0, 12.0), (0.0, 12.0), (15.0, 0.05), (15.0, 1e4)] {
            let sigma_s = 2.5;
            let p0 = Matrix4::from_diagonal(&nalgebra::Vector4::new(9.0, 100.0, 4.0, 1.0));
            let shadowing = GaussMarkovShadowing::new(sigma_s, d_c).unwrap();
            let mut pcrb = ShadowedPcrb::new(&dyn4(&p0), shadowing).unwrap();
            let mut steps = Vec::new();
            let mut rho = Vec::new();
            let mut readings: Vec<BatchReading> = Vec::new();
            let mut t = 0.0;
            let mut position = Position::new(10.0, 2.0);
            for (k, links) in heard.iter().enumerate() {
                if k > 0 {
                    let dt = [0.1, 0.3, 0.2][k % 3];
                    t += dt;
                    let next = Position::new(10.0 + speed * t, 2.0 + 0.3 * speed * t);
                    let f = cv_transition(dt);
                    let q = dwna_process_noise(dt, 0.8, 0.4).unwrap() + Matrix4::identity() * 0.01;
                    let moved = nalgebra::distance(&position, &next);
                    pcrb.predict(&dyn4(&f), &dyn4(&q), moved).unwrap();
                    steps.push((f, q));
                    rho.push(shadowing.correlation(moved).unwrap());
                    position = next;
                }
                let mut now = Vec::new();
                for (r, &i) in links.iter().enumerate() {
                    let link = Link::new(rsus[i], model(3.0, 1.0));
                    let g = mean_gradient(&position, &link).unwrap();
                    let g4 = nalgebra::Vector4::new(g.x, 0.0, g.y, 0.0);
                    let var = [0.5, 1.0, 0.25][r % 3];
                    now.push(ShadowedReading {
                        link: RsuId::from(i as u32),
                        gradient: DVector::from_column_slice(g4.as_slice()),
                        white_variance_db2: var,
                    });
                    readings.push((k, RsuId::from(i as u32), g4, var));
                }
                pcrb.update(&now).unwrap();
                // RSU 0 is not heard after step 1.
                if k == 1 {
                    assert!(pcrb.forget(RsuId::from(0)));
                }
            }
            let expected = batch_last_block(&p0, &steps, &rho, sigma_s, &readings);
            let got = Matrix4::from_iterator(pcrb.kinematic_bound().iter().copied());
            assert_relative_eq!(got, expected, max_relative = 1e-7, epsilon = 1e-10);
            assert_eq!(pcrb.links().len(), 3);
        }
    }

    #[test]
    fn the_same_total_variance_is_not_an_upper_bound() {
        // Why no "correlated ≥ i.i.d. with σ_s² + σ_n²" property is tested: with shadowing
        // that barely changes over the drive (d_c = 10 km) and little white noise, the
        // difference of a link's consecutive readings cancels the shadowing and leaves
        // the change of μ_i along the track, which the i.i.d. model drowns in σ_s².
        let (sigma_s, sigma_n) = (4.0, 0.2);
        let (white, truth) = drive(120, 0.1, 27.8, sigma_n);
        let (total, _) = drive(120, 0.1, 27.8, f64::hypot(sigma_s, sigma_n));
        let shadowing = GaussMarkovShadowing::new(sigma_s, 1e4).unwrap();
        let ours = track_posterior_crb_shadowed(&white, &truth, &prior(), [0.5, 1.0], shadowing).unwrap();
        let iid = track_posterior_crb(&total, &truth, &prior(), [0.5, 1.0]).unwrap();
        let last = ours.len() - 1;
        assert!(ours[last].position_mse_m2() < iid[last].position_mse_m2());
    }

    #[test]
    fn inputs_are_validated_and_a_failed_step_changes_nothing() {
        assert!(matches!(
            GaussMarkovShadowing::new(-1.0, 10.0),
            Err(Error::InvalidParameter { name: "shadowing_sigma_db", .. })
        ));
        for bad in [0.0, -3.0, f64::NAN] {
            assert!(matches!(
                GaussMarkovShadowing::new(2.0, bad),
                Err(Error::InvalidParameter { name: "decorrelation_m", .. })
            ));
        }
        let shadowing = GaussMarkovShadowing::new(2.0, f64::INFINITY).unwrap();
        assert_relative_eq!(shadowing.correlation(1e6).unwrap(), 1.0);
        assert!(matches!(shadowing.correlation(-1.0), Err(Error::InvalidParameter { name: "moved_m", .. })));
        assert!(matches!(
            ShadowedPcrb::new(&DMatrix::identity(3, 3), shadowing),
            Err(Error::InvalidParameter { name: "prior_covariance", .. })
        ));
        assert!(matches!(
            ShadowedPcrb::new(&(-DMatrix::identity(4, 4)), shadowing),
            Err(Error::InvalidParameter { name: "prior_covariance", .. })
        ));
        let mut pcrb = ShadowedPcrb::new(&DMatrix::identity(4, 4), shadowing).unwrap();
        let good = ShadowedReading {
            link: RsuId::from(1),
            gradient: DVector::from_vec(vec![0.1, 0.0, 0.2, 0.0]),
            white_variance_db2: 1.0,
        };
        pcrb.update(std::slice::from_ref(&good)).unwrap();
        let before = pcrb.clone();
        let short = ShadowedReading { gradient: DVector::zeros(3), ..good.clone() };
        assert!(matches!(pcrb.update(&[short]), Err(Error::InvalidParameter { name: "gradient", .. })));
        let silent = ShadowedReading { white_variance_db2: 0.0, ..good.clone() };
        assert!(matches!(pcrb.update(&[silent]), Err(Error::InvalidParameter { name: "white_variance_db2", .. })));
        let f = DMatrix::identity(4, 4);
        assert!(matches!(
            pcrb.predict(&f, &(-DMatrix::identity(4, 4)), 1.0),
            Err(Error::InvalidParameter { name: "process_noise", .. })
        ));
        assert!(matches!(
            pcrb.predict(&DMatrix::identity(5, 5), &DMatrix::zeros(4, 4), 1.0),
            Err(Error::InvalidParameter { name: "transition", .. })
        ));
        assert!(matches!(
            pcrb.predict(&f, &DMatrix::zeros(4, 4), f64::NAN),
            Err(Error::InvalidParameter { name: "moved_m", .. })
        ));
        assert_eq!(pcrb, before);
        assert!(!pcrb.forget(RsuId::from(9)));
        assert_relative_eq!(pcrb.shadow_bound_db2(RsuId::from(1)).unwrap(), 4.0 - 16.0 / 5.05, max_relative = 1e-12);
    }

    /// Random drives: speed, decorrelation distance, σ_s, σ_n.
    fn settings() -> impl Strategy<Value = (f64, f64, f64, f64)> {
        (0.0f64..30.0, 0.5f64..500.0, 0.3f64..6.0, 0.2f64..3.0)
    }

    proptest! {
        /// Two orders that hold for any drive, both in the Loewner order at every step.
        ///
        /// 1. **Correlated ⪰ i.i.d. with σ_n² alone.** The i.i.d.(σ_n²) bound is the
        ///    bound of a genie that knows the shadowing: in the batch view (tested
        ///    above) the trajectory's information with the shadowing known is the
        ///    (X, X) block of the joint information over (X, S), and a marginal of the
        ///    inverse is ⪰ the inverse of the block.
        /// 2. **Non-decreasing in σ_s.** The readings' covariance
        ///    Σ(σ_s) = σ_s² C_ρ + diag(σ_n²) grows in the Loewner order with σ_s (the
        ///    AR(1) correlation matrix C_ρ is positive semi-definite), and the posterior
        ///    covariance P_X − P_X Hᵀ (H P_X Hᵀ + Σ)⁻¹ H P_X grows with Σ.
        ///
        /// (No order against the i.i.d. bound with σ_s² + σ_n² holds in general:
        /// `the_same_total_variance_is_not_an_upper_bound`.)
        #[test]
        fn the_correlated_bound_lies_above_the_genie_and_grows_with_the_shadowing(
            (speed, d_c, sigma_s, sigma_n) in settings(),
        ) {
            let (white, truth) = drive(30, 0.1, speed, sigma_n);
            let shadowing = GaussMarkovShadowing::new(sigma_s, d_c).unwrap();
            let more = GaussMarkovShadowing::new(1.5 * sigma_s, d_c).unwrap();
            let ours = track_posterior_crb_shadowed(&white, &truth, &prior(), [0.5, 1.0], shadowing).unwrap();
            let stronger = track_posterior_crb_shadowed(&white, &truth, &prior(), [0.5, 1.0], more).unwrap();
            let genie = track_posterior_crb(&white, &truth, &prior(), [0.5, 1.0]).unwrap();
            for ((a, b), g) in ours.iter().zip(&stronger).zip(&genie) {
                prop_assert!(loewner_gap(&a.bound, &g.bound) >= -1e-9, "{} {}", a.bound, g.bound);
                prop_assert!(loewner_gap(&b.bound, &a.bound) >= -1e-9, "{} {}", b.bound, a.bound);
            }
        }
    }
}
