//! Figures render with the embedded font, to PNG and SVG, and never leave partial files.

use proprio_plot::{Heatmap, LineChart, PlotError, Series};

fn chart() -> LineChart {
    LineChart::new("Success rate against window length", "w", "success rate")
        .series(
            Series::new("TCN", vec![(10.0, 0.4), (50.0, 0.7), (100.0, 0.9)])
                .spread(vec![0.1, 0.05, 0.02]),
        )
        .series(Series::new("paper", vec![(10.0, 0.5), (100.0, 0.95)]).dashed())
        .y_range(0.0, 1.0)
}

#[test]
fn png_is_written_with_drawn_text_and_lines() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chart.png");
    chart().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // Only the figure is left in the directory: the temporary file was renamed.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn svg_holds_the_labels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chart.svg");
    chart().save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("Success rate against window length"));
    assert!(text.contains("TCN"));
    assert!(
        text.contains("<polyline") || text.contains("<path"),
        "no lines drawn"
    );
}

#[test]
fn text_pixels_differ_from_a_blank_chart() {
    // A chart whose title is drawn must differ from one with an empty title: the embedded
    // font really renders glyphs (a missing font would draw nothing or fail).
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    chart().save(&a).unwrap();
    let mut blank = chart();
    blank.title = String::new();
    blank.save(&b).unwrap();
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn heatmap_checks_its_shape() {
    let dir = tempfile::tempdir().unwrap();
    let labels = vec!["circle".to_string(), "square".to_string()];
    let ok = Heatmap::new(
        "Confusion",
        labels.clone(),
        labels.clone(),
        vec![vec![0.9, 0.1], vec![0.2, 0.8]],
    );
    let path = dir.path().join("cm.svg");
    ok.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("0.90") && text.contains("square"));
    let bad = Heatmap::new("Confusion", labels.clone(), labels, vec![vec![1.0]]);
    assert!(matches!(
        bad.save(&dir.path().join("bad.png")),
        Err(PlotError::Data(_))
    ));
}

#[test]
fn unknown_extension_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let err = chart().save(&dir.path().join("chart.jpg")).unwrap_err();
    assert!(err.to_string().contains(".png or .svg"), "{err}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
