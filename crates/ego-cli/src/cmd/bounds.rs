//! Ranges for numeric options, checked where clap reads them: a duration,
//! rate or factor outside its range is a usage error (exit 2) naming the
//! option and the range, never a plan that cannot end or a panic converting
//! to a `Duration`.

use std::ffi::OsStr;

use clap::builder::TypedValueParser;
use clap::error::ErrorKind;

/// A finite `f64` in `[min, max]`.
#[derive(Debug, Clone, Copy)]
pub struct InRange {
    min: f64,
    max: f64,
}

/// The value parser of an `f64` option in `[min, max]`.
pub fn in_range(min: f64, max: f64) -> InRange {
    InRange { min, max }
}

impl TypedValueParser for InRange {
    type Value = f64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<f64, clap::Error> {
        let text = value.to_string_lossy();
        let parsed = text.trim().parse::<f64>().ok();
        match parsed {
            Some(v) if v.is_finite() && (self.min..=self.max).contains(&v) => Ok(v),
            _ => {
                let arg = arg.map_or_else(|| "the option".to_string(), ToString::to_string);
                let message = format!(
                    "invalid value '{text}' for '{arg}': must be a number in [{}, {}]\n",
                    self.min, self.max
                );
                Err(clap::Error::raw(ErrorKind::ValueValidation, message).with_cmd(cmd))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[arg(long, default_value_t = 0.3, value_parser = in_range(0.01, 1.0))]
        speed: f64,
    }

    #[test]
    fn values_outside_the_range_are_usage_errors() {
        assert!((Cli::try_parse_from(["x"]).unwrap().speed - 0.3).abs() < 1e-12);
        assert!((Cli::try_parse_from(["x", "--speed", "1"]).unwrap().speed - 1.0).abs() < 1e-12);
        for bad in ["1e-300", "0", "-1", "inf", "NaN", "1e20", "fast"] {
            let e = Cli::try_parse_from(["x", &format!("--speed={bad}")]).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad}");
            let text = e.to_string();
            assert!(
                text.contains("--speed") && text.contains("[0.01, 1]"),
                "{text}"
            );
        }
    }
}
