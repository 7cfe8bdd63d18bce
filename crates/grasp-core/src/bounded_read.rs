//! Reading a file that a user named: regular files only, opened without blocking, never more
//! than a cap of bytes.
//!
//! Every reader of the crate (meshes, URDF, episode logs, policy archives, decomposition cache
//! entries) goes through here, so that none of them can be made to hang or to fill memory by
//! the path it is given: a FIFO blocks a plain `open` until a writer appears and then streams
//! without end, `/dev/zero` (or a link to it) never ends, and a directory or a socket is not
//! data at all. The file's type is checked on the path before it is opened (so that opening a
//! device has no side effect) and again on the opened handle (so that a file swapped in
//! between is caught too); the open itself is non-blocking, and the read stops one byte past
//! the cap.

use std::fmt;
use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

use thiserror::Error;

/// What a path names when it is not a regular file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A directory.
    Directory,
    /// A named pipe.
    Fifo,
    /// A Unix domain socket.
    Socket,
    /// A character device (`/dev/zero`, a terminal).
    CharDevice,
    /// A block device (a disk).
    BlockDevice,
    /// Anything else the platform reports.
    Other,
}

impl fmt::Display for FileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FileKind::Directory => "a directory",
            FileKind::Fifo => "a FIFO",
            FileKind::Socket => "a socket",
            FileKind::CharDevice => "a character device",
            FileKind::BlockDevice => "a block device",
            FileKind::Other => "a special file of another kind",
        })
    }
}

/// Why a file could not be read; the readers wrap it in their own error, which names the file.
#[derive(Debug, Error)]
pub enum ReadError {
    /// The file could not be opened, inspected or read.
    #[error("{0}")]
    Io(#[source] std::io::Error),
    /// The path names something other than a regular file.
    #[error("not a regular file ({0})")]
    NotRegular(FileKind),
    /// The file is larger than the reader's cap.
    #[error("file is {bytes} bytes, above the limit of {limit} bytes")]
    TooLarge {
        /// Its size (the cap plus one when the file grew while it was read).
        bytes: u64,
        /// The cap.
        limit: u64,
    },
}

/// The kind of a non-regular file, `None` for a regular one.
fn irregular_kind(meta: &Metadata) -> Option<FileKind> {
    let t = meta.file_type();
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some(FileKind::Directory);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some(FileKind::Fifo);
        }
        if t.is_socket() {
            return Some(FileKind::Socket);
        }
        if t.is_char_device() {
            return Some(FileKind::CharDevice);
        }
        if t.is_block_device() {
            return Some(FileKind::BlockDevice);
        }
    }
    Some(FileKind::Other)
}

/// Opens `path` for reading if it is a regular file of at most `limit` bytes; returns the
/// handle and the file's size.
///
/// For readers that stream from the handle (a zip archive seeks); they must bound what they
/// read themselves, as the file may grow after the size was taken.
pub fn open_regular(path: &Path, limit: u64) -> Result<(File, u64), ReadError> {
    // Symbolic links are followed: a link to a regular file is fine, a link to /dev/zero not.
    let before = std::fs::metadata(path).map_err(ReadError::Io)?;
    if let Some(kind) = irregular_kind(&before) {
        return Err(ReadError::NotRegular(kind));
    }
    let file = open_nonblocking(path).map_err(ReadError::Io)?;
    let meta = file.metadata().map_err(ReadError::Io)?;
    if let Some(kind) = irregular_kind(&meta) {
        return Err(ReadError::NotRegular(kind));
    }
    let bytes = meta.len();
    if bytes > limit {
        return Err(ReadError::TooLarge { bytes, limit });
    }
    Ok((file, bytes))
}

/// The whole content of the regular file `path`, refused unread when it is larger than
/// `limit` bytes (and refused when it grows past `limit` while being read).
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let (file, bytes) = open_regular(path, limit)?;
    // The size is a hint only; the file may have shrunk or grown since.
    let mut data = Vec::with_capacity(usize::try_from(bytes).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut data)
        .map_err(ReadError::Io)?;
    if data.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            bytes: data.len() as u64,
            limit,
        });
    }
    Ok(data)
}

/// Opens without waiting: a FIFO without a writer would block a plain `open` for good.
/// `O_NONBLOCK` has no effect on reading a regular file, the only kind read afterwards.
#[cfg(unix)]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
}

/// Elsewhere opening a file does not block; the type checks still apply.
#[cfg(not(unix))]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    File::open(path)
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_fifos_are_named_and_regular_files_capped() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_regular(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file (a character device)");
        let e = read_regular(dir.path(), 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file (a directory)");
        let fifo = dir.path().join("p");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let e = read_regular(&fifo, 1 << 20).unwrap_err();
            assert_eq!(e.to_string(), "not a regular file (a FIFO)");
        }
        let file = dir.path().join("f");
        std::fs::write(&file, b"12345").unwrap();
        assert_eq!(read_regular(&file, 5).unwrap(), b"12345");
        let e = read_regular(&file, 4).unwrap_err();
        assert_eq!(e.to_string(), "file is 5 bytes, above the limit of 4 bytes");
        assert!(matches!(
            read_regular(&dir.path().join("missing"), 4),
            Err(ReadError::Io(_))
        ));
    }
}
