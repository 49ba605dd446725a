//! Checkpoint and restart through the command line. A run killed with SIGKILL after it
//! wrote a checkpoint, then resumed with `--resume` on another thread count, must end in
//! the state of a run that went straight through without checkpoints, and leave the same
//! statistics file, VTK series and final state, byte for byte. A checkpoint must be refused
//! for another scene, when damaged or when missing, with a message that says so; and a
//! fresh run must remove the checkpoint its output directory held.

mod checkpoint_cli;
mod common;
use checkpoint_cli::{assert_same_output, copy_output, run_args, run_err, run_ok, scene};
use common::children_of;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Resumes the run of `scene` in each output directory of `on` with its arguments, and
/// asserts that it continued from a checkpoint (that of step 2000, as the kill past frame
/// 2500 leaves it, or a later one on a loaded machine) and ended with the files of the
/// straight run (in `straight`).
fn resume_each(cwd: &Path, scene: &str, on: &[(&str, &[&str])]) {
    for &(dir, how) in on {
        let mut extra = how.to_vec();
        extra.push("--resume");
        let summary = run_ok(&run_args(scene, dir, &extra), cwd);
        assert_resumed(&summary);
        assert_same_output(cwd, scene, "straight", dir);
    }
}

/// Asserts that a run's summary says it resumed from a checkpoint of step 2000 or later.
fn assert_resumed(summary: &str) {
    let step = summary
        .lines()
        .find_map(|l| l.strip_prefix("resumed from the checkpoint of step "))
        .and_then(|s| s.trim().parse::<u64>().ok());
    assert!(step.is_some_and(|s| s >= 2000), "{summary}");
}

/// Waits at most `limit` for `child` to exit, reading its output meanwhile; kills it and
/// fails past the limit (a hang must fail the test, not block it).
fn finish_within(mut child: KillOnDrop, limit: Duration, what: &str) -> std::process::Output {
    use std::io::Read;
    let read = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_end(&mut bytes);
            }
            bytes
        })
    };
    let c = child.child();
    let stdout = read(c.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let stderr = read(c.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let began = Instant::now();
    let status = loop {
        if let Some(status) = child.child().try_wait().expect("poll") {
            break status;
        }
        assert!(began.elapsed() < limit, "{what} still runs after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    drop(child.release());
    std::process::Output {
        status,
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
    }
}

/// A child process killed when dropped, so that a failed assertion leaves no run behind.
struct KillOnDrop(Option<std::process::Child>);

impl KillOnDrop {
    fn child(&mut self) -> &mut std::process::Child {
        self.0.as_mut().expect("the child is held until dropped")
    }

    /// The child, no longer killed on drop.
    fn release(mut self) -> std::process::Child {
        self.0.take().expect("the child is held until released")
    }
}

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(child) = self.0.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Waits (two minutes at most) until `file` exists: a run has written that frame.
fn wait_for(file: &Path) {
    let began = Instant::now();
    while !file.exists() {
        assert!(
            began.elapsed() < Duration::from_secs(120),
            "no {} after two minutes",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A temporary directory holding the scene (its path returned) and the output of a run of
/// it straight through with `threads` threads and no checkpoints, in `straight/`.
fn with_straight_run(threads: &str) -> (tempfile::TempDir, String) {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let scene = scene(tmp.path());
    let straight = ["--threads", threads, "--set", "output.checkpoint_every=0"];
    run_ok(&run_args(&scene, "straight", &straight), tmp.path());
    (tmp, scene)
}

/// Starts `grainflow` with `args` in `cwd` and kills it with SIGKILL once `frame` exists
/// (within two minutes), asserting that it was still running then.
fn kill_after(args: &[&str], cwd: &Path, frame: &Path) {
    let child = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start grainflow");
    let mut child = KillOnDrop(Some(child));
    wait_for(frame);
    let running = child.child().try_wait().expect("poll the run").is_none();
    drop(child);
    assert!(
        running,
        "the run ended before it could be killed: raise its steps"
    );
}

#[test]
fn a_killed_run_resumed_from_its_checkpoint_ends_as_if_never_stopped() {
    let (tmp, scene) = with_straight_run("1");
    let cwd = tmp.path();
    assert!(!cwd.join("straight/checkpoint.gfc").exists());

    // Killed once it has written statistics rows and a VTK frame (step 2500) past its
    // checkpoint of step 2000, which the resumed run must cut back.
    let frame = cwd.join("killed/frames/step000002500_block00003.vtp");
    kill_after(
        &run_args(&scene, "killed", &["--threads", "2"]),
        cwd,
        &frame,
    );
    let checkpoint = cwd.join("killed/checkpoint.gfc");
    assert!(checkpoint.exists(), "no checkpoint by step 2500");
    let rows = |dir: &str| {
        std::fs::read_to_string(cwd.join(dir).join("stats.csv")).map_or(0, |t| t.lines().count())
    };
    // A header, a row every 100 steps from step 0: more than the 21 rows up to step 2000.
    assert!(rows("killed") > 21, "no statistics row past the checkpoint");
    assert!(
        rows("killed") < rows("straight"),
        "the killed run wrote all its rows"
    );
    copy_output(&cwd.join("killed"), &cwd.join("copied"));
    copy_output(&cwd.join("killed"), &cwd.join("reused"));

    // Rerunning without --resume would destroy the interrupted run's state: refused, with
    // another duration too (the checkpoint could continue to it).
    for steps in [&[][..], &["--set", "time.steps=10"][..]] {
        let rerun = run_err(&run_args(&scene, "killed", steps), cwd);
        assert!(
            rerun.contains("--resume") && rerun.contains("step 2000"),
            "{rerun}"
        );
    }
    assert!(checkpoint.exists());
    // The checkpoint of another scene, a damaged one, a missing one.
    let other_scene = ["--resume", "--set", "materials.glass.friction=0.3"];
    let other = run_err(&run_args(&scene, "killed", &other_scene), cwd);
    assert!(other.contains("another scene"), "{other}");
    let bytes = std::fs::read(&checkpoint).expect("read the checkpoint");
    let cut = cwd.join("cut.gfc");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let cut = format!("--resume={}", cut.display());
    let damaged = run_err(&run_args(&scene, "killed", &[&cut]), cwd);
    assert!(damaged.contains("damaged"), "{damaged}");
    let missing = run_err(&run_args(&scene, "nowhere", &["--resume"]), cwd);
    assert!(missing.contains("no checkpoint at"), "{missing}");

    // Resumed in place on one thread, and from a copy of the directory on two workers.
    let on = [
        ("killed", &["--threads", "1"][..]),
        ("copied", &["--workers", "2"][..]),
    ];
    resume_each(cwd, &scene, &on);

    // Statistics that are not the checkpoint's run's (a reused directory) are refused.
    let stats = cwd.join("reused/stats.csv");
    let text = std::fs::read_to_string(&stats).expect("read the statistics");
    let mut lines: Vec<&str> = text.lines().collect();
    lines.swap(2, 3);
    std::fs::write(&stats, lines.join("\n") + "\n").expect("write");
    let foreign = run_err(&run_args(&scene, "reused", &["--resume"]), cwd);
    assert!(foreign.contains("not the statistics"), "{foreign}");

    // A fresh run of another scene into a directory drops the checkpoint there.
    let fresh = [
        "--set",
        "materials.glass.friction=0.3",
        "--set",
        "output.checkpoint_every=0",
    ];
    run_ok(&run_args(&scene, "reused", &fresh), cwd);
    assert!(
        !cwd.join("reused/checkpoint.gfc").exists(),
        "the stale checkpoint is still there"
    );
}

// Linux only: elsewhere local workers outlive a coordinator killed with SIGKILL by a few
// seconds and would write into the directory being copied.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_run_on_workers_resumes_on_other_workers_and_in_process() {
    let (tmp, scene) = with_straight_run("2");
    let cwd = tmp.path();

    // The coordinator killed past its checkpoint of step 2000: its workers lose it and
    // stop; the checkpoint holds the blocks they had frozen there.
    let frame = cwd.join("killed/frames/step000002500_block00003.vtp");
    let on_workers = ["--workers", "2", "--threads", "1"];
    kill_after(&run_args(&scene, "killed", &on_workers), cwd, &frame);
    assert!(cwd.join("killed/checkpoint.gfc").exists(), "no checkpoint");
    copy_output(&cwd.join("killed"), &cwd.join("copied"));

    // On three workers in place (other placements, 4 blocks on 3 workers), and in-process
    // from a copy: both as if the run had never stopped.
    let on = [
        ("killed", &["--workers", "3"][..]),
        ("copied", &["--threads", "2"][..]),
    ];
    resume_each(cwd, &scene, &on);
}

#[cfg(target_os = "linux")]
#[test]
fn a_run_on_workers_that_loses_one_recovers_from_its_checkpoint() {
    let (tmp, scene) = with_straight_run("2");
    let cwd = tmp.path();

    // One worker process killed past the checkpoint of step 2000, as a crash would.
    let on_workers = ["--workers", "2", "--threads", "1"];
    let run = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(run_args(&scene, "lossy", &on_workers))
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start grainflow");
    let mut run = KillOnDrop(Some(run));
    wait_for(&cwd.join("lossy/frames/step000002500_block00003.vtp"));
    let workers = children_of(run.child().id());
    assert_eq!(workers.len(), 2, "two worker processes: {workers:?}");
    let killed = Command::new("kill")
        .args(["-9", &workers[1].to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let out = finish_within(run, Duration::from_secs(180), "the recovering run");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "the run failed: {stderr}\n{stdout}");
    assert!(
        stdout.contains("recovered: worker") && stdout.contains("lost at step"),
        "{stdout}"
    );
    assert_resumed(&stdout);
    assert!(
        stderr.contains("new worker processes resume from") && stderr.contains("checkpoint.gfc"),
        "{stderr}"
    );
    assert_same_output(cwd, &scene, "straight", "lossy");
}

/// Starts `grainflow` with `args` in `cwd`, its stdout piped.
fn start(cwd: &Path, args: &[&str], stderr: Stdio) -> KillOnDrop {
    let child = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .expect("start grainflow");
    KillOnDrop(Some(child))
}

/// A cluster run's coordinator in `cwd` (credentials made there), for `workers` workers,
/// writing to `cluster/` and recovering once, with `extra` arguments; returns it, the
/// arguments of a rejoining worker, and the thread gathering its log.
fn cluster(
    cwd: &Path,
    scene: &str,
    workers: &str,
    extra: &[&str],
) -> (KillOnDrop, Vec<String>, std::thread::JoinHandle<String>) {
    run_ok(&["certs", "init", "certs"], cwd);
    run_ok(&["certs", "issue", "certs", "127.0.0.1"], cwd);
    let mut args = vec![
        "coordinator",
        scene,
        "-q",
        "--listen",
        "127.0.0.1:0",
        "--workers",
        workers,
        "--certs",
        "certs",
        "--out",
        "cluster",
        "--max-recoveries",
        "1",
    ];
    args.extend_from_slice(extra);
    let mut coordinator = start(cwd, &args, Stdio::piped());
    let (addr, stderr) = common::listening_addr(coordinator.child());
    // Drain the coordinator's log so that it never blocks on a full pipe.
    let log = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    let worker = [
        "worker",
        "--join",
        &addr,
        "--threads",
        "1",
        "--certs",
        "certs",
        "--rejoin",
        "--rejoin-timeout",
        "30",
    ];
    (coordinator, worker.map(String::from).to_vec(), log)
}

/// Waits for the coordinator of a recovering cluster run and its `workers` (named), and
/// asserts that all succeeded, that the run resumed from a checkpoint, and returns the
/// coordinator's stdout and log.
fn finish_cluster(
    coordinator: KillOnDrop,
    log: std::thread::JoinHandle<String>,
    workers: Vec<(KillOnDrop, &str)>,
) -> (String, String) {
    let out = finish_within(coordinator, Duration::from_secs(180), "the coordinator");
    let log = log.join().unwrap_or_default();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "the coordinator failed: {log}\n{stdout}"
    );
    assert!(stdout.contains("recovered: worker"), "{stdout}");
    assert_resumed(&stdout);
    assert!(log.contains("waiting for the workers to rejoin"), "{log}");
    for (w, what) in workers {
        let done = finish_within(w, Duration::from_secs(60), what);
        assert!(done.status.success(), "{what} failed");
    }
    (stdout, log)
}

#[cfg(target_os = "linux")]
#[test]
fn a_cluster_run_that_loses_a_worker_recovers_with_a_replacement() {
    let (tmp, scene) = with_straight_run("2");
    let cwd = tmp.path();
    let (coordinator, worker, log) = cluster(cwd, &scene, "2", &[]);
    let worker: Vec<&str> = worker.iter().map(String::as_str).collect();
    let a = start(cwd, &worker, Stdio::null());
    let mut b = start(cwd, &worker, Stdio::null());
    wait_for(&cwd.join("cluster/frames/step000002500_block00003.vtp"));
    // Worker b's node dies; a replacement is started, which joins the recovery.
    let _ = b.child().kill();
    let c = start(cwd, &worker, Stdio::null());
    let survivors = vec![(a, "the surviving worker"), (c, "the replacement")];
    let (stdout, _) = finish_cluster(coordinator, log, survivors);
    assert!(!stdout.contains("regrouped"), "{stdout}");
    assert_same_output(cwd, &scene, "straight", "cluster");
}

#[cfg(target_os = "linux")]
#[test]
fn a_cluster_run_that_loses_a_node_for_good_goes_on_with_the_others() {
    let (tmp, scene) = with_straight_run("2");
    let cwd = tmp.path();
    let (coordinator, worker, log) = cluster(cwd, &scene, "3", &["--regroup-timeout", "3"]);
    let worker: Vec<&str> = worker.iter().map(String::as_str).collect();
    let a = start(cwd, &worker, Stdio::null());
    let b = start(cwd, &worker, Stdio::null());
    let mut c = start(cwd, &worker, Stdio::null());
    wait_for(&cwd.join("cluster/frames/step000002500_block00003.vtp"));
    // Worker c's node dies and nothing replaces it: after 3 s the run goes on with two.
    let _ = c.child().kill();
    let survivors = vec![(a, "a surviving worker"), (b, "the other survivor")];
    let (stdout, log) = finish_cluster(coordinator, log, survivors);
    let line = "regrouped: only 2 of 3 workers rejoined within 3 s: the run goes on with 2";
    assert!(stdout.contains(line), "{stdout}\n{log}");
    assert!(stdout.contains("2 worker(s)"), "{stdout}");
    assert_same_output(cwd, &scene, "straight", "cluster");
}

/// Adaptive steps (`time.dt = "adaptive"`): the blocks end the run at its end time, in
/// whichever segment between checkpoints holds it. A run with checkpoints on 3 workers
/// whose blocks all migrate every 500 steps, and one killed and resumed in-process on
/// another thread count and on 2 workers, end with the files of the run without
/// checkpoints.
#[test]
fn an_adaptive_run_killed_and_resumed_ends_as_if_never_stopped() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let cwd = tmp.path();
    let scene = adaptive_scene(cwd);
    let straight = ["--threads", "2", "--set", "output.checkpoint_every=0"];
    run_ok(&run_args(&scene, "straight", &straight), cwd);
    let migrating = [
        "--workers",
        "3",
        "--balance",
        "rotate",
        "--balance-every",
        "500",
    ];
    let through = run_ok(&run_args(&scene, "through", &migrating), cwd);
    let written = through
        .lines()
        .find_map(|l| l.strip_prefix("checkpoints: "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse::<u64>().ok());
    assert!(written.is_some_and(|n| n >= 10), "{through}");
    assert!(through.contains("adaptive steps"), "{through}");
    assert_same_output(cwd, &scene, "straight", "through");

    let frame = cwd.join("killed/frames/step000002500_block00003.vtp");
    kill_after(
        &run_args(&scene, "killed", &["--threads", "2"]),
        cwd,
        &frame,
    );
    assert!(cwd.join("killed/checkpoint.gfc").exists(), "no checkpoint");
    copy_output(&cwd.join("killed"), &cwd.join("copied"));
    let on = [
        ("killed", &["--threads", "1"][..]),
        ("copied", &["--workers", "2"][..]),
    ];
    resume_each(cwd, &scene, &on);
}

/// The checkpoint scene with adaptive steps: about 15 000 of them (20 000 at the
/// fixed-fraction step). Returns its path.
/// The checkpoint scene with adaptive steps, without its inlet (inlets need fixed steps).
fn adaptive_scene(dir: &Path) -> String {
    let text = std::fs::read_to_string(scene(dir)).expect("read the scene");
    let text = match text.find("\n[[inlets]]") {
        Some(at) => text[..at].to_string(),
        None => text,
    };
    let text = text.replace("steps = 20000", "dt = \"adaptive\"\nend = 0.147");
    assert!(text.contains("adaptive"), "the scene was not rewritten");
    let path = dir.join("adaptive.toml");
    std::fs::write(&path, text).expect("write the scene");
    path.to_string_lossy().into_owned()
}

/// With `run.blocks = "auto"`, a resumed run keeps the checkpoint's blocks, and the plan's
/// checks judge those: with `time.adapt_every = 1`, the 2 × 2 × 2 blocks planned for one
/// thread pass, the 2 × 2 × 3 that "auto" plans for two would not. (The scene's 600
/// spheres would get one block by default: `run.min_particles_per_block = 1` lets "auto"
/// plan by threads alone.)
#[test]
fn a_resumed_run_is_planned_with_its_checkpoints_blocks() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let cwd = tmp.path();
    let scene = adaptive_scene(cwd);
    let auto = [
        "--set",
        "run.blocks=\"auto\"",
        "--set",
        "run.min_particles_per_block=1",
        "--set",
        "time.adapt_every=1",
    ];
    let with = |extra: &[&'static str]| [&auto[..], extra].concat();
    let straight = with(&["--threads", "1", "--set", "output.checkpoint_every=0"]);
    let planned = run_ok(&run_args(&scene, "straight", &straight), cwd);
    assert!(planned.contains("blocks [2, 2, 2]"), "{planned}");
    let two = run_err(
        &run_args(&scene, "refused", &with(&["--threads", "2"])),
        cwd,
    );
    assert!(two.contains("time.adapt_every = 1"), "{two}");

    let frame = cwd.join("killed/frames/step000002500_block00003.vtp");
    kill_after(
        &run_args(&scene, "killed", &with(&["--threads", "1"])),
        cwd,
        &frame,
    );
    resume_each(cwd, &scene, &[("killed", &with(&["--threads", "2"]))]);
}
