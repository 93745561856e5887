//! MPU-9150 driver (MPU-6050 core plus the AK8975 magnetometer), generic over embedded-hal 1.0 `I2c`.
//!
//! No maintained Rust crate covers this chip: `mpu6050` is embedded-hal 0.2 without the
//! magnetometer, `mpu6050-dmp` has no magnetometer, `mpu9250` is a different chip
//! (`reference/hardware.md`). So this driver is ours, written from the register map in
//! `reference/hardware.md` (sources: Linux `inv_mpu6050` and `ak8975` drivers, i2cdevlib).
//!
//! Capabilities:
//! - [`Mpu9150::init`]: checks WHO_AM_I (0x68), wakes the chip with the gyro-X PLL as clock,
//!   sets the DLPF, the sample rate divider (1 kHz / (1 + div)), gyro and accelerometer ranges;
//!   with the magnetometer enabled, turns on I2C bypass, checks the AK8975's WIA (0x48), reads its
//!   fuse-ROM sensitivity adjustment and starts the first single measurement.
//! - [`Mpu9150::read`]: one 14-byte burst of accelerometer, temperature and gyroscope, scaled to
//!   m/s^2, deg C and rad/s.
//! - [`Mpu9150::read_mag`]: the AK8975's latest measurement when ready (little-endian, adjusted
//!   by ASA, 0.3 uT/LSB, turned into the accelerometer's axes), then the next one started.
//!
//! Inputs are checked before the bus is touched ([`Error::InvalidConfig`]); bus errors come back as
//! [`Error::I2c`] with the HAL's own error, so callers can tell a NACK (wrong address, sensor gone)
//! from other faults.
//!
//! ```no_run
//! # fn demo() -> Result<(), hexapod_imu::mpu9150::Error<linux_embedded_hal::I2CError>> {
//! use hexapod_imu::mpu9150::{Config, Mpu9150, ADDRESS_AD0_LOW};
//! let bus = linux_embedded_hal::I2cdev::new("/dev/i2c-2").expect("bus");
//! let mut imu = Mpu9150::new(bus, ADDRESS_AD0_LOW, Config::default());
//! imu.init()?;
//! let s = imu.read()?;
//! let mag = imu.read_mag()?;
//! # let _ = (s, mag); Ok(()) }
//! ```

use embedded_hal::i2c::I2c;

/// I2C address with AD0 low (the breakout's default).
pub const ADDRESS_AD0_LOW: u8 = 0x68;
/// I2C address with AD0 high.
pub const ADDRESS_AD0_HIGH: u8 = 0x69;
/// The AK8975's address once bypass is on.
pub const AK8975_ADDRESS: u8 = 0x0C;
/// What WHO_AM_I reads on an MPU-9150 / MPU-6050.
pub const WHO_AM_I_VALUE: u8 = 0x68;
/// What the AK8975's WIA reads.
pub const AK8975_WIA_VALUE: u8 = 0x48;
/// AK8975 sensitivity, microtesla per LSB.
pub const AK8975_UT_PER_LSB: f64 = 0.3;

/// MPU-6050 core registers.
pub mod reg {
    /// Sample rate divider.
    pub const SMPLRT_DIV: u8 = 0x19;
    /// DLPF configuration.
    pub const CONFIG: u8 = 0x1A;
    /// Gyro range.
    pub const GYRO_CONFIG: u8 = 0x1B;
    /// Accelerometer range.
    pub const ACCEL_CONFIG: u8 = 0x1C;
    /// Interrupt pin and bypass configuration.
    pub const INT_PIN_CFG: u8 = 0x37;
    /// First of the 14 data bytes (accel, temp, gyro, big-endian).
    pub const ACCEL_XOUT_H: u8 = 0x3B;
    /// User control (I2C master enable).
    pub const USER_CTRL: u8 = 0x6A;
    /// Power management 1 (sleep, clock source).
    pub const PWR_MGMT_1: u8 = 0x6B;
    /// Identity.
    pub const WHO_AM_I: u8 = 0x75;
    /// INT_PIN_CFG bit: I2C bypass to the auxiliary bus (the AK8975).
    pub const I2C_BYPASS_EN: u8 = 0x02;
    /// PWR_MGMT_1 clock source: PLL with the X gyro as reference (awake, not sleeping).
    pub const CLKSEL_PLL_XGYRO: u8 = 0x01;
}

/// AK8975 registers.
pub mod ak {
    /// Identity.
    pub const WIA: u8 = 0x00;
    /// Status 1 (bit 0: data ready).
    pub const ST1: u8 = 0x02;
    /// First data byte (X low).
    pub const HXL: u8 = 0x03;
    /// Status 2 (bit 3: overflow, bit 2: data error); reading it ends the read.
    pub const ST2: u8 = 0x09;
    /// Control (mode).
    pub const CNTL: u8 = 0x0A;
    /// First sensitivity adjustment byte (fuse ROM).
    pub const ASAX: u8 = 0x10;
    /// CNTL: power down.
    pub const MODE_POWER_DOWN: u8 = 0x00;
    /// CNTL: one measurement.
    pub const MODE_SINGLE: u8 = 0x01;
    /// CNTL: fuse ROM access.
    pub const MODE_FUSE_ROM: u8 = 0x0F;
    /// ST2 bits that make a measurement invalid (overflow, data error).
    pub const ST2_INVALID: u8 = 0x0C;
}

/// Gyroscope full scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GyroRange {
    /// +-250 deg/s.
    Dps250 = 0,
    /// +-500 deg/s.
    Dps500 = 1,
    /// +-1000 deg/s.
    Dps1000 = 2,
    /// +-2000 deg/s.
    Dps2000 = 3,
}

impl GyroRange {
    /// LSB per deg/s.
    pub fn lsb_per_dps(self) -> f64 {
        match self {
            GyroRange::Dps250 => 131.0,
            GyroRange::Dps500 => 65.5,
            GyroRange::Dps1000 => 32.8,
            GyroRange::Dps2000 => 16.4,
        }
    }
}

/// Accelerometer full scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AccelRange {
    /// +-2 g.
    G2 = 0,
    /// +-4 g.
    G4 = 1,
    /// +-8 g.
    G8 = 2,
    /// +-16 g.
    G16 = 3,
}

impl AccelRange {
    /// LSB per g.
    pub fn lsb_per_g(self) -> f64 {
        match self {
            AccelRange::G2 => 16384.0,
            AccelRange::G4 => 8192.0,
            AccelRange::G8 => 4096.0,
            AccelRange::G16 => 2048.0,
        }
    }
}

/// Driver configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config {
    /// Gyroscope range (default +-500 deg/s: a falling hexapod turns fast, walking stays far below).
    pub gyro_range: GyroRange,
    /// Accelerometer range (default +-4 g: foot impacts exceed 2 g).
    pub accel_range: AccelRange,
    /// DLPF setting 1..=6 (default 3: 44 Hz accel / 42 Hz gyro, below Nyquist at 100 Hz).
    pub dlpf: u8,
    /// Output rate, Hz: 1000 / (1 + SMPLRT_DIV), so 4..=1000 and dividing 1000 (default 100).
    pub sample_rate_hz: u16,
    /// Use the AK8975 through bypass (default true).
    pub magnetometer: bool,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            gyro_range: GyroRange::Dps500,
            accel_range: AccelRange::G4,
            dlpf: 3,
            sample_rate_hz: 100,
            magnetometer: true,
        }
    }
}

/// Driver errors.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error<E> {
    /// The bus failed (the HAL's error: a NACK means nothing answers at the address).
    I2c(E),
    /// WHO_AM_I did not read 0x68: another chip (an MPU-9250 reads 0x71) or a wrong address.
    WrongDevice {
        /// What WHO_AM_I read.
        found: u8,
    },
    /// The AK8975 did not read WIA 0x48 through bypass.
    MagnetometerNotFound {
        /// What WIA read.
        found: u8,
    },
    /// The configuration cannot be programmed (checked before any bus access).
    InvalidConfig(&'static str),
}

impl<E: core::fmt::Debug> core::fmt::Display for Error<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::I2c(e) => write!(f, "I2C error: {e:?}"),
            Error::WrongDevice { found } => write!(
                f,
                "WHO_AM_I reads {found:#04x}, not {WHO_AM_I_VALUE:#04x}: not an MPU-9150 (0x71 is an MPU-9250)"
            ),
            Error::MagnetometerNotFound { found } => write!(
                f,
                "the AK8975 magnetometer does not answer through bypass (WIA {found:#04x}, expected {AK8975_WIA_VALUE:#04x})"
            ),
            Error::InvalidConfig(what) => write!(f, "invalid IMU configuration: {what}"),
        }
    }
}

impl<E: core::fmt::Debug> std::error::Error for Error<E> {}

/// One burst read, scaled, in the sensor's axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawSample {
    /// Specific force, m/s^2.
    pub accel_m_s2: [f64; 3],
    /// Angular rate, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Die temperature, deg C.
    pub temperature_c: f64,
    /// The 14 bytes as read (to notice a sensor that stopped updating).
    pub bytes: [u8; 14],
}

/// The driver.
#[derive(Debug)]
pub struct Mpu9150<I2C> {
    i2c: I2C,
    address: u8,
    config: Config,
    mag_adjust: [f64; 3],
    mag_ready: bool,
}

fn be16(hi: u8, lo: u8) -> f64 {
    f64::from(i16::from_be_bytes([hi, lo]))
}

fn le16(lo: u8, hi: u8) -> f64 {
    f64::from(i16::from_le_bytes([lo, hi]))
}

/// Standard gravity, m/s^2.
const G: f64 = 9.80665;

impl<I2C: I2c> Mpu9150<I2C> {
    /// A driver for the chip at `address`; nothing is sent until [`Mpu9150::init`].
    pub fn new(i2c: I2C, address: u8, config: Config) -> Self {
        Self {
            i2c,
            address,
            config,
            mag_adjust: [1.0; 3],
            mag_ready: false,
        }
    }

    /// Gives the bus back.
    pub fn release(self) -> I2C {
        self.i2c
    }

    /// The address in use.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// The configuration in use.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The AK8975 sensitivity adjustment factors read at init (1.0 before).
    pub fn mag_adjustment(&self) -> [f64; 3] {
        self.mag_adjust
    }

    fn write(&mut self, addr: u8, reg: u8, value: u8) -> Result<(), Error<I2C::Error>> {
        self.i2c.write(addr, &[reg, value]).map_err(Error::I2c)
    }

    fn read_into(&mut self, addr: u8, reg: u8, buf: &mut [u8]) -> Result<(), Error<I2C::Error>> {
        self.i2c.write_read(addr, &[reg], buf).map_err(Error::I2c)
    }

    /// Checks the configuration and returns the sample rate divider.
    fn divider(&self) -> Result<u8, Error<I2C::Error>> {
        let c = &self.config;
        if !(1..=6).contains(&c.dlpf) {
            return Err(Error::InvalidConfig(
                "dlpf must be 1..=6 (0 and 7 change the gyro rate to 8 kHz)",
            ));
        }
        let rate = c.sample_rate_hz;
        if !(4..=1000).contains(&rate) || 1000 % rate != 0 {
            return Err(Error::InvalidConfig(
                "sample_rate_hz must divide 1000 and lie in 4..=1000 (e.g. 50, 100, 200)",
            ));
        }
        Ok((1000 / rate - 1) as u8)
    }

    /// Programs the chip (see the module documentation). Safe to call again to re-initialise.
    pub fn init(&mut self) -> Result<(), Error<I2C::Error>> {
        let div = self.divider()?;
        let addr = self.address;
        let mut who = [0u8];
        self.read_into(addr, reg::WHO_AM_I, &mut who)?;
        if who[0] != WHO_AM_I_VALUE {
            return Err(Error::WrongDevice { found: who[0] });
        }
        self.write(addr, reg::PWR_MGMT_1, reg::CLKSEL_PLL_XGYRO)?;
        self.write(addr, reg::SMPLRT_DIV, div)?;
        self.write(addr, reg::CONFIG, self.config.dlpf)?;
        self.write(addr, reg::GYRO_CONFIG, (self.config.gyro_range as u8) << 3)?;
        self.write(
            addr,
            reg::ACCEL_CONFIG,
            (self.config.accel_range as u8) << 3,
        )?;
        self.mag_ready = false;
        if self.config.magnetometer {
            self.init_magnetometer()?;
        }
        Ok(())
    }

    fn init_magnetometer(&mut self) -> Result<(), Error<I2C::Error>> {
        let addr = self.address;
        // The MPU's own I2C master must be off for bypass to reach the AK8975.
        self.write(addr, reg::USER_CTRL, 0x00)?;
        self.write(addr, reg::INT_PIN_CFG, reg::I2C_BYPASS_EN)?;
        let mut wia = [0u8];
        self.read_into(AK8975_ADDRESS, ak::WIA, &mut wia)?;
        if wia[0] != AK8975_WIA_VALUE {
            return Err(Error::MagnetometerNotFound { found: wia[0] });
        }
        self.write(AK8975_ADDRESS, ak::CNTL, ak::MODE_POWER_DOWN)?;
        self.write(AK8975_ADDRESS, ak::CNTL, ak::MODE_FUSE_ROM)?;
        let mut asa = [0u8; 3];
        self.read_into(AK8975_ADDRESS, ak::ASAX, &mut asa)?;
        self.write(AK8975_ADDRESS, ak::CNTL, ak::MODE_POWER_DOWN)?;
        for (f, a) in self.mag_adjust.iter_mut().zip(asa) {
            *f = (f64::from(a) - 128.0) * 0.5 / 128.0 + 1.0;
        }
        self.write(AK8975_ADDRESS, ak::CNTL, ak::MODE_SINGLE)?;
        self.mag_ready = true;
        Ok(())
    }

    /// One burst read of accelerometer, temperature and gyroscope.
    pub fn read(&mut self) -> Result<RawSample, Error<I2C::Error>> {
        let mut b = [0u8; 14];
        self.read_into(self.address, reg::ACCEL_XOUT_H, &mut b)?;
        let a = G / self.config.accel_range.lsb_per_g();
        let g = (1.0 / self.config.gyro_range.lsb_per_dps()).to_radians();
        Ok(RawSample {
            accel_m_s2: [
                be16(b[0], b[1]) * a,
                be16(b[2], b[3]) * a,
                be16(b[4], b[5]) * a,
            ],
            temperature_c: be16(b[6], b[7]) / 340.0 + 36.53,
            gyro_rad_s: [
                be16(b[8], b[9]) * g,
                be16(b[10], b[11]) * g,
                be16(b[12], b[13]) * g,
            ],
            bytes: b,
        })
    }

    /// The magnetometer's measurement if one is ready (then the next one is started), in
    /// microtesla in the accelerometer's axes. `Ok(None)`: not ready yet, disabled, or the
    /// measurement overflowed (a magnet nearby) and was dropped.
    pub fn read_mag(&mut self) -> Result<Option<[f64; 3]>, Error<I2C::Error>> {
        if !self.mag_ready {
            return Ok(None);
        }
        let mut st1 = [0u8];
        self.read_into(AK8975_ADDRESS, ak::ST1, &mut st1)?;
        if st1[0] & 0x01 == 0 {
            return Ok(None);
        }
        // HXL..HZH and ST2 in one read: reading ST2 releases the data registers.
        let mut b = [0u8; 7];
        self.read_into(AK8975_ADDRESS, ak::HXL, &mut b)?;
        self.write(AK8975_ADDRESS, ak::CNTL, ak::MODE_SINGLE)?;
        if b[6] & ak::ST2_INVALID != 0 {
            return Ok(None);
        }
        let k = AK8975_UT_PER_LSB;
        let m = [
            le16(b[0], b[1]) * k * self.mag_adjust[0],
            le16(b[2], b[3]) * k * self.mag_adjust[1],
            le16(b[4], b[5]) * k * self.mag_adjust[2],
        ];
        // The AK8975 die sits rotated in the package: its X is the accelerometer's Y, its Y the
        // accelerometer's X, and its Z points the other way (MPU-9150 product specification,
        // orientation of axes; Linux `inv_mpu_magn_set_orient` applies the same swap for the 9150).
        Ok(Some([m[1], m[0], -m[2]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::i2c::ErrorKind;
    use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};

    const A: u8 = ADDRESS_AD0_LOW;
    const M: u8 = AK8975_ADDRESS;

    /// The register writes of a default start-up, with the given fuse-ROM bytes.
    fn init_transactions(asa: [u8; 3]) -> Vec<T> {
        vec![
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x68]),
            T::write(A, vec![reg::PWR_MGMT_1, 0x01]),
            T::write(A, vec![reg::SMPLRT_DIV, 9]),
            T::write(A, vec![reg::CONFIG, 3]),
            T::write(A, vec![reg::GYRO_CONFIG, 1 << 3]),
            T::write(A, vec![reg::ACCEL_CONFIG, 1 << 3]),
            T::write(A, vec![reg::USER_CTRL, 0x00]),
            T::write(A, vec![reg::INT_PIN_CFG, 0x02]),
            T::write_read(M, vec![ak::WIA], vec![0x48]),
            T::write(M, vec![ak::CNTL, 0x00]),
            T::write(M, vec![ak::CNTL, 0x0F]),
            T::write_read(M, vec![ak::ASAX], asa.to_vec()),
            T::write(M, vec![ak::CNTL, 0x00]),
            T::write(M, vec![ak::CNTL, 0x01]),
        ]
    }

    #[test]
    fn start_up_writes_the_documented_registers() {
        let mut bus = Mock::new(&init_transactions([128, 128, 128]));
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        imu.init().expect("init");
        assert_eq!(imu.mag_adjustment(), [1.0; 3]);
        bus.done();
    }

    #[test]
    fn other_ranges_and_rates_are_programmed() {
        let config = Config {
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G16,
            dlpf: 1,
            sample_rate_hz: 200,
            magnetometer: false,
        };
        let mut bus = Mock::new(&[
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x68]),
            T::write(A, vec![reg::PWR_MGMT_1, 0x01]),
            T::write(A, vec![reg::SMPLRT_DIV, 4]),
            T::write(A, vec![reg::CONFIG, 1]),
            T::write(A, vec![reg::GYRO_CONFIG, 0x18]),
            T::write(A, vec![reg::ACCEL_CONFIG, 0x18]),
        ]);
        let mut imu = Mpu9150::new(bus.clone(), A, config);
        imu.init().expect("init");
        assert_eq!(imu.read_mag().expect("no mag"), None);
        bus.done();
    }

    #[test]
    fn burst_read_is_scaled_big_endian() {
        let mut t = init_transactions([128, 128, 128]);
        // accel x = +8192 (1 g at 4 g range), y = -4096 (-0.5 g), z = 0x1000;
        // temp raw = -3400 (26.53 C); gyro x = 655 (10 deg/s at 500), y = -65.5 -> -66, z = 0.
        let mut data = Vec::new();
        for v in [8192i16, -4096, 0x1000, -3400, 655, -66, 0] {
            data.extend_from_slice(&v.to_be_bytes());
        }
        t.push(T::write_read(A, vec![reg::ACCEL_XOUT_H], data.clone()));
        let mut bus = Mock::new(&t);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        imu.init().expect("init");
        let s = imu.read().expect("read");
        assert!((s.accel_m_s2[0] - 9.80665).abs() < 1e-9);
        assert!((s.accel_m_s2[1] + 4.903325).abs() < 1e-9);
        assert!((s.accel_m_s2[2] - 4096.0 / 8192.0 * 9.80665).abs() < 1e-9);
        assert!((s.temperature_c - 26.53).abs() < 1e-9);
        assert!((s.gyro_rad_s[0] - 10f64.to_radians()).abs() < 1e-9);
        assert!((s.gyro_rad_s[1] + (66.0 / 65.5f64).to_radians()).abs() < 1e-9);
        assert_eq!(s.gyro_rad_s[2], 0.0);
        assert_eq!(s.bytes.to_vec(), data);
        bus.done();
    }

    #[test]
    fn magnetometer_is_little_endian_adjusted_and_realigned() {
        // ASA x = 128 (x1.0), y = 192 (x1.25), z = 64 (x0.75).
        let mut t = init_transactions([128, 192, 64]);
        t.push(T::write_read(M, vec![ak::ST1], vec![0x00])); // not ready yet
        t.push(T::write_read(M, vec![ak::ST1], vec![0x01]));
        // X = 100 (0x0064), Y = -200 (0xFF38), Z = 0x0102 = 258, ST2 = 0.
        t.push(T::write_read(
            M,
            vec![ak::HXL],
            vec![0x64, 0x00, 0x38, 0xFF, 0x02, 0x01, 0x00],
        ));
        t.push(T::write(M, vec![ak::CNTL, 0x01]));
        // An overflowed measurement is dropped (and the next one still started).
        t.push(T::write_read(M, vec![ak::ST1], vec![0x01]));
        t.push(T::write_read(
            M,
            vec![ak::HXL],
            vec![0, 0, 0, 0, 0, 0, 0x08],
        ));
        t.push(T::write(M, vec![ak::CNTL, 0x01]));
        let mut bus = Mock::new(&t);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        imu.init().expect("init");
        assert_eq!(imu.mag_adjustment(), [1.0, 1.25, 0.75]);
        assert_eq!(imu.read_mag().expect("read"), None);
        let m = imu.read_mag().expect("read").expect("ready");
        let (x, y, z) = (100.0 * 0.3, -200.0 * 0.3 * 1.25, 258.0 * 0.3 * 0.75);
        let want = [y, x, -z];
        for i in 0..3 {
            assert!((m[i] - want[i]).abs() < 1e-9, "{m:?} vs {want:?}");
        }
        assert_eq!(imu.read_mag().expect("read"), None);
        bus.done();
    }

    #[test]
    fn wrong_chip_and_missing_magnetometer_are_reported() {
        let mut bus = Mock::new(&[
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x71]),
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x71]),
        ]);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        assert_eq!(imu.init(), Err(Error::WrongDevice { found: 0x71 }));
        let text = imu.init().map_err(|e| e.to_string());
        assert!(
            matches!(&text, Err(t) if t.contains("MPU-9250")),
            "{text:?}"
        );
        bus.done();

        let mut t = init_transactions([128; 3]);
        t.truncate(8);
        t.push(T::write_read(M, vec![ak::WIA], vec![0x00]));
        let mut bus = Mock::new(&t);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        assert_eq!(imu.init(), Err(Error::MagnetometerNotFound { found: 0 }));
        bus.done();
    }

    #[test]
    fn bus_errors_come_back_typed() {
        let mut bus = Mock::new(&[
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x68]).with_error(ErrorKind::NoAcknowledge(
                embedded_hal::i2c::NoAcknowledgeSource::Address,
            )),
        ]);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        assert!(matches!(
            imu.init(),
            Err(Error::I2c(ErrorKind::NoAcknowledge(_)))
        ));
        bus.done();

        let mut t = init_transactions([128; 3]);
        t.push(T::write_read(A, vec![reg::ACCEL_XOUT_H], vec![0; 14]).with_error(ErrorKind::Bus));
        let mut bus = Mock::new(&t);
        let mut imu = Mpu9150::new(bus.clone(), A, Config::default());
        imu.init().expect("init");
        assert_eq!(imu.read(), Err(Error::I2c(ErrorKind::Bus)));
        bus.done();
    }

    #[test]
    fn bad_configuration_is_refused_before_the_bus_is_touched() {
        for config in [
            Config {
                dlpf: 0,
                ..Config::default()
            },
            Config {
                dlpf: 7,
                ..Config::default()
            },
            Config {
                sample_rate_hz: 3,
                ..Config::default()
            },
            Config {
                sample_rate_hz: 300,
                ..Config::default()
            },
        ] {
            let mut bus = Mock::new(&[]);
            let mut imu = Mpu9150::new(bus.clone(), A, config);
            assert!(
                matches!(imu.init(), Err(Error::InvalidConfig(_))),
                "{config:?}"
            );
            bus.done();
        }
    }
}
