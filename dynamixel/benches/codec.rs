//! The CPU cost of one bus cycle's encoding and decoding, for both transports: what the servo
//! bus pays per cycle on top of the wire time (`hexapod-servo-bus timing`).
//!
//! Run: `cargo bench -p hexapod-dynamixel`.

use divan::{Bencher, black_box};
use hexapod_dynamixel::{self as dxl, Decoded, Decoder, reg};

const IDS: [u8; 18] = [
    1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12,
];

/// The state block the servo bus reads each cycle: present position, speed, load, voltage,
/// temperature (addresses 36..44).
const STATE_BLOCK_LEN: u8 = reg::PRESENT_TEMPERATURE + 1 - reg::PRESENT_POSITION;

fn main() {
    divan::main();
}

/// The answers of 18 servos to a state-block READ, as they arrive on a direct bus.
fn direct_answers() -> Vec<u8> {
    let mut out = Vec::new();
    for id in IDS {
        dxl::status(id, 0, &[0x00, 0x02, 0, 0, 0x20, 0x04, 120, 35], &mut out).unwrap_or(());
    }
    out
}

/// The relay's one answer to a SYNC_READ of the 18 state blocks.
fn relay_answer() -> Vec<u8> {
    let data: Vec<u8> = IDS
        .iter()
        .flat_map(|_| [0x00, 0x02, 0, 0, 0x20, 0x04, 120, 35])
        .collect();
    let mut out = Vec::new();
    dxl::encode_sync_read_answer(&data, &mut out).unwrap_or(());
    out
}

/// Direct: one goal SYNC_WRITE and 18 READ requests.
#[divan::bench]
fn encode_cycle_direct(b: Bencher) {
    let goals: Vec<(u8, u16)> = IDS.iter().map(|id| (*id, 500 + u16::from(*id))).collect();
    let mut out = Vec::with_capacity(512);
    b.bench_local(|| {
        out.clear();
        let _ = dxl::sync_write_u16(reg::GOAL_POSITION, black_box(&goals), &mut out);
        for id in IDS {
            let _ = dxl::read(
                black_box(id),
                reg::PRESENT_POSITION,
                STATE_BLOCK_LEN,
                &mut out,
            );
        }
        black_box(out.len())
    });
}

/// Direct: decode the 18 answers (as one burst) into packets.
#[divan::bench]
fn decode_cycle_direct(b: Bencher) {
    let bytes = direct_answers();
    let mut d = Decoder::new();
    b.bench_local(|| {
        d.push(black_box(&bytes));
        let mut n = 0u32;
        while let Some(x) = d.next_packet() {
            if let Decoded::Packet(p) = x {
                n += u32::from(p.params()[0]);
            }
        }
        black_box(n)
    });
}

/// Through the relay: one goal SYNC_WRITE and one SYNC_READ request.
#[divan::bench]
fn encode_cycle_arbotix(b: Bencher) {
    let goals: Vec<(u8, u16)> = IDS.iter().map(|id| (*id, 500 + u16::from(*id))).collect();
    let mut out = Vec::with_capacity(512);
    b.bench_local(|| {
        out.clear();
        let _ = dxl::sync_write_u16(reg::GOAL_POSITION, black_box(&goals), &mut out);
        let _ = dxl::sync_read_request(reg::PRESENT_POSITION, STATE_BLOCK_LEN, &IDS, &mut out);
        black_box(out.len())
    });
}

/// Through the relay: decode the one answer and split it per servo.
#[divan::bench]
fn decode_cycle_arbotix(b: Bencher) {
    let bytes = relay_answer();
    let mut d = Decoder::new();
    b.bench_local(|| {
        d.push(black_box(&bytes));
        let mut n = 0u32;
        while let Some(x) = d.next_packet() {
            if let Decoded::Packet(p) = x
                && let Ok(a) = dxl::SyncReadAnswer::parse(&p, STATE_BLOCK_LEN, &IDS)
            {
                n += a.entries().filter(|(_, d)| d.is_some()).count() as u32;
            }
        }
        black_box(n)
    });
}

/// The decoder's resync cost: a burst of 18 answers with line noise between them.
#[divan::bench]
fn decode_cycle_direct_with_noise(b: Bencher) {
    let mut bytes = Vec::new();
    for chunk in direct_answers().chunks(14) {
        bytes.extend_from_slice(&[0x00, 0xFF, 0x13]);
        bytes.extend_from_slice(chunk);
    }
    let mut d = Decoder::new();
    b.bench_local(|| {
        d.push(black_box(&bytes));
        let mut n = 0u32;
        while let Some(x) = d.next_packet() {
            if let Decoded::Packet(_) = x {
                n += 1;
            }
        }
        black_box(n)
    });
}
