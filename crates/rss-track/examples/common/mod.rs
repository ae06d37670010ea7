//! What the harness examples share: the seed of a case's run and the millisecond key
//! that pairs estimates with truth rows. `vs_pcrb` and `nomap_diag` must draw the same
//! simulations for the same case and run, so the seed lives here, once.

/// The simulation seed of run `run` of `case`: FNV-1a of `vs_pcrb/{case}`, then the run
/// mixed in with SplitMix64's finaliser (so neighbouring runs get unrelated seeds).
pub fn seed(case: &str, run: u32) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in format!("vs_pcrb/{case}").bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = h.wrapping_add(u64::from(run).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A time (s) as whole milliseconds, the key of the truth lookups.
pub fn key(t: f64) -> i64 {
    (t * 1000.0).round() as i64
}
