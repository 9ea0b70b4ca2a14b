//! Size limits for the files `motion` reads (see `docs/formats.md`,
//! "Resource limits"): a file is read only up to its limit, so a huge file,
//! a pipe or a device such as `/dev/zero` ends in an error, not in memory
//! growing until the process dies.

use std::io::Read;
use std::path::Path;

/// Largest rig map read (bytes).
pub const MAX_RIG_MAP_BYTES: u64 = 1 << 20;

/// Reads a UTF-8 text file of at most `max` bytes. The error is a sentence
/// without the file name (callers add it).
pub(crate) fn read_text(path: &Path, max: u64) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(max + 1).read_to_end(&mut bytes).map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max {
        return Err(format!("larger than the {max} bytes such a file may have"));
    }
    String::from_utf8(bytes).map_err(|e| format!("not UTF-8 text ({e})"))
}
