//! Cramér–Rao bounds: the physical limit every method is measured against (SPEC §2).
//!
//! Three bounds, all evaluated at the **true** vehicle position:
//!
//! - [`crlb`]: the Cramér–Rao lower bound of a single 2-D fix from N RSS readings whose
//!   path-loss models (P0, γᵢ, σᵢ) are known;
//! - [`crlb_unknown_p0`]: the same with one common unknown P0 offset, a nuisance
//!   parameter estimated jointly with the position;
//! - [`PosteriorCrb`] / [`track_posterior_crb`]: the posterior CRB of a constant-velocity
//!   track (Tichavský, Muravchik & Nehorai 1998), which adds the information carried
//!   over from earlier epochs by the motion model.
//!
//! # The Fisher information of a fix
//! Reading $i$ of RSU $\varphi_i$ is Gaussian in dB (Eq. 1, minus-sign convention of
//! [`crate::path_loss`]):
//!
//! $$P_i \sim \mathcal N\big(\mu_i(\theta), \sigma_i^2\big),\qquad
//!   \mu_i(\theta) = P_{0,i} - 10\gamma_i \log_{10}\frac{d_i(\theta)}{d_0},\qquad
//!   d_i(\theta) = \lVert\theta - \varphi_i\rVert .$$
//!
//! For independent Gaussian readings whose parameter enters only through the mean, the
//! Fisher information is $F = \sum_i \nabla\mu_i \nabla\mu_i^\top / \sigma_i^2$. With
//! $\nabla d_i = (\theta - \varphi_i)/d_i = u_i$ (the unit vector RSU → vehicle) and
//! $\frac{d}{dd}\log_{10} d = 1/(d \ln 10)$,
//!
//! $$\nabla\mu_i = -\frac{10\gamma_i}{\ln 10}\,\frac{u_i}{d_i}
//!   \quad\Longrightarrow\quad
//!   F = \sum_i b_i^2\,\frac{u_i u_i^\top}{d_i^2},\qquad b_i = \frac{10\gamma_i}{\sigma_i \ln 10}.$$
//!
//! ($b_i^2$ is [`LogDistance::information_scale`].) The CRLB is $F^{-1}$: any unbiased
//! estimator has $\operatorname{cov}(\hat\theta) \succeq F^{-1}$ and so
//! $E\lVert\hat\theta - \theta\rVert^2 \ge \operatorname{tr} F^{-1}$. [`PositionBound`]
//! reports the matrix, its trace (m²), $\sqrt{\operatorname{tr} F^{-1}}$ (an RMSE bound
//! in metres) and the two diagonal terms, along the road (x) and across it (y).
//!
//! Each reading's information is rank one, along $u_i$: a reading constrains the range,
//! not the bearing. $F$ is therefore singular for fewer than two readings and whenever
//! every $u_i$ is parallel — RSUs on one line with the vehicle on that line ("collinear
//! geometry seen along the line") — which is reported as
//! [`Error::SingularInformation`].
//!
//! # Unknown P0
//! With one common unknown offset of the reference power (the usual nuisance model: the
//! transmit power / antenna gain of the vehicle is not known, and shifts every reading by
//! the same number of dB), the parameter is $(x, y, P_0)$ and $\partial\mu_i/\partial P_0 = 1$.
//! The 3 × 3 information is
//!
//! $$\mathcal J = \begin{pmatrix} F & c \\ c^\top & s \end{pmatrix},\qquad
//!   c = -\sum_i \frac{b_i}{\sigma_i}\,\frac{u_i}{d_i},\qquad s = \sum_i \frac{1}{\sigma_i^2},$$
//!
//! and the position block of $\mathcal J^{-1}$ is the inverse of the Schur complement
//! $F - c\,c^\top/s$. Because $c\,c^\top/s \succeq 0$ the unknown-P0 bound is never smaller
//! than the known-P0 bound (in the Loewner order, hence also in trace); they are equal
//! exactly when $c = 0$, e.g. for RSUs placed symmetrically around the vehicle. Three
//! readings are the minimum.
//!
//! # Distances below d0 and σ = 0
//! [`LogDistance::mean_rssi_dbm`] clamps distances below $d_0$ to $d_0$: in that disc the
//! mean power is flat, $\nabla\mu_i = 0$, and the reading carries **no** position
//! information (it still informs P0 in the unknown-P0 bound). The bounds follow the
//! model exactly — a vehicle at an RSU (d = 0) gets that RSU's reading ignored for the
//! position, which keeps everything finite and is what a simulator using the same model
//! produces. At $d \ge d_0$ the formula above applies. A reading with σ = 0 would carry
//! infinite information (its range is exact); it is rejected with
//! [`Error::InvalidParameter`] naming `sigma_db`.
//!
//! # Posterior CRB of a constant-velocity track
//! State order `[x, vx, y, vy]` (the order of SPEC §6 and `ukf-track`), transition
//! $x_{k+1} = F_k x_k + w_k$ with [`cv_transition`] and $w_k \sim \mathcal N(0, Q_k)$.
//! Tichavský's recursion for the information $J_k$ of the state at step $k$ is
//!
//! $$J_{k+1} = D^{22}_k - D^{21}_k\,(J_k + D^{11}_k)^{-1} D^{12}_k,\quad
//!   D^{11} = F^\top Q^{-1} F,\ D^{12} = -F^\top Q^{-1} = (D^{21})^\top,\
//!   D^{22} = Q^{-1} + E[H^\top R^{-1} H].$$
//!
//! The discrete white-noise-acceleration $Q$ of [`dwna_process_noise`] is singular (rank
//! two: one acceleration per axis drives both position and velocity), so $Q^{-1}$ does not
//! exist. By the matrix-inversion lemma the recursion equals
//!
//! $$J_{k+1} = \big(F_k J_k^{-1} F_k^\top + Q_k\big)^{-1} + J^{\text{meas}}_{k+1},$$
//!
//! which needs no $Q^{-1}$ and is what [`PosteriorCrb::step`] computes (the tests check it
//! against the $D$ form for a nonsingular $Q$). The measurement term is the position
//! information $F$ above, evaluated at the true position at step $k+1$ and embedded in
//! the state space, $J^{\text{meas}} = H^\top F H$ with $H$ selecting x and y
//! ([`embed_position_information`]). For a nonlinear measurement the expectation over
//! the state is replaced by its value along the given true trajectory (the usual way of
//! evaluating the PCRB along one simulated track; exact for a linear model). A step
//! without a measurement (packet loss, or fewer than three RSUs heard: the trackers'
//! predict-only rule) has $J^{\text{meas}} = 0$. The bound at step $k$ is $J_k^{-1}$, and
//! its position RMSE bound is $\sqrt{[J_k^{-1}]_{xx} + [J_k^{-1}]_{yy}}$.
//!
//! For a linear-Gaussian model with constant $H$ and $R$ the recursion is exactly the
//! Kalman filter's covariance (Riccati) recursion; the tests check this and the
//! steady state against Kalata's closed-form α-β filter.
//!
//! # Example
//! ```
//! use cv2x_rss_model::bounds::{self, Link};
//! use cv2x_rss_model::{LogDistance, Position};
//!
//! let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
//! let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
//! let vehicle = Position::new(30.0, 8.0);
//!
//! let known = bounds::crlb_for_rsus(vehicle, &rsus, &model)?;
//! let unknown = bounds::crlb_unknown_p0(vehicle, rsus.iter().map(|&p| Link::new(p, model)))?;
//! assert!(known.rmse_m() > 0.0 && unknown.mse_m2() >= known.mse_m2());
//! println!("RMSE ≥ {:.2} m (P0 known), ≥ {:.2} m (P0 unknown)", known.rmse_m(), unknown.rmse_m());
//! # Ok::<(), cv2x_rss_model::Error>(())
//! ```
//!
//! # Reference
//! Eq. 1 of the paper (the signal model). N. Patwari et al., "Relative location
//! estimation in wireless sensor networks", IEEE Trans. Signal Process. 51(8), 2003
//! (the RSS CRB). P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér–Rao bounds
//! for discrete-time nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1998.
//! Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking
//! and Navigation*, Wiley 2001, ch. 6 (DWNA model, α-β filter steady state).

use nalgebra::{Cholesky, Matrix2, Matrix3, Matrix4, SymmetricEigen, Vector2};

use crate::deployment::{Epoch, Observation};
use crate::error::{Error, Result};
use crate::path_loss::LogDistance;
use crate::types::Position;

/// A 2 × 2 information matrix whose reciprocal condition number ($\lambda_{\min}/\lambda_{\max}$)
/// is below this is reported as [`Error::SingularInformation`]. Exactly collinear
/// geometries land at round-off level (≈ 1e-16); a real geometry this close to
/// degenerate would have an RMSE bound a million times its well-conditioned value.
pub const SINGULAR_RCOND: f64 = 1e-12;

/// Relative tolerance for the symmetry of user-supplied matrices (information, noise).
const SYMMETRY_TOL: f64 = 1e-9;

/// One reading's geometry and model: what a bound needs of an [`Observation`] (the RSSI
/// value itself does not enter a Cramér–Rao bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// The RSU's position φᵢ (m).
    pub rsu_position: Position,
    /// The path-loss model of the link (its γᵢ, σᵢ, d0; P0 only matters through d0).
    pub path_loss: LogDistance,
}

impl Link {
    /// A link from an RSU position and a model.
    pub fn new(rsu_position: Position, path_loss: LogDistance) -> Self {
        Link { rsu_position, path_loss }
    }
}

impl From<&Observation> for Link {
    fn from(o: &Observation) -> Self {
        Link { rsu_position: o.rsu_position, path_loss: o.path_loss }
    }
}

impl From<Observation> for Link {
    fn from(o: Observation) -> Self {
        Link::from(&o)
    }
}

/// The links of every observation of an epoch, in order.
pub fn epoch_links(epoch: &Epoch) -> impl ExactSizeIterator<Item = Link> + '_ {
    epoch.observations.iter().map(Link::from)
}

/// One link per RSU position, all with the same `model`.
pub fn links_for_rsus<'a>(
    rsu_positions: &'a [Position],
    model: &'a LogDistance,
) -> impl ExactSizeIterator<Item = Link> + 'a {
    rsu_positions.iter().map(move |&p| Link::new(p, *model))
}

/// A Cramér–Rao bound on a 2-D position.
///
/// # Units
/// `information` in 1/m², `covariance` in m² (x along the road, y across it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionBound {
    /// The (effective) Fisher information of the position: $F$ when P0 is known, the
    /// Schur complement $F - c\,c^\top/s$ when it is not.
    pub information: Matrix2<f64>,
    /// The bound on the estimator's covariance, the inverse of `information`.
    pub covariance: Matrix2<f64>,
    /// The number of readings the bound is built from.
    pub readings: usize,
}

impl PositionBound {
    /// $\operatorname{tr}$ of the covariance bound: the bound on $E\lVert\hat\theta-\theta\rVert^2$ (m²).
    pub fn mse_m2(&self) -> f64 {
        self.covariance.trace()
    }

    /// $\sqrt{\operatorname{tr}}$ of the covariance bound: a lower bound on the RMSE (m).
    pub fn rmse_m(&self) -> f64 {
        self.mse_m2().sqrt()
    }

    /// The bound on the variance along the road, $[F^{-1}]_{xx}$ (m²).
    pub fn along_track_m2(&self) -> f64 {
        self.covariance[(0, 0)]
    }

    /// The bound on the variance across the road, $[F^{-1}]_{yy}$ (m²).
    pub fn across_track_m2(&self) -> f64 {
        self.covariance[(1, 1)]
    }

    /// The bound on the along-road (x) RMSE (m).
    pub fn along_track_rmse_m(&self) -> f64 {
        self.along_track_m2().sqrt()
    }

    /// The bound on the across-road (y) RMSE (m).
    pub fn across_track_rmse_m(&self) -> f64 {
        self.across_track_m2().sqrt()
    }
}

/// The gradient of one reading's mean power with respect to the position,
/// $\nabla\mu_i / \sigma_i = -b_i u_i / d_i$ (1/m, per unit of σ), and $1/\sigma_i$.
///
/// Zero inside the d0 disc, where the model's mean is flat (module docs).
fn scaled_gradient(vehicle: &Position, link: &Link) -> Result<(Vector2<f64>, f64)> {
    let m = &link.path_loss;
    // Re-validate: the fields of `LogDistance` are public, so a hand-built model may be
    // out of range; this names the offending parameter.
    LogDistance::new(m.p0_dbm(), m.exponent(), m.d0_m(), m.sigma_db())?;
    if !(link.rsu_position.x.is_finite() && link.rsu_position.y.is_finite()) {
        return Err(Error::NonFinite { name: "rsu_position" });
    }
    if m.sigma_db() <= 0.0 {
        return Err(Error::invalid("sigma_db", m.sigma_db(), "σ = 0 dB gives infinite Fisher information (a noise-free reading fixes its range)"));
    }
    let inv_sigma = 1.0 / m.sigma_db();
    let delta = vehicle - link.rsu_position;
    let d = delta.norm();
    if d < m.d0_m() {
        return Ok((Vector2::zeros(), inv_sigma));
    }
    let b = 10.0 * m.exponent() / (m.sigma_db() * std::f64::consts::LN_10);
    // u/d = delta/d².
    Ok((-b * delta / (d * d), inv_sigma))
}

fn check_vehicle(vehicle: &Position) -> Result<()> {
    if vehicle.x.is_finite() && vehicle.y.is_finite() { Ok(()) } else { Err(Error::NonFinite { name: "vehicle" }) }
}

/// The Fisher information $F = \sum_i b_i^2 u_i u_i^\top / d_i^2$ of the position from
/// the given readings, P0 and γᵢ known (module docs for the derivation).
///
/// Any number of readings is accepted (zero gives the zero matrix), so information from
/// separate sets adds: `F(A ∪ B) = F(A) + F(B)`. Use [`crlb`] for the bound itself.
///
/// # Errors
/// [`Error::NonFinite`] for a non-finite vehicle or RSU coordinate or model value;
/// [`Error::InvalidParameter`] for a model outside its range, including σ = 0 (name
/// `sigma_db`).
///
/// # Units
/// Positions in metres; the result in 1/m².
///
/// # Reference
/// Eq. 1 of the paper; SPEC §2.
pub fn position_information(vehicle: Position, links: impl IntoIterator<Item = Link>) -> Result<Matrix2<f64>> {
    check_vehicle(&vehicle)?;
    let mut f = Matrix2::zeros();
    for link in links {
        let (g, _) = scaled_gradient(&vehicle, &link)?;
        f += g * g.transpose();
    }
    Ok(f)
}

/// The 3 × 3 Fisher information over $(x, y, P_0)$ with one common unknown P0 offset
/// (module docs). Any number of readings is accepted.
///
/// # Errors
/// As [`position_information`].
///
/// # Units
/// Block (x, y): 1/m²; (x, y)–P0: 1/(m·dB); P0–P0: 1/dB².
///
/// # Reference
/// Eq. 1 of the paper; SPEC §2.
pub fn joint_information_unknown_p0(vehicle: Position, links: impl IntoIterator<Item = Link>) -> Result<Matrix3<f64>> {
    check_vehicle(&vehicle)?;
    let mut j = Matrix3::zeros();
    for link in links {
        let (g, inv_sigma) = scaled_gradient(&vehicle, &link)?;
        // The full scaled gradient of μᵢ/σᵢ over (x, y, P0): ∂μ/∂P0 = 1.
        let h = nalgebra::Vector3::new(g.x, g.y, inv_sigma);
        j += h * h.transpose();
    }
    Ok(j)
}

/// The inverse of a symmetric positive-definite 2 × 2 information matrix, or
/// [`Error::SingularInformation`] if its reciprocal condition number is below
/// [`SINGULAR_RCOND`].
fn invert_information2(f: &Matrix2<f64>) -> Result<Matrix2<f64>> {
    let f = symmetrize2(f);
    let (a, b, c) = (f[(0, 0)], f[(0, 1)], f[(1, 1)]);
    // Closed-form eigenvalues of a symmetric 2 × 2 matrix.
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (lmax, lmin) = (mean + radius, mean - radius);
    if !(lmax.is_finite() && lmax > 0.0 && lmin > SINGULAR_RCOND * lmax) {
        return Err(Error::SingularInformation);
    }
    let det = a * c - b * b;
    let inv = Matrix2::new(c, -b, -b, a) / det;
    Ok(symmetrize2(&inv))
}

fn symmetrize2(m: &Matrix2<f64>) -> Matrix2<f64> {
    0.5 * (m + m.transpose())
}

fn symmetrize4(m: &Matrix4<f64>) -> Matrix4<f64> {
    0.5 * (m + m.transpose())
}

/// The Cramér–Rao lower bound of a 2-D fix, P0 and γᵢ known: $F^{-1}$ with $F$ from
/// [`position_information`].
///
/// # Errors
/// [`Error::TooFewReadings`] for fewer than two readings;
/// [`Error::SingularInformation`] when the geometry does not determine the position
/// (every $u_i$ parallel, e.g. the vehicle on the line of collinear RSUs); otherwise as
/// [`position_information`].
///
/// # Units
/// Positions in metres; the bound in m².
///
/// # Reference
/// Eq. 1 of the paper; SPEC §2.
pub fn crlb(vehicle: Position, links: impl IntoIterator<Item = Link>) -> Result<PositionBound> {
    let links: Vec<Link> = links.into_iter().collect();
    if links.len() < 2 {
        return Err(Error::TooFewReadings { needed: 2, got: links.len() });
    }
    let information = position_information(vehicle, links.iter().copied())?;
    let covariance = invert_information2(&information)?;
    Ok(PositionBound { information: symmetrize2(&information), covariance, readings: links.len() })
}

/// [`crlb`] for RSUs at `rsu_positions` that all use the same `model`.
///
/// # Errors
/// As [`crlb`].
///
/// # Units
/// As [`crlb`].
///
/// # Reference
/// Eq. 1 of the paper; SPEC §2.
pub fn crlb_for_rsus(vehicle: Position, rsu_positions: &[Position], model: &LogDistance) -> Result<PositionBound> {
    crlb(vehicle, links_for_rsus(rsu_positions, model))
}

/// The Cramér–Rao lower bound of a 2-D fix when one P0 offset common to all readings is
/// unknown: the position block of the inverse of [`joint_information_unknown_p0`],
/// i.e. the inverse of the Schur complement $F - c\,c^\top/s$. Never smaller than
/// [`crlb`] for the same readings.
///
/// # Errors
/// [`Error::TooFewReadings`] for fewer than three readings; otherwise as [`crlb`].
///
/// # Units
/// Positions in metres; the bound in m².
///
/// # Reference
/// Eq. 1 of the paper; SPEC §2.
pub fn crlb_unknown_p0(vehicle: Position, links: impl IntoIterator<Item = Link>) -> Result<PositionBound> {
    let links: Vec<Link> = links.into_iter().collect();
    if links.len() < 3 {
        return Err(Error::TooFewReadings { needed: 3, got: links.len() });
    }
    let j = joint_information_unknown_p0(vehicle, links.iter().copied())?;
    let f: Matrix2<f64> = j.fixed_view::<2, 2>(0, 0).into_owned();
    let c: Vector2<f64> = j.fixed_view::<2, 1>(0, 2).into_owned();
    // s = Σ 1/σᵢ² > 0 because every σᵢ > 0 was checked.
    let s = j[(2, 2)];
    let schur = symmetrize2(&(f - c * c.transpose() / s));
    let covariance = invert_information2(&schur)?;
    Ok(PositionBound { information: schur, covariance, readings: links.len() })
}

// ---------------------------------------------------------------------------------------
// Posterior CRB of a constant-velocity track.
// ---------------------------------------------------------------------------------------

/// The state indices of x and y in the order `[x, vx, y, vy]`.
const POS: [usize; 2] = [0, 2];

/// The constant-velocity transition for a step of `dt_s` seconds, state order
/// `[x, vx, y, vy]`: $x \leftarrow x + v_x\Delta t$, $y \leftarrow y + v_y\Delta t$
/// (Eq. 22–24, written for this order).
pub fn cv_transition(dt_s: f64) -> Matrix4<f64> {
    #[rustfmt::skip]
    let f = Matrix4::new(
        1.0, dt_s, 0.0, 0.0,
        0.0, 1.0,  0.0, 0.0,
        0.0, 0.0,  1.0, dt_s,
        0.0, 0.0,  0.0, 1.0,
    );
    f
}

/// The discrete white-noise-acceleration (DWNA) process noise of the CV model, state
/// order `[x, vx, y, vy]`: per axis, a constant acceleration $a \sim \mathcal N(0, \sigma_a^2)$
/// over the step gives
///
/// $$Q_{\text{axis}} = \sigma_a^2 \begin{pmatrix} \Delta t^4/4 & \Delta t^3/2 \\ \Delta t^3/2 & \Delta t^2 \end{pmatrix},$$
///
/// which is rank one per axis (hence the information form used by [`PosteriorCrb`]).
///
/// # Errors
/// [`Error::NonFinite`] or [`Error::InvalidParameter`] for a negative or non-finite
/// `dt_s`, `accel_sigma_x_mps2` or `accel_sigma_y_mps2`.
///
/// # Units
/// `dt_s` in seconds; the accelerations' standard deviations in m/s²; the result in m²,
/// m²/s and m²/s².
///
/// # Reference
/// Bar-Shalom, Li & Kirubarajan (2001), ch. 6 (the DWNA model).
pub fn dwna_process_noise(dt_s: f64, accel_sigma_x_mps2: f64, accel_sigma_y_mps2: f64) -> Result<Matrix4<f64>> {
    for (name, v) in
        [("dt_s", dt_s), ("accel_sigma_x_mps2", accel_sigma_x_mps2), ("accel_sigma_y_mps2", accel_sigma_y_mps2)]
    {
        if !v.is_finite() {
            return Err(Error::NonFinite { name });
        }
        if v < 0.0 {
            return Err(Error::invalid(name, v, "must not be negative"));
        }
    }
    let g = Vector2::new(0.5 * dt_s * dt_s, dt_s);
    let block = g * g.transpose();
    let mut q = Matrix4::zeros();
    q.fixed_view_mut::<2, 2>(0, 0).copy_from(&(block * accel_sigma_x_mps2.powi(2)));
    q.fixed_view_mut::<2, 2>(2, 2).copy_from(&(block * accel_sigma_y_mps2.powi(2)));
    Ok(q)
}

/// $H^\top F H$: a 2 × 2 position information placed at the x and y entries of the
/// `[x, vx, y, vy]` state (zero for the velocities).
pub fn embed_position_information(position_information: &Matrix2<f64>) -> Matrix4<f64> {
    let mut j = Matrix4::zeros();
    for (a, &i) in POS.iter().enumerate() {
        for (b, &k) in POS.iter().enumerate() {
            j[(i, k)] = position_information[(a, b)];
        }
    }
    j
}

/// The position block (x, y) of a 4 × 4 matrix in the `[x, vx, y, vy]` order.
pub fn position_block(m: &Matrix4<f64>) -> Matrix2<f64> {
    Matrix2::new(m[(0, 0)], m[(0, 2)], m[(2, 0)], m[(2, 2)])
}

/// Checks that `m` is finite, symmetric and positive semi-definite (or definite if
/// `definite`), naming it `name` in the error.
fn check_information_like<const N: usize>(
    m: &nalgebra::SMatrix<f64, N, N>,
    name: &'static str,
    definite: bool,
) -> Result<()> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { name });
    }
    let scale = m.amax();
    let asym = (m - m.transpose()).amax();
    if asym > SYMMETRY_TOL * scale {
        return Err(Error::invalid(name, asym, "the matrix is not symmetric"));
    }
    // A dynamic copy: the eigen-decomposition is not generic over `Const<N>` without
    // extra trait bounds, and these matrices are at most 4 × 4.
    let sym = nalgebra::DMatrix::from_iterator(N, N, (0.5 * (m + m.transpose())).iter().copied());
    let min_eig = SymmetricEigen::new(sym.clone()).eigenvalues.min();
    if definite {
        if min_eig <= 0.0 || Cholesky::new(sym).is_none() {
            return Err(Error::invalid(name, min_eig, "the matrix is not positive definite (value: its smallest eigenvalue)"));
        }
    } else if min_eig < -SYMMETRY_TOL * scale {
        return Err(Error::invalid(name, min_eig, "the matrix is not positive semi-definite (value: its smallest eigenvalue)"));
    }
    Ok(())
}

/// The inverse of a symmetric positive-definite 4 × 4 matrix by Cholesky.
fn invert_spd4(m: &Matrix4<f64>) -> Result<Matrix4<f64>> {
    let chol = Cholesky::new(symmetrize4(m)).ok_or(Error::SingularInformation)?;
    let inv = symmetrize4(&chol.inverse());
    if inv.iter().all(|v| v.is_finite()) { Ok(inv) } else { Err(Error::SingularInformation) }
}

/// The posterior CRB at one step of a track.
///
/// # Units
/// State `[x, vx, y, vy]` in m and m/s; `bound` in m², m²/s, m²/s²; `information` its
/// inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcrbStep {
    /// The bound on the state error covariance, $J_k^{-1}$.
    pub bound: Matrix4<f64>,
    /// The Bayesian information $J_k$.
    pub information: Matrix4<f64>,
    /// Whether a measurement contributed at this step (false: prediction only).
    pub measured: bool,
}

impl PcrbStep {
    /// The 2 × 2 position block of the bound (m²).
    pub fn position_bound(&self) -> Matrix2<f64> {
        position_block(&self.bound)
    }

    /// The bound on the position mean-square error, $[J^{-1}]_{xx} + [J^{-1}]_{yy}$ (m²).
    pub fn position_mse_m2(&self) -> f64 {
        self.bound[(0, 0)] + self.bound[(2, 2)]
    }

    /// The position RMSE bound (m).
    pub fn position_rmse_m(&self) -> f64 {
        self.position_mse_m2().sqrt()
    }

    /// The speed-error RMSE bound, $\sqrt{[J^{-1}]_{v_xv_x} + [J^{-1}]_{v_yv_y}}$ (m/s).
    pub fn velocity_rmse_mps(&self) -> f64 {
        (self.bound[(1, 1)] + self.bound[(3, 3)]).sqrt()
    }
}

/// The posterior Cramér–Rao bound of a linear-Gaussian-dynamics track, advanced one step
/// at a time in information form (module docs).
///
/// # Examples
/// ```
/// use nalgebra::{Matrix2, Matrix4};
/// use cv2x_rss_model::bounds::{dwna_process_noise, PosteriorCrb};
///
/// // A vague prior (100 m, 10 m/s standard deviations), 0.1 s steps, 1 m/s² accelerations,
/// // and a 4 m² position information per fix (a 0.5 m per-axis CRLB).
/// let prior = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 1e-2, 1e-4, 1e-2));
/// let mut pcrb = PosteriorCrb::new(&prior)?;
/// let q = dwna_process_noise(0.1, 1.0, 1.0)?;
/// let fix = Matrix2::identity() * 4.0;
/// let mut last = f64::INFINITY;
/// for k in 0..50 {
///     // Every fifth snapshot is lost.
///     let info = (k % 5 != 4).then_some(&fix);
///     last = pcrb.step(0.1, &q, info)?.position_rmse_m();
/// }
/// assert!(last < (2.0f64 * 0.25).sqrt()); // better than a single fix
/// # Ok::<(), cv2x_rss_model::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorCrb {
    information: Matrix4<f64>,
    bound: Matrix4<f64>,
    measured: bool,
}

impl PosteriorCrb {
    /// A recursion started from the prior information $J_0$ of the initial state
    /// (before any measurement; add the first epoch's with [`PosteriorCrb::measure`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::InvalidParameter`] (name `prior_information`) if
    /// $J_0$ is not finite, symmetric and positive definite.
    pub fn new(prior_information: &Matrix4<f64>) -> Result<Self> {
        check_information_like(prior_information, "prior_information", true)?;
        let information = symmetrize4(prior_information);
        let bound = invert_spd4(&information)?;
        Ok(PosteriorCrb { information, bound, measured: false })
    }

    /// A recursion started from a prior covariance $P_0 = J_0^{-1}$.
    ///
    /// # Errors
    /// As [`PosteriorCrb::new`], with name `prior_covariance`.
    pub fn from_prior_covariance(prior_covariance: &Matrix4<f64>) -> Result<Self> {
        check_information_like(prior_covariance, "prior_covariance", true)?;
        let bound = symmetrize4(prior_covariance);
        let information = invert_spd4(&bound)?;
        Ok(PosteriorCrb { information, bound, measured: false })
    }

    /// Adds position information at the current step without moving in time:
    /// $J \leftarrow J + H^\top F H$ (e.g. the first epoch of a track).
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::InvalidParameter`] (name `position_information`)
    /// unless `position_information` is finite, symmetric and positive semi-definite;
    /// [`Error::SingularInformation`] on a numerical failure of the inversion.
    pub fn measure(&mut self, position_information: &Matrix2<f64>) -> Result<PcrbStep> {
        check_information_like(position_information, "position_information", false)?;
        let information = symmetrize4(&(self.information + embed_position_information(position_information)));
        self.bound = invert_spd4(&information)?;
        self.information = information;
        self.measured = true;
        Ok(self.current())
    }

    /// Advances one constant-velocity step of `dt_s` seconds with process noise
    /// `process_noise` (e.g. [`dwna_process_noise`]), then adds the position information
    /// of the measurement at the new step, if any (`None`: a predict-only step):
    /// $J_{k+1} = (F J_k^{-1} F^\top + Q)^{-1} + H^\top F_{\text{pos}} H$.
    ///
    /// # Errors
    /// [`Error::NonFinite`] / [`Error::InvalidParameter`] for a negative or non-finite
    /// `dt_s`; otherwise as [`PosteriorCrb::step_with_transition`].
    ///
    /// # Reference
    /// The recursion of Tichavský, Muravchik & Nehorai (1998), linear-dynamics special case.
    pub fn step(
        &mut self,
        dt_s: f64,
        process_noise: &Matrix4<f64>,
        position_information: Option<&Matrix2<f64>>,
    ) -> Result<PcrbStep> {
        if !dt_s.is_finite() {
            return Err(Error::NonFinite { name: "dt_s" });
        }
        if dt_s < 0.0 {
            return Err(Error::invalid("dt_s", dt_s, "time must not go backwards"));
        }
        self.step_with_transition(&cv_transition(dt_s), process_noise, position_information)
    }

    /// [`PosteriorCrb::step`] with an arbitrary (invertible) transition matrix.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite `transition`; [`Error::NonFinite`] or
    /// [`Error::InvalidParameter`] (names `process_noise`, `position_information`) for a
    /// matrix that is not finite, symmetric and positive semi-definite;
    /// [`Error::SingularInformation`] if the predicted covariance or the updated
    /// information cannot be inverted (a singular transition with zero noise).
    pub fn step_with_transition(
        &mut self,
        transition: &Matrix4<f64>,
        process_noise: &Matrix4<f64>,
        position_information: Option<&Matrix2<f64>>,
    ) -> Result<PcrbStep> {
        if transition.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name: "transition" });
        }
        check_information_like(process_noise, "process_noise", false)?;
        if let Some(fm) = position_information {
            check_information_like(fm, "position_information", false)?;
        }
        // Prediction in covariance form: no Q⁻¹ needed, so the singular DWNA Q is fine.
        let predicted_bound = symmetrize4(&(transition * self.bound * transition.transpose() + process_noise));
        let (information, bound) = match position_information {
            None => (invert_spd4(&predicted_bound)?, predicted_bound),
            Some(fm) => {
                let j = symmetrize4(&(invert_spd4(&predicted_bound)? + embed_position_information(fm)));
                let p = invert_spd4(&j)?;
                (j, p)
            }
        };
        self.information = information;
        self.bound = bound;
        self.measured = position_information.is_some();
        Ok(self.current())
    }

    /// The bound at the current step.
    pub fn current(&self) -> PcrbStep {
        PcrbStep { bound: self.bound, information: self.information, measured: self.measured }
    }

    /// The current information $J_k$.
    pub fn information(&self) -> &Matrix4<f64> {
        &self.information
    }

    /// The current bound $J_k^{-1}$.
    pub fn bound(&self) -> &Matrix4<f64> {
        &self.bound
    }
}

/// The measurement information an epoch contributes to the PCRB at the true position
/// `truth`: [`position_information`] of its observations, or `None` when it has fewer
/// than three (the trackers' predict-only rule, [`Epoch::is_locatable`]).
///
/// Ignoring one or two readings gives the bound of the class of estimators that ignore
/// them, which is the class this project's trackers belong to; it is not smaller than the
/// bound that would use them.
///
/// # Errors
/// As [`position_information`].
pub fn epoch_position_information(epoch: &Epoch, truth: Position) -> Result<Option<Matrix2<f64>>> {
    if !epoch.is_locatable() {
        return Ok(None);
    }
    position_information(truth, epoch_links(epoch)).map(Some)
}

/// The posterior CRB along one vehicle's track: one [`PcrbStep`] per epoch.
///
/// `truth[k]` is the true position at `epochs[k].time_s`. The recursion starts from
/// `prior_information` at the first epoch's time and adds that epoch's measurement; each
/// later epoch is a CV step of $\Delta t = t_k - t_{k-1}$ with
/// [`dwna_process_noise`]`(Δt, σ_ax, σ_ay)` followed by its measurement
/// ([`epoch_position_information`]: none for fewer than three observations).
///
/// # Errors
/// [`Error::InvalidParameter`] (name `truth`) if `truth` and `epochs` differ in length,
/// (name `time_s`) if the epoch times are not finite and non-decreasing; otherwise as
/// [`PosteriorCrb::new`], [`dwna_process_noise`] and [`PosteriorCrb::step`].
///
/// # Units
/// Positions in metres, times in seconds, `accel_sigma_mps2` = (σ_ax, σ_ay) in m/s².
///
/// # Reference
/// Tichavský, Muravchik & Nehorai (1998); SPEC §2 and §6.
pub fn track_posterior_crb(
    epochs: &[Epoch],
    truth: &[Position],
    prior_information: &Matrix4<f64>,
    accel_sigma_mps2: [f64; 2],
) -> Result<Vec<PcrbStep>> {
    if truth.len() != epochs.len() {
        return Err(Error::invalid("truth", truth.len() as f64, "need exactly one true position per epoch"));
    }
    let mut pcrb = PosteriorCrb::new(prior_information)?;
    let mut out = Vec::with_capacity(epochs.len());
    let mut previous_time: Option<f64> = None;
    for (epoch, &position) in epochs.iter().zip(truth) {
        let t = epoch.time_s;
        if !t.is_finite() || previous_time.is_some_and(|p| t < p) {
            return Err(Error::invalid("time_s", t, "epoch times must be finite and non-decreasing"));
        }
        let info = epoch_position_information(epoch, position)?;
        let step = match previous_time {
            None => match &info {
                Some(fm) => pcrb.measure(fm)?,
                None => pcrb.current(),
            },
            Some(p) => {
                let dt = t - p;
                let q = dwna_process_noise(dt, accel_sigma_mps2[0], accel_sigma_mps2[1])?;
                pcrb.step(dt, &q, info.as_ref())?
            }
        };
        out.push(step);
        previous_time = Some(t);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deployment::Observation;
    use crate::types::{MacAddress, RsuId};
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::{LN_10, PI};

    fn model(gamma: f64, sigma: f64) -> LogDistance {
        LogDistance::new(-40.0, gamma, 1.0, sigma).unwrap()
    }

    /// N RSUs evenly spaced on a circle of radius `r` around `centre`, first at angle `phase`.
    fn ring(centre: Position, r: f64, n: usize, phase: f64) -> Vec<Position> {
        (0..n)
            .map(|k| {
                let a = phase + 2.0 * PI * k as f64 / n as f64;
                centre + r * Vector2::new(a.cos(), a.sin())
            })
            .collect()
    }

    #[test]
    fn symmetric_ring_matches_the_closed_form() {
        // Closed form. For N ≥ 3 RSUs evenly spaced on a circle of radius d around the
        // vehicle, u_k = (cos a_k, sin a_k) with a_k = α + 2πk/N, and
        //   u uᵀ = ½ [[1 + cos 2a, sin 2a], [sin 2a, 1 − cos 2a]].
        // Σ_k e^{2i a_k} = e^{2iα} Σ_k e^{4πik/N} = 0 unless N divides 2, so for N ≥ 3
        // Σ u uᵀ = (N/2) I and F = (b²/d²)(N/2) I, b = 10γ/(σ ln10). Hence
        //   CRLB = (2d²/(N b²)) I,  tr CRLB = 4d²/(N b²).
        for (n, d, gamma, sigma, phase) in
            [(3, 50.0, 3.0, 2.0, 0.3), (4, 20.0, 2.5, 4.0, 1.1), (7, 80.0, 4.0, 6.0, 0.0)]
        {
            let vehicle = Position::new(123.0, -7.0);
            let m = model(gamma, sigma);
            let bound = crlb_for_rsus(vehicle, &ring(vehicle, d, n, phase), &m).unwrap();
            let b = 10.0 * gamma / (sigma * LN_10);
            let expected = 4.0 * d * d / (n as f64 * b * b);
            assert_relative_eq!(bound.mse_m2(), expected, max_relative = 1e-12);
            assert_relative_eq!(bound.along_track_m2(), expected / 2.0, max_relative = 1e-12);
            assert_relative_eq!(bound.across_track_m2(), expected / 2.0, max_relative = 1e-12);
            assert!(bound.covariance[(0, 1)].abs() < 1e-12 * expected);
            assert_relative_eq!(bound.rmse_m(), expected.sqrt(), max_relative = 1e-12);
            // Symmetric geometry: c = Σ u/d = 0, so not knowing P0 costs nothing.
            let unknown = crlb_unknown_p0(vehicle, links_for_rsus(&ring(vehicle, d, n, phase), &m)).unwrap();
            assert_relative_eq!(unknown.mse_m2(), expected, max_relative = 1e-9);
        }
        // A hand-computed number: γ = 3, σ = 2 dB, d = 50 m, N = 4 gives
        // b² = 900/(4 ln²10) = 225/ln²10, tr = 4·2500/(4 b²) = 2500 ln²10/225 = 58.90998 m².
        let v = Position::origin();
        let bound = crlb_for_rsus(v, &ring(v, 50.0, 4, 0.0), &model(3.0, 2.0)).unwrap();
        assert_relative_eq!(bound.mse_m2(), 58.909_979, max_relative = 1e-7);
    }

    #[test]
    fn two_perpendicular_readings_bound_each_axis_by_its_own_range() {
        // u1 = x̂ at distance d1, u2 = ŷ at distance d2: F = diag(b²/d1², b²/d2²).
        let m = model(3.0, 3.0);
        let v = Position::new(10.0, 10.0);
        let rsus = [Position::new(-20.0, 10.0), Position::new(10.0, -40.0)];
        let bound = crlb_for_rsus(v, &rsus, &m).unwrap();
        let b2 = m.information_scale();
        assert_relative_eq!(bound.along_track_m2(), 900.0 / b2, max_relative = 1e-12);
        assert_relative_eq!(bound.across_track_m2(), 2500.0 / b2, max_relative = 1e-12);
    }

    #[test]
    fn information_adds_over_disjoint_reading_sets() {
        let v = Position::new(5.0, 3.0);
        let a: Vec<Link> = [(0.0, 0.0, 3.0, 2.0), (40.0, 0.0, 2.5, 4.0)]
            .iter()
            .map(|&(x, y, g, s)| Link::new(Position::new(x, y), model(g, s)))
            .collect();
        let b: Vec<Link> = [(20.0, 16.0, 4.0, 3.0), (-30.0, 16.0, 3.5, 6.0), (60.0, -5.0, 2.0, 1.0)]
            .iter()
            .map(|&(x, y, g, s)| Link::new(Position::new(x, y), model(g, s)))
            .collect();
        let fa = position_information(v, a.iter().copied()).unwrap();
        let fb = position_information(v, b.iter().copied()).unwrap();
        let fab = position_information(v, a.iter().chain(&b).copied()).unwrap();
        assert_relative_eq!(fab, fa + fb, max_relative = 1e-12);
        // Each reading alone is rank one along uᵢ with eigenvalue bᵢ²/dᵢ².
        let single = position_information(v, [a[0]]).unwrap();
        let d2 = (v - a[0].rsu_position).norm_squared();
        assert_relative_eq!(single.trace(), a[0].path_loss.information_scale() / d2, max_relative = 1e-12);
        assert!(single.determinant().abs() < 1e-12 * single.trace().powi(2));
        // N copies of the same readings: the bound scales as 1/N.
        let one = crlb(v, b.iter().copied()).unwrap();
        let four = crlb(v, b.iter().cycle().take(4 * b.len()).copied()).unwrap();
        assert_relative_eq!(four.covariance * 4.0, one.covariance, max_relative = 1e-12);
        assert_eq!(four.readings, 12);
    }

    #[test]
    fn unknown_p0_never_lowers_the_bound_and_raises_it_for_one_sided_geometry() {
        // RSUs all on one side: c = Σ b u/(σ d) ≠ 0, the P0 offset and the range scale
        // trade off, and the bound grows.
        let m = model(3.0, 2.0);
        let v = Position::new(0.0, 0.0);
        let rsus = [Position::new(30.0, -10.0), Position::new(60.0, 12.0), Position::new(45.0, 30.0)];
        let known = crlb_for_rsus(v, &rsus, &m).unwrap();
        let unknown = crlb_unknown_p0(v, links_for_rsus(&rsus, &m)).unwrap();
        let diff = unknown.covariance - known.covariance;
        let eig = SymmetricEigen::new(diff).eigenvalues;
        assert!(eig.min() >= -1e-9 * known.mse_m2(), "Loewner order violated: {eig:?}");
        assert!(unknown.mse_m2() > 1.5 * known.mse_m2(), "{} vs {}", unknown.mse_m2(), known.mse_m2());
        // Cross-check the Schur complement against a direct 3×3 inversion.
        let j = joint_information_unknown_p0(v, links_for_rsus(&rsus, &m)).unwrap();
        let jinv = j.try_inverse().unwrap();
        assert_relative_eq!(unknown.covariance, jinv.fixed_view::<2, 2>(0, 0).into_owned(), max_relative = 1e-9);
        // The P0–P0 information is Σ 1/σ² = 3/4.
        assert_relative_eq!(j[(2, 2)], 0.75, max_relative = 1e-12);
    }

    #[test]
    fn degenerate_inputs_get_typed_errors() {
        let m = model(3.0, 2.0);
        let v = Position::new(30.0, 0.0);
        assert_eq!(crlb_for_rsus(v, &[Position::origin()], &m), Err(Error::TooFewReadings { needed: 2, got: 1 }));
        assert_eq!(crlb_for_rsus(v, &[], &m), Err(Error::TooFewReadings { needed: 2, got: 0 }));
        let two = [Position::origin(), Position::new(0.0, 10.0)];
        assert_eq!(crlb_unknown_p0(v, links_for_rsus(&two, &m)), Err(Error::TooFewReadings { needed: 3, got: 2 }));
        // Collinear RSUs seen along their line (outside and between them).
        let line = [Position::new(0.0, 0.0), Position::new(10.0, 0.0), Position::new(20.0, 0.0)];
        assert_eq!(crlb_for_rsus(v, &line, &m), Err(Error::SingularInformation));
        assert_eq!(crlb_for_rsus(Position::new(5.0, 0.0), &line, &m), Err(Error::SingularInformation));
        // The same line rotated by 30°: still singular in floating point.
        let (s, c) = (PI / 6.0).sin_cos();
        let rot = |p: Position| Position::new(c * p.x - s * p.y, s * p.x + c * p.y);
        let rotated: Vec<Position> = line.iter().map(|&p| rot(p)).collect();
        assert_eq!(crlb_for_rsus(rot(v), &rotated, &m), Err(Error::SingularInformation));
        // Off the line the same RSUs determine the position.
        assert!(crlb_for_rsus(Position::new(30.0, 5.0), &line, &m).is_ok());
        // σ = 0: infinite information.
        let exact = m.with_sigma_db(0.0).unwrap();
        assert!(matches!(
            crlb_for_rsus(Position::new(30.0, 5.0), &line, &exact),
            Err(Error::InvalidParameter { name: "sigma_db", .. })
        ));
        // An invalid model cannot be built at all (the fields are private), and
        // non-finite coordinates are named.
        assert!(matches!(m.with_exponent(-1.0), Err(Error::InvalidParameter { name: "exponent", .. })));
        assert_eq!(crlb_for_rsus(Position::new(f64::NAN, 0.0), &line, &m), Err(Error::NonFinite { name: "vehicle" }));
        assert_eq!(
            crlb_for_rsus(Position::new(1.0, 1.0), &[Position::new(f64::INFINITY, 0.0), Position::origin()], &m),
            Err(Error::NonFinite { name: "rsu_position" })
        );
    }

    #[test]
    fn a_vehicle_at_an_rsu_gets_no_position_information_from_it() {
        // Inside the d0 disc the clamped mean is flat: that reading is ignored for the
        // position, so the bound equals the bound without it, and stays finite.
        let m = model(3.0, 2.0);
        let others = [Position::new(40.0, 0.0), Position::new(0.0, 30.0), Position::new(-25.0, -25.0)];
        for at in [Position::new(0.0, 0.0), Position::new(0.3, -0.4)] {
            let mut all = vec![at];
            all.extend_from_slice(&others);
            let with = crlb_for_rsus(Position::origin(), &all, &m).unwrap();
            let without = crlb_for_rsus(Position::origin(), &others, &m).unwrap();
            assert_relative_eq!(with.covariance, without.covariance, max_relative = 1e-12);
            assert_eq!(with.readings, 4);
        }
        // It still informs P0: the unknown-P0 bound with it is no larger than without.
        let mut all = vec![Position::origin()];
        all.extend_from_slice(&others);
        let with = crlb_unknown_p0(Position::origin(), links_for_rsus(&all, &m)).unwrap();
        let without = crlb_unknown_p0(Position::origin(), links_for_rsus(&others, &m)).unwrap();
        assert!(with.mse_m2() < without.mse_m2());
        // Exactly at d0 the formula applies (b²/d0² along u).
        let at_d0 = position_information(Position::new(1.0, 0.0), [Link::new(Position::origin(), m)]).unwrap();
        assert_relative_eq!(at_d0[(0, 0)], m.information_scale(), max_relative = 1e-12);
    }

    #[test]
    fn epochs_and_rsu_lists_give_the_same_bound() {
        let m = model(3.0, 2.0);
        let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
        let epoch = Epoch {
            mac: MacAddress::simulated(1),
            time_s: 0.0,
            observations: rsus
                .iter()
                .enumerate()
                .map(|(i, &p)| Observation { rsu: RsuId(i as u32), rsu_position: p, rssi_dbm: -70.0, path_loss: m })
                .collect(),
        };
        let v = Position::new(30.0, 8.0);
        assert_eq!(crlb(v, epoch_links(&epoch)).unwrap(), crlb_for_rsus(v, &rsus, &m).unwrap());
        assert_eq!(crlb(v, epoch.observations.iter().map(Link::from)), crlb(v, epoch_links(&epoch)));
    }

    /// Gauss–Newton maximum likelihood over (x, y) or (x, y, P0), written independently
    /// of the bound code: the Jacobian comes from central differences of
    /// `mean_rssi_dbm`, not from the analytic gradient.
    fn gauss_newton(rsus: &[Position], m: &LogDistance, rssi: &[f64], start: Position, with_p0: bool) -> Position {
        let mut par = nalgebra::Vector3::new(start.x, start.y, 0.0);
        let mean = |par: &nalgebra::Vector3<f64>, i: usize| {
            m.mean_rssi_dbm(nalgebra::distance(&Position::new(par[0], par[1]), &rsus[i])) + par[2]
        };
        for _ in 0..20 {
            let mut jtj = Matrix3::zeros();
            let mut jtr = nalgebra::Vector3::zeros();
            for (i, &p_i) in rssi.iter().enumerate() {
                let r = p_i - mean(&par, i);
                let mut row = nalgebra::Vector3::zeros();
                for p in 0..3 {
                    let h = nalgebra::Vector3::ith(p, 1e-5);
                    row[p] = (mean(&(par + h), i) - mean(&(par - h), i)) / 2e-5;
                }
                jtj += row * row.transpose();
                jtr += row * r;
            }
            if !with_p0 {
                // P0 known: freeze the third parameter.
                jtj.row_mut(2).fill(0.0);
                jtj.column_mut(2).fill(0.0);
                jtj[(2, 2)] = 1.0;
                jtr[2] = 0.0;
            }
            let step = jtj.lu().solve(&jtr).unwrap();
            par += step;
            // Central differences are accurate to ≈ 1e-10 relative; stop well above that.
            if step.norm() < 1e-8 {
                break;
            }
        }
        Position::new(par[0], par[1])
    }

    fn empirical_covariance(errors: &[Vector2<f64>]) -> Matrix2<f64> {
        // Second moment about the truth (an efficient estimator is unbiased).
        errors.iter().map(|e| e * e.transpose()).sum::<Matrix2<f64>>() / errors.len() as f64
    }

    #[test]
    fn maximum_likelihood_attains_the_bound_at_small_noise() {
        // ML is efficient only asymptotically, i.e. when the position errors are a small
        // fraction of the ranges. Here σ = 0.2 dB (s = σ ln10/(10γ) = 1.5 % range error)
        // puts both estimators in that regime. Measured with this seed at σ = 0.5 dB the
        // known-P0 ML is 3.5 % above its bound but the unknown-P0 ML is 78 % above: the
        // P0/range-scale trade-off makes its errors ≈ 20 % of the 7 m nearest range, far
        // from asymptotic. Over n trials the relative standard error of the sample MSE
        // is about 1/√n = 1.6 % for n = 4000; the tolerances are ≈ 3σ.
        let m = model(3.0, 0.2);
        let rsus =
            [Position::new(0.0, 0.0), Position::new(40.0, 0.0), Position::new(20.0, 30.0), Position::new(20.0, -30.0)];
        let truth = Position::new(5.0, 5.0);
        let noise = Normal::new(0.0, m.sigma_db()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20240602);
        let n = 4000;
        let (mut known_err, mut unknown_err) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let rssi: Vec<f64> =
                rsus.iter().map(|p| m.mean_rssi_dbm(nalgebra::distance(&truth, p)) + noise.sample(&mut rng)).collect();
            known_err.push(gauss_newton(&rsus, &m, &rssi, truth, false) - truth);
            unknown_err.push(gauss_newton(&rsus, &m, &rssi, truth, true) - truth);
        }
        let known = crlb_for_rsus(truth, &rsus, &m).unwrap();
        let unknown = crlb_unknown_p0(truth, links_for_rsus(&rsus, &m)).unwrap();
        // The geometry is asymmetric, so the two bounds differ and the test tells them apart.
        assert!(unknown.mse_m2() > 1.4 * known.mse_m2());
        for (errors, bound) in [(&known_err, known), (&unknown_err, unknown)] {
            let c = empirical_covariance(errors);
            assert_relative_eq!(c.trace(), bound.mse_m2(), max_relative = 0.05);
            assert_relative_eq!(c[(0, 0)], bound.along_track_m2(), max_relative = 0.08);
            assert_relative_eq!(c[(1, 1)], bound.across_track_m2(), max_relative = 0.08);
        }
    }

    /// The Kalman filter covariance recursion (Joseph form) for a position measurement
    /// with noise covariance `r`: an independent implementation of the Riccati recursion.
    fn kalman_covariance(p: &Matrix4<f64>, f: &Matrix4<f64>, q: &Matrix4<f64>, r: &Matrix2<f64>) -> Matrix4<f64> {
        #[rustfmt::skip]
        let h = nalgebra::Matrix2x4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        );
        let pp = f * p * f.transpose() + q;
        let s = h * pp * h.transpose() + r;
        let k = pp * h.transpose() * s.try_inverse().unwrap();
        let i_kh = Matrix4::identity() - k * h;
        i_kh * pp * i_kh.transpose() + k * r * k.transpose()
    }

    #[test]
    fn pcrb_of_a_linear_model_is_the_kalman_covariance() {
        let r = Matrix2::new(4.0, 1.0, 1.0, 9.0);
        let p0 = Matrix4::from_diagonal(&nalgebra::Vector4::new(100.0, 25.0, 50.0, 4.0));
        let mut pcrb = PosteriorCrb::from_prior_covariance(&p0).unwrap();
        let mut p = p0;
        let r_inv = r.try_inverse().unwrap();
        // Variable steps, with a lost measurement every fourth step.
        for k in 0..60 {
            let dt = [0.1, 1.0, 0.5][k % 3];
            let f = cv_transition(dt);
            let q = dwna_process_noise(dt, 0.8, 0.3).unwrap();
            let lost = k % 4 == 3;
            let step = pcrb.step(dt, &q, (!lost).then_some(&r_inv)).unwrap();
            p = if lost { f * p * f.transpose() + q } else { kalman_covariance(&p, &f, &q, &r) };
            assert_relative_eq!(step.bound, p, epsilon = 1e-9, max_relative = 1e-9);
            assert_eq!(step.measured, !lost);
        }
    }

    #[test]
    fn pcrb_reaches_kalatas_steady_state() {
        // Steady state of the α-β filter for the DWNA model with a position measurement of
        // standard deviation σ_w (Bar-Shalom et al. 2001, ch. 6; Kalata 1984): tracking index
        // λ = σ_a T²/σ_w,
        //   α = −(λ² + 8λ − (λ + 4)√(λ² + 8λ))/8,  β = (λ² + 4λ − λ√(λ² + 8λ))/4,
        // and the updated covariance p11 = α σ_w², p12 = β σ_w²/T,
        // p22 = β(α − β/2)/(1 − α) · σ_w²/T².
        let (t, sigma_a, sigma_w) = (0.5, 1.5, 3.0);
        let prior = Matrix4::identity() * 1e-6;
        let mut pcrb = PosteriorCrb::new(&prior).unwrap();
        let q = dwna_process_noise(t, sigma_a, sigma_a).unwrap();
        let info = Matrix2::identity() / (sigma_w * sigma_w);
        for _ in 0..399 {
            pcrb.step(t, &q, Some(&info)).unwrap();
        }
        let previous = pcrb.current().bound;
        let last = pcrb.step(t, &q, Some(&info)).unwrap();
        // Converged: one more step changes nothing.
        assert_relative_eq!(last.bound, previous, max_relative = 1e-10);
        let lambda: f64 = sigma_a * t * t / sigma_w;
        let root = (lambda * lambda + 8.0 * lambda).sqrt();
        let alpha = -(lambda * lambda + 8.0 * lambda - (lambda + 4.0) * root) / 8.0;
        let beta = (lambda * lambda + 4.0 * lambda - lambda * root) / 4.0;
        let w2 = sigma_w * sigma_w;
        for axis in [0, 2] {
            assert_relative_eq!(last.bound[(axis, axis)], alpha * w2, max_relative = 1e-9);
            assert_relative_eq!(last.bound[(axis, axis + 1)], beta * w2 / t, max_relative = 1e-9);
            let p22 = beta * (alpha - beta / 2.0) / (1.0 - alpha) * w2 / (t * t);
            assert_relative_eq!(last.bound[(axis + 1, axis + 1)], p22, max_relative = 1e-9);
        }
        // Tracking helps: the steady-state position bound is below a single fix's 2σ_w².
        assert!(last.position_mse_m2() < 2.0 * w2);
    }

    #[test]
    fn information_form_equals_tichavskys_d_form_for_a_regular_q() {
        // With an invertible Q the original recursion
        //   J⁺ = D22 − D21 (J + D11)⁻¹ D12,  D11 = FᵀQ⁻¹F, D12 = −FᵀQ⁻¹, D22 = Q⁻¹ + Jmeas
        // can be evaluated directly.
        let dt = 0.7;
        let f = cv_transition(dt);
        let q = dwna_process_noise(dt, 1.0, 2.0).unwrap() + Matrix4::identity() * 0.05;
        let qi = q.try_inverse().unwrap();
        let fm = Matrix2::new(0.3, 0.1, 0.1, 0.2);
        let mut j = Matrix4::from_diagonal(&nalgebra::Vector4::new(0.01, 0.1, 0.02, 0.3));
        let mut pcrb = PosteriorCrb::new(&j).unwrap();
        for _ in 0..10 {
            let d11 = f.transpose() * qi * f;
            let d12 = -f.transpose() * qi;
            let d22 = qi + embed_position_information(&fm);
            j = d22 - d12.transpose() * (j + d11).try_inverse().unwrap() * d12;
            let step = pcrb.step(dt, &q, Some(&fm)).unwrap();
            assert_relative_eq!(step.information, j, max_relative = 1e-9, epsilon = 1e-12);
        }
    }

    #[test]
    fn a_track_bound_is_never_worse_than_the_fix_bound() {
        // J = J_pred + HᵀFH and the Schur complement of J over the velocities is
        // S(J_pred) + F ⪰ F, so the PCRB position block is ⪯ the single-fix CRLB.
        let m = model(3.0, 4.0);
        let rsus: Vec<Position> =
            (0..12).map(|i| Position::new(100.0 * f64::from(i / 2), if i % 2 == 0 { -5.0 } else { 19.0 })).collect();
        let mut epochs = Vec::new();
        let mut truth = Vec::new();
        for k in 0..40 {
            let t = f64::from(k) * 0.5;
            let pos = Position::new(20.0 + 7.0 * t, 5.25);
            // The three nearest RSUs, except two lost epochs with only two readings.
            let mut near: Vec<(f64, usize)> =
                rsus.iter().enumerate().map(|(i, p)| (nalgebra::distance(&pos, p), i)).collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let heard = if k == 10 || k == 25 { 2 } else { 3 };
            let observations = near[..heard]
                .iter()
                .map(|&(_, i)| Observation {
                    rsu: RsuId(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: -80.0,
                    path_loss: m,
                })
                .collect();
            epochs.push(Epoch { mac: MacAddress::simulated(1), time_s: t, observations });
            truth.push(pos);
        }
        let prior = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 1e-2, 1e-4, 1e-2));
        let steps = track_posterior_crb(&epochs, &truth, &prior, [0.5, 0.1]).unwrap();
        assert_eq!(steps.len(), epochs.len());
        for (k, (step, (epoch, &pos))) in steps.iter().zip(epochs.iter().zip(&truth)).enumerate() {
            assert_eq!(step.measured, epoch.is_locatable(), "step {k}");
            if epoch.is_locatable() {
                let fix = crlb(pos, epoch_links(epoch)).unwrap();
                let diff = fix.covariance - step.position_bound();
                assert!(SymmetricEigen::new(diff).eigenvalues.min() >= -1e-9 * fix.mse_m2(), "step {k}");
            } else {
                // Predict-only: exactly F P Fᵀ + Q of the previous bound.
                let dt = epoch.time_s - epochs[k - 1].time_s;
                let f = cv_transition(dt);
                let expected = f * steps[k - 1].bound * f.transpose() + dwna_process_noise(dt, 0.5, 0.1).unwrap();
                assert_relative_eq!(step.bound, expected, max_relative = 1e-12);
                assert!(step.position_mse_m2() > steps[k - 1].position_mse_m2());
            }
        }
        // After settling the track bound is well below the fix bound.
        let last = steps.last().unwrap();
        let fix = crlb(*truth.last().unwrap(), epoch_links(epochs.last().unwrap())).unwrap();
        assert!(last.position_mse_m2() < 0.5 * fix.mse_m2());
    }

    #[test]
    fn pcrb_inputs_are_validated() {
        let good = Matrix4::identity();
        assert!(matches!(
            PosteriorCrb::new(&Matrix4::zeros()),
            Err(Error::InvalidParameter { name: "prior_information", .. })
        ));
        let mut asym = good;
        asym[(0, 1)] = 0.5;
        assert!(matches!(PosteriorCrb::new(&asym), Err(Error::InvalidParameter { name: "prior_information", .. })));
        let mut pcrb = PosteriorCrb::new(&good).unwrap();
        let q = dwna_process_noise(1.0, 1.0, 1.0).unwrap();
        assert!(matches!(pcrb.step(-1.0, &q, None), Err(Error::InvalidParameter { name: "dt_s", .. })));
        assert!(matches!(pcrb.step(f64::NAN, &q, None), Err(Error::NonFinite { name: "dt_s" })));
        assert!(matches!(pcrb.step(1.0, &(-q), None), Err(Error::InvalidParameter { name: "process_noise", .. })));
        let negative = Matrix2::new(1.0, 0.0, 0.0, -1.0);
        assert!(matches!(
            pcrb.step(1.0, &q, Some(&negative)),
            Err(Error::InvalidParameter { name: "position_information", .. })
        ));
        assert!(matches!(
            dwna_process_noise(1.0, -1.0, 1.0),
            Err(Error::InvalidParameter { name: "accel_sigma_x_mps2", .. })
        ));
        // A failed step leaves the state untouched.
        assert_eq!(pcrb.information(), &good);
        let epochs = [Epoch { mac: MacAddress::simulated(1), time_s: 0.0, observations: vec![] }];
        assert!(matches!(
            track_posterior_crb(&epochs, &[], &good, [1.0, 1.0]),
            Err(Error::InvalidParameter { name: "truth", .. })
        ));
        let backwards = [epochs[0].clone(), Epoch { time_s: -1.0, ..epochs[0].clone() }];
        assert!(matches!(
            track_posterior_crb(&backwards, &[Position::origin(); 2], &good, [1.0, 1.0]),
            Err(Error::InvalidParameter { name: "time_s", .. })
        ));
    }

    #[test]
    fn dwna_noise_is_the_covariance_of_a_constant_acceleration_step() {
        // A constant acceleration a over T moves position by aT²/2 and velocity by aT:
        // Q = σ_a² g gᵀ with g = (T²/2, T); rank one per axis.
        let q = dwna_process_noise(2.0, 3.0, 0.5).unwrap();
        assert_relative_eq!(q[(0, 0)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(0, 1)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(1, 1)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(2, 2)], 0.25 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(3, 3)], 0.25 * 4.0, max_relative = 1e-15);
        assert!(q[(0, 2)].abs() < 1e-300 && q[(1, 3)].abs() < 1e-300);
        assert!(q.determinant().abs() < 1e-9);
        let f = cv_transition(2.0);
        let moved = f * nalgebra::Vector4::new(1.0, 2.0, 3.0, -1.0);
        assert_relative_eq!(moved, nalgebra::Vector4::new(5.0, 2.0, 1.0, -1.0), max_relative = 1e-15);
    }

    #[test]
    fn bounds_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<PositionBound>();
        check::<PosteriorCrb>();
        check::<PcrbStep>();
        check::<Link>();
    }

    /// Random geometries: 3–6 RSUs in a 400 m × 60 m box and a vehicle inside it.
    fn geometry() -> impl Strategy<Value = (Position, Vec<(Position, f64, f64)>)> {
        let point = (-200.0f64..200.0, -30.0f64..30.0).prop_map(|(x, y)| Position::new(x, y));
        let link = (point.clone(), 2.0f64..6.0, 0.5f64..8.0);
        (point, prop::collection::vec(link, 3..7))
    }

    fn to_links(v: &[(Position, f64, f64)]) -> Vec<Link> {
        v.iter().map(|&(p, g, s)| Link::new(p, model(g, s))).collect()
    }

    /// Well-conditioned: every RSU at ≥ 2 m, and F's reciprocal condition ≥ 1e-6.
    fn non_degenerate(vehicle: Position, links: &[Link]) -> bool {
        if links.iter().any(|l| nalgebra::distance(&vehicle, &l.rsu_position) < 2.0) {
            return false;
        }
        let f = position_information(vehicle, links.iter().copied()).unwrap();
        let e = SymmetricEigen::new(f).eigenvalues;
        e.min() > 1e-6 * e.max()
    }

    proptest! {
        #[test]
        fn the_crb_is_positive_definite_and_ordered((vehicle, raw) in geometry()) {
            let links = to_links(&raw);
            prop_assume!(non_degenerate(vehicle, &links));
            let known = crlb(vehicle, links.iter().copied()).unwrap();
            let eig = SymmetricEigen::new(known.covariance).eigenvalues;
            prop_assert!(eig.min() > 0.0);
            prop_assert!((known.covariance * known.information - Matrix2::identity()).amax() < 1e-6);
            if let Ok(unknown) = crlb_unknown_p0(vehicle, links.iter().copied()) {
                let d = SymmetricEigen::new(unknown.covariance - known.covariance).eigenvalues;
                prop_assert!(d.min() >= -1e-8 * known.mse_m2());
            }
        }

        #[test]
        fn the_information_is_invariant_under_rigid_motions(
            (vehicle, raw) in geometry(),
            angle in 0.0f64..(2.0 * PI),
            shift in (-1e3f64..1e3, -1e3f64..1e3),
        ) {
            let links = to_links(&raw);
            prop_assume!(non_degenerate(vehicle, &links));
            let (s, c) = angle.sin_cos();
            let r = Matrix2::new(c, -s, s, c);
            let t = Vector2::new(shift.0, shift.1);
            let mv = |p: Position| Position::from(r * p.coords + t);
            let moved: Vec<Link> = links.iter().map(|l| Link::new(mv(l.rsu_position), l.path_loss)).collect();
            let f = position_information(vehicle, links.iter().copied()).unwrap();
            let g = position_information(mv(vehicle), moved.iter().copied()).unwrap();
            // F transforms as R F Rᵀ; its trace and the bounds' traces are invariant.
            prop_assert!((g - r * f * r.transpose()).amax() <= 1e-9 * f.amax());
            prop_assert!((g.trace() - f.trace()).abs() <= 1e-9 * f.trace());
            let a = crlb(vehicle, links.iter().copied()).unwrap();
            let b = crlb(mv(vehicle), moved.iter().copied()).unwrap();
            prop_assert!((a.mse_m2() - b.mse_m2()).abs() <= 1e-7 * a.mse_m2());
            let a = crlb_unknown_p0(vehicle, links.iter().copied());
            let b = crlb_unknown_p0(mv(vehicle), moved.iter().copied());
            if let (Ok(a), Ok(b)) = (a, b) {
                prop_assert!((a.mse_m2() - b.mse_m2()).abs() <= 1e-6 * a.mse_m2());
            }
        }
    }
}
