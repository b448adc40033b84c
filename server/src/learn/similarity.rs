//! How alike two laser scans are: Pearson's correlation (Eq. 4) or a Gaussian
//! of each reading around a state's mean (Eq. 3).

/// Eq. 4 of the paper: Pearson's correlation coefficient of two equally long
/// arrays of sensor readings,
/// r = (N Sxy - Sx Sy) / (sqrt(N Sx2 - Sx^2) sqrt(N Sy2 - Sy^2)).
///
/// Two constant arrays (zero variance, where r is 0/0) count as perfectly
/// correlated when equal and uncorrelated otherwise, so a scan that sees
/// nothing in any direction still matches a stored scan that saw nothing.
pub fn pearson_eq4(x: &[f32], y: &[f32]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    let n = x.len() as f64;
    let (mut sx, mut sy, mut sxy, mut sx2, mut sy2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (&xi, &yi) in x.iter().zip(y) {
        let (xi, yi) = (xi as f64, yi as f64);
        sx += xi;
        sy += yi;
        sxy += xi * yi;
        sx2 += xi * xi;
        sy2 += yi * yi;
    }
    let var_x = n * sx2 - sx * sx;
    let var_y = n * sy2 - sy * sy;
    let tiny = 1e-12 * n * n;
    if var_x <= tiny || var_y <= tiny {
        return if var_x <= tiny && var_y <= tiny && (sx - sy).abs() <= 1e-9 * n {
            1.0
        } else {
            0.0
        };
    }
    (n * sxy - sx * sy) / (var_x.sqrt() * var_y.sqrt())
}

/// A scan prepared for fast Pearson matching: centred on its mean and scaled to
/// unit length, so Eq. 4 between two prepared scans is their dot product. A
/// constant scan has no direction and prepares to all zeros.
pub fn unit_centred(readings: &[f32], out: &mut [f32]) -> bool {
    debug_assert_eq!(readings.len(), out.len());
    let n = readings.len() as f64;
    let mean = readings.iter().map(|&r| r as f64).sum::<f64>() / n;
    let norm = readings
        .iter()
        .map(|&r| {
            let d = r as f64 - mean;
            d * d
        })
        .sum::<f64>()
        .sqrt();
    if norm <= 1e-9 {
        out.iter_mut().for_each(|o| *o = 0.0);
        return false;
    }
    for (o, &r) in out.iter_mut().zip(readings) {
        *o = ((r as f64 - mean) / norm) as f32;
    }
    true
}

/// Dot product of two prepared scans: Eq. 4 computed the fast way.
pub fn dot(a: &[f32], b: &[f32]) -> f64 {
    // Four accumulators let the compiler vectorise the loop.
    let mut acc = [0.0f32; 4];
    let chunks_a = a.chunks_exact(4);
    let chunks_b = b.chunks_exact(4);
    let tail: f32 = chunks_a
        .remainder()
        .iter()
        .zip(chunks_b.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (ca, cb) in chunks_a.zip(chunks_b) {
        for lane in 0..4 {
            acc[lane] += ca[lane] * cb[lane];
        }
    }
    (acc[0] + acc[1] + acc[2] + acc[3] + tail) as f64
}

/// Eq. 3 of the paper: the Gaussian density of a reading `x` around a state's
/// mean `mu` with standard deviation `sigma`,
/// f(x) = 1 / (sigma sqrt(2 pi)) * exp(-(x - mu)^2 / (2 sigma^2)).
/// The paper prints the exponent as -(x - mu) / (2 sigma^2); the square is the
/// Gaussian it names, and without it the density is unbounded.
pub fn gaussian_eq3(x: f64, mu: f64, sigma: f64) -> f64 {
    let z = (x - mu) / sigma;
    (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt())
}

/// Similarity of a scan to a state stored as per-beam means and standard
/// deviations: the mean over beams of Eq. 3 scaled by sigma sqrt(2 pi), so each
/// beam scores 1 at the mean and the similarity lies in [0, 1] like |r|.
pub fn gaussian_similarity(readings: &[f32], mean: &[f32], sigma: &[f32]) -> f64 {
    debug_assert!(readings.len() == mean.len() && mean.len() == sigma.len());
    let total: f64 = readings
        .iter()
        .zip(mean)
        .zip(sigma)
        .map(|((&x, &mu), &s)| {
            let s = s as f64;
            gaussian_eq3(x as f64, mu as f64, s) * s * (2.0 * std::f64::consts::PI).sqrt()
        })
        .sum();
    total / readings.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_of_a_hand_worked_example() {
        // x = 1 2 3 4, y = 2 4 5 9: N=4, Sx=10, Sy=20, Sxy=61, Sx2=30, Sy2=126.
        // r = (4*61 - 10*20) / (sqrt(4*30 - 100) * sqrt(4*126 - 400))
        //   = 44 / (sqrt(20) * sqrt(104)) = 44 / 45.6070 = 0.964764
        let r = pearson_eq4(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 5.0, 9.0]);
        assert!((r - 0.964764).abs() < 1e-6, "{r}");
    }

    #[test]
    fn pearson_is_one_for_scaled_copies_and_minus_one_for_mirrors() {
        let x = [1.0, 3.0, 2.0, 5.0];
        let y = [2.0, 6.0, 4.0, 10.0];
        assert!((pearson_eq4(&x, &y) - 1.0).abs() < 1e-12);
        let z = [-1.0, -3.0, -2.0, -5.0];
        assert!((pearson_eq4(&x, &z) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn pearson_of_constant_scans() {
        assert_eq!(pearson_eq4(&[8.0; 5], &[8.0; 5]), 1.0);
        assert_eq!(pearson_eq4(&[8.0; 5], &[1.0, 2.0, 3.0, 4.0, 5.0]), 0.0);
    }

    #[test]
    fn dot_of_unit_centred_scans_equals_eq4() {
        let x: Vec<f32> = (0..180)
            .map(|i| (i as f32 * 0.1).sin() * 3.0 + 4.0)
            .collect();
        let y: Vec<f32> = (0..180)
            .map(|i| (i as f32 * 0.13).cos() * 2.0 + 5.0)
            .collect();
        let mut ux = vec![0.0; 180];
        let mut uy = vec![0.0; 180];
        assert!(unit_centred(&x, &mut ux) && unit_centred(&y, &mut uy));
        assert!((dot(&ux, &uy) - pearson_eq4(&x, &y)).abs() < 1e-5);
    }

    #[test]
    fn gaussian_density_at_the_mean_and_one_sigma_away() {
        // 1/(2 sqrt(2 pi)) = 0.199471 at the mean with sigma = 2;
        // one sigma away it is multiplied by exp(-1/2) = 0.606531: 0.120985.
        assert!((gaussian_eq3(3.0, 3.0, 2.0) - 0.199471).abs() < 1e-6);
        assert!((gaussian_eq3(5.0, 3.0, 2.0) - 0.120985).abs() < 1e-6);
    }

    #[test]
    fn gaussian_similarity_is_one_at_the_mean_and_falls_off() {
        let mean = [1.0, 2.0];
        let sigma = [0.5, 0.5];
        assert!((gaussian_similarity(&[1.0, 2.0], &mean, &sigma) - 1.0).abs() < 1e-12);
        // Beam 0 one sigma off: (exp(-0.5) + 1) / 2 = 0.803265.
        let s = gaussian_similarity(&[1.5, 2.0], &mean, &sigma);
        assert!((s - 0.803265).abs() < 1e-6, "{s}");
    }
}
