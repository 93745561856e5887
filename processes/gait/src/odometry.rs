//! The body's motion over the ground, estimated from what the robot has: leg odometry (the
//! feet's present positions, through forward kinematics of the servos' present ticks) fused with
//! the IMU's yaw. Never the sim's ground truth. The closed loop ([`crate::closed_loop`])
//! corrects the command with it; the core publishes it ([`hexapod_types::Odometry`]).
//!
//! **Leg odometry: footholds.** A foot on the ground stays where it touched down; the body is
//! where its standing legs put it. The estimator keeps, for each foot on the ground, its
//! *foothold* (an anchor in the odometry frame) and finds the body's pose (3D, so the body's
//! tilting and bobbing is not taken for travel) as the weighted least-squares rigid fit of the
//! feet (body frame) onto their footholds ([`rigid_fit`]: centroids and the SVD of the
//! covariance), with a faint pull towards the previous pose so the fit stays defined on few
//! feet. Which feet stand is decided as their geometry says (the servos lag their targets, so
//! the gait's phases are a few periods early): a free foot that comes within
//! [`OdometryConfig::touch_down_m`] of the floor under it (the plane of the other footholds) has
//! touched down, and is anchored there; a standing foot the fit holds more than
//! [`OdometryConfig::lift_off_m`] above its foothold has lifted, and loses it; the lowest and the
//! highest first, one at a time, the fit made again after each. The gait's phases only say which
//! feet may stand at all: a leg that has been swinging for more than
//! [`OdometryConfig::swing_grace_periods`] is in the air (however close to a tilted floor its
//! swing passes). A foot further than [`OdometryConfig::slip_m`] from its foothold has slipped
//! (its leg disagrees with the others by that much): it is anchored again where it is and
//! reported ([`Fit::slipped`]), so one slipping foot moves the body's estimate by its share of
//! the slip, never more. The footholds make the estimate's errors stay put instead of adding up:
//! while the same feet stand, a reading's quantisation (whole ticks: 0.29 degrees, about 0.5 to
//! 0.8 mm at the foot) is forgotten at the next one.
//!
//! What the legs cannot see is a foot that slides while it stands, or one that strains against
//! the others and slides later: the AX-12As' compliance lets each leg sag by its own load, the
//! legs disagree by millimetres, and the feet slide. The simulated plant models exactly that (a
//! stance foot is re-pinned when its leg disagrees by more than 1 cm), and its stance feet slide
//! by 14 to 25 % of the body's travel: that much of the body's motion no leg odometry can
//! measure. Over the grid of `tests/tests/closed_loop.rs` this estimate's speed is off the
//! sim's ground truth by 4 % on average and up to 10 % (about as much as the open loop's speed;
//! fed the servos' unrounded positions at the plant's own 100 Hz, measured while this was built,
//! it was still off by 0.5 to 3.4 %), which is why the velocity loop is off by default
//! ([`crate::closed_loop`], `docs/CLOSED_LOOP.md`).
//!
//! **Yaw: a complementary filter.** The heading follows the IMU's yaw increments (its fused
//! attitude; without a magnetometer the integrated gyro) and is pulled towards the legs'
//! heading with a first-order complementary filter, `psi += d_imu + (psi_legs - psi) dt / tau`
//! ([`OdometryConfig::fusion_time_constant_s`]). The crossover is slow because the two sources'
//! errors are so unlike: the gyro drifts by its bias (3.5e-3 deg/s after calibration, thesis
//! Table 4.2; the imu process's start-up estimate leaves about 6e-3 deg/s), the legs' heading by
//! the feet's slides (measured over the grid: up to 6 degrees per 10 s on straight walks, 16 in
//! fast turns), so the gyro is the better heading at every time scale below minutes and the
//! legs only take its bias out over ten minutes (a bias then leaves a constant offset
//! `bias tau`, no drift). A Kalman filter on (heading, bias)
//! would, with these noise levels, settle on the same fixed gain; a fixed gain says the same in
//! one number. When the legs cannot tell, their heading follows the IMU's; without a usable IMU
//! the legs alone give the heading.
//!
//! Times come in as arguments (the control period, the interval between servo readings); no
//! clock, no I/O.

use hexapod_types::{LEGS, odometry_status};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The estimator's tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    /// A standing foot the fit holds more than this above its foothold has lifted, metres.
    pub lift_off_m: f64,
    /// A free foot closer than this to the floor under it has touched down, metres.
    pub touch_down_m: f64,
    /// A standing foot further than this from its foothold has slipped, metres.
    pub slip_m: f64,
    /// A leg the gait lifted may still stand for this many control periods (the servos' lag).
    pub swing_grace_periods: u32,
    /// Time constant of the heading's fusion (legs against IMU), seconds.
    pub fusion_time_constant_s: f64,
    /// Time constant of the published velocity and yaw rate's low-pass, seconds.
    pub velocity_time_constant_s: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            lift_off_m: 0.001,
            touch_down_m: 0.001,
            slip_m: 0.01,
            swing_grace_periods: 2,
            fusion_time_constant_s: 600.0,
            velocity_time_constant_s: 0.2,
        }
    }
}

/// The weighted least-squares rigid transform taking `body` points onto `world` points (Kabsch:
/// centroids, SVD of the weighted covariance, a reflection refused); `None` without weight or
/// for a degenerate set.
pub fn rigid_fit(
    body: &[Vector3<f64>],
    world: &[Vector3<f64>],
    weight: &[f64],
) -> Option<Isometry3<f64>> {
    let n = body.len().min(world.len()).min(weight.len());
    let wsum: f64 = weight[..n].iter().sum();
    if n == 0 || wsum.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let (mut pc, mut qc) = (Vector3::zeros(), Vector3::zeros());
    for i in 0..n {
        pc += body[i] * weight[i];
        qc += world[i] * weight[i];
    }
    pc /= wsum;
    qc /= wsum;
    let mut h = Matrix3::zeros();
    for i in 0..n {
        h += (body[i] - pc) * (world[i] - qc).transpose() * weight[i];
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    if !r.iter().all(|x| x.is_finite()) {
        return None;
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = qc - rot * pc;
    t.iter()
        .all(|x| x.is_finite())
        .then(|| Isometry3::from_parts(Translation3::from(t), rot))
}

/// Weight of the previous pose in a fit, against 1 for each standing foot: enough to decide
/// what the feet leave open (one or two standing feet), too little to hold back the body's
/// motion (a relative shortfall of about 1e-6 per reading).
const PRIOR_WEIGHT: f64 = 1e-6;

/// The floor's height under `(x, y)`: the least-squares plane through the footholds (their mean
/// height with fewer than three, or when they are in a line); `None` without footholds.
fn floor_height(anchors: &[Option<Vector3<f64>>; LEGS], x: f64, y: f64) -> Option<f64> {
    let pts: Vec<&Vector3<f64>> = anchors.iter().flatten().collect();
    if pts.is_empty() {
        return None;
    }
    let mean = pts.iter().map(|p| p.z).sum::<f64>() / pts.len() as f64;
    if pts.len() < 3 {
        return Some(mean);
    }
    let mut m = Matrix3::zeros();
    let mut r = Vector3::zeros();
    for p in &pts {
        let row = Vector3::new(1.0, p.x, p.y);
        m += row * row.transpose();
        r += row * p.z;
    }
    match m.try_inverse() {
        Some(inv) if m.determinant().abs() > 1e-12 => {
            let c = inv * r;
            Some(c[0] + c[1] * x + c[2] * y)
        }
        _ => Some(mean),
    }
}

/// The feet's part of one reading: the body's motion since the previous reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// The body's displacement in its frame (heading) of the previous reading, metres.
    pub dx_m: [f64; 2],
    /// The body's turn, rad (positive: to the left).
    pub dyaw_rad: f64,
    /// Bit per leg: the feet standing on their footholds after this reading.
    pub used: u8,
    /// Bit per leg: the feet that slipped (and were anchored again) in this reading.
    pub slipped: u8,
    /// RMS distance of the standing feet from their footholds, metres.
    pub residual_m: f64,
}

/// The footholds and the body's pose on them (odometry frame from body frame).
#[derive(Debug, Clone)]
struct Footholds {
    pose: Isometry3<f64>,
    anchors: [Option<Vector3<f64>>; LEGS],
}

/// The body's pose on the standing feet's footholds, pulled faintly towards `prior`.
fn fit_on(
    feet: &[Vector3<f64>; LEGS],
    anchors: &[Option<Vector3<f64>>; LEGS],
    prior: &Isometry3<f64>,
) -> Option<Isometry3<f64>> {
    let prior_points = [
        Vector3::zeros(),
        Vector3::new(0.1, 0.0, 0.0),
        Vector3::new(0.0, 0.1, 0.0),
        Vector3::new(0.0, 0.0, 0.1),
    ];
    let mut body = [Vector3::zeros(); LEGS + 4];
    let mut world = [Vector3::zeros(); LEGS + 4];
    let mut weight = [0.0; LEGS + 4];
    let mut n = 0;
    for l in 0..LEGS {
        if let Some(a) = anchors[l] {
            body[n] = feet[l];
            world[n] = a;
            weight[n] = 1.0;
            n += 1;
        }
    }
    for q in prior_points {
        body[n] = q;
        world[n] = (prior * Point3::from(q)).coords;
        weight[n] = PRIOR_WEIGHT;
        n += 1;
    }
    rigid_fit(&body[..n], &world[..n], &weight[..n])
}

impl Footholds {
    /// The body at `pose` over `feet`: every foot that may stand anchored where it is.
    fn start(pose: Isometry3<f64>, feet: &[Vector3<f64>; LEGS], may_stand: [bool; LEGS]) -> Self {
        let anchors =
            std::array::from_fn(|l| may_stand[l].then(|| (pose * Point3::from(feet[l])).coords));
        Self { pose, anchors }
    }

    /// One reading: lift-offs and touch-downs by the feet's geometry, the pose fitted after each,
    /// then slips. Returns the feet that slipped.
    fn update(
        &mut self,
        feet: &[Vector3<f64>; LEGS],
        may_stand: [bool; LEGS],
        cfg: &OdometryConfig,
    ) -> u8 {
        for (a, ok) in self.anchors.iter_mut().zip(may_stand) {
            if !ok {
                *a = None;
            }
        }
        let prior = self.pose;
        let at = |pose: &Isometry3<f64>, l: usize| (pose * Point3::from(feet[l])).coords;
        let mut pose = prior;
        for _ in 0..3 * LEGS {
            if let Some(p) = fit_on(feet, &self.anchors, &prior) {
                pose = p;
            }
            // the lowest free foot at the floor touches down ...
            let lowest = (0..LEGS)
                .filter(|l| may_stand[*l] && self.anchors[*l].is_none())
                .filter_map(|l| {
                    let w = at(&pose, l);
                    let floor = floor_height(&self.anchors, w.x, w.y)?;
                    Some((w.z - floor, l, floor))
                })
                .filter(|(h, _, _)| *h < cfg.touch_down_m)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, l, floor)) = lowest {
                let mut w = at(&pose, l);
                w.z = floor;
                self.anchors[l] = Some(w);
                continue;
            }
            // ... else the highest standing foot held above its foothold lifts
            let highest = (0..LEGS)
                .filter_map(|l| Some((at(&pose, l).z - self.anchors[l]?.z, l)))
                .filter(|(h, _)| *h > cfg.lift_off_m)
                .max_by(|a, b| a.0.total_cmp(&b.0));
            match highest {
                Some((_, l)) => self.anchors[l] = None,
                None => break,
            }
        }
        self.pose = pose;
        // a foot further from its foothold than the slip distance has slipped: it stands where
        // it is now
        let mut slipped = 0u8;
        for l in 0..LEGS {
            if let Some(a) = self.anchors[l] {
                let mut w = at(&pose, l);
                w.z = a.z;
                if (w - a).norm() > cfg.slip_m {
                    self.anchors[l] = Some(w);
                    slipped |= 1 << l;
                }
            }
        }
        slipped
    }

    fn used(&self) -> u8 {
        (0..LEGS)
            .filter(|l| self.anchors[*l].is_some())
            .fold(0u8, |m, l| m | (1 << l))
    }

    fn residual(&self, feet: &[Vector3<f64>; LEGS]) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for (foot, a) in feet.iter().zip(&self.anchors) {
            if let Some(a) = a {
                sum += ((self.pose * Point3::from(*foot)).coords - a).norm_squared();
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
    }
}

/// The heading (yaw) of a pose, rad.
fn yaw_of(pose: &Isometry3<f64>) -> f64 {
    pose.rotation.euler_angles().2
}

/// What one control tick gives the estimator.
#[derive(Debug, Clone, Copy)]
pub struct TickInput<'a> {
    /// The control period, seconds.
    pub dt_s: f64,
    /// New feet from servo states that arrived since the previous tick (body frame, forward
    /// kinematics of the present ticks), with the time since the previous states, seconds.
    pub feet: Option<(&'a [[f64; 3]; LEGS], f64)>,
    /// The legs that may stand: their servos answer with torque on, and the gait has not had
    /// them in the air for longer than [`OdometryConfig::swing_grace_periods`] (the servos lag
    /// their targets, so a lifted leg's foot may still be down a period or two).
    pub may_stand: [bool; LEGS],
    /// The yaw of a new usable IMU sample, rad (`None`: no new sample, or none usable).
    pub imu_yaw_rad: Option<f64>,
    /// Whether a usable IMU sample is at hand at all (a new one or a young one).
    pub imu_usable: bool,
}

/// What the estimate of one tick gives the closed loop: the body's motion in this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Increment {
    /// The body's displacement, metres, in its frame (heading) at the start of the tick.
    pub dx_m: [f64; 2],
    /// Its turn, rad (the fused heading's change).
    pub dyaw_rad: f64,
    /// Whether the legs measured the translation this tick (three or more feet stood).
    pub measured: bool,
    /// See [`hexapod_types::odometry_status`].
    pub status: u8,
}

/// The estimator: leg odometry on footholds and the heading's complementary filter, integrated
/// into a pose in the odometry frame (the body's pose at its first reading).
#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: OdometryConfig,
    feet: Option<Footholds>,
    last_imu_yaw: Option<f64>,
    yaw: f64,
    leg_yaw: f64,
    position: [f64; 2],
    velocity: [f64; 2],
    yaw_rate: f64,
    last_fit: Option<Fit>,
    status: u8,
    slips: u64,
}

impl Estimator {
    /// An estimator at the origin of its odometry frame, waiting for its first servo reading.
    pub fn new(cfg: OdometryConfig) -> Self {
        Self {
            cfg,
            feet: None,
            last_imu_yaw: None,
            yaw: 0.0,
            leg_yaw: 0.0,
            position: [0.0; 2],
            velocity: [0.0; 2],
            yaw_rate: 0.0,
            last_fit: None,
            status: odometry_status::WAITING,
            slips: 0,
        }
    }

    /// The tuning.
    pub fn config(&self) -> &OdometryConfig {
        &self.cfg
    }

    /// Forgets the footholds and the IMU's last yaw (a hold, a take-up, a rewind: the next
    /// reading begins anew where the feet are, nothing is differenced across the gap); the
    /// position and the heading are kept, the velocities set to rest.
    pub fn restart(&mut self) {
        self.feet = None;
        self.last_imu_yaw = None;
        self.velocity = [0.0; 2];
        self.yaw_rate = 0.0;
        self.last_fit = None;
        self.status = odometry_status::WAITING;
    }

    /// One control tick: the legs' reading when new feet came, the heading's fusion, the pose.
    pub fn update(&mut self, input: &TickInput<'_>) -> Increment {
        let dt = input.dt_s;
        let mut fit = None;
        let started = self.feet.is_some();
        if let Some((raw, _)) = input.feet {
            let finite = raw.iter().flatten().all(|v| v.is_finite());
            let feet: [Vector3<f64>; LEGS] = std::array::from_fn(|l| Vector3::from(raw[l]));
            match (&mut self.feet, finite) {
                (_, false) => {}
                (None, true) => {
                    // level, its feet at z = 0 below it: the odometry frame's floor
                    let mean_z = feet.iter().map(|f| f.z).sum::<f64>() / LEGS as f64;
                    let pose = Isometry3::translation(0.0, 0.0, -mean_z);
                    self.feet = Some(Footholds::start(pose, &feet, input.may_stand));
                }
                (Some(fh), true) => {
                    let before = fh.pose;
                    let slipped = fh.update(&feet, input.may_stand, &self.cfg);
                    let d = fh.pose.translation.vector - before.translation.vector;
                    let yaw0 = yaw_of(&before);
                    let (s, c) = yaw0.sin_cos();
                    fit = Some(Fit {
                        dx_m: [c * d.x + s * d.y, -s * d.x + c * d.y],
                        dyaw_rad: wrap(yaw_of(&fh.pose) - yaw0),
                        used: fh.used(),
                        slipped,
                        residual_m: fh.residual(&feet),
                    });
                    self.slips += u64::from(slipped.count_ones());
                }
            }
        }
        let legs = fit.filter(|f| f.used.count_ones() >= 3);
        self.last_fit = fit;

        // the heading: the IMU's increment, pulled slowly towards the legs'; else the legs'
        let yaw_before = self.yaw;
        let imu_step = match (input.imu_yaw_rad, self.last_imu_yaw) {
            (Some(y), Some(last)) => Some(wrap(y - last)),
            _ => None,
        };
        if let Some(y) = input.imu_yaw_rad {
            self.last_imu_yaw = Some(y);
        }
        let leg_step = legs.map(|f| f.dyaw_rad);
        if input.imu_usable {
            let imu = imu_step.unwrap_or(0.0);
            self.yaw += imu;
            self.leg_yaw += leg_step.unwrap_or(imu);
            self.yaw += wrap(self.leg_yaw - self.yaw) * dt / self.cfg.fusion_time_constant_s;
        } else {
            self.leg_yaw += leg_step.unwrap_or(0.0);
            self.yaw = self.leg_yaw;
        }
        let dyaw = self.yaw - yaw_before;
        self.yaw = wrap(self.yaw);
        self.leg_yaw = wrap(self.leg_yaw);

        // the translation: the legs' when three feet or more stood, else the last velocity
        let (dx, measured) = match (legs, input.feet) {
            (Some(f), _) => (f.dx_m, true),
            (None, Some((_, interval))) if started && interval > 0.0 => (
                [self.velocity[0] * interval, self.velocity[1] * interval],
                false,
            ),
            _ => ([0.0; 2], false),
        };
        // the displacement is in the body's frame of the tick's start
        let (s, c) = yaw_before.sin_cos();
        self.position[0] += c * dx[0] - s * dx[1];
        self.position[1] += s * dx[0] + c * dx[1];
        if let (true, Some((_, interval))) = (measured, input.feet)
            && interval > 0.0
        {
            let a = 1.0 - (-interval / self.cfg.velocity_time_constant_s).exp();
            for (v, d) in self.velocity.iter_mut().zip(dx) {
                *v += a * (d / interval - *v);
            }
        }
        if dt > 0.0 {
            let a = 1.0 - (-dt / self.cfg.velocity_time_constant_s).exp();
            self.yaw_rate += a * (dyaw / dt - self.yaw_rate);
        }
        self.status = if !started || self.feet.is_none() {
            odometry_status::WAITING
        } else if input.feet.is_none() {
            odometry_status::STALE
        } else if !measured {
            odometry_status::FEW_FEET
        } else if !input.imu_usable {
            odometry_status::LEGS_ONLY
        } else {
            odometry_status::OK
        };
        Increment {
            dx_m: dx,
            dyaw_rad: dyaw,
            measured,
            status: self.status,
        }
    }

    /// The body's position in the odometry frame, metres.
    pub fn position_m(&self) -> [f64; 2] {
        self.position
    }

    /// The fused heading in the odometry frame, rad (-pi..pi).
    pub fn yaw_rad(&self) -> f64 {
        self.yaw
    }

    /// The legs' heading alone, rad (-pi..pi).
    pub fn leg_yaw_rad(&self) -> f64 {
        self.leg_yaw
    }

    /// The IMU yaw rate's bias the fusion implies, rad/s: the fused heading's offset from the
    /// legs' over the time constant (the first-order filter settles at `bias * tau`).
    pub fn implied_gyro_bias_rad_s(&self) -> f64 {
        wrap(self.yaw - self.leg_yaw) / self.cfg.fusion_time_constant_s
    }

    /// The body's velocity in its own frame, m/s (low-passed).
    pub fn velocity_m_s(&self) -> [f64; 2] {
        self.velocity
    }

    /// The body's yaw rate, rad/s (low-passed).
    pub fn yaw_rate_rad_s(&self) -> f64 {
        self.yaw_rate
    }

    /// The last tick's reading of the legs (`None` when there was none).
    pub fn last_fit(&self) -> Option<&Fit> {
        self.last_fit.as_ref()
    }

    /// The last tick's [`hexapod_types::odometry_status`].
    pub fn status(&self) -> u8 {
        self.status
    }

    /// Feet that slipped so far.
    pub fn slips(&self) -> u64 {
        self.slips
    }
}

/// `a` wrapped into -pi..pi.
pub fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    if (-PI..PI).contains(&a) {
        a
    } else {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Six footholds about a PhantomX's stance, on the floor (z = 0), odometry frame.
    fn holds() -> [Vector3<f64>; LEGS] {
        [
            Vector3::new(0.24, 0.18, 0.0),
            Vector3::new(0.0, 0.27, 0.0),
            Vector3::new(-0.24, 0.18, 0.0),
            Vector3::new(0.24, -0.18, 0.0),
            Vector3::new(0.0, -0.27, 0.0),
            Vector3::new(-0.24, -0.18, 0.0),
        ]
    }

    /// The body pose: at `(x, y)` and 0.1 m up, heading `yaw`, pitched by `pitch`.
    fn pose(x: f64, y: f64, yaw: f64, pitch: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, 0.1),
            UnitQuaternion::from_euler_angles(0.0, pitch, yaw),
        )
    }

    /// The feet in the body frame when the body is at `p` over `world` footholds.
    fn feet_at(p: &Isometry3<f64>, world: &[Vector3<f64>; LEGS]) -> [[f64; 3]; LEGS] {
        std::array::from_fn(|l| {
            let b = p.inverse() * Point3::from(world[l]);
            [b.x, b.y, b.z]
        })
    }

    const ALL: [bool; LEGS] = [true; LEGS];

    fn tick<'a>(feet: &'a [[f64; 3]; LEGS], imu_yaw: Option<f64>) -> TickInput<'a> {
        TickInput {
            dt_s: 0.02,
            feet: Some((feet, 0.02)),
            may_stand: ALL,
            imu_yaw_rad: imu_yaw,
            imu_usable: imu_yaw.is_some(),
        }
    }

    #[test]
    fn the_rigid_fit_gives_back_a_known_transform() {
        let p = pose(0.3, -0.1, 0.7, 0.05);
        let body: Vec<Vector3<f64>> = holds()
            .iter()
            .map(|h| h + Vector3::new(0.0, 0.0, -0.1))
            .collect();
        let world: Vec<Vector3<f64>> = body.iter().map(|b| (p * Point3::from(*b)).coords).collect();
        let f = rigid_fit(&body, &world, &[1.0; 6]).expect("fit");
        assert!((f.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!(f.rotation.angle_to(&p.rotation) < 1e-12);
        assert_eq!(rigid_fit(&body, &world, &[0.0; 6]), None);
    }

    /// The body walks and turns over footholds that stay put, pitching as it goes: the estimate
    /// follows it exactly (the pitch is not taken for travel).
    #[test]
    fn standing_feet_give_the_body_its_motion_and_pitching_is_not_travel() {
        let mut e = Estimator::new(OdometryConfig::default());
        let world = holds();
        let mut last = None;
        for k in 0..60 {
            let t = f64::from(k);
            let p = pose(0.001 * t, 0.0005 * t, 0.004 * t, 0.02 * (0.5 * t).sin());
            let feet = feet_at(&p, &world);
            let inc = e.update(&tick(&feet, None));
            if k > 0 {
                assert!(inc.measured, "tick {k}: {inc:?}");
                assert_eq!(inc.status, odometry_status::LEGS_ONLY);
            }
            last = Some(inc);
        }
        let inc = last.expect("ran");
        let p = e.position_m();
        // 59 periods from the first reading: (0.059, 0.0295) m, 0.236 rad
        assert!(
            (p[0] - 0.059).abs() < 1e-7 && (p[1] - 0.0295).abs() < 1e-7,
            "{p:?}"
        );
        assert!((e.yaw_rad() - 0.236).abs() < 1e-7, "{}", e.yaw_rad());
        // one period's motion in the body's frame of its start
        let (s, c) = (0.004f64 * 58.0).sin_cos();
        let want = [c * 0.001 + s * 0.0005, -s * 0.001 + c * 0.0005];
        assert!((inc.dx_m[0] - want[0]).abs() < 1e-8 && (inc.dx_m[1] - want[1]).abs() < 1e-8);
        assert_eq!(e.last_fit().map(|f| f.used), Some(0b11_1111));
    }

    #[test]
    fn a_lifted_foot_loses_its_foothold_and_lands_on_a_new_one() {
        let cfg = OdometryConfig::default();
        let mut e = Estimator::new(cfg);
        let mut world = holds();
        let p = pose(0.0, 0.0, 0.0, 0.0);
        e.update(&tick(&feet_at(&p, &world), None));
        // LM lifts 20 mm and swings 40 mm forward: not standing, and the body does not move
        world[1] += Vector3::new(0.04, 0.0, 0.02);
        e.update(&tick(&feet_at(&p, &world), None));
        assert_eq!(e.last_fit().map(|f| f.used), Some(0b11_1101));
        assert!(e.position_m()[0].abs() < 1e-9);
        // it lands: anchored again, where it touched
        world[1].z = 0.0;
        e.update(&tick(&feet_at(&p, &world), None));
        assert_eq!(e.last_fit().map(|f| f.used), Some(0b11_1111));
        // and the body walking on: still exact
        let q = pose(0.003, 0.0, 0.0, 0.0);
        let inc = e.update(&tick(&feet_at(&q, &world), None));
        assert!((inc.dx_m[0] - 0.003).abs() < 1e-8, "{inc:?}");
        // a leg the gait has had in the air long is not looked at, even on the floor
        let feet = feet_at(&q, &world);
        let mut input = tick(&feet, None);
        input.may_stand[4] = false;
        e.update(&input);
        assert_eq!(e.last_fit().map(|f| f.used), Some(0b10_1111));
    }

    #[test]
    fn a_slipping_foot_is_anchored_again_and_moves_the_estimate_by_its_share_only() {
        let mut e = Estimator::new(OdometryConfig::default());
        let mut world = holds();
        let p = pose(0.0, 0.0, 0.0, 0.0);
        e.update(&tick(&feet_at(&p, &world), None));
        // RR's foot slides 15 mm outwards at once while the others hold
        world[5].y -= 0.015;
        e.update(&tick(&feet_at(&p, &world), None));
        let f = *e.last_fit().expect("fit");
        assert_eq!(f.slipped, 1 << 5);
        assert!(e.position_m()[0].hypot(e.position_m()[1]) < 0.015 / 6.0 + 1e-9);
        // and it is where it slid to from now on: the next still reading moves nothing
        let before = e.position_m();
        e.update(&tick(&feet_at(&p, &world), None));
        let after = e.position_m();
        assert!((after[0] - before[0]).hypot(after[1] - before[1]) < 0.015 / 6.0 + 1e-9);
        assert_eq!(e.slips(), 1);
    }

    #[test]
    fn on_too_few_feet_the_imu_carries_the_heading_and_the_last_velocity_the_position() {
        let mut e = Estimator::new(OdometryConfig::default());
        let world = holds();
        let mut imu = 0.0;
        for k in 0..30 {
            let t = f64::from(k);
            let feet = feet_at(&pose(0.001 * t, 0.0, 0.004 * t, 0.0), &world);
            e.update(&tick(&feet, Some(imu)));
            imu += 0.004;
        }
        let (yaw, pos) = (e.yaw_rad(), e.position_m());
        let feet = feet_at(&pose(0.03, 0.0, 0.12, 0.0), &world);
        let mut blind = tick(&feet, Some(imu + 0.01));
        blind.may_stand = [true, false, false, false, false, true];
        let inc = e.update(&blind);
        assert_eq!(inc.status, odometry_status::FEW_FEET);
        assert!(!inc.measured);
        assert!(
            (e.yaw_rad() - yaw - 0.004 - 0.01).abs() < 1e-3,
            "the IMU's turn"
        );
        let moved = (e.position_m()[0] - pos[0]).hypot(e.position_m()[1] - pos[1]);
        assert!((moved - 0.001).abs() < 2e-4, "the last velocity: {moved}");
        // no new states: stale, nothing moved
        let inc = e.update(&TickInput {
            feet: None,
            ..tick(&feet, None)
        });
        assert_eq!((inc.status, inc.dx_m), (odometry_status::STALE, [0.0; 2]));
    }

    /// The gyro reads a bias of 0.02 rad/s, the legs' heading holds: the heading follows the
    /// IMU and the legs take the bias out slowly, leaving the offset `bias * tau` (no drift).
    #[test]
    fn the_heading_follows_the_imu_and_the_legs_bound_its_drift() {
        let cfg = OdometryConfig {
            fusion_time_constant_s: 5.0,
            ..OdometryConfig::default()
        };
        let mut e = Estimator::new(cfg);
        let world = holds();
        let feet = feet_at(&pose(0.0, 0.0, 0.0, 0.0), &world);
        let mut imu = 0.0;
        for _ in 0..5000 {
            e.update(&tick(&feet, Some(wrap(imu))));
            imu += 0.02 * 0.02;
        }
        assert!((e.yaw_rad() - 0.02 * 5.0).abs() < 0.005, "{}", e.yaw_rad());
        assert!(e.leg_yaw_rad().abs() < 1e-12);
        // without the IMU the legs alone: back to their heading at once
        e.update(&tick(&feet, None));
        assert_eq!(e.yaw_rad(), e.leg_yaw_rad());
    }

    #[test]
    fn a_restart_differences_nothing_across_the_gap_and_keeps_the_pose() {
        let mut e = Estimator::new(OdometryConfig::default());
        let world = holds();
        e.update(&tick(
            &feet_at(&pose(0.0, 0.0, 0.0, 0.0), &world),
            Some(0.0),
        ));
        e.update(&tick(
            &feet_at(&pose(0.002, 0.0, 0.0, 0.0), &world),
            Some(0.0),
        ));
        let p = e.position_m();
        assert!((p[0] - 0.002).abs() < 1e-8);
        e.restart();
        let inc = e.update(&tick(
            &feet_at(&pose(0.05, 0.0, 0.3, 0.0), &world),
            Some(1.0),
        ));
        assert_eq!((inc.status, inc.dx_m), (odometry_status::WAITING, [0.0; 2]));
        assert_eq!(e.position_m(), p);
        assert!(inc.dyaw_rad.abs() < 1e-9, "the IMU's jump is not a turn");
        // bad numbers are not a reading
        let mut bad = feet_at(&pose(0.05, 0.0, 0.3, 0.0), &world);
        bad[2][0] = f64::NAN;
        e.update(&tick(&bad, Some(1.0)));
        assert_eq!(e.position_m(), p);
    }
}
