//! QUIC endpoints built from the cluster's TLS configurations.
//!
//! A node has one UDP socket, one [`NodeEndpoint`] (a [`quinn::Endpoint`] and its connection
//! settings): [`bind_server`] makes one that accepts connections (mutual TLS against the
//! cluster CA) *and* can open connections to other nodes with [`connect`]; [`client`] makes
//! one that only connects (a CLI talking to a coordinator, a test). Endpoints and their
//! connections must be used inside a tokio runtime.
//!
//! The transport settings ([`TransportLimits`]) are chosen for a cluster on a LAN:
//! - a keep-alive every few seconds and a 10 s idle timeout, so a dead or partitioned peer is
//!   detected (the connection fails with a timeout) within seconds, not minutes;
//! - bounded stream and connection receive windows, so a slow reader exerts backpressure
//!   (the writer's `send` waits for credit) instead of making the receiver buffer without
//!   limit, and a bounded send window, so a writer's unacknowledged data stays bounded too;
//! - UDP socket buffers of [`SOCKET_BUFFER_BYTES`] ([`bind_udp`]): a step's halo frame leaves
//!   as a burst of hundreds of kB, more than the kernel's default buffer holds, and every
//!   datagram the kernel drops costs a retransmission a round trip later and a congestion
//!   window cut, which a compute thread waiting for that halo feels directly;
//! - packets as large as the path carries ([`PathKind`]): up to [`NETWORK_UDP_PAYLOAD`] in
//!   GSO batches between hosts, up to [`MAX_UDP_PAYLOAD`] over loopback, where the halo of a
//!   step then takes a couple of packets.

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::Duration;

use quinn::crypto::rustls::{QuicClientConfig, QuicServerConfig};
use quinn::{Connection, Endpoint, IdleTimeout, TransportConfig, VarInt};
use tracing::{debug, error, info, warn};

use super::error::NetError;
use super::tls::{client_config, server_config, CaCertificate, NodeCredential, TlsError};

/// Flow-control and liveness settings of every connection of an endpoint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransportLimits {
    /// Interval between keep-alive packets on an otherwise quiet connection.
    pub keep_alive: Duration,
    /// A connection with no packet from the peer for this long fails (peer presumed dead).
    /// Must exceed `keep_alive` by a few intervals so that lost keep-alives are tolerated.
    pub idle_timeout: Duration,
    /// Bytes a peer may send on one stream beyond what this node has read, in bytes.
    pub stream_receive_window: u32,
    /// Bytes a peer may send on all streams of a connection beyond what was read, in bytes.
    pub receive_window: u32,
    /// Bytes this node may have sent but not yet acknowledged on a connection, in bytes.
    pub send_window: u64,
    /// Bidirectional streams a peer may have open at once.
    pub max_bidi_streams: u32,
    /// Unidirectional streams a peer may have open at once.
    pub max_uni_streams: u32,
    /// Initial congestion window of a loopback connection, in bytes (see
    /// [`LOOPBACK_INITIAL_WINDOW`]); an endpoint lowers it to half its socket's receive
    /// buffer, since both ends of a loopback link share the host's buffer limits.
    pub loopback_initial_window: u64,
}

/// Default per-stream receive window: 8 MiB, several steps of halo traffic between two
/// workers at LAN round-trip times.
pub const DEFAULT_STREAM_RECEIVE_WINDOW: u32 = 8 << 20;

/// Requested size of each endpoint socket's send and receive buffers: room for several
/// steps' halo bursts. The kernel caps it (`net.core.rmem_max` / `wmem_max` on Linux).
pub const SOCKET_BUFFER_BYTES: usize = 8 << 20;

/// Below this receive buffer, [`bind_udp`] warns: a halo burst may overflow it.
const SMALL_RECEIVE_BUFFER: usize = 1 << 20;

/// Binds the UDP socket of an endpoint on `addr`, asking for [`SOCKET_BUFFER_BYTES`] of
/// send and receive buffer. A smaller buffer granted by the system is not an error (the run
/// still works, with more retransmissions); it is logged, with the setting to raise.
pub fn bind_udp(addr: SocketAddr) -> std::io::Result<UdpSocket> {
    let socket = UdpSocket::bind(addr)?;
    let sock = socket2::SockRef::from(&socket);
    // Best effort: a refusal leaves the system default, reported below.
    let _ = sock.set_recv_buffer_size(SOCKET_BUFFER_BYTES);
    let _ = sock.set_send_buffer_size(SOCKET_BUFFER_BYTES);
    let recv = sock.recv_buffer_size().unwrap_or(0);
    let send = sock.send_buffer_size().unwrap_or(0);
    debug!(%addr, recv, send, "UDP socket buffers");
    if recv < SMALL_RECEIVE_BUFFER {
        warn!(
            %addr,
            "UDP receive buffer is {recv} bytes: halo bursts may be dropped and resent; \
             raise net.core.rmem_max to at least {SOCKET_BUFFER_BYTES}"
        );
    }
    Ok(socket)
}

/// Binds the socket of an endpoint on `addr`, and `limits` with the loopback window cut to
/// what the socket's receive buffer holds (a first burst beyond it would be dropped).
fn bind_with(
    addr: SocketAddr,
    limits: &TransportLimits,
) -> Result<(UdpSocket, TransportLimits), NetError> {
    let socket = bind_udp(addr).map_err(|source| NetError::Bind { addr, source })?;
    let recv = socket2::SockRef::from(&socket)
        .recv_buffer_size()
        .unwrap_or(0);
    let mut limits = limits.clone();
    // Linux reports twice the usable size (its bookkeeping counts too).
    let usable = (recv / 2).max(MIN_LOOPBACK_WINDOW as usize) as u64;
    limits.loopback_initial_window = limits.loopback_initial_window.min(usable);
    Ok((socket, limits))
}

/// The smallest loopback initial window [`bind_with`] leaves: two packets of
/// [`MAX_UDP_PAYLOAD`] (quinn's floor for any window).
const MIN_LOOPBACK_WINDOW: u64 = 2 * MAX_UDP_PAYLOAD as u64;

/// A quinn endpoint on `socket` (from [`bind_with`]), accepting connections if `server` is
/// given, and datagrams up to [`MAX_UDP_PAYLOAD`] from its peers.
fn endpoint_on(
    addr: SocketAddr,
    socket: UdpSocket,
    server: Option<quinn::ServerConfig>,
) -> Result<Endpoint, NetError> {
    let bind = |source| NetError::Bind { addr, source };
    let mut config = quinn::EndpointConfig::default();
    config.max_udp_payload_size(MAX_UDP_PAYLOAD).map_err(|e| {
        bind(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            e.to_string(),
        ))
    })?;
    Endpoint::new(config, server, socket, Arc::new(quinn::TokioRuntime)).map_err(bind)
}

/// The kind of path a connection takes, which sets the size of the packets it sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathKind {
    /// Between hosts: packets up to [`NETWORK_UDP_PAYLOAD`], sent ten per system call (GSO).
    Network,
    /// Within one host (a loopback address): packets up to [`MAX_UDP_PAYLOAD`], one per
    /// system call.
    Loopback,
}

impl PathKind {
    /// The kind of the path to (or from) `peer`.
    pub fn of(peer: SocketAddr) -> Self {
        if peer.ip().to_canonical().is_loopback() {
            Self::Loopback
        } else {
            Self::Network
        }
    }
}

/// The largest UDP payload path-MTU discovery tries between hosts.
///
/// Discovery starts at 1200 bytes and climbs to what the path carries: 1472 on an ordinary
/// Ethernet LAN, this bound on jumbo frames. The bound is set by GSO, not by any link:
/// quinn hands the kernel up to 10 packets per system call as one UDP datagram, which
/// cannot exceed 64 kB. 10 × 6000 bytes fits; 10 × 8972 (a jumbo frame's payload) does not,
/// and such sends fail outright (measured on loopback: losses, then black-hole detection
/// falling back to 1200 bytes).
pub const NETWORK_UDP_PAYLOAD: u16 = 6000;

/// The largest UDP payload an endpoint accepts, and the bound of path-MTU discovery over
/// loopback (whose MTU is 64 kB on Linux; macOS caps a UDP datagram at 9216 bytes by
/// default: discovery finds what goes through).
///
/// Loopback links (the workers of `--workers N`, or several workers on one node) send
/// packets this large with GSO off: a step's 100 kB halo frame then leaves as two packets
/// instead of seventeen of [`NETWORK_UDP_PAYLOAD`], each with its own encryption call,
/// header protection, acknowledgement bookkeeping and wake-ups. Measured by
/// `cargo run --release -p grainflow-runtime --example transport_cost` (102 kB frames
/// echoed over the same kernel path with either settings): 3.1 instead of 19.3 packets
/// sent by the client per round trip (ACKs included), and 554 instead of 748 µs of CPU per
/// round trip, both ends together.
///
/// The cost: quinn sizes each endpoint's receive buffer for 32 batches of 64 coalesced
/// datagrams of this size, 117 MiB of address space (12 MiB at 6000 bytes). The pages
/// are only touched where datagrams land, about 2 MiB; with transparent huge pages set to
/// `always`, up to 64 MiB per endpoint may become resident.
pub const MAX_UDP_PAYLOAD: u16 = 60_000;

/// The initial congestion window of a loopback connection, in bytes (quinn's default is
/// 12 000).
///
/// A window of ten small packets suits an unknown internet path, not a loopback one, where
/// the only queue is the receiving socket's buffer ([`SOCKET_BUFFER_BYTES`]). With packets
/// of [`MAX_UDP_PAYLOAD`] the default would be raised to only two packets, and one
/// path-MTU probe in flight then blocks the next packet until its acknowledgement; quinn
/// even holds back a connection-close behind the window, so a connection closed in its
/// first milliseconds could reach its peer as a bare stateless reset instead of a close
/// with its reason (seen in the malformed-frame tests). An endpoint lowers it to half its
/// socket's receive buffer ([`TransportLimits::loopback_initial_window`]).
pub const LOOPBACK_INITIAL_WINDOW: u64 = 1 << 20;

impl Default for TransportLimits {
    fn default() -> Self {
        Self {
            keep_alive: Duration::from_secs(3),
            idle_timeout: Duration::from_secs(10),
            stream_receive_window: DEFAULT_STREAM_RECEIVE_WINDOW,
            receive_window: 32 << 20,
            send_window: 32 << 20,
            max_bidi_streams: 64,
            max_uni_streams: 64,
            loopback_initial_window: LOOPBACK_INITIAL_WINDOW,
        }
    }
}

impl TransportLimits {
    /// The quinn transport configuration with these limits, for a path of kind `path`.
    pub fn transport_config(&self, path: PathKind) -> TransportConfig {
        let idle_ms = u32::try_from(self.idle_timeout.as_millis()).unwrap_or(u32::MAX);
        let mut config = TransportConfig::default();
        config
            .keep_alive_interval(Some(self.keep_alive))
            .max_idle_timeout(Some(IdleTimeout::from(VarInt::from_u32(idle_ms))))
            .stream_receive_window(VarInt::from_u32(self.stream_receive_window))
            .receive_window(VarInt::from_u32(self.receive_window))
            .send_window(self.send_window)
            .max_concurrent_bidi_streams(VarInt::from_u32(self.max_bidi_streams))
            .max_concurrent_uni_streams(VarInt::from_u32(self.max_uni_streams));
        // Discovery up to the path's bound (quinn's default is 1452); packets over 64 kB / 10
        // cannot go out in GSO batches.
        let (bound, gso) = match path {
            PathKind::Network => (NETWORK_UDP_PAYLOAD, true),
            PathKind::Loopback => (MAX_UDP_PAYLOAD, false),
        };
        let mut mtu = quinn::MtuDiscoveryConfig::default();
        mtu.upper_bound(bound);
        config
            .mtu_discovery_config(Some(mtu))
            .enable_segmentation_offload(gso);
        if path == PathKind::Loopback {
            let mut cubic = quinn::congestion::CubicConfig::default();
            cubic.initial_window(self.loopback_initial_window);
            config.congestion_controller_factory(Arc::new(cubic));
        }
        config
    }
}

/// The connection settings of one endpoint, per kind of path.
struct Profiles {
    /// For connections this node opens, by the kind of path to the peer.
    network_client: quinn::ClientConfig,
    loopback_client: quinn::ClientConfig,
    /// For connections accepted from a loopback address (the endpoint's own server
    /// configuration serves the others); `None` on a connect-only endpoint.
    loopback_server: Option<Arc<quinn::ServerConfig>>,
}

impl std::fmt::Debug for Profiles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Profiles")
    }
}

impl Profiles {
    fn client(&self, path: PathKind) -> quinn::ClientConfig {
        match path {
            PathKind::Network => self.network_client.clone(),
            PathKind::Loopback => self.loopback_client.clone(),
        }
    }
}

/// A node's QUIC endpoint: one UDP socket, and the connection settings of each kind of path
/// ([`PathKind`]), so that [`connect`] and [`accept`] give every connection the packet size
/// of its path. Cheap to clone (the clones share the socket).
#[derive(Clone)]
pub struct NodeEndpoint {
    endpoint: Endpoint,
    profiles: Arc<Profiles>,
}

impl std::fmt::Debug for NodeEndpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeEndpoint")
            .field("local_addr", &self.endpoint.local_addr().ok())
            .finish_non_exhaustive()
    }
}

impl NodeEndpoint {
    /// The address the endpoint's socket is bound to.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.endpoint.local_addr()
    }

    /// The next incoming connection attempt (complete it with [`accept`]), or `None` once
    /// the endpoint is closed.
    pub async fn accept(&self) -> Option<Incoming> {
        let incoming = self.endpoint.accept().await?;
        Some(Incoming {
            incoming,
            profiles: self.profiles.clone(),
        })
    }

    /// Closes every connection of the endpoint with an application `code` and `reason`.
    pub fn close(&self, code: VarInt, reason: &[u8]) {
        self.endpoint.close(code, reason);
    }

    /// Waits until every connection of the endpoint is closed and drained.
    pub async fn wait_idle(&self) {
        self.endpoint.wait_idle().await;
    }
}

/// An incoming connection attempt, from [`NodeEndpoint::accept`].
#[derive(Debug)]
pub struct Incoming {
    incoming: quinn::Incoming,
    profiles: Arc<Profiles>,
}

impl Incoming {
    /// The address the attempt comes from.
    pub fn remote_address(&self) -> SocketAddr {
        self.incoming.remote_address()
    }
}

/// Binds a node endpoint on `addr` (port 0 picks a free port) with default limits: it
/// accepts connections from holders of a credential signed by `ca` and connects to others.
pub fn bind_server(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
) -> Result<NodeEndpoint, NetError> {
    bind_server_with(addr, cred, ca, &TransportLimits::default())
}

/// [`bind_server`] with explicit transport limits.
pub fn bind_server_with(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
    limits: &TransportLimits,
) -> Result<NodeEndpoint, NetError> {
    let (socket, limits) = bind_with(addr, limits)?;
    let crypto = QuicServerConfig::try_from(server_config(cred, ca)?).map_err(TlsError::from)?;
    let mut server = quinn::ServerConfig::with_crypto(Arc::new(crypto));
    server.transport_config(Arc::new(limits.transport_config(PathKind::Network)));
    // A clone, so that both share the token key and the TLS configuration.
    let mut loopback = server.clone();
    loopback.transport_config(Arc::new(limits.transport_config(PathKind::Loopback)));
    let endpoint = endpoint_on(addr, socket, Some(server))?;
    node_endpoint(endpoint, cred, ca, &limits, Some(Arc::new(loopback)))
}

/// A connect-only endpoint on an ephemeral IPv4 port, with default limits.
pub fn client(cred: &NodeCredential, ca: &CaCertificate) -> Result<NodeEndpoint, NetError> {
    let any = SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0));
    client_with(any, cred, ca, &TransportLimits::default())
}

/// A connect-only endpoint bound on `addr`, with explicit limits.
pub fn client_with(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
    limits: &TransportLimits,
) -> Result<NodeEndpoint, NetError> {
    let (socket, limits) = bind_with(addr, limits)?;
    let endpoint = endpoint_on(addr, socket, None)?;
    node_endpoint(endpoint, cred, ca, &limits, None)
}

fn node_endpoint(
    endpoint: Endpoint,
    cred: &NodeCredential,
    ca: &CaCertificate,
    limits: &TransportLimits,
    loopback_server: Option<Arc<quinn::ServerConfig>>,
) -> Result<NodeEndpoint, NetError> {
    let crypto = QuicClientConfig::try_from(client_config(cred, ca)?).map_err(TlsError::from)?;
    let mut network_client = quinn::ClientConfig::new(Arc::new(crypto));
    network_client.transport_config(Arc::new(limits.transport_config(PathKind::Network)));
    // A clone: one TLS configuration for both.
    let mut loopback_client = network_client.clone();
    loopback_client.transport_config(Arc::new(limits.transport_config(PathKind::Loopback)));
    let profiles = Profiles {
        network_client,
        loopback_client,
        loopback_server,
    };
    Ok(NodeEndpoint {
        endpoint,
        profiles: Arc::new(profiles),
    })
}

/// Connects to the node at `addr`, whose certificate must name `server_name` (its node
/// name, or `localhost` over loopback), and completes the TLS handshake.
///
/// With TLS 1.3 the client finishes its side before the server has checked the client's
/// certificate, so a server that refuses this node's credential may only show up as the
/// connection closing right after (the first stream operation fails).
pub async fn connect(
    endpoint: &NodeEndpoint,
    addr: SocketAddr,
    server_name: &str,
) -> Result<Connection, NetError> {
    let config = endpoint.profiles.client(PathKind::of(addr));
    let connecting = endpoint
        .endpoint
        .connect_with(config, addr, server_name)
        .map_err(|source| NetError::Connect {
            addr,
            server_name: server_name.to_string(),
            source,
        })?;
    match connecting.await {
        Ok(conn) => {
            info!(peer = %addr, "connected to {server_name}");
            Ok(conn)
        }
        Err(source) => {
            error!(peer = %addr, "cannot connect to {server_name}: {source}");
            Err(NetError::Connection { addr, source })
        }
    }
}

/// Completes the TLS handshake of an incoming connection (from [`NodeEndpoint::accept`]),
/// with the settings of its kind of path.
///
/// A client without a valid cluster credential fails here, with the reason logged. Run it
/// in a task per connection so that a slow or hostile client does not hold up the others.
pub async fn accept(incoming: Incoming) -> Result<Connection, NetError> {
    let addr = incoming.remote_address();
    let connecting = match (&incoming.profiles.loopback_server, PathKind::of(addr)) {
        (Some(loopback), PathKind::Loopback) => incoming.incoming.accept_with(loopback.clone()),
        _ => incoming.incoming.accept(),
    };
    let accepted = match connecting {
        Ok(connecting) => connecting.await,
        Err(source) => Err(source),
    };
    match accepted {
        Ok(conn) => {
            info!(peer = %addr, "accepted a TLS connection");
            Ok(conn)
        }
        Err(source) => {
            error!(peer = %addr, "refused a connection: {source}");
            Err(NetError::Connection { addr, source })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_addresses_of_both_families_take_the_loopback_path() {
        let kind = |a: &str| PathKind::of(a.parse().unwrap());
        assert_eq!(kind("127.0.0.1:4000"), PathKind::Loopback);
        assert_eq!(kind("127.3.2.1:4000"), PathKind::Loopback);
        assert_eq!(kind("[::1]:4000"), PathKind::Loopback);
        assert_eq!(kind("[::ffff:127.0.0.1]:4000"), PathKind::Loopback);
        assert_eq!(kind("10.0.0.2:4000"), PathKind::Network);
        assert_eq!(kind("[fe80::1]:4000"), PathKind::Network);
        assert_eq!(kind("[::ffff:192.168.1.5]:4000"), PathKind::Network);
    }

    #[test]
    fn sockets_get_the_largest_buffers_the_system_allows() {
        let socket = bind_udp(SocketAddr::from((Ipv4Addr::LOCALHOST, 0))).unwrap();
        let sock = socket2::SockRef::from(&socket);
        let recv = sock.recv_buffer_size().unwrap();
        // Linux grants min(request, rmem_max) (and reports twice that, for its bookkeeping);
        // without the request the buffer would stay at rmem_default.
        let Ok(max) = std::fs::read_to_string("/proc/sys/net/core/rmem_max") else {
            return;
        };
        let max: usize = max.trim().parse().unwrap();
        assert!(
            recv >= SOCKET_BUFFER_BYTES.min(max),
            "receive buffer {recv} bytes, rmem_max {max}"
        );
    }
}
