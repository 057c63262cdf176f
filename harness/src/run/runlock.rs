//! One run per output folder: `posebench run` holds `<out>/.posebench.lock` (the holder's process
//! id, host and command) while it writes there, so a second run into the same folder is refused
//! with the holder named instead of interleaving files. A lock left by a process that is gone
//! (killed, on this host) is taken over with a warning.

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The lock file's name inside the run folder.
pub const LOCK_FILE: &str = ".posebench.lock";

/// Who holds a run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// The holder's command line.
    pub command: String,
    /// When it took the lock, seconds since the Unix epoch.
    pub since_unix_s: u64,
}

impl Holder {
    fn this_process() -> Self {
        Holder {
            pid: std::process::id(),
            host: host_name(),
            command: std::env::args().collect::<Vec<_>>().join(" "),
            since_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }

    /// Whether the holder is known to be gone: on this host and no such process.
    fn is_gone(&self) -> bool {
        self.host == host_name() && !Path::new(&format!("/proc/{}", self.pid)).exists()
    }
}

/// The host's name (empty when unknown).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

/// A held run folder; the lock file is removed when this is dropped.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl RunLock {
    /// Takes the lock of run folder `out` (which must exist), or says who holds it. A stale lock
    /// (its process gone, on this host) is replaced, with a warning.
    pub fn acquire(out: &Path) -> anyhow::Result<RunLock> {
        let path = out.join(LOCK_FILE);
        let me = Holder::this_process();
        let body = serde_json::to_vec_pretty(&me)?;
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(&body).with_context(|| format!("{}: cannot write", path.display()))?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match serde_json::from_str::<Holder>(&text) {
                        Ok(h) if h.is_gone() => {
                            tracing::warn!(
                                "{}: taking over the lock of process {} (no longer running)",
                                path.display(),
                                h.pid
                            );
                            std::fs::remove_file(&path)
                                .with_context(|| format!("{}: cannot remove a stale lock", path.display()))?;
                        }
                        Ok(h) => anyhow::bail!(
                            "--out {}: in use by another run (process {} on host {:?}, since {} s after \
                             the epoch: {}); wait for it, or delete {} if that run is gone",
                            out.display(),
                            h.pid,
                            h.host,
                            h.since_unix_s,
                            h.command,
                            path.display()
                        ),
                        // Being written this instant, or not ours: name it rather than guess.
                        Err(_) => anyhow::bail!(
                            "--out {}: {} exists but is not a posebench lock ({} bytes); delete it if no \
                             run is using this folder",
                            out.display(),
                            path.display(),
                            text.len()
                        ),
                    }
                }
                Err(e) => {
                    return Err(e)
                        .with_context(|| format!("--out {}: cannot create {LOCK_FILE}", out.display()));
                }
            }
        }
        anyhow::bail!("{}: the lock kept changing hands", path.display())
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if let Err(e) = std::fs::remove_file(&self.path) {
            tracing::warn!("{}: cannot remove the run lock: {e}", self.path.display());
        }
    }
}

/// Checks, before any work, that `out` is a folder this process can create files in (created if
/// missing): a read-only, full or wrong path is an error naming it now, not a failure an hour in.
pub fn check_writable(out: &Path) -> anyhow::Result<()> {
    if out.exists() && !out.is_dir() {
        anyhow::bail!("--out {}: exists and is not a folder", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the folder", out.display()))?;
    let probe = out.join(format!(".posebench-write-test-{}", std::process::id()));
    let written = std::fs::write(&probe, [0u8; 4096]).and_then(|()| std::fs::File::open(&probe)?.sync_all());
    let removed = std::fs::remove_file(&probe);
    written.with_context(|| format!("--out {}: cannot write there", out.display()))?;
    removed.with_context(|| format!("--out {}: cannot remove a file written there", out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("posebench-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_held_folder_is_refused_and_freed_on_drop() {
        let d = folder("held");
        let lock = RunLock::acquire(&d).unwrap();
        let err = RunLock::acquire(&d).unwrap_err().to_string();
        assert!(err.contains(&format!("process {}", std::process::id())), "{err}");
        drop(lock);
        assert!(!d.join(LOCK_FILE).exists());
        RunLock::acquire(&d).unwrap();
    }

    #[test]
    fn a_lock_of_a_process_that_is_gone_is_taken_over() {
        let d = folder("stale");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        let stale = Holder { pid, host: host_name(), command: "posebench run".into(), since_unix_s: 1 };
        std::fs::write(d.join(LOCK_FILE), serde_json::to_vec(&stale).unwrap()).unwrap();
        let _lock = RunLock::acquire(&d).unwrap();
        let now: Holder = serde_json::from_slice(&std::fs::read(d.join(LOCK_FILE)).unwrap()).unwrap();
        assert_eq!(now.pid, std::process::id());
    }

    #[test]
    fn a_foreign_file_under_the_lock_name_is_named_not_removed() {
        let d = folder("foreign");
        std::fs::write(d.join(LOCK_FILE), b"not json").unwrap();
        let err = RunLock::acquire(&d).unwrap_err().to_string();
        assert!(err.contains("not a posebench lock"), "{err}");
        assert!(d.join(LOCK_FILE).exists());
    }

    #[test]
    fn a_file_in_place_of_the_folder_is_an_error_naming_it() {
        let d = folder("file");
        let f = d.join("out");
        std::fs::write(&f, b"x").unwrap();
        let err = check_writable(&f).unwrap_err().to_string();
        assert!(err.contains("not a folder") && err.contains("out"), "{err}");
        check_writable(&d.join("new/deeper")).unwrap();
    }
}
