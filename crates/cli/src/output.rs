//! An output file written whole or not at all: a temporary file in the
//! destination's folder, renamed over it at the end. Creating it first
//! checks that the output can be written before any work starts.

use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

pub struct OutputFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
}

impl OutputFile {
    /// Checks `path` (not a folder, its folder exists) and creates the temporary file beside it.
    pub fn create(path: &Path) -> anyhow::Result<OutputFile> {
        if path.is_dir() {
            bail!("{}: is a folder; expected a file name to write", path.display());
        }
        let Some(name) = path.file_name() else {
            bail!("{}: expected a file name to write", path.display());
        };
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !dir.is_dir() {
            bail!("{}: the folder {} does not exist", path.display(), dir.display());
        }
        let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        let file =
            File::create(&tmp).with_context(|| format!("{}: cannot write in {}", path.display(), dir.display()))?;
        Ok(OutputFile { path: path.to_path_buf(), tmp, file: Some(file) })
    }

    pub fn final_path(&self) -> &Path {
        &self.path
    }

    pub fn file(&self) -> &File {
        self.file.as_ref().expect("the file is open until commit")
    }

    /// Syncs the temporary file and renames it to the output; returns its size.
    pub fn commit(mut self) -> anyhow::Result<u64> {
        let file = self.file.take().expect("the file is open until commit");
        file.sync_all().with_context(|| format!("writing {}", self.path.display()))?;
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        drop(file);
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("writing {}", self.path.display()))?;
        Ok(bytes)
    }
}

impl Drop for OutputFile {
    /// Not committed: the temporary file goes, the output is untouched.
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_appears_whole_on_commit_and_not_at_all_otherwise() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a.gif");
        let o = OutputFile::create(&out).unwrap();
        o.file().write_all(b"half").unwrap();
        drop(o);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing left behind");
        let o = OutputFile::create(&out).unwrap();
        o.file().write_all(b"whole").unwrap();
        assert!(!out.exists());
        assert_eq!(o.commit().unwrap(), 5);
        assert_eq!(std::fs::read(&out).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

        let e = OutputFile::create(dir.path()).err().unwrap().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let e = OutputFile::create(&dir.path().join("no/such/a.gif")).err().unwrap().to_string();
        assert!(e.contains("does not exist") && e.contains("no/such"), "{e}");
    }
}
