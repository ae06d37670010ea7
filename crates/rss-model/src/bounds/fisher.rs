//! The Fisher information and the Cramér–Rao lower bound of a single 2-D fix, with P0
//! known ([`crlb`]) or one common P0 unknown ([`crlb_unknown_p0`]).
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

use nalgebra::{Matrix2, Matrix3, Vector2};

use crate::deployment::{Epoch, Observation};
use crate::error::{Error, Result};
use crate::path_loss::LogDistance;
use crate::types::Position;

/// A 2 × 2 information matrix whose reciprocal condition number ($\lambda_{\min}/\lambda_{\max}$)
/// is below this is reported as [`Error::SingularInformation`]. Exactly collinear
/// geometries land at round-off level (≈ 1e-16); a real geometry this close to
/// degenerate would have an RMSE bound a million times its well-conditioned value.
pub const SINGULAR_RCOND: f64 = 1e-12;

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
    // Re-validate (defensive: `LogDistance` is validated when built or deserialised);
    // this names the offending parameter should an invalid model ever get through.
    LogDistance::new(m.p0_dbm(), m.exponent(), m.d0_m(), m.sigma_db())?;
    if !(link.rsu_position.x.is_finite() && link.rsu_position.y.is_finite()) {
        return Err(Error::NonFinite { name: "rsu_position" });
    }
    if m.sigma_db() <= 0.0 {
        return Err(Error::invalid(
            "sigma_db",
            m.sigma_db(),
            "σ = 0 dB gives infinite Fisher information (a noise-free reading fixes its range)",
        ));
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

/// The gradient of one reading's mean power with respect to the position, $\nabla\mu_i$
/// (dB/m; zero inside the d0 disc), for bounds that take the reading's noise elsewhere
/// ([`crate::bounds::correlated`]).
///
/// # Errors
/// As [`position_information`].
pub(crate) fn mean_gradient(vehicle: &Position, link: &Link) -> Result<Vector2<f64>> {
    check_vehicle(vehicle)?;
    let (g, _) = scaled_gradient(vehicle, link)?;
    Ok(g * link.path_loss.sigma_db())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::test_support::{model, ring};
    use crate::deployment::Observation;
    use crate::types::{RsuId, VehicleId};
    use approx::assert_relative_eq;
    use nalgebra::SymmetricEigen;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::{LN_10, PI};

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
            vehicle: VehicleId::simulated(1),
            time_s: 0.0,
            observations: rsus
                .iter()
                .enumerate()
                .map(|(i, &p)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: p,
                    rssi_dbm: -70.0,
                    path_loss: m,
                })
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
