//! Outputs that cannot hurt inputs: every file raig writes goes to a temporary file in the
//! target's directory and is renamed into place only when complete (an interrupted or failed
//! write leaves the old file or none, never a truncated one), and an output that is one of the
//! run's inputs (after resolving symlinks) is refused before anything is written.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A file being written: a temporary file beside `path`, renamed onto it by [`Self::commit`];
/// dropped without a commit, it is deleted.
#[derive(Debug)]
pub struct AtomicFile {
    temp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl AtomicFile {
    /// Start writing `path` (its directory must exist).
    pub fn create(path: &Path) -> io::Result<Self> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let temp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".partial")
            .tempfile_in(dir)?;
        Ok(Self {
            temp,
            path: path.to_path_buf(),
        })
    }

    /// The open temporary file.
    pub fn file(&mut self) -> &mut File {
        self.temp.as_file_mut()
    }

    /// The open file and its temporary path, for writers that take ownership of the file;
    /// [`commit_path`] renames the path onto `target` once the writer is done.
    pub fn into_parts(self) -> (File, tempfile::TempPath, PathBuf) {
        let (file, temp) = self.temp.into_parts();
        (file, temp, self.path)
    }

    /// Flush to disk and rename onto the target.
    pub fn commit(self) -> io::Result<()> {
        self.temp.as_file().sync_all()?;
        self.temp
            .persist(&self.path)
            .map(|_| ())
            .map_err(|e| e.error)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.temp.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.temp.flush()
    }
}

/// Rename a finished temporary file (from [`AtomicFile::into_parts`]) onto `target`.
pub fn commit_path(temp: tempfile::TempPath, target: &Path) -> io::Result<()> {
    temp.persist(target).map_err(|e| e.error)
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes)?;
    file.commit()
}

/// Refuse to write `output` when it is the same file as `input` (through symlinks, hard links
/// or another spelling of the path).
pub fn refuse_same_file(input: &Path, output: &Path) -> io::Result<()> {
    if !output.exists() {
        return Ok(());
    }
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    } || same_inode(input, output);
    if same {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!(
                "the output {} is the input {}: choose another output path (raig never overwrites its input)",
                output.display(),
                input.display()
            ),
        ));
    }
    Ok(())
}

#[cfg(unix)]
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_inode(_: &Path, _: &Path) -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_uncommitted_write_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        std::fs::write(&path, "old\n").unwrap();
        {
            let mut f = AtomicFile::create(&path).unwrap();
            f.write_all(b"new, but never finished").unwrap();
            // dropped without commit: an interrupted run
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old\n");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "the temporary file is removed");
        write_atomic(&path, b"new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
    }

    #[test]
    fn the_input_is_refused_as_output_also_through_a_symlink() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("x.csv");
        std::fs::write(&input, "t_s\n").unwrap();
        let err = refuse_same_file(&input, &input).unwrap_err().to_string();
        assert!(err.contains("is the input"), "{err}");
        #[cfg(unix)]
        {
            let link = dir.path().join("link.csv");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(refuse_same_file(&input, &link).is_err());
            assert!(refuse_same_file(&link, &input).is_err());
        }
        assert!(refuse_same_file(&input, &dir.path().join("other.csv")).is_ok());
    }
}
