//! The rejection bookkeeping shared by the reading and the matching phase: counts per
//! file and reason, the capped listing of the report, and the optional CSV stream of
//! every rejection (`file,line,reason,detail`).

use std::io::Write;

use crate::error::{Error, Result};
use crate::report::{FileReport, RejectReason, Rejection};

/// The rejection bookkeeping shared by the reading and the matching phase.
pub(crate) struct RejectionLog {
    pub(crate) listed: Vec<Rejection>,
    pub(crate) not_listed: u64,
    pub(crate) max_listed: usize,
    pub(crate) sink: Option<(Box<dyn Write + Send>, String)>,
}

impl RejectionLog {
    pub(crate) fn reject(
        &mut self,
        file: &mut FileReport,
        line: u64,
        reason: RejectReason,
        detail: String,
    ) -> Result<()> {
        file.rejected += 1;
        *file.rejected_by_reason.entry(reason).or_insert(0) += 1;
        if let Some((w, path)) = &mut self.sink {
            let row = csv_row(&[&file.path, &line.to_string(), reason.label(), &detail]);
            w.write_all(row.as_bytes()).map_err(|e| Error::io(path.as_str(), e))?;
        }
        if self.listed.len() < self.max_listed {
            self.listed.push(Rejection { path: file.path.clone(), line, reason, detail });
        } else {
            self.not_listed += 1;
        }
        Ok(())
    }
}

/// One CSV row (RFC 4180 quoting where needed), with its line terminator.
fn csv_row(fields: &[&str]) -> String {
    let mut out = String::new();
    for (k, f) in fields.iter().enumerate() {
        if k > 0 {
            out.push(',');
        }
        if f.contains([',', '"', '\n', '\r']) {
            out.push('"');
            out.push_str(&f.replace('"', "\"\""));
            out.push('"');
        } else {
            out.push_str(f);
        }
    }
    out.push('\n');
    out
}
