//! The input files every log-reading subcommand (`match`, `localize`) takes, in one
//! place: the RSU table and the three kinds of log (formats in `docs/formats.md`).

use std::path::{Path, PathBuf};

/// The RSU table and the logs.
#[derive(Debug, clap::Args)]
pub struct LogInputs {
    /// The RSU table (`rsu`, `x`,`y` or `lat`,`lon`, optional `p0_dbm`, `gamma`).
    #[arg(long, value_name = "CSV")]
    pub rsus: PathBuf,
    /// A vehicle log G_j (`mac`, `timestamp`, `rsu`, `rssi`); repeat for several files.
    /// Optional when `--rsu-log` is given: either side alone, or both.
    #[arg(long, value_name = "CSV", required_unless_present = "rsu_log")]
    pub log: Vec<PathBuf>,
    /// An RSU log G_i (`rsu`, `mac`, `timestamp`, `rssi`); repeat for several files.
    #[arg(long, value_name = "CSV")]
    pub rsu_log: Vec<PathBuf>,
    /// An RSU-to-RSU beacon log (`receiver`, `sender`, `timestamp`, `rssi`); repeat for
    /// several files. `match` checks and reports it; `localize` uses it for the C-RSU
    /// correction (without it every RSU keeps the nominal γ, flagged `nominal_gamma`).
    #[arg(long, value_name = "CSV")]
    pub beacons: Vec<PathBuf>,
    /// The unit of the logs' numeric timestamps (ISO-8601 times are absolute). A log
    /// in Unix milliseconds read as seconds is refused with a hint.
    #[arg(long, value_name = "UNIT", value_enum, default_value_t = TimeUnitArg::S)]
    pub time_unit: TimeUnitArg,
}

impl LogInputs {
    /// Every file, with the flag that names it (for the check that no output is one).
    pub fn files(&self) -> Vec<(&'static str, &Path)> {
        let mut v: Vec<(&'static str, &Path)> = vec![("--rsus", self.rsus.as_path())];
        v.extend(self.log.iter().map(|p| ("--log", p.as_path())));
        v.extend(self.rsu_log.iter().map(|p| ("--rsu-log", p.as_path())));
        v.extend(self.beacons.iter().map(|p| ("--beacons", p.as_path())));
        v
    }

    /// The files as `data-match` takes them.
    pub fn to_inputs(&self) -> cv2x_data_match::Inputs {
        cv2x_data_match::Inputs {
            rsus: self.rsus.clone(),
            vehicle_logs: self.log.clone(),
            rsu_logs: self.rsu_log.clone(),
            beacon_logs: self.beacons.clone(),
        }
    }
}

/// The `--time-unit` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TimeUnitArg {
    /// Seconds.
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
}

impl From<TimeUnitArg> for cv2x_formats::TimeUnit {
    fn from(u: TimeUnitArg) -> Self {
        match u {
            TimeUnitArg::S => cv2x_formats::TimeUnit::Seconds,
            TimeUnitArg::Ms => cv2x_formats::TimeUnit::Milliseconds,
            TimeUnitArg::Us => cv2x_formats::TimeUnit::Microseconds,
            TimeUnitArg::Ns => cv2x_formats::TimeUnit::Nanoseconds,
        }
    }
}

/// Reads the RSU table and says on stderr which of its columns are ignored (as the
/// matching report does for the logs), so an extra column is never silently dropped.
///
/// # Errors
/// As `RsuTable::from_path` (the file and line named).
pub fn read_rsu_table(path: &Path) -> anyhow::Result<cv2x_formats::RsuTable> {
    let table = cv2x_formats::RsuTable::from_path(path)?;
    if !table.ignored_columns().is_empty() {
        eprintln!("{}: ignored columns: {}", path.display(), table.ignored_columns().join(", "));
    }
    Ok(table)
}
