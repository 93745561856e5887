//! Long randomized runs of the library: random stick sequences (including full reversals every
//! sample, height changes, stops and mode switches). Whatever the input: no target leaves its
//! workspace, no forbidden lift combination, no joint moves further in one period than the AX-12A
//! can carry it, stance feet never slip, and every target passes `hexapod_ik::Ik::solve_leg`
//! with status OK (no projection, no clamping).

mod common;

use common::{Segment, run};
use hexapod_gait::GaitConfig;
use hexapod_types::GaitMode;
use proptest::prelude::*;

fn segment() -> impl Strategy<Value = Segment> {
    (
        (-0.3f64..0.3, -0.3f64..0.3),
        -1.6f64..1.6,
        prop_oneof![Just(0.0), Just(0.02), Just(-0.02)],
        1u32..60,
        prop::bool::weighted(0.2),
        prop::bool::weighted(0.1),
    )
        .prop_map(|((vx, vy), w, hr, periods, rev, stop)| Segment {
            velocity: [vx, vy],
            yaw_rate: w,
            height_rate: hr,
            periods,
            reverse_every_sample: rev,
            stop,
        })
}

fn mode() -> impl Strategy<Value = GaitMode> {
    prop_oneof![
        Just(GaitMode::Combined),
        Just(GaitMode::FurthestBehind),
        Just(GaitMode::TimeToBoundary),
        Just(GaitMode::BalanceWalk),
    ]
}

fn assert_clean(v: &common::Violations, what: &str) {
    assert_eq!(v.total(), 0, "{what}: {v:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn random_sticks_never_violate_anything(
        mode in mode(),
        segments in prop::collection::vec(segment(), 4..14),
    ) {
        let (v, _, gait) = run(mode, GaitConfig::default(), &segments, [0.0, 0.0]);
        assert_clean(&v, &format!("{mode:?}"));
        prop_assert_eq!(gait.stats().workspace_corrections, 0);
    }

    #[test]
    fn full_reversals_every_sample_are_harmless(
        mode in mode(),
        vx in -0.3f64..0.3, vy in -0.3f64..0.3, w in -1.6f64..1.6,
    ) {
        let seg = Segment {
            velocity: [vx, vy], yaw_rate: w, height_rate: 0.0, periods: 300,
            reverse_every_sample: true, stop: false,
        };
        let (v, _, _) = run(mode, GaitConfig::default(), &[seg], [0.0, 0.0]);
        assert_clean(&v, &format!("{mode:?}"));
    }

    #[test]
    fn balancing_on_a_tilted_floor_keeps_every_rule(
        walk in any::<bool>(),
        roll in -0.2f64..0.2, pitch in -0.2f64..0.2,
        segments in prop::collection::vec(segment(), 2..8),
    ) {
        let mode = if walk { GaitMode::BalanceWalk } else { GaitMode::BalanceStand };
        let (v, _, _) = run(mode, GaitConfig::default(), &segments, [roll, pitch]);
        assert_clean(&v, &format!("{mode:?}"));
    }

    #[test]
    fn leaving_balance_on_a_steep_floor_for_any_mode_keeps_every_rule(
        then in mode(),
        roll in -0.2f64..0.2, pitch in -0.2f64..0.2,
        segments in prop::collection::vec(segment(), 2..8),
    ) {
        // mode 6 first, long enough to stand its feet above the stance region, then another
        // mode with random sticks: the feet come back where they can lift without a violation
        let desc = hexapod_types::RobotDescription::phantomx();
        let Ok(mut gait) = hexapod_gait::Gait::new(&desc, GaitConfig::default()) else {
            panic!("gait");
        };
        let mut checker = common::Checker::new(&desc, 50.0);
        let floor = [roll, pitch];
        let mut cmd = hexapod_types::MotionCommand {
            mode: GaitMode::BalanceStand as u8,
            ..hexapod_types::MotionCommand::default()
        };
        let mut out = gait.step(&cmd, None);
        for _ in 0..100 {
            out = gait.step(&cmd, Some(&common::imu_for(floor, &out)));
            checker.check(&out);
        }
        cmd.mode = then as u8;
        for seg in &segments {
            for k in 0..seg.periods {
                let sign = if seg.reverse_every_sample && k % 2 == 1 { -1.0 } else { 1.0 };
                cmd.velocity_m_s = [seg.velocity[0] * sign, seg.velocity[1] * sign];
                cmd.yaw_rate_rad_s = seg.yaw_rate * sign;
                cmd.height_rate_m_s = seg.height_rate;
                cmd.flags = if seg.stop { hexapod_types::motion_flags::STOP } else { 0 };
                out = gait.step(&cmd, Some(&common::imu_for(floor, &out)));
                checker.check(&out);
                cmd.mode = 0;
            }
        }
        assert_clean(&checker.v, &format!("BalanceStand then {then:?}"));
        prop_assert_eq!(gait.stats().workspace_corrections, 0);
    }

    #[test]
    fn other_rates_keep_every_rule(
        rate in prop_oneof![Just(20.0), Just(100.0), Just(333.0)],
        segments in prop::collection::vec(segment(), 2..6),
    ) {
        let mut segs = segments;
        // the same duration in seconds at any rate, so fast rates are not shorter tests
        for s in &mut segs {
            s.periods = ((f64::from(s.periods) * rate / 50.0).ceil() as u32).max(1);
        }
        let (v, _, _) = run(GaitMode::Combined, GaitConfig::at_rate(rate), &segs, [0.0, 0.0]);
        assert_clean(&v, &format!("{rate} Hz"));
    }
}
