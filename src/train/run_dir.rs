//! A run directory: its files, the lock that gives it to one process at a time, and the stash
//! that lets `--force` put the previous run back when the new one fails before its first
//! checkpoint.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Files of a run directory.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The directory.
    pub dir: PathBuf,
}

impl RunDir {
    /// `DIR/model.safetensors`: the trained network with its metadata.
    pub fn model(&self) -> PathBuf {
        self.dir.join("model.safetensors")
    }
    /// `DIR/checkpoint.safetensors`: network, Adam state and step, for `--resume`.
    pub fn checkpoint(&self) -> PathBuf {
        self.dir.join("checkpoint.safetensors")
    }
    /// `DIR/losses.csv`: `step,interior,terminal,total` for every step.
    pub fn losses(&self) -> PathBuf {
        self.dir.join("losses.csv")
    }
    /// `DIR/config.toml`: the run's full configuration.
    pub fn config(&self) -> PathBuf {
        self.dir.join("config.toml")
    }
    /// The files a run writes, in the order above.
    pub fn files(&self) -> [PathBuf; 4] {
        [
            self.model(),
            self.checkpoint(),
            self.losses(),
            self.config(),
        ]
    }
    /// Refuses an input (named `name` in the error, e.g. `--config`) that is one of the files
    /// the run rewrites.
    pub fn refuse_overwriting(&self, name: &str, input: &Path) -> Result<()> {
        let files = self.files();
        let outputs: Vec<(&str, &Path)> = files.iter().map(|f| ("run file", f.as_path())).collect();
        crate::fsutil::refuse_overwriting_inputs(&outputs, &[(name, input)])
    }
    /// Whether a run's model or checkpoint is here.
    pub fn holds_a_run(&self) -> bool {
        self.model().exists() || self.checkpoint().exists()
    }
}

/// Whether the process `pid` is running (on other systems than Unix: assumed so).
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // SAFETY: signal 0 only asks whether the process exists and may be signalled.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// A run directory held by this process: `DIR/.lock` holds its pid, so a second `train` into
/// the same directory is refused while this one lives, and a lock left by a killed process
/// (whose pid is gone) is taken over. Released when dropped. Taking it also removes the
/// temporary files that killed processes left behind (`.NAME.tmp.PID`, [`crate::fsutil`]).
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl RunLock {
    /// Takes `dir` (made if missing) for this process.
    pub fn acquire(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let path = dir.join(".lock");
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write as _;
                    write!(f, "{}", std::process::id()).map_err(|e| Error::io(&path, e))?;
                    remove_stale_temporaries(dir);
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok());
                    match owner {
                        Some(pid) if pid != std::process::id() && alive(pid) => {
                            return Err(Error::invalid(
                                "run directory",
                                format!(
                                    "{} is in use by another auv-dgm process (pid {pid}); wait for it to finish, stop it, or choose another directory",
                                    dir.display()
                                ),
                            ));
                        }
                        // Left by a process that is gone (or half written): take it over.
                        _ => {
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Err(Error::invalid(
            "run directory",
            format!(
                "{}: cannot take its lock file {}",
                dir.display(),
                path.display()
            ),
        ))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Removes `.NAME.tmp.PID` files in `dir` whose process is gone.
fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let pid = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".tmp."))
            .and_then(|(_, pid)| pid.parse::<u32>().ok());
        if let Some(pid) = pid
            && pid != std::process::id()
            && !alive(pid)
        {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The files of a previous run moved aside (`DIR/.replaced/`) while `--force` trains a new
/// one in its place: [`Stash::restore`] puts them back when the new run fails before writing a
/// checkpoint, [`Stash::discard`] deletes them once it has one.
#[derive(Debug)]
pub struct Stash {
    run: RunDir,
    dir: PathBuf,
}

impl Stash {
    /// Moves the run files of `run` into `DIR/.replaced/`.
    pub fn take(run: &RunDir) -> Result<Self> {
        let dir = run.dir.join(".replaced");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        for f in run.files() {
            if f.exists() {
                let to = dir.join(f.file_name().expect("a file name"));
                std::fs::rename(&f, &to).map_err(|e| Error::io(&f, e))?;
            }
        }
        Ok(Stash {
            run: run.clone(),
            dir,
        })
    }

    /// Removes what the new run wrote and puts the previous run's files back.
    pub fn restore(self) -> Result<()> {
        for f in self.run.files() {
            let kept = self.dir.join(f.file_name().expect("a file name"));
            if f.exists() {
                std::fs::remove_file(&f).map_err(|e| Error::io(&f, e))?;
            }
            if kept.exists() {
                std::fs::rename(&kept, &f).map_err(|e| Error::io(&kept, e))?;
            }
        }
        std::fs::remove_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))
    }

    /// Deletes the previous run's files.
    pub fn discard(self) -> Result<()> {
        std::fs::remove_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))
    }
}
