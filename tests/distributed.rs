//! Distributed runs through the `grainflow` program: the same files as an in-process run
//! whatever the number of workers and the placement, cluster commands with mutual TLS, and
//! a killed worker stopping the run quickly instead of hanging it.

mod common;
mod dist_summary;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dist_summary::{blocks_per_worker, migrations, off_cpu_share, placement_figures};

fn grainflow() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grainflow"))
}

/// The determinism pour (Hooke, friction, constant rolling torque: many hand-offs with
/// history across block and worker boundaries) on 3×2×4 blocks, with output, two
/// statistics regions (the bottom quarter, the left half) that spheres enter and leave, and
/// a sink in the middle of the floor, across four blocks, that removes spheres in contact,
/// and an inlet at the top whose batches land on the pour.
fn pour() -> String {
    let mut text = common::pour_scene("hooke", "constant");
    text.push_str("blocks = [3, 2, 4]\n\n[output]\nvtk_every = 1000\nstats_every = 100\n");
    text.push_str(
        "\n[[output.regions]]\nname = \"bottom\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.012, 0.012, 0.004]\n\
         \n[[output.regions]]\nname = \"left\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.006, 0.012, 0.016]\n\
         \n[[sinks]]\nname = \"drain\"\nmin = [0.003, 0.003, -0.001]\nmax = [0.009, 0.009, 0.0006]\n\
         \n[[inlets]]\nname = \"feed\"\nmin = [0.0, 0.0, 0.013]\nmax = [0.012, 0.012, 0.016]\n\
         radius = 0.0005\ncount = 12\nevery = 0.002\nvelocity = [0.0, 0.0, -0.1]\n",
    );
    text
}

fn write_scene(dir: &Path) -> PathBuf {
    let path = dir.join("pour.toml");
    std::fs::write(&path, pour()).expect("write scene");
    path
}

/// Every output file of a run, relative path → bytes, but the checkpoint (a finished run
/// with checkpoints keeps that of its last step; the runs compared with have none).
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("read output dir") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "gfc") {
                continue;
            } else {
                let rel = path.strip_prefix(dir).expect("prefix");
                out.push((
                    rel.display().to_string(),
                    std::fs::read(&path).expect("read"),
                ));
            }
        }
    }
    out.sort();
    out
}

/// Asserts that a run (`what`) wrote the same files, byte for byte, as the in-process run.
fn assert_same_files(got: &[(String, Vec<u8>)], reference: &[(String, Vec<u8>)], what: &str) {
    assert_eq!(
        got.iter().map(|(n, _)| n).collect::<Vec<_>>(),
        reference.iter().map(|(n, _)| n).collect::<Vec<_>>(),
        "{what}: different files"
    );
    for ((name, bytes), (_, want)) in got.iter().zip(reference) {
        assert!(
            bytes == want,
            "{what}: {name} differs from the in-process run"
        );
    }
}

fn run(scene: &Path, out: &Path, extra: &[&str]) -> String {
    let o = grainflow()
        .arg("run")
        .arg(scene)
        .arg("-q")
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("start grainflow");
    common::check(&o, &format!("grainflow run {extra:?}"));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What `grainflow check` prints for `scene` with `extra` arguments.
fn check(scene: &Path, extra: &[&str]) -> String {
    let o = grainflow()
        .arg("check")
        .arg(scene)
        .args(extra)
        .output()
        .expect("start grainflow check");
    common::check(&o, &format!("grainflow check {extra:?}"));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn workers_write_the_same_files_as_an_in_process_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write_scene(dir.path());
    let local = dir.path().join("local");
    run(&scene, &local, &["--threads", "2"]);
    let reference = files(&local);
    let names: Vec<&str> = reference.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"final_state.csv") && names.contains(&"stats.csv"));
    assert!(names.contains(&"pour.pvd"));
    // 24 blocks' pieces and the walls' drawing at each of the 4 frames.
    assert_eq!(names.iter().filter(|n| n.contains("_block")).count(), 96);
    assert_eq!(
        names.iter().filter(|n| n.ends_with("_walls.vtp")).count(),
        4
    );

    // An uneven placement: worker 0 holds 3 blocks, worker 1 the other 21.
    let placement = dir.path().join("uneven.txt");
    let lines: String = (0..24)
        .map(|b| format!("{b} {}\n", u32::from(b >= 3)))
        .collect();
    std::fs::write(&placement, format!("# block worker\n{lines}")).expect("placement");
    let placement = placement.display().to_string();
    let cases: [(&str, Vec<&str>); 3] = [
        ("2 workers", vec!["--workers", "2", "--threads", "1"]),
        ("3 workers", vec!["--workers", "3", "--threads", "1"]),
        (
            "2 workers, placement file",
            vec![
                "--workers",
                "2",
                "--threads",
                "1",
                "--placement",
                &placement,
            ],
        ),
    ];
    for (what, args) in cases {
        let out = dir.path().join(what.replace([' ', ','], "_"));
        let summary = run(&scene, &out, &args);
        // `grainflow check` previews the placement the run started with.
        let preview = check(&scene, &args);
        let (previewed, started) = (placement_figures(&preview), placement_figures(&summary));
        assert!(
            !started.0.is_empty() && !started.1.is_empty(),
            "{what}: {summary}"
        );
        assert_eq!(
            previewed, started,
            "{what}: check said\n{preview}\nthe run said\n{summary}"
        );
        let counts = blocks_per_worker(&summary);
        assert_eq!(counts.iter().sum::<usize>(), 24, "{what}: {summary}");
        if what.contains("placement") {
            assert_eq!(counts, vec![3, 21], "{what}: {summary}");
        }
        if what.starts_with('3') {
            assert_eq!(counts.len(), 3, "{what}: {summary}");
        }
        assert_same_files(&files(&out), &reference, what);
    }
    // With automatic blocks and the default threads, check must plan for the run's thread
    // count, or it previews other blocks.
    let auto = ["--workers", "2", "--set", "run.blocks=\"auto\""];
    let summary = run(
        &scene,
        &dir.path().join("auto"),
        &[&auto[..], &["--no-output"]].concat(),
    );
    let preview = check(&scene, &auto);
    // `blocks     2 × 2 × 3 = 12 on …` (check) or `…, blocks [2, 2, 3] on …` (run).
    let grid = |text: &str| -> Vec<u32> {
        let line = text
            .lines()
            .find(|l| l.starts_with("blocks") || l.contains(", blocks ["))
            .unwrap_or_default();
        let dims = line.rsplit("blocks ").next().unwrap_or_default();
        let dims = dims.split(" on ").next().unwrap_or_default();
        let dims = dims.split('=').next().unwrap_or_default();
        dims.split(|c: char| !c.is_ascii_digit())
            .filter_map(|d| d.parse().ok())
            .collect()
    };
    assert_eq!(grid(&preview).len(), 3, "{preview}");
    assert_eq!(
        grid(&preview),
        grid(&summary),
        "check said\n{preview}\nthe run said\n{summary}"
    );
    assert_eq!(
        placement_figures(&preview),
        placement_figures(&summary),
        "{preview}\n{summary}"
    );
}

#[test]
fn adaptive_steps_on_workers_write_the_in_process_files() {
    // The blocks end the run themselves when they reach the end time; the step sizes
    // travel in the halos, across workers too. The spheres are cohesive: the law's fifth
    // slot travels with the job and with every migrating block.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut text = common::pour_scene("hertz", "none");
    text.push_str("blocks = [2, 2, 2]\n\n[output]\nvtk_every = 2000\nstats_every = 100\n");
    let scene = dir.path().join("pour.toml");
    std::fs::write(&scene, text).expect("write scene");
    let sets = [
        "--set",
        "time.dt=\"adaptive\"",
        "--set",
        "time.end=0.04",
        "--set",
        "materials.glass.cohesion_energy_density=2e4",
    ];
    let local = dir.path().join("local");
    let summary = run(&scene, &local, &[&sets[..], &["--threads", "2"]].concat());
    assert!(summary.contains("adaptive steps"), "{summary}");
    assert!(summary.contains("+ sjkr"), "the cohesive law: {summary}");
    let reference = files(&local);
    assert!(reference.iter().any(|(n, _)| n == "final_state.csv"));
    let out = dir.path().join("workers");
    let args = [&sets[..], &["--workers", "2", "--threads", "1"]].concat();
    let distributed = run(&scene, &out, &args);
    assert_eq!(blocks_per_worker(&distributed).len(), 2, "{distributed}");
    assert_same_files(&files(&out), &reference, "2 workers");
    // Every block moving at every window boundary, the run ending inside a window, and
    // with 9 workers for 8 blocks one of them holding none in each window.
    for workers in ["2", "9"] {
        let out = dir.path().join(format!("balanced_{workers}"));
        let balance = ["--balance", "rotate", "--balance-every", "300"];
        let args = [
            &sets[..],
            &["--workers", workers, "--threads", "1"],
            &balance,
        ]
        .concat();
        let summary = run(&scene, &out, &args);
        let (moved, epochs) = migrations(&summary).unwrap_or_else(|| panic!("{summary}"));
        assert!(epochs >= 5 && moved >= 8 * epochs, "{summary}");
        assert_same_files(
            &files(&out),
            &reference,
            &format!("{workers} workers, rotating"),
        );
    }
}

#[test]
fn cluster_commands_refuse_foreign_credentials_and_other_scenes_then_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write_scene(dir.path());
    let certs = dir.path().join("certs");
    let rogue = dir.path().join("rogue");
    for (d, what) in [(&certs, "cluster"), (&rogue, "rogue")] {
        common::check(
            &grainflow()
                .args(["certs", "init"])
                .arg(d)
                .output()
                .expect("certs init"),
            &format!("certs init {what}"),
        );
        common::check(
            &grainflow()
                .args(["certs", "issue"])
                .arg(d)
                .arg("127.0.0.1")
                .output()
                .expect("certs issue"),
            &format!("certs issue {what}"),
        );
    }
    // A second init would lock every node out: refused.
    let again = grainflow()
        .args(["certs", "init"])
        .arg(&certs)
        .output()
        .expect("run");
    assert!(!again.status.success());

    let out = dir.path().join("cluster_out");
    let mut coordinator = grainflow()
        .arg("coordinator")
        .arg(&scene)
        .args(["--listen", "127.0.0.1:0", "--workers", "2", "-q", "--certs"])
        .arg(&certs)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start coordinator");
    let (addr, _stderr) = common::listening_addr(&mut coordinator);
    let worker = |certs: &Path, extra: &[&str]| {
        grainflow()
            .args(["worker", "--join", &addr, "--threads", "1", "--certs"])
            .arg(certs)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start worker")
    };

    // Garbage datagrams at the coordinator's port change nothing.
    let udp = std::net::UdpSocket::bind("127.0.0.1:0").expect("udp");
    for k in 0..50u8 {
        let junk: Vec<u8> = (0..(37 * u32::from(k) % 1200) as u8 + 1)
            .map(|i| i ^ k)
            .collect();
        let _ = udp.send_to(&junk, &addr);
    }
    // A worker holding another CA's credential is refused, and says why.
    let refused = worker(&rogue, &[])
        .wait_with_output()
        .expect("rogue worker");
    assert!(!refused.status.success(), "a rogue worker joined");
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        why.contains("certificate") || why.contains("TLS") || why.contains("handshake"),
        "rogue worker's error: {why}"
    );
    // A worker started with another scene is refused by the scene hash.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, pour().replace("seed = 11", "seed = 12")).expect("other scene");
    let other = other.display().to_string();
    let mismatch = worker(&certs, &["--scene", &other])
        .wait_with_output()
        .expect("worker");
    assert!(
        !mismatch.status.success(),
        "a worker of another scene joined"
    );
    let why = String::from_utf8_lossy(&mismatch.stderr);
    assert!(why.contains("scene hash mismatch"), "{why}");

    // The coordinator kept serving: two proper workers (one naming the scene) run it.
    let scene_arg = scene.display().to_string();
    let a = worker(&certs, &["--scene", &scene_arg]);
    let b = worker(&certs, &[]);
    for (w, what) in [(a, "worker a"), (b, "worker b")] {
        common::check(&w.wait_with_output().expect("worker"), what);
    }
    let done = coordinator.wait_with_output().expect("coordinator");
    common::check(&done, "coordinator");

    let local = dir.path().join("local");
    run(&scene, &local, &["--threads", "1"]);
    let want = std::fs::read(local.join("final_state.csv")).expect("local final state");
    let got = std::fs::read(out.join("final_state.csv")).expect("cluster final state");
    assert!(
        got == want,
        "the cluster run's final state differs from the in-process run"
    );
}

#[cfg(target_os = "linux")]
#[test]
fn killing_a_worker_stops_the_run_within_seconds_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write_scene(dir.path());
    let mut run = grainflow()
        .arg("run")
        .arg(&scene)
        .args(["-q", "--no-output", "--workers", "2", "--threads", "1"])
        .args(["--set", "time.steps=10000000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start run");
    let began = Instant::now();
    let workers = loop {
        let kids = common::children_of(run.id());
        if kids.len() == 2 {
            break kids;
        }
        assert!(
            began.elapsed() < Duration::from_secs(20),
            "workers did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    // Let the run get going, then kill one worker as a crash would.
    std::thread::sleep(Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-9", &workers[1].to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let killed = Instant::now();
    let deadline = killed + Duration::from_secs(10);
    loop {
        if run.try_wait().expect("try_wait").is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = run.kill();
            panic!("the run still runs 10 s after a worker was killed");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let took = killed.elapsed();
    let out = run.wait_with_output().expect("output");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "stopped {:.2} s after the kill: {stderr}",
        took.as_secs_f64()
    );
    assert!(!out.status.success(), "the run succeeded without a worker");
    assert!(
        stderr.contains("worker 0") || stderr.contains("worker 1"),
        "the error does not name the worker: {stderr}"
    );
    // No worker process is left behind (a zombie awaiting its reaper counts as gone).
    let alive = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| s.rsplit_once(')').map(|(_, r)| r.trim_start().to_string()))
            .is_some_and(|r| !r.starts_with('Z'))
    };
    let waited = Instant::now();
    while workers.iter().any(|&p| alive(p)) {
        assert!(
            waited.elapsed() < Duration::from_secs(5),
            "a worker process outlived the run"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn json_logs_are_one_object_per_line_from_coordinator_and_workers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write_scene(dir.path());
    let out = grainflow()
        .args(["--log-json", "--log-level", "info", "run"])
        .arg(&scene)
        .args(["-q", "--no-output", "--workers", "2", "--threads", "1"])
        .args(["--set", "time.steps=50"])
        .output()
        .expect("run");
    common::check(&out, "run with JSON logs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(lines.len() >= 3, "too few log lines: {stderr}");
    for line in &lines {
        assert!(
            line.starts_with('{') && line.ends_with('}') && line.contains("\"level\":\"INFO\""),
            "not a JSON log line: {line}"
        );
    }
    // Both sides log: the coordinator's joins and each worker's own line.
    assert!(stderr.contains("worker joined"), "{stderr}");
    assert!(stderr.contains("joined the run"), "{stderr}");
}

#[test]
fn blocks_migrating_every_window_give_the_in_process_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write_scene(dir.path());
    let local = dir.path().join("local");
    run(&scene, &local, &["--threads", "1"]);
    let reference = files(&local);
    // `rotate` moves every block to the next worker at every window boundary: all 24
    // blocks and all their neighbours migrate in the same epochs, 9 times in the run,
    // while halos, hand-offs and contact histories keep flowing.
    let history = dir.path().join("lb.jsonl");
    let history_arg = history.display().to_string();
    let cases: [(&str, Vec<&str>); 3] = [
        (
            "rotate on 2 workers",
            vec![
                "--workers",
                "2",
                "--balance",
                "rotate",
                "--balance-every",
                "300",
                "--lb-history",
                &history_arg,
            ],
        ),
        (
            "rotate on 3 workers, checkpoints",
            vec![
                "--workers",
                "3",
                "--balance",
                "rotate",
                "--balance-every",
                "250",
                "--set",
                "output.checkpoint_every=400",
            ],
        ),
        (
            "refine, one slow worker",
            vec![
                "--workers",
                "2",
                "--balance",
                "refine",
                "--balance-every",
                "200",
                "--worker-slowdown",
                "1:3",
            ],
        ),
    ];
    for (what, args) in cases {
        let out = dir.path().join(what.replace([' ', ','], "_"));
        let mut args = args.clone();
        args.extend(["--threads", "1"]);
        let summary = run(&scene, &out, &args);
        if what.starts_with("rotate") {
            let (moved, epochs) =
                migrations(&summary).unwrap_or_else(|| panic!("{what}: {summary}"));
            assert!(epochs >= 9, "{what}: {epochs} epochs");
            if what.ends_with("checkpoints") {
                // Checkpoints cut the windows without moving anything.
                assert_eq!(moved % 24, 0, "{what}: whole windows move");
                assert!(moved >= 24 * 9 && moved < 24 * epochs, "{what}: {moved}");
                assert!(
                    summary.contains("checkpoints: 8 written"),
                    "{what}: checkpoints at 400, 800, …, 2800 and the last step: {summary}"
                );
                assert!(
                    out.join("checkpoint.gfc").exists(),
                    "{what}: the finished run's checkpoint is gone"
                );
            } else {
                assert_eq!(
                    moved,
                    24 * epochs,
                    "{what}: every block moves at every boundary"
                );
            }
        }
        if what.ends_with("slow worker") {
            // The slowdown sleeps twice each block step's own time: at least two thirds of
            // the slowed worker's compute time is off the CPU, and its summary says so.
            // (Local worker 1 is slowed; worker ids follow the order of joining.)
            let share = [0, 1]
                .map(|k| off_cpu_share(&summary, k).unwrap_or_else(|| panic!("{what}: {summary}")))
                .into_iter()
                .fold(0.0, f64::max);
            assert!(
                share > 0.6,
                "{what}: off the CPU {share:.3} of compute: {summary}"
            );
        }
        assert_same_files(&files(&out), &reference, what);
    }
    // The recorded history replays offline and draws.
    let text = std::fs::read_to_string(&history).expect("history written");
    assert!(text.lines().count() >= 10, "history: {text}");
    let sim = grainflow()
        .args(["lb-sim"])
        .arg(&history)
        .args([
            "--strategy",
            "refine",
            "--workers",
            "8",
            "--blocks-scale",
            "2x2x2",
        ])
        .output()
        .expect("lb-sim");
    common::check(&sim, "lb-sim on the recorded history");
    let png = dir.path().join("load.png");
    let plot = grainflow()
        .args(["plot", "lb"])
        .arg(&history)
        .arg("-o")
        .arg(&png)
        .output()
        .expect("plot");
    common::check(&plot, "plot lb on the recorded history");
    assert!(std::fs::metadata(&png)
        .map(|m| m.len() > 10_000)
        .unwrap_or(false));
}
