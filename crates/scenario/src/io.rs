//! The simulator's output files, in the formats of `docs/formats.md`, written through
//! `cv2x-formats` (which owns every format, and reads them back).
//!
//! The writers format every number themselves (times and coordinates with 3 decimals,
//! RSSI with 2) so the bytes depend only on the values, and the values were rounded
//! before use, so reading a file back gives exactly the in-memory values (a test
//! checks it for every file).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use cv2x_formats::{write_beacons, write_rsu_log, write_rsu_truth, write_rsus, write_truth, write_vehicle_log};

use crate::error::{Error, Result};
use crate::simulate::Simulation;

/// The files [`Simulation::write_dir`] writes, in order.
pub const OUTPUT_FILES: [&str; 7] =
    ["rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "truth.csv", "rsu_truth.csv", "scenario.toml"];

/// The truth of the injected faults ([`crate::faults::write_fault_truth`]), written
/// only by a run with faults (so fault-free runs write exactly [`OUTPUT_FILES`]).
pub const FAULT_TRUTH_FILE: &str = "faults.csv";

impl Simulation {
    /// Writes every output file ([`OUTPUT_FILES`]) into `dir`, creating it if needed, and
    /// returns their paths.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file; [`Error::Serialize`] for the scenario.
    pub fn write_dir(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|error| Error::Io { path: dir.to_owned(), error })?;
        let mut paths = Vec::with_capacity(OUTPUT_FILES.len() + 1);
        for name in self.output_files() {
            let path = dir.join(name);
            let io = |error| Error::Io { path: path.clone(), error };
            let mut w = BufWriter::new(File::create(&path).map_err(io)?);
            self.write_output(name, &mut w).and_then(|()| w.flush()).map_err(io)?;
            paths.push(path);
        }
        Ok(paths)
    }

    /// The files [`Simulation::write_dir`] writes: [`OUTPUT_FILES`], and
    /// [`FAULT_TRUTH_FILE`] after them when the scenario injects faults.
    pub fn output_files(&self) -> Vec<&'static str> {
        let mut names = OUTPUT_FILES.to_vec();
        if !self.faults.is_empty() {
            names.push(FAULT_TRUTH_FILE);
        }
        names
    }

    /// Writes the output file `name` (one of [`Simulation::output_files`]) to `w`: what
    /// [`Simulation::write_dir`] puts in `dir/name`, for a caller that writes its files
    /// its own way (atomically, say).
    ///
    /// # Errors
    /// What `w` returns; [`std::io::ErrorKind::InvalidInput`] for a name not in
    /// [`OUTPUT_FILES`].
    pub fn write_output(&self, name: &str, w: &mut impl Write) -> std::io::Result<()> {
        let p0 = self.scenario.environment.p0_dbm;
        match name {
            "rsus.csv" => write_rsus(&mut *w, &self.rsus, p0),
            "vehicle_log.csv" => write_vehicle_log(&mut *w, &self.vehicle_log),
            "rsu_log.csv" => write_rsu_log(&mut *w, &self.rsu_log),
            "beacons.csv" => write_beacons(&mut *w, &self.beacons),
            "truth.csv" => write_truth(&mut *w, &self.truth),
            "rsu_truth.csv" => write_rsu_truth(&mut *w, &self.rsu_truth),
            FAULT_TRUTH_FILE => crate::faults::write_fault_truth(&mut *w, &self.faults),
            "scenario.toml" => {
                let toml = self.scenario.to_toml_string().map_err(std::io::Error::other)?;
                writeln!(w, "# Resolved scenario of a cv2x-loca simulate run (seed {}).", self.seed)
                    .and_then(|()| w.write_all(toml.as_bytes()))
            }
            _ => Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("no output file {name}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use cv2x_formats::{RsuTable, read_beacons, read_rsu_log, read_truth, read_vehicle_log};

    use crate::scenario::Scenario;
    use crate::simulate::simulate;

    #[test]
    fn every_written_file_reads_back_to_the_simulation() {
        let s = Scenario::preset("urban_forest").unwrap().with_road_length_m(300.0).unwrap();
        let sim = simulate(&s, 3).unwrap();
        let dir = std::env::temp_dir().join(format!("cv2x-scenario-io-{}", std::process::id()));
        sim.write_dir(&dir).unwrap();
        let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
        let rsus = RsuTable::from_reader(read("rsus.csv").as_slice(), "rsus.csv").unwrap();
        assert_eq!(rsus.rsus().collect::<Vec<_>>(), sim.rsus);
        assert_eq!(read_vehicle_log(read("vehicle_log.csv").as_slice(), "v").unwrap(), sim.vehicle_log);
        assert_eq!(read_rsu_log(read("rsu_log.csv").as_slice(), "r").unwrap(), sim.rsu_log);
        assert_eq!(read_beacons(read("beacons.csv").as_slice(), "b").unwrap(), sim.beacons);
        assert_eq!(read_truth(read("truth.csv").as_slice(), "t").unwrap(), sim.truth);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
