//! The paper's published figures, to print beside ours (never used to compute anything). The
//! models beyond the paper ([`ModelKind::EXTRA`]) have none: every lookup gives `None` for
//! them, so their columns are never compared.

use proprio_zoo::ModelKind;

/// Table I: success rate (%) by feature combination (rows) and model, `w = 100`.
pub fn table1(features: &str, model: ModelKind) -> Option<f64> {
    let row = match features {
        "torques" => [38.88, 52.55, 49.75, 62.42, 48.27],
        "torques,actions" => [65.54, 76.8, 73.04, 74.73, 69.94],
        "torques,angles" => [90.02, 94.86, 93.49, 93.88, 82.57],
        "all" => [83.06, 94.03, 87.64, 92.35, 79.66],
        _ => return None,
    };
    Some(row[column(model)?])
}

/// Table I's column order: LSTM, TCN, FC-NN, RF, SVM (`None` for a model not in the paper).
fn column(model: ModelKind) -> Option<usize> {
    ModelKind::ALL.iter().position(|m| *m == model)
}

/// Table II (eight objects) and Table III (generalization): single inference at `w = 75`,
/// `w = 100`, majority vote at `w = 75`, for LSTM, TCN, RF, FC-NN.
pub fn majority_table(generalization: bool, row: usize, model: ModelKind) -> Option<f64> {
    let col = match model {
        ModelKind::Lstm => 0,
        ModelKind::Tcn => 1,
        ModelKind::Rf => 2,
        ModelKind::Fcnn => 3,
        ModelKind::Svm | ModelKind::MiniRocket | ModelKind::MultiRocketHydra => return None,
    };
    let t: [[f64; 4]; 3] = if generalization {
        [
            [80.63, 87.76, 95.50, 94.42],
            [76.88, 87.38, 91.75, 90.61],
            [89.59, 94.55, 98.00, 96.04],
        ]
    } else {
        [
            [89.80, 93.17, 91.67, 93.00],
            [90.02, 94.86, 93.88, 93.49],
            [93.60, 99.90, 98.99, 99.67],
        ]
    };
    t.get(row).map(|r| r[col])
}

/// Table IV: per shape category, the size range (% of the training object) where the TCN's
/// majority vote succeeds above 75 %, and its success rate (%).
pub fn table4(category: &str) -> Option<(f64, f64, f64)> {
    match category {
        "circular" => Some((32.2, 193.7, 91.5)),
        "semi-circular" => Some((56.0, 181.5, 95.5)),
        "square" => Some((43.5, 135.3, 86.0)),
        "elliptical" => Some((79.3, 145.6, 94.0)),
        _ => None,
    }
}

/// Figures 9–11: certainty of the true object after 80, 90 and 100 steps (hexagon, duck, and
/// a soda can, which the simulator replaces by the circle).
pub fn snapshot_certainty(object: &str) -> Option<[f64; 3]> {
    match object {
        "hexagon" => Some([0.898, 0.914, 0.920]),
        "duck" => Some([0.923, 0.961, 0.969]),
        "circle" => Some([0.726, 0.776, 0.812]),
        _ => None,
    }
}

/// §IV-E: with `w ≈ 75` the real-time vote starts at 88 % and saturates at 98 %.
pub const REALTIME_W75: (f64, f64) = (88.0, 98.0);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_read_in_the_papers_column_order() {
        assert_eq!(table1("torques,angles", ModelKind::Tcn), Some(94.86));
        assert_eq!(table1("torques", ModelKind::Svm), Some(48.27));
        assert_eq!(majority_table(false, 2, ModelKind::Tcn), Some(99.90));
        assert_eq!(majority_table(true, 0, ModelKind::Rf), Some(95.50));
        assert_eq!(majority_table(true, 0, ModelKind::Svm), None);
        assert_eq!(table4("square").unwrap().2, 86.0);
    }

    #[test]
    fn models_beyond_the_paper_have_no_figure() {
        for m in ModelKind::EXTRA {
            for f in ["torques", "torques,actions", "torques,angles", "all"] {
                assert_eq!(table1(f, m), None, "{m} {f}");
            }
            for row in 0..3 {
                assert_eq!(majority_table(false, row, m), None, "{m}");
                assert_eq!(majority_table(true, row, m), None, "{m}");
            }
        }
        // Every row of the paper's models has its five figures.
        for m in ModelKind::ALL {
            assert!(table1("all", m).is_some(), "{m}");
        }
    }
}
