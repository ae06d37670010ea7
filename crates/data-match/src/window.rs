//! Windows: the instants a vehicle's time-ordered readings are grouped into (the rule
//! is in [`crate::matcher`]).

use crate::error::Result;
use crate::sort::{KIND_VEHICLE, Rec};

/// A window being filled (see the module documentation).
#[derive(Default)]
pub(crate) struct Window {
    /// The vehicle code ([`Rec::vehicle`]).
    pub(crate) vehicle: u64,
    pub(crate) start: f64,
    pub(crate) end: f64,
    /// The earliest vehicle-log time in the window.
    pub(crate) instant: Option<f64>,
    /// The records and the times they are matched at.
    pub(crate) items: Vec<(Rec, f64)>,
}

/// Forms windows from records fed in (vehicle, time) order.
pub(crate) struct Windower {
    tolerance_s: f64,
    open: bool,
    w: Window,
}

impl Windower {
    pub(crate) fn new(tolerance_s: f64) -> Self {
        Windower { tolerance_s, open: false, w: Window::default() }
    }

    /// Adds record `r`, matched at time `t`; `close` gets each window as it closes.
    pub(crate) fn push(&mut self, r: Rec, t: f64, close: &mut impl FnMut(&mut Window) -> Result<()>) -> Result<()> {
        let w = &mut self.w;
        if self.open && w.vehicle == r.vehicle && t <= w.end {
            if r.kind() == KIND_VEHICLE && w.instant.is_none() {
                w.instant = Some(t);
                w.end = t + self.tolerance_s;
            }
            w.items.push((r, t));
            return Ok(());
        }
        if self.open {
            close(w)?;
        }
        self.open = true;
        w.vehicle = r.vehicle;
        w.start = t;
        w.end = t + self.tolerance_s;
        w.instant = (r.kind() == KIND_VEHICLE).then_some(t);
        w.items.clear();
        w.items.push((r, t));
        Ok(())
    }

    /// Closes the last window.
    pub(crate) fn finish(&mut self, close: &mut impl FnMut(&mut Window) -> Result<()>) -> Result<()> {
        if self.open {
            self.open = false;
            close(&mut self.w)?;
        }
        Ok(())
    }
}
