//! The records of one MCAP chunk, from bytes that may be damaged or hostile.
//!
//! The mcap crate's `ChunkReader` trusts the record lengths inside a compressed chunk for
//! memory before the chunk's CRC is checked: a 100-byte file whose zstd chunk holds a record
//! header claiming 2^40 bytes makes it reserve 1 TiB, and the process aborts. Here the chunk is
//! decompressed into a buffer that grows only with the output actually produced, never beyond
//! the size the chunk header declares nor [`MAX_CHUNK_BYTES`]; its CRC is checked; then its
//! records are walked with every length checked against what remains.

use std::io::Read;

use mcap::records::{ChunkHeader, Record};

/// The largest decompressed chunk accepted. rosbag2 and this crate's writer cut chunks at a
/// few hundred KiB (a chunk grows past that only by one message larger than the chunk size).
pub(crate) const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// The records of the chunk with `header` and compressed `data`, or why it is damaged (the
/// reason names the byte offset within the decompressed chunk where it applies).
pub(crate) fn records(header: &ChunkHeader, data: &[u8]) -> Result<Vec<Record<'static>>, String> {
    let declared = header.uncompressed_size;
    if declared > MAX_CHUNK_BYTES {
        return Err(format!(
            "the chunk declares {declared} bytes uncompressed, more than the {MAX_CHUNK_BYTES} \
             accepted"
        ));
    }
    let content = decompress(&header.compression, data, declared)?;
    if content.len() as u64 != declared {
        return Err(format!(
            "the chunk decompresses to {} bytes, its header declares {declared}",
            content.len()
        ));
    }
    if header.uncompressed_crc != 0 {
        let calculated = crc32fast::hash(&content);
        if calculated != header.uncompressed_crc {
            return Err(format!(
                "chunk CRC mismatch: the header says {:#010x}, the content's is {calculated:#010x}",
                header.uncompressed_crc
            ));
        }
    }
    walk(&content)
}

/// The chunk's content, at most `declared + 1` bytes (one more shows a chunk that holds more
/// than it declares).
fn decompress(compression: &str, data: &[u8], declared: u64) -> Result<Vec<u8>, String> {
    let limit = declared + 1;
    let mut out = Vec::new();
    let read = match compression {
        "" => {
            out.extend_from_slice(&data[..data.len().min(limit as usize)]);
            Ok(out.len())
        }
        "zstd" => zstd::stream::read::Decoder::with_buffer(data)
            .and_then(|d| d.take(limit).read_to_end(&mut out)),
        "lz4" => lz4::Decoder::new(data).and_then(|d| d.take(limit).read_to_end(&mut out)),
        other => return Err(format!("unsupported chunk compression {other:?}")),
    };
    read.map_err(|e| {
        format!(
            "{compression} decompression failed after {} bytes: {e}",
            out.len()
        )
    })?;
    Ok(out)
}

/// The records in a decompressed chunk, each length checked against the bytes left.
fn walk(content: &[u8]) -> Result<Vec<Record<'static>>, String> {
    let mut records = Vec::new();
    let mut at = 0usize;
    while at < content.len() {
        let left = content.len() - at;
        if left < 9 {
            return Err(format!(
                "a record header at byte {at} of the chunk is cut short: {left} of 9 bytes"
            ));
        }
        let opcode = content[at];
        let len = u64::from_le_bytes(content[at + 1..at + 9].try_into().expect("8 bytes"));
        if len > (left - 9) as u64 {
            return Err(format!(
                "the record at byte {at} of the chunk (opcode {opcode:#04x}) claims {len} bytes, \
                 {} remain",
                left - 9
            ));
        }
        let body = &content[at + 9..at + 9 + len as usize];
        let record = mcap::parse_record(opcode, body).map_err(|e| {
            format!("the record at byte {at} of the chunk (opcode {opcode:#04x}): {e}")
        })?;
        records.push(record.into_owned());
        at += 9 + len as usize;
    }
    Ok(records)
}
