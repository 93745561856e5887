//! What crosses the link and what does not, through the real binary: two domains (the robot's,
//! the laptop's) joined only by two `hexapod-link` processes over Zenoh on loopback. A motion
//! command crosses laptop to robot with its header as it was published (never restamped); servo
//! states cross robot to laptop; a raw remote frame (in no list) does not cross, nor do servo
//! states published on the laptop (the right service, the wrong way).

mod common;

use std::time::{Duration, Instant};

use hexapod_test_support::TestDomain;
use hexapod_types::ipc::Ipc;
use hexapod_types::{Header, MotionCommand, RemoteFrame, ServoStates, services};

/// Origin stamps that mark who published a sample.
const FROM_ROBOT: u64 = 1;
const FROM_LAPTOP: u64 = 2;

#[test]
fn commands_cross_to_the_robot_and_only_what_the_lists_allow_crosses() {
    let robot = TestDomain::new("link-robot");
    let laptop = TestDomain::new("link-laptop");
    let port = common::free_port();
    let robot_link = common::robot_link(&robot, port, &["--probe-hz", "0"]);
    let laptop_link = common::laptop_link(&laptop, port, &["--probe-hz", "0"]);

    let r = Ipc::open("test-robot", robot.name()).unwrap();
    let l = Ipc::open("test-laptop", laptop.name()).unwrap();
    let mut cmd_pub = l
        .publisher::<MotionCommand>(services::MOTION_COMMAND)
        .unwrap();
    let mut frame_pub = l.publisher::<RemoteFrame>(services::REMOTE_FRAME).unwrap();
    let mut wrong_way = l.publisher::<ServoStates>(services::SERVO_STATE).unwrap();
    let states_on_laptop = l.subscriber::<ServoStates>(services::SERVO_STATE).unwrap();
    let cmd_sub = r
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .unwrap();
    let frame_sub = r.subscriber::<RemoteFrame>(services::REMOTE_FRAME).unwrap();
    let states_on_robot = r.subscriber::<ServoStates>(services::SERVO_STATE).unwrap();
    let mut states_pub = r.publisher::<ServoStates>(services::SERVO_STATE).unwrap();

    let mut sent: Vec<Header> = Vec::new();
    let mut crossed: Vec<Header> = Vec::new();
    let mut states_back = 0;
    let mut frames = 0;
    let mut laptop_states_on_robot = 0;
    let start = Instant::now();
    let mut first_crossing: Option<Instant> = None;
    // Publish until both ways have carried something, then one more second of the forbidden.
    while first_crossing.is_none_or(|t| t.elapsed() < Duration::from_secs(1)) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "nothing crossed in 60 s: commands {}, states back {states_back}\nrobot link:\n{}\nlaptop link:\n{}",
            crossed.len(),
            robot_link.output(),
            laptop_link.output()
        );
        let cmd = MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        sent.push(cmd_pub.publish(cmd, 1_000 + sent.len() as u64).unwrap());
        frame_pub
            .publish(RemoteFrame::default(), FROM_LAPTOP)
            .unwrap();
        wrong_way
            .publish(ServoStates::default(), FROM_LAPTOP)
            .unwrap();
        states_pub
            .publish(ServoStates::default(), FROM_ROBOT)
            .unwrap();
        std::thread::sleep(Duration::from_millis(30));
        cmd_sub.drain(|c| crossed.push(c.header)).unwrap();
        frame_sub.drain(|_| frames += 1).unwrap();
        states_on_robot
            .drain(|s| {
                if s.header.origin_ns == FROM_LAPTOP {
                    laptop_states_on_robot += 1;
                }
            })
            .unwrap();
        states_on_laptop
            .drain(|s| {
                if s.header.origin_ns == FROM_ROBOT {
                    states_back += 1;
                }
            })
            .unwrap();
        if first_crossing.is_none() && !crossed.is_empty() && states_back > 0 {
            first_crossing = Some(Instant::now());
        }
    }

    // The commands arrive with the laptop's header exactly: seq, stamp and origin.
    assert!(crossed.len() > 5, "only {} commands crossed", crossed.len());
    for h in &crossed {
        assert!(sent.contains(h), "a command arrived restamped: {h:?}");
    }
    assert_eq!(frames, 0, "a remote frame (in no list) crossed");
    assert_eq!(
        laptop_states_on_robot, 0,
        "servo states published on the laptop reached the robot"
    );
    drop(laptop_link);
    drop(robot_link);
}
