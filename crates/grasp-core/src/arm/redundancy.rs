//! Redundancy resolution: which arm angles keep every joint inside its limits, and which one
//! to use (thesis eqs. 4.3.33 to 4.3.44).
//!
//! Each joint is a pivot (atan2) or hinge (acos) function of psi. Its value crosses a limit
//! only where a sinusoid in psi vanishes, which is solved in closed form (a line cutting the
//! unit circle, no trigonometry); pivots can also jump where their hinge neighbour passes
//! through zero (the shoulder or wrist singularity). This gives the same sets as the
//! stationary-point case analysis of the thesis with far fewer cases to get wrong. Three
//! analyses share these crossings, fastest first:
//!
//! - `arc_around`: when the previous psi is feasible, the nearest crossing ahead and behind it
//!   bound its arc - all that the psi policies need;
//! - `sweep`: all crossings sorted once, with a running count of joints outside their range
//!   (the slope at a crossing says whether a joint leaves or enters), gives the whole set;
//! - `intersect_joints`: per-joint segments classified by one evaluation each and intersected
//!   over joints (eq. 4.3.35) - robust near singularities and tangencies, where the others
//!   decline, and able to name the joint that empties the set.
//!
//! Angles on the circle are handled as pseudo-angle keys (see `CirclePoint`) and turned into
//! radians only for the ends of the arcs that are returned. Unit tests check the three against
//! each other; the integration tests check them against a brute-force scan.

use std::f64::consts::{PI, TAU};

use arrayvec::ArrayVec;
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::config_set::ConfigurationSet;
use super::error::{ensure_finite, KinematicsError};
use super::inverse::{wrap_angle, ArmAngle, PsiParametrisation, Sinusoid};
use super::model::{ArmModel, JointRange, Joints, JOINT_COUNT};
use super::trig;
use crate::float_text::compact;

/// Safety margins of the feasible-psi analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Every joint range is shrunk by this on both sides, radians.
    pub joint_limit: f64,
    /// Smallest |q2|, |q4| and |q6| accepted, radians. Joints 2 and 6 at zero are the shoulder
    /// and wrist singularities (joints 1 and 3, or 5 and 7, align and the pivot joints spin
    /// arbitrarily fast in psi); joint 4 at zero is the stretched-elbow singularity. Keeping
    /// the hinges this far from zero is the margin around the singular arm angles. The
    /// analysis applies at least [`Margins::MIN_SINGULARITY`].
    pub singularity: f64,
}

impl Margins {
    /// Default singularity margin: one degree.
    pub const DEFAULT_SINGULARITY: f64 = PI / 180.0;

    /// The smallest singularity margin the analysis applies, whatever `singularity` says
    /// (0 included). A margin of zero would keep the singular arm angles themselves in the
    /// feasible set, where the IK refuses to answer (|sin q2| or |sin q6| below its
    /// singularity tolerance of 1e-8), and `cos` of anything below about 1.5e-8 rad rounds to
    /// 1, so the hinge bounds could not express it anyway. Found by the `fuzz_ik` target.
    pub const MIN_SINGULARITY: f64 = 1e-6;

    /// The singularity margin in effect: `singularity`, at least [`Margins::MIN_SINGULARITY`].
    pub fn effective_singularity(&self) -> f64 {
        self.singularity.max(Self::MIN_SINGULARITY)
    }

    fn validate(&self) -> Result<(), KinematicsError> {
        for (field, value, max) in [
            ("margins.joint_limit", self.joint_limit, 0.5),
            ("margins.singularity", self.singularity, 0.5),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(KinematicsError::InvalidInput {
                    field: field.into(),
                    value: compact(value),
                    expected: format!("an angle in [0, {max}] rad"),
                });
            }
        }
        Ok(())
    }
}

impl Default for Margins {
    fn default() -> Self {
        Margins {
            joint_limit: 0.0,
            singularity: Self::DEFAULT_SINGULARITY,
        }
    }
}

/// An arc of arm angles `[lower, upper]`, with `lower` in [-pi, pi) and
/// `lower < upper <= lower + 2 pi`; an arc across +-pi has `upper > pi`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PsiInterval {
    /// Start of the arc.
    pub lower: f64,
    /// End of the arc (may exceed pi when the arc wraps).
    pub upper: f64,
}

impl PsiInterval {
    /// Length of the arc, radians.
    pub fn width(&self) -> f64 {
        self.upper - self.lower
    }

    /// Centre of the arc, wrapped into [-pi, pi) (thesis eq. 4.3.44 with the sum).
    pub fn midpoint(&self) -> f64 {
        wrap_angle(0.5 * (self.lower + self.upper))
    }

    /// Whether the arc contains `psi` (any real angle).
    pub fn contains(&self, psi: f64) -> bool {
        let offset = (psi - self.lower).rem_euclid(TAU);
        offset <= self.width()
    }

    /// Angular distance from `psi` to the arc (0 inside).
    pub fn distance(&self, psi: f64) -> f64 {
        if self.contains(psi) {
            return 0.0;
        }
        let to_lower = wrap_angle(self.lower - psi).abs();
        let to_upper = wrap_angle(self.upper - psi).abs();
        to_lower.min(to_upper)
    }

    /// The point of the arc nearest to `psi`, at least `inset` inside its ends (for arcs wider
    /// than twice the inset).
    pub fn nearest(&self, psi: f64, inset: f64) -> f64 {
        let inset = inset.min(0.25 * self.width());
        let lo = self.lower + inset;
        let hi = self.upper - inset;
        let offset = (psi - lo).rem_euclid(TAU);
        if offset <= hi - lo {
            return wrap_angle(psi);
        }
        let to_lo = wrap_angle(lo - psi).abs();
        let to_hi = wrap_angle(hi - psi).abs();
        if to_lo <= to_hi {
            wrap_angle(lo)
        } else {
            wrap_angle(hi)
        }
    }
}

/// The feasible arm angles for one pose and configuration set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasiblePsi {
    /// Disjoint arcs, sorted by `lower`.
    pub intervals: Vec<PsiInterval>,
    /// When empty: which constraint ruled the pose out.
    pub infeasible_reason: Option<String>,
}

impl FeasiblePsi {
    /// Whether no arm angle is feasible.
    pub fn is_empty(&self) -> bool {
        self.intervals.is_empty()
    }

    /// Whether every arm angle is feasible.
    pub fn is_full_circle(&self) -> bool {
        self.intervals.len() == 1 && self.intervals[0].width() >= TAU
    }

    /// Whether `psi` is feasible.
    pub fn contains(&self, psi: f64) -> bool {
        self.intervals.iter().any(|i| i.contains(psi))
    }

    /// The arc containing `psi`, or else the nearest one.
    pub fn interval_for(&self, psi: f64) -> Option<&PsiInterval> {
        self.intervals
            .iter()
            .min_by(|a, b| a.distance(psi).total_cmp(&b.distance(psi)))
    }

    /// Total feasible angle, radians.
    pub fn total_width(&self) -> f64 {
        self.intervals.iter().map(PsiInterval::width).sum()
    }
}

/// A point on the arm-angle circle, kept as its sine and cosine plus a pseudo-angle `key`: a
/// cheap monotone stand-in for the angle, in [-2, 2] for [-pi, pi]. The whole analysis sorts
/// and compares keys, so it needs no trigonometry; angles are computed once, for the ends of
/// the resulting arcs.
#[derive(Debug, Clone, Copy)]
struct CirclePoint {
    key: f64,
    sin: f64,
    cos: f64,
}

impl CirclePoint {
    /// psi = -pi, the start of the unwrapped circle.
    const START: CirclePoint = CirclePoint {
        key: -2.0,
        sin: 0.0,
        cos: -1.0,
    };
    /// psi = +pi, the end of the unwrapped circle.
    const END: CirclePoint = CirclePoint {
        key: 2.0,
        sin: 0.0,
        cos: -1.0,
    };

    #[inline]
    fn from_unit(sin: f64, cos: f64) -> Self {
        let t = cos / (sin.abs() + cos.abs());
        let key = if sin >= 0.0 { 1.0 - t } else { t - 1.0 };
        CirclePoint { key, sin, cos }
    }

    /// The point with pseudo-angle `key` (any point strictly inside a segment will do for
    /// classifying it, so the midpoint of the keys is used).
    #[inline]
    fn from_key(key: f64) -> Self {
        let (sin, cos) = if key >= 0.0 {
            let t = 1.0 - key;
            (1.0 - t.abs(), t)
        } else {
            let t = key + 1.0;
            (t.abs() - 1.0, t)
        };
        let inverse_norm = 1.0 / (sin * sin + cos * cos).sqrt();
        CirclePoint {
            key,
            sin: sin * inverse_norm,
            cos: cos * inverse_norm,
        }
    }

    #[inline]
    fn angle(&self) -> f64 {
        if self.key <= -2.0 {
            -PI
        } else if self.key >= 2.0 {
            PI
        } else {
            trig::atan2(self.sin, self.cos)
        }
    }
}

/// Split points of one joint (pseudo-angle keys): at most two per limit level and two
/// singular points.
type Cuts = ArrayVec<f64, 8>;
/// Sorted, disjoint, non-touching arcs of the unwrapped circle [-pi, pi], as key pairs.
type Segments<const N: usize> = ArrayVec<(f64, f64), N>;
/// Capacity of the running intersection and of the sweep's arcs: the six joints contribute at
/// most 32 split points, so at most 17 disjoint arcs can survive. A little slack, but not much:
/// these lists live on the stack of every solve that needs the full analysis, which is why the
/// analyses write their arcs into the caller's list instead of returning one by value.
const MAX_ARCS: usize = 20;

/// Points where `f(psi) = level`: the unit circle cut by the line `a s + b c + (c - level) = 0`.
#[inline]
fn push_roots(f: &Sinusoid, level: f64, out: &mut Cuts) {
    if let Some((roots, _)) = f.unit_roots(level) {
        for (s, c) in roots {
            out.push(CirclePoint::from_unit(s, c).key);
        }
    }
}

/// Splits the circle at `cuts` and keeps the pieces whose inner point satisfies `feasible`.
fn classify(cuts: &mut Cuts, feasible: impl Fn(f64, f64) -> bool) -> Segments<9> {
    cuts.sort_unstable_by(f64::total_cmp);
    let mut segments = Segments::<9>::new();
    let mut start = CirclePoint::START.key;
    for end in cuts
        .iter()
        .copied()
        .chain(std::iter::once(CirclePoint::END.key))
    {
        if end > start {
            let inner = CirclePoint::from_key(0.5 * (start + end));
            if feasible(inner.sin, inner.cos) {
                match segments.last_mut() {
                    Some(last) if last.1 == start => last.1 = end,
                    _ => segments.push((start, end)),
                }
            }
            start = end;
        }
    }
    segments
}

/// Intersection of two segment lists, written into `out`.
fn intersect_into<const N: usize>(
    a: &Segments<MAX_ARCS>,
    b: &Segments<N>,
    out: &mut Segments<MAX_ARCS>,
) {
    out.clear();
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        if hi > lo {
            out.push((lo, hi));
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
}

/// Allowed range of |q| for a hinge joint of the given sign.
fn hinge_magnitude_range(lower: f64, upper: f64, sign: f64, singularity: f64) -> (f64, f64) {
    let (min, max) = if sign > 0.0 {
        (lower.max(0.0), upper)
    } else {
        ((-upper).max(0.0), -lower)
    };
    (min.max(singularity), max.min(PI))
}

/// `(cos |q|max, cos |q|min)` of a hinge joint: the bounds on cos q that keep `sign * q`
/// inside the limits shrunk by the margin whose (sin, cos) is `margin_trig`, and |q| at
/// least the singularity margin. Derived from the precomputed limit trigonometry: cos is
/// even and decreasing on [0, pi], so the bounds of clipped ranges are minima and maxima.
fn hinge_cosine_bounds(
    range: JointRange,
    [(sl, cl), (su, cu)]: [(f64, f64); 2],
    sign: f64,
    m: f64,
    (sm, cm): (f64, f64),
    cos_singularity: f64,
) -> (f64, f64) {
    // cos(lower + m) and cos(upper - m).
    let cos_lower = cl * cm - sl * sm;
    let cos_upper = cu * cm + su * sm;
    // |q| runs over [max(start, 0, singularity), end] with start/end from the signed range.
    let (start, cos_start, cos_end) = if sign > 0.0 {
        (range.lower + m, cos_lower, cos_upper)
    } else {
        (-(range.upper - m), cos_upper, cos_lower)
    };
    let cos_min_magnitude = if start > 0.0 { cos_start } else { 1.0 };
    (cos_end, cos_min_magnitude.min(cos_singularity))
}

/// `x1 y2 - y1 x2` for unit vectors given as (cos, sin).
#[inline]
fn cross(a: (f64, f64), b: (f64, f64)) -> f64 {
    a.0 * b.1 - a.1 * b.0
}

/// A pivot joint's range as two unit vectors (cos, sin) and the width of the arc between them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PivotRange {
    lower: (f64, f64),
    upper: (f64, f64),
    width: f64,
}

impl PivotRange {
    /// `range`, whose limits' (sin, cos) are `limit_trig`, shrunk by `margin`, whose
    /// (sin, cos) is `margin_trig`.
    fn new(
        range: JointRange,
        [(sl, cl), (su, cu)]: [(f64, f64); 2],
        margin: f64,
        (sm, cm): (f64, f64),
    ) -> Self {
        PivotRange {
            lower: (cl * cm - sl * sm, sl * cm + cl * sm),
            upper: (cu * cm + su * sm, su * cm - cu * sm),
            width: range.upper - range.lower - 2.0 * margin,
        }
    }

    /// Whether the direction (cos, sin) = `v` lies on the arc from `lower` to `upper`.
    #[inline]
    fn contains(&self, v: (f64, f64)) -> bool {
        if self.width >= TAU {
            true
        } else if self.width <= PI {
            (cross(self.lower, v) >= 0.0) & (cross(v, self.upper) >= 0.0)
        } else {
            // A wide range: test against the excluded arc, which is narrower than pi.
            !((cross(self.upper, v) > 0.0) & (cross(v, self.lower) > 0.0))
        }
    }
}

/// How close to +-1 the hinge cosine must come for its pivot neighbours to be split at the
/// singular arm angles.
const SINGULAR_SPLIT_BAND: f64 = 1e-6;

/// What one psi-dependent joint demands of the arm angle.
#[derive(Clone, Copy)]
enum Demand<T> {
    /// No arm angle works (the range is empty).
    Never,
    /// Every arm angle works.
    Always,
    /// The arm angles that satisfy `T`.
    Where(T),
}

/// A pivot joint's demand: `atan2(numerator, denominator)` inside `range`; `hinge` is the
/// neighbouring hinge's cosine, whose +-1 crossings are the pivot's singular arm angles.
#[derive(Clone, Copy)]
struct PivotDemand {
    numerator: Sinusoid,
    denominator: Sinusoid,
    range: PivotRange,
    hinge: Sinusoid,
    near_singular: bool,
}

/// A hinge joint's demand: `cos_min <= cosine(psi) <= cos_max`.
#[derive(Clone, Copy)]
struct HingeDemand {
    cosine: Sinusoid,
    cos_min: f64,
    cos_max: f64,
}

/// What the six psi-dependent joints demand, kept by kind: the analyses' loops then branch on
/// a three-way `Demand` per joint, not on a four-way enum, which compiles to a jump table (an
/// indirect branch per joint and visit).
#[derive(Clone, Copy)]
struct JointDemands {
    /// Joints 1, 3, 5 and 7 (indices 0, 2, 4, 6).
    pivots: [Demand<PivotDemand>; 4],
    /// Joints 2 and 6 (indices 1 and 5).
    hinges: [Demand<HingeDemand>; 2],
}

impl PivotDemand {
    #[inline]
    fn holds(&self, s: f64, c: f64) -> bool {
        self.range
            .contains((self.denominator.at(s, c), self.numerator.at(s, c)))
    }

    /// The joint's feasible segments on its own, each classified by [`PivotDemand::holds`].
    fn segments(&self) -> Segments<9> {
        let (n, d) = (&self.numerator, &self.denominator);
        let mut cuts = Cuts::new();
        for (cos_l, sin_l) in [self.range.lower, self.range.upper] {
            // atan2(n, d) = level (or level + pi) where n cos(level) - d sin(level) = 0.
            let crossing = Sinusoid {
                a: n.a * cos_l - d.a * sin_l,
                b: n.b * cos_l - d.b * sin_l,
                c: n.c * cos_l - d.c * sin_l,
            };
            push_roots(&crossing, 0.0, &mut cuts);
        }
        // The pivot can jump where its hinge neighbour passes 0 or pi (|cos| = 1): split there
        // too. Where the hinge stays clear of +-1 for every psi the pivot is continuous and the
        // limit crossings alone decide.
        let hinge = &self.hinge;
        let amplitude = hinge.amplitude();
        if amplitude > 1e-300 && amplitude + hinge.c.abs() >= 1.0 - SINGULAR_SPLIT_BAND {
            let (s, c) = (hinge.a / amplitude, hinge.b / amplitude);
            cuts.push(CirclePoint::from_unit(s, c).key);
            cuts.push(CirclePoint::from_unit(-s, -c).key);
        }
        classify(&mut cuts, |s, c| self.holds(s, c))
    }
}

impl HingeDemand {
    #[inline]
    fn holds(&self, s: f64, c: f64) -> bool {
        let value = self.cosine.at(s, c);
        (value >= self.cos_min) & (value <= self.cos_max)
    }

    /// The joint's feasible segments on its own, each classified by [`HingeDemand::holds`].
    fn segments(&self) -> Segments<9> {
        let mut cuts = Cuts::new();
        push_roots(&self.cosine, self.cos_max, &mut cuts);
        push_roots(&self.cosine, self.cos_min, &mut cuts);
        classify(&mut cuts, |s, c| self.holds(s, c))
    }
}

impl<T> Demand<T> {
    #[inline]
    fn holds(&self, holds: impl Fn(&T) -> bool) -> bool {
        match self {
            Demand::Never => false,
            Demand::Always => true,
            Demand::Where(demand) => holds(demand),
        }
    }

    /// The joint's feasible segments (`of` computes them), `None` when every psi works.
    fn segments(&self, of: impl Fn(&T) -> Segments<9>) -> Option<Segments<9>> {
        match self {
            Demand::Never => Some(Segments::new()),
            Demand::Always => None,
            Demand::Where(demand) => Some(of(demand)),
        }
    }
}

impl JointDemands {
    /// Whether every joint's demand holds at the arm angle with sine `s` and cosine `c`.
    #[inline]
    fn all_hold(&self, s: f64, c: f64) -> bool {
        self.pivots.iter().all(|d| d.holds(|p| p.holds(s, c)))
            && self.hinges.iter().all(|d| d.holds(|h| h.holds(s, c)))
    }

    /// How many joints' demands fail at the arm angle with sine `s` and cosine `c`.
    fn count_failing(&self, s: f64, c: f64) -> usize {
        let pivots = self.pivots.iter().filter(|d| !d.holds(|p| p.holds(s, c)));
        let hinges = self.hinges.iter().filter(|d| !d.holds(|h| h.holds(s, c)));
        pivots.count() + hinges.count()
    }

    /// Feasible segments of joint index `joint` on its own, `None` when every psi works (and
    /// for joint index 3, q4, which does not depend on psi).
    fn joint_segments(&self, joint: usize) -> Option<Segments<9>> {
        match joint {
            0 => self.pivots[0].segments(PivotDemand::segments),
            1 => self.hinges[0].segments(HingeDemand::segments),
            2 => self.pivots[1].segments(PivotDemand::segments),
            4 => self.pivots[2].segments(PivotDemand::segments),
            5 => self.hinges[1].segments(HingeDemand::segments),
            6 => self.pivots[3].segments(PivotDemand::segments),
            _ => None,
        }
    }
}

/// One boundary crossing met when psi increases: `delta` is +1 where a joint leaves its
/// range and -1 where it enters it.
type Events = ArrayVec<(f64, i8), 32>;

/// Roots of `f = level` as events, or `None` when a root is too degenerate to classify by
/// its slope (a tangency, or a root at +-pi). `entering_when_rising` tells whether `f`
/// increasing through the level brings the joint into its range; `keep` filters roots.
fn push_crossings(
    f: &Sinusoid,
    level: f64,
    entering_when_rising: bool,
    keep: impl Fn(f64, f64) -> bool,
    visit: &mut impl FnMut(CirclePoint, i8),
) -> Option<()> {
    let Some((roots, band)) = f.unit_roots(level) else {
        return Some(());
    };
    if band < TANGENCY_BAND {
        return None;
    }
    for (s, c) in roots {
        if !keep(s, c) {
            continue;
        }
        let point = CirclePoint::from_unit(s, c);
        if point.key.abs() > 2.0 - 1e-12 {
            return None;
        }
        let rising = f.a * c - f.b * s > 0.0;
        let delta = if rising == entering_when_rising {
            -1
        } else {
            1
        };
        visit(point, delta);
    }
    Some(())
}

/// Below this share of `a^2 + b^2`, `a^2 + b^2 - c^2` marks a near-tangency whose two roots
/// the sweep cannot order reliably; the segment analysis handles those.
const TANGENCY_BAND: f64 = 1e-12;

/// Calls `visit(point, delta)` for every boundary crossing of every joint. Returns
/// `Some(false)` when a joint can never be satisfied, `None` where the crossings cannot be
/// trusted (a pivot near its singularity, a tangency, a root at +-pi).
fn for_each_crossing(
    demands: &JointDemands,
    visit: &mut impl FnMut(CirclePoint, i8),
) -> Option<bool> {
    for demand in &demands.pivots {
        match demand {
            Demand::Never => return Some(false),
            Demand::Always => {}
            Demand::Where(PivotDemand {
                numerator: n,
                denominator: d,
                range,
                near_singular,
                ..
            }) => {
                if *near_singular {
                    return None;
                }
                for ((cos_l, sin_l), lower) in [(range.lower, true), (range.upper, false)] {
                    // n cos l - d sin l = rho sin(q - l): rising means q increases through l.
                    let crossing = Sinusoid {
                        a: n.a * cos_l - d.a * sin_l,
                        b: n.b * cos_l - d.b * sin_l,
                        c: n.c * cos_l - d.c * sin_l,
                    };
                    // Only roots where (d, n) points along the limit, not against it.
                    let along_limit =
                        |s: f64, c: f64| n.at(s, c) * sin_l + d.at(s, c) * cos_l > 0.0;
                    push_crossings(&crossing, 0.0, lower, along_limit, visit)?;
                }
            }
        }
    }
    for demand in &demands.hinges {
        match demand {
            Demand::Never => return Some(false),
            Demand::Always => {}
            Demand::Where(HingeDemand {
                cosine,
                cos_min,
                cos_max,
            }) => {
                push_crossings(cosine, *cos_min, true, |_, _| true, visit)?;
                push_crossings(cosine, *cos_max, false, |_, _| true, visit)?;
            }
        }
    }
    Some(true)
}

/// The feasible arc around a feasible arm angle, found without building the whole set:
/// walking forward from a feasible psi the first crossing met must be a joint leaving its
/// range, walking backward the first must be one entering it. Returns the arc as its
/// `(lower, upper)` ends (upper below lower when the arc crosses +-pi), `Some(None)` for the
/// whole circle, and `None` when `psi` is infeasible or the case is degenerate - the caller
/// then runs the full analysis.
fn arc_around(
    demands: &JointDemands,
    previous: &ArmAngle,
) -> Option<Option<(CirclePoint, CirclePoint)>> {
    let (sin, cos) = (previous.sin, previous.cos);
    if !demands.all_hold(sin, cos) {
        return None;
    }
    let key = CirclePoint::from_unit(sin, cos).key;
    // Nearest crossing ahead and behind, of any kind, with its direction.
    let none = (f64::INFINITY, 0i8, CirclePoint::START);
    let (mut ahead, mut behind) = (none, none);
    let complete = for_each_crossing(demands, &mut |point, delta| {
        // Keys lie in [-2, 2], so one conditional turn replaces `rem_euclid(4.0)` (an fmod).
        let wrap = |d: f64| if d < 0.0 { d + 4.0 } else { d };
        let forward = wrap(point.key - key);
        let backward = wrap(key - point.key);
        if forward < ahead.0 {
            ahead = (forward, delta, point);
        }
        if backward < behind.0 {
            behind = (backward, delta, point);
        }
    })?;
    // From a feasible psi the first crossing ahead must take a joint out of its range and the
    // first behind must bring one in; anything else (or a crossing at psi itself) means the
    // bookkeeping cannot be trusted here.
    let trusted = ahead.0.is_infinite()
        || (ahead.1 > 0 && behind.1 < 0 && ahead.0 > 1e-12 && behind.0 > 1e-12);
    if !complete || !trusted {
        return None;
    }
    if ahead.0.is_infinite() {
        Some(None)
    } else {
        Some(Some((behind.2, ahead.2)))
    }
}

/// The middle of the arc that runs counter-clockwise from `lower` to `upper`, as a unit
/// vector: the normalised sum of the ends (negated for arcs wider than pi), or, where the ends
/// are nearly opposite and their sum is ill-conditioned, the chord turned a quarter clockwise.
/// Since |sum|^2 + |chord|^2 = 4, the one used has a norm of at least sqrt 2.
fn arc_middle(lower: &CirclePoint, upper: &CirclePoint) -> ArmAngle {
    let mut span = upper.key - lower.key;
    if span <= 0.0 {
        span += 4.0;
    }
    // A key span of 2 is half a turn (the pseudo-angle of the opposite point differs by 2).
    let (sum_s, sum_c) = (lower.sin + upper.sin, lower.cos + upper.cos);
    let (chord_s, chord_c) = (upper.sin - lower.sin, upper.cos - lower.cos);
    let (s, c) = if sum_s * sum_s + sum_c * sum_c >= chord_s * chord_s + chord_c * chord_c {
        let sign = if span > 2.0 { -1.0 } else { 1.0 };
        (sign * sum_s, sign * sum_c)
    } else {
        // (c, s) turned by -90 degrees is (s, -c): as (sin, cos) that is (-chord_c, chord_s).
        (-chord_c, chord_s)
    };
    let inverse_norm = 1.0 / (s * s + c * c).sqrt();
    let (s, c) = (s * inverse_norm, c * inverse_norm);
    ArmAngle {
        // atan2 gives (-pi, pi]; arm angles live in [-pi, pi).
        psi: wrap_angle(trig::atan2(s, c)),
        sin: s,
        cos: c,
    }
}

/// The fast analysis: every joint's boundary crossings become events on one sorted sweep
/// over psi, with a running count of joints outside their range. The arcs are written into
/// `arcs` (filled in place: returned by value, these lists were copied three times on the way
/// to the psi choice). Returns `None` where it cannot be trusted (a pivot near its
/// singularity, a tangency, an inconsistent count), and `arcs` must then be ignored.
fn sweep(demands: &JointDemands, arcs: &mut Segments<MAX_ARCS>) -> Option<()> {
    arcs.clear();
    let mut events = Events::new();
    if !for_each_crossing(demands, &mut |point, delta| events.push((point.key, delta)))? {
        return Some(());
    }
    events.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let start = CirclePoint::START;
    let initial = demands.count_failing(start.sin, start.cos) as i32;
    let mut violated = initial;
    let mut arc_start = start.key;
    for &(key, delta) in &events {
        let before = violated;
        violated += i32::from(delta);
        if violated < 0 {
            return None;
        }
        if (before == 0) & (violated > 0) & (key > arc_start) {
            arcs.push((arc_start, key));
        } else if (before > 0) & (violated == 0) {
            arc_start = key;
        }
    }
    if violated != initial {
        return None;
    }
    if violated == 0 && CirclePoint::END.key > arc_start {
        arcs.push((arc_start, CirclePoint::END.key));
    }
    Some(())
}

/// Both analyses on the same demands: the sweep, and the segment analysis where the
/// sweep cannot be trusted or finds nothing (it then also names the joint at fault). The
/// segments are written into `out`.
fn segments_of(demands: &JointDemands, out: &mut Segments<MAX_ARCS>) -> Result<(), String> {
    if sweep(demands, out).is_some() && !out.is_empty() {
        return Ok(());
    }
    intersect_joints(demands, out)
}

/// The arm angle `policy` picks when `previous` is itself feasible, found from the arc
/// around it alone; `None` sends the caller to the full analysis.
fn psi_near(demands: &JointDemands, previous: &ArmAngle, policy: PsiPolicy) -> Option<ArmAngle> {
    let Some((lower, upper)) = arc_around(demands, previous)? else {
        return Some(*previous);
    };
    Some(psi_on_arc(&lower, &upper, previous, policy))
}

/// The arm angle `policy` picks on the arc running counter-clockwise from `lower` to `upper`,
/// coming from `previous`.
fn psi_on_arc(
    lower: &CirclePoint,
    upper: &CirclePoint,
    previous: &ArmAngle,
    policy: PsiPolicy,
) -> ArmAngle {
    if policy == PsiPolicy::Midpoint {
        return arc_middle(lower, upper);
    }
    let lower = lower.angle();
    let mut upper = upper.angle();
    if upper <= lower {
        upper += TAU;
    }
    let arc = PsiInterval {
        lower: wrap_angle(lower),
        upper: wrap_angle(lower) + (upper - lower),
    };
    let psi = arc.nearest(previous.psi, ARC_END_INSET);
    if psi == previous.psi {
        *previous
    } else {
        ArmAngle::new(psi)
    }
}

/// The robust analysis: per-joint segments, classified one evaluation each, intersected.
/// Gives the joint that empties the set when it does. The segments are written into
/// `feasible`.
fn intersect_joints(
    demands: &JointDemands,
    feasible: &mut Segments<MAX_ARCS>,
) -> Result<(), String> {
    let mut scratch = Segments::<MAX_ARCS>::new();
    feasible.clear();
    feasible.push((CirclePoint::START.key, CirclePoint::END.key));
    for joint in [0, 1, 2, 4, 5, 6] {
        let Some(segments) = demands.joint_segments(joint) else {
            continue;
        };
        intersect_into(feasible, &segments, &mut scratch);
        std::mem::swap(feasible, &mut scratch);
        if feasible.is_empty() {
            return Err(if segments.is_empty() {
                format!("joint {} is outside its limits for every psi", joint + 1)
            } else {
                format!(
                    "joint {} limits leave no psi that the joints before it allow",
                    joint + 1
                )
            });
        }
    }
    Ok(())
}

/// Turns segments of [-pi, pi] into arcs, joining the pieces that meet at +-pi.
fn into_arcs(segments: &Segments<MAX_ARCS>) -> Vec<PsiInterval> {
    let mut arcs: Vec<PsiInterval> = segments
        .iter()
        .map(|&(lo, hi)| PsiInterval {
            lower: CirclePoint::from_key(lo).angle(),
            upper: CirclePoint::from_key(hi).angle(),
        })
        .collect();
    if arcs.len() >= 2 && arcs[0].lower <= -PI && arcs[arcs.len() - 1].upper >= PI {
        let first = arcs.remove(0);
        if let Some(last) = arcs.last_mut() {
            last.upper = first.upper + TAU;
        }
    }
    arcs
}

impl PsiParametrisation {
    /// Feasible arm angles of this pose and configuration set for `arm`'s limits.
    pub fn feasible_psi(&self, arm: &ArmModel, margins: &Margins) -> FeasiblePsi {
        match self.feasible_segments(arm, margins) {
            Ok(segments) => FeasiblePsi {
                intervals: into_arcs(&segments),
                infeasible_reason: None,
            },
            Err(reason) => FeasiblePsi {
                intervals: Vec::new(),
                infeasible_reason: Some(reason),
            },
        }
    }

    /// The feasible set as pseudo-angle segments, or why it is empty.
    fn feasible_segments(
        &self,
        arm: &ArmModel,
        margins: &Margins,
    ) -> Result<Segments<MAX_ARCS>, String> {
        self.check_elbow(arm, margins)?;
        let mut segments = Segments::new();
        segments_of(&self.joint_demands(arm, margins), &mut segments)?;
        Ok(segments)
    }

    /// Joint 4 does not depend on psi: it alone can rule a pose out.
    fn check_elbow(&self, arm: &ArmModel, margins: &Margins) -> Result<(), String> {
        let q4 = self.elbow();
        let l4 = arm.joint_limits()[3];
        if q4.abs() < margins.effective_singularity() {
            return Err(format!(
                "elbow singularity: |q4| = {:.6} rad is below the margin {:.6} rad",
                q4.abs(),
                margins.effective_singularity()
            ));
        }
        if !l4.contains(q4, margins.joint_limit) {
            return Err(format!(
                "joint 4 = {q4:.6} rad is outside [{:.6}, {:.6}] rad for every psi",
                l4.lower + margins.joint_limit,
                l4.upper - margins.joint_limit
            ));
        }
        Ok(())
    }

    /// The arm angle `policy` picks coming from `previous`, or `None` when no arm angle is
    /// feasible. When `previous` is feasible only the arc around it is computed.
    fn choose_psi(
        &self,
        arm: &ArmModel,
        margins: &Margins,
        previous: &ArmAngle,
        policy: PsiPolicy,
    ) -> Option<ArmAngle> {
        self.check_elbow(arm, margins).ok()?;
        let demands = self.joint_demands(arm, margins);
        if let Some(chosen) = psi_near(&demands, previous, policy) {
            return Some(chosen);
        }
        let mut segments = Segments::new();
        segments_of(&demands, &mut segments).ok()?;
        choose_psi_from_segments(&segments, previous, policy)
    }

    /// What each psi-dependent joint demands, in the form both analyses read.
    fn joint_demands(&self, arm: &ArmModel, margins: &Margins) -> JointDemands {
        let [h2, h6] = self.hinge_functions();
        let computed;
        let bounds = if *margins == Margins::default() {
            arm.default_demand_bounds()
        } else {
            computed = DemandBounds::new(arm.joint_limits(), arm.limit_trigs(), margins);
            &computed
        };
        // Written out joint by joint: through `array::map` the builder becomes an out-of-line
        // call per joint that returns its large value through memory.
        let context = DemandContext {
            bounds,
            shoulder: HingeCosine::new(h2.0),
            wrist: HingeCosine::new(h6.0),
        };
        let [p1, p3, p5, p7] = self.pivot_functions();
        JointDemands {
            pivots: [
                context.pivot(0, p1),
                context.pivot(1, p3),
                context.pivot(2, p5),
                context.pivot(3, p7),
            ],
            hinges: [context.hinge(0, h2), context.hinge(1, h6)],
        }
    }

    /// Whether `q` (the joints at some psi) satisfies the limits and margins the analysis uses.
    pub fn joints_feasible(arm: &ArmModel, q: &Joints, margins: &Margins) -> bool {
        let inside = q
            .iter()
            .zip(arm.joint_limits())
            .all(|(v, r)| r.contains(*v, margins.joint_limit));
        inside
            && [q[1], q[3], q[5]]
                .iter()
                .all(|v| v.abs() >= margins.effective_singularity())
    }
}

/// The joint ranges as the analyses read them. They depend on the limits and the margins
/// alone, not on the pose, so the arm keeps them for the default margins
/// ([`ArmModel::default_demand_bounds`]) and other margins compute them per solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DemandBounds {
    /// Joints 1, 3, 5 and 7: the range shrunk by the margin, `None` when nothing is left.
    pivots: [Option<PivotRange>; 4],
    /// Joints 2 and 6, for the negative and the positive configuration-set sign: the bounds
    /// `(cos_min, cos_max)` on cos q, `None` when nothing is left.
    hinges: [[Option<(f64, f64)>; 2]; 2],
}

impl DemandBounds {
    /// The bounds of joints with the ranges `limits`, whose limits' (sin, cos) are
    /// `limit_trig`, under `margins`.
    pub(crate) fn new(
        limits: &[JointRange; JOINT_COUNT],
        limit_trig: &[[(f64, f64); 2]; JOINT_COUNT],
        margins: &Margins,
    ) -> Self {
        let margin = margins.joint_limit;
        let margin_trig = trig::sin_cos(margin);
        let singularity = margins.effective_singularity();
        let cos_singularity = singularity.cos();
        let pivot = |joint: usize| {
            let range = PivotRange::new(limits[joint], limit_trig[joint], margin, margin_trig);
            (range.width > 0.0).then_some(range)
        };
        let hinge = |joint: usize, sign: f64| {
            let range = limits[joint];
            let (min, max) = hinge_magnitude_range(
                range.lower + margin,
                range.upper - margin,
                sign,
                singularity,
            );
            (min <= max).then(|| {
                hinge_cosine_bounds(
                    range,
                    limit_trig[joint],
                    sign,
                    margin,
                    margin_trig,
                    cos_singularity,
                )
            })
        };
        DemandBounds {
            pivots: [pivot(0), pivot(2), pivot(4), pivot(6)],
            hinges: [
                [hinge(1, -1.0), hinge(1, 1.0)],
                [hinge(5, -1.0), hinge(5, 1.0)],
            ],
        }
    }
}

/// What every joint's constraint is built from, shared by the six of one parametrisation.
struct DemandContext<'a> {
    bounds: &'a DemandBounds,
    /// cos q2, for joint 2 and its pivot neighbours 1 and 3.
    shoulder: HingeCosine,
    /// cos q6, for joint 6 and its pivot neighbours 5 and 7.
    wrist: HingeCosine,
}

/// A hinge's cosine as a function of psi, with what its constraint and its pivot neighbours'
/// read from it.
#[derive(Clone, Copy)]
struct HingeCosine {
    cosine: Sinusoid,
    amplitude: f64,
    /// Whether the cosine reaches +-1 for some psi, where the neighbouring pivots jump.
    near_singular: bool,
}

impl HingeCosine {
    fn new(cosine: Sinusoid) -> Self {
        let amplitude = cosine.amplitude();
        HingeCosine {
            cosine,
            amplitude,
            near_singular: amplitude + cosine.c.abs() >= 1.0 - SINGULAR_SPLIT_BAND,
        }
    }
}

impl DemandContext<'_> {
    /// Hinge `hinge`'s cosine: 0 the shoulder (joint 2), 1 the wrist (joint 6).
    #[inline]
    fn hinge_cosine(&self, hinge: usize) -> &HingeCosine {
        if hinge == 0 {
            &self.shoulder
        } else {
            &self.wrist
        }
    }

    /// The hinge next to pivot `pivot`: the shoulder's for pivots 0 and 1 (joints 1 and 3),
    /// the wrist's for pivots 2 and 3 (joints 5 and 7).
    #[inline]
    fn hinge_of_pivot(&self, pivot: usize) -> &HingeCosine {
        self.hinge_cosine(pivot / 2)
    }

    /// The demand of pivot `pivot` (0 to 3: joints 1, 3, 5, 7), `atan2(numerator,
    /// denominator)`.
    #[inline(always)]
    fn pivot(
        &self,
        pivot: usize,
        (numerator, denominator): (Sinusoid, Sinusoid),
    ) -> Demand<PivotDemand> {
        let Some(range) = self.bounds.pivots[pivot] else {
            return Demand::Never;
        };
        let hinge = self.hinge_of_pivot(pivot);
        Demand::Where(PivotDemand {
            numerator,
            denominator,
            range,
            hinge: hinge.cosine,
            near_singular: hinge.near_singular,
        })
    }

    /// The demand of hinge `hinge` (0 or 1: joints 2 and 6), `sign * acos(cosine)`.
    #[inline(always)]
    fn hinge(&self, hinge: usize, (cosine, sign): (Sinusoid, f64)) -> Demand<HingeDemand> {
        let Some((cos_min, cos_max)) = self.bounds.hinges[hinge][usize::from(sign > 0.0)] else {
            return Demand::Never;
        };
        let amplitude = self.hinge_cosine(hinge).amplitude;
        if (cosine.c - amplitude >= cos_min) & (cosine.c + amplitude <= cos_max) {
            Demand::Always
        } else {
            Demand::Where(HingeDemand {
                cosine,
                cos_min,
                cos_max,
            })
        }
    }
}

/// How to choose the arm angle for a new pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum PsiPolicy {
    /// The thesis's rule: the midpoint of the feasible interval that contains the previous psi
    /// (or of the nearest one).
    #[default]
    Midpoint,
    /// The feasible psi nearest to the previous one: psi stays put whenever it can.
    NearestFeasible,
}

/// Options of [`ArmModel::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveOptions {
    /// Arm-angle selection rule.
    pub policy: PsiPolicy,
    /// Safety margins.
    pub margins: Margins,
    /// Try the other seven configuration sets when the previous one has no feasible psi.
    pub allow_cs_switch: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            policy: PsiPolicy::Midpoint,
            margins: Margins::default(),
            allow_cs_switch: true,
        }
    }
}

/// Result of [`ArmModel::solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// The joints to command.
    pub joints: Joints,
    /// Their arm angle.
    pub psi: f64,
    /// Their configuration set.
    pub cs: ConfigurationSet,
    /// Arm angle of the previous joints.
    pub previous_psi: f64,
    /// Whether psi differs from the previous one (or the configuration set changed).
    pub psi_changed: bool,
    /// Whether the configuration set differs from the previous joints'.
    pub cs_switched: bool,
}

/// How far inside an arc's end the nearest-feasible rule puts psi, so that the joint at its
/// limit is not pushed over it by rounding.
const ARC_END_INSET: f64 = 1e-9;

/// [`choose_psi`] straight from the segments, without building the arcs: only the ends of the
/// arc that is used are turned into points. An arc across +-pi is split into a first segment
/// from -pi and a last one to +pi; they are joined here.
fn choose_psi_from_segments(
    segments: &Segments<MAX_ARCS>,
    previous: &ArmAngle,
    policy: PsiPolicy,
) -> Option<ArmAngle> {
    let (first, last) = (*segments.first()?, *segments.last()?);
    if segments.len() == 1 && first.0 <= CirclePoint::START.key && first.1 >= CirclePoint::END.key {
        return Some(*previous);
    }
    let wraps =
        segments.len() >= 2 && first.0 <= CirclePoint::START.key && last.1 >= CirclePoint::END.key;
    let arc_of = |index: usize| {
        if wraps && (index == 0 || index + 1 == segments.len()) {
            (last.0, first.1)
        } else {
            segments[index]
        }
    };
    let key = CirclePoint::from_unit(previous.sin, previous.cos).key;
    let (lower, upper) = match segments
        .iter()
        .position(|(lo, hi)| *lo <= key && key <= *hi)
    {
        Some(index) => {
            let (lo, hi) = arc_of(index);
            (CirclePoint::from_key(lo), CirclePoint::from_key(hi))
        }
        None => {
            // The nearest arc is the one with the nearest end, and on the circle the nearest
            // end is the one with the largest dot product with the previous direction. Ends at
            // the +-pi seam of a joined arc are not ends; ties go to the first arc, as in
            // `FeasiblePsi::interval_for`.
            let mut best: Option<(f64, CirclePoint, CirclePoint)> = None;
            for index in usize::from(wraps)..segments.len() {
                let (lo, hi) = arc_of(index);
                let (lo, hi) = (CirclePoint::from_key(lo), CirclePoint::from_key(hi));
                let closeness = |p: &CirclePoint| p.sin * previous.sin + p.cos * previous.cos;
                let nearest_end = closeness(&lo).max(closeness(&hi));
                if best.as_ref().is_none_or(|b| nearest_end > b.0) {
                    best = Some((nearest_end, lo, hi));
                }
            }
            let (_, lo, hi) = best?;
            (lo, hi)
        }
    };
    Some(psi_on_arc(&lower, &upper, previous, policy))
}

/// The psi rules read off the arcs as documented, one angle at a time: the reference the tests
/// hold [`choose_psi_from_segments`] to.
#[cfg(test)]
fn choose_psi(feasible: &FeasiblePsi, previous: f64, policy: PsiPolicy) -> Option<f64> {
    if feasible.is_full_circle() {
        return Some(previous);
    }
    let interval = feasible.interval_for(previous)?;
    Some(match policy {
        PsiPolicy::Midpoint => interval.midpoint(),
        PsiPolicy::NearestFeasible => interval.nearest(previous, ARC_END_INSET),
    })
}

impl ArmModel {
    /// Feasible arm angles for a tool pose and configuration set.
    pub fn feasible_psi(
        &self,
        tool_pose: &Isometry3<f64>,
        cs: ConfigurationSet,
        margins: &Margins,
    ) -> Result<FeasiblePsi, KinematicsError> {
        margins.validate()?;
        let flange = self.flange_from_tool(tool_pose);
        Ok(PsiParametrisation::new(self, &flange, cs)?.feasible_psi(self, margins))
    }

    /// Joints for `tool_pose` that a controller coming from `previous` would command: same
    /// configuration set where possible, psi by `options.policy`, limits and margins respected.
    pub fn solve(
        &self,
        tool_pose: &Isometry3<f64>,
        previous: &Joints,
        options: &SolveOptions,
    ) -> Result<Solution, KinematicsError> {
        options.margins.validate()?;
        ensure_finite("previous", previous)?;
        let (previous_cs, previous_angle) = self.arm_angle_unit(previous)?;
        let previous_psi = previous_angle.psi;
        let flange = self.flange_from_tool(tool_pose);
        let candidate =
            |param: &PsiParametrisation| -> Result<Option<(Joints, f64)>, KinematicsError> {
                let Some(chosen) =
                    param.choose_psi(self, &options.margins, &previous_angle, options.policy)
                else {
                    return Ok(None);
                };
                let q = param.joints_at_unit(chosen.psi, chosen.sin, chosen.cos)?;
                self.check_joints(&q, 0.0)?;
                Ok(Some((q, chosen.psi)))
            };
        let finish = |joints: Joints, psi: f64, cs: ConfigurationSet| {
            let cs_switched = cs != previous_cs;
            Solution {
                joints,
                psi,
                cs,
                previous_psi,
                psi_changed: cs_switched || wrap_angle(psi - previous_psi).abs() > 1e-12,
                cs_switched,
            }
        };
        let same_elbow = PsiParametrisation::new(self, &flange, previous_cs)?;
        if let Some((q, psi)) = candidate(&same_elbow)? {
            return Ok(finish(q, psi, previous_cs));
        }
        if !options.allow_cs_switch {
            let reason = same_elbow
                .feasible_psi(self, &options.margins)
                .infeasible_reason
                .unwrap_or_default();
            return Err(KinematicsError::NoFeasiblePsi {
                cs: previous_cs.to_string(),
                reason,
            });
        }
        let speed = self.max_joint_speed();
        // Joint 4 does not depend on psi, so its travel bounds a set's motion time from below
        // before any analysis: sets are tried in order of that bound and skipped once it
        // exceeds the best time found. Ties go to the lower set index, as in a plain scan.
        let elbow = same_elbow.elbow().abs();
        let mut order: ArrayVec<(f64, usize, ConfigurationSet), 8> = ConfigurationSet::all()
            .into_iter()
            .enumerate()
            .filter(|(_, cs)| *cs != previous_cs)
            .map(|(index, cs)| {
                let bound = (cs.elbow() * elbow - previous[3]).abs() / speed[3];
                (bound, index, cs)
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut opposite_elbow: Option<PsiParametrisation> = None;
        let mut best: Option<(f64, usize, Joints, f64, ConfigurationSet)> = None;
        for (bound, index, cs) in order {
            if let Some(b) = &best {
                if bound > b.0 || (bound == b.0 && index > b.1) {
                    continue;
                }
            }
            // The sets of the other elbow sign share one parametrisation, built when needed.
            let param = if cs.elbow() == previous_cs.elbow() {
                same_elbow.with_configuration_set(cs)
            } else {
                if opposite_elbow.is_none() {
                    opposite_elbow = PsiParametrisation::new(self, &flange, cs).ok();
                }
                opposite_elbow
                    .as_ref()
                    .and_then(|p| p.with_configuration_set(cs))
            };
            let Some(param) = param else {
                continue;
            };
            // A singular candidate is simply not a candidate.
            let Ok(Some((q, psi))) = candidate(&param) else {
                continue;
            };
            // Rank by the time the slowest joint needs to get there.
            let motion_time = (0..JOINT_COUNT)
                .map(|i| (q[i] - previous[i]).abs() / speed[i])
                .fold(0.0, f64::max);
            let better = best
                .as_ref()
                .is_none_or(|b| motion_time < b.0 || (motion_time == b.0 && index < b.1));
            if better {
                best = Some((motion_time, index, q, psi, cs));
            }
        }
        match best {
            Some((_, _, q, psi, cs)) => Ok(finish(q, psi, cs)),
            None => Err(KinematicsError::NoFeasiblePsi {
                cs: "all 8".into(),
                reason: "every configuration set leaves a joint outside its limits or too close to a singularity".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_geometry_wraps() {
        let arc = PsiInterval {
            lower: 3.0,
            upper: 3.0 + 0.5,
        };
        assert!(arc.contains(3.2));
        assert!(arc.contains(3.4 - TAU));
        assert!(!arc.contains(0.0));
        assert!((arc.midpoint() - wrap_angle(3.25)).abs() < 1e-15);
        assert!((arc.distance(2.9) - 0.1).abs() < 1e-12);
        assert!((arc.nearest(2.0, 0.0) - 3.0).abs() < 1e-12);
    }

    fn segments(pairs: &[(f64, f64)]) -> Segments<MAX_ARCS> {
        let point = |psi: f64| {
            if psi <= -PI {
                CirclePoint::START.key
            } else if psi >= PI {
                CirclePoint::END.key
            } else {
                CirclePoint::from_unit(psi.sin(), psi.cos()).key
            }
        };
        pairs.iter().map(|&(a, b)| (point(a), point(b))).collect()
    }

    #[test]
    fn pseudo_angle_is_monotone_and_invertible() {
        let mut previous = -2.0;
        for k in 1..1000 {
            let psi = -PI + TAU * k as f64 / 1000.0;
            let p = CirclePoint::from_unit(psi.sin(), psi.cos());
            assert!(p.key > previous, "key not increasing at psi {psi}");
            previous = p.key;
            assert!((p.angle() - psi).abs() < 1e-12);
            let back = CirclePoint::from_key(p.key);
            assert!((back.angle() - psi).abs() < 1e-12);
        }
    }

    #[test]
    fn segments_join_across_pi() {
        let arcs = into_arcs(&segments(&[(-PI, -2.0), (0.0, 1.0), (2.5, PI)]));
        assert_eq!(arcs.len(), 2);
        assert!(arcs[0].lower.abs() < 1e-15);
        assert!((arcs[1].lower - 2.5).abs() < 1e-15);
        assert!((arcs[1].upper - (-2.0 + TAU)).abs() < 1e-15);
    }

    #[test]
    fn intersection_of_segment_lists() {
        let a = segments(&[(-3.0, -1.0), (0.0, 2.0)]);
        let b = segments(&[(-2.0, 0.5), (1.5, 3.0)]);
        let mut out = Segments::<MAX_ARCS>::new();
        intersect_into(&a, &b, &mut out);
        let arcs = into_arcs(&out);
        let expected = [(-2.0, -1.0), (0.0, 0.5), (1.5, 2.0)];
        assert_eq!(arcs.len(), 3);
        for (arc, (lo, hi)) in arcs.iter().zip(expected) {
            assert!((arc.lower - lo).abs() < 1e-12 && (arc.upper - hi).abs() < 1e-12);
        }
    }

    #[test]
    fn pivot_range_membership() {
        let arm = ArmModel::iiwa14();
        let range = PivotRange::new(arm.joint_limits()[0], arm.limit_trigs()[0], 0.0, (0.0, 1.0));
        for q in [-2.96, -1.0, 0.0, 2.9] {
            assert!(range.contains((f64::cos(q), f64::sin(q))), "{q}");
        }
        for q in [-3.0, 3.0, PI] {
            assert!(!range.contains((f64::cos(q), f64::sin(q))), "{q}");
        }
        let narrow = PivotRange::new(
            arm.joint_limits()[0],
            arm.limit_trigs()[0],
            2.8,
            2.8f64.sin_cos(),
        );
        assert!(narrow.contains((1.0, 0.0)));
        assert!(!narrow.contains((f64::cos(0.3), f64::sin(0.3))));
    }

    fn random_joints(arm: &ArmModel, rng: &mut rand_chacha::ChaCha8Rng) -> Joints {
        use rand::RngExt;
        std::array::from_fn(|j| {
            let r = arm.joint_limits()[j];
            rng.random_range(r.lower..r.upper)
        })
    }

    /// The fall-back across configuration sets skips sets by a lower bound on their motion
    /// time and shares coefficients between sets of one elbow sign; it must pick exactly what
    /// trying all seven other sets in index order picks.
    #[test]
    fn configuration_set_fall_back_equals_an_exhaustive_scan() {
        use rand::SeedableRng;
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let speed = *arm.max_joint_speed();
        let mut switched = 0;
        // Wide margins make the previous set infeasible more often.
        let wide = Margins {
            joint_limit: 0.3,
            singularity: 0.2,
        };
        for i in 0..100_000 {
            let options = SolveOptions {
                policy: if i % 2 == 0 {
                    PsiPolicy::Midpoint
                } else {
                    PsiPolicy::NearestFeasible
                },
                margins: if i % 4 < 2 { Margins::default() } else { wide },
                ..SolveOptions::default()
            };
            let target = random_joints(&arm, &mut rng);
            let previous = random_joints(&arm, &mut rng);
            let pose = arm.tool_pose(&target).unwrap();
            let Ok(solution) = arm.solve(&pose, &previous, &options) else {
                continue;
            };
            if !solution.cs_switched {
                continue;
            }
            switched += 1;
            let (previous_cs, previous_angle) = arm.arm_angle_unit(&previous).unwrap();
            let flange = arm.flange_from_tool(&pose);
            let mut best: Option<(f64, Joints, f64, ConfigurationSet)> = None;
            for cs in ConfigurationSet::all() {
                if cs == previous_cs {
                    continue;
                }
                let param = PsiParametrisation::new(&arm, &flange, cs).unwrap();
                let Some(chosen) =
                    param.choose_psi(&arm, &options.margins, &previous_angle, options.policy)
                else {
                    continue;
                };
                let psi = chosen.psi;
                let Ok(q) = param.joints_at_unit(psi, chosen.sin, chosen.cos) else {
                    continue;
                };
                if arm.check_joints(&q, 0.0).is_err() {
                    continue;
                }
                let time = (0..JOINT_COUNT)
                    .map(|j| (q[j] - previous[j]).abs() / speed[j])
                    .fold(0.0, f64::max);
                if best.as_ref().is_none_or(|b| time < b.0) {
                    best = Some((time, q, psi, cs));
                }
            }
            let (_, q, psi, cs) = best.expect("solve found a set, so the scan must");
            assert_eq!(solution.cs, cs, "pose {i}");
            assert_eq!(solution.joints, q, "pose {i}");
            assert_eq!(solution.psi, psi, "pose {i}");
        }
        assert!(switched > 1_000, "only {switched} poses switched sets");
    }

    #[test]
    fn sweep_and_segment_analysis_agree() {
        use rand::SeedableRng;
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let margins = [
            Margins::default(),
            Margins {
                joint_limit: 0.1,
                singularity: 0.2,
            },
        ];
        let (mut compared, mut fell_back) = (0, 0);
        for i in 0..20_000 {
            let q = random_joints(&arm, &mut rng);
            let cs = ConfigurationSet::of_joints(&q);
            let flange = arm.flange_pose(&q).unwrap();
            let param = PsiParametrisation::new(&arm, &flange, cs).unwrap();
            let demands = param.joint_demands(&arm, &margins[i % 2]);
            let mut robust = Segments::new();
            if intersect_joints(&demands, &mut robust).is_err() {
                robust.clear();
            }
            let mut fast = Segments::new();
            if sweep(&demands, &mut fast).is_none() {
                fell_back += 1;
                continue;
            }
            assert_eq!(fast.len(), robust.len(), "pose {i}: {fast:?} vs {robust:?}");
            for (a, b) in fast.iter().zip(&robust) {
                assert!(
                    (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12,
                    "pose {i}"
                );
            }
            compared += 1;
        }
        assert!(
            compared > 15_000,
            "only {compared} compared, {fell_back} fell back"
        );
    }

    #[test]
    fn psi_choice_from_segments_equals_choice_from_arcs() {
        use rand::{RngExt, SeedableRng};
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut checked = 0;
        for _ in 0..20_000 {
            let q = random_joints(&arm, &mut rng);
            let flange = arm.flange_pose(&q).unwrap();
            let param =
                PsiParametrisation::new(&arm, &flange, ConfigurationSet::of_joints(&q)).unwrap();
            let Ok(segments) = param.feasible_segments(&arm, &Margins::default()) else {
                continue;
            };
            let arcs = FeasiblePsi {
                intervals: into_arcs(&segments),
                infeasible_reason: None,
            };
            let previous = rng.random_range(-PI..PI);
            for policy in [PsiPolicy::Midpoint, PsiPolicy::NearestFeasible] {
                let fast = choose_psi_from_segments(&segments, &ArmAngle::new(previous), policy)
                    .unwrap()
                    .psi;
                let slow = choose_psi(&arcs, previous, policy).unwrap();
                assert!(wrap_angle(fast - slow).abs() < 1e-12, "{fast} vs {slow}");
            }
            checked += 1;
        }
        assert!(checked > 15_000);
    }

    #[test]
    fn psi_near_previous_equals_the_full_analysis() {
        use rand::{RngExt, SeedableRng};
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let (mut fast_paths, mut total) = (0, 0);
        for i in 0..40_000 {
            let q = random_joints(&arm, &mut rng);
            let flange = arm.flange_pose(&q).unwrap();
            let param =
                PsiParametrisation::new(&arm, &flange, ConfigurationSet::of_joints(&q)).unwrap();
            let margins = if i % 2 == 0 {
                Margins::default()
            } else {
                Margins {
                    joint_limit: 0.1,
                    singularity: 0.2,
                }
            };
            let previous = rng.random_range(-PI..PI);
            let Ok(segments) = param.feasible_segments(&arm, &margins) else {
                continue;
            };
            total += 1;
            for policy in [PsiPolicy::Midpoint, PsiPolicy::NearestFeasible] {
                let demands = param.joint_demands(&arm, &margins);
                let Some(fast) = psi_near(&demands, &ArmAngle::new(previous), policy) else {
                    continue;
                };
                let fast = fast.psi;
                let full = choose_psi_from_segments(&segments, &ArmAngle::new(previous), policy)
                    .unwrap()
                    .psi;
                assert!(
                    wrap_angle(fast - full).abs() < 1e-12,
                    "pose {i}: {fast} vs {full}"
                );
                fast_paths += 1;
            }
        }
        assert!(
            fast_paths > total / 2,
            "fast path taken {fast_paths} times of {total}"
        );
    }

    #[test]
    fn bad_margins_are_refused() {
        let arm = ArmModel::iiwa14();
        let pose = arm
            .tool_pose(&[0.1, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
            .unwrap();
        let margins = Margins {
            joint_limit: f64::NAN,
            singularity: 0.0,
        };
        let err = arm
            .feasible_psi(&pose, ConfigurationSet::default(), &margins)
            .unwrap_err()
            .to_string();
        assert!(err.contains("margins.joint_limit"), "{err}");
    }
}
