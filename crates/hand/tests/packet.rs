//! Property tests of the Protocol 2.0 packet parser: arbitrary bytes off the wire are
//! garbage, an incomplete packet, a CRC error or a packet, never a panic; every packet the
//! encoder writes parses back to itself, behind any garbage.

use proprio_hand::packet::{encode, inst, parse, status, unstuff, Packet, Parsed, HEADER};
use proptest::prelude::*;

/// Bytes that often contain the header and stuffing runs, so that every branch is reached.
fn wire() -> impl Strategy<Value = Vec<u8>> {
    let chunk = prop_oneof![
        3 => proptest::collection::vec(any::<u8>(), 0..8),
        1 => Just(HEADER.to_vec()),
        1 => Just(vec![0xFF, 0xFF, 0xFD]),
        1 => Just(vec![0xFF, 0xFF, 0xFD, 0xFD]),
        1 => (any::<u8>(), 0u16..12).prop_map(|(id, len)| {
            let mut p = HEADER.to_vec();
            p.push(id);
            p.extend_from_slice(&len.to_le_bytes());
            p
        }),
        1 => (any::<u8>(), proptest::collection::vec(any::<u8>(), 0..6))
            .prop_map(|(id, params)| status(id, 0, &params)),
    ];
    proptest::collection::vec(chunk, 0..10).prop_map(|c| c.concat())
}

/// What a parse result says to drop from the front of the buffer.
fn consumed(p: &Parsed) -> usize {
    match p {
        Parsed::Incomplete => 0,
        Parsed::Packet(_, n) | Parsed::Garbage(n) => *n,
        Parsed::BadCrc { consumed, .. } => *consumed,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// A reader's loop over any bytes: each step drops at least one byte and at most the
    /// buffer, until only an incomplete packet is left.
    #[test]
    fn any_bytes_parse_to_a_verdict(mut buf in wire()) {
        let len = buf.len();
        let mut steps = 0;
        loop {
            let p = parse(&buf);
            let n = consumed(&p);
            prop_assert!(n <= buf.len(), "{p:?} consumes {n} of {} bytes", buf.len());
            if let Parsed::Packet(ref pk, _) = p {
                prop_assert!(pk.params.len() < n);
            }
            if n == 0 {
                prop_assert_eq!(p, Parsed::Incomplete);
                break;
            }
            buf.drain(..n);
            steps += 1;
            prop_assert!(steps <= len, "the loop does not terminate");
        }
        // What is left can still become a packet: the start of a header, or a whole one.
        prop_assert!(
            HEADER.starts_with(&buf) || buf.starts_with(&HEADER),
            "kept {buf:02x?}"
        );
    }

    /// Every encoded packet, stuffing included, parses back to its id, instruction and
    /// parameters, after any garbage before its header.
    #[test]
    fn encoded_packets_parse_back(
        id in any::<u8>(),
        instruction in prop_oneof![Just(inst::STATUS), Just(inst::READ), any::<u8>()],
        params in proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(0xFD), any::<u8>()], 0..40),
        garbage in proptest::collection::vec(0u8..0xFF, 0..6),
    ) {
        let mut payload = vec![instruction];
        payload.extend_from_slice(&params);
        let packet = encode(id, &payload);
        let mut buf = garbage.clone();
        buf.extend_from_slice(&packet);
        if !garbage.is_empty() {
            prop_assert_eq!(parse(&buf), Parsed::Garbage(garbage.len()));
            buf.drain(..garbage.len());
        }
        let want = Packet { id, instruction, params: params.clone() };
        prop_assert_eq!(parse(&buf), Parsed::Packet(want, packet.len()));
        // Cut short, it is incomplete; with its last byte flipped, a CRC error.
        prop_assert_eq!(parse(&buf[..buf.len() - 1]), Parsed::Incomplete);
        let last = buf.len() - 1;
        buf[last] ^= 0x5A;
        let is_bad_crc = matches!(parse(&buf), Parsed::BadCrc { consumed, .. } if consumed == packet.len());
        prop_assert!(is_bad_crc);
    }

    /// Unstuffing any bytes never grows them.
    #[test]
    fn unstuff_never_grows(bytes in proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(0xFD), any::<u8>()], 0..64)) {
        prop_assert!(unstuff(&bytes).len() <= bytes.len());
    }
}
