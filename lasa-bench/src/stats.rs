//! Summary statistics of the reports and figures: mean ± std ([`mean_std`], the project's one
//! convention, the population standard deviation of [`eval_metrics::summarize`]) and the
//! five-number summary of a box plot ([`quartiles`]).

/// Mean and standard deviation, by the project's one convention: the population standard
/// deviation of [`eval_metrics::summarize`] (NumPy's default, `ddof = 0`). NaN for an empty
/// or non-finite sample.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    eval_metrics::summarize(values).map_or((f64::NAN, f64::NAN), |s| (s.mean, s.std))
}

/// Minimum, lower quartile, median, upper quartile and maximum of the finite `values` (the
/// others are ignored); the quartiles interpolate linearly between order statistics (NumPy's
/// default `percentile`). `None` when no value is finite.
pub fn quartiles(values: &[f64]) -> Option<[f64; 5]> {
    let mut s: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (s.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        if i + 1 < s.len() {
            s[i] * (1.0 - f) + s[i + 1] * f
        } else {
            s[i]
        }
    };
    Some([s[0], q(0.25), q(0.5), q(0.75), s[s.len() - 1]])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sorted 1, 2, 3, 4: the quartiles sit at positions 0.75, 1.5 and 2.25 (of 0..=3), so
    /// Q1 = 1 + 0.75 · (2 − 1) = 1.75, the median 2.5 and Q3 = 3 + 0.25 · (4 − 3) = 3.25.
    #[test]
    fn quartiles_of_a_hand_computed_sample() {
        let q = quartiles(&[4.0, f64::NAN, 1.0, 3.0, f64::INFINITY, 2.0]).unwrap();
        assert_eq!(
            q.map(f64::to_bits),
            [1.0, 1.75, 2.5, 3.25, 4.0].map(f64::to_bits)
        );
    }

    #[test]
    fn quartiles_of_one_value_and_of_none() {
        assert_eq!(
            quartiles(&[0.5]).unwrap().map(f64::to_bits),
            [0.5f64.to_bits(); 5]
        );
        assert!(quartiles(&[]).is_none());
        assert!(quartiles(&[f64::NAN, f64::NEG_INFINITY]).is_none());
    }

    /// 2, 4, 4, 4, 5, 5, 7, 9: mean 5, squared deviations summing to 32, population std
    /// √(32 / 8) = 2 (the sample std would be √(32 / 7)).
    #[test]
    fn mean_std_is_the_population_std() {
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert!(
            (m - 5.0).abs() < 1e-15 && (s - 2.0).abs() < 1e-15,
            "{m} {s}"
        );
        let (m, s) = mean_std(&[]);
        assert!(m.is_nan() && s.is_nan());
    }
}
