//! The Cramér–Rao bound of a single fix along the right lane of the paper's Table II
//! road (RSUs every 60 m on both sides, staggered, 1 m from the edges of a 14 m road),
//! from the three nearest RSUs with σ = 2 dB and γ = 2.7 — the physical limit the
//! single-snapshot methods of Table III are measured against.
//!
//! Run with `cargo run -p cv2x-rss-model --example crlb_along_road`.

use cv2x_rss_model::{LogDistance, Position, bounds};

fn main() -> Result<(), cv2x_rss_model::Error> {
    let model = LogDistance::new(-25.0, 2.7, LogDistance::D0_M, 2.0)?;
    // Near side at y = −1 m every 60 m; far side at y = 15 m, shifted by 30 m.
    let rsus: Vec<Position> = (0..8)
        .flat_map(|k| {
            let x = 60.0 * f64::from(k);
            [Position::new(x, -1.0), Position::new(x + 30.0, 15.0)]
        })
        .collect();
    println!("x (m)   along (m)  across (m)  RMSE bound (m)");
    for step in 0..=12 {
        let vehicle = Position::new(150.0 + 5.0 * f64::from(step), 1.75);
        // The three nearest RSUs, as the simulator's default hearing rule.
        let mut near = rsus.clone();
        near.sort_by(|a, b| nalgebra::distance(a, &vehicle).total_cmp(&nalgebra::distance(b, &vehicle)));
        near.truncate(3);
        let b = bounds::crlb_for_rsus(vehicle, &near, &model)?;
        println!(
            "{:6.1}  {:9.2}  {:10.2}  {:14.2}",
            vehicle.x,
            b.along_track_rmse_m(),
            b.across_track_rmse_m(),
            b.rmse_m()
        );
    }
    Ok(())
}
