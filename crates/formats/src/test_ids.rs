//! Proptest strategies for ids in the round-trip tests: MACs, numeric RSU ids and the
//! opaque tokens of real logs, so every writer is checked on every id spelling it must
//! write back.

use cv2x_rss_model::{MacAddress, RsuId, VehicleId};
use proptest::prelude::*;

/// A vehicle: a MAC, or a token (a name, a decimal station id, a hex layer-2 id).
pub(crate) fn vehicle() -> impl Strategy<Value = VehicleId> {
    prop_oneof![
        3 => any::<[u8; 6]>().prop_map(|b| VehicleId::from(MacAddress(b))),
        1 => "[a-zA-Z][a-zA-Z0-9_.-]{0,30}".prop_filter_map("a MAC-like token", |s| VehicleId::new(&s).ok()),
        1 => any::<u32>().prop_map(|n| VehicleId::new(&n.to_string()).expect("a decimal is a token")),
    ]
}

/// An RSU id: a number or a name.
pub(crate) fn rsu() -> impl Strategy<Value = RsuId> {
    prop_oneof![
        3 => any::<u32>().prop_map(RsuId::from),
        1 => "[!#-+\\--:<-~]{1,31}".prop_map(|s| RsuId::new(&s).expect("the alphabet of ids")),
    ]
}
