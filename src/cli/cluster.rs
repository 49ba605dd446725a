//! The cluster commands — `grainflow certs`, `grainflow coordinator`, `grainflow worker`
//! (the local cluster behind `grainflow run --workers N` is in `local_cluster`).
//!
//! Credentials: `certs init DIR` makes the cluster CA; `certs issue DIR NAME` a node
//! credential (`DIR/NAME.pem`, `DIR/NAME.key`). A node's certificate must name the address
//! others dial it at, so nodes are named by their IP address; every certificate also names
//! the loopback addresses, so any credential serves a single-host run.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};

use grainflow::sim::{self, DistSetup, Executor, WorkerOptions};
use grainflow_runtime::dist::DistError;
use grainflow_runtime::net::{CaCertificate, ClusterCa, HandshakeError, NodeCredential};

use super::recovery::Recovery;
use super::SceneArgs;

/// Default directory of the cluster's credentials.
pub const DEFAULT_CERTS: &str = "grainflow-certs";

/// Arguments of `grainflow certs`.
#[derive(Debug, clap::Args)]
pub struct CertsArgs {
    #[command(subcommand)]
    action: CertsAction,
}

#[derive(Debug, clap::Subcommand)]
enum CertsAction {
    /// Create the cluster certificate authority in DIR (ca.pem, and ca.key: keep it safe).
    Init {
        /// Directory to create it in (refuses to overwrite an existing CA).
        dir: PathBuf,
    },
    /// Issue the credential of node NAME (its IP address or DNS name) with the CA in DIR.
    Issue {
        /// Directory holding the CA; the credential is written there as NAME.pem, NAME.key.
        dir: PathBuf,
        /// The node's name: the IP address (or DNS name) other nodes reach it at.
        name: String,
    },
}

/// Runs `grainflow certs`.
pub(super) fn certs(args: CertsArgs) -> anyhow::Result<()> {
    match args.action {
        CertsAction::Init { dir } => {
            ClusterCa::create(&dir)?;
            println!(
                "cluster CA created in {}: copy {}/ca.pem to every node; keep ca.key private",
                dir.display(),
                dir.display()
            );
        }
        CertsAction::Issue { dir, name } => {
            let ca = ClusterCa::load(&dir)?;
            ca.issue(&dir, &name)?;
            let (cert, key) = NodeCredential::paths(&dir, &name);
            println!(
                "credential of node {name}: {} and {} (copy them with ca.pem to that node)",
                cert.display(),
                key.display()
            );
        }
    }
    Ok(())
}

/// Options shared by the coordinator commands (`run --workers`, `coordinator`).
#[derive(Debug, Clone, clap::Args)]
pub struct CoordinatorOptions {
    /// Placement file (lines `block worker`) instead of the Hilbert-curve placement.
    #[arg(long)]
    pub placement: Option<PathBuf>,
    /// Seconds to wait for every worker to join (a cluster's recoveries: see
    /// --regroup-timeout).
    #[arg(long, default_value_t = 60.0)]
    pub join_timeout: f64,
    /// Seconds of silence after which a worker is presumed lost.
    #[arg(long, default_value_t = 3.0)]
    pub failure_timeout: f64,
    /// Dynamic load balancing: migrate blocks between workers with this strategy (runs,
    /// refine, none; rotate moves every block every window, to exercise migration). Off by
    /// default: static placement.
    #[arg(long, value_name = "STRATEGY")]
    pub balance: Option<String>,
    /// Steps per load-balancing window.
    #[arg(long, default_value_t = 500)]
    pub balance_every: u64,
    /// Blocks moved per rebalance at most (default: a quarter of the blocks).
    #[arg(long)]
    pub max_moves: Option<usize>,
    /// Record the load-balancing history (JSON lines) for `grainflow lb-sim` and `plot lb`.
    #[arg(long, value_name = "FILE")]
    pub lb_history: Option<PathBuf>,
}

fn seconds(value: f64, flag: &str) -> anyhow::Result<Duration> {
    if !(value.is_finite() && value > 0.0 && value < 1e6) {
        bail!("{flag} {value}: expected a number of seconds in (0, 1e6)");
    }
    Ok(Duration::from_secs_f64(value))
}

/// The coordinator's setup for `workers` workers.
pub(super) fn dist_setup(
    opts: &CoordinatorOptions,
    listen: SocketAddr,
    workers: usize,
    credential: NodeCredential,
    ca: CaCertificate,
    scene_hash: [u8; 32],
    on_listening: Option<sim::distributed::OnListening>,
) -> anyhow::Result<DistSetup> {
    if workers == 0 {
        bail!("--workers 0: a distributed run needs at least 1 worker");
    }
    Ok(DistSetup {
        listen,
        workers,
        placement_file: opts.placement.clone(),
        credential,
        ca,
        scene_hash,
        join_timeout: seconds(opts.join_timeout, "--join-timeout")?,
        failure_timeout: seconds(opts.failure_timeout, "--failure-timeout")?,
        on_listening,
        balance: balance_setup(opts)?,
    })
}

/// The load-balancing setup of `opts`.
fn balance_setup(opts: &CoordinatorOptions) -> anyhow::Result<Option<sim::balance::BalanceSetup>> {
    let Some(strategy) = &opts.balance else {
        if opts.lb_history.is_some() {
            bail!("--lb-history records the load balancing: give --balance STRATEGY too");
        }
        return Ok(None);
    };
    if !sim::balance::BALANCE_STRATEGIES.contains(&strategy.as_str()) {
        bail!(
            "--balance {strategy}: unknown strategy; allowed: {}",
            sim::balance::BALANCE_STRATEGIES.join(", ")
        );
    }
    if opts.balance_every == 0 {
        bail!("--balance-every 0: a window needs at least 1 step");
    }
    Ok(Some(sim::balance::BalanceSetup {
        strategy: strategy.clone(),
        every: opts.balance_every,
        history: opts.lb_history.clone(),
        max_moves: opts.max_moves,
    }))
}

/// Arguments of `grainflow coordinator`.
#[derive(Debug, clap::Args)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Address to listen on for workers, e.g. 10.0.0.1:7000.
    #[arg(long)]
    listen: SocketAddr,
    /// Number of workers of the run.
    #[arg(long)]
    workers: usize,
    /// Directory with ca.pem and this node's credential.
    #[arg(long, default_value = DEFAULT_CERTS)]
    certs: PathBuf,
    /// This node's credential name (default: the IP address of --listen).
    #[arg(long)]
    name: Option<String>,
    #[command(flatten)]
    coordinator: CoordinatorOptions,
    #[command(flatten)]
    output: super::run::OutputArgs,
    #[command(flatten)]
    resume: super::run::ResumeArg,
    /// With checkpoints (`output.checkpoint_every`): when a worker is lost, listen again
    /// on the same address, wait for the workers to rejoin (start them with `--rejoin`;
    /// a replacement for the lost one may join too, see --regroup-timeout) and resume
    /// from the last checkpoint, at most this many times (0: stop at the first loss).
    #[arg(long, default_value_t = 0, value_name = "N")]
    max_recoveries: u32,
    /// Seconds a recovery waits for --workers workers to rejoin; when fewer have (a node
    /// is gone for good), the run goes on with those, if they are at least --min-workers.
    /// Keep it well below the workers' --rejoin-timeout.
    #[arg(long, default_value_t = 30.0, value_name = "SECS")]
    regroup_timeout: f64,
    /// The fewest workers a recovery goes on with (default 1; --workers to insist on a
    /// replacement for every lost worker, waiting --join-timeout for it).
    #[arg(long, default_value_t = 1, value_name = "M")]
    min_workers: usize,
}

/// Runs `grainflow coordinator`.
pub(super) fn coordinator(args: CoordinatorArgs) -> anyhow::Result<()> {
    let name = match &args.name {
        Some(n) => n.clone(),
        None if args.listen.ip().is_unspecified() => bail!(
            "--listen {} does not say which address workers dial: give --name with the IP \
             address this node's credential was issued for",
            args.listen
        ),
        None => args.listen.ip().to_string(),
    };
    let text = read_scene_text(&args.scene.scene)?;
    let hash = sim::distributed::scene_hash(&text, &args.scene.overrides);
    let regroup = seconds(args.regroup_timeout, "--regroup-timeout")?;
    if args.workers > 0 && !(1..=args.workers).contains(&args.min_workers) {
        bail!(
            "--min-workers {}: expected 1 to --workers ({})",
            args.min_workers,
            args.workers
        );
    }
    let scene = super::run::load_scene(&args.scene, &args.output)?;
    let resume = args.resume.path(&scene);
    let recovery = Recovery::new(
        &args.scene,
        &args.output,
        &scene,
        args.max_recoveries,
        "waiting for the workers to rejoin, to resume",
    );
    // A recovery listens where the first attempt did (its port, if --listen asked for 0),
    // where the rejoining workers look for it.
    let mut listen = args.listen;
    let mut attempts = 0u32;
    // How the run went on after a recovery with fewer workers than it began with.
    let mut regrouped: Vec<String> = Vec::new();
    let ran = recovery.run(scene, resume, |scene, resume| {
        attempts += 1;
        let mut group = Group {
            workers: args.workers,
            // Only a recovery goes on with fewer workers, and only if it may.
            regroup: (attempts > 1 && args.min_workers < args.workers).then_some(regroup),
            placement: args.coordinator.placement.is_some(),
        };
        let mut scene = Some(scene);
        loop {
            let this = match scene.take() {
                Some(scene) => scene,
                None => super::run::load_scene(&args.scene, &args.output)?,
            };
            let result = coordinate(
                &args,
                &name,
                hash,
                &mut listen,
                &group,
                this,
                resume.clone(),
            )?;
            match group.shrink(&result, args.min_workers) {
                Some(line) => {
                    tracing::warn!("{line}");
                    regrouped.push(line);
                }
                None => return Ok((result, ())),
            }
        }
    });
    match ran {
        Ok(()) => {
            for line in regrouped {
                println!("regrouped: {line}");
            }
            Ok(())
        }
        Err(e) if regrouped.is_empty() => Err(e),
        Err(e) => Err(e.context(format!("regrouped: {}", regrouped.join("; ")))),
    }
}

/// The workers one attempt of a cluster run waits for, and how long.
struct Group {
    /// Workers to wait for.
    workers: usize,
    /// A recovery that may go on with fewer workers: how long it waits for all of them
    /// (instead of `--join-timeout`).
    regroup: Option<Duration>,
    /// The run has a placement file (which names the first attempt's workers).
    placement: bool,
}

impl Group {
    /// After an attempt of a recovery ended with `result`: if fewer workers than it waited
    /// for rejoined in time, but at least `min`, the group shrinks to those who did, for
    /// another attempt right away (which waits `--join-timeout` for them, since they
    /// rejoin once more); returns what happened, for the log and the summary.
    fn shrink(
        &mut self,
        result: &Result<sim::RunSummary, sim::SimError>,
        min: usize,
    ) -> Option<String> {
        let Err(sim::SimError::Distributed(DistError::JoinTimeout {
            joined, expected, ..
        })) = result
        else {
            return None;
        };
        if *joined < min || *joined >= *expected {
            return None;
        }
        let timeout = self.regroup.take()?;
        let (joined, expected) = (*joined, *expected);
        self.workers = joined;
        let placed = if std::mem::take(&mut self.placement) {
            " (the placement file names more workers: placed along the Hilbert curve)"
        } else {
            ""
        };
        Some(format!(
            "only {joined} of {expected} workers rejoined within {} s: the run goes on with {joined}{placed}",
            timeout.as_secs_f64()
        ))
    }
}

/// One attempt of `grainflow coordinator`: listens at `listen` (then set to the bound
/// address), waits for `group`'s workers and runs `scene` with them.
fn coordinate(
    args: &CoordinatorArgs,
    name: &str,
    hash: [u8; 32],
    listen: &mut SocketAddr,
    group: &Group,
    scene: grainflow::scene::Scene,
    resume: Option<PathBuf>,
) -> anyhow::Result<Result<sim::RunSummary, sim::SimError>> {
    let credential = NodeCredential::load(&args.certs, name)?;
    let ca = CaCertificate::load(&args.certs)?;
    let asked = *listen;
    let (bound_tx, bound) = std::sync::mpsc::channel();
    let announce: sim::distributed::OnListening = Box::new(move |addr| {
        eprintln!("coordinator listening on {addr} (asked for {asked}): start the workers with `grainflow worker --join {addr}`");
        let _ = bound_tx.send(addr);
    });
    let mut setup = dist_setup(
        &args.coordinator,
        *listen,
        group.workers,
        credential,
        ca,
        hash,
        Some(announce),
    )?;
    if let Some(timeout) = group.regroup {
        setup.join_timeout = timeout;
    }
    if !group.placement {
        setup.placement_file = None;
    }
    let result = super::run::run_scene(
        scene,
        &args.output,
        Executor::Distributed(Box::new(setup)),
        Some(group.workers),
        resume,
    );
    if let Ok(addr) = bound.try_recv() {
        *listen = addr;
    }
    Ok(result)
}

pub(super) fn read_scene_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}

/// Arguments of `grainflow worker`.
#[derive(Debug, clap::Args)]
pub struct WorkerArgs {
    /// The coordinator's address.
    #[arg(long)]
    join: SocketAddr,
    /// Directory with ca.pem and this node's credential.
    #[arg(long, default_value = DEFAULT_CERTS)]
    certs: PathBuf,
    /// This node's credential name (default: its IP address on the route to the
    /// coordinator).
    #[arg(long)]
    name: Option<String>,
    /// Address to accept other workers' connections on (default: any port).
    #[arg(long)]
    listen: Option<SocketAddr>,
    /// Compute threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// The scene, to check that the coordinator runs the same one (with the same --set).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Scene overrides, as given to the coordinator (with --scene).
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "scene")]
    overrides: Vec<String>,
    /// Make this worker's compute F times slower (F ≥ 1), to emulate a slower or shared
    /// node.
    #[arg(long, default_value_t = 1.0, value_name = "F")]
    slowdown: f64,
    /// When the run stops on a failure elsewhere (a lost worker), join the coordinator
    /// again for its recovery (`coordinator --max-recoveries`), trying for
    /// --rejoin-timeout seconds each time; a worker that cannot join yet (a replacement
    /// started while the run still has all its workers) keeps trying as long.
    #[arg(long)]
    rejoin: bool,
    /// Seconds a rejoining worker keeps trying to reach the coordinator.
    #[arg(long, default_value_t = 60.0, requires = "rejoin")]
    rejoin_timeout: f64,
}

/// Runs `grainflow worker`.
pub(super) fn worker(args: WorkerArgs) -> anyhow::Result<()> {
    let name = match &args.name {
        Some(n) => n.clone(),
        None => route_ip(args.join)?.to_string(),
    };
    let credential = NodeCredential::load(&args.certs, &name)
        .with_context(|| format!("no credential for node {name}: issue one with `grainflow certs issue DIR {name}`, or give --name"))?;
    let ca = CaCertificate::load(&args.certs)?;
    let scene_hash = match &args.scene {
        Some(path) => Some(sim::distributed::scene_hash(
            &read_scene_text(path)?,
            &args.overrides,
        )),
        None => None,
    };
    if !(args.slowdown.is_finite() && (1.0..=1000.0).contains(&args.slowdown)) {
        bail!(
            "--slowdown {}: expected a factor in [1, 1000]",
            args.slowdown
        );
    }
    let listen = args
        .listen
        .unwrap_or(SocketAddr::new(IpAddr::V4(Ipv4Addr::UNSPECIFIED), 0));
    let opts = WorkerOptions {
        join: args.join,
        listen,
        threads: args.threads,
        credential,
        ca,
        scene_hash,
        slowdown: args.slowdown,
    };
    let rejoin_for = seconds(args.rejoin_timeout, "--rejoin-timeout")?;
    let context = format!("worker of the run at {}", args.join);
    if !args.rejoin {
        return sim::serve_worker(opts, |_| {}).with_context(|| context.clone());
    }
    // Until this instant, failing to join (no coordinator there yet, or one whose run has
    // all its workers) is retried; a run that stops elsewhere starts the wait again.
    let mut deadline = Instant::now() + rejoin_for;
    let mut stopped: Option<String> = None;
    let mut opts = opts;
    loop {
        let mut learned = None;
        let result = sim::serve_worker(opts.clone(), |hash| learned = Some(hash));
        // Once in a run, rejoin only runs of its scene.
        opts.scene_hash = opts.scene_hash.or(learned);
        let err = match result {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        match &err {
            // The run this worker was part of stopped: its coordinator may be recovering.
            // Or it stopped while this worker waited for its job (a recovery that goes on
            // with the workers that rejoined starts again with them).
            sim::SimError::Distributed(
                DistError::Stopped { .. }
                | DistError::CoordinatorLost { .. }
                | DistError::WorkerLost { .. }
                | DistError::Worker { .. },
            )
            | sim::SimError::Join(DistError::Stopped { .. }) => {
                tracing::warn!("the run stopped ({err}): rejoining {}", args.join);
                stopped = Some(err.to_string());
                deadline = Instant::now() + rejoin_for;
            }
            // Refusals that no retry changes.
            sim::SimError::Join(DistError::Handshake(
                HandshakeError::SceneMismatch { .. } | HandshakeError::VersionMismatch { .. },
            )) => return Err(anyhow::Error::new(err).context(context)),
            sim::SimError::Join(_) if Instant::now() < deadline => {
                tracing::debug!("cannot join yet ({err}): retrying");
            }
            sim::SimError::Join(_) => {
                let why = match &stopped {
                    Some(why) => format!(", since the run stopped ({why})"),
                    None => String::new(),
                };
                let waited = rejoin_for.as_secs_f64();
                return Err(anyhow::Error::new(err)
                    .context(format!("{context}: no run to join for {waited} s{why}")));
            }
            _ => return Err(anyhow::Error::new(err).context(context)),
        }
        // Never a busy loop: a refused or failed attempt waits before the next.
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The local IP address on the route to `peer` (no packet is sent).
fn route_ip(peer: SocketAddr) -> anyhow::Result<IpAddr> {
    let any = if peer.is_ipv4() {
        SocketAddr::new(IpAddr::V4(Ipv4Addr::UNSPECIFIED), 0)
    } else {
        SocketAddr::new(IpAddr::V6(std::net::Ipv6Addr::UNSPECIFIED), 0)
    };
    let socket = UdpSocket::bind(any).context("cannot open a UDP socket")?;
    socket
        .connect(peer)
        .with_context(|| format!("no route to {peer}"))?;
    Ok(socket.local_addr()?.ip())
}
