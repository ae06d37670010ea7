//! Checks of parameters and settings, shared by every crate of the workspace so that a
//! rejected value gets the same [`Error::InvalidParameter`] (with the accepted range)
//! wherever it is set.

use crate::error::{Error, Result};

/// `value` if it is finite.
///
/// # Errors
/// [`Error::NonFinite`] naming `name`.
pub fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(Error::NonFinite { name }) }
}

/// `value` if it is finite and > 0.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `name`.
pub fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(name, value, "must be a finite number > 0"))
    }
}

/// `value` if it is finite and ≥ 0.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `name`.
pub fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(name, value, "must be a finite number ≥ 0"))
    }
}

/// `value` if it lies in `[low, high]`.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `name` and the accepted range.
pub fn in_range(name: &'static str, value: f64, low: f64, high: f64) -> Result<f64> {
    if value.is_finite() && (low..=high).contains(&value) {
        Ok(value)
    } else {
        Err(Error::invalid(
            name,
            value,
            format!("must be within [{}, {}]", crate::error::readable(low), crate::error::readable(high)),
        ))
    }
}

/// `value` if it is a probability strictly between 0 and 1.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `name`.
pub fn open_probability(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 && value < 1.0 {
        Ok(value)
    } else {
        Err(Error::invalid(name, value, "must be a probability strictly between 0 and 1"))
    }
}

/// `value` if it is at least `min`.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `name`.
pub fn at_least(name: &'static str, value: usize, min: usize) -> Result<usize> {
    if value >= min {
        Ok(value)
    } else {
        Err(Error::invalid_text(name, value.to_string(), format!("must be at least {min}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_accepts_its_range_and_names_the_parameter_outside_it() {
        assert_eq!(positive("x", 2.0), Ok(2.0));
        assert!(matches!(positive("x", 0.0), Err(Error::InvalidParameter { name: "x", .. })));
        assert!(positive("x", f64::INFINITY).is_err());
        assert_eq!(non_negative("s", 0.0), Ok(0.0));
        assert!(non_negative("s", -1e-12).is_err());
        assert_eq!(in_range("g", 1.5, 1.5, 8.0), Ok(1.5));
        let e = in_range("g", 9.0, 1.5, 8.0).unwrap_err();
        assert_eq!(e.to_string(), "invalid parameter `g` = 9: must be within [1.5, 8]");
        assert!(open_probability("p", 1.0).is_err() && open_probability("p", 0.0).is_err());
        assert_eq!(open_probability("p", 0.5), Ok(0.5));
        assert_eq!(at_least("n", 3, 1), Ok(3));
        assert!(at_least("n", 0, 1).is_err());
        assert_eq!(finite("f", f64::NAN), Err(Error::NonFinite { name: "f" }));
    }
}
