//! Opening an input file for the CSV readers: plain text, or gzip-compressed (recognised by
//! its magic bytes, whatever its name), decompressed as it is read, so that a `.csv.gz`
//! recording (BROAD's trials are shipped so) reads exactly as its `.csv` would.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use flate2::read::MultiGzDecoder;

use crate::csv_error::CsvError;

/// The first two bytes of every gzip member (RFC 1952).
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// An opened input: its reader, its name for errors, and its length in bytes when known (a
/// plain file's; none for a compressed one, whose decompressed length is not).
pub struct Input {
    /// The bytes of the text, decompressed if need be.
    pub reader: Box<dyn Read + Send>,
    /// The path as errors name it.
    pub origin: String,
    /// The text's length, bytes, when known.
    pub bytes: Option<u64>,
    /// Whether the file is gzip-compressed.
    pub compressed: bool,
}

/// Open `path` for reading: a gzip file (every member of it, as `zcat` reads) decompressed as
/// it is read, any other file as it is. Errors name the path.
pub fn open_input(path: &Path) -> Result<Input, CsvError> {
    let origin = path.display().to_string();
    let io = |source| CsvError::Io {
        path: origin.clone(),
        source,
    };
    let mut file = File::open(path).map_err(io)?;
    let mut magic = [0u8; 2];
    let mut read = 0;
    while read < magic.len() {
        match file.read(&mut magic[read..]).map_err(io)? {
            0 => break,
            k => read += k,
        }
    }
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    if read == magic.len() && magic == GZIP_MAGIC {
        return Ok(Input {
            reader: Box::new(MultiGzDecoder::new(file)),
            origin,
            bytes: None,
            compressed: true,
        });
    }
    let bytes = file.metadata().ok().map(|m| m.len());
    Ok(Input {
        reader: Box::new(file),
        origin,
        bytes,
        compressed: false,
    })
}
