//! Plane geometry of the cutting objects: polygons, their top outline, Chaikin smoothing.

/// A point `[x, y]` in world units.
pub type Point = [f64; 2];

/// Even-odd point-in-polygon test; the polygon is closed implicitly.
pub fn contains(polygon: &[Point], p: Point) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let a = polygon[i];
        let b = polygon[(i + 1) % n];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// The highest point of the (closed) polygon on the vertical line at `x`, or `None` when the
/// line misses it: the height a knife at `x` must clear.
pub fn top_at(polygon: &[Point], x: f64) -> Option<f64> {
    let n = polygon.len();
    let mut top: Option<f64> = None;
    for i in 0..n {
        let a = polygon[i];
        let b = polygon[(i + 1) % n];
        let (lo, hi) = if a[0] <= b[0] { (a, b) } else { (b, a) };
        if x < lo[0] || x > hi[0] {
            continue;
        }
        let y = if hi[0] == lo[0] {
            a[1].max(b[1])
        } else {
            lo[1] + (x - lo[0]) / (hi[0] - lo[0]) * (hi[1] - lo[1])
        };
        top = Some(top.map_or(y, |t: f64| t.max(y)));
    }
    top
}

/// The highest point of the polygon over `x0 ..= x1`: the top at both ends and at every
/// vertex in between (the outline is piecewise linear, so its maximum is at one of them).
pub fn top_over(polygon: &[Point], x0: f64, x1: f64) -> Option<f64> {
    let (lo, hi) = if x0 <= x1 { (x0, x1) } else { (x1, x0) };
    let ends = [top_at(polygon, lo), top_at(polygon, hi)];
    let inner = polygon
        .iter()
        .filter(|p| p[0] >= lo && p[0] <= hi)
        .map(|p| top_at(polygon, p[0]));
    ends.into_iter()
        .chain(inner)
        .flatten()
        .fold(None, |m: Option<f64>, y| Some(m.map_or(y, |m| m.max(y))))
}

/// One Chaikin corner-cutting pass over an open vertex list: every edge `P1 P2` becomes
/// `3/4 P1 + 1/4 P2` and `1/4 P1 + 3/4 P2`, so the two end points move inwards.
pub fn chaikin(points: &[Point]) -> Vec<Point> {
    let mut out = Vec::with_capacity(2 * points.len().saturating_sub(1));
    for e in points.windows(2) {
        let (p, q) = (e[0], e[1]);
        out.push([0.75 * p[0] + 0.25 * q[0], 0.75 * p[1] + 0.25 * q[1]]);
        out.push([0.25 * p[0] + 0.75 * q[0], 0.25 * p[1] + 0.75 * q[1]]);
    }
    out
}

/// Per-coordinate minimum and maximum of a point list.
pub fn bounds(points: &[Point]) -> (Point, Point) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Python's float floor division `a // b` (CPython's `float_floor_div`), which the authors'
/// generator uses to count cuts; `(a / b).floor()` differs from it at some boundaries.
pub fn py_floordiv(a: f64, b: f64) -> f64 {
    let mut m = a % b;
    let mut div = (a - m) / b;
    if m != 0.0 && ((b < 0.0) != (m < 0.0)) {
        m += b;
        div -= 1.0;
    }
    let _ = m;
    if div != 0.0 {
        let mut floordiv = div.floor();
        if div - floordiv > 0.5 {
            floordiv += 1.0;
        }
        floordiv
    } else {
        0.0_f64.copysign(a / b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [Point; 4] = [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]];

    #[test]
    fn containment_and_top() {
        assert!(contains(&SQUARE, [0.5, 0.5]));
        assert!(!contains(&SQUARE, [0.5, 1.5]));
        assert!(!contains(&SQUARE, [-0.1, 0.5]));
        let roof = [[0.0, 0.0], [0.0, 1.0], [2.0, 2.0], [2.0, 0.0]];
        assert_eq!(top_at(&roof, 1.0), Some(1.5));
        assert_eq!(top_at(&roof, 0.0), Some(1.0));
        assert_eq!(top_at(&roof, 2.5), None);
        assert_eq!(top_over(&roof, 0.5, 1.0), Some(1.5));
        assert_eq!(top_over(&roof, -1.0, 3.0), Some(2.0));
    }

    #[test]
    fn chaikin_cuts_corners() {
        let out = chaikin(&[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]);
        assert_eq!(out, vec![[1.0, 0.0], [3.0, 0.0], [4.0, 1.0], [4.0, 3.0]]);
    }

    #[test]
    fn floor_division_matches_python() {
        // Values checked with CPython 3.11.
        assert_eq!(py_floordiv(0.6, 0.2), 2.0);
        assert_eq!(py_floordiv(1.0, 0.2), 4.0);
        assert_eq!(py_floordiv(1.5, 0.2), 7.0);
        assert_eq!(py_floordiv(0.45, 0.2), 2.0);
        assert_eq!(py_floordiv(-0.3, 0.2), -2.0);
        assert_eq!(py_floordiv(0.0, 0.2), 0.0);
    }
}
