//! The observation vector: the 14-value primary vector of the thesis's Table 4.6, then the
//! object's outline points.
//!
//! | index | value | unit | bounds |
//! |---|---|---|---|
//! | 0-2 | tool point x, y, height above the table | m | +-2 |
//! | 3 | tool yaw (spin about the vertical) | rad | +-pi |
//! | 4-6 | object position x, y, height of its centre above the table | m | +-2 |
//! | 7-9 | object minus tool point | m | +-4 |
//! | 10-12 | vector from the hand's nearest point to the object's nearest point (0 in contact) | m | +-4 |
//! | 13 | object height above the table | m | 0..2 |
//! | 14.. | outline points x0, y0, x1, y1, ... in table (base) coordinates, counter-clockwise | m | +-2 |
//! | after them | with `observation.shape_features`: the same points centred on their centroid and turned into their principal axes (major axis along x) | m | +-2 |

use nalgebra::{Point2, Vector3};

/// Length of the primary vector.
pub const PRIMARY_LEN: usize = 14;

/// What the observation knows of the object.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjectEstimate {
    /// Object position (centre of mass, or the perceived centroid at half height), m.
    pub position: Vector3<f64>,
    /// Height of the object's top above the table, m.
    pub height: f64,
    /// Outline points, table coordinates, m.
    pub outline: Vec<Point2<f64>>,
}

/// Names of the primary vector's values, in order.
pub const PRIMARY_NAMES: [&str; PRIMARY_LEN] = [
    "tool_x",
    "tool_y",
    "tool_z",
    "tool_yaw",
    "object_x",
    "object_y",
    "object_z",
    "object_minus_tool_x",
    "object_minus_tool_y",
    "object_minus_tool_z",
    "closest_x",
    "closest_y",
    "closest_z",
    "object_height",
];

/// Writes the shape features of `outline` into `out` (two values per point, zeros past the
/// last): the points relative to their centroid, turned so that their major axis lies along
/// x (no turn for a round outline). The object's shape without its pose: what a grasp
/// choice relative to the outline's axes can be learned from.
pub fn write_shape_features(out: &mut [f32], outline: &[Point2<f64>]) {
    let points: Vec<[f64; 2]> = outline.iter().map(|p| [p.x, p.y]).collect();
    let n = points.len().max(1) as f64;
    let (cx, cy) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let angle = super::scripted::major_axis(&points).unwrap_or(0.0);
    let (sin, cos) = angle.sin_cos();
    for (i, v) in out.iter_mut().enumerate() {
        let value = points.get(i / 2).map_or(0.0, |p| {
            let (dx, dy) = (p[0] - cx, p[1] - cy);
            if i % 2 == 0 {
                cos * dx + sin * dy
            } else {
                -sin * dx + cos * dy
            }
        });
        let value = if value.is_finite() { value as f32 } else { 0.0 };
        *v = value.clamp(-2.0, 2.0);
    }
}

/// Lower and upper bounds of an observation of `dim` values (see the module table).
pub fn observation_bounds(dim: usize) -> (Vec<f32>, Vec<f32>) {
    (0..dim).map(bound).unzip()
}

/// Upper bounds of the primary vector (the module table).
const PRIMARY_HIGH: [f32; PRIMARY_LEN] = [
    2.0,
    2.0,
    2.0,
    std::f32::consts::PI,
    2.0,
    2.0,
    2.0,
    4.0,
    4.0,
    4.0,
    4.0,
    4.0,
    4.0,
    2.0,
];

/// Lower and upper bound of observation value `i`.
fn bound(i: usize) -> (f32, f32) {
    let h = PRIMARY_HIGH.get(i).copied().unwrap_or(2.0);
    (if i == PRIMARY_LEN - 1 { 0.0 } else { -h }, h)
}

/// Writes one observation into `out` (its length decides how many outline points fit), with
/// every value clamped into its bound so the space's contract holds.
pub fn write_observation(
    out: &mut [f32],
    tool: &Vector3<f64>,
    yaw: f64,
    object: &ObjectEstimate,
    closest: &Vector3<f64>,
) {
    let rel = object.position - tool;
    let mut primary = [0.0f64; PRIMARY_LEN];
    primary[0..3].copy_from_slice(tool.as_slice());
    primary[3] = yaw;
    primary[4..7].copy_from_slice(object.position.as_slice());
    primary[7..10].copy_from_slice(rel.as_slice());
    primary[10..13].copy_from_slice(closest.as_slice());
    primary[13] = object.height;
    for (i, v) in out.iter_mut().enumerate() {
        let value = if i < PRIMARY_LEN {
            primary[i]
        } else {
            let k = (i - PRIMARY_LEN) / 2;
            match object.outline.get(k) {
                Some(p) if (i - PRIMARY_LEN).is_multiple_of(2) => p.x,
                Some(p) => p.y,
                None => 0.0,
            }
        };
        let value = if value.is_finite() { value as f32 } else { 0.0 };
        let (lo, hi) = bound(i);
        *v = value.clamp(lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 x 20 mm rectangle's outline, turned and moved on the table, gives its own shape
    /// back: centred, the long side along x; the values past the last point are zeros.
    #[test]
    fn shape_features_drop_the_pose() {
        let corners = [(-0.05, -0.01), (0.05, -0.01), (0.05, 0.01), (-0.05, 0.01)];
        let mut sides = Vec::new();
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            for j in 0..5 {
                let t = f64::from(j) / 5.0;
                sides.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        let (turn, shift): (f64, (f64, f64)) = (0.7, (0.5, 0.2));
        let (s, c) = turn.sin_cos();
        let outline: Vec<Point2<f64>> = sides
            .iter()
            .map(|&(x, y)| Point2::new(shift.0 + c * x - s * y, shift.1 + s * x + c * y))
            .collect();
        let mut out = vec![1.0f32; 2 * outline.len() + 4];
        write_shape_features(&mut out, &outline);
        let xs: Vec<f32> = out[..2 * outline.len()]
            .iter()
            .step_by(2)
            .copied()
            .collect();
        let ys: Vec<f32> = out[1..2 * outline.len()]
            .iter()
            .step_by(2)
            .copied()
            .collect();
        let max_abs = |v: &[f32]| v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!((max_abs(&xs) - 0.05).abs() < 1e-5, "{xs:?}");
        assert!((max_abs(&ys) - 0.01).abs() < 1e-5, "{ys:?}");
        assert!(xs.iter().sum::<f32>().abs() < 1e-5 && ys.iter().sum::<f32>().abs() < 1e-5);
        assert_eq!(out[2 * outline.len()..], [0.0; 4]);
    }
}
