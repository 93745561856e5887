//! The wire time of one bus cycle at 1 Mbps and at 115200 baud from the timing model (printed
//! first). The codec's own encoding and decoding cost is benchmarked in `hexapod-dynamixel`.
//!
//! Run: `cargo bench -p hexapod-servo-bus`.

use hexapod_servo_bus::Transport;
use hexapod_servo_bus::timing::{self, BusTiming, STATE_BLOCK_LEN};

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
