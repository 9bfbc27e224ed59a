//! Outputs that cannot hurt what is not raig's: a regular file (or a missing one) is written to
//! a temporary file in the target's directory and renamed into place only when complete (an
//! interrupted or failed write leaves the old file or none, never a truncated one); a device,
//! FIFO or socket is written directly, as `cat > x` would; a symlink is replaced, never written
//! through (unless it names a device, FIFO or socket, or one of this process's open files
//! through `/proc` as `/dev/stdout` does, which is then written directly); new
//! files follow the umask. Partials left by a killed run are removed by the next run that writes
//! the same target, and [`remove_live_partials`] removes the partials of this process (a signal
//! handler's job). An output that is one of the run's inputs is refused before anything is
//! written ([`refuse_same_file`]).

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The temporary files this process is writing, each with its target (removed by
/// [`remove_live_partials`], put in place by [`persist_live_partials`]).
static LIVE_PARTIALS: Mutex<Vec<(PathBuf, PathBuf)>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<(PathBuf, PathBuf)>> {
    LIVE_PARTIALS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Remove every temporary file this process is writing and return their paths: what a handler
/// of SIGINT or SIGTERM calls before it exits, so that an interrupted run leaves the old outputs
/// and no partials. Writers that commit later fail (their temporary file is gone).
pub fn remove_live_partials() -> Vec<PathBuf> {
    let mut live = live();
    let removed: Vec<PathBuf> = live.drain(..).map(|(temp, _)| temp).collect();
    for path in &removed {
        let _ = std::fs::remove_file(path);
    }
    removed
}

/// Rename every temporary file this process is writing onto its target, as it is, and return
/// the targets: for a handler of SIGINT or SIGTERM whose run writes only whole lines to disk
/// (a streamed output) and cannot finish itself (it waits on its input). Writers that commit
/// later fail.
pub fn persist_live_partials() -> Vec<PathBuf> {
    let mut live = live();
    let mut done = Vec::new();
    for (temp, target) in live.drain(..) {
        if std::fs::rename(&temp, &target).is_ok() {
            done.push(target);
        }
    }
    done
}

/// What an output path names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TargetKind {
    /// Nothing yet: a new file is made.
    Missing,
    /// A regular file: replaced by rename when the new one is complete.
    Regular,
    /// A symlink to a regular file or to nothing: the link itself is replaced, its target is
    /// never written.
    Symlink,
    /// A device, FIFO or socket (directly or through a symlink): written directly.
    Special,
}

/// What `path` names, as an output: an error names a directory (or a path with a trailing
/// `/`), which is never an output file.
pub fn target_kind(path: &Path) -> io::Result<TargetKind> {
    let spelled = path.as_os_str().to_string_lossy();
    let is_dir_error = || {
        io::Error::new(
            io::ErrorKind::IsADirectory,
            format!(
                "{} is a directory: give a file name for the output",
                path.display()
            ),
        )
    };
    if spelled.ends_with('/') {
        return Err(is_dir_error());
    }
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(TargetKind::Missing),
        Err(e) => return Err(e),
    };
    let ty = meta.file_type();
    if ty.is_dir() {
        return Err(is_dir_error());
    }
    if ty.is_file() {
        return Ok(TargetKind::Regular);
    }
    if ty.is_symlink() {
        return Ok(match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => return Err(is_dir_error()),
            Ok(m) if !m.is_file() => TargetKind::Special,
            // `/dev/stdout`, `/dev/fd/N` and kin: a link to one of this process's open files
            // (through /proc), which the shell opened for it: written there, never replaced
            // (replacing it would put a regular file into /dev).
            Ok(_) if links_into_proc(path) => TargetKind::Special,
            _ => TargetKind::Symlink,
        });
    }
    Ok(TargetKind::Special)
}

/// Whether the chain of symlinks at `path` passes through `/proc` (at most 16 links followed).
fn links_into_proc(path: &Path) -> bool {
    let mut current = path.to_path_buf();
    for _ in 0..16 {
        let Ok(next) = std::fs::read_link(&current) else {
            return false;
        };
        let next = if next.is_absolute() {
            next
        } else {
            parent_of(&current).join(next)
        };
        if next.starts_with("/proc") {
            return true;
        }
        current = next;
    }
    false
}

enum Sink {
    /// A temporary file beside the target, renamed onto it at commit.
    Temp(tempfile::NamedTempFile),
    /// The target itself (a device, FIFO or socket).
    Direct(File),
}

/// A file being written: for a regular or missing target, a temporary file beside `path`,
/// renamed onto it by [`Self::commit`] and deleted when dropped without a commit; for a device,
/// FIFO or socket, the target itself.
pub struct AtomicFile {
    sink: Option<Sink>,
    path: PathBuf,
}

impl std::fmt::Debug for AtomicFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AtomicFile")
            .field("path", &self.path)
            .field("temporary", &self.temp_path())
            .finish()
    }
}

fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The name prefix and suffix of `path`'s temporary files (`.NAME.XXXXXX.partial`).
fn partial_affixes(path: &Path) -> (String, &'static str) {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    (format!(".{name}."), ".partial")
}

/// Remove the partials of `path` that no live writer holds (each writer holds an exclusive
/// lock on its partial while it writes): what a killed run left. Returns how many.
pub fn remove_stale_partials(path: &Path) -> usize {
    let dir = parent_of(path);
    let (prefix, suffix) = partial_affixes(path);
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let Some(middle) = name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(suffix))
        else {
            continue;
        };
        // tempfile's random part: six alphanumerics (a name of the user's is left alone).
        if middle.len() != 6 || !middle.bytes().all(|b| b.is_ascii_alphanumeric()) {
            continue;
        }
        let candidate = entry.path();
        let is_file = std::fs::symlink_metadata(&candidate).is_ok_and(|m| m.is_file());
        if !is_file {
            continue;
        }
        let Ok(file) = File::open(&candidate) else {
            continue;
        };
        if file.try_lock().is_ok() && std::fs::remove_file(&candidate).is_ok() {
            removed += 1;
        }
    }
    removed
}

impl AtomicFile {
    /// Start writing `path` (its directory must exist). See the module doc for what each kind
    /// of target gets.
    pub fn create(path: &Path) -> io::Result<Self> {
        let kind = target_kind(path)?;
        if kind == TargetKind::Special {
            // Appending: a device or FIFO ignores it, and a file the shell opened for this
            // process (`>> log` as well as `> log`, reached through /dev/stdout) is written
            // after what it holds, as the shell's own descriptor would.
            let file = OpenOptions::new().append(true).open(path)?;
            return Ok(Self {
                sink: Some(Sink::Direct(file)),
                path: path.to_path_buf(),
            });
        }
        remove_stale_partials(path);
        #[cfg(unix)]
        let mode = {
            use std::os::unix::fs::PermissionsExt;
            // A regular file keeps its mode; a new one gets 0666 less the umask, as with any
            // tool (the mode goes to open(2), which applies the umask).
            let mode = match kind {
                TargetKind::Regular => std::fs::metadata(path)
                    .map(|m| m.permissions().mode() & 0o7777)
                    .unwrap_or(0o666),
                _ => 0o666,
            };
            std::fs::Permissions::from_mode(mode)
        };
        let (prefix, suffix) = partial_affixes(path);
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(suffix);
        #[cfg(unix)]
        builder.permissions(mode);
        // The registry stays locked from creation to registration: a signal handler that
        // removes the live partials waits for the new one and finds it.
        let mut live = live();
        let temp = builder.tempfile_in(parent_of(path))?;
        // Held until the file is closed: a later run's clean-up leaves a live partial alone.
        temp.as_file().lock()?;
        live.push((temp.path().to_path_buf(), path.to_path_buf()));
        drop(live);
        Ok(Self {
            sink: Some(Sink::Temp(temp)),
            path: path.to_path_buf(),
        })
    }

    /// The target path.
    pub fn target(&self) -> &Path {
        &self.path
    }

    /// The temporary file's path (`None` when the target is written directly).
    pub fn temp_path(&self) -> Option<&Path> {
        match &self.sink {
            Some(Sink::Temp(t)) => Some(t.path()),
            _ => None,
        }
    }

    /// The open file (the temporary one, or the target when written directly).
    pub fn file(&mut self) -> &mut File {
        match self.sink.as_mut() {
            Some(Sink::Temp(t)) => t.as_file_mut(),
            Some(Sink::Direct(f)) => f,
            None => unreachable!("an AtomicFile has its sink until commit or drop"),
        }
    }

    /// Flush and put the file in place: a temporary file is synced to disk and renamed onto the
    /// target; a target written directly is flushed.
    pub fn commit(mut self) -> io::Result<()> {
        match self.sink.take() {
            Some(Sink::Temp(temp)) => {
                temp.as_file().sync_all()?;
                let temp_path = temp.path().to_path_buf();
                let mut live = live();
                if !live.iter().any(|(t, _)| t == &temp_path) {
                    // Removed by remove_live_partials: the run is being interrupted.
                    return Err(io::Error::new(
                        io::ErrorKind::Interrupted,
                        format!(
                            "{}: interrupted before it was complete",
                            self.path.display()
                        ),
                    ));
                }
                let result = temp.persist(&self.path).map(|_| ()).map_err(|e| e.error);
                live.retain(|(t, _)| t != &temp_path);
                result
            }
            Some(Sink::Direct(mut file)) => file.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(Sink::Temp(temp)) = self.sink.take() {
            let path = temp.path().to_path_buf();
            let mut live = live();
            drop(temp); // deletes the temporary file (unless it was put in place)
            live.retain(|(t, _)| t != &path);
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file().write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file().flush()
    }
}

/// Remove the file that describes another (a `.npy`'s sidecar, a simulated array's
/// `.array.toml`) before the data it describes is replaced, so that no moment pairs an old
/// description with new data: a run stopped between the two leaves data without a
/// description (which readers refuse), never a wrong pair. Absent is fine; a directory is
/// left alone.
pub fn remove_companion(path: &Path) -> io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => std::fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes)?;
    file.commit()
}

/// Write `path` through a writer that only takes a path (a plotting backend, an image
/// encoder): `write` gets the temporary file's path (or the target itself when it is a device,
/// FIFO or socket), and the result is renamed into place when `write` succeeds.
pub fn write_through_path<E: From<io::Error>>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let file = AtomicFile::create(path)?;
    let target = file.temp_path().unwrap_or(path).to_path_buf();
    write(&target)?;
    Ok(file.commit()?)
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

    #[cfg(unix)]
    #[test]
    fn a_symlink_is_replaced_and_its_target_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let outside = dir.path().join("outside.txt");
        std::fs::write(&outside, "precious\n").unwrap();
        let folder = dir.path().join("o");
        std::fs::create_dir(&folder).unwrap();
        let link = folder.join("probe.png");
        std::os::unix::fs::symlink(&outside, &link).unwrap();
        assert_eq!(target_kind(&link).unwrap(), TargetKind::Symlink);
        write_atomic(&link, b"raig's\n").unwrap();
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious\n");
        assert!(std::fs::symlink_metadata(&link).unwrap().is_file());
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "raig's\n");
        // The same through a writer that takes a path.
        std::fs::remove_file(&link).unwrap();
        std::os::unix::fs::symlink(&outside, &link).unwrap();
        write_through_path::<io::Error>(&link, |p| std::fs::write(p, "plot\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious\n");
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "plot\n");
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_this_processes_open_file_is_written_through_not_replaced() {
        // /dev/stdout is a link to /proc/self/fd/1: replacing it would put a file in /dev. A
        // private link to /proc/self/fd/N of a file this test holds stands for it.
        use std::os::unix::io::AsRawFd;
        let dir = tempfile::tempdir().unwrap();
        let file_path = dir.path().join("opened-by-the-shell.csv");
        let file = File::create(&file_path).unwrap();
        let link = dir.path().join("stdout");
        std::os::unix::fs::symlink(format!("/proc/self/fd/{}", file.as_raw_fd()), &link).unwrap();
        assert_eq!(target_kind(&link).unwrap(), TargetKind::Special);
        write_atomic(&link, b"through\n").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&file_path).unwrap(), "through\n");
        assert_eq!(
            target_kind(Path::new("/dev/stdout")).unwrap(),
            TargetKind::Special
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_directly_and_stays_a_fifo() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("f");
        let status = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(status.success());
        assert_eq!(target_kind(&fifo).unwrap(), TargetKind::Special);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        write_atomic(&fifo, b"through the pipe\n").unwrap();
        assert_eq!(reader.join().unwrap(), "through the pipe\n");
        let ty = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        assert!(ty.is_fifo(), "the FIFO is still a FIFO");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn new_files_follow_the_umask_and_old_ones_keep_their_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("new.csv");
        write_atomic(&path, b"x\n").unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        // What open(2) gives a new file with mode 0666 under this process's umask.
        let probe = dir.path().join("probe");
        File::create(&probe).unwrap();
        let expected = std::fs::metadata(&probe).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, expected, "{mode:o} against {expected:o}");
        assert_ne!(mode, 0o600, "not tempfile's private mode");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_atomic(&path, b"y\n").unwrap();
        let kept = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(kept, 0o640);
    }

    #[test]
    fn a_partial_left_by_a_killed_run_is_removed_by_the_next_write_a_live_one_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.npy");
        let stale = dir.path().join(".out.npy.Ab12Cd.partial");
        std::fs::write(&stale, "half a run").unwrap();
        let other = dir.path().join(".out.npy.mine.partial"); // not tempfile's pattern
        std::fs::write(&other, "the user's").unwrap();
        let live = AtomicFile::create(&path).unwrap();
        let live_path = live.temp_path().unwrap().to_path_buf();
        assert!(!stale.exists(), "the stale partial is removed");
        assert!(other.exists());
        // A second writer of the same target leaves the live writer's partial alone.
        assert_eq!(remove_stale_partials(&path), 0);
        assert!(live_path.exists());
        live.commit().unwrap();
        assert!(path.exists() && !live_path.exists());
    }

    #[test]
    fn a_directory_is_never_an_output_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = AtomicFile::create(dir.path()).unwrap_err().to_string();
        assert!(err.contains("is a directory"), "{err}");
        let slash = format!("{}/nothing/", dir.path().display());
        let err = AtomicFile::create(Path::new(&slash))
            .unwrap_err()
            .to_string();
        assert!(err.contains("is a directory"), "{err}");
    }
}
