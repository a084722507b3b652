//! Random Forest (Breiman 2001) with scikit-learn's `RandomForestClassifier` semantics.
//!
//! Each tree is grown on a bootstrap sample with exact, sorting-based best splits under the Gini
//! criterion, drawing a random subset of the features at every node. Trees are grown in
//! parallel with rayon; each tree's random stream is derived from the seed and its index only,
//! so the forest does not depend on the number of threads.

use proprio_data::Windows;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{assert_input_shape, Classifier, ModelError, Trainer, TrainingSet};

/// How many features each split considers (scikit-learn's `max_features`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MaxFeatures {
    /// `floor(sqrt(n_features))`, at least 1: scikit-learn's classifier default.
    Sqrt,
    /// `floor(log2(n_features))`, at least 1.
    Log2,
    /// Every feature (bagged trees).
    All,
    /// A fixed number of features (at most `n_features`).
    Count(usize),
    /// A fraction in `(0, 1]` of the features, `floor(f * n_features)`, at least 1.
    Fraction(f64),
}

impl std::str::FromStr for MaxFeatures {
    type Err = String;
    /// `sqrt`, `log2`, `all`, a count (`12`) or a fraction (`0.3`).
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        match s {
            "sqrt" => Ok(MaxFeatures::Sqrt),
            "log2" => Ok(MaxFeatures::Log2),
            "all" => Ok(MaxFeatures::All),
            _ => {
                if let Ok(n) = s.parse::<usize>() {
                    return Ok(MaxFeatures::Count(n));
                }
                match s.parse::<f64>() {
                    Ok(f) if f > 0.0 && f <= 1.0 => Ok(MaxFeatures::Fraction(f)),
                    _ => Err(format!(
                        "max features `{s}`: expected sqrt, log2, all, a count or a fraction in (0, 1]"
                    )),
                }
            }
        }
    }
}

impl std::fmt::Display for MaxFeatures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MaxFeatures::Sqrt => f.write_str("sqrt"),
            MaxFeatures::Log2 => f.write_str("log2"),
            MaxFeatures::All => f.write_str("all"),
            MaxFeatures::Count(n) => write!(f, "{n}"),
            MaxFeatures::Fraction(x) => write!(f, "{x}"),
        }
    }
}

impl MaxFeatures {
    /// The number of features for `n_features` inputs.
    fn resolve(self, n_features: usize) -> Result<usize, ModelError> {
        let k = match self {
            MaxFeatures::Sqrt => (n_features as f64).sqrt() as usize,
            MaxFeatures::Log2 => (n_features as f64).log2() as usize,
            MaxFeatures::All => n_features,
            MaxFeatures::Count(k) => {
                if k > n_features {
                    return Err(ModelError::InvalidParams(format!(
                        "max_features = Count({k}) exceeds the {n_features} features of the windows"
                    )));
                }
                k
            }
            MaxFeatures::Fraction(f) => (f * n_features as f64) as usize,
        };
        Ok(k.clamp(1, n_features.max(1)))
    }
}

/// Unchecked hyper-parameters of a [`RandomForest`]; [`RandomForestParams::check`] validates them.
///
/// Defaults are scikit-learn's `RandomForestClassifier` defaults:
///
/// | parameter | default |
/// | --- | --- |
/// | `n_trees` | 100 |
/// | `max_depth` | `None` (grow until pure or too small) |
/// | `min_samples_split` | 2 |
/// | `min_samples_leaf` | 1 |
/// | `max_features` | [`MaxFeatures::Sqrt`] |
/// | `bootstrap` | `true` |
///
/// Splits use the Gini impurity; probabilities are the mean over trees of each leaf's weighted
/// class fractions. Training runs on the current rayon thread pool.
///
/// Class weights (`--class-weight balanced`) act as scikit-learn ≥ 1.7's sample weights: with
/// bootstrap, each tree draws windows with probability proportional to their class weight (a
/// balanced bootstrap); without it, they weigh the Gini impurity and the leaf fractions.
///
/// ```
/// use proprio_data::Windows;
/// use proprio_models::{Classifier, MaxFeatures, RandomForest, Trainer, TrainingSet};
///
/// let params = RandomForest::params();
/// assert_eq!(params.get_n_trees(), 100);
/// assert_eq!(params.get_max_depth(), None);
/// assert_eq!(params.get_min_samples_split(), 2);
/// assert_eq!(params.get_min_samples_leaf(), 1);
/// assert_eq!(params.get_max_features(), MaxFeatures::Sqrt);
/// assert!(params.get_bootstrap());
///
/// // Two classes of one-step, one-channel windows: x < 0 and x > 0.
/// let mut windows = Windows::new(1, 1);
/// for i in 0..20 {
///     let x = i as f32 - 9.5;
///     windows.push(&[x], usize::from(x > 0.0), i, 0);
/// }
/// let trainer = RandomForest::params().n_trees(10).check().unwrap();
/// let data = TrainingSet { windows: &windows, n_classes: 2, class_weight: None, seed: 0 };
/// let model = trainer.fit(&data).unwrap();
/// assert_eq!(model.score(&windows), 1.0);
/// assert!(RandomForest::params().n_trees(0).check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RandomForestParams {
    n_trees: usize,
    max_depth: Option<usize>,
    min_samples_split: usize,
    min_samples_leaf: usize,
    max_features: MaxFeatures,
    bootstrap: bool,
}

impl Default for RandomForestParams {
    fn default() -> Self {
        RandomForestParams {
            n_trees: 100,
            max_depth: None,
            min_samples_split: 2,
            min_samples_leaf: 1,
            max_features: MaxFeatures::Sqrt,
            bootstrap: true,
        }
    }
}

impl RandomForestParams {
    /// Number of trees (`n_estimators`), at least 1.
    pub fn n_trees(mut self, n: usize) -> Self {
        self.n_trees = n;
        self
    }
    /// Maximum depth of a tree (`None`: unlimited), at least 1 when set.
    pub fn max_depth(mut self, depth: Option<usize>) -> Self {
        self.max_depth = depth;
        self
    }
    /// Fewest samples a node needs to be split, at least 2.
    pub fn min_samples_split(mut self, n: usize) -> Self {
        self.min_samples_split = n;
        self
    }
    /// Fewest samples in a leaf, at least 1.
    pub fn min_samples_leaf(mut self, n: usize) -> Self {
        self.min_samples_leaf = n;
        self
    }
    /// Features considered per split.
    pub fn max_features(mut self, m: MaxFeatures) -> Self {
        self.max_features = m;
        self
    }
    /// Whether each tree sees a bootstrap sample (`false`: every window once).
    pub fn bootstrap(mut self, b: bool) -> Self {
        self.bootstrap = b;
        self
    }

    /// See [`RandomForestParams::n_trees`].
    pub fn get_n_trees(&self) -> usize {
        self.n_trees
    }
    /// See [`RandomForestParams::max_depth`].
    pub fn get_max_depth(&self) -> Option<usize> {
        self.max_depth
    }
    /// See [`RandomForestParams::min_samples_split`].
    pub fn get_min_samples_split(&self) -> usize {
        self.min_samples_split
    }
    /// See [`RandomForestParams::min_samples_leaf`].
    pub fn get_min_samples_leaf(&self) -> usize {
        self.min_samples_leaf
    }
    /// See [`RandomForestParams::max_features`].
    pub fn get_max_features(&self) -> MaxFeatures {
        self.max_features
    }
    /// See [`RandomForestParams::bootstrap`].
    pub fn get_bootstrap(&self) -> bool {
        self.bootstrap
    }

    /// Validates the parameters; the error names the offending parameter.
    pub fn check(self) -> Result<RandomForestValidParams, ModelError> {
        let bad = |m: String| Err(ModelError::InvalidParams(m));
        if self.n_trees == 0 {
            return bad("n_trees must be at least 1, got 0".into());
        }
        if self.max_depth == Some(0) {
            return bad("max_depth must be at least 1 (or None for unlimited), got 0".into());
        }
        if self.min_samples_split < 2 {
            return bad(format!(
                "min_samples_split must be at least 2, got {}",
                self.min_samples_split
            ));
        }
        if self.min_samples_leaf == 0 {
            return bad("min_samples_leaf must be at least 1, got 0".into());
        }
        match self.max_features {
            MaxFeatures::Count(0) => {
                return bad("max_features = Count(0): must be at least 1".into())
            }
            MaxFeatures::Fraction(f) if !(f > 0.0 && f <= 1.0) => {
                return bad(format!("max_features = Fraction({f}): must be in (0, 1]"))
            }
            _ => {}
        }
        Ok(RandomForestValidParams(self))
    }
}

/// Validated [`RandomForestParams`]: a [`Trainer`] of kind `"rf"`.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomForestValidParams(RandomForestParams);

impl RandomForestValidParams {
    /// The validated parameters.
    pub fn params(&self) -> &RandomForestParams {
        &self.0
    }

    /// Fits a forest; [`Trainer::fit`] boxes the result.
    pub fn fit_forest(&self, data: &TrainingSet<'_>) -> Result<RandomForest, ModelError> {
        data.validate()?;
        let p = &self.0;
        let win = data.windows;
        let n = win.len();
        let d = win.dim();
        if d == 0 {
            return Err(ModelError::Data("windows have no features".into()));
        }
        if n > u32::MAX as usize || d > u32::MAX as usize - 2 {
            return Err(ModelError::Data(
                "too many windows or features for the forest".into(),
            ));
        }
        if data.n_classes > u32::MAX as usize {
            return Err(ModelError::Data("too many classes".into()));
        }
        let max_features = p.max_features.resolve(d)?;
        // Every window count fits 16-bit ranks up to 65,536 windows (at most that many distinct
        // values per feature); larger sets use 32-bit ranks.
        if n <= 1 << 16 {
            self.fit_ranked::<u16>(data, max_features)
        } else {
            self.fit_ranked::<u32>(data, max_features)
        }
    }

    fn fit_ranked<T: Rank>(
        &self,
        data: &TrainingSet<'_>,
        max_features: usize,
    ) -> Result<RandomForest, ModelError> {
        let p = &self.0;
        let win = data.windows;
        let (n, d) = (win.len(), win.dim());
        let ranked = rank_columns::<T>(&win.data, n, d);
        let labels: Vec<u32> = win.labels.iter().map(|&l| l as u32).collect();
        let class_weight: Vec<f64> = match data.class_weight {
            Some(cw) => cw.to_vec(),
            None => vec![1.0; data.n_classes],
        };
        let ctx = GrowContext {
            columns: &ranked.ranks,
            values: &ranked.values,
            offsets: &ranked.offsets,
            rank_bits: ranked.bits,
            labels: &labels,
            class_weight: &class_weight,
            n,
            n_classes: data.n_classes,
            max_features,
            max_depth: p.max_depth.unwrap_or(usize::MAX),
            min_samples_split: p.min_samples_split,
            min_samples_leaf: p.min_samples_leaf,
            bootstrap: p.bootstrap,
            weighted_draw: data
                .class_weight
                .map(|_| weighted_draw(&labels, &class_weight, data.n_classes)),
        };
        // `collect` keeps tree order, and each tree depends on (seed, index) alone.
        let trees: Vec<Tree> = (0..p.n_trees)
            .into_par_iter()
            .map_init(
                || Workspace::new(n, d, data.n_classes),
                |ws, t| {
                    let mut rng = ChaCha8Rng::seed_from_u64(data.seed);
                    rng.set_stream(t as u64);
                    grow_tree(&ctx, ws, &mut rng)
                },
            )
            .collect();
        Ok(RandomForest {
            n_classes: data.n_classes,
            w: win.w,
            c: win.c,
            trees,
        })
    }
}

impl Trainer for RandomForestValidParams {
    fn kind(&self) -> &'static str {
        "rf"
    }
    fn fit(&self, data: &TrainingSet<'_>) -> Result<Box<dyn Classifier>, ModelError> {
        Ok(Box::new(self.fit_forest(data)?))
    }
}

/// Marks a leaf whose class fractions are stored in [`Tree::values`] at `left`.
const LEAF: u32 = u32::MAX;
/// Marks a pure leaf (one class, the usual case of fully grown trees): `left` is the class.
const PURE_LEAF: u32 = u32::MAX - 1;

/// One node: an internal node sends `x[feature] <= threshold` to `left`, others to `right`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Node {
    feature: u32,
    threshold: f32,
    left: u32,
    right: u32,
}

/// A tree in preorder: node 0 is the root and children come after their parent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Tree {
    nodes: Vec<Node>,
    /// Class fractions of the mixed leaves, `n_classes` per leaf.
    values: Vec<f32>,
}

/// A fitted Random Forest classifier (see [`RandomForestParams`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RandomForest {
    n_classes: usize,
    w: usize,
    c: usize,
    trees: Vec<Tree>,
}

/// Format version stored in front of the serialized forest.
const FORMAT_VERSION: u32 = 1;

impl RandomForest {
    /// Default (scikit-learn) hyper-parameters, to adjust and [`RandomForestParams::check`].
    pub fn params() -> RandomForestParams {
        RandomForestParams::default()
    }

    /// Number of trees.
    pub fn n_trees(&self) -> usize {
        self.trees.len()
    }

    /// Total number of nodes over all trees.
    pub fn n_nodes(&self) -> usize {
        self.trees.iter().map(|t| t.nodes.len()).sum()
    }

    /// Reads a forest written by [`Classifier::to_bytes`], checking that it is well formed (so
    /// that prediction cannot index out of bounds or loop).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let corrupt = |m: String| ModelError::Corrupt(format!("random forest: {m}"));
        let ((version, forest), rest): ((u32, RandomForest), _) =
            postcard::take_from_bytes(bytes).map_err(|e| corrupt(e.to_string()))?;
        if version != FORMAT_VERSION {
            return Err(corrupt(format!(
                "format version {version}, expected {FORMAT_VERSION}"
            )));
        }
        if !rest.is_empty() {
            return Err(corrupt(format!("{} trailing bytes", rest.len())));
        }
        forest.validate().map_err(corrupt)?;
        Ok(forest)
    }

    fn validate(&self) -> Result<(), String> {
        let d = self.w.checked_mul(self.c).ok_or("window shape overflows")?;
        if self.n_classes == 0 || d == 0 || self.trees.is_empty() {
            return Err("no classes, features or trees".into());
        }
        for (t, tree) in self.trees.iter().enumerate() {
            let n = tree.nodes.len();
            if n == 0 || tree.values.len() % self.n_classes != 0 {
                return Err(format!("tree {t} is malformed"));
            }
            for (i, node) in tree.nodes.iter().enumerate() {
                let ok = match node.feature {
                    LEAF => (node.left as usize + self.n_classes) <= tree.values.len(),
                    PURE_LEAF => (node.left as usize) < self.n_classes,
                    // Children after the parent: traversal always terminates.
                    f => {
                        (f as usize) < d
                            && !node.threshold.is_nan()
                            && (node.left as usize) > i
                            && (node.left as usize) < n
                            && (node.right as usize) > i
                            && (node.right as usize) < n
                    }
                };
                if !ok {
                    return Err(format!("tree {t}, node {i} is malformed"));
                }
            }
        }
        Ok(())
    }

    /// Adds the leaf distribution of `tree` for window `x` to `out`.
    #[inline]
    fn accumulate(&self, tree: &Tree, x: &[f32], out: &mut [f64]) {
        {
            let mut i = 0usize;
            loop {
                let node = &tree.nodes[i];
                match node.feature {
                    PURE_LEAF => {
                        out[node.left as usize] += 1.0;
                        break;
                    }
                    LEAF => {
                        let v = &tree.values[node.left as usize..][..self.n_classes];
                        for (o, &p) in out.iter_mut().zip(v) {
                            *o += f64::from(p);
                        }
                        break;
                    }
                    f => {
                        i = if x[f as usize] <= node.threshold {
                            node.left
                        } else {
                            node.right
                        } as usize;
                    }
                }
            }
        }
    }
}

impl Classifier for RandomForest {
    fn kind(&self) -> &'static str {
        "rf"
    }
    fn n_classes(&self) -> usize {
        self.n_classes
    }
    fn input_shape(&self) -> (usize, usize) {
        (self.w, self.c)
    }
    fn predict_proba(&self, windows: &Windows) -> Vec<f64> {
        assert_input_shape(self.kind(), self.input_shape(), windows);
        let m = self.n_classes;
        let d = windows.dim();
        let mut out = vec![0.0; windows.len() * m];
        // Chunks of windows amortise rayon's per-task cost; within a chunk, tree by tree, so
        // that a tree's nodes stay in cache while every window of the chunk walks it.
        const CHUNK: usize = 128;
        out.par_chunks_mut(CHUNK * m)
            .zip(windows.data.par_chunks(CHUNK * d))
            .for_each(|(o, x)| {
                for tree in &self.trees {
                    for (row, xw) in o.chunks_mut(m).zip(x.chunks(d)) {
                        self.accumulate(tree, xw, row);
                    }
                }
                for row in o.chunks_mut(m) {
                    // Normalising (rather than dividing by n_trees) absorbs f32 rounding of
                    // the stored fractions: rows sum to 1 to f64 precision.
                    let s: f64 = row.iter().sum();
                    row.iter_mut().for_each(|p| *p /= s);
                }
            });
        out
    }
    fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(&(FORMAT_VERSION, self)).expect("serializing to memory cannot fail")
    }
}

/// A feature's value as its rank among the feature's distinct training values: sorting and
/// comparing ranks is sorting and comparing values, in half the memory for 16-bit ranks (the
/// gather of a feature over a node's samples is the forest's bottleneck), and thresholds are
/// still computed from the exact values.
trait Rank: Copy + Send + Sync + TryFrom<usize> + 'static {
    fn get(self) -> u32;
}

impl Rank for u16 {
    #[inline]
    fn get(self) -> u32 {
        u32::from(self)
    }
}

impl Rank for u32 {
    #[inline]
    fn get(self) -> u32 {
        self
    }
}

/// Feature-major ranks: `ranks[f * n + i]` is the rank of feature `f` of window `i`, whose
/// value is `values[offsets[f] + rank]`.
struct Ranked<T> {
    ranks: Vec<T>,
    values: Vec<f32>,
    offsets: Vec<usize>,
    /// Bits needed by the largest rank.
    bits: u32,
}

fn rank_columns<T: Rank>(data: &[f32], n: usize, d: usize) -> Ranked<T> {
    let per_feature: Vec<(Vec<T>, Vec<f32>)> = (0..d)
        .into_par_iter()
        .map(|f| {
            let mut order: Vec<(f32, u32)> = (0..n).map(|i| (data[i * d + f], i as u32)).collect();
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            let mut ranks = vec![0usize; n];
            let mut values: Vec<f32> = Vec::new();
            for &(v, i) in &order {
                // `==`, not bits: -0.0 and 0.0 are one value, as for the comparisons of predict.
                if values.last() != Some(&v) {
                    values.push(v);
                }
                ranks[i as usize] = values.len() - 1;
            }
            let ranks = ranks
                .into_iter()
                .map(|r| {
                    T::try_from(r)
                        .ok()
                        .expect("rank type chosen by the window count")
                })
                .collect();
            (ranks, values)
        })
        .collect();
    let mut out = Ranked {
        ranks: Vec::with_capacity(n * d),
        values: Vec::new(),
        offsets: Vec::with_capacity(d),
        bits: 1,
    };
    for (ranks, values) in per_feature {
        out.ranks.extend_from_slice(&ranks);
        out.offsets.push(out.values.len());
        let max_rank = values.len().saturating_sub(1) as u32;
        out.bits = out.bits.max(32 - max_rank.leading_zeros());
        out.values.extend_from_slice(&values);
    }
    out
}

/// What every tree of one fit shares.
struct GrowContext<'a, T> {
    columns: &'a [T],
    values: &'a [f32],
    offsets: &'a [usize],
    rank_bits: u32,
    labels: &'a [u32],
    class_weight: &'a [f64],
    n: usize,
    n_classes: usize,
    max_features: usize,
    max_depth: usize,
    min_samples_split: usize,
    min_samples_leaf: usize,
    bootstrap: bool,
    /// With class weights: how the bootstrap draws windows.
    weighted_draw: Option<WeightedDraw>,
}

/// Buffers reused from node to node and tree to tree on one thread.
struct Workspace {
    /// Window weight in the current tree (bootstrap count, or class weight without bootstrap).
    weight: Vec<f64>,
    /// Windows of the current tree, grouped by node, in increasing order within a node (so
    /// that gathering a feature walks its column forwards, which is what keeps the gather
    /// cache- and prefetch-friendly).
    samples: Vec<u32>,
    /// Scratch for the stable partition of a node's samples and for the radix sort.
    tmp: Vec<u32>,
    scratch: Vec<u64>,
    /// Whether each window goes left at the node being split.
    goes_left: Vec<bool>,
    /// Sort keys of the feature being evaluated, and of the best one so far.
    keys: Vec<u64>,
    best_keys: Vec<u64>,
    features: Vec<u32>,
    counts: Vec<f64>,
    left: Vec<f64>,
    right: Vec<f64>,
}

impl Workspace {
    fn new(n: usize, d: usize, k: usize) -> Self {
        Workspace {
            weight: vec![0.0; n],
            samples: Vec::with_capacity(n),
            tmp: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n),
            goes_left: vec![false; n],
            keys: Vec::with_capacity(n),
            best_keys: Vec::with_capacity(n),
            features: (0..d as u32).collect(),
            counts: vec![0.0; k],
            left: vec![0.0; k],
            right: vec![0.0; k],
        }
    }
}

#[inline]
fn key_rank(key: u64) -> u32 {
    (key >> 32) as u32
}

#[inline]
fn key_sample(key: u64) -> usize {
    (key & 0xffff_ffff) as usize
}

/// A threshold strictly between `a < b` such that `a <= t < b` (scikit-learn takes the
/// midpoint, falling back to `a` when the midpoint rounds to `b`).
fn threshold_between(a: f32, b: f32) -> f32 {
    let mid = a + (b - a) / 2.0;
    if mid >= b || !mid.is_finite() {
        a
    } else {
        mid
    }
}

struct PendingNode {
    start: usize,
    end: usize,
    depth: usize,
    /// Index of the parent and whether this is its left child (`None` for the root).
    parent: Option<(usize, bool)>,
}

struct Split {
    feature: u32,
    threshold: f32,
    /// Number of the node's samples going left.
    pos: usize,
    proxy: f64,
}

/// The windows of each class and the cumulative probability of drawing each class in a
/// weighted bootstrap (class weight × window count, normalized).
type WeightedDraw = (Vec<Vec<u32>>, Vec<f64>);

fn weighted_draw(labels: &[u32], class_weight: &[f64], n_classes: usize) -> WeightedDraw {
    let mut members = vec![Vec::new(); n_classes];
    for (i, &l) in labels.iter().enumerate() {
        members[l as usize].push(i as u32);
    }
    let mass: Vec<f64> = (0..n_classes)
        .map(|c| class_weight[c] * members[c].len() as f64)
        .collect();
    let total: f64 = mass.iter().sum();
    let mut acc = 0.0;
    let cdf = mass
        .iter()
        .map(|m| {
            acc += m / total;
            acc
        })
        .collect();
    (members, cdf)
}

/// Each window's weight in one tree: its bootstrap count, or its class weight without
/// bootstrap.
fn draw_bootstrap<T>(ctx: &GrowContext<'_, T>, weight: &mut [f64], rng: &mut ChaCha8Rng) {
    let (n, k) = (ctx.n, ctx.n_classes);
    weight.iter_mut().for_each(|w| *w = 0.0);
    if !ctx.bootstrap {
        for (w, &l) in weight.iter_mut().zip(ctx.labels) {
            *w = ctx.class_weight[l as usize];
        }
        return;
    }
    match &ctx.weighted_draw {
        None => {
            for _ in 0..n {
                weight[rng.random_range(0..n)] += 1.0;
            }
        }
        // As scikit-learn (≥ 1.7): with sample weights the bootstrap draws windows with
        // probability proportional to their weight, and the tree weighs them by their count
        // alone. Drawing the class first, then a window of it, is the same distribution, since
        // all windows of a class weigh the same.
        Some((members, cdf)) => {
            for _ in 0..n {
                let u: f64 = rng.random();
                let c = cdf.partition_point(|&x| x <= u).min(k - 1);
                // Rounding can leave `u` past the last class of positive mass.
                let c = if members[c].is_empty() || ctx.class_weight[c] <= 0.0 {
                    (0..k)
                        .rposition(|j| !members[j].is_empty() && ctx.class_weight[j] > 0.0)
                        .unwrap_or(c)
                } else {
                    c
                };
                let of_class = &members[c];
                weight[of_class[rng.random_range(0..of_class.len())] as usize] += 1.0;
            }
        }
    }
}

fn grow_tree<T: Rank>(ctx: &GrowContext<'_, T>, ws: &mut Workspace, rng: &mut ChaCha8Rng) -> Tree {
    let n = ctx.n;
    let k = ctx.n_classes;
    draw_bootstrap(ctx, &mut ws.weight, rng);
    // The feature order is permuted in place by the draws: reset it, or a tree would depend on
    // the trees grown before it on the same thread.
    for (i, f) in ws.features.iter_mut().enumerate() {
        *f = i as u32;
    }
    ws.samples.clear();
    for i in 0..n {
        // As scikit-learn, windows of weight 0 (out of bag, or of a zero-weight class) are
        // not part of the tree at all: they count in no `min_samples_*`.
        if ws.weight[i] > 0.0 {
            ws.samples.push(i as u32);
        }
    }
    let mut tree = Tree {
        nodes: Vec::new(),
        values: Vec::new(),
    };
    let mut stack = vec![PendingNode {
        start: 0,
        end: ws.samples.len(),
        depth: 0,
        parent: None,
    }];
    if ws.samples.is_empty() {
        // Only zero-weight windows: a uniform leaf, so that probabilities stay defined.
        tree.nodes.push(Node {
            feature: LEAF,
            threshold: 0.0,
            left: 0,
            right: 0,
        });
        tree.values = vec![1.0 / k as f32; k];
        return tree;
    }
    while let Some(node) = stack.pop() {
        let id = tree.nodes.len();
        if let Some((parent, is_left)) = node.parent {
            let p = &mut tree.nodes[parent];
            if is_left {
                p.left = id as u32;
            } else {
                p.right = id as u32;
            }
        }
        ws.counts.iter_mut().for_each(|c| *c = 0.0);
        for &s in &ws.samples[node.start..node.end] {
            ws.counts[ctx.labels[s as usize] as usize] += ws.weight[s as usize];
        }
        let total: f64 = ws.counts.iter().sum();
        let sum_sq: f64 = ws.counts.iter().map(|c| c * c).sum();
        let impurity = 1.0 - sum_sq / (total * total);
        let m = node.end - node.start;
        let split = if m < ctx.min_samples_split
            || m < 2 * ctx.min_samples_leaf
            || node.depth >= ctx.max_depth
            || impurity <= f64::EPSILON
        {
            None
        } else {
            best_split(ctx, ws, rng, node.start, node.end, sum_sq, total)
        };
        match split {
            None => {
                let pure = ws.counts.iter().filter(|&&c| c > 0.0).count() == 1;
                let node = if pure {
                    let class = ws.counts.iter().position(|&c| c > 0.0).unwrap_or(0);
                    Node {
                        feature: PURE_LEAF,
                        threshold: 0.0,
                        left: class as u32,
                        right: 0,
                    }
                } else {
                    let offset = tree.values.len() as u32;
                    tree.values
                        .extend(ws.counts.iter().map(|&c| (c / total) as f32));
                    Node {
                        feature: LEAF,
                        threshold: 0.0,
                        left: offset,
                        right: 0,
                    }
                };
                tree.nodes.push(node);
            }
            Some(s) => {
                // Stable partition: left samples first, each side still in increasing order.
                for (p, &key) in ws.best_keys.iter().enumerate() {
                    ws.goes_left[key_sample(key)] = p < s.pos;
                }
                let node_samples = &mut ws.samples[node.start..node.end];
                ws.tmp.clear();
                ws.tmp
                    .extend(node_samples.iter().filter(|&&x| ws.goes_left[x as usize]));
                ws.tmp
                    .extend(node_samples.iter().filter(|&&x| !ws.goes_left[x as usize]));
                node_samples.copy_from_slice(&ws.tmp);
                tree.nodes.push(Node {
                    feature: s.feature,
                    threshold: s.threshold,
                    left: 0,
                    right: 0,
                });
                let mid = node.start + s.pos;
                // Right pushed first so that the left child is next: preorder layout.
                stack.push(PendingNode {
                    start: mid,
                    end: node.end,
                    depth: node.depth + 1,
                    parent: Some((id, false)),
                });
                stack.push(PendingNode {
                    start: node.start,
                    end: mid,
                    depth: node.depth + 1,
                    parent: Some((id, true)),
                });
            }
        }
    }
    tree
}

/// The best Gini split of `samples[start..end]` over randomly drawn features, scikit-learn's
/// `BestSplitter`: features are drawn without replacement until `max_features` non-constant
/// ones have been evaluated (constant features do not count), and the split maximises the
/// proxy `sum_k l_k² / W_l + sum_k r_k² / W_r` (equivalent to the weighted impurity decrease).
/// On return `ws.best_keys` holds the node's samples sorted by the chosen feature.
fn best_split<T: Rank>(
    ctx: &GrowContext<'_, T>,
    ws: &mut Workspace,
    rng: &mut ChaCha8Rng,
    start: usize,
    end: usize,
    node_sum_sq: f64,
    node_total: f64,
) -> Option<Split> {
    let n = ctx.n;
    let m = end - start;
    let msl = ctx.min_samples_leaf;
    let mut best: Option<Split> = None;
    let mut visited = 0;
    let mut remaining = ws.features.len();
    while remaining > 0 && visited < ctx.max_features {
        let j = rng.random_range(0..remaining);
        remaining -= 1;
        ws.features.swap(j, remaining);
        let f = ws.features[remaining];
        let column = &ctx.columns[f as usize * n..(f as usize + 1) * n];
        ws.keys.clear();
        ws.keys.extend(
            ws.samples[start..end]
                .iter()
                .map(|&s| (u64::from(column[s as usize].get()) << 32) | u64::from(s)),
        );
        sort_keys(&mut ws.keys, &mut ws.scratch, ctx.rank_bits);
        let lo = key_rank(ws.keys[0]);
        let hi = key_rank(ws.keys[m - 1]);
        if lo >= hi {
            continue; // constant in this node
        }
        visited += 1;
        ws.left.iter_mut().for_each(|c| *c = 0.0);
        ws.right.copy_from_slice(&ws.counts);
        let (mut sq_l, mut sq_r) = (0.0f64, node_sum_sq);
        let (mut w_l, mut w_r) = (0.0f64, node_total);
        let mut found: Option<(usize, f64)> = None;
        let mut threshold_proxy = best.as_ref().map_or(f64::NEG_INFINITY, |b| b.proxy);
        let mut cur = lo;
        for p in 0..m - 1 {
            let s = key_sample(ws.keys[p]);
            let c = ctx.labels[s] as usize;
            let w = ws.weight[s];
            // (x + w)² - x² and (x - w)² - x², kept incrementally: O(1) per position.
            sq_l += w * (2.0 * ws.left[c] + w);
            sq_r += w * (w - 2.0 * ws.right[c]);
            ws.left[c] += w;
            ws.right[c] -= w;
            w_l += w;
            w_r -= w;
            let next = key_rank(ws.keys[p + 1]);
            if cur < next && p + 1 >= msl && m - (p + 1) >= msl {
                // proxy = sq_l / w_l + sq_r / w_r, compared without dividing at every position.
                let num = sq_l * w_r + sq_r * w_l;
                let den = w_l * w_r;
                if num > threshold_proxy * den {
                    threshold_proxy = num / den;
                    found = Some((p + 1, threshold_proxy));
                }
            }
            cur = next;
        }
        if let Some((pos, proxy)) = found {
            let values = &ctx.values[ctx.offsets[f as usize]..];
            let a = values[key_rank(ws.keys[pos - 1]) as usize];
            let b = values[key_rank(ws.keys[pos]) as usize];
            best = Some(Split {
                feature: f,
                threshold: threshold_between(a, b),
                pos,
                proxy,
            });
            std::mem::swap(&mut ws.keys, &mut ws.best_keys);
            // Both children pure: the proxy is at its maximum `W`, no later feature can beat it
            // (scikit-learn would evaluate them and keep this split anyway).
            if proxy >= node_total * (1.0 - 1e-12) {
                break;
            }
        }
    }
    best
}

/// Sorts keys `(rank << 32) | sample` whose ranks need `bits` bits. When the samples come in
/// increasing order (as a node's do), the stable LSD radix sort on the rank gives exactly the
/// order of a comparison sort of the whole keys, so the two are interchangeable by size.
fn sort_keys(keys: &mut Vec<u64>, scratch: &mut Vec<u64>, bits: u32) {
    const RADIX_MIN: usize = 128;
    if keys.len() < RADIX_MIN {
        keys.sort_unstable();
        return;
    }
    const DIGIT: u32 = 8;
    const BUCKETS: usize = 1 << DIGIT;
    let passes = bits.div_ceil(DIGIT).max(1) as usize;
    let mut hist = [[0usize; BUCKETS]; 4];
    for &k in keys.iter() {
        for (p, h) in hist.iter_mut().enumerate().take(passes) {
            h[((k >> (32 + DIGIT * p as u32)) as usize) & (BUCKETS - 1)] += 1;
        }
    }
    scratch.clear();
    scratch.resize(keys.len(), 0);
    for (p, h) in hist.iter_mut().enumerate().take(passes) {
        // A digit shared by every key does not reorder anything.
        if h.contains(&keys.len()) {
            continue;
        }
        let shift = 32 + DIGIT * p as u32;
        let mut sum = 0;
        for c in h.iter_mut() {
            let t = *c;
            *c = sum;
            sum += t;
        }
        for &k in keys.iter() {
            let b = ((k >> shift) as usize) & (BUCKETS - 1);
            scratch[h[b]] = k;
            h[b] += 1;
        }
        std::mem::swap(keys, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{blobs, imbalanced};

    fn fit(windows: &Windows, k: usize, seed: u64, params: RandomForestParams) -> RandomForest {
        let data = TrainingSet {
            windows,
            n_classes: k,
            class_weight: None,
            seed,
        };
        params.check().unwrap().fit_forest(&data).unwrap()
    }

    #[test]
    fn thresholds_separate_neighbours() {
        assert_eq!(threshold_between(1.0, 2.0), 1.5);
        let a = 1.0f32;
        let b = f32::from_bits(a.to_bits() + 1);
        let t = threshold_between(a, b);
        assert!(a <= t && t < b);
    }

    #[test]
    fn radix_sort_matches_comparison_sort() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (n, bits) in [(10usize, 6), (300, 6), (5000, 6), (5000, 20), (3000, 32)] {
            // Few distinct values, so that ties (broken by sample) are frequent.
            let keys: Vec<u64> = (0..n as u64)
                .map(|s| {
                    let r = rng.random_range(0..(1u64 << bits).min(50)) << (bits - 6);
                    (r << 32) | s
                })
                .collect();
            let mut a = keys.clone();
            a.sort_unstable();
            let mut b = keys;
            sort_keys(&mut b, &mut Vec::new(), bits);
            assert_eq!(a, b);
        }
        let r = rank_columns::<u16>(&[0.5, -0.0, 0.0, 2.0, 0.5, -1.0], 3, 2);
        // Feature 0: 0.5, 0.0, 0.5 -> ranks 1 0 1; feature 1: -0.0, 2.0, -1.0 -> 1 2 0.
        assert_eq!(r.ranks, vec![1, 0, 1, 1, 2, 0]);
        assert_eq!(r.offsets, vec![0, 2]);
        assert_eq!(r.values, vec![0.0, 0.5, -1.0, 0.0, 2.0]);
        assert_eq!(r.bits, 2);
    }

    #[test]
    fn learns_separable_classes() {
        let (train, test) = (blobs(4, 60, 0), blobs(4, 30, 1));
        let rf = fit(&train, 4, 0, RandomForest::params().n_trees(30));
        let acc = rf.score(&test);
        assert!(acc > 0.95, "accuracy {acc}");
        let p = rf.predict_proba(&test);
        for row in p.chunks(4) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            assert!(row.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }

    #[test]
    fn fully_grown_tree_fits_training_data() {
        let train = blobs(3, 40, 2);
        let rf = fit(
            &train,
            3,
            1,
            RandomForest::params()
                .n_trees(1)
                .bootstrap(false)
                .max_features(MaxFeatures::All),
        );
        assert_eq!(rf.score(&train), 1.0);
        let shallow = fit(
            &train,
            3,
            1,
            RandomForest::params().n_trees(1).max_depth(Some(1)),
        );
        assert_eq!(shallow.trees[0].nodes.len(), 3);
    }

    #[test]
    fn same_seed_same_forest_on_any_thread_count() {
        let train = blobs(3, 50, 3);
        let params = RandomForest::params().n_trees(12);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let a = one.install(|| fit(&train, 3, 7, params.clone())).to_bytes();
        let b = four
            .install(|| fit(&train, 3, 7, params.clone()))
            .to_bytes();
        let c = fit(&train, 3, 7, params.clone()).to_bytes();
        assert_eq!(a, b);
        assert_eq!(a, c);
        let other = fit(&train, 3, 8, params).to_bytes();
        assert_ne!(a, other);
    }

    #[test]
    fn rank_widths_give_the_same_forest() {
        // Sets above 65,536 windows use 32-bit ranks: the same trees as 16-bit ones.
        let train = blobs(3, 30, 12);
        let data = TrainingSet {
            windows: &train,
            n_classes: 3,
            class_weight: None,
            seed: 3,
        };
        let params = RandomForest::params().n_trees(5).check().unwrap();
        let mf = MaxFeatures::Sqrt.resolve(train.dim()).unwrap();
        let narrow = params.fit_ranked::<u16>(&data, mf).unwrap();
        let wide = params.fit_ranked::<u32>(&data, mf).unwrap();
        assert_eq!(narrow, wide);
        assert_eq!(narrow, params.fit_forest(&data).unwrap());
    }

    #[test]
    fn round_trip_gives_identical_probabilities() {
        let (train, test) = (blobs(3, 40, 4), blobs(3, 20, 5));
        let rf = fit(&train, 3, 0, RandomForest::params().n_trees(10));
        let back = RandomForest::from_bytes(&rf.to_bytes()).unwrap();
        assert_eq!(back, rf);
        assert_eq!(back.predict_proba(&test), rf.predict_proba(&test));
        let boxed = crate::decode("rf", &rf.to_bytes()).unwrap().unwrap();
        assert_eq!(boxed.predict_proba(&test), rf.predict_proba(&test));
        assert_eq!(boxed.kind(), "rf");
        assert_eq!(boxed.input_shape(), (train.w, train.c));
    }

    #[test]
    fn corrupt_bytes_are_rejected() {
        let rf = fit(&blobs(2, 20, 6), 2, 0, RandomForest::params().n_trees(3));
        let bytes = rf.to_bytes();
        for bad in [&bytes[..bytes.len() / 2], &[0xffu8; 7][..], &[][..]] {
            assert!(matches!(
                RandomForest::from_bytes(bad),
                Err(ModelError::Corrupt(_))
            ));
        }
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(matches!(
            RandomForest::from_bytes(&extra),
            Err(ModelError::Corrupt(_))
        ));
        // A node pointing back to the root must not load (it would loop forever).
        let mut cyclic = rf.clone();
        let i = cyclic.trees[0]
            .nodes
            .iter()
            .position(|n| n.feature < PURE_LEAF)
            .unwrap();
        cyclic.trees[0].nodes[i].left = 0;
        assert!(matches!(
            RandomForest::from_bytes(&cyclic.to_bytes()),
            Err(ModelError::Corrupt(_))
        ));
    }

    #[test]
    fn class_weights_shift_predictions() {
        let (train, test) = imbalanced(8);
        let count_minority = |cw: Option<&[f64]>| {
            let data = TrainingSet {
                windows: &train,
                n_classes: 2,
                class_weight: cw,
                seed: 0,
            };
            let rf = RandomForest::params()
                .n_trees(25)
                .min_samples_leaf(5)
                .check()
                .unwrap()
                .fit_forest(&data)
                .unwrap();
            rf.predict(&test).iter().filter(|&&p| p == 1).count()
        };
        let plain = count_minority(None);
        let weights = crate::balanced_class_weights(&train.labels, 2);
        let weighted = count_minority(Some(&weights));
        assert!(
            weighted > plain,
            "minority predictions: plain {plain}, balanced {weighted}"
        );
    }

    #[test]
    fn invalid_params_name_the_parameter() {
        let msg = |p: RandomForestParams| p.check().unwrap_err().to_string();
        assert!(msg(RandomForest::params().n_trees(0)).contains("n_trees"));
        assert!(msg(RandomForest::params().max_depth(Some(0))).contains("max_depth"));
        assert!(msg(RandomForest::params().min_samples_split(1)).contains("min_samples_split"));
        assert!(msg(RandomForest::params().min_samples_leaf(0)).contains("min_samples_leaf"));
        assert!(
            msg(RandomForest::params().max_features(MaxFeatures::Fraction(1.5)))
                .contains("max_features")
        );
        assert!(
            msg(RandomForest::params().max_features(MaxFeatures::Count(0)))
                .contains("max_features")
        );
        let w = blobs(2, 5, 0);
        let data = TrainingSet {
            windows: &w,
            n_classes: 2,
            class_weight: None,
            seed: 0,
        };
        let err = RandomForest::params()
            .max_features(MaxFeatures::Count(10_000))
            .check()
            .unwrap()
            .fit(&data)
            .err()
            .unwrap();
        assert!(matches!(err, ModelError::InvalidParams(m) if m.contains("max_features")));
    }

    #[test]
    fn classes_absent_from_training_get_zero() {
        let train = blobs(2, 20, 9);
        let rf = fit(&train, 5, 0, RandomForest::params().n_trees(5));
        assert_eq!(rf.n_classes(), 5);
        for row in rf.predict_proba(&train).chunks(5) {
            assert_eq!(&row[2..], &[0.0, 0.0, 0.0]);
        }
    }

    #[test]
    fn balanced_bootstrap_draws_classes_in_proportion_to_their_weight() {
        // 900 windows of class 0, 100 of class 1: balanced weights give both classes the same
        // mass, so a bootstrap holds about as many draws of each (unweighted: 10 % of class 1).
        let labels: Vec<u32> = (0..1000).map(|i| u32::from(i >= 900)).collect();
        let ls: Vec<usize> = labels.iter().map(|&l| l as usize).collect();
        let cw = crate::balanced_class_weights(&ls, 2);
        let ctx = GrowContext::<u16> {
            columns: &[],
            values: &[],
            offsets: &[],
            rank_bits: 1,
            labels: &labels,
            class_weight: &cw,
            n: labels.len(),
            n_classes: 2,
            max_features: 1,
            max_depth: usize::MAX,
            min_samples_split: 2,
            min_samples_leaf: 1,
            bootstrap: true,
            weighted_draw: Some(weighted_draw(&labels, &cw, 2)),
        };
        let mut weight = vec![0.0; labels.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        draw_bootstrap(&ctx, &mut weight, &mut rng);
        let total: f64 = weight.iter().sum();
        let minority: f64 = weight[900..].iter().sum();
        assert_eq!(total, 1000.0, "n draws");
        assert!(
            (minority / total - 0.5).abs() < 0.05,
            "class 1 share {}",
            minority / total
        );
        let unweighted = GrowContext {
            weighted_draw: None,
            ..ctx
        };
        draw_bootstrap(&unweighted, &mut weight, &mut rng);
        let share = weight[900..].iter().sum::<f64>() / 1000.0;
        assert!(
            (share - 0.1).abs() < 0.03,
            "unweighted class 1 share {share}"
        );
        let plain = GrowContext {
            bootstrap: false,
            ..unweighted
        };
        draw_bootstrap(&plain, &mut weight, &mut rng);
        assert_eq!(
            (weight[0], weight[999]),
            (cw[0], cw[1]),
            "without bootstrap: class weights"
        );
    }
}
