//! The paper's low-pass filter (§II-B): a Butterworth filter applied forward and backward
//! (zero phase), as `scipy.signal.sosfiltfilt` does.

use sci_rs::signal::filter::design::{
    butter_dyn, DigitalFilter, FilterBandType, FilterOutputType, Sos,
};
use sci_rs::signal::filter::{sosfilt_dyn, sosfilt_zi_dyn};
use serde::{Deserialize, Serialize};

use crate::RecognitionError;

/// A zero-phase Butterworth low-pass filter.
///
/// Only the design (cutoff, order, rate) is stored; the second-order sections are recomputed
/// on load, so a model file holds three numbers, not coefficients that could drift.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "LowPassSpec", into = "LowPassSpec")]
pub struct LowPass {
    spec: LowPassSpec,
    sos: Vec<Sos<f64>>,
}

/// The design of a [`LowPass`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LowPassSpec {
    /// Cutoff frequency in Hz.
    pub cutoff_hz: f64,
    /// Filter order (applied twice: forward and backward).
    pub order: usize,
    /// Sample rate in Hz.
    pub rate_hz: f64,
}

impl TryFrom<LowPassSpec> for LowPass {
    type Error = RecognitionError;
    fn try_from(spec: LowPassSpec) -> Result<Self, Self::Error> {
        LowPass::new(spec.cutoff_hz, spec.order, spec.rate_hz)
    }
}

impl From<LowPass> for LowPassSpec {
    fn from(f: LowPass) -> Self {
        f.spec
    }
}

impl LowPass {
    pub fn new(cutoff_hz: f64, order: usize, rate_hz: f64) -> Result<Self, RecognitionError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(RecognitionError::setting(
                "rate_hz",
                rate_hz,
                "the sample rate must be a positive number of Hz",
            ));
        }
        let nyquist = rate_hz / 2.0;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist) {
            return Err(RecognitionError::setting(
                "filter",
                cutoff_hz,
                format!(
                    "the cutoff must be between 0 and the Nyquist frequency {nyquist} Hz \
                     (half the sample rate {rate_hz} Hz)"
                ),
            ));
        }
        if !(1..=8).contains(&order) {
            return Err(RecognitionError::setting(
                "filter_order",
                order,
                "the filter order must be 1 to 8",
            ));
        }
        let design = butter_dyn(
            order,
            vec![cutoff_hz],
            Some(FilterBandType::Lowpass),
            Some(false),
            Some(FilterOutputType::Sos),
            Some(rate_hz),
        );
        let DigitalFilter::Sos(sos) = design else {
            unreachable!("butter_dyn returns the requested SOS form")
        };
        Ok(LowPass {
            spec: LowPassSpec {
                cutoff_hz,
                order,
                rate_hz,
            },
            sos: sos.sos,
        })
    }

    pub fn spec(&self) -> LowPassSpec {
        self.spec
    }

    /// The second-order sections `[b0, b1, b2, a0, a1, a2]`, as scipy's `output="sos"`.
    pub fn sos(&self) -> Vec<[f64; 6]> {
        self.sos
            .iter()
            .map(|s| [s.b[0], s.b[1], s.b[2], s.a[0], s.a[1], s.a[2]])
            .collect()
    }

    /// Number of samples of odd extension at each end: scipy's default `3 * ntaps`, shortened
    /// to `len - 1` for short signals (where scipy would refuse), so that short windows still
    /// filter.
    pub fn pad_len(&self, len: usize) -> usize {
        let n = self.sos.len();
        let bzeros = self.sos.iter().filter(|s| s.b[2] == 0.0).count();
        let azeros = self.sos.iter().filter(|s| s.a[2] == 0.0).count();
        let ntaps = 2 * n + 1 - bzeros.min(azeros);
        (3 * ntaps).min(len.saturating_sub(1))
    }

    /// Zero-phase filtering of `x`: `scipy.signal.sosfiltfilt(sos, x, padtype="odd",
    /// padlen=self.pad_len(len(x)))`.
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        let len = x.len();
        if len < 2 {
            return x.to_vec();
        }
        let edge = self.pad_len(len);
        // Odd extension: reflect about the end points so the filter starts and ends smoothly.
        let mut ext = Vec::with_capacity(len + 2 * edge);
        ext.extend((1..=edge).rev().map(|i| 2.0 * x[0] - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=edge).map(|i| 2.0 * x[len - 1] - x[len - 1 - i]));

        let mut zi = self.sos.clone();
        sosfilt_zi_dyn::<f64, _, Sos<f64>>(zi.iter_mut());
        let scaled = |v: f64| {
            let mut s = zi.clone();
            for sec in &mut s {
                sec.zi0 *= v;
                sec.zi1 *= v;
            }
            s
        };
        let forward = sosfilt_dyn(ext.iter(), &mut scaled(ext[0]));
        let last = *forward.last().expect("non-empty");
        let mut backward = sosfilt_dyn(forward.iter().rev(), &mut scaled(last));
        backward.reverse();
        backward[edge..edge + len].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(n: usize) -> Vec<f64> {
        (0..n)
            .map(|t| {
                let t = t as f64;
                (0.3 * t).sin() + 0.5 * (2.1 * t).cos() + 0.01 * t
            })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    // Reference values from scipy 1.x:
    //   t = np.arange(40); x = np.sin(0.3*t) + 0.5*np.cos(2.1*t) + 0.01*t
    //   sos = butter(4, 2.0, fs=10, output="sos"); y = sosfiltfilt(sos, x)
    //   y[[0, 1, 5, 17, 38, 39]]
    #[test]
    fn matches_scipy_order4_cutoff2() {
        let f = LowPass::new(2.0, 4, 10.0).unwrap();
        let sos = f.sos();
        let expect_sos = [
            [
                0.046582906636443676,
                0.09316581327288735,
                0.046582906636443676,
                1.0,
                -0.32897567737095285,
                0.06458765491644297,
            ],
            [1.0, 2.0, 1.0, 1.0, -0.4531195206523847, 0.4663255707632367],
        ];
        for (s, e) in sos.iter().zip(&expect_sos) {
            for k in 0..6 {
                assert!((s[k] - e[k]).abs() < 1e-10, "sos {s:?} vs {e:?}");
            }
        }
        let y = f.filtfilt(&signal(40));
        let expect = [
            0.499511914565,
            0.374742004596,
            1.08904915959,
            -0.756300129411,
            -0.460764843956,
            0.116019672656,
        ];
        for (&i, &e) in [0usize, 1, 5, 17, 38, 39].iter().zip(&expect) {
            assert!(close(y[i], e), "y[{i}] = {} vs scipy {e}", y[i]);
        }
    }

    //   sos = butter(2, 1.0, fs=10, output="sos"); sosfiltfilt(sos, x)[[0, 1, 5, 17, 38, 39]]
    #[test]
    fn matches_scipy_order2_cutoff1() {
        let y = LowPass::new(1.0, 2, 10.0).unwrap().filtfilt(&signal(40));
        let expect = [
            0.500759153271,
            0.570254706179,
            0.961273828826,
            -0.714756432123,
            -0.19903252238,
            0.108922418602,
        ];
        for (&i, &e) in [0usize, 1, 5, 17, 38, 39].iter().zip(&expect) {
            assert!(close(y[i], e), "y[{i}] = {} vs scipy {e}", y[i]);
        }
    }

    //   sosfiltfilt(butter(4, 2.0, fs=10, output="sos"), x[:8], padlen=7)
    #[test]
    fn short_signals_pad_to_len_minus_one_like_scipy() {
        let f = LowPass::new(2.0, 4, 10.0).unwrap();
        assert_eq!(f.pad_len(8), 7);
        assert_eq!(f.pad_len(100), 15);
        let y = f.filtfilt(&signal(8));
        let expect = [
            0.505563890534,
            0.36762870332,
            0.44365604236,
            0.731355661712,
            1.03581405152,
            1.15533260454,
            0.999981541907,
            0.647487086764,
        ];
        for (a, e) in y.iter().zip(&expect) {
            assert!(close(*a, *e), "{a} vs scipy {e}");
        }
    }

    #[test]
    fn rejects_cutoff_above_nyquist() {
        let e = LowPass::new(6.0, 4, 10.0).unwrap_err().to_string();
        assert!(e.contains("Nyquist"), "{e}");
        assert!(LowPass::new(1.0, 0, 10.0).is_err());
    }

    #[test]
    fn constant_passes_unchanged() {
        let y = LowPass::new(1.5, 3, 10.0).unwrap().filtfilt(&[2.5; 30]);
        assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-12));
    }
}
