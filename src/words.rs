//! How the output writes the figures a person reads: p-values, changes in
//! percent, counts with their noun.

/// A p-value as printed: `< 0.001` below 0.001 (never `0.000`), else three
/// decimals; `-` for one that is not a number (no test possible).
pub fn p_value(p: f64) -> String {
    if p.is_nan() {
        "-".into()
    } else if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

/// A p-value in a sentence: `p < 0.001`, `p = 0.034`, or `no test` for
/// one that is not a number.
pub fn p_phrase(p: f64) -> String {
    if p.is_nan() {
        "no test".into()
    } else if p < 0.001 {
        "p < 0.001".into()
    } else {
        format!("p = {p:.3}")
    }
}

/// A change read as words: `reduction` = 100 (b − a) / b, % (a's figure
/// against b's), as `12.3 % lower` or `446.1 % higher` (never a negative
/// "lower"); `-` for one that is not a number.
pub fn lower_or_higher(reduction: f64) -> String {
    if !reduction.is_finite() {
        "-".into()
    } else if reduction >= 0.0 {
        format!("{reduction:.1} % lower")
    } else {
        format!("{:.1} % higher", -reduction)
    }
}

/// `n` and its noun, singular for 1: `1 swing`, `11 swings`.
pub fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}
