use crate::Episode;

/// A batch of windows `S_w` of `w` consecutive states of `c` channels (paper §II-C), each
/// labelled with its episode's class.
///
/// Values are `f32`, laid out `[window][step][channel]`: a window's slice is both the
/// sequence an LSTM or TCN reads and the flattened vector of size `w·n` that RF, SVM and FC-NN
/// read (the paper flattens the same way).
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

impl Windows {
    pub fn new(w: usize, c: usize) -> Self {
        Windows {
            w,
            c,
            ..Default::default()
        }
    }

    /// Number of windows that an episode of `len` states yields: `z - w + 1` at stride 1,
    /// `floor((len - w) / stride) + 1` in general, 0 when it is shorter than `w`.
    pub fn count(len: usize, w: usize, stride: usize) -> usize {
        assert!(w > 0 && stride > 0);
        if len < w {
            0
        } else {
            (len - w) / stride + 1
        }
    }

    /// All windows of an (already preprocessed) episode, every `stride` steps.
    pub fn from_episode(ep: &Episode, w: usize, stride: usize, label: usize, index: usize) -> Self {
        let mut out = Windows::new(w, ep.n_channels);
        out.push_episode(ep, stride, label, index);
        out
    }

    /// Appends the windows of an episode whose channels match this batch.
    pub fn push_episode(&mut self, ep: &Episode, stride: usize, label: usize, index: usize) {
        assert_eq!(
            ep.n_channels, self.c,
            "episode channels differ from the window batch"
        );
        let n = Self::count(ep.len(), self.w, stride);
        self.data.reserve(n * self.w * self.c);
        for k in 0..n {
            let start = k * stride;
            let vals = &ep.values[start * self.c..(start + self.w) * self.c];
            self.data.extend(vals.iter().map(|&v| v as f32));
            self.labels.push(label);
            self.episodes.push(index);
            self.starts.push(start);
        }
    }

    /// Appends one window given as `w * c` values.
    pub fn push(&mut self, values: &[f32], label: usize, episode: usize, start: usize) {
        assert_eq!(values.len(), self.w * self.c, "window has the wrong size");
        self.data.extend_from_slice(values);
        self.labels.push(label);
        self.episodes.push(episode);
        self.starts.push(start);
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

    /// The flattened window `i`.
    pub fn get(&self, i: usize) -> &[f32] {
        let d = self.dim();
        &self.data[i * d..(i + 1) * d]
    }

    /// The windows at `indices`, in that order.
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
    pub fn append(&mut self, other: &Windows) {
        assert_eq!((self.w, self.c), (other.w, other.c), "window shapes differ");
        self.data.extend_from_slice(&other.data);
        self.labels.extend_from_slice(&other.labels);
        self.episodes.extend_from_slice(&other.episodes);
        self.starts.extend_from_slice(&other.starts);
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
}
