//! Writes a sample line chart and heatmap: `cargo run -p proprio-plot --example sample -- DIR`.
use proprio_plot::{Heatmap, LineChart, Series};
fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    LineChart::new(
        "Success rate against window length",
        "window length w",
        "success rate",
    )
    .series(
        Series::new("TCN", vec![(10.0, 0.4), (50.0, 0.7), (100.0, 0.9)])
            .spread(vec![0.1, 0.05, 0.02]),
    )
    .series(Series::new("paper TCN", vec![(10.0, 0.5), (100.0, 0.95)]).dashed())
    .y_range(0.0, 1.0)
    .save(&dir.join("line.png"))
    .unwrap();
    let l: Vec<String> = ["circle", "square", "hexagon"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    Heatmap::new(
        "Confusion matrix",
        l.clone(),
        l,
        vec![
            vec![0.9, 0.1, 0.0],
            vec![0.2, 0.7, 0.1],
            vec![0.0, 0.05, 0.95],
        ],
    )
    .save(&dir.join("cm.png"))
    .unwrap();
}
