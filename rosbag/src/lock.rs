//! The recording lock: `<bag>/.sprl-recording` holds the pid of the process writing the bag.
//! `recover` refuses a bag whose lock names a live process (Linux: `/proc/<pid>` exists); a
//! lock left by a killed recorder is stale and removed by `recover`.

use std::path::{Path, PathBuf};

use crate::BagError;

/// The lock file's name.
pub const LOCK_FILE: &str = ".sprl-recording";

fn path(dir: &Path) -> PathBuf {
    dir.join(LOCK_FILE)
}

pub(crate) fn acquire(dir: &Path) -> Result<(), BagError> {
    let p = path(dir);
    std::fs::write(&p, format!("{}\n", std::process::id())).map_err(BagError::io(&p))
}

pub(crate) fn release(dir: &Path) -> Result<(), BagError> {
    let p = path(dir);
    match std::fs::remove_file(&p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(BagError::Io { path: p, source: e })
        }
        _ => Ok(()),
    }
}

/// The state of a bag's lock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockState {
    /// No lock: the recorder finished or dropped its writer.
    Free,
    /// A live process holds it: the bag is being recorded.
    Held(u32),
    /// The process that held it is gone (killed).
    Stale(u32),
}

/// Reads the lock of the bag directory `dir`.
pub fn state(dir: &Path) -> LockState {
    let Ok(text) = std::fs::read_to_string(path(dir)) else {
        return LockState::Free;
    };
    match text.trim().parse::<u32>() {
        Ok(pid) if Path::new(&format!("/proc/{pid}")).exists() => LockState::Held(pid),
        Ok(pid) => LockState::Stale(pid),
        Err(_) => LockState::Stale(0),
    }
}
