//! Plane geometry the sim's body model and the gait's five-legged support share: the convex hull
//! of the feet (and body points) on the ground, and a point's depth inside it; and the plane
//! through the feet's ground (the gait's ground contact, the terrain tests' reference).
//!
//! Written here rather than taken from a crate: the callers run it every control period on six to
//! eighteen points, without allocating, and `geo`'s hull works on its own owned types.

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
}
