//! Test fixtures: RSU layouts with a true, heterogeneous exponent per RSU, and seeded
//! beacon generators (ChaCha8, one stream per Monte-Carlo repetition).

use std::collections::BTreeMap;

use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Rsu, RsuId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The nominal model of the fixtures: P0 = −40 dBm at d0 = 1 m, γ = 3, σ = 2 dB.
pub fn nominal() -> LogDistance {
    LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap()
}

/// A deployment, the true exponent of each receiving RSU, and each RSU's anchors.
pub struct World {
    pub deployment: Deployment,
    /// The true P0 of every transmitter (dBm); the deployment's nominal is −40.
    pub p0: f64,
    pub gamma: BTreeMap<RsuId, f64>,
    pub anchors: BTreeMap<RsuId, Vec<RsuId>>,
}

impl World {
    /// The distance between two RSUs of the deployment (m).
    pub fn distance(&self, a: RsuId, b: RsuId) -> f64 {
        let p = |id| self.deployment.rsu(id).unwrap().position;
        nalgebra::distance(&p(a), &p(b))
    }

    /// The theoretical standard error of the least-squares γ̂ of `rsu` with `n` beacons
    /// per anchor and P0 known: σ / (10·sqrt(n·Σ_l log10²(d_l/d0))), derived in the
    /// crate docs (σ²/Σx² with x = 10·log10(d/d0)).
    pub fn ls_std_error(&self, rsu: RsuId, n: usize, sigma: f64) -> f64 {
        let s: f64 = self.anchors[&rsu].iter().map(|&l| self.distance(rsu, l).log10().powi(2)).sum();
        sigma / (10.0 * (n as f64 * s).sqrt())
    }

    /// `n` beacons from every anchor of every RSU with iid shadowing of σ dB, the true
    /// P0 and the receiver's true exponent.
    pub fn beacons(&self, n: usize, sigma: f64, rng: &mut ChaCha8Rng) -> Vec<Beacon> {
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut out = Vec::new();
        for (&rx, anchors) in &self.anchors {
            let model = LogDistance::new(self.p0, self.gamma[&rx], 1.0, sigma).unwrap();
            for &tx in anchors {
                let mean = model.mean_rssi_dbm(self.distance(rx, tx));
                for k in 0..n {
                    out.push(Beacon {
                        receiver: rx,
                        sender: tx,
                        time_s: k as f64 * 0.1,
                        rssi_dbm: mean + noise.sample(rng),
                    });
                }
            }
        }
        out
    }
}

/// The paper's Table II layout in miniature: RSUs on both sides of a 14 m road,
/// 1 m from the edges (16 m apart across), 60 m spacing, 4 per side; ids 0–3 on the
/// south side, 4–7 on the north. Each RSU's anchors are its 4 nearest neighbours
/// (ties by id). True exponents 2.0, 2.4, …, 4.8: a heterogeneous environment.
pub fn road_world() -> World {
    let rsus: Vec<Rsu> = (0..8u32)
        .map(|i| Rsu {
            id: RsuId::from(i),
            position: Position::new(60.0 * f64::from(i % 4), if i < 4 { -8.0 } else { 8.0 }),
        })
        .collect();
    let deployment = Deployment::new(rsus.clone(), nominal()).unwrap();
    let gamma = rsus.iter().map(|r| (r.id, 2.0 + 0.4 * f64::from(r.id.as_number().unwrap()))).collect();
    let anchors = rsus
        .iter()
        .map(|r| {
            let mut others: Vec<(f64, RsuId)> = rsus
                .iter()
                .filter(|o| o.id != r.id)
                .map(|o| (nalgebra::distance(&r.position, &o.position), o.id))
                .collect();
            others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            (r.id, others.iter().take(4).map(|o| o.1).collect())
        })
        .collect();
    World { deployment, p0: -40.0, gamma, anchors }
}

/// One receiver (id 0, at the origin) with anchors 1… at the given distances, spread
/// over directions; its true exponent is `gamma`.
pub fn star_world(distances: &[f64], gamma: f64) -> World {
    let mut rsus = vec![Rsu { id: RsuId::from(0), position: Position::origin() }];
    for (k, &d) in distances.iter().enumerate() {
        let angle = 0.7 * k as f64;
        rsus.push(Rsu { id: RsuId::from(k as u32 + 1), position: Position::new(d * angle.cos(), d * angle.sin()) });
    }
    let deployment = Deployment::new(rsus, nominal()).unwrap();
    let anchors = BTreeMap::from([(RsuId::from(0), (1..=distances.len() as u32).map(RsuId::from).collect())]);
    World { deployment, p0: -40.0, gamma: BTreeMap::from([(RsuId::from(0), gamma)]), anchors }
}

/// The generator of Monte-Carlo repetition `rep` of a test seeded `seed`.
pub fn rng(seed: u64, rep: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(rep);
    r
}

/// Sample mean and standard deviation (n − 1).
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}
