//! The CPU cost of one servo-bus cycle's rules (the event core over a link whose servos answer
//! at once, so no wire time is counted), for both transports, and (printed first) the wire time
//! of the same cycle at 1 Mbps and at 115200 baud from the timing model. The codec's own
//! encoding and decoding cost is benchmarked in `hexapod-dynamixel` (`cargo bench -p
//! hexapod-dynamixel`).
//!
//! Run: `cargo bench -p hexapod-servo-bus`.

use std::time::Duration;

use divan::{Bencher, black_box};
use hexapod_dynamixel::limit::{GoalLimiter, SlewLimit};
use hexapod_servo_bus::bus::{BusCounters, BusError, Reply};
use hexapod_servo_bus::core::{Input, ServoCore};
use hexapod_servo_bus::timing::{self, BusTiming, STATE_BLOCK_LEN};
use hexapod_servo_bus::{DriverConfig, ServoLink, Transport};
use hexapod_types::{JOINTS, JointTargets, RobotDescription};

fn main() {
    for (t, baud) in [
        (Transport::Direct, 1_000_000),
        (Transport::Arbotix, 115_200),
    ] {
        let timing = BusTiming::new(t, baud, timing::return_delay_register(1_000_000));
        println!(
            "wire time per cycle, {t:?} at {baud} baud: goal write {:.3} ms, state read of 18 \
             servos {:.3} ms, full cycle {:.3} ms; at 50 Hz {} servos fit per cycle",
            timing.goal_write_us(18, false) / 1e3,
            timing.read_us(18, STATE_BLOCK_LEN) / 1e3,
            timing.cycle_us(18, false) / 1e3,
            timing::reads_per_cycle(&timing, 50.0, 2_000.0),
        );
    }
    divan::main();
}

/// 18 AX-12A that answer every read at once with the same state block: the core's cost alone.
#[derive(Debug)]
struct InstantLink {
    transport: Transport,
    counters: BusCounters,
}

/// Model 12, position 512, 12.0 V, 35 C, as a table from address 0.
fn table() -> [u8; 50] {
    let mut t = [0u8; 50];
    t[0] = 12;
    t[36..38].copy_from_slice(&512u16.to_le_bytes());
    t[42] = 120;
    t[43] = 35;
    t
}

impl ServoLink for InstantLink {
    fn transport(&self) -> Transport {
        self.transport
    }
    fn baud(&self) -> u32 {
        self.transport.default_baud()
    }
    fn reply_timeout(&self) -> Duration {
        self.transport.default_reply_timeout()
    }
    fn counters(&self) -> BusCounters {
        self.counters
    }
    fn probe(&mut self, _id: u8) -> Result<u16, BusError> {
        Ok(12)
    }
    fn read(&mut self, _id: u8, address: u8, length: u8) -> Result<Reply, BusError> {
        self.counters.requests += 1;
        let a = usize::from(address);
        Ok(Reply::new(0, &table()[a..a + usize::from(length)]))
    }
    fn read_each(
        &mut self,
        ids: &[u8],
        address: u8,
        length: u8,
        f: &mut dyn FnMut(usize, Result<Reply, BusError>) -> bool,
    ) -> Result<(), BusError> {
        for (i, id) in ids.iter().enumerate() {
            let r = self.read(*id, address, length);
            if !f(i, r) {
                break;
            }
        }
        Ok(())
    }
    fn write(&mut self, _id: u8, _address: u8, _data: &[u8]) -> Result<(), BusError> {
        Ok(())
    }
    fn write_byte_all(&mut self, _ids: &[u8], _address: u8, _value: u8) -> Result<(), BusError> {
        Ok(())
    }
    fn write_goals(&mut self, goals: &[(u8, u16, u16)], _with_speed: bool) -> Result<(), BusError> {
        black_box(goals);
        Ok(())
    }
}

fn core_cycle(b: Bencher, transport: Transport) {
    let link = InstantLink {
        transport,
        counters: BusCounters::default(),
    };
    let Ok(mut core) =
        ServoCore::start(link, &RobotDescription::phantomx(), DriverConfig::default())
    else {
        return;
    };
    let mut targets = JointTargets::default();
    let (mut now_s, mut k) = (0.0, 0u64);
    b.bench_local(|| {
        now_s += 0.02;
        k += 1;
        // Alternate the targets a little so the goals move every cycle.
        let t = if k.is_multiple_of(2) { 510 } else { 514 };
        targets.goal_ticks = [t; JOINTS];
        black_box(core.handle(Input::Targets {
            targets: black_box(&targets),
            now_s,
        }))
    });
}

/// Direct: one targets message through the core (goals, 18 reads, rules, states).
#[divan::bench]
fn core_cycle_direct(b: Bencher) {
    core_cycle(b, Transport::Direct);
}

/// Through the relay: one targets message through the core (goals, 9 reads, the error-bit poll).
#[divan::bench]
fn core_cycle_arbotix(b: Bencher) {
    core_cycle(b, Transport::Arbotix);
}

/// The servos' speed limit alone over 18 goals, every one cut (part of each core cycle above).
#[divan::bench]
fn goal_limit_18(b: Bencher) {
    let d = RobotDescription::phantomx();
    let limit = SlewLimit::from_deg(
        d.servo.model.saturation_deg_s,
        d.rad_per_tick().to_degrees(),
        0.02,
        1023,
    );
    let mut limiter = GoalLimiter::new(limit, [512u16; JOINTS]);
    let (mut now_s, mut k) = (0.0, 0u64);
    b.bench_local(|| {
        now_s += 0.02;
        k += 1;
        let t = if k.is_multiple_of(2) { 300 } else { 700 };
        black_box(limiter.limit(now_s, black_box(&[t; JOINTS])))
    });
}
