//! A cluster run across two hosts on an Ethernet LAN: two network namespaces joined by a
//! veth pair with a 1500-byte MTU, the coordinator and one worker on one, the other worker
//! on the other. The run must end in the in-process run's final state bit for bit, and the
//! halo link must settle on packets the link carries: path-MTU discovery climbs from 1200
//! bytes towards the 6000-byte bound between hosts and stops at Ethernet's size, with next to
//! nothing lost.
//!
//! Making namespaces needs root and iproute2; where either is missing the test prints why
//! and checks nothing.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Two namespaces `a` (address `.1`) and `b` (`.2`) on one veth link; deleted on drop.
struct Hosts {
    a: String,
    b: String,
    subnet: String,
}

impl Hosts {
    /// The two hosts, or why they cannot be made here.
    fn create() -> Result<Hosts, String> {
        let pid = std::process::id();
        let hosts = Hosts {
            a: format!("gf-a-{pid}"),
            b: format!("gf-b-{pid}"),
            subnet: format!("10.213.{}", pid % 250),
        };
        let (va, vb) = (format!("gfa{pid}"), format!("gfb{pid}"));
        let (ip_a, ip_b) = (hosts.addr(1), hosts.addr(2));
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", &hosts.a],
            vec!["netns", "add", &hosts.b],
            vec!["link", "add", &va, "type", "veth", "peer", "name", &vb],
            vec!["link", "set", &va, "netns", &hosts.a],
            vec!["link", "set", &vb, "netns", &hosts.b],
        ];
        for step in steps {
            hosts.ip(&step)?;
        }
        for (ns, addr, dev) in [(&hosts.a, &ip_a, &va), (&hosts.b, &ip_b, &vb)] {
            let addr = format!("{addr}/24");
            hosts.ip(&["-n", ns, "addr", "add", &addr, "dev", dev])?;
            hosts.ip(&["-n", ns, "link", "set", dev, "mtu", "1500", "up"])?;
            hosts.ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }

    fn ip(&self, args: &[&str]) -> Result<(), String> {
        let out = Command::new("ip")
            .args(args)
            .output()
            .map_err(|e| format!("cannot run ip: {e}"))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(format!(
                "ip {}: {}",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr).trim()
            ))
        }
    }

    /// Host `k`'s address (1 or 2).
    fn addr(&self, k: u8) -> String {
        format!("{}.{k}", self.subnet)
    }

    /// `grainflow ARGS` on host `ns`, in `cwd`.
    fn grainflow(&self, ns: &str, cwd: &Path, args: &[&str]) -> Command {
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", ns, env!("CARGO_BIN_EXE_grainflow")])
            .args(args)
            .current_dir(cwd);
        cmd
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth pair, and so the pair.
        for ns in [&self.a, &self.b] {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// The value after `key=` in `line`.
fn field(line: &str, key: &str) -> u64 {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.parse().ok())
        .unwrap_or_else(|| panic!("no {key} in {line}"))
}

/// The packet size, datagrams sent and datagrams lost that a worker logged for its halo link.
fn halo_link(stderr: &str) -> (u64, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.contains("halo link"))
        .unwrap_or_else(|| panic!("no halo link figures in:\n{stderr}"));
    (
        field(line, "mtu="),
        field(line, "sent="),
        field(line, "lost="),
    )
}

#[test]
fn two_hosts_on_an_ethernet_link_give_the_in_process_state() {
    let hosts = match Hosts::create() {
        Ok(hosts) => hosts,
        Err(why) => {
            eprintln!("skipped: two network namespaces cannot be made here ({why})");
            return;
        }
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let cwd = dir.path();
    let scene: PathBuf = [env!("CARGO_MANIFEST_DIR"), "examples", "block_settle.toml"]
        .iter()
        .collect();
    let scene = scene.display().to_string();
    // 32 000 spheres: halo frames of tens of kB, many packets per step over the link.
    let sets = ["--set", "time.steps=300", "--set", "output.vtk_every=0"];

    let certs = cwd.join("certs").display().to_string();
    common::check(
        &common::grainflow(&["certs", "init", &certs], cwd),
        "certs init",
    );
    for k in [1, 2] {
        let name = hosts.addr(k);
        common::check(
            &common::grainflow(&["certs", "issue", &certs, &name], cwd),
            "certs issue",
        );
    }

    let out = cwd.join("cluster").display().to_string();
    let listen = format!("{}:0", hosts.addr(1));
    let mut coordinator: Child = hosts
        .grainflow(
            &hosts.a,
            cwd,
            &[
                "coordinator",
                &scene,
                "--listen",
                &listen,
                "--workers",
                "2",
                "-q",
                "--certs",
                &certs,
                "--out",
                &out,
            ],
        )
        .args(sets)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start coordinator");
    let (addr, _stderr) = common::listening_addr(&mut coordinator);
    let worker = |ns: &str| {
        hosts
            .grainflow(
                ns,
                cwd,
                &[
                    "worker",
                    "--join",
                    &addr,
                    "--threads",
                    "1",
                    "--certs",
                    &certs,
                    "--log-level",
                    "info",
                ],
            )
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start worker")
    };
    let (a, b) = (worker(&hosts.a), worker(&hosts.b));
    let logs: Vec<String> = [(a, "worker on host a"), (b, "worker on host b")]
        .into_iter()
        .map(|(w, what)| {
            let done = w.wait_with_output().expect("worker");
            common::check(&done, what);
            String::from_utf8_lossy(&done.stderr).into_owned()
        })
        .collect();
    common::check(
        &coordinator.wait_with_output().expect("coordinator"),
        "coordinator",
    );

    for log in &logs {
        let (mtu, sent, lost) = halo_link(log);
        assert!(
            (1201..=1472).contains(&mtu),
            "packet size {mtu}: discovery should climb past 1200 and stop at what a \
             1500-byte link carries"
        );
        assert!(
            lost * 100 <= sent,
            "{lost} of {sent} datagrams lost on the link"
        );
    }

    let local = cwd.join("local").display().to_string();
    let mut args = vec!["run", &scene, "-q", "--threads", "1", "--out", &local];
    args.extend(sets);
    common::check(&common::grainflow(&args, cwd), "in-process run");
    let want = std::fs::read(cwd.join("local/final_state.csv")).expect("in-process state");
    let got = std::fs::read(cwd.join("cluster/final_state.csv")).expect("cluster state");
    assert!(
        got == want,
        "the two-host run's final state differs from the in-process run"
    );
}
