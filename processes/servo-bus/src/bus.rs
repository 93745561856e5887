//! The master end of the wire: requests out, answers in, over any [`BytePort`], directly or
//! through the ArbotiX-M relay.
//!
//! The two transports differ only in what they may send (see `reference/hardware.md`):
//!
//! | operation | direct (1 Mbps) | ArbotiX-M relay (115200) |
//! |---|---|---|
//! | ping | PING | refused: the relay drops PING |
//! | read one | READ | READ (relayed with the servo's status) |
//! | read many | one READ per servo | one SYNC_READ `0x84` for all |
//! | write one | WRITE | a one-entry SYNC_WRITE (the relay's WRITE cuts data to 1 or 2 bytes) |
//! | write many | SYNC_WRITE | SYNC_WRITE (forwarded) |
//!
//! Every problem on the line (timeouts, bad checksums, answers from the wrong ID, our own echo on
//! a half-duplex adapter) is counted in [`BusCounters`] and returned as a [`BusError`] for that
//! one request; none is fatal, and a silent servo costs one reply timeout.

use std::io;
use std::time::{Duration, Instant};

use crate::port::BytePort;
use hexapod_dynamixel::{self as dxl, Decoded, Decoder, Packet, ProtocolError, SyncReadAnswer};

/// How the bus is wired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Straight onto the servos' TTL bus (a half-duplex adapter or the BeagleBone's UART).
    Direct,
    /// Through the ArbotiX-M running the `ros` relay firmware.
    Arbotix,
}

impl Transport {
    /// The usual baud rate of the link to the host.
    pub fn default_baud(self) -> u32 {
        match self {
            Transport::Direct => 1_000_000,
            Transport::Arbotix => 115_200,
        }
    }

    /// A reply timeout that covers the answer's wire time plus the adapter's latency.
    ///
    /// Direct: a USB adapter's latency timer is 1 ms once set low, up to 16 ms by default; the
    /// servo answers in well under 1 ms. The relay reads every servo of a SYNC_READ itself
    /// (a silent one costs the board its own timeout) before answering at 115200.
    pub fn default_reply_timeout(self) -> Duration {
        match self {
            Transport::Direct => Duration::from_millis(6),
            Transport::Arbotix => Duration::from_millis(40),
        }
    }
}

/// Line counters since start, reported in diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusCounters {
    /// Requests sent.
    pub requests: u64,
    /// Requests that got no valid answer in time.
    pub timeouts: u64,
    /// Frames with a bad checksum.
    pub checksum_errors: u64,
    /// Frames with an impossible length or ID.
    pub framing_errors: u64,
    /// Bytes skipped while looking for a header.
    pub bytes_skipped: u64,
    /// Valid answers from another ID than the one asked, or of the wrong size.
    pub unexpected: u64,
    /// Our own request read back (a half-duplex adapter's echo), ignored.
    pub echoes: u64,
    /// Port errors (read or write failed).
    pub io_errors: u64,
    /// Bytes written.
    pub bytes_out: u64,
    /// Bytes read.
    pub bytes_in: u64,
    /// Reads of the port that returned bytes (one per fragment of an answer that came in
    /// pieces; see `Bus::answer`).
    pub reads: u64,
}

/// Why one request failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// No valid answer within the reply timeout.
    #[error("no answer from ID {id} within {timeout_ms} ms")]
    Timeout {
        /// The ID asked.
        id: u8,
        /// The timeout, ms.
        timeout_ms: u64,
    },
    /// The answer arrived with a bad checksum.
    #[error("the answer from ID {id} was corrupted (bad checksum)")]
    Corrupt {
        /// The ID asked.
        id: u8,
    },
    /// The request could not be encoded.
    #[error("bad request: {0}")]
    Protocol(#[from] ProtocolError),
    /// The port failed.
    #[error("serial port error: {0}")]
    Io(#[from] io::Error),
    /// The transport cannot do this.
    #[error("{0}")]
    Unsupported(&'static str),
    /// The answer did not have the size asked.
    #[error("answer from ID {id} has {got} data bytes, {want} were asked")]
    ShortAnswer {
        /// The ID.
        id: u8,
        /// Bytes asked.
        want: usize,
        /// Bytes received.
        got: usize,
    },
}

/// A servo's answer to a read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply {
    /// The status error bits (always 0 through the relay's SYNC_READ, which does not carry them).
    pub error: u8,
    data: [u8; 16],
    len: u8,
}

impl Reply {
    /// An answer with these error bits and data (at most [`MAX_READ`] bytes are kept).
    pub fn new(error: u8, bytes: &[u8]) -> Self {
        let mut data = [0; 16];
        let n = bytes.len().min(16);
        data[..n].copy_from_slice(&bytes[..n]);
        Self {
            error,
            data,
            len: n as u8,
        }
    }

    /// The bytes read.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// The little-endian u16 at `offset` of the data (0 if out of range).
    pub fn u16_at(&self, offset: usize) -> u16 {
        match self.data().get(offset..offset + 2) {
            Some([a, b]) => u16::from_le_bytes([*a, *b]),
            _ => 0,
        }
    }

    /// The byte at `offset` of the data (0 if out of range).
    pub fn u8_at(&self, offset: usize) -> u8 {
        self.data().get(offset).copied().unwrap_or(0)
    }
}

/// The most bytes one read may ask for here (the state block is 8).
pub const MAX_READ: u8 = 16;

/// The master end of the bus.
#[derive(Debug)]
pub struct Bus<P: BytePort> {
    port: P,
    transport: Transport,
    baud: u32,
    reply_timeout: Duration,
    decoder: Decoder,
    tx: Vec<u8>,
    rx: [u8; 512],
    counters: BusCounters,
}

impl<P: BytePort> Bus<P> {
    /// A bus over `port` at `baud` (used for timing; the port is already set to it).
    pub fn new(port: P, transport: Transport, baud: u32) -> Self {
        Self {
            port,
            transport,
            baud,
            reply_timeout: transport.default_reply_timeout(),
            decoder: Decoder::new(),
            tx: Vec::with_capacity(dxl::MAX_PACKET_LEN),
            rx: [0; 512],
            counters: BusCounters::default(),
        }
    }

    /// Sets how long a request waits for its answer.
    pub fn with_reply_timeout(mut self, timeout: Duration) -> Self {
        self.reply_timeout = timeout;
        self
    }

    /// The transport.
    pub fn transport(&self) -> Transport {
        self.transport
    }

    /// The baud rate.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// The reply timeout.
    pub fn reply_timeout(&self) -> Duration {
        self.reply_timeout
    }

    /// The counters, merged with the decoder's.
    pub fn counters(&self) -> BusCounters {
        let d = self.decoder.stats();
        BusCounters {
            checksum_errors: d.checksum_errors,
            framing_errors: d.framing_errors,
            bytes_skipped: d.bytes_skipped,
            ..self.counters
        }
    }

    /// The port, for tests.
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    fn send(&mut self) -> Result<(), BusError> {
        // Whatever arrived before this request belongs to an earlier one: drop it, counted.
        if self.port.discard_input().is_err() {
            self.counters.io_errors += 1;
        }
        self.decoder.clear();
        self.counters.requests += 1;
        self.counters.bytes_out += self.tx.len() as u64;
        self.port.write_all(&self.tx).map_err(|e| {
            self.counters.io_errors += 1;
            BusError::Io(e)
        })
    }

    /// Waits for a valid packet from `id` (with `params` parameters, when given), skipping our
    /// own echo, strangers and late answers to earlier requests. A corrupted frame from `id` is
    /// its answer, broken: reported at once rather than waited out.
    fn answer(
        &mut self,
        id: u8,
        params: Option<usize>,
        timeout: Duration,
    ) -> Result<Packet, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(d) = self.decoder.next_packet() {
                let p = match d {
                    Decoded::Packet(p) => p,
                    Decoded::Error(ProtocolError::Checksum { id: got, .. }) if got == id => {
                        return Err(BusError::Corrupt { id });
                    }
                    Decoded::Error(_) => continue,
                };
                if p.wire_len() == self.tx.len() && p.to_bytes() == self.tx {
                    self.counters.echoes += 1;
                } else if p.id == id && params.is_none_or(|n| p.params().len() == n) {
                    return Ok(p);
                } else {
                    self.counters.unexpected += 1;
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                self.counters.timeouts += 1;
                return Err(BusError::Timeout {
                    id,
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            match self.port.read_some(&mut self.rx, left) {
                Ok(n) => {
                    self.counters.bytes_in += n as u64;
                    if n > 0 {
                        self.counters.reads += 1;
                    }
                    self.decoder.push(&self.rx[..n]);
                    self.wait_for_the_rest(params, deadline);
                }
                Err(e) => {
                    self.counters.io_errors += 1;
                    return Err(BusError::Io(e));
                }
            }
        }
    }

    /// After a fragment of an answer of `params` parameters: sleeps the wire time of the bytes
    /// still missing (at most to `deadline`), so the rest is read in one go. A UART hands over
    /// a long answer in pieces as it arrives (the relay's SYNC_READ answers for nine servos at
    /// once, milliseconds at 115200 baud), and waking on each piece costs a poll, a read and
    /// two context switches apiece; the bytes' own time on the wire is known. Bytes of something else in the buffer
    /// (an echo, noise) only make the sleep shorter, never the answer later.
    fn wait_for_the_rest(&self, params: Option<usize>, deadline: Instant) {
        let (Some(n), have) = (params, self.decoder.buffered()) else {
            return;
        };
        let want = dxl::OVERHEAD + n;
        if have == 0 || have >= want {
            return;
        }
        let rest = Duration::from_secs_f64(dxl::wire_time_us(want - have, self.baud) * 1e-6);
        let left = deadline.saturating_duration_since(Instant::now());
        std::thread::sleep(rest.min(left));
    }

    /// PING `id`; returns its error bits. Refused through the relay, which drops PING.
    pub fn ping(&mut self, id: u8) -> Result<u8, BusError> {
        if self.transport == Transport::Arbotix {
            return Err(BusError::Unsupported(
                "the ArbotiX relay drops PING: read the model number instead",
            ));
        }
        self.tx.clear();
        dxl::ping(id, &mut self.tx)?;
        self.send()?;
        let t = self.reply_timeout;
        Ok(self.answer(id, Some(0), t)?.error())
    }

    /// READ `length` bytes from `address` of `id`.
    pub fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Reply, BusError> {
        if length == 0 || length > MAX_READ {
            return Err(BusError::Unsupported("reads are 1 to 16 bytes"));
        }
        self.tx.clear();
        dxl::read(id, address, length, &mut self.tx)?;
        self.send()?;
        let t = self.reply_timeout;
        let p = self.answer(id, Some(usize::from(length)), t)?;
        Ok(Reply::new(p.error(), p.params()))
    }

    /// Writes `data` at `address` of `id` without waiting for a status (status return level 1).
    pub fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError> {
        self.tx.clear();
        match self.transport {
            Transport::Direct => dxl::write(id, address, data, &mut self.tx)?,
            Transport::Arbotix => {
                let len = u8::try_from(data.len())
                    .map_err(|_| ProtocolError::TooManyParams(data.len()))?;
                dxl::sync_write(address, len, [(id, data)], &mut self.tx)?;
            }
        }
        self.send()
    }

    /// Writes `data_len` bytes at `address` of many servos in one SYNC_WRITE (no answer).
    pub fn sync_write<'e>(
        &mut self,
        address: u8,
        data_len: u8,
        entries: impl IntoIterator<Item = (u8, &'e [u8])>,
    ) -> Result<(), BusError> {
        self.tx.clear();
        dxl::sync_write(address, data_len, entries, &mut self.tx)?;
        self.send()
    }

    /// Sends pre-encoded bytes (a SYNC_WRITE built by the caller) without waiting.
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        self.tx.clear();
        self.tx.extend_from_slice(bytes);
        self.send()
    }

    /// Reads `length` bytes from `address` of every servo in `ids`, calling `f(index, result)`
    /// for each: one READ each when direct, one SYNC_READ through the relay.
    pub fn read_many(
        &mut self,
        ids: &[u8],
        address: u8,
        length: u8,
        mut f: impl FnMut(usize, Result<Reply, BusError>),
    ) -> Result<(), BusError> {
        match self.transport {
            Transport::Direct => {
                for (i, id) in ids.iter().enumerate() {
                    let r = self.read(*id, address, length);
                    if let Err(BusError::Io(_)) = &r {
                        return r.map(|_| ());
                    }
                    f(i, r);
                }
                Ok(())
            }
            Transport::Arbotix => {
                if ids.is_empty() {
                    return Ok(());
                }
                if length > MAX_READ {
                    return Err(BusError::Unsupported("reads are 1 to 16 bytes"));
                }
                self.tx.clear();
                dxl::sync_read_request(address, length, ids, &mut self.tx)?;
                self.send()?;
                let t = self.reply_timeout;
                let want = usize::from(length) * ids.len();
                let p = match self.answer(dxl::BROADCAST_ID, Some(want), t) {
                    Ok(p) => p,
                    Err(BusError::Corrupt { .. }) => {
                        for (i, id) in ids.iter().enumerate() {
                            f(i, Err(BusError::Corrupt { id: *id }));
                        }
                        return Ok(());
                    }
                    Err(BusError::Timeout { timeout_ms, .. }) => {
                        for (i, id) in ids.iter().enumerate() {
                            f(
                                i,
                                Err(BusError::Timeout {
                                    id: *id,
                                    timeout_ms,
                                }),
                            );
                        }
                        return Ok(());
                    }
                    Err(e) => return Err(e),
                };
                let answer = match SyncReadAnswer::parse(&p, length, ids) {
                    Ok(a) => a,
                    Err(_) => {
                        self.counters.unexpected += 1;
                        return Err(BusError::ShortAnswer {
                            id: dxl::BROADCAST_ID,
                            want: usize::from(length) * ids.len(),
                            got: p.params().len(),
                        });
                    }
                };
                let timeout_ms = t.as_millis() as u64;
                for (i, (id, data)) in answer.entries().enumerate() {
                    match data {
                        Some(d) => f(i, Ok(Reply::new(0, d))),
                        None => f(i, Err(BusError::Timeout { id, timeout_ms })),
                    }
                }
                Ok(())
            }
        }
    }

    /// Is `id` there? PING when direct, a read of the model number through the relay.
    /// Returns the model number when known (direct PING reads it too).
    pub fn probe(&mut self, id: u8) -> Result<u16, BusError> {
        if self.transport == Transport::Direct {
            self.ping(id)?;
        }
        Ok(self.read(id, dxl::reg::MODEL_NUMBER, 2)?.u16_at(0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A port whose answer arrives as a real line delivers it: a byte every `byte` after the
    /// request, each read returning what has arrived (waiting for the next byte when none has,
    /// as a poll does).
    struct Dribble {
        answer: Vec<u8>,
        sent: Option<Instant>,
        byte: Duration,
        given: usize,
    }

    impl BytePort for Dribble {
        fn write_all(&mut self, _: &[u8]) -> io::Result<()> {
            self.sent = Some(Instant::now());
            self.given = 0;
            Ok(())
        }

        fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
            let Some(sent) = self.sent else {
                std::thread::sleep(timeout);
                return Ok(0);
            };
            let arrived =
                |now: Instant| ((now - sent).as_secs_f64() / self.byte.as_secs_f64()) as usize;
            let until = Instant::now() + timeout;
            while arrived(Instant::now()).min(self.answer.len()) <= self.given {
                if Instant::now() >= until || self.given == self.answer.len() {
                    return Ok(0);
                }
                std::thread::sleep(self.byte / 4);
            }
            let upto = arrived(Instant::now())
                .min(self.answer.len())
                .min(self.given + buf.len());
            let n = upto - self.given;
            buf[..n].copy_from_slice(&self.answer[self.given..upto]);
            self.given = upto;
            Ok(n)
        }

        fn discard_input(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn an_answer_that_arrives_byte_by_byte_is_read_in_a_few_reads_at_every_baud_rate() {
        let params: Vec<u8> = (0..16).collect();
        let mut answer = Vec::new();
        dxl::status(1, 0, &params, &mut answer).expect("status");
        for baud in [57_600, 115_200, 1_000_000] {
            let byte = Duration::from_secs_f64(dxl::wire_time_us(1, baud) * 1e-6);
            let port = Dribble {
                answer: answer.clone(),
                sent: None,
                byte,
                given: 0,
            };
            let mut bus = Bus::new(port, Transport::Direct, baud)
                .with_reply_timeout(Duration::from_millis(200));
            let reply = bus.read(1, 0x24, 16).expect("an answer");
            assert_eq!(reply.data(), &params[..], "{baud} baud");
            let reads = bus.counters().reads;
            // 22 bytes: one read per byte without the wait; the first byte, then the rest
            // (a third when a loaded machine woke the sleep early)
            assert!(reads <= 3, "{reads} reads for one answer at {baud} baud");
        }
    }
}
