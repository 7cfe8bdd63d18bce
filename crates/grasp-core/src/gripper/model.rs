//! Physical constants of the Robotiq 3-Finger gripper and the mappings from command bytes to
//! physical quantities (SPEC section 3, thesis section 4.4).
//!
//! Lengths are in metres, masses in kilograms, angles in radians unless a name ends in `_DEG`.
//! Finger joint angles follow the thesis: `theta1` (proximal), `theta2` (middle) and `theta3`
//! (distal), zero with the finger straight, positive towards closing.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use super::registers::GripMode;

/// Base of finger A (the lone "thumb") in the palm frame (public URDF).
pub const FINGER_BASE_A: [f64; 3] = [0.0455, 0.0214, 0.0];
/// Base of finger B in the palm frame. SPEC gives B and C at z = +-36 mm without saying which
/// is which; B is taken on the +z side.
pub const FINGER_BASE_B: [f64; 3] = [-0.0455, 0.0214, 0.036];
/// Base of finger C in the palm frame (the -z side, see [`FINGER_BASE_B`]).
pub const FINGER_BASE_C: [f64; 3] = [-0.0455, 0.0214, -0.036];
/// Finger bases indexed A, B, C.
pub const FINGER_BASES: [[f64; 3]; 3] = [FINGER_BASE_A, FINGER_BASE_B, FINGER_BASE_C];

/// Distance from the finger base on the palm to joint 1.
pub const PALM_TO_JOINT1: f64 = 0.020;
/// Proximal phalanx: joint 1 to joint 2.
pub const PROXIMAL_LENGTH: f64 = 0.057;
/// Middle phalanx: joint 2 to joint 3.
pub const MIDDLE_LENGTH: f64 = 0.039;
/// Distal phalanx: joint 3 to the fingertip.
pub const DISTAL_LENGTH: f64 = 0.040;
/// Phalanx lengths indexed by link (proximal, middle, distal).
pub const PHALANX_LENGTHS: [f64; 3] = [PROXIMAL_LENGTH, MIDDLE_LENGTH, DISTAL_LENGTH];

/// Palm mass (manufacturer figure).
pub const PALM_MASS: f64 = 1.726;
/// Proximal phalanx mass, per finger.
pub const PROXIMAL_MASS: f64 = 0.126;
/// Middle phalanx mass, per finger.
pub const MIDDLE_MASS: f64 = 0.060;
/// Distal phalanx mass, per finger.
pub const DISTAL_MASS: f64 = 0.024;
/// Phalanx masses indexed by link (proximal, middle, distal).
pub const PHALANX_MASSES: [f64; 3] = [PROXIMAL_MASS, MIDDLE_MASS, DISTAL_MASS];

/// Upper limit of theta1, degrees (thesis eq. 4.4.1).
pub const THETA1_MAX_DEG: f64 = 67.0;
/// Upper limit of theta2, degrees (thesis eq. 4.4.2).
pub const THETA2_MAX_DEG: f64 = 90.0;
/// Lower limit of theta3, degrees (thesis eq. 4.4.3).
pub const THETA3_MIN_DEG: f64 = -55.0;
/// Upper limit of theta3, degrees (thesis eq. 4.4.3).
pub const THETA3_MAX_DEG: f64 = 43.0;

/// Range `[lower, upper]` of theta1, radians.
pub const THETA1_RANGE: [f64; 2] = [0.0, THETA1_MAX_DEG.to_radians()];
/// Range `[lower, upper]` of theta2, radians.
pub const THETA2_RANGE: [f64; 2] = [0.0, THETA2_MAX_DEG.to_radians()];
/// Range `[lower, upper]` of theta3, radians.
pub const THETA3_RANGE: [f64; 2] = [THETA3_MIN_DEG.to_radians(), THETA3_MAX_DEG.to_radians()];
/// Joint ranges indexed by link.
pub const JOINT_RANGES: [[f64; 2]; 3] = [THETA1_RANGE, THETA2_RANGE, THETA3_RANGE];

/// Largest motor position byte (fully closed).
pub const MOTOR_MAX: f64 = 255.0;
/// Motor position at which link 3 reaches its lower stop in the empty close (eq. 4.4.4).
pub const MOTOR_LINK3_STOP: f64 = 110.0;
/// Motor position at which link 1 reaches its limit in the empty close (eq. 4.4.4).
pub const MOTOR_LINK1_LIMIT: f64 = 140.0;

/// Rate of links 1 and 3 per motor count, degrees (thesis eq. 4.4.5: `V1 = 67 / 140`).
pub const LINK1_DEG_PER_COUNT: f64 = THETA1_MAX_DEG / MOTOR_LINK1_LIMIT;
/// Rate of link 2 per motor count, degrees (SPEC's reading of eq. 4.4.5: `V2 = 90 / 100`).
pub const LINK2_DEG_PER_COUNT: f64 = 0.9;
/// Rate of link 3 per motor count while it closes (the last closing stage), degrees.
///
/// Neither SPEC nor the thesis give it. Once links 1 and 2 are stopped the motor drives the
/// distal links alone, so link 3 is taken to close at link 2's measured rate (`V2`); the slower
/// `V1` would leave the motor's 255 counts too short to wrap an object touched early on link 1.
pub const LINK3_DEG_PER_COUNT: f64 = LINK2_DEG_PER_COUNT;
/// Where link 3 stops in the first closing stage, degrees: `-(67/140) * 110`, about -52.6.
///
/// The linkage reaches its stop there, 2.4 degrees above the -55 joint range of eq. 4.4.3,
/// which is why the reference curve holds theta3 at this value and not at -55.
pub const LINK3_STOP_DEG: f64 = -LINK1_DEG_PER_COUNT * MOTOR_LINK3_STOP;

/// Slowest fingertip speed, m/s (speed byte 0).
pub const FINGERTIP_SPEED_MIN: f64 = 0.022;
/// Fastest fingertip speed, m/s (SPEC's 110 mm/s).
pub const FINGERTIP_SPEED_MAX: f64 = 0.110;
/// Smallest grip force, N (force byte 0).
pub const GRIP_FORCE_MIN: f64 = 15.0;
/// Largest grip force, N.
pub const GRIP_FORCE_MAX: f64 = 60.0;

/// Scissor angle of the basic mode, degrees. Positive turns B and C towards each other.
pub const SCISSOR_BASIC_DEG: f64 = 0.0;
/// Scissor angle of the pinch mode, degrees (B and C about 11 degrees towards each other).
pub const SCISSOR_PINCH_DEG: f64 = 11.0;
/// Scissor angle of the wide mode, degrees (B and C spread about 16-17 degrees).
pub const SCISSOR_WIDE_DEG: f64 = -16.5;
/// Half travel of the scissor mode, degrees: B and C close on each other from -11 to +11.
pub const SCISSOR_MODE_TRAVEL_DEG: f64 = 11.0;
/// Largest finger position byte in pinch mode: the fingertips meet there (SPEC: about 177).
pub const PINCH_CLOSURE_CAP: u8 = 177;

/// Fingertip speed for a speed byte, m/s: the public driver constant `mm/s = 22 + count/2.94`.
///
/// The formula gives 108.7 mm/s at 255, just under the manual's 110; the result is clamped to
/// [22, 110] mm/s so that a changed formula can never leave the documented range.
pub fn fingertip_speed(speed_byte: u8) -> f64 {
    let mm_per_s = 22.0 + f64::from(speed_byte) / 2.94;
    (mm_per_s / 1000.0).clamp(FINGERTIP_SPEED_MIN, FINGERTIP_SPEED_MAX)
}

/// Grip force for a force byte, N: the public driver constant `N = 15 + count/5.7`.
///
/// 59.7 N at 255; clamped to [15, 60] N. The manual calls the real scale non-linear; the linear
/// driver constant is what every open driver uses, so it is kept here.
pub fn grip_force(force_byte: u8) -> f64 {
    (15.0 + f64::from(force_byte) / 5.7).clamp(GRIP_FORCE_MIN, GRIP_FORCE_MAX)
}

/// Sanitise a motor position: NaN becomes 0 (open), everything else is clamped to [0, 255].
fn clamp_motor(g: f64) -> f64 {
    if g.is_nan() {
        0.0
    } else {
        g.clamp(0.0, MOTOR_MAX)
    }
}

/// The empty-closing reference curve of thesis eq. 4.4.4 as SPEC reads it, degrees.
///
/// `g` is the motor position (0 open, 255 closed; clamped, NaN taken as 0):
/// - `theta1 = (67/140) * min(g, 140)`
/// - `theta2 = 0` for `g <= 140`, then `0.9 * (g - 140)`, capped at 90 (reached at g = 240)
/// - `theta3 = -(67/140) * min(g, 110)`, then held at about -52.6
pub fn empty_close_reference_deg(g: f64) -> [f64; 3] {
    let g = clamp_motor(g);
    let theta1 = LINK1_DEG_PER_COUNT * g.min(MOTOR_LINK1_LIMIT);
    let theta2 = (LINK2_DEG_PER_COUNT * (g - MOTOR_LINK1_LIMIT).max(0.0)).min(THETA2_MAX_DEG);
    let theta3 = -LINK1_DEG_PER_COUNT * g.min(MOTOR_LINK3_STOP);
    [theta1, theta2, theta3]
}

/// [`empty_close_reference_deg`] in radians.
pub fn empty_close_reference(g: f64) -> [f64; 3] {
    empty_close_reference_deg(g).map(f64::to_radians)
}

/// Fingertip position in the finger's plane for joint angles in radians, metres.
///
/// The origin is joint 1; x points along the straight (open) finger, away from the palm, and y
/// towards the side the finger closes to. Used to turn fingertip speed into motor speed.
pub fn fingertip_in_finger_plane(angles: [f64; 3]) -> [f64; 2] {
    let mut heading = 0.0;
    let mut tip = [0.0, 0.0];
    for (angle, length) in angles.iter().zip(PHALANX_LENGTHS) {
        heading += angle;
        tip[0] += length * heading.cos();
        tip[1] += length * heading.sin();
    }
    tip
}

/// Length of the fingertip's path along the whole empty close (g from 0 to 255), metres.
///
/// The curve is piecewise linear in g, so a fine polyline (0.01 count) is exact to well below
/// a micrometre.
pub fn empty_close_tip_path() -> f64 {
    const SAMPLES: usize = 25_500;
    let mut length = 0.0;
    let mut previous = fingertip_in_finger_plane(empty_close_reference(0.0));
    for i in 1..=SAMPLES {
        let g = MOTOR_MAX * i as f64 / SAMPLES as f64;
        let tip = fingertip_in_finger_plane(empty_close_reference(g));
        length += (tip[0] - previous[0]).hypot(tip[1] - previous[1]);
        previous = tip;
    }
    length
}

/// Scissor angle in degrees for a scissor position byte (which may be fractional).
///
/// The scissor axis is mapped linearly from the wide mode's spread (byte 0, -16.5 degrees) to
/// the pinch mode's turn (byte 255, +11 degrees), so every mode angle has a position byte and
/// gPOS reads the same axis in every mode (basic mode sits at byte 153).
pub fn scissor_angle_deg(position: f64) -> f64 {
    let t = clamp_motor(position) / MOTOR_MAX;
    SCISSOR_WIDE_DEG + (SCISSOR_PINCH_DEG - SCISSOR_WIDE_DEG) * t
}

/// Scissor position byte (fractional) for a scissor angle in degrees; inverse of
/// [`scissor_angle_deg`], clamped to the axis.
pub fn scissor_position_for_deg(angle_deg: f64) -> f64 {
    let t = (angle_deg - SCISSOR_WIDE_DEG) / (SCISSOR_PINCH_DEG - SCISSOR_WIDE_DEG);
    clamp_motor(t * MOTOR_MAX)
}

/// Scissor angle a grip mode sets, degrees. In scissor mode this is the open end of the
/// scissor travel; the position request of finger A then moves it (see
/// [`scissor_mode_angle_deg`]).
pub fn mode_scissor_deg(mode: GripMode) -> f64 {
    match mode {
        GripMode::Basic => SCISSOR_BASIC_DEG,
        GripMode::Pinch => SCISSOR_PINCH_DEG,
        GripMode::Wide => SCISSOR_WIDE_DEG,
        GripMode::Scissor => -SCISSOR_MODE_TRAVEL_DEG,
    }
}

/// Scissor angle in scissor mode for a request byte: -11 degrees at 0 to +11 degrees at 255.
pub fn scissor_mode_angle_deg(request: u8) -> f64 {
    -SCISSOR_MODE_TRAVEL_DEG + 2.0 * SCISSOR_MODE_TRAVEL_DEG * f64::from(request) / MOTOR_MAX
}

/// Tunable parameters of the gripper model: what the public data leave open, with defaults
/// chosen as documented on each field. The fixed geometry is in the constants above.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperModel {
    /// Lever arm from each joint to where the phalanx presses on an object, metres; the joint
    /// torque limit is the grip force times this. Default: half of each phalanx length (a
    /// contact at the phalanx centre).
    pub lever_arms: [f64; 3],
    /// Shortest duration of the activation routine, seconds (gIMC = 1). The real gripper opens
    /// and calibrates its fingers for a few seconds; default 3 s.
    pub activation_time: f64,
    /// Time after power-on during which the device reports fault 0x09 (communication chip not
    /// ready) and ignores commands, seconds. Default 0 (already booted).
    pub boot_time: f64,
    /// Time for the scissor axis to cross its whole travel (byte 0 to 255) at full speed,
    /// seconds. Default 1 s; at the lowest speed it scales with the fingertip speed ratio.
    pub scissor_travel_time: f64,
    /// Largest scissor torque, at the largest force setting, N m. Default 2 N m.
    pub scissor_max_torque: f64,
    /// Motor current while a finger moves freely, amperes. Default 0.1 A.
    pub free_motion_current: f64,
    /// Motor current per newton of grip force while a finger presses on an object, amperes.
    /// Default 0.01 A/N (0.6 A at 60 N).
    pub current_per_newton: f64,
    /// How long the scissor may be blocked during a mode change before the minor fault 0x0A
    /// becomes the major fault 0x0E, seconds. Default 20 s (Robotiq manual).
    pub scissor_interference_limit: f64,
}

impl Default for GripperModel {
    fn default() -> Self {
        GripperModel {
            lever_arms: PHALANX_LENGTHS.map(|l| 0.5 * l),
            activation_time: 3.0,
            boot_time: 0.0,
            scissor_travel_time: 1.0,
            scissor_max_torque: 2.0,
            free_motion_current: 0.1,
            current_per_newton: 0.01,
            scissor_interference_limit: 20.0,
        }
    }
}

impl GripperModel {
    /// Motor speed for a speed byte, counts per second.
    ///
    /// The driver constant gives a fingertip speed; the motor turns at a constant rate chosen so
    /// that the fingertip's mean speed along the empty close equals it (about 2.1 s for a full
    /// close at speed 255, 10.6 s at speed 0).
    pub fn motor_rate(&self, speed_byte: u8) -> f64 {
        fingertip_speed(speed_byte) / self.tip_path_per_count()
    }

    /// Fingertip path length per motor count of the empty close, metres.
    pub fn tip_path_per_count(&self) -> f64 {
        // The geometry is fixed, so the path is measured once per process.
        static TIP_PATH: OnceLock<f64> = OnceLock::new();
        *TIP_PATH.get_or_init(empty_close_tip_path) / MOTOR_MAX
    }

    /// Time of a full empty close (motor 0 to 255) at a speed byte, seconds.
    pub fn full_close_time(&self, speed_byte: u8) -> f64 {
        MOTOR_MAX / self.motor_rate(speed_byte)
    }

    /// Largest torque of each finger joint for a force byte, N m: grip force times lever arm.
    pub fn joint_torques(&self, force_byte: u8) -> [f64; 3] {
        let force = grip_force(force_byte);
        self.lever_arms.map(|arm| force * arm)
    }

    /// Scissor speed for a speed byte, position counts per second.
    pub fn scissor_rate(&self, speed_byte: u8) -> f64 {
        let full = MOTOR_MAX / self.scissor_travel_time.max(1e-6);
        full * fingertip_speed(speed_byte) / fingertip_speed(u8::MAX)
    }

    /// Largest scissor torque for a force byte, N m (scaled like the grip force).
    pub fn scissor_torque(&self, force_byte: u8) -> f64 {
        self.scissor_max_torque * grip_force(force_byte) / GRIP_FORCE_MAX
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_mappings_cover_the_documented_ranges() {
        assert!((fingertip_speed(0) - 0.022).abs() < 1e-12);
        assert!((fingertip_speed(255) - (22.0 + 255.0 / 2.94) / 1000.0).abs() < 1e-12);
        assert!(fingertip_speed(255) <= FINGERTIP_SPEED_MAX);
        assert!((grip_force(0) - 15.0).abs() < 1e-12);
        assert!((grip_force(255) - (15.0 + 255.0 / 5.7)).abs() < 1e-12);
        assert!(grip_force(255) <= GRIP_FORCE_MAX);
        for b in 1..=255u8 {
            assert!(fingertip_speed(b) > fingertip_speed(b - 1));
            assert!(grip_force(b) > grip_force(b - 1));
        }
    }

    #[test]
    fn reference_curve_breakpoints() {
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        assert!(close(empty_close_reference_deg(0.0), [0.0, 0.0, 0.0]));
        assert!(close(
            empty_close_reference_deg(110.0),
            [67.0 * 110.0 / 140.0, 0.0, LINK3_STOP_DEG]
        ));
        assert!(close(
            empty_close_reference_deg(140.0),
            [67.0, 0.0, LINK3_STOP_DEG]
        ));
        assert!(close(
            empty_close_reference_deg(240.0),
            [67.0, 90.0, LINK3_STOP_DEG]
        ));
        assert!(close(
            empty_close_reference_deg(255.0),
            [67.0, 90.0, LINK3_STOP_DEG]
        ));
        assert!(close(empty_close_reference_deg(f64::NAN), [0.0, 0.0, 0.0]));
        assert!(close(
            empty_close_reference_deg(1e9),
            [67.0, 90.0, LINK3_STOP_DEG]
        ));
        assert!(LINK3_STOP_DEG > THETA3_MIN_DEG && (LINK3_STOP_DEG + 52.64).abs() < 0.01);
    }

    #[test]
    fn closing_time_follows_the_speed_byte() {
        let model = GripperModel::default();
        let fast = model.full_close_time(255);
        let slow = model.full_close_time(0);
        // The fingertip travels roughly a quarter of a metre over the empty close.
        let path = model.tip_path_per_count() * MOTOR_MAX;
        assert!((0.15..0.35).contains(&path), "tip path {path}");
        assert!((slow / fast - fingertip_speed(255) / fingertip_speed(0)).abs() < 1e-9);
        assert!((1.0..4.0).contains(&fast), "fast close {fast}");
    }

    #[test]
    fn scissor_map_hits_the_mode_angles() {
        assert!((scissor_position_for_deg(SCISSOR_BASIC_DEG) - 153.0).abs() < 1e-9);
        assert!((scissor_position_for_deg(SCISSOR_WIDE_DEG)).abs() < 1e-9);
        assert!((scissor_position_for_deg(SCISSOR_PINCH_DEG) - 255.0).abs() < 1e-9);
        for b in [0.0, 51.0, 153.0, 200.0, 255.0] {
            assert!((scissor_position_for_deg(scissor_angle_deg(b)) - b).abs() < 1e-9);
        }
        assert!((scissor_mode_angle_deg(0) + 11.0).abs() < 1e-12);
        assert!((scissor_mode_angle_deg(255) - 11.0).abs() < 1e-12);
    }
}
