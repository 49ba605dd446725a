//! A cluster whose hosts write to disks of their own: a relative output directory names a
//! directory on each host, so each worker must clear its own `frames/` as the coordinator
//! clears its own, when a run starts afresh and when a finished run is extended. Here the
//! two "hosts" are two working directories on one machine.

mod checkpoint_cli;
mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use checkpoint_cli::{output_files, run_args, run_ok, scene};

/// `grainflow coordinator SCENE --out out EXTRA…` started in `coordinator_host`, with two
/// workers of one thread started in `worker_host`; all must succeed.
fn run_cluster(
    coordinator_host: &Path,
    worker_host: &Path,
    certs: &str,
    scene: &str,
    extra: &[&str],
) {
    let grainflow = |cwd: &Path| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainflow"));
        cmd.current_dir(cwd);
        cmd
    };
    let mut coordinator = grainflow(coordinator_host)
        .args([
            "coordinator",
            scene,
            "--listen",
            "127.0.0.1:0",
            "--workers",
            "2",
        ])
        .args(["-q", "--certs", certs, "--out", "out"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coordinator");
    let (addr, _stderr) = common::listening_addr(&mut coordinator);
    let workers: Vec<_> = (0..2)
        .map(|_| {
            grainflow(worker_host)
                .args([
                    "worker",
                    "--join",
                    &addr,
                    "--threads",
                    "1",
                    "--certs",
                    certs,
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("start a worker")
        })
        .collect();
    for w in workers {
        common::check(&w.wait_with_output().expect("worker"), "worker");
    }
    let done = coordinator.wait_with_output().expect("coordinator");
    common::check(&done, &format!("coordinator {extra:?}"));
}

/// The VTK pieces in `dir/frames/`, by name.
fn pieces(dir: &Path) -> Vec<String> {
    output_files(dir)
        .into_iter()
        .map(|(name, _)| name)
        .filter(|name| name.ends_with(".vtp"))
        .collect()
}

/// Workers writing to a directory of their own remove the pieces an earlier run left there
/// (other files stay), and an extended run removes its first run's last frame there: the
/// coordinator's files with the workers' pieces are then those of one in-process run that
/// went straight to the new end, byte for byte.
#[test]
fn workers_clear_their_own_output_directory_as_the_coordinator_does() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let cwd = tmp.path();
    let scene = scene(cwd);
    let certs = cwd.join("certs").display().to_string();
    common::check(
        &common::grainflow(&["certs", "init", &certs], cwd),
        "certs init",
    );
    common::check(
        &common::grainflow(&["certs", "issue", &certs, "127.0.0.1"], cwd),
        "certs issue",
    );
    let (coordinator_host, worker_host) = (cwd.join("host_a"), cwd.join("host_b"));
    let worker_frames = worker_host.join("out/frames");
    std::fs::create_dir_all(&coordinator_host).expect("host a");
    std::fs::create_dir_all(&worker_frames).expect("host b");
    // What an earlier run of 9000 steps left on the workers' host, and a file of the user's.
    let stale = worker_frames.join("step000009000_block00003.vtp");
    std::fs::write(&stale, "an earlier run's piece").expect("stale piece");
    std::fs::write(worker_frames.join("notes.txt"), "mine").expect("user's file");

    run_cluster(
        &coordinator_host,
        &worker_host,
        &certs,
        &scene,
        &["--set", "time.steps=3500"],
    );
    assert!(
        !stale.exists(),
        "the earlier run's piece lingers on the workers' host"
    );
    assert!(
        worker_frames.join("notes.txt").exists(),
        "a file that is no piece was removed"
    );
    let first = pieces(&worker_host.join("out"));
    let last_frame = "frames/step000003500_block00000.vtp".to_string();
    assert!(first.contains(&last_frame), "{first:?}");
    // The coordinator draws the walls; the blocks' pieces are all on the workers' host.
    let drawn = pieces(&coordinator_host.join("out"));
    assert!(
        !drawn.is_empty() && drawn.iter().all(|n| n.ends_with("_walls.vtp")),
        "{drawn:?}"
    );

    let longer = ["--set", "time.steps=6000", "--resume"];
    run_cluster(&coordinator_host, &worker_host, &certs, &scene, &longer);
    let straight = ["--set", "time.steps=6000", "--threads", "2"];
    run_ok(&run_args(&scene, "straight", &straight), cwd);

    let mut got: Vec<(String, Vec<u8>)> = output_files(&coordinator_host.join("out"));
    got.extend(
        output_files(&worker_host.join("out"))
            .into_iter()
            .filter(|(name, _)| name.contains("_block")),
    );
    got.sort();
    let want = output_files(&cwd.join("straight"));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&got),
        names(&want),
        "the files of the extended cluster run"
    );
    assert!(!names(&got).contains(&last_frame));
    for ((name, x), (_, y)) in got.iter().zip(&want) {
        assert!(x == y, "{name} differs from the straight in-process run's");
    }
}
