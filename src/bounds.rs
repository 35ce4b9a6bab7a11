//! The ranges the numbers of the project's files and flags must be in, and the one conversion of a number of
//! seconds into a `Duration`. Every number that becomes a time, a speed, an angle or a learner's parameter is
//! checked when its file or flag is read: finite, not subnormal (a number so close to 0 is a typo or a
//! mutation, never a setting), and between a stated least and greatest value. `spans` finds where in its RON
//! file a refused value is, for the message.

use std::fmt;
use std::time::Duration;

mod reader;
pub mod spans;

pub use spans::{FieldPath, LineCol, Place};

/// A closed range of numbers (or one open at the top), with how it is said in a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
    /// The greatest value itself is outside (a discount below 1).
    pub max_excluded: bool,
    /// The unit after the numbers ("s", "deg/s"; empty for none).
    pub unit: &'static str,
    /// Said instead of the numbers ("a probability").
    pub name: Option<&'static str>,
    /// A count or an id: said as a whole number.
    pub whole: bool,
}

impl Range {
    /// From `min` to `max`, both included.
    pub const fn new(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            max,
            max_excluded: false,
            unit,
            name: None,
            whole: false,
        }
    }

    /// Whole numbers from `min` to `max` (a count, a baud rate).
    pub const fn whole(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            whole: true,
            ..Self::new(min, max, unit)
        }
    }

    /// From `min` (included) up to `max` (excluded).
    pub const fn below(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            max_excluded: true,
            ..Self::new(min, max, unit)
        }
    }

    /// The same range, said by a name in messages.
    pub const fn named(self, name: &'static str) -> Self {
        Self {
            name: Some(name),
            ..self
        }
    }

    /// Whether `v` is a finite, not subnormal number in the range (-0 counts as 0).
    pub fn contains(&self, v: f64) -> bool {
        let top = if self.max_excluded {
            v < self.max
        } else {
            v <= self.max
        };
        v.is_finite() && !v.is_subnormal() && v >= self.min && top
    }

    /// `v`, or the error naming `field`.
    pub fn check(&self, field: impl fmt::Display, v: f64) -> Result<f64, OutOfRange> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(OutOfRange {
                field: field.to_string(),
                value: v,
                range: *self,
            })
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(name) = self.name {
            return f.write_str(name);
        }
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let kind = if self.whole {
            "a whole number"
        } else {
            "a finite number"
        };
        if self.max_excluded {
            write!(
                f,
                "{kind} at least {} and below {}{unit}",
                show(self.min),
                show(self.max)
            )
        } else {
            write!(
                f,
                "{kind} from {} to {}{unit}",
                show(self.min),
                show(self.max)
            )
        }
    }
}

/// A number outside its range: the field it was given for, the number and the range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} must be {range}, got {}{}", show(*value), subnormal_note(*value))]
pub struct OutOfRange {
    pub field: String,
    pub value: f64,
    pub range: Range,
}

fn subnormal_note(v: f64) -> &'static str {
    if v.is_subnormal() {
        " (a subnormal number, too close to 0 to be meant)"
    } else {
        ""
    }
}

/// A number as a message shows it: plainly (`-0.5`, `115200`), and in exponent form when it is tiny or huge
/// (`1e-320`, `1e308`), where the plain form would run to hundreds of digits.
pub fn show(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() || a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:?}")
    }
}

/// The longest time [`seconds`] gives: a day, far beyond anything a session waits for, and far enough from
/// `Duration::MAX` that adding it to a session's time cannot overflow.
pub const LONGEST: Duration = Duration::from_hours(24);

/// The numbers every bounded field of a file is tried with in the unit tests: subnormal, huge, 2^64, not a
/// number, infinite, negative.
#[cfg(test)]
pub const HOSTILE_NUMBERS: [f64; 6] = [
    1e-320,
    1e308,
    18_446_744_073_709_551_616.0,
    f64::NAN,
    f64::INFINITY,
    -2000.0,
];

/// A number of seconds as a `Duration`, for a value that passed its bound or was computed from such values:
/// a negative time or NaN is zero and a time beyond [`LONGEST`] is [`LONGEST`], so that no number, however it
/// came, panics the live path.
pub fn seconds(s: f64) -> Duration {
    if s.is_nan() || s <= 0.0 {
        return Duration::ZERO;
    }
    Duration::try_from_secs_f64(s.min(LONGEST.as_secs_f64())).unwrap_or(LONGEST)
}

/// `d` times `k` (as `Duration::mul_f64`), saturating: zero for a negative or NaN product, `Duration::MAX`
/// where it would overflow.
pub fn mul(d: Duration, k: f64) -> Duration {
    saturate(d.as_secs_f64() * k)
}

/// `d` divided by `k` (as `Duration::div_f64`), saturating as [`mul`].
pub fn div(d: Duration, k: f64) -> Duration {
    saturate(d.as_secs_f64() / k)
}

fn saturate(s: f64) -> Duration {
    match Duration::try_from_secs_f64(s) {
        Ok(d) => d,
        Err(_) if s > 0.0 => Duration::MAX,
        Err(_) => Duration::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIME: Range = Range::new(0.0, 60.0, "s");

    #[test]
    fn a_range_takes_finite_normal_numbers_within_it() {
        for ok in [0.0, -0.0, 1e-300, 0.5, 60.0] {
            assert!(TIME.contains(ok), "{ok}");
        }
        for bad in [
            1e-320,
            -1e-320,
            60.000001,
            1e308,
            18446744073709551616.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert!(!TIME.contains(bad), "{bad}");
        }
        let discount = Range::below(0.0, 1.0, "");
        assert!(discount.contains(0.999) && !discount.contains(1.0));
    }

    #[test]
    fn the_message_names_the_field_the_range_and_the_number() {
        let e = TIME
            .check("pacing.speech_lead_s", 2f64.powi(64))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "pacing.speech_lead_s must be a finite number from 0 to 60 s, got 1.8446744073709552e19"
        );
        let e = TIME.check("hold_s", 1e-320).unwrap_err().to_string();
        assert!(e.contains("got 1e-320 (a subnormal number"), "{e}");
        let p = Range::new(0.0, 1.0, "").named("a probability");
        assert_eq!(
            p.check("children.false_positive", -0.5)
                .unwrap_err()
                .to_string(),
            "children.false_positive must be a probability, got -0.5"
        );
        let gamma = Range::below(0.0, 1.0, "");
        assert_eq!(
            gamma.check("gamma", f64::NAN).unwrap_err().to_string(),
            "gamma must be a finite number at least 0 and below 1, got NaN"
        );
        let baud = Range::whole(1200.0, 4_500_000.0, "baud");
        assert_eq!(
            baud.check("baud", 5.0).unwrap_err().to_string(),
            "baud must be a whole number from 1200 to 4500000 baud, got 5"
        );
        assert_eq!(show(1e308), "1e308");
        assert_eq!(show(-1.0), "-1");
        assert_eq!(show(f64::INFINITY), "inf");
    }

    #[test]
    fn seconds_never_panic() {
        assert_eq!(seconds(1.5), Duration::from_millis(1500));
        assert_eq!(seconds(-0.0), Duration::ZERO);
        assert_eq!(seconds(f64::NAN), Duration::ZERO);
        assert_eq!(seconds(-3.0), Duration::ZERO);
        assert_eq!(seconds(1e-320), Duration::ZERO);
        assert_eq!(seconds(2f64.powi(64)), LONGEST);
        assert_eq!(seconds(f64::INFINITY), LONGEST);
        assert_eq!(
            seconds(0.2),
            Duration::from_secs_f64(0.2),
            "as from_secs_f64"
        );
        let s = Duration::from_secs(3);
        assert_eq!(mul(s, 2.0), s.mul_f64(2.0));
        assert_eq!(div(s, 4.0), s.div_f64(4.0));
        assert_eq!(mul(s, 1e308), Duration::MAX);
        assert_eq!(div(s, 1e-320), Duration::MAX);
        assert_eq!(div(s, 0.0), Duration::MAX);
        assert_eq!(mul(s, f64::NAN), Duration::ZERO);
        assert_eq!(mul(s, -1.0), Duration::ZERO);
    }
}
