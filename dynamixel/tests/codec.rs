//! The codec against the ROBOTIS e-manual's worked examples, round trips both ways, and property
//! tests of the streaming decoder on arbitrary bytes.

use hexapod_dynamixel::{
    self as dxl, Decoded, Decoder, Instruction, Packet, ProtocolError, SyncReadAnswer, inst, reg,
};
use proptest::prelude::*;

fn decode_all(bytes: &[u8]) -> (Vec<Packet>, Vec<ProtocolError>) {
    let mut d = Decoder::new();
    d.push(bytes);
    let (mut ok, mut bad) = (Vec::new(), Vec::new());
    while let Some(x) = d.next_packet() {
        match x {
            Decoded::Packet(p) => ok.push(p),
            Decoded::Error(e) => bad.push(e),
        }
    }
    (ok, bad)
}

#[test]
fn ping_and_its_status_match_the_manual() {
    let mut out = Vec::new();
    dxl::ping(1, &mut out).unwrap();
    assert_eq!(out, [0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB]);
    out.clear();
    dxl::status(1, 0, &[], &mut out).unwrap();
    assert_eq!(out, [0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC]);
}

#[test]
fn read_temperature_matches_the_manual() {
    let mut out = Vec::new();
    dxl::read(1, reg::PRESENT_TEMPERATURE, 1, &mut out).unwrap();
    assert_eq!(out, [0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC]);
    let (req, _) = Packet::parse(&out).unwrap();
    assert_eq!(
        req.instruction().unwrap(),
        Instruction::Read {
            address: 0x2B,
            length: 1
        }
    );
    out.clear();
    // The servo answers 32 degrees C.
    dxl::status(1, 0, &[0x20], &mut out).unwrap();
    assert_eq!(out, [0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB]);
}

#[test]
fn sync_write_matches_the_manual() {
    // The manual's example: goal position and speed of IDs 0..3.
    let mut out = Vec::new();
    dxl::sync_write_goal_and_speed(
        &[
            (0, 0x010, 0x150),
            (1, 0x220, 0x360),
            (2, 0x030, 0x170),
            (3, 0x220, 0x380),
        ],
        &mut out,
    )
    .unwrap();
    assert_eq!(
        out,
        [
            0xFF, 0xFF, 0xFE, 0x18, 0x83, 0x1E, 0x04, 0x00, 0x10, 0x00, 0x50, 0x01, 0x01, 0x20,
            0x02, 0x60, 0x03, 0x02, 0x30, 0x00, 0x70, 0x01, 0x03, 0x20, 0x02, 0x80, 0x03, 0x12
        ]
    );
    let (p, _) = Packet::parse(&out).unwrap();
    let Instruction::SyncWrite(sw) = p.instruction().unwrap() else {
        panic!("not a sync write")
    };
    assert_eq!((sw.address, sw.data_len), (reg::GOAL_POSITION, 4));
    assert_eq!(sw.data_for(2), Some(&[0x30, 0x00, 0x70, 0x01][..]));
    assert_eq!(sw.data_for(9), None);
    assert_eq!(sw.entries().count(), 4);
}

#[test]
fn sync_write_of_18_goal_positions_is_62_bytes() {
    let values: Vec<(u8, u16)> = (1..=18).map(|id| (id, 512)).collect();
    let mut out = Vec::new();
    dxl::sync_write_u16(reg::GOAL_POSITION, &values, &mut out).unwrap();
    assert_eq!(out.len(), 62);
    assert_eq!(out.len(), dxl::sync_write_len(2, 18));
    let speeds: Vec<(u8, u16, u16)> = (1..=18).map(|id| (id, 512, 100)).collect();
    out.clear();
    dxl::sync_write_goal_and_speed(&speeds, &mut out).unwrap();
    assert_eq!(out.len(), 98);
}

#[test]
fn builders_refuse_bad_input() {
    let mut out = Vec::new();
    assert_eq!(dxl::ping(255, &mut out), Err(ProtocolError::InvalidId(255)));
    assert!(matches!(
        dxl::sync_write(30, 2, [(1u8, &[1u8][..])], &mut out),
        Err(ProtocolError::DataLength { want: 2, got: 1 })
    ));
    assert!(dxl::sync_write(30, 2, std::iter::empty(), &mut out).is_err());
    assert!(dxl::sync_write(30, 2, [(254u8, &[1u8, 2][..])], &mut out).is_err());
    assert!(dxl::write(1, 30, &[], &mut out).is_err());
    assert!(dxl::write(1, 30, &[0; 253], &mut out).is_err());
    assert!(dxl::read(1, 30, 0, &mut out).is_err());
    // 85 servos x 2 bytes + 2 = 257 parameters: too many for one packet.
    let many: Vec<(u8, u16)> = (0..85).map(|id| (id, 0)).collect();
    assert!(matches!(
        dxl::sync_write_u16(30, &many, &mut out),
        Err(ProtocolError::TooManyParams(_))
    ));
    assert!(out.is_empty(), "nothing is written on error");
}

#[test]
fn arbotix_sync_read_request_and_answer_round_trip() {
    let mut out = Vec::new();
    dxl::sync_read_request(reg::PRESENT_POSITION, 2, &[1, 2, 3], &mut out).unwrap();
    assert_eq!(out.len(), dxl::sync_read_len(2, 3).0);
    assert_eq!(&out[..5], &[0xFF, 0xFF, 0xFE, 0x07, 0x84]);
    let (req, _) = Packet::parse(&out).unwrap();
    let Instruction::SyncRead {
        address,
        length,
        ids,
    } = req.instruction().unwrap()
    else {
        panic!("not a sync read")
    };
    assert_eq!((address, length, ids), (36, 2, &[1u8, 2, 3][..]));
    // Servo 2 is silent: the relay fills its bytes with FF.
    out.clear();
    dxl::encode_sync_read_answer(&[0x00, 0x02, 0xFF, 0xFF, 0x10, 0x01], &mut out).unwrap();
    assert_eq!(out.len(), dxl::sync_read_len(2, 3).1);
    let (ans, _) = Packet::parse(&out).unwrap();
    let a = SyncReadAnswer::parse(&ans, 2, &[1, 2, 3]).unwrap();
    let got: Vec<_> = a.entries().collect();
    assert_eq!(
        got,
        [
            (1, Some(&[0x00, 0x02][..])),
            (2, None),
            (3, Some(&[0x10, 0x01][..]))
        ]
    );
    assert!(SyncReadAnswer::parse(&ans, 2, &[1, 2]).is_err());
}

#[test]
fn decoder_resyncs_after_garbage_and_a_corrupt_frame() {
    let mut good = Vec::new();
    dxl::status(3, 0x20, &[0x00, 0x02], &mut good).unwrap();
    let mut corrupt = good.clone();
    corrupt[5] ^= 0x40;
    let mut stream = vec![0x00, 0x13, 0xFF, 0x42];
    stream.extend(&corrupt);
    stream.extend([0xFF, 0xFF, 0xFF]); // extra header bytes
    stream.extend(&good[2..]);
    let (ok, bad) = decode_all(&stream);
    assert_eq!(ok.len(), 1);
    assert_eq!(
        (ok[0].id, ok[0].error(), ok[0].params()),
        (3, 0x20, &[0, 2][..])
    );
    assert!(matches!(bad[..], [ProtocolError::Checksum { id: 3, .. }]));
}

#[test]
fn decoder_finds_a_packet_hidden_inside_a_false_header() {
    // A false header whose LEN swallows the real packet that follows it.
    let mut good = Vec::new();
    dxl::status(5, 0, &[0x77], &mut good).unwrap();
    let mut stream = vec![0xFF, 0xFF, 0x09, 0x08];
    stream.extend(&good);
    stream.extend([0u8; 6]);
    let (ok, _) = decode_all(&stream);
    assert_eq!(ok.len(), 1);
    assert_eq!(ok[0].to_bytes(), good);
}

#[test]
fn decoder_takes_byte_by_byte_input() {
    let mut bytes = Vec::new();
    dxl::status(7, 0, &[1, 2, 3, 4], &mut bytes).unwrap();
    dxl::status(8, 4, &[], &mut bytes).unwrap();
    let mut d = Decoder::new();
    let mut ids = Vec::new();
    for b in &bytes {
        d.push(&[*b]);
        while let Some(x) = d.next_packet() {
            if let Decoded::Packet(p) = x {
                ids.push((p.id, p.error()));
            }
        }
    }
    assert_eq!(ids, [(7, 0), (8, 4)]);
    assert_eq!(d.stats().packets, 2);
    assert_eq!(d.stats().bytes_skipped, 0);
    assert_eq!(d.buffered(), 0);
}

#[test]
fn length_below_two_is_a_framing_error_not_a_stall() {
    let (ok, bad) = decode_all(&[0xFF, 0xFF, 0x01, 0x01, 0x00, 0xFD]);
    assert!(ok.is_empty());
    assert_eq!(bad, [ProtocolError::BadLength(1)]);
}

#[test]
fn unknown_instruction_and_bad_params_are_reported() {
    let p = Packet::new(1, 0x55, &[]).unwrap();
    assert_eq!(p.instruction().unwrap(), Instruction::Unknown(0x55));
    let p = Packet::new(1, inst::READ, &[36]).unwrap();
    assert!(matches!(
        p.instruction(),
        Err(ProtocolError::BadParams { instruction: 2, .. })
    ));
    let p = Packet::new(254, inst::SYNC_WRITE, &[30, 2, 1, 0]).unwrap();
    assert!(p.instruction().is_err());
}

#[test]
fn wire_times_at_both_bauds() {
    // 62 bytes of goal positions: 0.62 ms at 1 Mbps, 5.38 ms at 115200.
    assert!((dxl::wire_time_us(62, 1_000_000) - 620.0).abs() < 1e-9);
    assert!((dxl::wire_time_us(62, 115_200) - 5381.94).abs() < 0.01);
}

fn arb_packet() -> impl Strategy<Value = Packet> {
    (
        0u8..=254,
        any::<u8>(),
        proptest::collection::vec(any::<u8>(), 0..=253),
    )
        .prop_filter_map("a packet", |(id, code, params)| {
            Packet::new(id, code, &params).ok()
        })
}

proptest! {
    #[test]
    fn packets_round_trip(p in arb_packet()) {
        let bytes = p.to_bytes();
        prop_assert_eq!(bytes.len(), p.wire_len());
        let (q, used) = Packet::parse(&bytes).unwrap();
        prop_assert_eq!(used, bytes.len());
        prop_assert_eq!(q, p);
    }

    #[test]
    fn decoder_never_panics_and_only_yields_valid_frames(
        bytes in proptest::collection::vec(prop_oneof![Just(0xFFu8), any::<u8>()], 0..600),
        chunk in 1usize..64,
    ) {
        let mut d = Decoder::new();
        let mut found = Vec::new();
        for c in bytes.chunks(chunk) {
            d.push(c);
            while let Some(x) = d.next_packet() {
                if let Decoded::Packet(p) = x {
                    found.push(p);
                }
            }
        }
        prop_assert_eq!(d.stats().packets, found.len() as u64);
        for p in found {
            // Each packet's exact bytes, checksum included, were in the input.
            let wire = p.to_bytes();
            prop_assert_eq!(dxl::checksum(&wire[2..wire.len() - 1]), wire[wire.len() - 1]);
            prop_assert!(bytes.windows(wire.len()).any(|w| w == &wire[..]), "{:?}", p);
        }
        prop_assert!(d.buffered() <= dxl::MAX_PACKET_LEN);
    }

    #[test]
    fn packets_survive_surrounding_garbage(
        p in arb_packet(),
        before in proptest::collection::vec(0u8..0xFF, 0..40),
        after in proptest::collection::vec(any::<u8>(), 0..40),
    ) {
        // Garbage without FF before the packet cannot form a header, so the packet must be found.
        let mut stream = before.clone();
        stream.extend(p.to_bytes());
        stream.extend(after);
        let (ok, _) = decode_all(&stream);
        prop_assert!(ok.first() == Some(&p), "{:?}", ok.first());
    }
}
