//! A miniature `reproduce`: every experiment runs on a tiny protocol, writes every table and
//! figure, resumes from its cache, and gives the same numbers for the same seed.

use std::path::Path;

use proprio_data::io::write_parquet;
use proprio_experiments::{reproduce, Experiment, Missing, ModelKind, Options, Protocol};

fn tiny() -> Protocol {
    let mut p = Protocol::quick();
    p.name = "tiny".into();
    p.train_episodes = 5;
    p.test_episodes = 2;
    p.generalization_episodes = 1;
    p.repeats = 2;
    p.fractions = vec![0.5, 1.0];
    p.windows = vec![75, 100];
    p.realtime_windows = vec![75];
    p.table1_models = vec![ModelKind::Rf, ModelKind::Fcnn];
    p.models = vec![ModelKind::Rf];
    p.main_model = ModelKind::Rf;
    p.real_models = vec![ModelKind::Rf];
    // No extras here; `extras_are_columns_marked_not_in_the_paper_and_share_the_cache` adds one.
    p.extras = vec![];
    p.real_extras = vec![];
    p.real_folds = 2;
    p.real_stride = 100;
    p.budget.epochs = Some(2);
    p
}

/// A few real episodes of every object from every plan, as a native Parquet file; each cut to
/// its first `cut` states where given (fewer windows to score).
fn real_subset(dir: &Path, cut: Option<usize>) -> Option<std::path::PathBuf> {
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/openhand/train.csv.gz");
    if !src.exists() {
        eprintln!("skipping the real-hand part: {} not found", src.display());
        return None;
    }
    let ds = proprio_experiments::run::read_openhand(&src).unwrap();
    let mut seen = std::collections::BTreeMap::new();
    let idx: Vec<usize> = (0..ds.len())
        .filter(|&i| {
            let e = &ds.episodes[i];
            let k = (e.label.clone(), e.get("plan").unwrap_or("").to_string());
            let n = seen.entry(k).or_insert(0);
            *n += 1;
            *n <= 1 && e.len() >= 100
        })
        .collect();
    let mut sub = ds.subset(&idx);
    if let Some(n) = cut {
        for e in &mut sub.episodes {
            let keep = n.min(e.len()) * e.n_channels;
            e.values.truncate(keep);
        }
    }
    let path = dir.join("openhand.parquet");
    write_parquet(&sub, &path).unwrap();
    Some(path)
}

fn opts(out: &Path, openhand: Option<std::path::PathBuf>) -> Options {
    Options {
        out: out.to_path_buf(),
        protocol: tiny(),
        seed: 3,
        openhand,
        sim: proprio_sim::SimConfig::default(),
        progress: false,
        missing: Missing::Compute,
    }
}

#[test]
fn every_experiment_reports_resumes_and_repeats() {
    let dir = tempfile::tempdir().unwrap();
    let real = real_subset(dir.path(), None);
    let a = dir.path().join("a");
    let s = reproduce(opts(&a, real.clone()), &Experiment::ALL).unwrap();
    assert_eq!(s.experiments.len(), Experiment::ALL.len());
    let md = std::fs::read_to_string(a.join("report.md")).unwrap();
    for e in Experiment::ALL {
        assert!(
            md.contains(&format!("## {}. {}", e.number(), e.title())),
            "{e:?} missing"
        );
    }
    assert!(
        md.contains("Torques and angles (4)") && md.contains("(93.9, "),
        "Table I with the paper's RF figure beside ours:\n{md}"
    );
    // Every figure the report names exists and is a PNG.
    let mut figures = 0;
    for e in &s.experiments {
        for f in &e.figures {
            let bytes = std::fs::read(a.join(&f.file)).unwrap();
            assert_eq!(&bytes[..4], b"\x89PNG", "{}", f.file);
            figures += 1;
        }
        if !matches!(e.id.as_str(), "real" | "simreal") || real.is_some() {
            assert!(
                !e.tables.is_empty() && !e.records.is_empty(),
                "{} is empty",
                e.id
            );
        }
        for t in &e.tables {
            for r in &t.rows {
                assert_eq!(r.len(), t.header.len(), "{}: ragged row", t.caption);
            }
        }
    }
    assert!(figures >= 8, "{figures} figures");
    if real.is_some() {
        // The simulation against the real hand: both sides and sim-to-real, as rates.
        let sr = s.experiments.iter().find(|e| e.id == "simreal").unwrap();
        for d in ["openhand-replayed", "replay", "sim-to-real"] {
            assert!(
                sr.records
                    .iter()
                    .any(|r| r.dataset == d && r.metric == "vote_balanced"),
                "{d}: {:?}",
                sr.records
            );
        }
        assert!(
            sr.notes[0].contains("recorded episodes replayed"),
            "{}",
            sr.notes[0]
        );
    }
    // Success rates are rates.
    for e in &s.experiments {
        for r in &e.records {
            assert!(r.value.is_nan() || (0.0..=1.0).contains(&r.value), "{r:?}");
        }
    }
    // results.csv: one header and one line per record.
    let csv = std::fs::read_to_string(a.join("results.csv")).unwrap();
    let n: usize = s.experiments.iter().map(|e| e.records.len()).sum();
    assert_eq!(csv.lines().count(), n + 1);
    assert!(csv.starts_with("experiment,dataset,model,features,window,metric,x,value,std,paper"));

    // Rerun in place: every unit comes from the cache, the numbers are the same.
    let models = std::fs::read_dir(a.join("cache"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
        .join("models");
    let before: Vec<_> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().modified().unwrap())
        .collect();
    let again = reproduce(opts(&a, real.clone()), &Experiment::ALL).unwrap();
    let after: Vec<_> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().modified().unwrap())
        .collect();
    assert_eq!(before, after, "a rerun refitted cached models");
    let records = |s: &proprio_experiments::Summary| -> Vec<String> {
        s.experiments
            .iter()
            .flat_map(|e| e.records.iter().map(|r| format!("{r:?}")))
            .collect()
    };
    assert_eq!(records(&s), records(&again));

    // A fresh run with the same seed in another folder gives the same numbers.
    let b = dir.path().join("b");
    let fresh = reproduce(opts(&b, real), &[Experiment::Table1, Experiment::Table2]).unwrap();
    let pick = |s: &proprio_experiments::Summary, id: &str| -> Vec<String> {
        s.experiments
            .iter()
            .filter(|e| e.id == id)
            .flat_map(|e| e.records.iter().map(|r| format!("{r:?}")))
            .collect()
    };
    assert_eq!(pick(&s, "table1"), pick(&fresh, "table1"));
    assert_eq!(pick(&s, "table2"), pick(&fresh, "table2"));
}

#[test]
fn unknown_experiments_are_named_in_the_error() {
    let e = Experiment::parse_list("table1,tabel2").unwrap_err();
    assert!(e.contains("tabel2") && e.contains("snapshots"), "{e}");
    assert_eq!(
        Experiment::parse_list("1,real").unwrap(),
        vec![Experiment::Table1, Experiment::Real]
    );
}

/// The README's cache claims: a changed protocol gets a cache of its own (nothing of the other
/// reused), and a run interrupted after some units resumes with exactly the missing ones (here
/// a unit whose model and scores are deleted: refitted alone, the others untouched, the numbers
/// the same).
#[test]
fn a_changed_protocol_gets_its_own_cache_and_a_cut_run_refits_only_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let only = [Experiment::Table1];
    let first = reproduce(opts(&out, None), &only).unwrap();
    let caches = |out: &Path| -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(out.join("cache"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        v
    };
    let first_cache = caches(&out).remove(0);
    let mut changed = opts(&out, None);
    changed.protocol.repeats = 1;
    reproduce(changed, &only).unwrap();
    let both = caches(&out);
    assert_eq!(both.len(), 2, "{both:?}");

    assert!(both.contains(&first_cache));

    // Resume: take one model out of the first cache, as if the run had stopped before it.
    let models = first_cache.join("models");
    let mut files: Vec<_> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    // a unit is done once its scores are cached: a cut run has neither for the unit it was on
    let gone = files[0].clone();
    let key = gone.file_stem().unwrap().to_string_lossy().into_owned();
    let score = first_cache.join("scores").join(format!("{key}.json"));
    std::fs::remove_file(&gone).unwrap();
    std::fs::remove_file(&score).unwrap();
    let stamp = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let kept: Vec<_> = files[1..].iter().map(|p| (p.clone(), stamp(p))).collect();
    let again = reproduce(opts(&out, None), &only).unwrap();
    assert!(
        gone.exists() && score.exists(),
        "the missing unit was not refitted"
    );
    for (p, t) in kept {
        assert_eq!(stamp(&p), t, "{} was refitted", p.display());
    }
    let records = |s: &proprio_experiments::Summary| -> Vec<String> {
        s.experiments
            .iter()
            .flat_map(|e| e.records.iter().map(|r| format!("{r:?}")))
            .collect()
    };
    assert_eq!(records(&first), records(&again));
}

/// The extras (MiniRocket here, in both lists): columns after the paper's models in Table I
/// and on the real hand, marked "not in the paper" in the Markdown, `model_in_paper = false` in the CSV and
/// JSON, never beside a paper figure; and their units share the cache with the paper's models'
/// (keyed by model: adding an extra fits only its units, taking it away again refits nothing).
#[test]
fn extras_are_columns_marked_not_in_the_paper_and_share_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    // Real episodes of 130 states: MiniRocket scores each of their 31 windows at w = 100.
    let real = real_subset(dir.path(), Some(130));
    let out = dir.path().join("out");
    let mut only = vec![Experiment::Table1];
    if real.is_some() {
        only.push(Experiment::Real);
    }
    let records = |s: &proprio_experiments::Summary| -> Vec<String> {
        s.experiments
            .iter()
            .flat_map(|e| e.records.iter().map(|r| format!("{r:?}")))
            .collect()
    };
    let caches = |out: &Path| -> Vec<std::path::PathBuf> {
        std::fs::read_dir(out.join("cache"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect()
    };
    let models = |out: &Path| -> std::collections::BTreeMap<String, std::time::SystemTime> {
        let c = caches(out);
        assert_eq!(c.len(), 1, "one cache for every list of extras: {c:?}");
        std::fs::read_dir(c[0].join("models"))
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    e.metadata().unwrap().modified().unwrap(),
                )
            })
            .collect()
    };

    // The paper's models alone.
    let plain = reproduce(opts(&out, real.clone()), &only).unwrap();
    let before = models(&out);
    assert!(before.keys().all(|k| !k.starts_with("minirocket")));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!md.contains("not in the paper"), "{md}");

    // With MiniRocket: only its units are fitted, in the same cache.
    let mut with = opts(&out, real.clone());
    with.protocol.extras = vec![ModelKind::MiniRocket];
    with.protocol.real_extras = vec![ModelKind::MiniRocket];
    let s = reproduce(with, &only).unwrap();
    let after = models(&out);
    for (k, t) in &before {
        assert_eq!(after.get(k), Some(t), "{k} was refitted");
    }
    let added: Vec<&String> = after.keys().filter(|k| !before.contains_key(*k)).collect();
    // Four feature combinations at w = 100; on the real hand five units per fold.
    let expected = 4 + if real.is_some() { 2 * 5 } else { 0 };
    assert_eq!(added.len(), expected, "{added:?}");
    assert!(
        added.iter().all(|k| k.starts_with("minirocket_")),
        "{added:?}"
    );

    // Table I: the paper's two columns of this protocol, then the extra, marked.
    let t1 = s.experiments.iter().find(|e| e.id == "table1").unwrap();
    let t = &t1.tables[0];
    assert_eq!(
        t.header,
        [
            "Feature combination (n)",
            "RF",
            "FC-NN",
            "MiniRocket (not in the paper)"
        ]
    );
    for row in &t.rows {
        // "ours (paper, difference)" for the paper's models, ours alone for the extra.
        assert!(row[1].contains('(') && row[2].contains('('), "{row:?}");
        assert!(
            !row[3].contains('(') && row[3].parse::<f64>().is_ok(),
            "{row:?}"
        );
    }
    assert!(
        t1.notes
            .iter()
            .any(|n| n.contains("MiniRocket (not in the paper)")),
        "{:?}",
        t1.notes
    );
    // Records: the extra's are marked and never carry a paper figure; the paper's models'
    // are unchanged by the extra beside them.
    let extra: Vec<_> = s
        .experiments
        .iter()
        .flat_map(|e| &e.records)
        .filter(|r| r.model == "minirocket")
        .collect();
    assert!(!extra.is_empty());
    for r in &extra {
        assert!(!r.model_in_paper && r.paper.is_none(), "{r:?}");
    }
    let paper_models: Vec<String> = s
        .experiments
        .iter()
        .flat_map(|e| &e.records)
        .filter(|r| r.model != "minirocket")
        .map(|r| format!("{r:?}"))
        .collect();
    assert_eq!(paper_models, records(&plain));
    assert!(t1
        .records
        .iter()
        .filter(|r| r.model != "minirocket")
        .all(|r| r.model_in_paper && r.paper.is_some()));
    if real.is_some() {
        let re = s.experiments.iter().find(|e| e.id == "real").unwrap();
        assert_eq!(re.tables.len(), 2);
        for t in &re.tables {
            assert_eq!(
                t.header.last().unwrap(),
                "MiniRocket (not in the paper)",
                "{}",
                t.caption
            );
        }
        assert!(re
            .records
            .iter()
            .any(|r| r.model == "minirocket" && !r.model_in_paper));
    }
    // The Markdown, the CSV (a `model_in_paper` column, empty `paper`) and the JSON say so too.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| MiniRocket (not in the paper) |"), "{md}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(
        csv.starts_with(
            "experiment,dataset,model,features,window,metric,x,value,std,paper,model_in_paper\n"
        ),
        "{csv}"
    );
    let mini: Vec<&str> = csv.lines().filter(|l| l.contains(",minirocket,")).collect();
    assert_eq!(mini.len(), extra.len());
    assert!(mini.iter().all(|l| l.ends_with(",,false")), "{mini:?}");
    assert!(csv
        .lines()
        .skip(1)
        .filter(|l| !l.contains(",minirocket,"))
        .all(|l| l.ends_with(",true")));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    for list in ["extras", "real_extras"] {
        assert_eq!(
            json["provenance"]["protocol"][list],
            serde_json::json!(["minirocket"])
        );
    }
    let j1 = &json["experiments"][0]["records"];
    assert!(j1
        .as_array()
        .unwrap()
        .iter()
        .any(|r| r["model"] == "minirocket"
            && r["model_in_paper"] == false
            && r["paper"].is_null()));

    // Without the extra again: nothing refitted, the cached MiniRocket units are not reported.
    let again = reproduce(opts(&out, real), &only).unwrap();
    assert_eq!(models(&out), after, "a run without extras refitted a unit");
    assert_eq!(records(&again), records(&plain));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!md.contains("MiniRocket"), "{md}");
}

/// A sharded run: three shards at once (threads here, jobs on a cluster) on one folder take
/// every unit once between them (so the first ones simulate the datasets side by side); a
/// report with `Missing::Fail` refuses while a shard is missing, naming each of its units and
/// computing none, then writes the same numbers as a single run once it has run.
#[test]
fn shards_take_every_unit_once_and_the_report_gives_the_single_runs_numbers() {
    use proprio_experiments::{reproduce_shard, Shard};
    let dir = tempfile::tempdir().unwrap();
    let only = [
        Experiment::Table1,
        Experiment::Fraction,
        Experiment::Window,
        Experiment::Table2,
    ];
    let out = dir.path().join("sharded");
    let all = proprio_experiments::units(&only, &tiny(), false);
    let shard = |i| Shard::new(i, 3).unwrap();
    let o = &out;
    let summaries: Vec<_> = std::thread::scope(|s| {
        let jobs: Vec<_> = [1, 3]
            .map(|i| s.spawn(move || reproduce_shard(opts(o, None), &only, shard(i)).unwrap()))
            .into_iter()
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap()).collect()
    });
    for s in &summaries {
        assert_eq!((s.computed, s.total_units), (s.units, all.len()), "{s:?}");
        assert!(s.units > 0 && s.expected_s > 0.0, "{s:?}");
    }
    assert!(!out.join("report.md").exists(), "a shard wrote a report");

    // Shard 2 has not run: the report names its units, every one, and fits none of them.
    let fail = Options {
        missing: Missing::Fail,
        ..opts(&out, None)
    };
    let e = format!("{:#}", reproduce(fail.clone(), &only).unwrap_err());
    let second = shard(2).share(&tiny(), &all);
    assert!(
        e.contains(&format!("{} of the {} units", second.len(), all.len())),
        "{e}"
    );
    for u in &second {
        assert!(
            e.contains(&format!("missing: {}", u.key())),
            "{}: {e}",
            u.key()
        );
    }
    assert_eq!(e.matches("missing: ").count(), second.len(), "{e}");
    assert!(!out.join("report.md").exists());

    let s2 = reproduce_shard(opts(&out, None), &only, shard(2)).unwrap();
    assert_eq!(s2.computed, second.len());
    assert_eq!(
        summaries.iter().map(|s| s.units).sum::<usize>() + s2.units,
        all.len()
    );
    // Run again, a shard finds its units cached.
    let again = reproduce_shard(opts(&out, None), &only, shard(2)).unwrap();
    assert_eq!((again.computed, again.units), (0, second.len()));

    let sharded = reproduce(fail, &only).unwrap();
    let single = reproduce(opts(&dir.path().join("single"), None), &only).unwrap();
    let records = |s: &proprio_experiments::Summary| -> Vec<String> {
        s.experiments
            .iter()
            .flat_map(|e| e.records.iter().map(|r| format!("{r:?}")))
            .collect()
    };
    assert_eq!(records(&sharded), records(&single));
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        std::fs::read(dir.path().join("single/results.csv")).unwrap()
    );
}
