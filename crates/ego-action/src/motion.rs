//! Structured language actions (SLAs): a signed amount along one body axis.

use std::fmt;

/// The five body axes an SLA moves along.
///
/// Positive amounts follow DESIGN.md's conventions: turn left (yaw up), look up,
/// move forward, left sidewalk (+y of the agent frame), rise up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Axis {
    /// Body yaw, degrees; positive is "Turn left".
    Yaw,
    /// Head pitch, degrees; positive is "Look up".
    Pitch,
    /// Forward translation, metres; positive is "Move forward".
    Forward,
    /// Lateral translation, metres; positive is "Left sidewalk".
    Lateral,
    /// Body height, metres; positive is "Rise up".
    Height,
}

impl Axis {
    /// All axes in canonical order (the order aggregation emits them in).
    pub const ALL: [Axis; 5] = [
        Axis::Yaw,
        Axis::Pitch,
        Axis::Forward,
        Axis::Lateral,
        Axis::Height,
    ];

    /// Whether the axis is measured in degrees (otherwise metres).
    pub fn is_angular(self) -> bool {
        matches!(self, Axis::Yaw | Axis::Pitch)
    }

    /// Quantization steps per unit: tenths of a degree, hundredths of a metre.
    fn steps_per_unit(self) -> f64 {
        if self.is_angular() { 10.0 } else { 100.0 }
    }
}

/// One SLA: an axis, a direction and a magnitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MotionKind {
    /// `Turn left θ degrees`.
    TurnLeft,
    /// `Turn right θ degrees`.
    TurnRight,
    /// `Look up θ degrees`.
    LookUp,
    /// `Look down θ degrees`.
    LookDown,
    /// `Move forward d meters`.
    MoveForward,
    /// `Move backward d meters`.
    MoveBackward,
    /// `Left sidewalk d meters`.
    SidewalkLeft,
    /// `Right sidewalk d meters`.
    SidewalkRight,
    /// `Rise up d meters`.
    RiseUp,
    /// `Lower down d meters`.
    LowerDown,
}

impl MotionKind {
    /// Every kind, for tests and tables.
    pub const ALL: [MotionKind; 10] = [
        MotionKind::TurnLeft,
        MotionKind::TurnRight,
        MotionKind::LookUp,
        MotionKind::LookDown,
        MotionKind::MoveForward,
        MotionKind::MoveBackward,
        MotionKind::SidewalkLeft,
        MotionKind::SidewalkRight,
        MotionKind::RiseUp,
        MotionKind::LowerDown,
    ];

    /// The axis this kind moves along.
    pub fn axis(self) -> Axis {
        match self {
            MotionKind::TurnLeft | MotionKind::TurnRight => Axis::Yaw,
            MotionKind::LookUp | MotionKind::LookDown => Axis::Pitch,
            MotionKind::MoveForward | MotionKind::MoveBackward => Axis::Forward,
            MotionKind::SidewalkLeft | MotionKind::SidewalkRight => Axis::Lateral,
            MotionKind::RiseUp | MotionKind::LowerDown => Axis::Height,
        }
    }

    /// Whether this kind is the positive direction of its axis.
    pub fn is_positive(self) -> bool {
        matches!(
            self,
            MotionKind::TurnLeft
                | MotionKind::LookUp
                | MotionKind::MoveForward
                | MotionKind::SidewalkLeft
                | MotionKind::RiseUp
        )
    }

    /// The kind for `axis` in the direction of `positive`.
    pub fn from_axis(axis: Axis, positive: bool) -> MotionKind {
        match (axis, positive) {
            (Axis::Yaw, true) => MotionKind::TurnLeft,
            (Axis::Yaw, false) => MotionKind::TurnRight,
            (Axis::Pitch, true) => MotionKind::LookUp,
            (Axis::Pitch, false) => MotionKind::LookDown,
            (Axis::Forward, true) => MotionKind::MoveForward,
            (Axis::Forward, false) => MotionKind::MoveBackward,
            (Axis::Lateral, true) => MotionKind::SidewalkLeft,
            (Axis::Lateral, false) => MotionKind::SidewalkRight,
            (Axis::Height, true) => MotionKind::RiseUp,
            (Axis::Height, false) => MotionKind::LowerDown,
        }
    }

    /// The same axis, the other way.
    #[must_use]
    pub fn opposite(self) -> MotionKind {
        MotionKind::from_axis(self.axis(), !self.is_positive())
    }

    /// The JSON `type` of this kind: turn, look, move, sidewalk or height.
    pub fn json_type(self) -> &'static str {
        match self.axis() {
            Axis::Yaw => "turn",
            Axis::Pitch => "look",
            Axis::Forward => "move",
            Axis::Lateral => "sidewalk",
            Axis::Height => "height",
        }
    }

    /// The JSON `direction` of this kind.
    pub fn direction_word(self) -> &'static str {
        match self {
            MotionKind::TurnLeft | MotionKind::SidewalkLeft => "left",
            MotionKind::TurnRight | MotionKind::SidewalkRight => "right",
            MotionKind::LookUp | MotionKind::RiseUp => "up",
            MotionKind::LookDown | MotionKind::LowerDown => "down",
            MotionKind::MoveForward => "forward",
            MotionKind::MoveBackward => "backward",
        }
    }

    /// The kind named by a JSON `type` and `direction`, if any.
    pub fn from_json(json_type: &str, direction: &str) -> Option<MotionKind> {
        MotionKind::ALL
            .into_iter()
            .find(|k| k.json_type() == json_type && k.direction_word() == direction)
    }
}

/// A structured language action with its magnitude quantized to the canonical
/// resolution (0.1 degree, 0.01 metre), so that printing and parsing it back
/// gives the same value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Motion {
    kind: MotionKind,
    /// Tenths of a degree (angular axes) or centimetres (linear axes).
    steps: u32,
}

impl Motion {
    /// A motion of `kind` with `magnitude` in degrees or metres. A negative
    /// magnitude flips the direction. Returns `None` for a non-finite value or
    /// one too large to represent (beyond a million units).
    pub fn new(kind: MotionKind, magnitude: f64) -> Option<Motion> {
        if !magnitude.is_finite() || magnitude.abs() > 1.0e6 {
            return None;
        }
        let kind = if magnitude < 0.0 {
            kind.opposite()
        } else {
            kind
        };
        let steps = (magnitude.abs() * kind.axis().steps_per_unit()).round() as u32;
        Some(Motion { kind, steps })
    }

    /// A motion along `axis` by the signed `amount` (positive per [`Axis`]).
    pub fn along(axis: Axis, amount: f64) -> Option<Motion> {
        Motion::new(MotionKind::from_axis(axis, true), amount)
    }

    /// The kind (axis and direction).
    pub fn kind(self) -> MotionKind {
        self.kind
    }

    /// The axis.
    pub fn axis(self) -> Axis {
        self.kind.axis()
    }

    /// The magnitude in degrees or metres, never negative.
    pub fn magnitude(self) -> f64 {
        f64::from(self.steps) / self.kind.axis().steps_per_unit()
    }

    /// The signed amount along the axis (positive per [`Axis`]).
    pub fn signed(self) -> f64 {
        if self.kind.is_positive() {
            self.magnitude()
        } else {
            -self.magnitude()
        }
    }

    /// The signed amount in SI units: radians for angular axes, metres otherwise.
    pub fn signed_si(self) -> f64 {
        if self.axis().is_angular() {
            self.signed().to_radians()
        } else {
            self.signed()
        }
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.magnitude();
        match self.kind {
            MotionKind::TurnLeft => write!(f, "Turn left {m:.1} degrees"),
            MotionKind::TurnRight => write!(f, "Turn right {m:.1} degrees"),
            MotionKind::LookUp => write!(f, "Look up {m:.1} degrees"),
            MotionKind::LookDown => write!(f, "Look down {m:.1} degrees"),
            MotionKind::MoveForward => write!(f, "Move forward {m:.2} meters"),
            MotionKind::MoveBackward => write!(f, "Move backward {m:.2} meters"),
            MotionKind::SidewalkLeft => write!(f, "Left sidewalk {m:.2} meters"),
            MotionKind::SidewalkRight => write!(f, "Right sidewalk {m:.2} meters"),
            MotionKind::RiseUp => write!(f, "Rise up {m:.2} meters"),
            MotionKind::LowerDown => write!(f, "Lower down {m:.2} meters"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_magnitude_flips_direction() {
        let m = Motion::new(MotionKind::TurnLeft, -30.0).unwrap();
        assert_eq!(m.kind(), MotionKind::TurnRight);
        assert!((m.magnitude() - 30.0).abs() < 1e-12);
        assert!((m.signed() + 30.0).abs() < 1e-12);
    }

    #[test]
    fn quantizes_to_canonical_resolution() {
        let m = Motion::new(MotionKind::MoveForward, 0.256).unwrap();
        assert_eq!(m.to_string(), "Move forward 0.26 meters");
        let t = Motion::new(MotionKind::TurnLeft, 30.04).unwrap();
        assert_eq!(t.to_string(), "Turn left 30.0 degrees");
    }

    #[test]
    fn rejects_non_finite() {
        assert!(Motion::new(MotionKind::LookUp, f64::NAN).is_none());
        assert!(Motion::new(MotionKind::LookUp, f64::INFINITY).is_none());
    }

    #[test]
    fn every_kind_prints_in_paper_form() {
        let printed: Vec<String> = MotionKind::ALL
            .iter()
            .map(|k| Motion::new(*k, 1.0).unwrap().to_string())
            .collect();
        assert_eq!(
            printed,
            [
                "Turn left 1.0 degrees",
                "Turn right 1.0 degrees",
                "Look up 1.0 degrees",
                "Look down 1.0 degrees",
                "Move forward 1.00 meters",
                "Move backward 1.00 meters",
                "Left sidewalk 1.00 meters",
                "Right sidewalk 1.00 meters",
                "Rise up 1.00 meters",
                "Lower down 1.00 meters",
            ]
        );
    }

    #[test]
    fn json_names_round_trip() {
        for k in MotionKind::ALL {
            assert_eq!(
                MotionKind::from_json(k.json_type(), k.direction_word()),
                Some(k)
            );
        }
    }
}
