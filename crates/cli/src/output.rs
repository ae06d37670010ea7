//! Every file a subcommand writes goes through here, so that no run can lose a user's
//! file (STYLE rules 25–26):
//!
//! - [`refuse_inputs_as_outputs`]: an output that is one of the command's inputs — the
//!   same file by device and inode (through symlinks and hard links), or two outputs
//!   that are one file — is refused before anything is opened for writing;
//! - [`Output::create`]: a regular file (or a new path) is written to a temporary file
//!   in the same directory, flushed, synced and renamed over the target by
//!   [`Output::commit`]; on any error — a full disk included — the temporary file is
//!   removed and the previous file is untouched. A pipe, a device or `/dev/stdout` is
//!   written directly, never replaced by a rename; `-` is standard output;
//! - [`install_interrupt_cleanup`]: on Ctrl-C (or SIGTERM) the temporary files and
//!   directories still registered are removed before the process exits with 130;
//! - [`is_broken_pipe`]: a closed standard output (`… | head`) is not an error.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use anyhow::{Context, bail};
use same_file::Handle;

/// Temporary files and directories to remove if the process is interrupted.
static CLEANUP: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

fn register(path: &Path) {
    CLEANUP.lock().unwrap_or_else(PoisonError::into_inner).insert(path.to_owned());
}

fn unregister(path: &Path) {
    CLEANUP.lock().unwrap_or_else(PoisonError::into_inner).remove(path);
}

/// Removes every registered temporary file and directory, then exits with 130 (the
/// shell's status for SIGINT), when the user interrupts the run.
///
/// # Errors
/// The handler could not be installed.
pub fn install_interrupt_cleanup() -> anyhow::Result<()> {
    ctrlc::set_handler(|| {
        let paths = std::mem::take(&mut *CLEANUP.lock().unwrap_or_else(PoisonError::into_inner));
        for p in paths {
            // Best effort: the process is ending either way.
            if p.is_dir() {
                let _ = std::fs::remove_dir_all(&p);
            } else {
                let _ = std::fs::remove_file(&p);
            }
        }
        eprintln!("interrupted: temporary files removed");
        std::process::exit(130);
    })
    .context("installing the Ctrl-C handler")
}

/// A temporary directory (e.g. for sort runs) that is removed when dropped and when the
/// run is interrupted.
#[derive(Debug)]
pub struct ScratchDir {
    dir: tempfile::TempDir,
}

impl ScratchDir {
    /// A new directory inside `parent` (the system's temporary directory if `None`).
    ///
    /// # Errors
    /// `parent` is not a writable directory (the message names it and the reason).
    pub fn new(parent: Option<&Path>) -> anyhow::Result<Self> {
        let parent = parent.map_or_else(std::env::temp_dir, Path::to_owned);
        let dir = tempfile::Builder::new()
            .prefix(".cv2x-loca-")
            .tempdir_in(&parent)
            .with_context(|| format!("cannot create a temporary directory in {}", parent.display()))?;
        register(dir.path());
        Ok(ScratchDir { dir })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        unregister(self.dir.path());
    }
}

/// Refuses the run if an output (`--out`, `--rejections`, …) is one of the inputs, or
/// if two outputs are one file. Only outputs that already exist can be an input; `-`
/// (standard output) is never one.
///
/// # Errors
/// The message names both flags and both paths.
pub fn refuse_inputs_as_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    let handle = |p: &Path| if p == Path::new("-") { None } else { Handle::from_path(p).ok() };
    let inputs: Vec<(&str, &Path, Handle)> = inputs.iter().filter_map(|&(f, p)| handle(p).map(|h| (f, p, h))).collect();
    let mut seen: Vec<(&str, &Path, Handle)> = Vec::new();
    for &(out_flag, out) in outputs {
        if out != Path::new("-") && out.is_dir() {
            bail!("{out_flag} {} is a directory: give a file name", out.display());
        }
        let Some(h) = handle(out) else { continue };
        if let Some((in_flag, input, _)) = inputs.iter().find(|(_, _, i)| *i == h) {
            bail!(
                "{out_flag} {} is the same file as the input {in_flag} {}: refusing to overwrite an input",
                out.display(),
                input.display()
            );
        }
        if let Some((other_flag, other, _)) = seen.iter().find(|(_, _, o)| *o == h) {
            bail!("{out_flag} {} and {other_flag} {} are the same file", out.display(), other.display());
        }
        seen.push((out_flag, out, h));
    }
    // Two new outputs with the same path.
    for (i, &(flag_a, a)) in outputs.iter().enumerate() {
        if let Some(&(flag_b, _)) = outputs[i + 1..].iter().find(|(_, b)| *b == a && a != Path::new("-")) {
            bail!("{flag_a} and {flag_b} are both {}", a.display());
        }
    }
    Ok(())
}

/// An output being written: see the module docs.
///
/// Dropped without [`Output::commit`], an atomic output's temporary file is deleted
/// (by `tempfile`) and the target is untouched.
#[derive(Debug)]
pub struct Output {
    sink: Sink,
    /// The path as the user gave it, for messages.
    target: PathBuf,
}

#[derive(Debug)]
enum Sink {
    Stdout(BufWriter<io::Stdout>),
    Direct(BufWriter<File>),
    Atomic(BufWriter<tempfile::NamedTempFile>),
}

impl Output {
    /// Opens `path` for writing (see the module docs for which way).
    ///
    /// # Errors
    /// The directory of `path` does not exist or is not writable, or `path` is a
    /// directory.
    pub fn create(path: &Path) -> anyhow::Result<Output> {
        let target = path.to_owned();
        if path == Path::new("-") {
            return Ok(Output { sink: Sink::Stdout(BufWriter::with_capacity(1 << 16, io::stdout())), target });
        }
        match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => bail!("{} is a directory: give a file name", path.display()),
            Ok(m) if !m.is_file() => {
                // A pipe, a device, /dev/stdout: write to it as it is.
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(path)
                    .with_context(|| format!("opening {} for writing", path.display()))?;
                return Ok(Output { sink: Sink::Direct(BufWriter::with_capacity(1 << 16, f)), target });
            }
            _ => {}
        }
        // A regular file, or a new one: write beside it, rename over it at the end. For a
        // symlink, beside the file it points to, so the link stays and points at the new
        // content.
        let real = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_owned());
        let dir = match real.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
            _ => PathBuf::from("."),
        };
        let temp =
            tempfile::Builder::new().prefix(".cv2x-loca-").suffix(".partial").tempfile_in(&dir).with_context(|| {
                format!("cannot write {}: creating a file in {} failed", path.display(), dir.display())
            })?;
        register(temp.path());
        Ok(Output { sink: Sink::Atomic(BufWriter::with_capacity(1 << 16, temp)), target })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// Finishes the output: flushes, and for a regular file syncs it and renames it over
    /// the target. Until this returns `Ok`, the previous file is untouched.
    ///
    /// # Errors
    /// Writing, syncing or renaming failed (the temporary file is removed).
    pub fn commit(self) -> anyhow::Result<()> {
        let name = self.target.display().to_string();
        match self.sink {
            Sink::Stdout(mut w) => w.flush().context("writing to standard output"),
            Sink::Direct(mut w) => w.flush().with_context(|| format!("writing {name}")),
            Sink::Atomic(w) => {
                let temp = w.into_inner().map_err(|e| e.into_error()).with_context(|| format!("writing {name}"))?;
                let temp_path = temp.path().to_owned();
                let result = temp
                    .as_file()
                    .sync_all()
                    .with_context(|| format!("writing {name}"))
                    .and_then(|()| {
                        let real = std::fs::canonicalize(&self.target).unwrap_or_else(|_| self.target.clone());
                        temp.persist(&real).map_err(|e| e.error).with_context(|| format!("replacing {name}"))
                    })
                    .map(drop);
                unregister(&temp_path);
                result
            }
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match &mut self.sink {
            Sink::Stdout(w) => w.write(buf),
            Sink::Direct(w) => w.write(buf),
            Sink::Atomic(w) => w.write(buf),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match &mut self.sink {
            Sink::Stdout(w) => w.flush(),
            Sink::Direct(w) => w.flush(),
            Sink::Atomic(w) => w.flush(),
        }
    }
}

/// Whether `e` comes from writing to a closed pipe (`… | head`): the reader is done,
/// which is not a failure of the run.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<io::Error>().is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe))
}

/// Standard output for a report, with errors (a closed pipe) returned instead of the
/// panic of `println!`.
pub fn stdout() -> io::StdoutLock<'static> {
    io::stdout().lock()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("cv2x-loca-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn an_uncommitted_output_leaves_the_old_file_and_no_temporary_file() {
        let d = dir("uncommitted");
        let target = d.join("track.csv");
        std::fs::write(&target, "old\n").unwrap();
        let mut out = Output::create(&target).unwrap();
        out.write_all(b"new, half a row").unwrap();
        drop(out); // an error before commit
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old\n");
        assert_eq!(entries(&d), ["track.csv"]);
        // Committed, the new content replaces the old one, and nothing else is left.
        let mut out = Output::create(&target).unwrap();
        out.write_all(b"new\n").unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert_eq!(entries(&d), ["track.csv"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_symlinked_output_keeps_its_link_and_gets_the_new_content() {
        let d = dir("symlink");
        let real = d.join("real.csv");
        std::fs::write(&real, "old\n").unwrap();
        let link = d.join("link.csv");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let mut out = Output::create(&link).unwrap();
        out.write_all(b"new\n").unwrap();
        out.commit().unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new\n");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_device_is_written_directly_never_replaced() {
        // /dev/null is a character device: writing goes to it, and it stays a device.
        let mut out = Output::create(Path::new("/dev/null")).unwrap();
        out.write_all(b"discarded\n").unwrap();
        out.commit().unwrap();
        assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
        // /dev/full reports a full disk: an error, not a silent success.
        let mut full = Output::create(Path::new("/dev/full")).unwrap();
        let written = full.write_all(&[b'x'; 1 << 17]).map_err(anyhow::Error::from).and_then(|()| full.commit());
        assert!(written.is_err());
        assert!(!std::fs::metadata("/dev/full").unwrap().is_file());
    }

    #[test]
    fn inputs_are_refused_as_outputs_through_links_and_by_name() {
        let d = dir("refuse");
        let input = d.join("log.csv");
        std::fs::write(&input, "mac,timestamp,rsu,rssi\n").unwrap();
        let hard = d.join("hard.csv");
        std::fs::hard_link(&input, &hard).unwrap();
        let soft = d.join("soft.csv");
        std::os::unix::fs::symlink(&input, &soft).unwrap();
        let inputs = [("--log", input.as_path())];
        for out in [&input, &hard, &soft] {
            let e = refuse_inputs_as_outputs(&[("--out", out)], &inputs).unwrap_err().to_string();
            assert!(e.contains("--out") && e.contains("--log"), "{e}");
        }
        let fresh = d.join("fresh.csv");
        assert!(refuse_inputs_as_outputs(&[("--out", &fresh), ("--rejections", Path::new("-"))], &inputs).is_ok());
        let e = refuse_inputs_as_outputs(&[("--out", &fresh), ("--rejections", &fresh)], &inputs).unwrap_err();
        assert!(e.to_string().contains("--rejections"), "{e}");
        let e = refuse_inputs_as_outputs(&[("--out", &d)], &inputs).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_broken_pipe_is_recognised_through_the_error_chain() {
        let e = anyhow::Error::from(io::Error::from(io::ErrorKind::BrokenPipe)).context("writing the report");
        assert!(is_broken_pipe(&e));
        assert!(!is_broken_pipe(&anyhow::anyhow!("other")));
    }
}
