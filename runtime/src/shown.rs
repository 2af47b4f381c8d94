//! Numbers as people read them in messages: `1e308` rather than its 309
//! digits, `5e-324` rather than 324 zeros.
//!
//! Guarantees: every `f64` (NaN and infinities included) prints in at most
//! about 25 characters, and a number between 1e-6 and 1e12 in magnitude
//! (or zero) prints exactly as `{}` prints it, so ordinary values read as
//! they were written.
//!
//! ```
//! use swarm_runtime::shown::Shown;
//! assert_eq!(Shown(1e308).to_string(), "1e308");
//! assert_eq!(Shown(0.075).to_string(), "0.075");
//! assert_eq!(Shown(f64::NAN).to_string(), "NaN");
//! ```

use std::fmt;

/// A number for a message (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown(pub f64);

impl fmt::Display for Shown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-6..1e12).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_class_is_short() {
        for x in [1e308, -1e308, 5e-324, f64::MIN_POSITIVE, 1e12, 123456789.5, -0.0, f64::INFINITY]
        {
            let s = Shown(x).to_string();
            assert!(s.len() <= 25, "{x}: {s}");
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s} reads back");
        }
        assert_eq!(Shown(100.0).to_string(), "100");
        assert_eq!(Shown(1e12).to_string(), "1e12");
    }
}
