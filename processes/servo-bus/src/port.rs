//! The byte port the bus talks through: a serial port on the robot, a pseudo-terminal or a fake in
//! tests. Only three operations are needed, so the trait is small enough to fake in a few lines.

use std::io::{self, Read, Write};
use std::time::Duration;

/// A half-duplex byte pipe with timed reads.
pub trait BytePort {
    /// Sends all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Reads what arrives within `timeout` into `buf`; `Ok(0)` means nothing arrived in time.
    fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Throws away whatever has been received and not read (stale answers, echoes, noise).
    fn discard_input(&mut self) -> io::Result<()>;
}

/// A [`BytePort`] over any `serialport` port (a UART, a USB adapter, a pty).
#[derive(Debug)]
pub struct Serial {
    port: Box<dyn serialport::SerialPort>,
    timeout: Duration,
}

impl Serial {
    /// Wraps an open port.
    pub fn new(port: Box<dyn serialport::SerialPort>) -> Self {
        Self {
            port,
            timeout: Duration::ZERO,
        }
    }

    /// Opens `path` at `baud`, 8N1, no flow control.
    ///
    /// The error says which port failed and what to check, since a wrong path or a missing
    /// permission is the usual cause.
    pub fn open(path: &str, baud: u32) -> Result<Self, OpenError> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|cause| OpenError {
                path: path.to_string(),
                baud,
                hint: hint_for(path, &cause),
                cause,
            })?;
        Ok(Self::new(port))
    }

    /// The underlying port.
    pub fn inner(&self) -> &dyn serialport::SerialPort {
        self.port.as_ref()
    }
}

/// A serial port that could not be opened, with a hint a person can act on.
#[derive(Debug, thiserror::Error)]
#[error("cannot open serial port {path} at {baud} baud: {cause}; {hint}")]
pub struct OpenError {
    /// The path given.
    pub path: String,
    /// The baud rate asked.
    pub baud: u32,
    /// What to check.
    pub hint: String,
    /// serialport's error (in the message, not a separate source, so it is printed once).
    pub cause: serialport::Error,
}

fn hint_for(path: &str, e: &serialport::Error) -> String {
    let exists = std::path::Path::new(path).exists();
    match e.kind() {
        _ if !exists => format!(
            "{path} does not exist: check the cable and the adapter (ls /dev/ttyUSB* /dev/ttyACM* \
             /dev/ttyS*), on the BeagleBone that the UART pins are enabled (config-pin), or for the \
             sim that `hexapod-sim-plant wire` printed this pty path"
        ),
        serialport::ErrorKind::Io(io::ErrorKind::PermissionDenied) => format!(
            "permission denied: add your user to the group owning {path} (often `dialout`) and log \
             in again"
        ),
        serialport::ErrorKind::InvalidInput => {
            "the driver refused the settings: check that the adapter supports this baud rate".into()
        }
        _ => "check that no other program (another servo-bus, a terminal) holds the port".into(),
    }
}

impl BytePort for Serial {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        Write::write_all(&mut self.port, bytes)?;
        self.port.flush()
    }

    fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        // serialport treats a zero timeout as "block"; a microsecond is "don't wait".
        let timeout = timeout.max(Duration::from_micros(1));
        if timeout != self.timeout {
            self.port.set_timeout(timeout).map_err(io::Error::other)?;
            self.timeout = timeout;
        }
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(0),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::other)
    }
}
