//! Plane geometry the sim's body model and the gait's five-legged support share: the convex hull
//! of the feet (and body points) on the ground, and a point's depth inside it; and the plane
//! through the feet's ground (the gait's ground contact, the terrain tests' reference). And the
//! statics the sim's loads and the IK's preload share: the centre of mass, and how the standing
//! feet share the weight.
//!
//! Written here rather than taken from a crate: the callers run it every control period on six to
//! eighteen points, without allocating, and `geo`'s hull works on its own owned types.

use crate::LEGS;

/// `> 0` when `b` is left of the line from `o` to `a` (counter-clockwise), twice the triangle's area.
pub fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Andrew's monotone chain: the convex hull of `pts` counter-clockwise into `out` (which needs
/// room for `pts.len() + 1` points), returning its length: collinear and duplicate points
/// dropped, 1 or 2 for degenerate inputs. `pts` is sorted in place.
pub fn convex_hull(pts: &mut [[f64; 2]], out: &mut [[f64; 2]]) -> usize {
    let n = pts.len();
    if n == 0 || out.len() <= n {
        return 0;
    }
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut k = 0;
    for &p in pts.iter() {
        while k >= 2 && cross(out[k - 2], out[k - 1], p) <= 1e-12 {
            k -= 1;
        }
        out[k] = p;
        k += 1;
    }
    let lower = k + 1;
    for i in (0..n.saturating_sub(1)).rev() {
        while k >= lower && cross(out[k - 2], out[k - 1], pts[i]) <= 1e-12 {
            k -= 1;
        }
        out[k] = pts[i];
        k += 1;
    }
    // the last point repeats the first
    let m = if k > 1 { k - 1 } else { k };
    if m == 2 && (out[0][0] - out[1][0]).hypot(out[0][1] - out[1][1]) < 1e-9 {
        return 1;
    }
    m
}

/// How far `point` is inside the convex hull of `pts` (negative: outside), the distance to its
/// nearest edge; minus infinity when the hull has no area (fewer than three points not on a
/// line). At most 32 points.
pub fn depth_inside(pts: &[[f64; 2]], point: [f64; 2]) -> f64 {
    const MAX: usize = 32;
    let n = pts.len().min(MAX);
    let mut scratch = [[0.0; 2]; MAX];
    scratch[..n].copy_from_slice(&pts[..n]);
    let mut hull = [[0.0; 2]; MAX + 1];
    let m = convex_hull(&mut scratch[..n], &mut hull);
    if m < 3 {
        return f64::NEG_INFINITY;
    }
    (0..m)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % m]);
            cross(a, b, point) / (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .fold(f64::INFINITY, f64::min)
}

/// The plane `z = a + b x + c y` through `points` (least squares); a level plane at their mean
/// when they do not span one (fewer than three, or on a line); `None` for no points.
pub fn plane_fit(points: &[[f64; 3]]) -> Option<[f64; 3]> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let mean = |k: usize| points.iter().map(|p| p[k]).sum::<f64>() / n;
    let (mx, my, mz) = (mean(0), mean(1), mean(2));
    let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (x, y, z) = (p[0] - mx, p[1] - my, p[2] - mz);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxz += x * z;
        syz += y * z;
    }
    let det = sxx * syy - sxy * sxy;
    // below (1 cm)^4: the feet stand on a line (or at one point), which tilts no plane
    if points.len() < 3 || det < 1e-8 {
        return Some([mz, 0.0, 0.0]);
    }
    let b = (sxz * syy - syz * sxy) / det;
    let c = (syz * sxx - sxz * sxy) / det;
    Some([mz - b * mx - c * my, b, c])
}

/// The robot's centre of mass in the body frame: the body at its origin, each leg segment at its
/// middle; `legs` holds each leg's coxa joint, femur joint, tibia joint and foot in the body
/// frame.
pub fn centre_of_mass(masses: &crate::robot::Masses, legs: &[[[f64; 3]; 4]; LEGS]) -> [f64; 3] {
    let (mc, mf, mt) = (masses.coxa_kg, masses.femur_kg, masses.tibia_kg);
    let mut com = [0.0; 3];
    for p in legs {
        for (k, c) in com.iter_mut().enumerate() {
            *c += (p[0][k] + p[1][k]) * (0.5 * mc)
                + (p[1][k] + p[2][k]) * (0.5 * mf)
                + (p[2][k] + p[3][k]) * (0.5 * mt);
        }
    }
    com.map(|c| c / (masses.body_kg + LEGS as f64 * (mc + mf + mt)))
}

/// The vertical forces of least norm, N, with which the standing feet carry `weight_n` and
/// balance its moments about the centre `com` (feet and centre on the ground's plane), a
/// negative share (the centre outside the feet) cut to zero. The statics of a body on three or
/// more feet leave the split open; the least-norm one is what stiff legs on a level floor come
/// to. `None` when the feet span no support: fewer than three, or on a line (below (1 cm)^4 of
/// spread).
pub fn least_norm_forces(
    feet: &[[f64; 2]; LEGS],
    standing: &[bool; LEGS],
    com: [f64; 2],
    weight_n: f64,
) -> Option<[f64; LEGS]> {
    use nalgebra::{Matrix3, Vector3};
    if standing.iter().filter(|s| **s).count() < 3 {
        return None;
    }
    let row = |leg: usize| Vector3::new(1.0, feet[leg][0] - com[0], feet[leg][1] - com[1]);
    let mut aat = Matrix3::zeros();
    for leg in (0..LEGS).filter(|l| standing[*l]) {
        let a = row(leg);
        aat += a * a.transpose();
    }
    if aat.determinant().abs() < 1e-8 {
        return None;
    }
    let lambda = aat.try_inverse()? * Vector3::new(weight_n, 0.0, 0.0);
    Some(core::array::from_fn(|leg| {
        if standing[leg] {
            row(leg).dot(&lambda).max(0.0)
        } else {
            0.0
        }
    }))
}

/// The vertical force, N, with which each standing foot carries `weight_n` (the whole of it):
/// [`least_norm_forces`] scaled back up to the weight when a share was cut; shared equally when
/// the feet span no support. All zero when no foot stands.
pub fn support_forces(
    feet: &[[f64; 2]; LEGS],
    standing: &[bool; LEGS],
    com: [f64; 2],
    weight_n: f64,
) -> [f64; LEGS] {
    let stance = standing.iter().filter(|s| **s).count();
    if stance == 0 {
        return [0.0; LEGS];
    }
    let forces = least_norm_forces(feet, standing, com, weight_n).unwrap_or_else(|| {
        core::array::from_fn(|leg| {
            if standing[leg] {
                weight_n / stance as f64
            } else {
                0.0
            }
        })
    });
    let sum: f64 = forces.iter().sum();
    if sum <= 0.0 {
        return [0.0; LEGS];
    }
    forces.map(|f| f * weight_n / sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_an_inner_point_and_degenerate_sets() {
        let mut pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]];
        let mut out = [[0.0; 2]; 6];
        assert_eq!(convex_hull(&mut pts, &mut out), 4);
        assert_eq!(convex_hull(&mut [[0.0, 0.0], [1.0, 0.0]], &mut out), 2);
        assert_eq!(convex_hull(&mut [[1.0, 1.0], [1.0, 1.0]], &mut out), 1);
        assert_eq!(convex_hull(&mut [], &mut out), 0);
    }

    #[test]
    fn depth_is_the_distance_to_the_nearest_edge() {
        let square = [
            [1.0, 1.0],
            [-1.0, 1.0],
            [-1.0, -1.0],
            [1.0, -1.0],
            [0.2, 0.1],
        ];
        assert!((depth_inside(&square, [0.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((depth_inside(&square, [0.5, 0.0]) - 0.5).abs() < 1e-12);
        assert!((depth_inside(&square, [1.5, 0.0]) + 0.5).abs() < 1e-12);
        assert_eq!(depth_inside(&square[..2], [0.0, 0.0]), f64::NEG_INFINITY);
        let line = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        assert_eq!(depth_inside(&line, [1.0, 0.0]), f64::NEG_INFINITY);
    }

    #[test]
    fn the_plane_through_points_on_a_plane_is_that_plane() {
        let at = |pl: [f64; 3], x: f64, y: f64| pl[0] + pl[1] * x + pl[2] * y;
        for pl in [[0.0, 0.0, 0.0], [0.01, -0.2, 0.3], [-0.09, 0.17, -0.02]] {
            let pts: Vec<[f64; 3]> = [[0.1, 0.1], [0.2, -0.1], [-0.15, 0.12], [-0.2, -0.2]]
                .iter()
                .map(|[x, y]| [*x, *y, at(pl, *x, *y)])
                .collect();
            let got = plane_fit(&pts).expect("points");
            for k in 0..3 {
                assert!((got[k] - pl[k]).abs() < 1e-12, "{pl:?}: {got:?}");
            }
            // two points, or points on a line: level, at their mean
            let two = plane_fit(&pts[..2]).expect("points");
            assert_eq!(two[1..], [0.0, 0.0]);
            assert!((two[0] - 0.5 * (pts[0][2] + pts[1][2])).abs() < 1e-15);
            let line: Vec<[f64; 3]> = (0..4).map(|k| [0.1 * f64::from(k), 0.0, 0.01]).collect();
            assert_eq!(plane_fit(&line), Some([0.01, 0.0, 0.0]));
        }
        assert_eq!(plane_fit(&[]), None);
    }

    #[test]
    fn the_standing_feet_carry_the_weight_and_its_moments() {
        // a tripod and all six feet of a hexapod-like stance, the centre off the middle
        let feet = [
            [0.2, 0.15],
            [0.0, 0.25],
            [-0.2, 0.15],
            [0.2, -0.15],
            [0.0, -0.25],
            [-0.2, -0.15],
        ];
        let com = [0.02, -0.01];
        for standing in [
            [true; LEGS],
            [true, false, true, false, true, false],
            [false, true, false, true, false, true],
            [true, true, false, false, true, true],
        ] {
            let f = support_forces(&feet, &standing, com, 17.7);
            let sum: f64 = f.iter().sum();
            assert!((sum - 17.7).abs() < 1e-9, "{f:?}");
            for k in 0..2 {
                let moment: f64 = (0..LEGS).map(|l| f[l] * (feet[l][k] - com[k])).sum();
                assert!(
                    moment.abs() < 1e-9,
                    "{standing:?}: moment {moment} about axis {k}"
                );
            }
            for l in 0..LEGS {
                assert!(f[l] >= 0.0 && (standing[l] || f[l] == 0.0), "{f:?}");
            }
        }
    }

    #[test]
    fn a_centre_outside_the_feet_or_too_few_feet_still_share_the_whole_weight() {
        let feet = [
            [0.2, 0.1],
            [0.0, 0.2],
            [-0.2, 0.1],
            [0.2, -0.1],
            [0.0, -0.2],
            [-0.2, -0.1],
        ];
        // the centre beyond the left feet: the right feet carry nothing, the left ones all
        let left = [true, true, true, true, true, true];
        let f = support_forces(&feet, &left, [0.0, 0.5], 10.0);
        assert!((f.iter().sum::<f64>() - 10.0).abs() < 1e-9, "{f:?}");
        assert!(
            f[3..].iter().all(|x| *x == 0.0) && f[..3].iter().all(|x| *x > 0.0),
            "{f:?}"
        );
        // two feet: half each; none: nothing
        let two = [true, false, false, false, true, false];
        let f = support_forces(&feet, &two, [0.0, 0.0], 10.0);
        assert_eq!((f[0], f[4]), (5.0, 5.0));
        assert_eq!(
            support_forces(&feet, &[false; LEGS], [0.0, 0.0], 10.0),
            [0.0; LEGS]
        );
    }

    #[test]
    fn the_centre_of_mass_weighs_each_segment_at_its_middle() {
        let m = crate::robot::Masses {
            total_kg: 2.0,
            body_kg: 1.0,
            coxa_kg: 0.0,
            femur_kg: 0.0,
            tibia_kg: 1.0 / 6.0,
        };
        // every tibia from (1, 0, 0) to (1, 0, -1): the legs' half of the mass sits at (1, 0, -0.5)
        let leg = [
            [0.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0],
        ];
        let com = centre_of_mass(&m, &[leg; LEGS]);
        assert!(
            (com[0] - 0.5).abs() < 1e-12 && com[1].abs() < 1e-12,
            "{com:?}"
        );
        assert!((com[2] + 0.25).abs() < 1e-12, "{com:?}");
    }
}
