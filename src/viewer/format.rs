//! Numbers as the viewer shows them: a few significant digits, plain
//! between 10⁻³ and 10⁵, scientific outside (`1.2e150`), so that neither
//! float noise (`14.000000000000064`) nor a blown-up scene's magnitudes
//! (`1000000…000`) fill the screen.

/// `x` with `digits` significant digits (at least 1): plain notation for
/// `10⁻³ ≤ |x| < 10⁵` without trailing zeros, scientific outside; `0`,
/// `inf`, `-inf` and `NaN` as such.
pub fn number(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let magnitude = a.log10().floor() as i32;
        let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{x:.prec$e}", prec = digits - 1);
        // "1.200e150" → "1.2e150"
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    }
}

/// `x` with its unit: `number(x, 4)` and the unit after a space.
pub fn quantity(x: f64, unit: &str) -> String {
    format!("{} {unit}", number(x, 4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_range_drops_float_noise() {
        assert_eq!(number(14.000000000000064, 4), "14");
        assert_eq!(number(0.16249999999999998, 4), "0.1625");
        assert_eq!(number(-2.5, 4), "-2.5");
        assert_eq!(number(12345.0, 4), "12345");
        assert_eq!(number(0.001234567, 3), "0.00123");
    }

    #[test]
    fn large_and_small_are_scientific() {
        assert_eq!(number(1e150, 4), "1e150");
        assert_eq!(number(1.23456e150, 3), "1.23e150");
        assert_eq!(number(-3.0e-7, 2), "-3e-7");
        assert_eq!(number(100000.0, 4), "1e5");
        assert_eq!(number(f64::INFINITY, 4), "inf");
        assert_eq!(number(0.0, 4), "0");
    }
}
