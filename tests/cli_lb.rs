//! `grainflow lb-sim` and `grainflow plot lb` on a synthetic history, and their bad input.

mod common;
use common::grainflow;

/// The figure after `label` on the line starting with `line` of `out`.
fn figure(out: &str, line: &str, label: &str) -> f64 {
    let l = out
        .lines()
        .find(|l| l.starts_with(line))
        .unwrap_or_else(|| panic!("no `{line}` in:\n{out}"));
    let rest = &l[l
        .find(label)
        .unwrap_or_else(|| panic!("no `{label}` in `{l}`"))
        + label.len()..];
    rest.split_whitespace()
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no number in `{l}`"))
}

#[test]
fn balance_cli_lb_sim_and_plot_on_a_synthetic_pour() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = grainflow(
        &["lb-sim", "pour.jsonl", "--synthetic", "--slowdown", "1:2"],
        dir.path(),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (with, fixed) = (
        figure(&text, "imbalance", "max/mean"),
        figure(&text, "imbalance", "placement"),
    );
    assert!(with < fixed, "imbalance {fixed} -> {with}:\n{text}");
    // Scaled to 10 000 blocks on 1 000 workers, every 10th at slowdown 2.
    let args = [
        "lb-sim",
        "pour.jsonl",
        "--workers",
        "1000",
        "--blocks-scale",
        "5x5x25",
        "--slowdown",
        "%10:2",
        "--strategy",
        "refine",
    ];
    let out = grainflow(&args, dir.path());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(
        text.contains("on 1000 workers, 10000 blocks (20×10×50)"),
        "{text}"
    );
    assert!(figure(&text, "imbalance", "max/mean") < figure(&text, "imbalance", "placement"));
    let out = grainflow(&["plot", "lb", "pour.jsonl", "-o", "load.png"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let png = std::fs::read(dir.path().join("load.png")).expect("the chart");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
}

#[test]
fn balance_cli_lb_bad_input_is_named() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(
        dir.path().join("bad.jsonl"),
        "{\"format\":\"grainflow-lb-history\"}\n",
    )
    .expect("write");
    let cases: [(&[&str], &str); 5] = [
        (
            &["lb-sim", "bad.jsonl"],
            "bad.jsonl:1: expected the header line",
        ),
        (
            &["lb-sim", "missing.jsonl"],
            "missing.jsonl: cannot open the history file",
        ),
        (&["plot", "lb", "bad.jsonl"], "bad.jsonl:1:"),
        (
            &["lb-sim", "p.jsonl", "--synthetic", "--strategy", "greedy"],
            "expected one of runs, refine, none",
        ),
        (
            &[
                "lb-sim",
                "p.jsonl",
                "--synthetic",
                "--blocks-scale",
                "2x0x1",
            ],
            "--blocks-scale `2x0x1`",
        ),
    ];
    for (args, wants) in cases {
        let out = grainflow(args, dir.path());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(wants), "{args:?}: `{err}` lacks `{wants}`");
    }
}
