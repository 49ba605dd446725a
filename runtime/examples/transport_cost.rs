//! What a halo-sized frame costs the transport, per kind of path.
//!
//! Echoes frames of 102 kB (the halo one worker sends another per step on the 128k bench
//! scene) between two endpoints of this process, and prints the CPU time (both ends, user
//! and system) and the wall time per round trip, with the packets the client sends per
//! round trip (its frame's, and its ACKs of the echo). It runs
//! twice over the same kernel path: once to `127.0.0.1`, which takes the loopback settings
//! (large packets, no GSO), and once to this host's own non-loopback address, which takes
//! the between-hosts settings ([`grainflow_runtime::net::PathKind`]). Rounds alternate and
//! the best of each is kept (the machine may be shared).
//!
//! `cargo run --release -p grainflow-runtime --example transport_cost [ROUND_TRIPS] [ROUNDS]`

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::time::Instant;

use grainflow_runtime::net::{self, ClusterCa, FrameKind, Hello, PathKind, Role};

/// Bytes of each frame: the 128k scene's halo per step and direction.
const FRAME_BYTES: usize = 102_000;

/// Process CPU time (user + system), in seconds.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// This host's address on its default route, if it has one that is not loopback.
fn own_address() -> Option<IpAddr> {
    let socket = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)).ok()?;
    // No packet is sent: connecting a UDP socket only picks the route.
    socket.connect((Ipv4Addr::new(192, 0, 2, 1), 9)).ok()?;
    let ip = socket.local_addr().ok()?.ip();
    (!ip.is_loopback() && !ip.is_unspecified()).then_some(ip)
}

/// One measurement: CPU µs and wall µs per round trip, packets the client sent per round
/// trip, packet size.
struct Cost {
    cpu_us: f64,
    wall_us: f64,
    packets: f64,
    mtu: u16,
}

/// Echoes `trips` frames to the server at `addr` (after a warm-up that lets path-MTU
/// discovery settle).
async fn measure(
    ca: &ClusterCa,
    client: &net::NodeCredential,
    addr: SocketAddr,
    trips: usize,
) -> Result<Cost, Box<dyn std::error::Error>> {
    let ep = net::client(client, ca.certificate())?;
    let conn = net::connect(&ep, addr, "localhost").await?;
    let hello = Hello::new(net::ANY_SCENE, 1, Role::Worker);
    let (stream, _) = net::client_handshake(&conn, &hello).await?;
    let (mut writer, mut reader) = stream.into_split();
    let payload = vec![0x5a_u8; FRAME_BYTES];
    let mut round_trip = async |n: usize| -> Result<(), Box<dyn std::error::Error>> {
        for _ in 0..n {
            writer.send(FrameKind::Halo, &payload).await?;
            reader.recv().await?.ok_or("the echo ended early")?;
        }
        Ok(())
    };
    let warm_up = 200;
    round_trip(warm_up).await?;
    let (cpu, wall) = (cpu_seconds(), Instant::now());
    round_trip(trips).await?;
    let (cpu, wall) = (cpu_seconds() - cpu, wall.elapsed().as_secs_f64());
    let stats = net::link_stats(&conn);
    net::close_with(&conn, net::CloseCode::Done, "measured");
    Ok(Cost {
        cpu_us: cpu / trips as f64 * 1e6,
        wall_us: wall / trips as f64 * 1e6,
        packets: stats.sent_packets as f64 / (trips + warm_up) as f64,
        mtu: stats.mtu,
    })
}

/// Accepts connections on `ep` and echoes every frame of each one's stream.
async fn echo_server(ep: net::NodeEndpoint) {
    while let Some(incoming) = ep.accept().await {
        tokio::spawn(async move {
            let Ok(conn) = net::endpoint::accept(incoming).await else {
                return;
            };
            let hello = Hello::new(net::ANY_SCENE, 0, Role::Worker);
            let Ok((stream, _)) = net::server_handshake(&conn, &hello).await else {
                return;
            };
            let (mut writer, mut reader) = stream.into_split();
            while let Ok(Some(frame)) = reader.recv().await {
                if writer.send(frame.kind, &frame.payload).await.is_err() {
                    return;
                }
            }
            let _ = conn.closed().await;
        });
    }
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let trips: usize = args.next().map_or(Ok(3000), |a| a.parse())?;
    let rounds: usize = args.next().map_or(Ok(3), |a| a.parse())?;
    let ca = ClusterCa::ephemeral()?;
    let server = ca.issue_ephemeral("node-0")?;
    let client = ca.issue_ephemeral("node-1")?;
    let any = SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0));
    let ep = net::bind_server(any, &server, ca.certificate())?;
    let port = ep.local_addr()?.port();
    tokio::spawn(echo_server(ep.clone()));

    let mut paths = vec![SocketAddr::from((Ipv4Addr::LOCALHOST, port))];
    match own_address() {
        Some(ip) => paths.push(SocketAddr::new(ip, port)),
        None => println!("no non-loopback address: measuring the loopback settings only"),
    }
    let mut best: Vec<Option<Cost>> = paths.iter().map(|_| None).collect();
    for _ in 0..rounds {
        for (addr, best) in paths.iter().zip(&mut best) {
            let cost = measure(&ca, &client, *addr, trips).await?;
            if best.as_ref().is_none_or(|b| cost.cpu_us < b.cpu_us) {
                *best = Some(cost);
            }
        }
    }
    println!(
        "transport cost of a {FRAME_BYTES}-byte frame echoed, {trips} round trips, best of {rounds}:"
    );
    for (addr, cost) in paths.iter().zip(&best) {
        let Some(c) = cost else { continue };
        println!(
            "  to {addr:<21} ({:?} settings): CPU {:6.1} µs/round trip, wall {:6.1} µs, \
             {:4.1} client packets/round trip of up to {} bytes",
            PathKind::of(*addr),
            c.cpu_us,
            c.wall_us,
            c.packets,
            c.mtu
        );
    }
    ep.close(net::CloseCode::Done.to_varint(), b"done");
    Ok(())
}
