//! The settings of CV2X-LOCA's stages after matching ([`PipelineConfig`]), its named
//! presets ([`Preset`]), and what replaces a failed coarse fix ([`Fallback`]).
//!
//! A configuration knows which method it is ([`PipelineConfig::method`]): a preset with
//! all four stages is that preset's method (`CV2X-LOCA`, `CV2X-LOCA-tuned`); with a stage
//! switched off it is the ablation that runs (`SDP`, `SDP+C-RSU`, `SDP+UKF`), so a track's
//! `method` column says what actually ran.

use cv2x_crsu_correct::{CalibrationConfig, FitMethod};
use cv2x_rss_model::MethodId;
use cv2x_sdp_coarse::{Penalty, SdpConfig};
use cv2x_ukf_track::{AuthorsProcessNoise, TrackerConfig};

/// What to do when the coarse fix of an epoch fails (the SDP solver does not reach
/// `Solved` or `AlmostSolved`, or the readings are unusable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// No replacement fix: the filter predicts through the epoch (flag `predict_only`),
    /// as for an epoch with fewer than three RSUs. Without the filter the epoch gets no
    /// position and is reported as skipped. The default with the filter on.
    #[default]
    PredictOnly,
    /// The weighted centroid of the RSUs heard (WCL, always defined for three or more
    /// readings), flagged `fallback` and named `WCL` in the `method` column. The default
    /// without the filter, so that every locatable epoch gets a position.
    WeightedCentroid,
}

/// The named starting points of a configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper's settings ([`PipelineConfig::paper`]).
    #[default]
    Paper,
    /// The project's recommended settings ([`PipelineConfig::tuned`]).
    Tuned,
    /// The filter tuning of the authors' released code ([`PipelineConfig::authors`]).
    Authors,
}

impl Preset {
    /// The method this preset is with all four stages on.
    pub fn method(self) -> MethodId {
        match self {
            Preset::Paper => MethodId::Cv2xLoca,
            Preset::Tuned => MethodId::Cv2xLocaTuned,
            Preset::Authors => MethodId::Cv2xLocaAuthors,
        }
    }

    /// The preset's settings.
    pub fn config(self) -> PipelineConfig {
        match self {
            Preset::Paper => PipelineConfig::paper(),
            Preset::Tuned => PipelineConfig::tuned(),
            Preset::Authors => PipelineConfig::authors(),
        }
    }
}

/// The settings of every stage after matching.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineConfig {
    /// The preset these settings started from: names the method when all stages run.
    pub preset: Preset,
    /// Stage 3: the C-RSU calibration, or `None` to use the nominal γ everywhere.
    pub correction: Option<CalibrationConfig>,
    /// Stage 2: the coarse SDP estimator.
    pub coarse: SdpConfig,
    /// Stage 4: the trajectory filter, or `None` to output the coarse fixes.
    pub tracking: Option<TrackerConfig>,
    /// What replaces a failed coarse fix.
    pub fallback: Fallback,
}

impl PipelineConfig {
    /// The paper's settings: C-RSU correction by Eq. 20–21 (per-anchor ratio, averaged),
    /// the ℓ∞ SDP of Eq. 14, and the UKF with the `paper` reading of Eq. 28
    /// ([`TrackerConfig::paper`]).
    pub fn paper() -> Self {
        PipelineConfig {
            preset: Preset::Paper,
            correction: Some(CalibrationConfig { method: FitMethod::PaperAverage, ..Default::default() }),
            coarse: SdpConfig::default(),
            tracking: Some(TrackerConfig::paper()),
            fallback: Fallback::PredictOnly,
        }
    }

    /// The project's recommended settings: least-squares C-RSU correction (the
    /// maximum-likelihood γ̂ᵢ, see `cv2x-crsu-correct`), the ℓ∞ SDP, and the UKF with
    /// process noise from the physics of lane changes ([`TrackerConfig::cvlc`]).
    pub fn tuned() -> Self {
        PipelineConfig {
            preset: Preset::Tuned,
            correction: Some(CalibrationConfig::default()),
            coarse: SdpConfig::default(),
            tracking: Some(TrackerConfig::cvlc()),
            fallback: Fallback::PredictOnly,
        }
    }

    /// The settings of the authors' released MATLAB code (`Algorithm/SDP_A_UKF/main.m`
    /// of their public repository), for `CV2X-LOCA-authors`: the C-RSU correction of the
    /// paper (Eq. 20–21), the SDP minimising the ℓ2 norm of the μᵢ, and their filter
    /// ([`TrackerConfig::authors`]: a linear observation of the 2-D fix, `R = 100·I`,
    /// `Q = 0.01·diag(2, 2.5, 2, 2.5)` held per step). Nothing is tuned here.
    pub fn authors() -> Self {
        PipelineConfig::authors_with(AuthorsProcessNoise::default())
    }

    /// [`PipelineConfig::authors`] with another way of carrying their per-step `Q`
    /// (given for T = 1 s) to the data's Δt.
    pub fn authors_with(carry: AuthorsProcessNoise) -> Self {
        PipelineConfig {
            preset: Preset::Authors,
            correction: Some(CalibrationConfig { method: FitMethod::PaperAverage, ..Default::default() }),
            coarse: SdpConfig::with_penalty(Penalty::L2),
            tracking: Some(TrackerConfig::authors_with(carry)),
            fallback: Fallback::PredictOnly,
        }
    }

    /// The settings of a pipeline method: its preset, with the stages of an ablation
    /// switched off (the ablations are the paper preset's), or `None` for a method that
    /// is not a pipeline (a baseline, a coarse stage).
    pub fn of(method: MethodId) -> Option<Self> {
        Some(match method {
            MethodId::Cv2xLoca => PipelineConfig::paper(),
            MethodId::Cv2xLocaTuned => PipelineConfig::tuned(),
            MethodId::Cv2xLocaAuthors => PipelineConfig::authors(),
            MethodId::Sdp => PipelineConfig::paper().with_stages(false, false),
            MethodId::SdpCrsu => PipelineConfig::paper().with_stages(true, false),
            MethodId::SdpUkf => PipelineConfig::paper().with_stages(false, true),
            _ => return None,
        })
    }

    /// These settings with stage 3 (`correction`) and stage 4 (`tracking`) switched on
    /// or off. A stage switched off is dropped; one switched on keeps its settings, or
    /// gets those of [`PipelineConfig::tuned`] if it had none. Without the filter the
    /// fallback becomes [`Fallback::WeightedCentroid`].
    pub fn with_stages(mut self, correction: bool, tracking: bool) -> Self {
        let tuned = PipelineConfig::tuned();
        self.correction = if correction { self.correction.or(tuned.correction) } else { None };
        self.tracking = if tracking { self.tracking.or(tuned.tracking) } else { None };
        if self.tracking.is_none() {
            self.fallback = Fallback::WeightedCentroid;
        }
        self
    }

    /// The method these settings run: the preset's with every stage on, else the
    /// ablation of the stages that are on.
    pub fn method(&self) -> MethodId {
        match (self.correction.is_some(), self.tracking.is_some()) {
            (true, true) => self.preset.method(),
            (false, false) => MethodId::Sdp,
            (true, false) => MethodId::SdpCrsu,
            (false, true) => MethodId::SdpUkf,
        }
    }
}

impl Default for PipelineConfig {
    /// [`PipelineConfig::paper`].
    fn default() -> Self {
        PipelineConfig::paper()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pipeline_method_has_settings_that_name_it() {
        for m in MethodId::ALL {
            match PipelineConfig::of(m) {
                Some(c) => assert_eq!(c.method(), m),
                None => assert_ne!(m.info().family, cv2x_rss_model::Family::Pipeline, "{m} has no settings"),
            }
        }
    }

    #[test]
    fn stages_switch_what_they_name_and_a_filterless_pipeline_falls_back_to_wcl() {
        let sdp = PipelineConfig::paper().with_stages(false, false);
        assert!(sdp.correction.is_none() && sdp.tracking.is_none());
        assert_eq!(sdp.fallback, Fallback::WeightedCentroid);
        let full = PipelineConfig::paper().with_stages(true, true);
        assert_eq!(full, PipelineConfig::paper());
        // A tuned configuration without its filter is the C-RSU ablation, not CV2X-LOCA.
        assert_eq!(PipelineConfig::tuned().with_stages(true, false).method(), MethodId::SdpCrsu);
        assert_eq!(PipelineConfig::tuned().method(), MethodId::Cv2xLocaTuned);
    }
}
