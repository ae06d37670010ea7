//! `evaluate --plot`: a picture of a run as an SVG. The upper panel is the map: the RSUs,
//! each vehicle's true path and its estimates (metres, equal scale on both axes, so that a
//! lateral error looks as large as it is). The lower panel is the error over time, one
//! series per vehicle, with the RMSE as a line.
//!
//! The SVG is rendered into memory with plotters' pure-Rust SVG backend (no system
//! library) and written through [`Output`], so a plot is committed atomically and never
//! replaces an input.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use cv2x_formats::TrackPositions;
use cv2x_metrics::PairedError;
use cv2x_rss_model::{Position, Rsu, TruthPoint, VehicleId};
use plotters::prelude::*;

use crate::output::Output;

/// Pixel size of the picture.
const SIZE: (u32, u32) = (1000, 900);
/// Vehicles drawn with their own colour; the others share the last one.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(127, 127, 127),
];

/// Draws the run into `path` (see the module docs).
///
/// # Errors
/// The output cannot be created or written, or plotters fails to render.
pub fn draw_run(
    path: &Path,
    rsus: &[Rsu],
    truth: &[TruthPoint],
    track: &TrackPositions,
    pairs: &[PairedError],
) -> anyhow::Result<()> {
    let mut svg = String::new();
    render(&mut svg, rsus, truth, track, pairs).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut out = Output::create(path)?;
    out.write_all(svg.as_bytes())?;
    out.commit()
}

/// The map's bounds: every RSU, truth and estimate, with a 5 % margin, widened so that a
/// metre has the same length on both axes of the panel (`aspect` = width / height).
fn map_bounds(points: impl Iterator<Item = Position>, aspect: f64) -> Option<((f64, f64), (f64, f64))> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in points.filter(|p| p.x.is_finite() && p.y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y));
    }
    if !x0.is_finite() {
        return None;
    }
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (mut w, mut h) = ((x1 - x0).max(1.0) * 1.05, (y1 - y0).max(1.0) * 1.05);
    if w / h > aspect {
        h = w / aspect;
    } else {
        w = h * aspect;
    }
    Some(((cx - w / 2.0, cx + w / 2.0), (cy - h / 2.0, cy + h / 2.0)))
}

/// One colour per vehicle, in id order.
fn colours(truth: &[TruthPoint], track: &TrackPositions) -> BTreeMap<VehicleId, RGBColor> {
    let ids: std::collections::BTreeSet<VehicleId> =
        truth.iter().map(|t| t.vehicle).chain(track.points.iter().map(|p| p.0)).collect();
    ids.into_iter().enumerate().map(|(i, v)| (v, PALETTE[i.min(PALETTE.len() - 1)])).collect()
}

fn render(
    svg: &mut String,
    rsus: &[Rsu],
    truth: &[TruthPoint],
    track: &TrackPositions,
    pairs: &[PairedError],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (map, errors) = root.split_vertically(SIZE.1 * 3 / 5);
    let colour = colours(truth, track);
    let rsu_positions: Vec<Position> = rsus.iter().map(|r| r.position).collect();
    let all =
        rsu_positions.iter().copied().chain(truth.iter().map(|t| t.position)).chain(track.points.iter().map(|p| p.2));
    // The plotting area of the map panel, less the label areas.
    let aspect = f64::from(SIZE.0 - 90) / f64::from(SIZE.1 * 3 / 5 - 90);
    let ((x0, x1), (y0, y1)) = map_bounds(all, aspect).unwrap_or(((0.0, 1.0), (0.0, 1.0)));
    let mut chart = ChartBuilder::on(&map)
        .caption("RSUs, truth (lines) and estimates (dots)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    chart
        .draw_series(rsu_positions.iter().map(|p| TriangleMarker::new((p.x, p.y), 7, BLACK.filled())))?
        .label("RSU")
        .legend(|(x, y)| TriangleMarker::new((x, y), 5, BLACK.filled()));
    chart.draw_series(
        rsus.iter().map(|r| Text::new(r.id.to_string(), (r.position.x, r.position.y), ("sans-serif", 11).into_font())),
    )?;
    let mut by_vehicle: BTreeMap<VehicleId, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for t in truth {
        by_vehicle.entry(t.vehicle).or_default().push((t.time_s, t.position.x, t.position.y));
    }
    for (v, mut path) in by_vehicle {
        path.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = colour.get(&v).copied().unwrap_or(BLACK);
        chart.draw_series(LineSeries::new(path.into_iter().map(|(_, x, y)| (x, y)), c.stroke_width(2)))?;
    }
    chart.draw_series(track.points.iter().map(|(v, _, p)| {
        let c = colour.get(v).copied().unwrap_or(BLACK);
        Circle::new((p.x, p.y), 2, c.mix(0.6).filled())
    }))?;
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw()?;

    // Error over time.
    let (t0, t1) =
        pairs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.time_s), b.max(p.time_s)));
    let (t0, t1) = if t0.is_finite() && t1 > t0 { (t0, t1) } else { (0.0, 1.0) };
    let e_max = pairs.iter().map(|p| p.error().norm()).fold(0.0, f64::max).max(1e-3) * 1.05;
    let mut chart = ChartBuilder::on(&errors)
        .caption("Euclidean error over time", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(t0..t1, 0.0..e_max)?;
    chart.configure_mesh().x_desc("time (s)").y_desc("error (m)").draw()?;
    let mut series: BTreeMap<VehicleId, Vec<(f64, f64)>> = BTreeMap::new();
    for p in pairs {
        series.entry(p.vehicle).or_default().push((p.time_s, p.error().norm()));
    }
    for (v, mut s) in series {
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = colour.get(&v).copied().unwrap_or(BLACK);
        chart.draw_series(s.into_iter().map(|(t, e)| Circle::new((t, e), 2, c.filled())))?;
    }
    if !pairs.is_empty() {
        #[allow(clippy::cast_precision_loss)]
        let rmse = (pairs.iter().map(|p| p.error().norm_squared()).sum::<f64>() / pairs.len() as f64).sqrt();
        chart
            .draw_series(LineSeries::new([(t0, rmse), (t1, rmse)], BLACK.stroke_width(1)))?
            .label(format!("RMSE {rmse:.2} m"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_bounds_hold_every_point_at_equal_scale() {
        let pts = [Position::new(0.0, 0.0), Position::new(100.0, 10.0)];
        let ((x0, x1), (y0, y1)) = map_bounds(pts.into_iter(), 2.0).unwrap();
        assert!(x0 <= 0.0 && x1 >= 100.0 && y0 <= 0.0 && y1 >= 10.0);
        // Equal scale: width / height is the panel's aspect.
        assert!(((x1 - x0) / (y1 - y0) - 2.0).abs() < 1e-12);
        assert!(map_bounds(std::iter::empty(), 2.0).is_none());
        assert!(map_bounds([Position::new(f64::NAN, 0.0)].into_iter(), 2.0).is_none());
    }
}
