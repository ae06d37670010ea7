//! One snapshot's data, validated and normalized for the solver.
//!
//! # Why normalize
//! The constraint of Eq. 14 contains $k_i = \|\phi_i\|^2$. With real (UTM) coordinates,
//! φ ≈ (5·10⁵, 4·10⁶) m, so kᵢ ≈ 10¹³ m² while the ranges βᵢ² are 10²–10⁴ m²: the
//! differences that locate the vehicle vanish in the rounding of kᵢ, and Clarabel reports
//! such badly scaled feasible problems as infeasible. So before solving, coordinates are
//! centred on the RSUs' centroid c and divided by a length scale L,
//!
//! $$\phi_i' = (\phi_i - c)/L,\qquad \beta_i'^2 = \beta_i^2 / L^2,\qquad
//!   L^2 = \tfrac1N \textstyle\sum_i \left(\|\phi_i - c\|^2 + \beta_i^2\right),$$
//!
//! which puts every datum of the problem in [0, N]. The ratio residuals of Eq. 10, and
//! therefore μ and f(μ), are dimensionless and unchanged; the position maps back as
//! $\theta = c + L\theta'$ and the relaxation gap as $L^2(\tau' - \|\theta'\|^2)$ (the gap
//! $\operatorname{tr}X - \|\theta\|^2$ does not change under translation).

use cv2x_rss_model::{Epoch, Position, Snapshot};

use crate::config::Penalty;
use crate::error::{Error, Result};

/// The normalized data of one snapshot: RSU positions φᵢ' and squared ranges βᵢ'².
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Instance {
    /// The centroid c of the RSU positions (m).
    pub centre: Position,
    /// The length scale L (m).
    pub scale: f64,
    /// φᵢ' = (φᵢ − c)/L, in epoch order.
    pub phi: Vec<[f64; 2]>,
    /// βᵢ'² = βᵢ²/L², in epoch order.
    pub beta2: Vec<f64>,
}

impl Instance {
    /// Validates `epoch` and normalizes it.
    ///
    /// # Errors
    /// [`Error::Model`] (`TooFewReadings`) for fewer than three observations;
    /// [`Error::NonFiniteReading`] for a non-finite RSSI or RSU coordinate;
    /// [`Error::InvalidSquaredRange`] if β² (Eq. 8) is not positive and finite.
    pub fn from_epoch(epoch: &Epoch) -> Result<Self> {
        Self::from_readings(epoch.observations.iter().map(|o| (o.rsu_position, o.rssi_dbm, o.squared_range_m2())))
    }

    /// Validates and normalizes readings given as (RSU position, RSSI, β² of Eq. 8).
    ///
    /// # Errors
    /// As [`Instance::from_epoch`].
    pub fn from_readings<I>(readings: I) -> Result<Self>
    where
        I: ExactSizeIterator<Item = (Position, f64, f64)> + Clone,
    {
        let count = readings.len();
        let needed = Snapshot::MIN_READINGS_FOR_FIX;
        if count < needed {
            return Err(cv2x_rss_model::Error::TooFewReadings { needed, got: count }.into());
        }
        let mut beta2 = Vec::with_capacity(count);
        for (index, (position, rssi_dbm, b2)) in readings.clone().enumerate() {
            if !rssi_dbm.is_finite() {
                return Err(Error::NonFiniteReading { name: "rssi_dbm", index });
            }
            if !(position.x.is_finite() && position.y.is_finite()) {
                return Err(Error::NonFiniteReading { name: "rsu_position", index });
            }
            // We feed β² = d0²·10^((P0 − P)/(5γ)), the *squared* range of Eq. 8, because
            // the constraint of Eq. 14 compares it with sᵢ ≈ ‖θ − φᵢ‖² (see crate docs).
            if !(b2.is_finite() && b2 > 0.0) {
                return Err(Error::InvalidSquaredRange { index, value: b2, rssi_dbm });
            }
            beta2.push(b2);
        }
        let n = count as f64;
        let (sx, sy) = readings.clone().fold((0.0, 0.0), |(x, y), (p, _, _)| (x + p.x, y + p.y));
        let centre = Position::new(sx / n, sy / n);
        let spread: f64 = readings.clone().map(|(p, _, _)| (p - centre).norm_squared()).sum();
        let scale = ((spread + beta2.iter().sum::<f64>()) / n).sqrt();
        // β² > 0 for every reading, so the scale is positive; it is finite unless the
        // coordinates are near f64::MAX, which squaring overflows.
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::NonFiniteReading { name: "rsu_position", index: 0 });
        }
        let inv = 1.0 / scale;
        let phi = readings.map(|(p, _, _)| [(p.x - centre.x) * inv, (p.y - centre.y) * inv]).collect();
        let beta2 = beta2.into_iter().map(|b| b * inv * inv).collect();
        Ok(Instance { centre, scale, phi, beta2 })
    }

    /// The number of readings.
    pub fn len(&self) -> usize {
        self.phi.len()
    }

    /// A normalized position θ' back in metres.
    pub fn to_world(&self, theta: [f64; 2]) -> Position {
        Position::new(self.centre.x + self.scale * theta[0], self.centre.y + self.scale * theta[1])
    }

    /// A position in metres in the normalized frame.
    pub fn to_normalized(&self, p: &Position) -> [f64; 2] {
        [(p.x - self.centre.x) / self.scale, (p.y - self.centre.y) / self.scale]
    }

    /// The ratio residuals r̃ᵢ of Eq. 10 at the normalized position θ' (+∞ at an RSU).
    #[cfg(test)]
    pub fn ratio_residuals(&self, theta: [f64; 2]) -> Vec<f64> {
        self.ratio_residuals_iter(theta).collect()
    }

    /// [`Instance::ratio_residuals`] as an iterator (nothing allocated).
    fn ratio_residuals_iter(&self, theta: [f64; 2]) -> impl Iterator<Item = f64> + '_ {
        self.phi.iter().zip(&self.beta2).map(move |(p, &b2)| {
            let d2 = (theta[0] - p[0]).powi(2) + (theta[1] - p[1]).powi(2);
            if d2 > 0.0 { (d2 / b2).max(b2 / d2) } else { f64::INFINITY }
        })
    }

    /// The tightest ratio bounds μᵢ = max(uᵢ, 1/uᵢ), uᵢ = sᵢ/βᵢ'² of the relaxation at
    /// the normalized θ' with relaxation gap `gap` = τ' − ‖θ'‖² (+∞ where sᵢ ≤ 0).
    ///
    /// sᵢ = τ' − 2φᵢ'ᵀθ' + ‖φᵢ'‖² is evaluated as `gap + ‖θ' − φᵢ'‖²`, which equals it
    /// exactly in real arithmetic and avoids cancellation.
    pub fn ratio_bounds(&self, theta: [f64; 2], gap: f64) -> Vec<f64> {
        self.ratio_bounds_iter(theta, gap).collect()
    }

    /// [`Instance::ratio_bounds`] as an iterator (nothing allocated).
    fn ratio_bounds_iter(&self, theta: [f64; 2], gap: f64) -> impl Iterator<Item = f64> + '_ {
        self.phi.iter().zip(&self.beta2).map(move |(p, &b2)| {
            let s = gap + (theta[0] - p[0]).powi(2) + (theta[1] - p[1]).powi(2);
            if s > 0.0 { (s / b2).max(b2 / s) } else { f64::INFINITY }
        })
    }

    /// f(μ) of `penalty` over [`Instance::ratio_bounds`], bit for bit
    /// `penalty.apply(&self.ratio_bounds(theta, gap))`, without allocating.
    pub fn bound_value(&self, penalty: Penalty, theta: [f64; 2], gap: f64) -> f64 {
        penalty.apply_iter(self.ratio_bounds_iter(theta, gap))
    }

    /// The objective f(r̃(θ')) of Eq. 9 at the normalized position θ'.
    pub fn objective(&self, penalty: Penalty, theta: [f64; 2]) -> f64 {
        penalty.apply_iter(self.ratio_residuals_iter(theta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use cv2x_rss_model::{LogDistance, Observation, RsuId, VehicleId};

    fn epoch(rsus: &[(f64, f64)], rssi: f64) -> Epoch {
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let observations = rsus
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: Position::new(x, y),
                rssi_dbm: rssi,
                path_loss: model,
            })
            .collect();
        Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
    }

    #[test]
    fn normalization_centres_on_the_centroid_and_scales_by_the_rms_size() {
        // RSSI −70 dBm at P0 −40, γ 3: d = 10 m, β² = 100 m².
        let e = epoch(&[(0.0, 0.0), (30.0, 0.0), (0.0, 30.0), (30.0, 30.0)], -70.0);
        let inst = Instance::from_epoch(&e).unwrap();
        assert_relative_eq!(inst.centre, Position::new(15.0, 15.0), epsilon = 1e-12);
        // Each RSU is 15√2 m from the centre: ‖φ − c‖² = 450; L² = 450 + 100.
        assert_relative_eq!(inst.scale, 550f64.sqrt(), epsilon = 1e-12);
        assert_relative_eq!(inst.beta2[0], 100.0 / 550.0, epsilon = 1e-12);
        let back = inst.to_world(inst.phi[3]);
        assert_relative_eq!(back, Position::new(30.0, 30.0), epsilon = 1e-12);
        assert_relative_eq!(inst.to_normalized(&back)[0], inst.phi[3][0], epsilon = 1e-12);
    }

    #[test]
    fn ratio_residuals_are_at_least_one_and_infinite_at_an_rsu() {
        let e = epoch(&[(0.0, 0.0), (30.0, 0.0), (0.0, 30.0)], -70.0);
        let inst = Instance::from_epoch(&e).unwrap();
        // 10 m from RSU 0 along x: the range is exactly right, r̃₀ = 1.
        let r = inst.ratio_residuals(inst.to_normalized(&Position::new(10.0, 0.0)));
        assert_relative_eq!(r[0], 1.0, epsilon = 1e-12);
        // 20 m from RSU 1: ‖θ − φ‖² / β² = 400 / 100.
        assert_relative_eq!(r[1], 4.0, epsilon = 1e-12);
        assert!(r.iter().all(|&x| x >= 1.0));
        let at_rsu = inst.ratio_residuals(inst.phi[2]);
        assert!(at_rsu[2].is_infinite());
    }

    #[test]
    fn bad_readings_are_rejected_with_their_index() {
        let mut e = epoch(&[(0.0, 0.0), (30.0, 0.0), (0.0, 30.0)], -70.0);
        assert!(matches!(
            Instance::from_epoch(&Epoch { observations: e.observations[..2].to_vec(), ..e.clone() }),
            Err(Error::Model(cv2x_rss_model::Error::TooFewReadings { needed: 3, got: 2 }))
        ));
        e.observations[1].rssi_dbm = f64::NAN;
        assert!(matches!(Instance::from_epoch(&e), Err(Error::NonFiniteReading { name: "rssi_dbm", index: 1 })));
        e.observations[1].rssi_dbm = -70.0;
        e.observations[2].rsu_position.y = f64::INFINITY;
        assert!(matches!(Instance::from_epoch(&e), Err(Error::NonFiniteReading { name: "rsu_position", index: 2 })));
        e.observations[2].rsu_position.y = 30.0;
        // 10^((−40 + 1e6)/15) overflows: β² = ∞.
        e.observations[0].rssi_dbm = -1e6;
        assert!(matches!(Instance::from_epoch(&e), Err(Error::InvalidSquaredRange { index: 0, .. })));
    }
}
