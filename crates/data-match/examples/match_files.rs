//! The whole-file harness of `docs/performance.md`: matches log files exactly as
//! `cv2x-loca match` does (same library calls, snapshots streamed to `snapshots.csv`)
//! and prints the record count, the wall time and the throughput.
//!
//! ```text
//! cargo run --release -p cv2x-data-match --example match_files -- \
//!     RSUS VEHICLE_LOG [RSU_LOG] [--out snapshots.csv] [--sort-buffer N]
//! ```
//!
//! Peak memory: run the built binary under `/usr/bin/time -v`
//! (`target/release/examples/match_files …`) and read "Maximum resident set size".

use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use cv2x_data_match::{Error, LogKind, MatchConfig, Matcher, RsuTable, SnapshotWriter};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut files = Vec::new();
    let mut out: Option<PathBuf> = None;
    let mut config = MatchConfig::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a path")?)),
            "--sort-buffer" => config.sort_buffer_records = it.next().ok_or("--sort-buffer needs a number")?.parse()?,
            _ => files.push(PathBuf::from(a)),
        }
    }
    let usage = "usage: match_files RSUS VEHICLE_LOG [RSU_LOG] [--out F] [--sort-buffer N]";
    let rsus_path = files.first().ok_or(usage)?;
    let start = Instant::now();
    let rsus = RsuTable::from_path(rsus_path)?;
    let mut m = Matcher::new(&rsus, config)?;
    m.add_path(LogKind::VehicleLog, files.get(1).ok_or(usage)?)?;
    if let Some(r) = files.get(2) {
        m.add_path(LogKind::RsuLog, r)?;
    }
    let read = start.elapsed();
    let done = match &out {
        Some(path) => {
            let name = path.display().to_string();
            let io = |error| Error::Io { path: name.clone(), error };
            let mut w =
                SnapshotWriter::new(BufWriter::with_capacity(1 << 16, std::fs::File::create(path)?)).map_err(io)?;
            let done = m.finish(|s| w.write(&s).map_err(io))?;
            w.into_inner().map_err(io)?;
            done
        }
        None => m.finish(|_| Ok(()))?,
    };
    let total = start.elapsed();
    let r = &done.report;
    #[allow(clippy::cast_precision_loss)]
    let rate = r.records() as f64 / total.as_secs_f64();
    println!(
        "{} records ({} used, {} merged, {} rejected) -> {} snapshots; read+parse {:.2} s, total {:.2} s, {:.2} M records/s",
        r.records(),
        r.used(),
        r.merged(),
        r.rejected(),
        r.snapshots,
        read.as_secs_f64(),
        total.as_secs_f64(),
        rate / 1e6
    );
    Ok(())
}
