//! Scratch trace of a straight walk.
use hexapod_gait::{Gait, GaitConfig};
use hexapod_types::{MotionCommand, RobotDescription};

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap_or(0.0)).collect();
    let desc = RobotDescription::phantomx();
    let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
    println!("foot speed bound {:.3}", g.foot_speed_bound_m_s());
    for leg in 0..6 {
        let (lo, hi) = g.workspace().bearing_limits(leg);
        println!("leg {leg} bearing {:.1}..{:.1}", lo.to_degrees(), hi.to_degrees());
    }
    let cmd = MotionCommand { velocity_m_s: [args[0], args[1]], yaw_rate_rad_s: args[2], ..Default::default() };
    for k in 0..300 {
        let out = g.step(&cmd, None);
        if k % 5 == 0 {
            let polar: Vec<String> = (0..6).map(|l| {
                let (r, b) = g.workspace().frame(l).polar([out.feet_m[l][0], out.feet_m[l][1]]);
                format!("{}{:.3}/{:.0}", if out.phase[l] == 1 { "^" } else { " " }, r, b.to_degrees())
            }).collect();
            println!("{k:3} v {:.3} {:.3} w {:.2} q {} f {:02x} {}", out.body_velocity_m_s[0], out.body_velocity_m_s[1], out.body_yaw_rate_rad_s, out.legs_allowed_in_air, out.flags, polar.join(" "));
        }
    }
    println!("{:?}", g.stats());
}
