//! Dynamixel Protocol 2.0 packets, written from the ROBOTIS e-manual independently of the
//! `dynamixel2` client crate, so that the virtual servos of `proprio-virtual` check the client
//! rather than share its code.
//!
//! A packet is `FF FF FD 00 | ID | LEN_L LEN_H | INST | (ERR) | PARAMS... | CRC_L CRC_H`, where
//! `LEN` counts the instruction, the error byte of a status packet, the (stuffed) parameters and
//! the CRC. The CRC is CRC-16 with polynomial `0x8005`, initial value 0, no reflection
//! (CRC-16/BUYPASS), computed over every byte before it, header included, after byte stuffing.
//! Byte stuffing inserts `FD` after each `FF FF FD` in the instruction..parameter bytes.

/// The packet header, including the reserved byte.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast ID.
pub const BROADCAST_ID: u8 = 0xFE;

/// Instruction codes (e-manual, Protocol 2.0 "Instruction").
pub mod inst {
    pub const PING: u8 = 0x01;
    pub const READ: u8 = 0x02;
    pub const WRITE: u8 = 0x03;
    pub const REG_WRITE: u8 = 0x04;
    pub const ACTION: u8 = 0x05;
    pub const REBOOT: u8 = 0x08;
    pub const STATUS: u8 = 0x55;
    pub const SYNC_READ: u8 = 0x82;
    pub const SYNC_WRITE: u8 = 0x83;
    /// Fast sync read: one status packet (ID `0xFE`) carrying every servo's data.
    pub const FAST_SYNC_READ: u8 = 0x8A;
    pub const BULK_READ: u8 = 0x92;
    pub const BULK_WRITE: u8 = 0x93;
}

/// Error numbers of a status packet (bits 0..6 of its error byte); bit 7 is the alert bit.
pub mod status_error {
    pub const RESULT_FAIL: u8 = 0x01;
    pub const INSTRUCTION: u8 = 0x02;
    pub const CRC: u8 = 0x03;
    pub const DATA_RANGE: u8 = 0x04;
    pub const DATA_LENGTH: u8 = 0x05;
    pub const DATA_LIMIT: u8 = 0x06;
    pub const ACCESS: u8 = 0x07;
    pub const ALERT: u8 = 0x80;
}

/// CRC-16 of Protocol 2.0 (polynomial `0x8005`, MSB first), continuing from `crc`.
pub fn crc16(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// Inserts a stuffing `FD` after every `FF FF FD` run.
pub fn stuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 2);
    for &b in body {
        out.push(b);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            // Only a run that is itself unstuffed data counts: the check above sees the data
            // just pushed, and a stuffing byte is never followed by a re-check of itself.
            out.push(0xFD);
        }
    }
    out
}

/// Removes the stuffing `FD` after every `FF FF FD` run.
pub fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        out.push(body[i]);
        if i + 3 < body.len() && body[i..i + 4] == [0xFF, 0xFF, 0xFD, 0xFD] {
            out.extend_from_slice(&body[i + 1..i + 3]);
            i += 4;
            continue;
        }
        i += 1;
    }
    out
}

/// Encodes a packet: `payload` is the instruction byte, the error byte for a status packet, and
/// the parameters, unstuffed.
pub fn encode(id: u8, payload: &[u8]) -> Vec<u8> {
    let body = stuff(payload);
    let len = (body.len() + 2) as u16;
    let mut p = Vec::with_capacity(body.len() + 9);
    p.extend_from_slice(&HEADER);
    p.push(id);
    p.extend_from_slice(&len.to_le_bytes());
    p.extend_from_slice(&body);
    let crc = crc16(0, &p);
    p.extend_from_slice(&crc.to_le_bytes());
    p
}

/// An instruction packet.
pub fn instruction(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut payload = vec![instruction];
    payload.extend_from_slice(params);
    encode(id, &payload)
}

/// A status packet.
pub fn status(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let mut payload = vec![inst::STATUS, error];
    payload.extend_from_slice(params);
    encode(id, &payload)
}

/// A packet taken off the wire, after its CRC was checked and the stuffing removed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    pub id: u8,
    /// The instruction byte (`0x55` for a status packet).
    pub instruction: u8,
    /// The parameters (for a status packet, the error byte first).
    pub params: Vec<u8>,
}

/// What [`parse`] found at the front of a buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// Not a whole packet yet; keep the bytes and read more.
    Incomplete,
    /// A packet, and how many bytes of the buffer it (and any garbage before it) took.
    Packet(Packet, usize),
    /// A packet whose CRC did not match, and how many bytes to drop.
    BadCrc {
        id: u8,
        consumed: usize,
        received: u16,
        computed: u16,
    },
    /// Garbage without a header: drop this many bytes.
    Garbage(usize),
}

/// Finds the first packet in `buf` (skipping garbage before its header).
pub fn parse(buf: &[u8]) -> Parsed {
    let start = match buf.windows(4).position(|w| w == HEADER) {
        Some(s) => s,
        None => {
            // Keep a possible partial header at the end.
            let keep = (1..4.min(buf.len() + 1))
                .rev()
                .find(|&k| buf.len() >= k && buf[buf.len() - k..] == HEADER[..k])
                .unwrap_or(0);
            return if buf.len() - keep > 0 {
                Parsed::Garbage(buf.len() - keep)
            } else {
                Parsed::Incomplete
            };
        }
    };
    if start > 0 {
        return Parsed::Garbage(start);
    }
    if buf.len() < 7 {
        return Parsed::Incomplete;
    }
    let id = buf[4];
    let len = u16::from_le_bytes([buf[5], buf[6]]) as usize;
    if len < 3 {
        return Parsed::Garbage(4);
    }
    let total = 7 + len;
    if buf.len() < total {
        return Parsed::Incomplete;
    }
    let received = u16::from_le_bytes([buf[total - 2], buf[total - 1]]);
    let computed = crc16(0, &buf[..total - 2]);
    if received != computed {
        return Parsed::BadCrc {
            id,
            consumed: total,
            received,
            computed,
        };
    }
    let body = unstuff(&buf[7..total - 2]);
    Parsed::Packet(
        Packet {
            id,
            instruction: body[0],
            params: body[1..].to_vec(),
        },
        total,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    // Worked examples of the ROBOTIS e-manual, Protocol 2.0, "Instruction Details".
    #[test]
    fn emanual_instruction_examples() {
        assert_eq!(
            instruction(1, inst::PING, &[]),
            hex("FF FF FD 00 01 03 00 01 19 4E")
        );
        assert_eq!(
            instruction(0xFE, inst::PING, &[]),
            hex("FF FF FD 00 FE 03 00 01 31 42")
        );
        assert_eq!(
            instruction(1, inst::READ, &[0x84, 0x00, 0x04, 0x00]),
            hex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
        );
        assert_eq!(
            instruction(1, inst::WRITE, &[0x74, 0x00, 0x00, 0x02, 0x00, 0x00]),
            hex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
        );
        assert_eq!(
            instruction(0xFE, inst::SYNC_READ, &[0x84, 0x00, 0x04, 0x00, 0x01, 0x02]),
            hex("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
        );
        assert_eq!(
            instruction(
                0xFE,
                inst::SYNC_WRITE,
                &hex("74 00 04 00 01 96 00 00 00 02 AA 00 00 00")
            ),
            hex("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
        );
        assert_eq!(
            instruction(1, inst::ACTION, &[]),
            hex("FF FF FD 00 01 03 00 05 02 CE")
        );
        assert_eq!(
            instruction(1, inst::REBOOT, &[]),
            hex("FF FF FD 00 01 03 00 08 2F 4E")
        );
    }

    #[test]
    fn emanual_status_examples() {
        assert_eq!(
            status(1, 0, &[0x06, 0x04, 0x26]),
            hex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
        );
        assert_eq!(
            status(2, 0, &[0x06, 0x04, 0x26]),
            hex("FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D")
        );
        assert_eq!(
            status(1, 0, &[0xA6, 0, 0, 0]),
            hex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
        );
        assert_eq!(
            status(2, 0, &[0x1F, 0x08, 0, 0]),
            hex("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE")
        );
        assert_eq!(status(1, 0, &[]), hex("FF FF FD 00 01 04 00 55 00 A1 0C"));
    }

    #[test]
    fn parse_skips_garbage_and_checks_crc() {
        let mut buf = vec![0x12, 0xFF];
        buf.extend(status(1, 0, &[0xA6, 0, 0, 0]));
        assert_eq!(parse(&buf), Parsed::Garbage(2));
        let p = parse(&buf[2..]);
        match p {
            Parsed::Packet(p, n) => {
                assert_eq!((p.id, p.instruction, n), (1, inst::STATUS, 15));
                assert_eq!(p.params, vec![0, 0xA6, 0, 0, 0]);
            }
            other => panic!("{other:?}"),
        }
        let mut bad = status(1, 0, &[1, 2]);
        let n = bad.len();
        bad[n - 1] ^= 0xFF;
        assert!(matches!(parse(&bad), Parsed::BadCrc { id: 1, .. }));
        assert_eq!(parse(&bad[..6]), Parsed::Incomplete);
        assert_eq!(parse(&[0xFF, 0xFF]), Parsed::Incomplete);
    }

    #[test]
    fn stuffing_round_trips() {
        let data = [0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x01, 0xFF, 0xFF, 0xFD];
        let s = stuff(&data);
        assert_eq!(
            s,
            vec![0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x01, 0xFF, 0xFF, 0xFD, 0xFD]
        );
        assert_eq!(unstuff(&s), data.to_vec());
        let p = instruction(1, inst::WRITE, &data);
        match parse(&p) {
            Parsed::Packet(pk, _) => assert_eq!(pk.params, data.to_vec()),
            other => panic!("{other:?}"),
        }
    }
}
