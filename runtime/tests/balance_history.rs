//! The load-balancing history file and its offline replay.

use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

use grainflow_runtime::balance::{
    parse_history, read_history, replay, snake_order, strategy_by_name, synthetic_pour, tile,
    write_history, History, HistoryError, PourSpec, Runs, SimConfig,
};

fn pour() -> History {
    synthetic_pour(&PourSpec::default(), &snake_order([4, 2, 2]), &mut Runs)
}

#[test]
fn balance_history_round_trips_through_a_file() {
    let history = pour();
    assert_eq!(history.windows.len(), 60);
    assert!(
        history.windows.iter().any(|w| !w.moves.is_empty()),
        "the synthetic run migrates"
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("lb.jsonl");
    write_history(&path, &history).expect("written");
    let back = read_history(&path).expect("read back");
    assert!(back == history, "the history read back differs");
    let text = std::fs::read_to_string(&path).expect("text");
    assert!(text.starts_with(
        r#"{"format":"grainflow-lb-history","version":1,"blocks":[4,2,2],"workers":2}"#
    ));
    assert_eq!(text.lines().count(), 61);
}

/// The error of parsing `text` as a history named `bad.jsonl`.
fn error_of(text: &str) -> String {
    match parse_history(Cursor::new(text.as_bytes()), Path::new("bad.jsonl")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e @ HistoryError::Line { .. }) => e.to_string(),
        Err(e) => panic!("not a line error: {e}"),
    }
}

#[test]
fn balance_history_bad_files_give_errors_naming_file_and_line() {
    let header = r#"{"format":"grainflow-lb-history","version":1,"blocks":[2,1,1],"workers":2}"#;
    let good = r#"{"first_step":0,"steps":10,"block_seconds":[0.1,0.2],"particles":[5,6],"contacts":[1,2],"worker_seconds":[0.1,0.2],"placement":[0,1],"moves":[],"migration_seconds":[]}"#;
    let ok = format!("{header}\n{good}\n");
    let parsed = parse_history(Cursor::new(ok.as_bytes()), Path::new("ok.jsonl")).expect("valid");
    assert_eq!(parsed.windows.len(), 1);
    let cases: Vec<(String, &str)> = vec![
        (String::new(), "bad.jsonl:1: empty file"),
        ("not json".into(), "bad.jsonl:1: expected the header line"),
        (
            header.replace("grainflow-lb-history", "other"),
            "bad.jsonl:1: format is `other`",
        ),
        (
            header.replace("\"version\":1", "\"version\":9"),
            "bad.jsonl:1: format version 9",
        ),
        (
            header.replace("\"workers\":2", "\"workers\":0"),
            "bad.jsonl:1: workers is 0",
        ),
        (
            format!("{header}\n{good}\n{{\"first_step\":"),
            "bad.jsonl:3: not a window record",
        ),
        (
            format!(
                "{header}\n\n{}",
                good.replace("[0.1,0.2],\"particles", "[0.1],\"particles")
            ),
            "bad.jsonl:3: block_seconds has 1 entries",
        ),
        (
            format!(
                "{header}\n{}",
                good.replace("\"placement\":[0,1]", "\"placement\":[0,7]")
            ),
            "bad.jsonl:2: placement puts block 1 on worker 7",
        ),
        (
            format!("{header}\n{}", good.replace("\"steps\":10", "\"steps\":0")),
            "bad.jsonl:2: a window has at least one step",
        ),
        (
            format!(
                "{header}\n{}",
                good.replace("[0.1,0.2],\"particles", "[-0.1,0.2],\"particles")
            ),
            "bad.jsonl:2: block_seconds[0] = -0.1",
        ),
        (
            format!("{header}\n{good}\n{good}"),
            "bad.jsonl:3: window starts at step 0, before the previous one ends (10)",
        ),
        (
            format!(
                "{header}\n{}",
                good.replace("\"moves\":[]", r#""moves":[{"block":0,"from":1,"to":0}]"#)
                    .replace("\"migration_seconds\":[]", "\"migration_seconds\":[0.1]")
            ),
            "bad.jsonl:2: move of block 0 from worker 1",
        ),
        (
            format!(
                "{header}\n{}",
                good.replace("\"moves\":[]", r#""moves":[{"block":0,"from":0,"to":1}]"#)
            ),
            "bad.jsonl:2: 0 migration times for 1 moves",
        ),
    ];
    for (text, expected) in cases {
        let e = error_of(&text);
        assert!(
            e.starts_with(expected),
            "got `{e}`, expected `{expected}…` for:\n{text}"
        );
    }
    let missing = read_history(Path::new("/nonexistent/lb.jsonl"))
        .err()
        .map(|e| e.to_string());
    assert!(missing.is_some_and(|m| m.starts_with("/nonexistent/lb.jsonl: cannot open")));
}

#[test]
fn balance_lb_sim_replays_the_recorded_run() {
    let history = pour();
    let order = snake_order([4, 2, 2]);
    let mut config = SimConfig::new(2);
    config.slowdowns = vec![(1, 2.0)];
    let mut none = strategy_by_name("none").expect("none");
    let fixed = replay(&history, none.as_mut(), &config, &order).expect("replayed");
    assert_eq!(fixed.moves, 0);
    assert_eq!(fixed.mean_imbalance, fixed.mean_static_imbalance);
    for name in ["runs", "refine"] {
        let mut s = strategy_by_name(name).expect("known");
        let r = replay(&history, s.as_mut(), &config, &order).expect("replayed");
        eprintln!(
            "{name}: {:.3} s vs static {:.3} s, imbalance {:.3} -> {:.3}, {} moves",
            r.predicted_seconds,
            r.static_seconds,
            r.mean_static_imbalance,
            r.mean_imbalance,
            r.moves
        );
        assert!(r.moves > 0);
        assert!(r.predicted_seconds < 0.9 * r.static_seconds, "{name}");
        assert!(r.mean_imbalance < r.mean_static_imbalance, "{name}");
    }
}

#[test]
fn balance_lb_sim_on_10000_blocks_and_1000_workers_reduces_the_imbalance() {
    let spec = PourSpec {
        windows: 200,
        ..PourSpec::default()
    };
    let history = synthetic_pour(&spec, &snake_order(spec.dims), &mut Runs);
    let scale = [5, 5, 25];
    let (dims, _) = tile(spec.dims, scale);
    assert_eq!(dims.iter().product::<u32>(), 10_000);
    let order = snake_order(dims);
    let mut config = SimConfig::new(1000);
    config.scale = scale;
    config.slowdowns = (0..1000).step_by(10).map(|w| (w, 2.0)).collect();
    for name in ["runs", "refine"] {
        let mut s = strategy_by_name(name).expect("known");
        let start = Instant::now();
        let r = replay(&history, s.as_mut(), &config, &order).expect("replayed");
        eprintln!(
            "lb-sim {name}: 10 000 blocks, 1 000 workers, {} windows in {:.2} s: predicted {:.2} s vs static {:.2} s, imbalance {:.3} -> {:.3}, {} moves",
            r.windows.len(),
            start.elapsed().as_secs_f64(),
            r.predicted_seconds,
            r.static_seconds,
            r.mean_static_imbalance,
            r.mean_imbalance,
            r.moves
        );
        assert_eq!((r.blocks, r.workers), (10_000, 1000));
        assert!(r.mean_imbalance < r.mean_static_imbalance, "{name}");
        assert!(r.predicted_seconds < r.static_seconds, "{name}");
    }
}
