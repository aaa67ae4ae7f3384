//! Robust spread from the median absolute deviation (MAD), and the outlier tolerance built on it
//! that the calibration's fits use to drop samples off their model.

/// The factor that turns a median absolute deviation into a standard deviation for normally
/// distributed values: 1 / Φ⁻¹(3/4) ≈ 1.4826.
pub const MAD_TO_SD: f64 = 1.4826;

/// The robust standard deviation of values whose median absolute deviation is `mad`: 1.4826 × MAD.
pub fn robust_sd(mad: f64) -> f64 {
    MAD_TO_SD * mad
}

/// The median absolute deviation of `values` about `centre` (the upper middle, as [`crate::median`]);
/// 0 for none.
pub fn median_absolute_deviation(values: &[f64], centre: f64) -> f64 {
    let mut dev: Vec<f64> = values.iter().map(|x| (x - centre).abs()).collect();
    crate::median(&mut dev)
}

/// The outlier tolerance (mm) of residuals whose median absolute deviation is `mad_mm`: four
/// robust standard deviations, at least 1 mm, i.e. max(1 mm, 4 × 1.4826 × MAD). A residual
/// farther than this from its centre is an outlier. The 1 mm floor keeps a near-perfect fit from
/// refusing samples for noise below the trackers' own (markers are located to a few 0.1 mm).
/// NaN gives the floor.
pub fn mad_outlier_tolerance(mad_mm: f64) -> f64 {
    (4.0 * MAD_TO_SD * mad_mm).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals 0, 1, 2, 3, 10 mm: median 2, deviations 2, 1, 0, 1, 8, so MAD 1 mm, robust SD
    /// 1.4826 mm and tolerance 4 × 1.4826 = 5.9304 mm; a MAD of 0.1 mm (0.593 mm) gives the 1 mm
    /// floor.
    #[test]
    fn tolerance_by_hand() {
        let r = [0.0, 1.0, 2.0, 3.0, 10.0];
        let mad = median_absolute_deviation(&r, 2.0);
        assert_eq!(mad, 1.0);
        assert_eq!(robust_sd(mad), 1.4826);
        assert!((mad_outlier_tolerance(mad) - 5.9304).abs() < 1e-12, "{}", mad_outlier_tolerance(mad));
        assert_eq!(mad_outlier_tolerance(0.1), 1.0);
        assert_eq!(mad_outlier_tolerance(0.0), 1.0);
        assert_eq!(mad_outlier_tolerance(f64::NAN), 1.0);
        assert_eq!(median_absolute_deviation(&[], 3.0), 0.0);
        // The residual 10 mm is 8 mm from the median: beyond the tolerance, an outlier; 3 mm is not.
        let tol = mad_outlier_tolerance(mad);
        assert!((10.0f64 - 2.0).abs() > tol && (3.0f64 - 2.0).abs() <= tol);
    }
}
