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
