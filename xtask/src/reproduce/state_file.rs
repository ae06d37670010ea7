//! The text form of a [`State`]: what `--shard` writes and `cargo xtask merge` reads.
//!
//! One record per line, tab-separated, sorted (the maps are B-trees), integers only, so
//! the file of a merged state is byte-identical to the file of a single run:
//!
//! ```text
//! run     <experiment> <case> <run>
//! err     <experiment> <case> <method> n dist dist2 abs_x abs_y sq_x sq_y ape_x ape_y ape_n_x ape_n_y missing
//! cdf     <experiment> <case> <method> <bin> <count>
//! road    <experiment> <case> <method> <bin> <sum> <count>
//! bound   <experiment> <case> <CRLB|PCRB> n var_x var_y
//! track   <experiment> <case> <method> runs diverged nees nees_n
//! ```

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};

use super::accum::{AlongRoad, BoundSums, ErrorSums, TrackSums};
use super::runner::State;

/// The header line, with the format version.
const HEADER: &str = "# cv2x-loca reproduce state v1";

/// Writes `state` as text.
pub fn to_text(state: &State) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{HEADER}");
    for ((e, c), runs) in &state.runs {
        for r in runs {
            let _ = writeln!(s, "run\t{e}\t{c}\t{r}");
        }
    }
    for ((e, c, m), v) in &state.errors {
        let _ = writeln!(
            s,
            "err\t{e}\t{c}\t{m}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
            v.n,
            v.dist,
            v.dist2,
            v.abs[0],
            v.abs[1],
            v.sq[0],
            v.sq[1],
            v.ape[0],
            v.ape[1],
            v.ape_n[0],
            v.ape_n[1],
            v.missing
        );
        for (b, n) in &v.cdf {
            let _ = writeln!(s, "cdf\t{e}\t{c}\t{m}\t{b}\t{n}");
        }
    }
    for ((e, c, m), v) in &state.along_road {
        for (b, (sum, n)) in &v.bins {
            let _ = writeln!(s, "road\t{e}\t{c}\t{m}\t{b}\t{sum}\t{n}");
        }
    }
    for ((e, c, m), v) in &state.bounds {
        let _ = writeln!(s, "bound\t{e}\t{c}\t{m}\t{}\t{}\t{}", v.n, v.var[0], v.var[1]);
    }
    for ((e, c, m), v) in &state.tracks {
        let _ = writeln!(s, "track\t{e}\t{c}\t{m}\t{}\t{}\t{}\t{}", v.runs, v.diverged, v.nees, v.nees_n);
    }
    s
}

fn num<T: std::str::FromStr>(f: &str, what: &str) -> Result<T> {
    f.parse().map_err(|_| anyhow::anyhow!("`{f}` is not a valid {what}"))
}

/// Reads a state written by [`to_text`]; `source` names the file in errors.
pub fn from_text(text: &str, source: &str) -> Result<State> {
    let mut state = State::default();
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h == HEADER => {}
        _ => bail!("{source}: not a reproduce state file (expected `{HEADER}` on line 1)"),
    }
    for (i, line) in lines {
        let at = || format!("{source}:{}", i + 1);
        let f: Vec<&str> = line.split('\t').collect();
        let key = |n: usize| -> Result<(String, String, String)> {
            anyhow::ensure!(f.len() == n, "expected {n} fields, found {}", f.len());
            Ok((f[1].to_owned(), f[2].to_owned(), f[3].to_owned()))
        };
        (|| -> Result<()> {
            match f.first().copied() {
                Some("run") => {
                    anyhow::ensure!(f.len() == 4, "expected 4 fields");
                    let r: u32 = num(f[3], "run")?;
                    anyhow::ensure!(
                        state.runs.entry((f[1].to_owned(), f[2].to_owned())).or_default().insert(r),
                        "run {r} listed twice"
                    );
                }
                Some("err") => {
                    let k = key(16)?;
                    let i = |j: usize| num::<i128>(f[j], "integer");
                    let u = |j: usize| num::<u64>(f[j], "count");
                    let v = state.errors.entry(k).or_insert_with(ErrorSums::default);
                    v.n = u(4)?;
                    v.dist = i(5)?;
                    v.dist2 = i(6)?;
                    v.abs = [i(7)?, i(8)?];
                    v.sq = [i(9)?, i(10)?];
                    v.ape = [i(11)?, i(12)?];
                    v.ape_n = [u(13)?, u(14)?];
                    v.missing = u(15)?;
                }
                Some("cdf") => {
                    let k = key(6)?;
                    let v = state.errors.entry(k).or_insert_with(ErrorSums::default);
                    v.cdf.insert(num(f[4], "bin")?, num(f[5], "count")?);
                }
                Some("road") => {
                    let k = key(7)?;
                    let v = state.along_road.entry(k).or_insert_with(AlongRoad::default);
                    v.bins.insert(num(f[4], "bin")?, (num(f[5], "sum")?, num(f[6], "count")?));
                }
                Some("bound") => {
                    let k = key(7)?;
                    state.bounds.insert(
                        k,
                        BoundSums { n: num(f[4], "count")?, var: [num(f[5], "integer")?, num(f[6], "integer")?] },
                    );
                }
                Some("track") => {
                    let k = key(8)?;
                    let sums = TrackSums {
                        runs: num(f[4], "count")?,
                        diverged: num(f[5], "count")?,
                        nees: num(f[6], "integer")?,
                        nees_n: num(f[7], "count")?,
                    };
                    anyhow::ensure!(state.tracks.insert(k, sums).is_none(), "track record listed twice");
                }
                _ => bail!("unknown record `{}`", f.first().copied().unwrap_or("")),
            }
            Ok(())
        })()
        .with_context(at)?;
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::Position;

    #[test]
    fn a_state_survives_its_text_form_byte_for_byte() {
        let mut state = State::default();
        state.runs.entry(("table3".into(), "tunnel@25".into())).or_default().extend([0, 2]);
        let mut e = ErrorSums::default();
        e.push(Position::new(1.0, 2.5), Position::new(0.0, 1.75));
        e.push(Position::new(10.0, 0.0), Position::new(12.0, 5.25));
        e.missing = 3;
        state.errors.insert(("table3".into(), "tunnel@25".into(), "LLS".into()), e);
        let mut r = AlongRoad::default();
        r.push(35.0, 1.5);
        state.along_road.insert(("table3".into(), "tunnel@25".into(), "LLS".into()), r);
        let mut b = BoundSums::default();
        b.push(2.0, 0.5);
        state.bounds.insert(("table3".into(), "tunnel@25".into(), "CRLB".into()), b);
        let mut t = TrackSums::default();
        t.push_run([(cv2x_rss_model::Vector::new(11.0, 0.5), Some(&nalgebra::Matrix2::new(4.0, 0.0, 0.0, 1.0)))]);
        state.tracks.insert(("table3".into(), "tunnel@25".into(), "CV2X-LOCA-RSS".into()), t);
        let text = to_text(&state);
        let back = from_text(&text, "test").unwrap();
        assert_eq!(back, state);
        assert_eq!(to_text(&back), text);
    }

    #[test]
    fn malformed_state_files_name_the_line() {
        let err = from_text("# cv2x-loca reproduce state v1\nrun\tx\ty\tnot-a-number\n", "s.tsv").unwrap_err();
        assert!(format!("{err:#}").contains("s.tsv:2"), "{err:#}");
        assert!(from_text("hello\n", "s.tsv").is_err());
    }
}
