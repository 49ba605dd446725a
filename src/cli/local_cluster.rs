//! The local cluster behind `grainflow run --workers N`: an ephemeral CA and credential in
//! a private temporary directory, and worker processes of this executable that die with
//! the process that started them.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};

use grainflow_runtime::net::{CaCertificate, ClusterCa, NodeCredential};

/// Makes the process `cmd` starts get SIGKILL when this process dies, on Linux: local
/// workers must not outlive a coordinator killed with SIGKILL (which runs no destructor),
/// or they would go on writing VTK pieces into the output directory for a few seconds,
/// until they find the coordinator lost, while the user may already be resuming the run.
/// Elsewhere they stop at that point on their own.
fn die_with_this_process(cmd: &mut Command) {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        let parent = std::process::id();
        // SAFETY: between fork and exec the closure calls only `prctl` and `getppid`, both
        // async-signal-safe, and allocates nothing. The signal is tied to the thread that
        // forks: the spawner runs on the thread that runs the whole distributed run.
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) == -1 {
                    return Err(std::io::Error::last_os_error());
                }
                // This process may have died before the call: then the signal never comes.
                if libc::getppid() as u32 != parent {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            });
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = cmd;
}

/// Worker processes of a local cluster, and the ephemeral credentials they share.
///
/// Dropping it kills the workers still running and removes the credentials.
pub(super) struct LocalCluster {
    dir: PathBuf,
    children: Vec<(usize, Child)>,
}

/// Starts the worker processes of a [`LocalCluster`].
pub(super) struct Spawner {
    dir: PathBuf,
}

impl Spawner {
    /// Starts `workers` worker processes of this executable joining `join`, with `threads`
    /// compute threads each. On failure the processes already started are killed. On
    /// Linux they get SIGKILL when the calling *thread* ends (`PR_SET_PDEATHSIG` follows
    /// the thread that forked): call it from a thread that lives as long as the run.
    pub(super) fn spawn(
        self,
        join: SocketAddr,
        workers: usize,
        threads: usize,
        log_level: &str,
        log_json: bool,
        slowdowns: &[(usize, f64)],
    ) -> anyhow::Result<Vec<(usize, Child)>> {
        let exe = std::env::current_exe().context("cannot find this program's executable")?;
        let mut children = Vec::with_capacity(workers);
        for k in 0..workers {
            let mut cmd = Command::new(&exe);
            die_with_this_process(&mut cmd);
            if log_json {
                cmd.arg("--log-json");
            }
            let slowdown = slowdowns
                .iter()
                .rev()
                .find(|(w, _)| *w == k)
                .map_or(1.0, |s| s.1);
            let spawned = cmd
                .arg("--log-level")
                .arg(log_level)
                .arg("worker")
                .arg("--join")
                .arg(join.to_string())
                .arg("--certs")
                .arg(&self.dir)
                .arg("--name")
                .arg(LOCAL_NAME)
                .arg("--threads")
                .arg(threads.to_string())
                .arg("--slowdown")
                .arg(slowdown.to_string())
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn();
            match spawned {
                Ok(child) => {
                    tracing::info!(process = k, pid = child.id(), "worker process started");
                    children.push((k, child));
                }
                Err(e) => {
                    for (_, mut child) in children {
                        let _ = child.kill();
                        let _ = child.wait();
                    }
                    return Err(anyhow::anyhow!(
                        "cannot start worker process {k} ({}): {e}",
                        exe.display()
                    ));
                }
            }
        }
        Ok(children)
    }
}

/// Credential name of every node of a local cluster.
const LOCAL_NAME: &str = "127.0.0.1";

/// Removes the credentials left in the temporary directory by local clusters whose process
/// is gone (killed with SIGKILL, which runs no destructor): they hold a private key. Linux
/// only (a process is known alive by `/proc`); best effort. Only this user's directories
/// named exactly as [`LocalCluster::new`] names them, and more than ten minutes old: a
/// cluster of a process in another PID namespace sharing this `/tmp` looks dead here, but
/// needs its credentials only while its workers start.
#[cfg(target_os = "linux")]
fn remove_stale_clusters() {
    use std::os::unix::fs::MetadataExt;
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    // SAFETY: `geteuid` has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    let digits = |s: &str, len: std::ops::RangeInclusive<usize>| {
        len.contains(&s.len()) && s.bytes().all(|b| b.is_ascii_digit())
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name
            .to_str()
            .and_then(|n| n.strip_prefix("grainflow-cluster-"))
        else {
            continue;
        };
        let Some((pid, nanos)) = rest.split_once('-') else {
            continue;
        };
        if !digits(pid, 1..=10) || !digits(nanos, 9..=9) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(entry.path()) else {
            continue;
        };
        let old = meta
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > Duration::from_secs(600));
        let alive = Path::new(&format!("/proc/{pid}")).exists();
        if meta.is_dir() && meta.uid() == me && old && !alive {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn remove_stale_clusters() {}

impl LocalCluster {
    /// An ephemeral CA in a private temporary directory, with one credential for all nodes.
    /// Returns the cluster (no workers yet), the coordinator's credential and the CA.
    pub(super) fn new() -> anyhow::Result<(Self, NodeCredential, CaCertificate)> {
        remove_stale_clusters();
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let dir = std::env::temp_dir().join(format!(
            "grainflow-cluster-{}-{nanos:09}",
            std::process::id()
        ));
        let cluster = LocalCluster {
            dir,
            children: Vec::new(),
        };
        let ca = ClusterCa::create(&cluster.dir)?;
        let credential = ca.issue(&cluster.dir, LOCAL_NAME)?;
        // The workers need only the certificate and their credential.
        let _ = std::fs::remove_file(cluster.dir.join(grainflow_runtime::net::tls::CA_KEY_FILE));
        let ca_cert = CaCertificate::load(&cluster.dir)?;
        Ok((cluster, credential, ca_cert))
    }

    /// What starts this cluster's worker processes once the coordinator listens (from the
    /// thread that runs the coordinator: see [`Spawner::spawn`]).
    pub(super) fn spawner(&self) -> Spawner {
        Spawner {
            dir: self.dir.clone(),
        }
    }

    /// Takes charge of worker processes a [`Spawner`] started.
    pub(super) fn adopt(&mut self, children: Vec<(usize, Child)>) {
        self.children.extend(children);
    }

    /// Waits (up to `limit`) for the workers to exit; reports those that failed.
    pub(super) fn wait(&mut self, limit: Duration) -> anyhow::Result<()> {
        let deadline = Instant::now() + limit;
        let mut failed = Vec::new();
        for (k, child) in &mut self.children {
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        if !status.success() {
                            failed
                                .push(format!("worker process {k} (pid {}): {status}", child.id()));
                        }
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    Ok(None) => {
                        let _ = child.kill();
                        let _ = child.wait();
                        failed.push(format!(
                            "worker process {k} (pid {}) did not exit",
                            child.id()
                        ));
                        break;
                    }
                    Err(e) => {
                        failed.push(format!("worker process {k}: {e}"));
                        break;
                    }
                }
            }
        }
        self.children.clear();
        if failed.is_empty() {
            Ok(())
        } else {
            bail!("{}", failed.join("; "))
        }
    }
}

impl Drop for LocalCluster {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
