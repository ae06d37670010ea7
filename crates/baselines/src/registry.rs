//! The registry: every Table III method by name, with a one-line description, buildable
//! as a boxed [`Tracker`] so a command-line tool or an experiment harness can drive any
//! method the same way.

use std::sync::Arc;

use cv2x_rss_model::{Family, MethodId, PerSnapshot, Tracker};

use crate::calibration::RangeCalibration;
use crate::cf_ls_ukf::{CfLsUkf, CfLsUkfConfig};
use crate::error::{Error, Result};
use crate::grnn_ukf::{GrnnUkf, GrnnUkfConfig};
use crate::lls::Lls;
use crate::ls_ekf::{LsEkf, LsEkfConfig};
use crate::ls_ts::LsTs;
use crate::ml_true::{GroundTruth, MlTrue, MlTrueConfig};
use crate::sdp_lsre::SdpLsre;
use crate::sdp_ml_kf::{SdpMlKf, SdpMlKfConfig};
use crate::wcl::Wcl;
use crate::wcl_ts::WclTs;
use crate::wlls::Wlls;

/// Any method as a tracker with this crate's error type: what [`build`] returns.
pub type BoxedTracker = Box<dyn Tracker<Error = Error> + Send>;

/// The inputs some methods need: the truth for ML-True, calibration pairs for GRNN-UKF
/// and CF-LS-UKF. Shared (`Arc`) so that a harness building one tracker per vehicle does
/// not copy them.
#[derive(Debug, Clone, Default)]
pub struct MethodInputs {
    /// True positions (ML-True only).
    pub truth: Option<Arc<GroundTruth>>,
    /// Calibration pairs from a reference environment (GRNN-UKF, CF-LS-UKF).
    pub calibration: Option<Arc<RangeCalibration>>,
}

/// Builds the comparison method `method` with its default configuration as a boxed
/// tracker; per-snapshot estimators are wrapped in [`PerSnapshot`]. What each method is
/// and needs is [`MethodId::info`] (the one table of methods, in `cv2x-rss-model`).
///
/// # Errors
/// [`Error::NotABaseline`] for CV2X-LOCA, its presets and ablations (built by the facade
/// `cv2x-loca`) and for the coarse stages; [`Error::MissingInput`] when the method needs
/// the truth or calibration pairs and `inputs` lacks them; the method's own construction
/// errors (e.g. [`Error::InvalidCalibration`]).
///
/// # Examples
/// ```
/// use cv2x_baselines::{build, MethodInputs};
/// use cv2x_rss_model::MethodId;
/// let tracker = build(MethodId::LsTs, &MethodInputs::default())?;
/// assert_eq!(tracker.method(), MethodId::LsTs);
/// assert!(build(MethodId::MlTrue, &MethodInputs::default()).is_err()); // needs the truth
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
pub fn build(method: MethodId, inputs: &MethodInputs) -> Result<BoxedTracker> {
    let calibration = || {
        inputs.calibration.as_deref().ok_or(Error::MissingInput { method, input: "calibration pairs (--calibration)" })
    };
    Ok(match method {
        MethodId::MlTrue => {
            let truth = inputs.truth.clone().ok_or(Error::MissingInput { method, input: "the truth (--truth)" })?;
            Box::new(PerSnapshot(MlTrue::new(truth, MlTrueConfig::default())?))
        }
        MethodId::LsTs => Box::new(PerSnapshot(LsTs::default())),
        MethodId::Wcl => Box::new(PerSnapshot(Wcl::default())),
        MethodId::Lls => Box::new(PerSnapshot(Lls::default())),
        MethodId::Wlls => Box::new(PerSnapshot(Wlls::default())),
        MethodId::WclTs => Box::new(PerSnapshot(WclTs::default())),
        MethodId::LsEkf => Box::new(LsEkf::new(LsEkfConfig::default())?),
        MethodId::SdpLsre => Box::new(PerSnapshot(SdpLsre::default())),
        MethodId::GrnnUkf => Box::new(GrnnUkf::new(calibration()?, GrnnUkfConfig::default())?),
        MethodId::CfLsUkf => Box::new(CfLsUkf::new(calibration()?, CfLsUkfConfig::default())?),
        MethodId::SdpMlKf => Box::new(SdpMlKf::new(SdpMlKfConfig::default())?),
        other => return Err(Error::NotABaseline(other)),
    })
}

/// The comparison methods of Table III (every [`Family::Baseline`] id), in the paper's
/// row order.
pub fn baselines() -> impl Iterator<Item = MethodId> {
    MethodId::ALL.into_iter().filter(|m| m.info().family == Family::Baseline)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::Needs;

    #[test]
    fn the_baselines_are_table_iiis_first_eleven_rows_and_each_builds_as_itself() {
        let ids: Vec<MethodId> = baselines().collect();
        assert_eq!(ids, MethodId::TABLE_III[..11]);
        let none = MethodInputs::default();
        for m in baselines().filter(|m| m.info().needs == Needs::Nothing) {
            assert_eq!(build(m, &none).unwrap().method(), m);
        }
    }

    #[test]
    fn pipeline_ids_and_missing_inputs_are_typed_errors() {
        let none = MethodInputs::default();
        for m in [MethodId::Cv2xLoca, MethodId::Sdp, MethodId::GrnnLls] {
            assert!(matches!(build(m, &none), Err(Error::NotABaseline(x)) if x == m));
        }
        for (m, input) in
            [(MethodId::MlTrue, "truth"), (MethodId::GrnnUkf, "calibration"), (MethodId::CfLsUkf, "calibration")]
        {
            assert!(matches!(build(m, &none), Err(Error::MissingInput { input: i, .. }) if i.contains(input)));
        }
    }

    #[test]
    fn boxed_trackers_are_send_and_types_are_send_sync() {
        fn send<T: Send>() {}
        fn send_sync<T: Send + Sync>() {}
        send::<BoxedTracker>();
        send_sync::<crate::Lls>();
        send_sync::<crate::SdpLsre>();
        send_sync::<crate::MlTrue>();
        send_sync::<crate::LsEkf>();
        send_sync::<crate::GrnnUkf>();
        send_sync::<crate::CfLsUkf>();
        send_sync::<MethodInputs>();
        send_sync::<Error>();
    }
}
