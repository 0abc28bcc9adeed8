//! Atomic file writes: write to a temporary file beside the target, then rename, so a reader
//! never sees a half-written file and a failed write leaves the old file in place; and the
//! check that no output of a command replaces one of its inputs.

use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A command's output folder: where it writes, whether it may replace a finished result there,
/// and whether it shows progress bars.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputDir {
    /// The folder (`--out`).
    pub dir: PathBuf,
    /// Replace a finished result in it (`--force`).
    pub force: bool,
    /// Show progress bars (unless `--quiet`).
    pub progress: bool,
}

impl OutputDir {
    /// Refuses to write over a finished `what` (a report, a study, a result) in the folder,
    /// recognised by its file `marker`, unless `force`; else creates the folder.
    pub fn prepare(&self, marker: &Path, what: &str) -> Result<()> {
        if !self.force && marker.exists() {
            return Err(Error::invalid(
                "--out",
                format!(
                    "{} already holds {what} ({}); give --force to replace it, or another --out",
                    self.dir.display(),
                    marker.display()
                ),
            ));
        }
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))
    }
}

/// Refuses a command whose output paths name one of its inputs or each other (compared after
/// resolving links and `..`): `outputs` and `inputs` are `(option, path)` pairs, for example
/// `("--json", path)`, and the error names both options.
pub fn refuse_overwriting_inputs(
    outputs: &[(&str, &Path)],
    inputs: &[(&str, &Path)],
) -> Result<()> {
    // An output that does not exist yet can only collide with another output of the same name.
    let resolve = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    for (k, (flag, out)) in outputs.iter().enumerate() {
        let out_r = resolve(out);
        let clash = inputs
            .iter()
            .chain(&outputs[..k])
            .find(|(_, other)| resolve(other) == out_r);
        if let Some((other_flag, _)) = clash {
            return Err(Error::invalid(
                *flag,
                format!(
                    "{} is also {other_flag}: writing it would replace that file; choose another path",
                    out.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_whole_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("auv_fsutil_{}", std::process::id()));
        let p = dir.join("a.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The folder is made (with its parents) when nothing finished is there; a finished result
    /// is refused without `force`, in a message that names the folder, the file and the way
    /// out, and is left as it was; with `force` it may be replaced.
    #[test]
    fn an_output_folder_refuses_a_finished_result_without_force() {
        let root = std::env::temp_dir().join(format!("auv_outdir_{}", std::process::id()));
        let mut out = OutputDir {
            dir: root.join("a/b"),
            force: false,
            progress: false,
        };
        let marker = out.dir.join("report.md");
        out.prepare(&marker, "a report").unwrap();
        assert!(out.dir.is_dir());
        std::fs::write(&marker, "done").unwrap();
        let e = out.prepare(&marker, "a report").unwrap_err().to_string();
        assert!(
            e.contains("--out")
                && e.contains("a report")
                && e.contains("report.md")
                && e.contains("--force"),
            "{e}"
        );
        assert_eq!(std::fs::read_to_string(&marker).unwrap(), "done");
        out.force = true;
        out.prepare(&marker, "a report").unwrap();
        std::fs::remove_dir_all(&root).unwrap();
    }
}
