//! `hexapod-ik`: the IK process and its one-shot calibration tools. This file only parses
//! arguments, opens services and prints; the work, the process's rules included, is in the
//! `hexapod_ik` library ([`hexapod_ik::IkCore`] for the process, [`hexapod_ik::reach`] for the
//! workspace tool).
//!
//! - `hexapod-ik [run] [--smoothing]`: subscribes `hexapod/gait/feet`, answers every FootTargets
//!   with one JointTargets on `hexapod/ik/joints` (the input's seq and origin stamp carried, a
//!   fresh publish stamp), event-driven.
//! - `hexapod-ik solve --leg LM --frame leg|body X Y Z`: joint angles and ticks for one foot point.
//! - `hexapod-ik fk --leg LM COXA FEMUR TIBIA`: the foot position for three ticks.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use hexapod_ik::reach::{ReachOptions, ReachRow, workspace_rows};
use hexapod_ik::{Ik, IkCore, IkOptions, Preload, leg_by_name};
use hexapod_types::chain::KinematicChain;
use hexapod_types::clock::ClockMode;
use hexapod_types::ipc::{Ipc, resolve_domain};
use hexapod_types::robot::JOINT_NAMES;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{FootTargets, JointTargets, RobotDescription, leg_status, services};
use iceoryx2::prelude::CallbackProgression;

/// Foot targets to joint angles and servo ticks (thesis section 3.5).
#[derive(Debug, Parser)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Options of `run` (the default when no subcommand is given).
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the IK process: hexapod/gait/feet in, hexapod/ik/joints out (the default).
    Run(RunArgs),
    /// Solve one foot position and print joint angles (degrees) and servo ticks.
    Solve(SolveArgs),
    /// Forward kinematics: print the foot position for three servo ticks.
    Fk(FkArgs),
    /// Measure the legs' radial reach per foot depth and print it as `[workspace] rows` for a
    /// robot description (the thesis's method, section 3.6).
    Reach(ReachArgs),
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Robot description TOML (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Send moving speeds so each leg's servos reach their goals together at the next sample.
    #[arg(long)]
    smoothing: bool,
    /// The control period smoothing plans for, seconds (the gait's period; 50 Hz by default).
    #[arg(long, default_value_t = 0.02, value_name = "S")]
    period_s: f64,
    /// Lead the stance servos' goals by the sag the body's weight gives them (an AX-12A's
    /// compliance: 1.5 N m at 32 ticks off its goal), so the horns stand where the joint angles
    /// say. Experimental, off by default: a restarted gait takes up from the goals the servos
    /// hold, which then carry the lead (processes/ik/README.md).
    #[arg(long)]
    preload: bool,
    /// real: stamp the joint targets with this machine's clock. sim: with the foot targets'
    /// own stamp, the simulated time of the gait's tick (a set in sim time,
    /// hexapod_types::clock); the ik answers each foot target at once either way.
    #[arg(
        long,
        env = "HEXAPOD_CLOCK",
        default_value = "real",
        value_name = "real|sim"
    )]
    clock: ClockMode,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Frame {
    /// The leg's own frame: x outward along the leg's mount yaw, y left of x, z up, origin on the
    /// coxa axis at the femur joint's height.
    Leg,
    /// The body frame: x forward, y left, z up.
    Body,
}

#[derive(Debug, Args)]
struct SolveArgs {
    /// Leg: LF, LM, LR, RF, RM or RR.
    #[arg(long)]
    leg: String,
    /// The frame X Y Z are given in.
    #[arg(long, value_enum, default_value_t = Frame::Leg)]
    frame: Frame,
    /// Robot description TOML (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Foot x, metres.
    #[arg(allow_negative_numbers = true)]
    x: f64,
    /// Foot y, metres.
    #[arg(allow_negative_numbers = true)]
    y: f64,
    /// Foot z, metres.
    #[arg(allow_negative_numbers = true)]
    z: f64,
}

#[derive(Debug, Args)]
struct FkArgs {
    /// Leg: LF, LM, LR, RF, RM or RR.
    #[arg(long)]
    leg: String,
    /// Robot description TOML (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Coxa tick (0..1023).
    coxa: u16,
    /// Femur tick (0..1023).
    femur: u16,
    /// Tibia tick (0..1023).
    tibia: u16,
}

#[derive(Debug, Args)]
struct ReachArgs {
    /// Robot description TOML (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Stay this many ticks inside every femur and tibia limit.
    #[arg(long, default_value_t = 8.0, value_name = "TICKS")]
    margin_ticks: f64,
    /// Added to the measured inner radius, metres.
    #[arg(long, default_value_t = 0.010, value_name = "M")]
    inner_margin_m: f64,
    /// Taken from the measured outer radius, metres.
    #[arg(long, default_value_t = 0.015, value_name = "M")]
    outer_margin_m: f64,
    /// The smallest inner radius written (keeps feet out from under the body), metres.
    #[arg(long, default_value_t = 0.070, value_name = "M")]
    min_inner_m: f64,
    /// First foot depth below the coxa axis, metres.
    #[arg(long, default_value_t = 0.03, value_name = "M")]
    from_m: f64,
    /// Last foot depth, metres.
    #[arg(long, default_value_t = 0.15, value_name = "M")]
    to_m: f64,
    /// Depth step, metres.
    #[arg(long, default_value_t = 0.01, value_name = "M")]
    step_m: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(&cli.run),
        Some(Command::Run(args)) => run(&args),
        Some(Command::Solve(args)) => solve(&args),
        Some(Command::Fk(args)) => fk(&args),
        Some(Command::Reach(args)) => reach(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The chain of contexts, one line: what a person needs, without a backtrace.
            eprintln!("hexapod-ik: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn load_robot(path: Option<&PathBuf>) -> Result<RobotDescription> {
    Ok(RobotDescription::from_arg(path.map(PathBuf::as_path))?)
}

fn run(args: &RunArgs) -> Result<()> {
    let desc = load_robot(args.robot.as_ref())?;
    let options = IkOptions {
        smoothing: args.smoothing,
        period_s: args.period_s,
        preload: args.preload.then(Preload::default),
    };
    let mut core = IkCore::new(&desc, options).context("--period-s")?;
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("ik", &domain)
        .with_context(|| format!("opening the IPC node in domain `{domain}`"))?;
    let feet = ipc
        .subscriber::<FootTargets>(services::GAIT_FEET)
        .with_context(|| format!("subscribing to {}", services::GAIT_FEET))?;
    let mut joints = ipc
        .publisher::<JointTargets>(services::IK_JOINTS)
        .with_context(|| format!("opening the publisher of {}", services::IK_JOINTS))?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_feet = hexapod_types::ipc::Woken::attach(&waitset, feet.listener())
        .with_context(|| format!("attaching the listener of {}", services::GAIT_FEET))?;
    eprintln!(
        "[ik] domain `{domain}`, robot `{}`, smoothing {}, sag lead {}",
        desc.name,
        if options.smoothing { "on" } else { "off" },
        if options.preload.is_some() {
            "on"
        } else {
            "off"
        }
    );
    let shutdown = ipc
        .run(&waitset, |id| {
            if on_feet.is(id) {
                let drained = feet.drain(|targets| {
                    let now_ns = match args.clock {
                        ClockMode::Real => monotonic_ns(),
                        ClockMode::Sim => targets.header.stamp_ns,
                    };
                    let out = core.on_feet(&targets, now_ns);
                    for fault in &out.faults {
                        ipc.fault(fault);
                    }
                    if let Err(e) = joints.send_as_is(out.joints) {
                        ipc.fault(&format!("publish failed: {e}"));
                    }
                });
                if let Err(e) = drained {
                    ipc.fault(&format!("receive failed: {e}"));
                }
            }
            CallbackProgression::Continue
        })
        .context("running the IK loop")?;
    eprintln!("[ik] stopped ({shutdown:?})");
    Ok(())
}

fn solve(args: &SolveArgs) -> Result<()> {
    let desc = load_robot(args.robot.as_ref())?;
    let leg = leg_by_name(&desc, &args.leg)?;
    let point = [args.x, args.y, args.z];
    if !point.iter().all(|v| v.is_finite()) {
        bail!("the foot position {point:?} is not finite: give three numbers in metres");
    }
    let mut ik = Ik::new(&desc, IkOptions::default());
    // Frames and the reached point through the shared chain: what the tool prints is the robot
    // model, not the IK's own view of it.
    let chain = KinematicChain::new(&desc);
    let foot_body = match args.frame {
        Frame::Leg => chain.leg_to_body(leg, point),
        Frame::Body => point,
    };
    let s = ik.solve_leg(leg, foot_body);
    if s.status == leg_status::KEPT_LAST {
        bail!(
            "{point:?} is behind {}'s coxa axis: the IK has no solution there",
            desc.legs[leg].name
        );
    }
    let reached_body = chain.foot_body(leg, s.angles_rad);
    let reached_leg = chain.foot_leg(leg, s.angles_rad);
    let angles_deg = s.angles_rad.map(f64::to_degrees);
    if args.json {
        let v = serde_json::json!({
            "leg": desc.legs[leg].name,
            "angles_deg": angles_deg,
            "ticks": s.ticks,
            "foot_m": { "body": reached_body, "leg": reached_leg },
            "status": leg_status::name(s.status),
        });
        println!("{v}");
        return Ok(());
    }
    println!("{} ({})", desc.legs[leg].name, leg_status::name(s.status));
    for j in 0..3 {
        println!(
            "  {:<5} {:>8.2} deg  tick {:>4}  (id {})",
            JOINT_NAMES[j],
            angles_deg[j],
            s.ticks[j],
            desc.servo_id(leg, j)
        );
    }
    if s.status != leg_status::OK {
        println!(
            "  reached: leg [{:.4}, {:.4}, {:.4}] m, body [{:.4}, {:.4}, {:.4}] m",
            reached_leg[0],
            reached_leg[1],
            reached_leg[2],
            reached_body[0],
            reached_body[1],
            reached_body[2]
        );
    }
    Ok(())
}

fn fk(args: &FkArgs) -> Result<()> {
    let desc = load_robot(args.robot.as_ref())?;
    let leg = leg_by_name(&desc, &args.leg)?;
    let ticks = [args.coxa, args.femur, args.tibia];
    let mut in_limits = true;
    for (j, t) in ticks.iter().enumerate() {
        let [lo, hi] = desc.tick_limits(leg, j);
        if *t >= desc.servo.ticks {
            bail!(
                "{} tick {t} is beyond the servo's range 0..{}",
                JOINT_NAMES[j],
                desc.servo.ticks - 1
            );
        }
        if !(lo..=hi).contains(t) {
            in_limits = false;
            eprintln!(
                "warning: {} tick {t} is outside the hard limits [{lo}, {hi}]",
                JOINT_NAMES[j]
            );
        }
    }
    let angles: [f64; 3] =
        core::array::from_fn(|j| desc.tick_to_angle(leg, j, f64::from(ticks[j])));
    let chain = KinematicChain::new(&desc);
    let body = chain.foot_body(leg, angles);
    let leg_frame = chain.foot_leg(leg, angles);
    let angles_deg = angles.map(f64::to_degrees);
    if args.json {
        let v = serde_json::json!({
            "leg": desc.legs[leg].name,
            "ticks": ticks,
            "angles_deg": angles_deg,
            "foot_m": { "body": body, "leg": leg_frame },
            "in_limits": in_limits,
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "{} ticks {:?} = angles [{:.2}, {:.2}, {:.2}] deg",
        desc.legs[leg].name, ticks, angles_deg[0], angles_deg[1], angles_deg[2]
    );
    println!(
        "  foot, leg frame:  [{:.4}, {:.4}, {:.4}] m",
        leg_frame[0], leg_frame[1], leg_frame[2]
    );
    println!(
        "  foot, body frame: [{:.4}, {:.4}, {:.4}] m",
        body[0], body[1], body[2]
    );
    Ok(())
}

fn reach(args: &ReachArgs) -> Result<()> {
    let desc = load_robot(args.robot.as_ref())?;
    let options = ReachOptions {
        margin_ticks: args.margin_ticks,
        inner_margin_m: args.inner_margin_m,
        outer_margin_m: args.outer_margin_m,
        min_inner_m: args.min_inner_m,
        from_m: args.from_m,
        to_m: args.to_m,
        step_m: args.step_m,
    };
    let rows = workspace_rows(&desc, &options)?;
    println!(
        "# [depth m, inner m, outer m]: {} ticks inside the limits, +{} m inside, -{} m outside,",
        args.margin_ticks, args.inner_margin_m, args.outer_margin_m
    );
    println!(
        "# inner at least {} m; rounded to 0.5 mm towards the middle.",
        args.min_inner_m
    );
    println!("rows = [");
    for row in rows {
        match row {
            ReachRow::Row([depth, inner, outer]) => {
                println!("    [{depth:.3}, {inner:.4}, {outer:.4}],");
            }
            ReachRow::OutOfReach(depth) => {
                eprintln!("depth {depth:.3} m: out of reach on some leg, row left out");
            }
            ReachRow::NoRoom(depth) => {
                eprintln!("depth {depth:.3} m: the margins leave no room, row left out");
            }
        }
    }
    println!("]");
    Ok(())
}
