//! Numbers for people: significant digits, p-values, optional values.

/// Magnitudes (powers of ten) shown in plain notation by [`fmt_sig`]; the
/// rest use e-notation.
const PLAIN_EXPONENTS: core::ops::Range<i32> = -3..5;
/// p-values under this are shown as a bound (f64 cannot say more).
const SMALLEST_SHOWN_P: f64 = 1e-300;
/// p-values under this are shown in e-notation.
const SCIENTIFIC_P_BELOW: f64 = 1e-3;

/// `v` with `sig` significant digits: plain for magnitudes 1e-3 ≤ |v| <
/// 1e5, e-notation otherwise; `0` for zero and `n/a` when not finite.
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let magnitude = v.abs().log10().floor() as i32;
    if PLAIN_EXPONENTS.contains(&magnitude) {
        let decimals = (sig as i32 - 1 - magnitude).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.*e}", sig.saturating_sub(1))
    }
}

/// A p-value with its relation, ready for "p {}": `= 0.123`, `= 4.2e-5`,
/// `< 1e-300`, or `n/a` when not finite.
pub fn format_p(p: f64) -> String {
    if !p.is_finite() {
        "n/a".to_string()
    } else if p < SMALLEST_SHOWN_P {
        "< 1e-300".to_string()
    } else if p < SCIENTIFIC_P_BELOW {
        format!("= {p:.1e}")
    } else {
        format!("= {p:.3}")
    }
}

/// An optional value with `digits` decimals, or an em dash when absent.
pub fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".to_owned(), |v| format!("{v:.digits$}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits_plain_and_scientific() {
        assert_eq!(fmt_sig(0.142_345, 3), "0.142");
        assert_eq!(fmt_sig(1234.5, 4), "1234");
        assert_eq!(fmt_sig(-2.5e-5, 2), "-2.5e-5");
        assert_eq!(fmt_sig(123_456.0, 3), "1.23e5");
        assert_eq!(fmt_sig(0.0, 3), "0");
        assert_eq!(fmt_sig(f64::NAN, 3), "n/a");
    }

    #[test]
    fn p_values() {
        assert_eq!(format_p(0.5), "= 0.500");
        assert_eq!(format_p(4.2e-5), "= 4.2e-5");
        assert_eq!(format_p(0.0), "< 1e-300");
        assert_eq!(format_p(f64::INFINITY), "n/a");
        assert_eq!(fmt_opt(None, 2), "—");
        assert_eq!(fmt_opt(Some(1.239), 2), "1.24");
    }
}
