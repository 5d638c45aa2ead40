//! What a command wrote: the files under its output folder modified since it started, counted
//! from the folder itself (no hand-kept counts that drift from the code).

use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// The files written under `dir` since [`Written::since_now`].
#[derive(Debug, Clone)]
pub struct Written {
    dir: PathBuf,
    start: SystemTime,
}

impl Written {
    /// Starts counting now. The start is read from the file system's own clock (the
    /// modification time of a marker file written and removed here): its timestamps are coarser
    /// than `SystemTime::now()` and may lag it, which would miss the first files written.
    pub fn since_now(dir: &Path) -> Self {
        let marker = dir.join(".xtask-written-since");
        let start = std::fs::write(&marker, b"")
            .and_then(|()| std::fs::metadata(&marker))
            .and_then(|m| m.modified())
            .unwrap_or_else(|_| SystemTime::now());
        let _ = std::fs::remove_file(&marker);
        Self { dir: dir.to_path_buf(), start }
    }
    /// The paths written since the start, sorted.
    pub fn paths(&self) -> Vec<PathBuf> {
        let mut out = vec![];
        let mut stack = vec![self.dir.clone()];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else { continue };
            for entry in entries.flatten() {
                let path = entry.path();
                match entry.metadata() {
                    Ok(m) if m.is_dir() => stack.push(path),
                    Ok(m) if m.modified().is_ok_and(|t| t >= self.start) => out.push(path),
                    _ => {}
                }
            }
        }
        out.sort();
        out
    }
    /// How many files were written since the start.
    pub fn count(&self) -> usize {
        self.paths().len()
    }
}
