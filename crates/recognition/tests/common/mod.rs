//! What recognition's test files share: reading and rewriting a model file's JSON header
//! (layout: bundle.rs: magic and version, CRC of the rest, header length, header, payload).
#![allow(dead_code)] // each test file uses its own part

/// The JSON header of a model file's bytes.
pub fn header(bytes: &[u8]) -> serde_json::Value {
    let n = u64::from_le_bytes(bytes[16..24].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[24..24 + n]).unwrap()
}

/// The model file's bytes with another header, the checksum recomputed.
pub fn with_header(bytes: &[u8], header: &serde_json::Value) -> Vec<u8> {
    let body = &bytes[16..];
    let n = u64::from_le_bytes(body[..8].try_into().unwrap()) as usize;
    let header = serde_json::to_vec(header).unwrap();
    let mut new_body = (header.len() as u64).to_le_bytes().to_vec();
    new_body.extend_from_slice(&header);
    new_body.extend_from_slice(&body[8 + n..]);
    let mut out = bytes[..12].to_vec();
    out.extend_from_slice(&crc32fast::hash(&new_body).to_le_bytes());
    out.extend_from_slice(&new_body);
    out
}
