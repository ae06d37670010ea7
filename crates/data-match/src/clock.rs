//! The RSU clock offsets: estimated from the links both logs hold, then subtracted
//! from each RSU's log times before matching (the rule is in [`crate::matcher`]).

use std::collections::BTreeMap;

use cv2x_rss_model::RsuId;

use crate::error::Result;
use crate::sort::{KIND_RSU, KIND_VEHICLE, Rec, Sorted};
use crate::window::{Window, Windower};

/// The estimated clock offset of one RSU's log relative to the vehicle clocks.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClockOffset {
    /// The RSU.
    pub rsu: RsuId,
    /// Mean of (RSU-log time − vehicle-log time) over the paired readings, rounded to
    /// the microsecond (s). RSU-log times of this RSU are corrected by subtracting it.
    pub offset_s: f64,
    /// The number of (vehicle, instant) pairs it was estimated from.
    pub pairs: u64,
}

/// Rounds a time to the microsecond (if it is small enough for that to be exact).
pub(crate) fn round_us(t: f64) -> f64 {
    let us = t * 1e6;
    if us.abs() < 4.0e15 { (us.round() / 1e6) + 0.0 } else { t }
}

/// The time a record is matched at: RSU-log times corrected by their RSU's offset.
pub(crate) fn corrected_time(r: &Rec, shift: &BTreeMap<u32, f64>) -> f64 {
    let t = r.time_s();
    if r.kind() != KIND_RSU {
        return t;
    }
    match shift.get(&r.rsu()) {
        Some(&d) => round_us(t - d),
        None => t,
    }
}

/// The estimation pass: windows on the raw times; for every window in which RSU i's link
/// appears in both logs, the difference of the earliest RSU-log time and the earliest
/// vehicle-log time of that link is one sample of RSU i's clock offset. The estimate is
/// the mean of the samples (summed in stream order, which does not depend on the input
/// order), rounded to the microsecond; RSUs without a sample, or with an estimate of
/// zero, are not corrected and not listed.
pub(crate) fn estimate_clock_offsets(sorted: &Sorted, ids: &[RsuId], tolerance_s: f64) -> Result<Vec<ClockOffset>> {
    let mut merged = sorted.merge()?;
    let mut acc: BTreeMap<u32, (f64, u64)> = BTreeMap::new();
    let mut windows = Windower::new(tolerance_s);
    let mut close = |w: &mut Window| {
        // Earliest time per (RSU, kind): items arrive in time order.
        w.items.sort_by_key(|(r, _)| (r.rsu(), r.kind(), r.time));
        let mut i = 0;
        while i < w.items.len() {
            let rsu = w.items[i].0.rsu();
            let first_vehicle = (w.items[i].0.kind() == KIND_VEHICLE).then_some(w.items[i].1);
            let mut first_rsu = None;
            while i < w.items.len() && w.items[i].0.rsu() == rsu {
                if w.items[i].0.kind() == KIND_RSU && first_rsu.is_none() {
                    first_rsu = Some(w.items[i].1);
                }
                i += 1;
            }
            if let (Some(v), Some(g)) = (first_vehicle, first_rsu) {
                let e = acc.entry(rsu).or_insert((0.0, 0));
                e.0 += g - v;
                e.1 += 1;
            }
        }
        Ok(())
    };
    let mut prev: Option<Rec> = None;
    while let Some(r) = merged.next()? {
        if prev.is_some_and(|p| p.same_values(&r)) {
            continue;
        }
        prev = Some(r);
        windows.push(r, r.time_s(), &mut close)?;
    }
    windows.finish(&mut close)?;
    #[allow(clippy::cast_precision_loss)]
    Ok(acc
        .into_iter()
        .map(|(rsu, (sum, n))| ClockOffset {
            rsu: ids.get(rsu as usize).copied().unwrap_or_else(|| RsuId::from(rsu)),
            offset_s: round_us(sum / n as f64),
            pairs: n,
        })
        .filter(|o| o.offset_s.to_bits() != 0.0f64.to_bits())
        .collect())
}
