//! The registry: every Table III method by name, with a one-line description, buildable
//! as a boxed [`Tracker`] so a command-line tool or an experiment harness can drive any
//! method the same way.

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use cv2x_rss_model::{PerSnapshot, Tracker};

use crate::calibration::Calibration;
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

/// The comparison methods of Table III (CV2X-LOCA itself lives in the facade crate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// ML-True (an oracle: needs the truth).
    MlTrue,
    /// LS-TS.
    LsTs,
    /// WCL.
    Wcl,
    /// LLS.
    Lls,
    /// WLLS.
    Wlls,
    /// WCL-TS.
    WclTs,
    /// LS-EKF (a tracker).
    LsEkf,
    /// SDP-LSRE.
    SdpLsre,
    /// GRNN-UKF (a tracker; needs calibration pairs).
    GrnnUkf,
    /// CF-LS-UKF (a tracker; needs calibration pairs).
    CfLsUkf,
    /// SDP-ML-KF (a tracker).
    SdpMlKf,
}

/// What a method needs beyond the epochs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    /// Nothing: the epochs (with their path-loss models) suffice.
    Nothing,
    /// The vehicle's true positions ([`MethodInputs::truth`]): an oracle.
    Truth,
    /// RSS → distance calibration pairs ([`MethodInputs::calibration`]).
    Calibration,
}

/// A method's entry in the registry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodInfo {
    /// The method.
    pub method: Method,
    /// Its Table III name (`"LS-TS"`, …), the name [`build`] accepts.
    pub name: &'static str,
    /// One line saying what it does.
    pub description: &'static str,
    /// The paper's citation key and the work it cites.
    pub reference: &'static str,
    /// Whether it carries state between epochs (a [`Tracker`] of its own) rather than
    /// fixing each epoch alone.
    pub tracker: bool,
    /// What it needs beyond the epochs.
    pub needs: Needs,
}

impl MethodInfo {
    /// Whether the method is an oracle (it is given the true position).
    pub fn is_oracle(&self) -> bool {
        self.needs == Needs::Truth
    }
}

/// The inputs some methods need: the truth for ML-True, calibration pairs for GRNN-UKF
/// and CF-LS-UKF. Shared (`Arc`) so that a harness building one tracker per vehicle does
/// not copy them.
#[derive(Debug, Clone, Default)]
pub struct MethodInputs {
    /// True positions (ML-True only).
    pub truth: Option<Arc<GroundTruth>>,
    /// Calibration pairs from a reference environment (GRNN-UKF, CF-LS-UKF).
    pub calibration: Option<Arc<Calibration>>,
}

const INFO: [MethodInfo; 11] = [
    MethodInfo {
        method: Method::MlTrue,
        name: MlTrue::NAME,
        description: "ORACLE (given the true position): Levenberg-Marquardt on the ML cost of Eq. 2, started at the truth",
        reference: "ML estimator of Eq. 2 [gholami2011positioning], started at the truth (paper §IV-A)",
        tracker: false,
        needs: Needs::Truth,
    },
    MethodInfo {
        method: Method::LsTs,
        name: LsTs::NAME,
        description: "Taylor-series (Gauss-Newton) least squares on the Eq. 19 ranges, started from LLS",
        reference: "Zhu (Jianyong) et al. 2014, IPIN [jianyong2014rssi]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::Wcl,
        name: Wcl::NAME,
        description: "weighted centroid of the heard RSUs, weights 1/d (biased toward the RSUs)",
        reference: "Chen et al. 2016, IEEE Access [chen2016vehicle]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::Lls,
        name: Lls::NAME,
        description: "linearised least squares: each range circle minus the nearest RSU's",
        reference: "Saeed et al. 2018, iCoMET [saeed2018localization]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::Wlls,
        name: Wlls::NAME,
        description: "LLS with rows weighted by the inverse variance of the squared ranges (~1/d^4)",
        reference: "Ma et al. 2019, IEEE Access [ma2019efficient]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::WclTs,
        name: WclTs::NAME,
        description: "Taylor-series least squares started from the weighted centroid",
        reference: "Magowe et al. 2019, IEEE Sensors Letters [magowe2019closed]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::LsEkf,
        name: LsEkf::NAME,
        description: "EKF with a constant-velocity model observing the raw RSS vector, started from an LS fix",
        reference: "Page & Wickramarathne 2019, ITSC [page2019enhanced]",
        tracker: true,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::SdpLsre,
        name: SdpLsre::NAME,
        description: "SDP relaxation (as an SOCP) of least-squares relative squared-range error",
        reference: "Wang et al. 2018, IEEE TVT [wang2018cooperative]",
        tracker: false,
        needs: Needs::Nothing,
    },
    MethodInfo {
        method: Method::GrnnUkf,
        name: GrnnUkf::NAME,
        description: "GRNN (kernel regression) ranges learned from calibration pairs, LLS, then UKF",
        reference: "Jondhale & Deshpande 2018, IEEE Sensors J. [jondhale2018kalman]",
        tracker: true,
        needs: Needs::Calibration,
    },
    MethodInfo {
        method: Method::CfLsUkf,
        name: CfLsUkf::NAME,
        description: "one curve-fitted (P0, gamma) from calibration pairs, LS, then UKF",
        reference: "Huang et al. 2020, Sensors [huang2020multi]",
        tracker: true,
        needs: Needs::Calibration,
    },
    MethodInfo {
        method: Method::SdpMlKf,
        name: SdpMlKf::NAME,
        description: "the l2 SDP of Sec. III-C with the nominal gamma, then a linear Kalman filter",
        reference: "Zhang et al. 2021, Sensors [zhang2021localization]",
        tracker: true,
        needs: Needs::Nothing,
    },
];

impl Method {
    /// Every method, in the row order of Table III.
    pub const ALL: [Method; 11] = [
        Method::MlTrue,
        Method::LsTs,
        Method::Wcl,
        Method::Lls,
        Method::Wlls,
        Method::WclTs,
        Method::LsEkf,
        Method::SdpLsre,
        Method::GrnnUkf,
        Method::CfLsUkf,
        Method::SdpMlKf,
    ];

    /// The registry entry.
    pub fn info(self) -> &'static MethodInfo {
        // INFO is in the order of ALL and of the enum's declaration.
        &INFO[self as usize]
    }

    /// The Table III name.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The method with this Table III name; case-insensitive (`"ls-ts"` works) but
    /// otherwise exact.
    ///
    /// # Errors
    /// [`Error::UnknownMethod`], listing the known names.
    pub fn from_name(name: &str) -> Result<Method> {
        let wanted = name.trim();
        INFO.iter().find(|i| i.name.eq_ignore_ascii_case(wanted)).map(|i| i.method).ok_or_else(|| {
            Error::UnknownMethod {
                name: name.to_owned(),
                known: INFO.iter().map(|i| i.name).collect::<Vec<_>>().join(", "),
            }
        })
    }

    /// Builds the method with its default configuration as a boxed tracker; per-snapshot
    /// estimators are wrapped in [`PerSnapshot`].
    ///
    /// # Errors
    /// [`Error::MissingInput`] when the method needs the truth or calibration pairs and
    /// `inputs` lacks them; the method's own construction errors (e.g.
    /// [`Error::InvalidCalibration`]).
    pub fn build(self, inputs: &MethodInputs) -> Result<BoxedTracker> {
        let calibration = || {
            inputs.calibration.as_deref().ok_or(Error::MissingInput { method: self.name(), input: "calibration pairs" })
        };
        Ok(match self {
            Method::MlTrue => {
                let truth = inputs.truth.clone().ok_or(Error::MissingInput { method: self.name(), input: "truth" })?;
                Box::new(PerSnapshot(MlTrue::new(truth, MlTrueConfig::default())?))
            }
            Method::LsTs => Box::new(PerSnapshot(LsTs::default())),
            Method::Wcl => Box::new(PerSnapshot(Wcl::default())),
            Method::Lls => Box::new(PerSnapshot(Lls::default())),
            Method::Wlls => Box::new(PerSnapshot(Wlls::default())),
            Method::WclTs => Box::new(PerSnapshot(WclTs::default())),
            Method::LsEkf => Box::new(LsEkf::new(LsEkfConfig::default())?),
            Method::SdpLsre => Box::new(PerSnapshot(SdpLsre::default())),
            Method::GrnnUkf => Box::new(GrnnUkf::new(calibration()?, GrnnUkfConfig::default())?),
            Method::CfLsUkf => Box::new(CfLsUkf::new(calibration()?, CfLsUkfConfig::default())?),
            Method::SdpMlKf => Box::new(SdpMlKf::new(SdpMlKfConfig::default())?),
        })
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Method::from_name(s)
    }
}

/// Every method's registry entry, in Table III order (what `cv2x-loca methods` prints).
pub fn methods() -> &'static [MethodInfo] {
    &INFO
}

/// Builds the method called `name` (its Table III name, case-insensitive) with its
/// default configuration; see [`Method::build`].
///
/// # Errors
/// [`Error::UnknownMethod`], and those of [`Method::build`].
///
/// # Examples
/// ```
/// use cv2x_baselines::{build, methods, MethodInputs};
/// let mut tracker = build("LS-TS", &MethodInputs::default())?;
/// assert_eq!(tracker.name(), "LS-TS");
/// assert_eq!(methods().len(), 11);
/// assert!(build("ML-True", &MethodInputs::default()).is_err()); // needs the truth
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
pub fn build(name: &str, inputs: &MethodInputs) -> Result<BoxedTracker> {
    Method::from_name(name)?.build(inputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_exactly_those_of_table_iii_in_order() {
        let names: Vec<&str> = methods().iter().map(|m| m.name).collect();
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
                "SDP-ML-KF"
            ]
        );
        for m in Method::ALL {
            assert_eq!(m.info().method, m);
            assert_eq!(Method::from_name(m.name()).unwrap(), m);
            assert_eq!(m.name().to_lowercase().parse::<Method>().unwrap(), m);
        }
    }

    #[test]
    fn only_ml_true_is_an_oracle_and_says_so() {
        for i in methods() {
            assert_eq!(i.is_oracle(), i.method == Method::MlTrue);
            if i.is_oracle() {
                assert!(i.description.starts_with("ORACLE"));
            }
        }
    }

    #[test]
    fn unknown_names_and_missing_inputs_are_typed_errors() {
        match Method::from_name("SDP") {
            Err(Error::UnknownMethod { known, .. }) => assert!(known.contains("SDP-LSRE")),
            other => panic!("unexpected {other:?}"),
        }
        let none = MethodInputs::default();
        for (m, input) in
            [(Method::MlTrue, "truth"), (Method::GrnnUkf, "calibration pairs"), (Method::CfLsUkf, "calibration pairs")]
        {
            assert!(matches!(m.build(&none), Err(Error::MissingInput { input: i, .. }) if i == input));
        }
        for m in Method::ALL.into_iter().filter(|m| m.info().needs == Needs::Nothing) {
            assert_eq!(m.build(&none).unwrap().name(), m.name());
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
