//! The Foxglove 3D view against an independent truth: the simulated plant's own foot positions.
//! Composing the recorded `world -> body` transform with `body -> <leg>_foot` (servo ticks through
//! forward kinematics) must land on the plant's `feet_world_m`, on a level and on a tilted floor.
//! This catches a wrong quaternion convention, frame order or joint sign in the view.

#![allow(clippy::expect_used)]

use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::messages::sim_command;
use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{RobotDescription, SimControl};
use hexapod_viz::foxglove::messages::{FrameTransform, FrameTransforms};
use hexapod_viz::{AnyMessage, Scene, ViewChannel};
use prost::Message as _;

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    // v + 2 w (q x v) + 2 q x (q x v)
    let c1 = [
        y * v[2] - z * v[1],
        z * v[0] - x * v[2],
        x * v[1] - y * v[0],
    ];
    let c2 = [
        y * c1[2] - z * c1[1],
        z * c1[0] - x * c1[2],
        x * c1[1] - y * c1[0],
    ];
    [0, 1, 2].map(|i| v[i] + 2.0 * w * c1[i] + 2.0 * c2[i])
}

fn xyz(t: &FrameTransform) -> [f64; 3] {
    let v = t.translation.expect("translation");
    [v.x, v.y, v.z]
}

fn quat(t: &FrameTransform) -> [f64; 4] {
    let q = t.rotation.expect("rotation");
    [q.x, q.y, q.z, q.w]
}

/// The largest distance between the view's feet and the plant's, metres.
fn worst_foot_error(plant: &Plant, scene: &mut Scene) -> f64 {
    let truth = plant.truth();
    let mut tfs: Vec<FrameTransform> = Vec::new();
    for m in [
        AnyMessage::from(truth),
        AnyMessage::from(plant.servo_states()),
    ] {
        scene.update(&m, |v| {
            if v.channel() == ViewChannel::Transforms {
                // Read back from the protobuf the recording and the live view carry.
                let mut bytes = Vec::new();
                v.encode(&mut bytes);
                let decoded = FrameTransforms::decode(bytes.as_slice()).expect("decodes");
                tfs.extend(decoded.transforms);
            }
        });
    }
    let body = tfs
        .iter()
        .find(|t| t.child_frame_id == "body")
        .expect("world -> body");
    assert_eq!(body.parent_frame_id, "world");
    let (t, q) = (xyz(body), quat(body));
    let mut worst = 0.0f64;
    for (leg, name) in LEG_NAMES.iter().enumerate() {
        let foot = tfs
            .iter()
            .find(|f| f.child_frame_id == format!("{name}_foot"))
            .expect("foot frame");
        assert_eq!(foot.parent_frame_id, "body");
        let p = rotate(q, xyz(foot));
        let world = [p[0] + t[0], p[1] + t[1], p[2] + t[2]];
        let want = truth.feet_world_m[leg];
        let d = ((world[0] - want[0]).powi(2)
            + (world[1] - want[1]).powi(2)
            + (world[2] - want[2]).powi(2))
        .sqrt();
        worst = worst.max(d);
    }
    worst
}

#[test]
fn foot_frames_land_on_the_plants_feet() {
    let desc = RobotDescription::phantomx();
    let mut plant = Plant::new(&desc, PlantConfig::without_noise());
    let mut scene = Scene::new(&desc, 0.0);
    for _ in 0..100 {
        plant.step(0.01);
    }
    let level = worst_foot_error(&plant, &mut scene);
    assert!(
        level < 0.003,
        "level floor: the view's feet are {:.1} mm off",
        level * 1e3
    );
    plant.control(&SimControl {
        command: sim_command::FLOOR_STEP,
        floor_rpy_rad: [8f64.to_radians(), -5f64.to_radians(), 0.0],
        ..SimControl::default()
    });
    for _ in 0..200 {
        plant.step(0.01);
    }
    let truth = plant.truth();
    assert!(
        truth.rpy_rad[0].abs() + truth.rpy_rad[1].abs() > 0.02,
        "the body should tilt with the floor: {:?}",
        truth.rpy_rad
    );
    let tilted = worst_foot_error(&plant, &mut scene);
    assert!(
        tilted < 0.003,
        "tilted floor: the view's feet are {:.1} mm off",
        tilted * 1e3
    );
}
