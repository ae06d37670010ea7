//! The large-input harness of `cv2x-loca localize` (docs/performance.md, "Bounded
//! memory"): writes an RSU table and a vehicle log of any length — `VEHICLES` vehicles
//! driving back and forth along the 2 km road of Table II at 25 km/h for `INSTANTS`
//! instants each (Δt = 0.1 s), each instant heard by the three nearest RSUs with 2 dB
//! shadowing — so that the peak memory and the speed of `localize` can be measured on
//! logs far larger than the simulator is meant to hold.
//!
//! ```sh
//! cargo run --release -p cv2x-loca-cli --example long_log -- 1000000 1 /tmp/long1   # 3 M rows
//! /usr/bin/time -v target/release/cv2x-loca localize --rsus /tmp/long1/rsus.csv \
//!     --log /tmp/long1/vehicle_log.csv --gamma 2.7 --out /tmp/long1/track.csv
//! ```
//!
//! The generator itself holds the rows (about 40 bytes each); only `localize` is
//! measured.

use std::io::BufWriter;
use std::path::PathBuf;

use cv2x_formats::{VehicleRecord, write_rsus, write_vehicle_log};
use cv2x_rss_model::{Position, VehicleId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [instants, vehicles, out] = args.as_slice() else {
        anyhow::bail!("usage: long_log INSTANTS VEHICLES OUT_DIR");
    };
    let (instants, vehicles): (u64, u32) = (instants.parse()?, vehicles.parse()?);
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out)?;

    let scenario = cv2x_scenario::Scenario::preset("elevated")?;
    let rsus = scenario.road.rsus();
    let model = scenario.environment.nominal_model()?;
    let length = scenario.road.length_m;
    write_rsus(BufWriter::new(std::fs::File::create(out.join("rsus.csv"))?), &rsus, model.p0_dbm())?;

    let shadowing = Normal::new(0.0, 2.0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let speed = 25.0 / 3.6;
    let mut rows = Vec::with_capacity((instants * u64::from(vehicles) * 3).try_into()?);
    for v in 0..vehicles {
        let vehicle = VehicleId::simulated(v + 1);
        for k in 0..instants {
            let t = 0.1 * k as f64 + 2.0 * f64::from(v);
            // Back and forth along the road, in the right lane.
            let s = (speed * t) % (2.0 * length);
            let position = Position::new(if s < length { s } else { 2.0 * length - s }, 1.75);
            let mut near: Vec<(f64, &cv2x_rss_model::Rsu)> =
                rsus.iter().map(|r| ((r.position - position).norm(), r)).collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (d, r) in near.into_iter().take(3) {
                let rssi_dbm = model.mean_rssi_dbm(d) + shadowing.sample(&mut rng);
                rows.push(VehicleRecord { vehicle, time_s: 1_680_000_000.0 + t, rsu: r.id, rssi_dbm });
            }
        }
    }
    write_vehicle_log(BufWriter::new(std::fs::File::create(out.join("vehicle_log.csv"))?), &rows)?;
    eprintln!("wrote {} rows for {vehicles} vehicle(s) × {instants} instants to {}", rows.len(), out.display());
    Ok(())
}
