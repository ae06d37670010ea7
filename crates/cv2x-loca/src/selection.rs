//! Which readings of a snapshot reach the methods: the N strongest, above a noise floor.
//!
//! With every RSU of a dense deployment heard (the paper's demo layout has 68), the far
//! RSUs' readings carry almost no information about the position (their range error
//! grows with the range, Eq. 19) and drag the least-squares methods kilometres away;
//! readings at or below the receiver's noise floor are not readings of the RSU at all.
//! Both rules are settings; readings they drop are counted.

use cv2x_rss_model::{Snapshot, param};

use crate::error::Result;

/// The reading selection (see the module docs). The default keeps everything.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReadingSelection {
    /// Keep at most this many readings per snapshot, the strongest (ties broken by RSU
    /// id). `None`: all.
    pub max_rsus: Option<usize>,
    /// Drop readings at or below this RSSI (dBm). `None`: no floor.
    pub rssi_floor_dbm: Option<f64>,
}

impl ReadingSelection {
    /// Checks the settings.
    ///
    /// # Errors
    /// `max_rsus` below 1 or a non-finite floor.
    pub fn validate(&self) -> Result<()> {
        if let Some(n) = self.max_rsus {
            param::at_least("max_rsus", n, 1)?;
        }
        if let Some(f) = self.rssi_floor_dbm {
            param::finite("rssi_floor_dbm", f)?;
        }
        Ok(())
    }

    /// Whether the selection keeps every reading.
    pub fn keeps_all(&self) -> bool {
        self.max_rsus.is_none() && self.rssi_floor_dbm.is_none()
    }

    /// Applies the selection to `snapshot` in place; returns `(below the floor, beyond
    /// the N strongest)`, the readings dropped by each rule. The kept readings stay in
    /// RSU order.
    pub fn apply(&self, snapshot: &mut Snapshot) -> (usize, usize) {
        let before = snapshot.readings.len();
        if let Some(floor) = self.rssi_floor_dbm {
            snapshot.readings.retain(|r| r.rssi_dbm > floor);
        }
        let below_floor = before - snapshot.readings.len();
        let mut beyond = 0;
        if let Some(n) = self.max_rsus
            && snapshot.readings.len() > n
        {
            let mut order: Vec<usize> = (0..snapshot.readings.len()).collect();
            // Strongest first; equal RSSI: the lower RSU id first, so the rule is a
            // function of the snapshot alone.
            order.sort_by(|&a, &b| {
                let (ra, rb) = (&snapshot.readings[a], &snapshot.readings[b]);
                rb.rssi_dbm.total_cmp(&ra.rssi_dbm).then(ra.rsu.cmp(&rb.rsu))
            });
            let mut keep = vec![false; snapshot.readings.len()];
            for &i in &order[..n] {
                keep[i] = true;
            }
            let mut k = keep.into_iter();
            snapshot.readings.retain(|_| k.next().unwrap_or(false));
            beyond = before - below_floor - snapshot.readings.len();
        }
        (below_floor, beyond)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::{Reading, RsuId, VehicleId};

    fn snapshot(rssi: &[f64]) -> Snapshot {
        let readings =
            rssi.iter().enumerate().map(|(i, &r)| Reading { rsu: RsuId::from(i as u32), rssi_dbm: r }).collect();
        Snapshot { vehicle: VehicleId::simulated(1), time_s: 0.0, readings }
    }

    #[test]
    fn keeps_the_n_strongest_above_the_floor_in_rsu_order() {
        let sel = ReadingSelection { max_rsus: Some(2), rssi_floor_dbm: Some(-100.0) };
        let mut s = snapshot(&[-70.0, -100.0, -60.0, -80.0, -60.0]);
        assert_eq!(sel.apply(&mut s), (1, 2));
        // -60 (RSU 2) and -60 (RSU 4) are the strongest; RSU order kept.
        assert_eq!(s.readings.iter().map(|r| r.rsu.as_number().unwrap()).collect::<Vec<_>>(), [2, 4]);
        let mut few = snapshot(&[-70.0, -60.0]);
        assert_eq!(sel.apply(&mut few), (0, 0));
        assert_eq!(few.readings.len(), 2);
        let all = ReadingSelection::default();
        assert!(all.keeps_all());
        let mut s = snapshot(&[-70.0, -200.0]);
        assert_eq!(all.apply(&mut s), (0, 0));
        assert!(ReadingSelection { max_rsus: Some(0), rssi_floor_dbm: None }.validate().is_err());
        assert!(ReadingSelection { max_rsus: None, rssi_floor_dbm: Some(f64::NAN) }.validate().is_err());
    }
}
