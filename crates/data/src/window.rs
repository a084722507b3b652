use crate::{DataError, Episode};

/// A batch of windows `S_w` of `w` consecutive states of `c` channels (paper §II-C), each
/// labelled with its episode's class.
///
/// Values are `f32`, laid out `[window][step][channel]`: a window's slice is both the
/// sequence an LSTM or TCN reads and the flattened vector of size `w·n` that RF, SVM and FC-NN
/// read (the paper flattens the same way).
///
/// Every function that takes user data has a `try_` form returning a [`DataError`] that names
/// what is wrong; the plain forms panic with the same message, for callers whose shapes are
/// fixed by construction.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Windows {
    /// Window length `w`.
    pub w: usize,
    /// Channels per state.
    pub c: usize,
    /// `len() * w * c` values.
    pub data: Vec<f32>,
    /// Class index of each window.
    pub labels: Vec<usize>,
    /// Which episode (index in its dataset) each window came from.
    pub episodes: Vec<usize>,
    /// Start step of each window within its episode.
    pub starts: Vec<usize>,
}

/// Why `w` is not a window length.
fn window_length(w: usize) -> Result<(), DataError> {
    if w == 0 {
        return Err(DataError::Invalid(
            "window length 0: a window needs at least one state".into(),
        ));
    }
    Ok(())
}

/// `w × c`, or why that is not a window shape.
fn window_dim(w: usize, c: usize) -> Result<usize, DataError> {
    window_length(w)?;
    if c == 0 {
        return Err(DataError::Invalid(
            "0 channels: a window needs at least one channel".into(),
        ));
    }
    w.checked_mul(c).ok_or_else(|| {
        DataError::Invalid(format!(
            "window shape {w} × {c} overflows the address space"
        ))
    })
}

impl Windows {
    /// An empty batch of windows of `w` states of `c` channels. See [`Windows::try_new`] for a
    /// checked shape: this one accepts any, and the first push then fails.
    pub fn new(w: usize, c: usize) -> Self {
        Windows {
            w,
            c,
            ..Default::default()
        }
    }

    /// An empty batch, or an error when `w` or `c` is 0 or `w × c` overflows.
    pub fn try_new(w: usize, c: usize) -> Result<Self, DataError> {
        window_dim(w, c)?;
        Ok(Windows::new(w, c))
    }

    /// Number of windows that an episode of `len` states yields: `z - w + 1` at stride 1,
    /// `floor((len - w) / stride) + 1` in general, 0 when it is shorter than `w`.
    ///
    /// Panics if `w` or `stride` is 0; see [`Windows::try_count`].
    pub fn count(len: usize, w: usize, stride: usize) -> usize {
        Self::try_count(len, w, stride).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`Windows::count`], or an error when `w` or `stride` is 0.
    pub fn try_count(len: usize, w: usize, stride: usize) -> Result<usize, DataError> {
        window_length(w)?;
        if stride == 0 {
            return Err(DataError::Invalid(
                "window stride 0: windows must advance by at least one step".into(),
            ));
        }
        Ok(if len < w { 0 } else { (len - w) / stride + 1 })
    }

    /// All windows of an (already preprocessed) episode, every `stride` steps.
    ///
    /// Panics where [`Windows::try_from_episode`] returns an error.
    pub fn from_episode(ep: &Episode, w: usize, stride: usize, label: usize, index: usize) -> Self {
        Self::try_from_episode(ep, w, stride, label, index).unwrap_or_else(|e| panic!("{e}"))
    }

    /// All windows of an episode, or an error for a window length or stride of 0 or a
    /// malformed episode.
    pub fn try_from_episode(
        ep: &Episode,
        w: usize,
        stride: usize,
        label: usize,
        index: usize,
    ) -> Result<Self, DataError> {
        let mut out = Windows::try_new(w, ep.n_channels)?;
        out.try_push_episode(ep, stride, label, index)?;
        Ok(out)
    }

    /// Appends the windows of an episode whose channels match this batch.
    ///
    /// Panics where [`Windows::try_push_episode`] returns an error.
    pub fn push_episode(&mut self, ep: &Episode, stride: usize, label: usize, index: usize) {
        self.try_push_episode(ep, stride, label, index)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Appends the windows of an episode, or (appending nothing) an error when its channels
    /// differ from this batch's, the episode is malformed, or the shape or stride is 0.
    pub fn try_push_episode(
        &mut self,
        ep: &Episode,
        stride: usize,
        label: usize,
        index: usize,
    ) -> Result<(), DataError> {
        ep.check()?;
        if ep.n_channels != self.c {
            return Err(DataError::Invalid(format!(
                "episode `{}` has {} channels, the windows {}",
                ep.id, ep.n_channels, self.c
            )));
        }
        let d = window_dim(self.w, self.c)?;
        let n = Self::try_count(ep.len(), self.w, stride)?;
        let total = n.checked_mul(d).ok_or_else(|| {
            DataError::Invalid(format!(
                "episode `{}`: {n} windows of {d} values overflow the address space",
                ep.id
            ))
        })?;
        self.data.reserve(total);
        for k in 0..n {
            let start = k * stride;
            let vals = &ep.values[start * self.c..start * self.c + d];
            self.data.extend(vals.iter().map(|&v| v as f32));
            self.labels.push(label);
            self.episodes.push(index);
            self.starts.push(start);
        }
        Ok(())
    }

    /// Appends one window given as `w * c` values.
    ///
    /// Panics where [`Windows::try_push`] returns an error.
    pub fn push(&mut self, values: &[f32], label: usize, episode: usize, start: usize) {
        self.try_push(values, label, episode, start)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Appends one window, or (appending nothing) an error when it does not hold `w × c`
    /// values or the shape has a 0.
    pub fn try_push(
        &mut self,
        values: &[f32],
        label: usize,
        episode: usize,
        start: usize,
    ) -> Result<(), DataError> {
        let d = window_dim(self.w, self.c)?;
        if values.len() != d {
            return Err(DataError::Invalid(format!(
                "window has {} values, expected w × c = {} × {} = {d}",
                values.len(),
                self.w,
                self.c
            )));
        }
        self.data.extend_from_slice(values);
        self.labels.push(label);
        self.episodes.push(episode);
        self.starts.push(start);
        Ok(())
    }

    /// Checks what the public fields must agree on: a shape without 0, `len() × w × c` values,
    /// and one episode and start per label. Models check their input with it.
    pub fn validate(&self) -> Result<(), DataError> {
        let d = window_dim(self.w, self.c)?;
        let n = self.labels.len();
        if self.episodes.len() != n || self.starts.len() != n {
            return Err(DataError::Invalid(format!(
                "windows have {n} labels but {} episode indices and {} starts",
                self.episodes.len(),
                self.starts.len()
            )));
        }
        if n.checked_mul(d) != Some(self.data.len()) {
            return Err(DataError::Invalid(format!(
                "windows hold {} values, expected {n} windows × {} × {} = {}",
                self.data.len(),
                self.w,
                self.c,
                n.saturating_mul(d)
            )));
        }
        Ok(())
    }

    /// An error naming the first NaN or infinite value (window, its episode and start, step,
    /// channel); callers add what to do about it.
    pub fn check_finite(&self) -> Result<(), DataError> {
        let Some(i) = self.data.iter().position(|v| !v.is_finite()) else {
            return Ok(());
        };
        // `max(1)`: an inconsistent batch still gets a message rather than a division by 0.
        let (d, c) = (self.dim().max(1), self.c.max(1));
        let k = i / d;
        let field = |v: &[usize]| v.get(k).map_or("?".to_string(), usize::to_string);
        Err(DataError::Invalid(format!(
            "window {k} (episode {}, start {}) has a NaN or infinite value ({}) at step {}, channel {}",
            field(&self.episodes),
            field(&self.starts),
            self.data[i],
            (i % d) / c,
            i % c
        )))
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Number of features of a flattened window, `w * c`.
    pub fn dim(&self) -> usize {
        self.w * self.c
    }

    /// The flattened window `i` (panics, like slice indexing, if `i >= len()`).
    pub fn get(&self, i: usize) -> &[f32] {
        let d = self.dim();
        &self.data[i * d..(i + 1) * d]
    }

    /// The windows at `indices`, in that order (panics, like slice indexing, for an index
    /// `>= len()`).
    pub fn select(&self, indices: &[usize]) -> Windows {
        let mut out = Windows::new(self.w, self.c);
        for &i in indices {
            out.push(
                self.get(i),
                self.labels[i],
                self.episodes[i],
                self.starts[i],
            );
        }
        out
    }

    /// Appends all windows of `other` (same shape).
    ///
    /// Panics where [`Windows::try_append`] returns an error.
    pub fn append(&mut self, other: &Windows) {
        self.try_append(other).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Appends all windows of `other`, or (appending nothing) an error when the shapes differ
    /// or `other` is inconsistent.
    pub fn try_append(&mut self, other: &Windows) -> Result<(), DataError> {
        if (self.w, self.c) != (other.w, other.c) {
            return Err(DataError::Invalid(format!(
                "window shapes differ: {} × {} and {} × {} (states × channels)",
                self.w, self.c, other.w, other.c
            )));
        }
        other.validate()?;
        self.data.extend_from_slice(&other.data);
        self.labels.extend_from_slice(&other.labels);
        self.episodes.extend_from_slice(&other.episodes);
        self.starts.extend_from_slice(&other.starts);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_z_minus_w_plus_one() {
        assert_eq!(Windows::count(100, 100, 1), 1);
        assert_eq!(Windows::count(100, 75, 1), 26);
        assert_eq!(Windows::count(99, 100, 1), 0);
        assert_eq!(Windows::count(379, 100, 10), 28);
        assert_eq!(Windows::count(100, 10, 7), 13);
    }

    #[test]
    fn windows_hold_consecutive_states() {
        let ep = Episode::new("e", "x", 2, (0..10).map(f64::from).collect());
        let w = Windows::from_episode(&ep, 3, 1, 4, 7);
        assert_eq!(w.len(), 3);
        assert_eq!(w.get(0), &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(w.get(2), &[4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!(w.labels, vec![4; 3]);
        assert_eq!(w.episodes, vec![7; 3]);
        assert_eq!(w.starts, vec![0, 1, 2]);
        let s = w.select(&[2, 0]);
        assert_eq!(s.get(0), w.get(2));
    }
    #[test]
    fn bad_shapes_are_errors_that_name_the_problem() {
        let msg = |r: Result<usize, DataError>| r.unwrap_err().to_string();
        assert!(msg(Windows::try_count(10, 0, 1)).contains("window length 0"));
        assert!(msg(Windows::try_count(10, 3, 0)).contains("stride 0"));
        assert!(Windows::try_new(0, 2)
            .unwrap_err()
            .to_string()
            .contains("window length 0"));
        assert!(Windows::try_new(2, 0)
            .unwrap_err()
            .to_string()
            .contains("0 channels"));
        assert!(Windows::try_new(usize::MAX, 2)
            .unwrap_err()
            .to_string()
            .contains("overflows"));

        let mut w = Windows::try_new(50, 4).unwrap();
        let e = w.try_push(&[0.0; 37], 0, 0, 0).unwrap_err().to_string();
        assert!(e.contains("37 values") && e.contains("50 × 4 = 200"), "{e}");
        assert!(w.is_empty() && w.data.is_empty());

        let ep = Episode::new("e3", "x", 2, vec![0.0; 20]);
        let e = w.try_push_episode(&ep, 1, 0, 0).unwrap_err().to_string();
        assert!(e.contains("`e3` has 2 channels, the windows 4"), "{e}");
        let e = Windows::try_from_episode(&ep, 3, 0, 0, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("stride 0"), "{e}");
        let mut bad = ep.clone();
        bad.values.pop();
        let e = Windows::try_from_episode(&bad, 3, 1, 0, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("19 values, not whole states of 2"), "{e}");

        let e = w.try_append(&Windows::new(30, 4)).unwrap_err().to_string();
        assert!(e.contains("50 × 4 and 30 × 4"), "{e}");
        let mut inconsistent = Windows::new(50, 4);
        inconsistent.labels.push(0);
        let e = inconsistent.validate().unwrap_err().to_string();
        assert!(e.contains("1 labels but 0 episode indices"), "{e}");
        inconsistent.episodes.push(0);
        inconsistent.starts.push(0);
        let e = inconsistent.validate().unwrap_err().to_string();
        assert!(
            e.contains("hold 0 values, expected 1 windows × 50 × 4 = 200"),
            "{e}"
        );
        assert!(w.try_append(&inconsistent).is_err() && w.is_empty());
    }

    #[test]
    fn the_first_non_finite_value_is_located() {
        let mut w = Windows::new(2, 3);
        w.push(&[0.0; 6], 0, 4, 0);
        w.push(&[0.0, 0.0, 0.0, 0.0, f32::NAN, 0.0], 0, 4, 1);
        assert!(Windows::new(2, 3).check_finite().is_ok());
        let e = w.check_finite().unwrap_err().to_string();
        assert!(
            e.contains("window 1 (episode 4, start 1)") && e.contains("(NaN) at step 1, channel 1"),
            "{e}"
        );
    }

    #[test]
    #[should_panic(expected = "window has 1 values, expected w × c = 2 × 1 = 2")]
    fn plain_forms_panic_with_the_same_message() {
        Windows::new(2, 1).push(&[1.0], 0, 0, 0);
    }
}
