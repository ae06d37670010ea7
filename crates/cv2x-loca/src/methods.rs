//! Every localization method by its Table III name: the eleven baselines, CV2X-LOCA and
//! its ablations, behind one constructor, so the CLI (`--method`) and the experiment
//! harness drive them all the same way.

use std::sync::Arc;

use cv2x_baselines::{Method as Baseline, MethodInputs, Needs};
use cv2x_rss_model::{Beacon, Deployment, Snapshot};

use crate::error::{Error, Result};
use crate::pipeline::{Localization, NoCoarse, Pipeline, PipelineConfig, Variant, localize_with};

/// One selectable method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// CV2X-LOCA or one of its ablations, with the context's pipeline settings
    /// ([`MethodContext::pipeline`], the paper's by default).
    Pipeline(Variant),
    /// CV2X-LOCA with the project's recommended settings ([`PipelineConfig::tuned`]),
    /// whatever the context says: named `CV2X-LOCA-tuned`.
    TunedPipeline,
    /// A comparison method of Table III.
    Baseline(Baseline),
}

/// A method's entry, as `cv2x-loca methods` prints it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodEntry {
    /// The method.
    pub method: Method,
    /// Its name (Table III's, or the ablation's).
    pub name: &'static str,
    /// One line saying what it does.
    pub description: &'static str,
    /// What it needs beyond the logs.
    pub needs: Needs,
}

impl Method {
    /// The name of [`Method::TunedPipeline`].
    pub const TUNED_NAME: &'static str = "CV2X-LOCA-tuned";

    /// Every method: Table III's twelve in the paper's row order (CV2X-LOCA last), then
    /// CV2X-LOCA with the tuned settings and the three ablations.
    pub fn all() -> Vec<Method> {
        let mut v: Vec<Method> = Baseline::ALL.into_iter().map(Method::Baseline).collect();
        v.push(Method::Pipeline(Variant::Full));
        v.push(Method::TunedPipeline);
        v.extend([Variant::SdpOnly, Variant::SdpCrsu, Variant::SdpUkf].map(Method::Pipeline));
        v
    }

    /// The twelve methods of Table III, in the paper's row order.
    pub fn table_iii() -> Vec<Method> {
        Method::all().into_iter().take(12).collect()
    }

    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Pipeline(v) => v.name(),
            Method::TunedPipeline => Self::TUNED_NAME,
            Method::Baseline(b) => b.name(),
        }
    }

    /// The method of that name (case-insensitive).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] (`method`) listing the valid names.
    pub fn from_name(name: &str) -> Result<Method> {
        if let Some(v) = Variant::from_name(name.trim()) {
            return Ok(Method::Pipeline(v));
        }
        if name.trim().eq_ignore_ascii_case(Self::TUNED_NAME) {
            return Ok(Method::TunedPipeline);
        }
        Baseline::from_name(name).map(Method::Baseline).map_err(|_| Error::InvalidConfig {
            name: "method",
            reason: format!(
                "unknown method `{name}`; known: {}",
                Method::all().into_iter().map(Method::name).collect::<Vec<_>>().join(", ")
            ),
        })
    }

    /// Its entry.
    pub fn entry(self) -> MethodEntry {
        match self {
            Method::Baseline(b) => {
                let i = b.info();
                MethodEntry { method: self, name: i.name, description: i.description, needs: i.needs }
            }
            Method::Pipeline(v) => MethodEntry {
                method: self,
                name: v.name(),
                description: match v {
                    Variant::Full => {
                        "the four stages: C-RSU-corrected gamma, the l-inf SDP of Eq. 14, UKF with the CVLC model"
                    }
                    Variant::SdpOnly => "ablation: the l-inf SDP of Eq. 14 with the nominal gamma, no filter",
                    Variant::SdpCrsu => "ablation: the SDP with C-RSU-corrected gamma, no filter",
                    Variant::SdpUkf => "ablation: the SDP with the nominal gamma, then the UKF",
                },
                needs: Needs::Nothing,
            },
            Method::TunedPipeline => MethodEntry {
                method: self,
                name: Self::TUNED_NAME,
                description: "CV2X-LOCA with least-squares C-RSU and the UKF's process noise from lane-change physics",
                needs: Needs::Nothing,
            },
        }
    }
}

/// Everything a method may need to localize the vehicles of one log.
#[derive(Debug, Clone)]
pub struct MethodContext {
    /// The RSUs with the nominal path-loss model (what uncorrected methods are given).
    pub nominal: Deployment,
    /// RSU-to-RSU beacons for the C-RSU stage (may be empty: every RSU then keeps the
    /// nominal γ, flagged).
    pub beacons: Arc<Vec<Beacon>>,
    /// Truth and calibration pairs for the methods that need them.
    pub inputs: MethodInputs,
    /// The settings of the pipeline variants.
    pub pipeline: PipelineConfig,
}

/// Localizes every vehicle of `snapshots` with `method`.
///
/// # Errors
/// A method that needs an input the context lacks (truth, calibration pairs), an invalid
/// setting, or a snapshot naming an unknown RSU.
pub fn localize(method: Method, context: &MethodContext, snapshots: &[Snapshot]) -> Result<Localization> {
    match method {
        Method::Pipeline(v) => {
            let pipeline = Pipeline::new(context.pipeline.clone().with_variant(v))?;
            let corrected = pipeline.correct(&context.nominal, &context.beacons)?;
            pipeline.localize(&corrected, snapshots)
        }
        Method::TunedPipeline => {
            let pipeline = Pipeline::new(PipelineConfig::tuned())?.named(Method::TUNED_NAME);
            let corrected = pipeline.correct(&context.nominal, &context.beacons)?;
            pipeline.localize(&corrected, snapshots)
        }
        Method::Baseline(b) => {
            // Build once up front so a missing input is an error of the run, not of
            // every vehicle.
            b.build(&context.inputs)?;
            localize_with(&context.nominal, snapshots, || Ok(NoCoarse(b.build(&context.inputs)?)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_round_trips_through_its_name() {
        let all = Method::all();
        assert_eq!(all.len(), 16);
        for m in all {
            assert_eq!(Method::from_name(m.name()).unwrap(), m);
            assert_eq!(Method::from_name(&m.name().to_lowercase()).unwrap(), m);
            assert!(!m.entry().description.is_empty());
        }
        assert!(matches!(Method::from_name("NOPE"), Err(Error::InvalidConfig { name: "method", .. })));
    }

    #[test]
    fn table_iii_has_the_papers_twelve_rows_ending_with_cv2x_loca() {
        let t = Method::table_iii();
        assert_eq!(t.len(), 12);
        assert_eq!(t[0].name(), "ML-True");
        assert_eq!(t[11].name(), "CV2X-LOCA");
    }
}
