//! Small descriptive statistics shared across the workspace (the robot's
//! throughput bench and calibration figures, the physics tests, the archive's
//! store bench), so that "the median" means the same thing everywhere.

/// The median of `values`, in any order: the middle value once sorted, or for
/// an even count the midpoint of the two middle values ([`f64::midpoint`],
/// which cannot overflow).
///
/// - No values: `None` (there is no median of nothing; the caller says what
///   an empty sample means for it).
/// - Any NaN: `Some(NaN)`. NaN has no place in the order, so it propagates, as
///   it does through arithmetic, rather than landing at one end and biasing
///   the result.
/// - Infinities are ordinary values at the ends of the order; the one odd
///   case is an even count whose two middle values are `-inf` and `+inf`,
///   whose midpoint is NaN.
///
/// Copies `values` once and selects in O(n); `values` is not modified.
#[must_use]
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    if values.iter().any(|v| v.is_nan()) {
        return Some(f64::NAN);
    }
    let mut sorted = values.to_vec();
    let mid = sorted.len() / 2;
    let (lower, &mut upper, _) = sorted.select_nth_unstable_by(mid, f64::total_cmp);
    if values.len() % 2 == 1 {
        return Some(upper);
    }
    // `lower` holds the `mid` smallest values, unordered: its largest is the
    // other middle value. `mid >= 1` here, so it is not empty.
    let below = lower
        .iter()
        .copied()
        .max_by(f64::total_cmp)
        .unwrap_or(upper);
    Some(f64::midpoint(below, upper))
}

/// The arithmetic mean of `values`; `None` for no values. NaN propagates.
#[must_use]
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The population variance of `values` (the mean squared deviation from
/// their mean); `None` for no values. NaN propagates.
#[must_use]
pub fn variance(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = mean(values)?;
    Some(values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n)
}

#[cfg(test)]
mod tests {
    use super::{mean, median, variance};

    #[test]
    fn mean_of_nothing_is_none_and_nan_propagates() {
        assert_eq!(mean(&[]), None);
        assert_eq!(mean(&[1.0, 2.0, 6.0]), Some(3.0));
        assert!(mean(&[1.0, f64::NAN]).is_some_and(f64::is_nan));
    }

    #[test]
    fn odd_count_is_the_middle_value() {
        assert_eq!(median(&[3.0]), Some(3.0));
        assert_eq!(median(&[5.0, 1.0, 3.0]), Some(3.0));
        assert_eq!(median(&[2.0, 9.0, -4.0, 7.0, 0.5]), Some(2.0));
    }

    #[test]
    fn even_count_is_the_midpoint_of_the_two_middle_values() {
        assert_eq!(median(&[1.0, 2.0]), Some(1.5));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[7.0, 7.0, 1.0, 9.0]), Some(7.0));
        // No overflow at the ends of the range.
        assert_eq!(median(&[f64::MAX, f64::MAX]), Some(f64::MAX));
    }

    #[test]
    fn input_is_left_alone() {
        let v = [3.0, 1.0, 2.0];
        assert_eq!(median(&v), Some(2.0));
        assert_eq!(v, [3.0, 1.0, 2.0]);
    }

    #[test]
    fn empty_is_none() {
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn nan_propagates() {
        assert!(median(&[f64::NAN]).unwrap().is_nan());
        assert!(median(&[1.0, f64::NAN, 2.0]).unwrap().is_nan());
        assert!(median(&[1.0, 2.0, 3.0, -f64::NAN]).unwrap().is_nan());
    }

    #[test]
    fn infinities_are_ordered() {
        assert_eq!(median(&[f64::INFINITY, 1.0, f64::NEG_INFINITY]), Some(1.0));
        assert_eq!(
            median(&[f64::INFINITY, f64::INFINITY, 0.0]),
            Some(f64::INFINITY)
        );
        assert!(
            median(&[f64::NEG_INFINITY, f64::INFINITY])
                .unwrap()
                .is_nan()
        );
    }

    #[test]
    fn matches_sorting_on_many_samples() {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for len in 1..60 {
            let values: Vec<f64> = (0..len)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    // Few distinct values, so ties are common.
                    (state % 17) as f64 - 8.0
                })
                .collect();
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            let n = sorted.len();
            let expected = if n % 2 == 1 {
                sorted[n / 2]
            } else {
                (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
            };
            assert_eq!(median(&values), Some(expected), "{values:?}");
        }
    }

    #[test]
    fn variance_is_the_mean_squared_deviation() {
        assert_eq!(variance(&[]), None);
        assert_eq!(variance(&[3.0]), Some(0.0));
        assert_eq!(variance(&[1.0, 3.0]), Some(1.0));
        assert!(variance(&[1.0, f64::NAN]).unwrap().is_nan());
    }
}
