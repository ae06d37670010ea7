//! What the harness examples share: the seed of a case's run and the millisecond key
//! that pairs estimates with truth rows. `vs_pcrb` and `nomap_diag` must draw the same
//! simulations for the same case and run, so the seed lives here, once.

/// The simulation seed of run `run` of `case`: FNV-1a of `vs_pcrb/{case}`, then the run
/// mixed in with SplitMix64's finaliser (so neighbouring runs get unrelated seeds).
pub fn seed(case: &str, run: u32) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in format!("vs_pcrb/{case}").bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = h.wrapping_add(u64::from(run).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A time (s) as whole milliseconds, the key of the truth lookups.
pub fn key(t: f64) -> i64 {
    (t * 1000.0).round() as i64
}

use std::collections::BTreeMap;
use std::sync::Arc;

use cv2x_loca::baselines::MethodInputs;
use cv2x_loca::{Localizer, MethodContext, Prepared};
use cv2x_rss_model::{Deployment, Epoch, MethodId, Position, RsuId};
use cv2x_scenario::{Scenario, Simulation, simulate};

/// One simulated run as the harnesses localize it: the simulation, its truth by
/// millisecond key, the deployment the tracker resolves readings with (the nominal one
/// corrected by C-RSU on the run's own beacons, as CV2X-LOCA-tuned prepares it) and
/// C-RSU's standard errors of γ̂ per RSU (for `RssTrackConfig::with_gamma_std_errors`),
/// and CV2X-LOCA-tuned prepared on it (the harnesses' reference method).
#[allow(dead_code)] // each harness uses a part of it
pub struct CalibratedRun {
    pub sim: Simulation,
    pub tuned: Prepared,
    pub truth_by_time: BTreeMap<i64, Position>,
    pub deployment: Deployment,
    pub std_errors: BTreeMap<RsuId, f64>,
}

/// A run's snapshots resolved with the calibrated and the true deployment, and the
/// true positions ([`CalibratedRun::epochs`]).
pub type ResolvedEpochs = (Vec<Epoch>, Vec<Epoch>, Vec<Position>);

impl CalibratedRun {
    /// Run `run` of `case` (seeded by [`seed`]) of `scenario`, calibrated.
    pub fn new(scenario: &Scenario, case: &str, run: u32) -> Result<Self, Box<dyn std::error::Error>> {
        let sim = simulate(scenario, seed(case, run))?;
        let truth_by_time = sim.truth.iter().map(|t| (key(t.time_s), t.position)).collect();
        let context =
            MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), MethodInputs::default());
        let tuned = Localizer::new(MethodId::Cv2xLocaTuned)?.prepare(&context)?;
        let deployment = tuned.deployment().clone();
        let std_errors = tuned
            .calibration()
            .map(|c| c.rsus.iter().filter_map(|r| r.std_error.map(|s| (r.rsu, s))).collect())
            .unwrap_or_default();
        Ok(CalibratedRun { sim, tuned, truth_by_time, deployment, std_errors })
    }

    /// The snapshots that have a truth instant, resolved with the calibrated and with
    /// the true deployment, and the true positions, in snapshot order.
    #[allow(dead_code)] // vs_pcrb resolves its snapshots its own way (the shadowed bound's white σ).
    pub fn epochs(&self) -> Result<ResolvedEpochs, Box<dyn std::error::Error>> {
        let (mut epochs, mut true_epochs, mut truth) = (Vec::new(), Vec::new(), Vec::new());
        for s in &self.sim.snapshots {
            let Some(&p) = self.truth_by_time.get(&key(s.time_s)) else { continue };
            epochs.push(self.deployment.resolve(s)?);
            true_epochs.push(self.sim.true_deployment.resolve(s)?);
            truth.push(p);
        }
        Ok((epochs, true_epochs, truth))
    }
}
