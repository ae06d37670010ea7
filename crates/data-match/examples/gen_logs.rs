//! Writes a large synthetic vehicle log and RSU log, for the whole-file throughput and
//! memory measurements in `docs/performance.md`.
//!
//! ```text
//! cargo run --release -p cv2x-data-match --example gen_logs -- DIR RECORDS [VEHICLES] [--shuffle]
//! ```
//!
//! `VEHICLES` (default 200) vehicles drive a 2 km road with RSUs every 30 m, alternating
//! sides; every 0.1 s each hears its three nearest RSUs (5 % packet loss per log), with
//! log-distance RSSI (P0 = −40 dBm, γ = 3, σ = 2 dB) rounded to 2 decimals. The vehicle
//! log and the RSU log together hold `RECORDS` rows, written in time order as a logger
//! would, or in a random order with `--shuffle` (the sort's worst case). RSU clocks are
//! offset by up to ±5 ms. The output is a pure function of the arguments (ChaCha8, seed 1).

use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: gen_logs DIR RECORDS [VEHICLES] [--shuffle]";
    let shuffle = args.iter().any(|a| a == "--shuffle");
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let dir = PathBuf::from(pos.first().ok_or(usage)?);
    let records: u64 = pos.get(1).ok_or(usage)?.parse()?;
    let vehicles: u32 = pos.get(2).map_or(Ok(200), |v| v.parse())?;
    std::fs::create_dir_all(&dir)?;

    let n_rsus = 67u32;
    let rsu_pos = |i: u32| (f64::from(i) * 30.0, if i.is_multiple_of(2) { -1.0 } else { 15.0 });
    let mut rsus = String::from("rsu,x,y\n");
    for i in 0..n_rsus {
        let (x, y) = rsu_pos(i);
        writeln!(rsus, "{i},{x:.3},{y:.3}")?;
    }
    std::fs::write(dir.join("rsus.csv"), rsus)?;

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let offsets: Vec<f64> = (0..n_rsus).map(|_| rng.random_range(-0.005..0.005)).collect();
    let noise = Normal::new(0.0, 2.0)?;
    let mut vlines: Vec<String> = Vec::new();
    let mut rlines: Vec<String> = Vec::new();
    let mut vout = BufWriter::with_capacity(1 << 20, std::fs::File::create(dir.join("vehicle_log.csv"))?);
    let mut rout = BufWriter::with_capacity(1 << 20, std::fs::File::create(dir.join("rsu_log.csv"))?);
    writeln!(vout, "mac,timestamp,rsu,rssi")?;
    writeln!(rout, "rsu,mac,timestamp,rssi")?;
    let mut written = 0u64;
    let mut k = 0u64;
    let mut line = String::new();
    'outer: loop {
        #[allow(clippy::cast_precision_loss)]
        let t = k as f64 * 0.1;
        for v in 0..vehicles {
            // Vehicles start spread along the road at 25 km/h, wrapping around.
            let x = (f64::from(v) * 10.0 + t * 25.0 / 3.6) % 1990.0;
            let y = 3.5 * f64::from(v % 4) + 1.75;
            let mac = format!("02:00:00:00:{:02X}:{:02X}", (v >> 8) & 0xFF, v & 0xFF);
            let near = ((x / 30.0).round() as u32).min(n_rsus - 1);
            let lo = near.saturating_sub(1).min(n_rsus - 3);
            for i in lo..lo + 3 {
                let (rx, ry) = rsu_pos(i);
                let d = (x - rx).hypot(y - ry).max(1.0);
                let mean = -40.0 - 30.0 * d.log10() + noise.sample(&mut rng);
                for rsu_log in [false, true] {
                    if rng.random_bool(0.05) {
                        continue;
                    }
                    let rssi = mean + noise.sample(&mut rng) * 0.25;
                    line.clear();
                    if rsu_log {
                        let tr = ((t + offsets[i as usize]) * 1000.0).round() / 1000.0;
                        write!(line, "{i},{mac},{tr:.3},{rssi:.2}")?;
                    } else {
                        write!(line, "{mac},{t:.3},{i},{rssi:.2}")?;
                    }
                    match (shuffle, rsu_log) {
                        (true, false) => vlines.push(line.clone()),
                        (true, true) => rlines.push(line.clone()),
                        (false, false) => writeln!(vout, "{line}")?,
                        (false, true) => writeln!(rout, "{line}")?,
                    }
                    written += 1;
                    if written >= records {
                        break 'outer;
                    }
                }
            }
        }
        k += 1;
    }
    if shuffle {
        for (lines, out) in [(&mut vlines, &mut vout), (&mut rlines, &mut rout)] {
            // Fisher–Yates with the same generator.
            for i in (1..lines.len()).rev() {
                let j = rng.random_range(0..=i);
                lines.swap(i, j);
            }
            for l in lines.iter() {
                writeln!(out, "{l}")?;
            }
        }
    }
    vout.flush()?;
    rout.flush()?;
    println!("wrote {written} records ({k} instants of {vehicles} vehicles) to {}", dir.display());
    Ok(())
}
