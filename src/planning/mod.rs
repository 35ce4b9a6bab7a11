//! Planning a study by simulation: sweeps of the learner's and the children's parameters over the Monte Carlo
//! of `simulate` (`sweep`), and the statistical power of a two-condition study (`power`). Plain Rust over the
//! Monte Carlo: no clock, no files; the command line writes what these compute.

pub mod power;
pub mod sweep;

use crate::config::Config;

/// A parameter a sweep or a condition can set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Param {
    Alpha,
    Beta,
    Gamma,
    FalsePositive,
    FalseNegative,
}

impl Param {
    pub const ALL: [Param; 5] = [
        Param::Alpha,
        Param::Beta,
        Param::Gamma,
        Param::FalsePositive,
        Param::FalseNegative,
    ];

    /// The name in CSV columns and file names (`false_positive`).
    pub fn name(self) -> &'static str {
        match self {
            Param::Alpha => "alpha",
            Param::Beta => "beta",
            Param::Gamma => "gamma",
            Param::FalsePositive => "false_positive",
            Param::FalseNegative => "false_negative",
        }
    }

    /// The parameter of a key as the command line writes it (`false-positive` or `false_positive`).
    pub fn from_key(key: &str) -> Option<Param> {
        let k = key.trim().replace('-', "_");
        Param::ALL.into_iter().find(|p| p.name() == k)
    }

    pub fn set(self, config: &mut Config, value: f64) {
        match self {
            Param::Alpha => config.learner.alpha = value,
            Param::Beta => config.learner.beta = value,
            Param::Gamma => config.learner.gamma = value,
            Param::FalsePositive => config.children.false_positive = value,
            Param::FalseNegative => config.children.false_negative = value,
        }
    }
}

/// What is wrong with a sweep's or a study's description.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{what} {text:?}: {why}")]
    Values {
        what: String,
        text: String,
        why: String,
    },
    #[error("{0:?} is not a parameter (alpha, beta, gamma, false-positive, false-negative)")]
    UnknownKey(String),
    #[error("{param} = {value}: {source}")]
    Invalid {
        param: &'static str,
        value: f64,
        #[source]
        source: Box<crate::config::ConfigError>,
    },
    #[error("the sweep has {0} cells: at most {MAX_CELLS}")]
    TooManyCells(usize),
}

/// The most cells one sweep may have.
pub const MAX_CELLS: usize = 10_000;
/// The most values one range may give.
const MAX_VALUES: usize = 1_000;

/// Values as the command line gives them: a list (`0.2,0.4,0.6`) or a range `A:B:STEP` from A to B inclusive
/// (B is reached when it is A plus a whole number of steps, to within a millionth of a step).
pub fn parse_values(what: &str, text: &str) -> Result<Vec<f64>, PlanError> {
    let bad = |why: &str| PlanError::Values {
        what: what.into(),
        text: text.into(),
        why: why.into(),
    };
    let number = |s: &str| -> Result<f64, PlanError> {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("{:?} is not a number", s.trim())))
    };
    let values = if text.contains(':') {
        let parts: Vec<&str> = text.split(':').collect();
        let [a, b, step] = parts[..] else {
            return Err(bad("a range is A:B:STEP"));
        };
        let (a, b, step) = (number(a)?, number(b)?, number(step)?);
        if step <= 0.0 {
            return Err(bad("the step must be above 0"));
        }
        if b < a {
            return Err(bad("a range goes up: A:B:STEP with B at least A"));
        }
        let n = ((b - a) / step + 1e-6).floor();
        if n >= MAX_VALUES as f64 {
            return Err(bad(&format!("more than {MAX_VALUES} values")));
        }
        // each value from A and its index, so that no rounding accumulates
        (0..=n as usize)
            .map(|i| round(a + step * i as f64))
            .collect()
    } else {
        text.split(',').map(number).collect::<Result<Vec<_>, _>>()?
    };
    if values.is_empty() {
        return Err(bad("no values"));
    }
    Ok(values)
}

/// Rounded to 12 significant decimals, so that 0.1 + 2 x 0.1 prints as 0.3.
fn round(v: f64) -> f64 {
    (v * 1e12).round() / 1e12
}

/// `config` with the values set, checked.
pub fn configured(config: &Config, values: &[(Param, f64)]) -> Result<Config, PlanError> {
    let mut c = config.clone();
    for (p, v) in values {
        p.set(&mut c, *v);
    }
    c.validate().map_err(|source| {
        let (param, value) = values
            .iter()
            .find(|(p, v)| {
                let mut one = config.clone();
                p.set(&mut one, *v);
                one.validate().is_err()
            })
            .map_or(("the values", f64::NAN), |(p, v)| (p.name(), *v));
        PlanError::Invalid {
            param,
            value,
            source: Box::new(source),
        }
    })?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_ranges_give_their_values() {
        assert_eq!(parse_values("alpha", "0.2,0.4").unwrap(), [0.2, 0.4]);
        assert_eq!(
            parse_values("alpha", "0.1:0.5:0.1").unwrap(),
            [0.1, 0.2, 0.3, 0.4, 0.5]
        );
        assert_eq!(parse_values("beta", "2:9:3").unwrap(), [2.0, 5.0, 8.0]);
        for bad in [
            "", "a", "1:2", "1:0:1", "0:1:0", "0:1:-1", "0:1e9:1", "1,,2", "nan",
        ] {
            assert!(parse_values("beta", bad).is_err(), "{bad}");
        }
        assert_eq!(
            Param::from_key("false-positive"),
            Some(Param::FalsePositive)
        );
        assert_eq!(Param::from_key("delta"), None);
        let e = configured(&Config::default(), &[(Param::Alpha, 2.0)]).unwrap_err();
        assert!(e.to_string().starts_with("alpha = 2"), "{e}");
    }
}
