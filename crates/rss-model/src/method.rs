//! Method identity: one [`MethodId`] for every localization method of the workspace —
//! the twelve of Table III, CV2X-LOCA's presets and ablations, and the coarse stages the
//! trackers are built on — with the one table of what each is ([`MethodInfo`]).
//!
//! An [`Estimate`](crate::Estimate) carries the id of the method that actually produced
//! it (a fallback names itself), so a track's `method` column says what ran. Names are
//! the paper's; [`MethodId::from_name`] also accepts the paper's spelling variants.

use std::fmt;
use std::str::FromStr;

use crate::error::Error;

/// A localization method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum MethodId {
    /// ML-True, the oracle ML estimator started at the truth.
    MlTrue,
    /// LS-TS, Taylor-series least squares.
    LsTs,
    /// WCL, the weighted centroid.
    Wcl,
    /// LLS, linearised least squares.
    Lls,
    /// WLLS, weighted linearised least squares.
    Wlls,
    /// WCL-TS, Taylor-series least squares started from WCL.
    WclTs,
    /// LS-EKF, an EKF on the raw RSS vector.
    LsEkf,
    /// SDP-LSRE, the SDP relaxation of least-squares relative range error.
    SdpLsre,
    /// GRNN-UKF, GRNN ranges, LLS, then a UKF.
    GrnnUkf,
    /// CF-LS-UKF, curve-fitted path loss, LS, then a UKF.
    CfLsUkf,
    /// SDP-ML-KF, the ℓ2 SDP then a linear Kalman filter.
    SdpMlKf,
    /// CV2X-LOCA with the paper's settings: all four stages.
    Cv2xLoca,
    /// CV2X-LOCA with the project's recommended settings.
    Cv2xLocaTuned,
    /// CV2X-LOCA with the filter tuning of the authors' released MATLAB code.
    Cv2xLocaAuthors,
    /// Ablation: the ℓ∞ SDP of Eq. 14 with the nominal γ, no filter.
    Sdp,
    /// Ablation: the SDP with C-RSU-corrected γ, no filter.
    SdpCrsu,
    /// Ablation: the SDP with the nominal γ, then the UKF.
    SdpUkf,
    /// The coarse stage of CF-LS-UKF: curve-fitted ranges, least squares.
    CfLs,
    /// The coarse stage of GRNN-UKF: GRNN ranges, LLS.
    GrnnLls,
    /// The coarse stage of SDP-ML-KF: the ℓ2 SDP.
    SdpMl,
    /// CV2X-LOCA-RSS: stages 1 and 3 of CV2X-LOCA (matching, C-RSU γ̂ᵢ), the SDP fix as
    /// initialiser and fallback, and a robust iterated EKF on each heard RSU's raw RSS
    /// (Eq. 1) instead of on the fixes (`cv2x-rss-track`).
    Cv2xLocaRss,
    /// CV2X-LOCA-RSS given the road the vehicles drive on (its centre line and width) as
    /// a prior on their lateral position: the same tracker with the information of a map.
    Cv2xLocaRssRoad,
}

/// What a method needs beyond the epochs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    /// Nothing: the epochs (with their path-loss models) suffice.
    Nothing,
    /// The vehicle's true positions: an oracle.
    Truth,
    /// RSS → distance calibration pairs from a reference environment.
    Calibration,
    /// The road's geometry (a centre line and a width): a map, not an oracle.
    Road,
}

/// Where a method's family is built: the comparison methods in `cv2x-baselines`, the
/// pipeline presets and ablations in the facade `cv2x-loca`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// A comparison method of Table III (`cv2x-baselines`).
    Baseline,
    /// CV2X-LOCA, a preset of it, or an ablation (the facade's `Pipeline`).
    Pipeline,
    /// The coarse (per-snapshot) stage of a tracking baseline; not selectable alone.
    CoarseStage,
    /// A tracker on the raw RSS (`cv2x-rss-track`), which the facade's `Localizer`
    /// builds behind the C-RSU stage: not a `Pipeline` preset (it has no
    /// `PipelineConfig`), not a baseline.
    RawRss,
}

/// A method's entry in the one table of methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodInfo {
    /// The method.
    pub id: MethodId,
    /// Its name (Table III's, or the preset's or ablation's): what tracks print.
    pub name: &'static str,
    /// Other accepted spellings (the paper's text uses some).
    pub aliases: &'static [&'static str],
    /// One line saying what it does.
    pub description: &'static str,
    /// The work it comes from (the paper's citation key).
    pub reference: &'static str,
    /// Whether it carries state between epochs rather than fixing each epoch alone.
    pub tracker: bool,
    /// What it needs beyond the epochs.
    pub needs: Needs,
    /// Which crate builds it.
    pub family: Family,
}

impl MethodInfo {
    /// Whether the method is an oracle (it is given the true position).
    pub fn is_oracle(&self) -> bool {
        self.needs == Needs::Truth
    }
}

const fn info(
    id: MethodId,
    name: &'static str,
    description: &'static str,
    reference: &'static str,
    tracker: bool,
    needs: Needs,
    family: Family,
) -> MethodInfo {
    MethodInfo { id, name, aliases: &[], description, reference, tracker, needs, family }
}

use Family::{Baseline, CoarseStage, Pipeline};
use MethodId as M;

/// The table, in the order of the enum's declaration.
const INFO: [MethodInfo; 22] = [
    info(
        M::MlTrue,
        "ML-True",
        "ORACLE (given the true position): Levenberg-Marquardt on the ML cost of Eq. 2, started at the truth",
        "ML estimator of Eq. 2 [gholami2011positioning], started at the truth (paper §IV-A)",
        false,
        Needs::Truth,
        Baseline,
    ),
    info(
        M::LsTs,
        "LS-TS",
        "Taylor-series (Gauss-Newton) least squares on the Eq. 19 ranges, started from LLS",
        "Zhu (Jianyong) et al. 2014, IPIN [jianyong2014rssi]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::Wcl,
        "WCL",
        "weighted centroid of the heard RSUs, weights 1/d (biased toward the RSUs)",
        "Chen et al. 2016, IEEE Access [chen2016vehicle]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::Lls,
        "LLS",
        "linearised least squares: each range circle minus the nearest RSU's",
        "Saeed et al. 2018, iCoMET [saeed2018localization]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::Wlls,
        "WLLS",
        "LLS with rows weighted by the inverse variance of the squared ranges (~1/d^4)",
        "Ma et al. 2019, IEEE Access [ma2019efficient]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::WclTs,
        "WCL-TS",
        "Taylor-series least squares started from the weighted centroid",
        "Magowe et al. 2019, IEEE Sensors Letters [magowe2019closed]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::LsEkf,
        "LS-EKF",
        "EKF with a constant-velocity model observing the raw RSS vector, started from an LS fix",
        "Page & Wickramarathne 2019, ITSC [page2019enhanced]",
        true,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::SdpLsre,
        "SDP-LSRE",
        "SDP relaxation (as an SOCP) of least-squares relative squared-range error",
        "Wang et al. 2018, IEEE TVT [wang2018cooperative]",
        false,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::GrnnUkf,
        "GRNN-UKF",
        "GRNN (kernel regression) ranges learned from calibration pairs, LLS, then UKF",
        "Jondhale & Deshpande 2018, IEEE Sensors J. [jondhale2018kalman]",
        true,
        Needs::Calibration,
        Baseline,
    ),
    MethodInfo {
        aliases: &["CF-UKF"],
        ..info(
            M::CfLsUkf,
            "CF-LS-UKF",
            "one curve-fitted (P0, gamma) from calibration pairs, LS, then UKF",
            "Huang et al. 2020, Sensors [huang2020multi]",
            true,
            Needs::Calibration,
            Baseline,
        )
    },
    info(
        M::SdpMlKf,
        "SDP-ML-KF",
        "the l2 SDP of Sec. III-C with the nominal gamma, then a linear Kalman filter",
        "Zhang et al. 2021, Sensors [zhang2021localization]",
        true,
        Needs::Nothing,
        Baseline,
    ),
    info(
        M::Cv2xLoca,
        "CV2X-LOCA",
        "the four stages: C-RSU-corrected gamma, the l-inf SDP of Eq. 14, UKF with the CVLC model",
        "Huang, Chen et al., CV2X-LOCA (arXiv 2304.00676), §III",
        true,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::Cv2xLocaTuned,
        "CV2X-LOCA-tuned",
        "CV2X-LOCA with least-squares C-RSU and the UKF's process noise from lane-change physics",
        "this project (docs/pipeline.md)",
        true,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::Cv2xLocaAuthors,
        "CV2X-LOCA-authors",
        "CV2X-LOCA with the filter tuning of the authors' released code (l2 SDP, linear KF on the fixes)",
        "the authors' public repository, Algorithm/SDP_A_UKF/main.m",
        true,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::Sdp,
        "SDP",
        "ablation: the l-inf SDP of Eq. 14 with the nominal gamma, no filter",
        "CV2X-LOCA §III-C",
        false,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::SdpCrsu,
        "SDP+C-RSU",
        "ablation: the SDP with C-RSU-corrected gamma, no filter",
        "CV2X-LOCA §III-C, §III-D",
        false,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::SdpUkf,
        "SDP+UKF",
        "ablation: the SDP with the nominal gamma, then the UKF",
        "CV2X-LOCA §III-C, §III-E",
        true,
        Needs::Nothing,
        Pipeline,
    ),
    info(
        M::CfLs,
        "CF-LS",
        "coarse stage of CF-LS-UKF: curve-fitted ranges, least squares",
        "Huang et al. 2020, Sensors [huang2020multi]",
        false,
        Needs::Calibration,
        CoarseStage,
    ),
    info(
        M::GrnnLls,
        "GRNN-LLS",
        "coarse stage of GRNN-UKF: GRNN ranges, LLS",
        "Jondhale & Deshpande 2018, IEEE Sensors J. [jondhale2018kalman]",
        false,
        Needs::Calibration,
        CoarseStage,
    ),
    info(
        M::SdpMl,
        "SDP-ML",
        "coarse stage of SDP-ML-KF: the l2 SDP with the nominal gamma",
        "Zhang et al. 2021, Sensors [zhang2021localization]",
        false,
        Needs::Nothing,
        CoarseStage,
    ),
    info(
        M::Cv2xLocaRss,
        "CV2X-LOCA-RSS",
        "C-RSU-corrected gamma, a robust iterated EKF on the raw RSS with a joint power offset, the l-inf SDP fix as initialiser and fallback",
        "this project (issue 14, docs/tracker.md)",
        true,
        Needs::Nothing,
        Family::RawRss,
    ),
    info(
        M::Cv2xLocaRssRoad,
        "CV2X-LOCA-RSS-road",
        "CV2X-LOCA-RSS with the road's centre line and width as a prior on the lateral position",
        "this project (issue 14, docs/tracker.md)",
        true,
        Needs::Road,
        Family::RawRss,
    ),
];

impl MethodId {
    /// Every method, in the order of the enum (Table III's rows first).
    pub const ALL: [MethodId; 22] = [
        M::MlTrue,
        M::LsTs,
        M::Wcl,
        M::Lls,
        M::Wlls,
        M::WclTs,
        M::LsEkf,
        M::SdpLsre,
        M::GrnnUkf,
        M::CfLsUkf,
        M::SdpMlKf,
        M::Cv2xLoca,
        M::Cv2xLocaTuned,
        M::Cv2xLocaAuthors,
        M::Sdp,
        M::SdpCrsu,
        M::SdpUkf,
        M::CfLs,
        M::GrnnLls,
        M::SdpMl,
        M::Cv2xLocaRss,
        M::Cv2xLocaRssRoad,
    ];

    /// The twelve rows of Table III, in the paper's order (CV2X-LOCA last): the first
    /// twelve of [`MethodId::ALL`].
    pub const TABLE_III: [MethodId; 12] = {
        let mut rows = [MethodId::MlTrue; 12];
        let mut i = 0;
        while i < rows.len() {
            rows[i] = MethodId::ALL[i];
            i += 1;
        }
        rows
    };

    /// The entry of this method.
    pub const fn info(self) -> &'static MethodInfo {
        &INFO[self as usize]
    }

    /// The name tracks and tables print.
    pub const fn name(self) -> &'static str {
        self.info().name
    }

    /// The methods a user can select (every family but the coarse stages), in order.
    pub fn selectable() -> impl Iterator<Item = MethodId> {
        MethodId::ALL.into_iter().filter(|m| m.info().family != Family::CoarseStage)
    }

    /// The method called `name` or one of its aliases, case-insensitive.
    ///
    /// # Errors
    /// [`Error::UnknownMethod`] listing the selectable names.
    pub fn from_name(name: &str) -> Result<MethodId, Error> {
        let wanted = name.trim();
        MethodId::ALL
            .into_iter()
            .find(|m| {
                let i = m.info();
                i.name.eq_ignore_ascii_case(wanted) || i.aliases.iter().any(|a| a.eq_ignore_ascii_case(wanted))
            })
            .ok_or_else(|| Error::UnknownMethod {
                name: name.to_owned(),
                known: MethodId::selectable().map(MethodId::name).collect::<Vec<_>>().join(", "),
            })
    }
}

impl fmt::Display for MethodId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MethodId {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        MethodId::from_name(s)
    }
}

impl serde::Serialize for MethodId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for MethodId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        MethodId::from_name(&s).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_the_order_of_the_enum_and_names_round_trip() {
        assert_eq!(INFO.len(), MethodId::ALL.len());
        for (i, m) in MethodId::ALL.into_iter().enumerate() {
            assert_eq!(m as usize, i);
            assert_eq!(m.info().id, m);
            assert_eq!(MethodId::from_name(m.name()).unwrap(), m);
            assert_eq!(m.name().to_lowercase().parse::<MethodId>().unwrap(), m);
            assert!(!m.info().description.is_empty());
        }
        let names: Vec<&str> = MethodId::ALL.iter().map(|m| m.name()).collect();
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "duplicate names in {names:?}");
    }

    #[test]
    fn table_iii_has_the_papers_twelve_rows_ending_with_cv2x_loca() {
        let names: Vec<&str> = MethodId::TABLE_III.iter().map(|m| m.name()).collect();
        assert_eq!(
            names,
            [
                "ML-True",
                "LS-TS",
                "WCL",
                "LLS",
                "WLLS",
                "WCL-TS",
                "LS-EKF",
                "SDP-LSRE",
                "GRNN-UKF",
                "CF-LS-UKF",
                "SDP-ML-KF",
                "CV2X-LOCA"
            ]
        );
    }

    #[test]
    fn only_ml_true_is_an_oracle_and_says_so() {
        for m in MethodId::ALL {
            assert_eq!(m.info().is_oracle(), m == MethodId::MlTrue);
        }
        assert!(MethodId::MlTrue.info().description.starts_with("ORACLE"));
    }

    #[test]
    fn aliases_and_unknown_names() {
        assert_eq!(MethodId::from_name(" cf-ukf ").unwrap(), MethodId::CfLsUkf);
        match MethodId::from_name("NOPE") {
            Err(Error::UnknownMethod { known, .. }) => {
                assert!(known.contains("SDP-LSRE") && known.contains("CV2X-LOCA-tuned"));
                assert!(!known.contains("GRNN-LLS"), "coarse stages are not offered: {known}");
            }
            other => panic!("unexpected {other:?}"),
        }
        let json = serde_json::to_string(&MethodId::SdpCrsu).unwrap();
        assert_eq!(json, "\"SDP+C-RSU\"");
        assert_eq!(serde_json::from_str::<MethodId>(&json).unwrap(), MethodId::SdpCrsu);
    }
}
