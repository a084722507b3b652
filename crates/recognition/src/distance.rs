//! How far a window lies from the known objects in the classifier's input space (the
//! preprocessed window: states or statistics): the squared Mahalanobis distance to the nearest
//! class mean under the classes' pooled covariance (Lee et al. 2018, on the input rather than
//! a network's features, so that it serves every model kind). An object the model never saw
//! can give windows the classifier names with confidence but that lie far from every class.

use proprio_data::Windows;

/// Class means and pooled covariance of training windows, whitened once.
#[derive(Debug, Clone)]
pub struct FeatureDistance {
    d: usize,
    /// Lower Cholesky factor `L` of the covariance (`d × d`, row-major).
    chol: Vec<f64>,
    /// `L⁻¹ μ_c` of each class with windows.
    means: Vec<Vec<f64>>,
}

impl FeatureDistance {
    /// Fits on windows labelled by class index; `None` without windows. The covariance gets a
    /// ridge of 1e-3 of its mean variance, as statistics of a window can be constant.
    pub fn fit(windows: &Windows, n_classes: usize) -> Option<Self> {
        let d = windows.dim();
        let n = windows.len();
        if n == 0 || d == 0 {
            return None;
        }
        let mut sums = vec![vec![0.0; d]; n_classes];
        let mut counts = vec![0usize; n_classes];
        for i in 0..n {
            let l = windows.labels[i];
            counts[l] += 1;
            for (s, &x) in sums[l].iter_mut().zip(windows.get(i)) {
                *s += x as f64;
            }
        }
        let means: Vec<Option<Vec<f64>>> = sums
            .into_iter()
            .zip(&counts)
            .map(|(s, &c)| (c > 0).then(|| s.iter().map(|v| v / c as f64).collect()))
            .collect();
        let mut cov = vec![0.0; d * d];
        let mut r = vec![0.0; d];
        for i in 0..n {
            let mu = means[windows.labels[i]]
                .as_ref()
                .expect("its class has windows");
            for ((r, &x), m) in r.iter_mut().zip(windows.get(i)).zip(mu) {
                *r = x as f64 - m;
            }
            for a in 0..d {
                let ra = r[a];
                for b in 0..=a {
                    cov[a * d + b] += ra * r[b];
                }
            }
        }
        let trace: f64 = (0..d).map(|a| cov[a * d + a]).sum::<f64>() / n as f64;
        let ridge = 1e-3 * trace / d as f64 + 1e-9;
        for a in 0..d {
            for b in 0..=a {
                cov[a * d + b] /= n as f64;
            }
            cov[a * d + a] += ridge;
        }
        let chol = cholesky(&cov, d)?;
        let mut out = FeatureDistance {
            d,
            chol,
            means: Vec::new(),
        };
        out.means = means
            .into_iter()
            .flatten()
            .map(|m| out.whiten(m.iter().copied()))
            .collect();
        Some(out)
    }

    /// `L⁻¹ x` by forward substitution.
    fn whiten(&self, x: impl Iterator<Item = f64>) -> Vec<f64> {
        let d = self.d;
        let mut z: Vec<f64> = x.collect();
        for a in 0..d {
            let row = &self.chol[a * d..a * d + a];
            let s: f64 = row.iter().zip(&z[..a]).map(|(l, v)| l * v).sum();
            z[a] = (z[a] - s) / self.chol[a * d + a];
        }
        z
    }

    /// The squared distance of a window to the nearest class mean, per dimension.
    pub fn nearest(&self, window: &[f32]) -> f64 {
        let z = self.whiten(window.iter().map(|&v| v as f64));
        self.means
            .iter()
            .map(|m| m.iter().zip(&z).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
            / self.d as f64
    }
}

/// The lower Cholesky factor of a symmetric positive definite matrix whose lower triangle is
/// given; `None` when it is not positive definite.
fn cholesky(a: &[f64], d: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * d + k] * l[j * d + k]).sum();
            if i == j {
                let v = a[i * d + i] - s;
                if v <= 0.0 || !v.is_finite() {
                    return None;
                }
                l[i * d + i] = v.sqrt();
            } else {
                l[i * d + j] = (a[i * d + j] - s) / l[j * d + j];
            }
        }
    }
    Some(l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_class_is_near_and_a_far_window_is_far() {
        // Two classes in 2-D, around (0, 0) and (10, 0), spread 1 along x and 0.1 along y.
        let mut w = Windows::new(1, 2);
        for i in 0..200 {
            let (l, cx) = if i % 2 == 0 { (0, 0.0) } else { (1, 10.0) };
            let t = (i as f32 * 0.37).sin();
            w.data.extend([cx + t, 0.1 * (i as f32 * 1.3).cos()]);
            w.labels.push(l);
            w.episodes.push(0);
            w.starts.push(0);
        }
        let f = FeatureDistance::fit(&w, 2).unwrap();
        let near = f.nearest(&[10.2, 0.0]);
        // 0.5 off along y is 5 standard deviations; 2 along x only 2-3.
        let off_y = f.nearest(&[0.0, 0.5]);
        let off_x = f.nearest(&[2.0, 0.0]);
        assert!(near < 0.1, "{near}");
        assert!(off_y > off_x && off_x > near, "{near} {off_x} {off_y}");
    }
}
