//! QUIC endpoints built from the cluster's TLS configurations.
//!
//! A node has one UDP socket, one [`quinn::Endpoint`]: [`bind_server`] makes one that accepts
//! connections (mutual TLS against the cluster CA) *and* can open connections to other
//! nodes with [`connect`]; [`client`] makes one that only connects (a CLI talking to a
//! coordinator, a test). Endpoints and their connections must be used inside a tokio runtime.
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
//!   window cut, which a compute thread waiting for that halo feels directly.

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

/// A quinn endpoint on a socket from [`bind_udp`], accepting connections if `server` is
/// given.
fn endpoint_on(addr: SocketAddr, server: Option<quinn::ServerConfig>) -> std::io::Result<Endpoint> {
    let socket = bind_udp(addr)?;
    let mut config = quinn::EndpointConfig::default();
    config
        .max_udp_payload_size(MAX_UDP_PAYLOAD)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
    Endpoint::new(config, server, socket, Arc::new(quinn::TokioRuntime))
}

/// The largest UDP payload an endpoint accepts and path-MTU discovery tries.
///
/// Discovery starts at 1200 bytes and climbs to what the path carries: 1472 on an ordinary
/// Ethernet LAN, this bound on loopback or jumbo frames. The bound is set by GSO, not by any
/// link: quinn hands the kernel up to 10 packets per system call as one UDP datagram, which
/// cannot exceed 64 kB. 10 × 6000 bytes fits; 10 × 8972 (a jumbo frame's payload) does not,
/// and such sends fail outright (measured on loopback: losses, then black-hole detection
/// falling back to 1200 bytes). Packets four times larger than 1472 cut the per-packet work
/// of both network threads: on the 128k distributed bench (2 workers on 2 cores), the compute
/// threads waited less and the median of five alternated runs was 4.5 % faster.
pub const MAX_UDP_PAYLOAD: u16 = 6000;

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
        }
    }
}

impl TransportLimits {
    /// The quinn transport configuration with these limits.
    pub fn transport_config(&self) -> TransportConfig {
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
        // Discovery up to the endpoints' own limit (see `MAX_UDP_PAYLOAD`; quinn's default
        // bound is 1452).
        let mut mtu = quinn::MtuDiscoveryConfig::default();
        mtu.upper_bound(MAX_UDP_PAYLOAD);
        config.mtu_discovery_config(Some(mtu));
        config
    }
}

fn quic_client_config(
    cred: &NodeCredential,
    ca: &CaCertificate,
    transport: &Arc<TransportConfig>,
) -> Result<quinn::ClientConfig, TlsError> {
    let crypto = QuicClientConfig::try_from(client_config(cred, ca)?)?;
    let mut config = quinn::ClientConfig::new(Arc::new(crypto));
    config.transport_config(transport.clone());
    Ok(config)
}

/// Binds a node endpoint on `addr` (port 0 picks a free port) with default limits: it
/// accepts connections from holders of a credential signed by `ca` and connects to others.
pub fn bind_server(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
) -> Result<Endpoint, NetError> {
    bind_server_with(addr, cred, ca, &TransportLimits::default())
}

/// [`bind_server`] with explicit transport limits.
pub fn bind_server_with(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
    limits: &TransportLimits,
) -> Result<Endpoint, NetError> {
    let transport = Arc::new(limits.transport_config());
    let crypto = QuicServerConfig::try_from(server_config(cred, ca)?).map_err(TlsError::from)?;
    let mut server = quinn::ServerConfig::with_crypto(Arc::new(crypto));
    server.transport_config(transport.clone());
    let mut endpoint =
        endpoint_on(addr, Some(server)).map_err(|source| NetError::Bind { addr, source })?;
    endpoint.set_default_client_config(quic_client_config(cred, ca, &transport)?);
    Ok(endpoint)
}

/// A connect-only endpoint on an ephemeral IPv4 port, with default limits.
pub fn client(cred: &NodeCredential, ca: &CaCertificate) -> Result<Endpoint, NetError> {
    let any = SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0));
    client_with(any, cred, ca, &TransportLimits::default())
}

/// A connect-only endpoint bound on `addr`, with explicit limits.
pub fn client_with(
    addr: SocketAddr,
    cred: &NodeCredential,
    ca: &CaCertificate,
    limits: &TransportLimits,
) -> Result<Endpoint, NetError> {
    let transport = Arc::new(limits.transport_config());
    let mut endpoint = endpoint_on(addr, None).map_err(|source| NetError::Bind { addr, source })?;
    endpoint.set_default_client_config(quic_client_config(cred, ca, &transport)?);
    Ok(endpoint)
}

/// Connects to the node at `addr`, whose certificate must name `server_name` (its node
/// name, or `localhost` over loopback), and completes the TLS handshake.
///
/// With TLS 1.3 the client finishes its side before the server has checked the client's
/// certificate, so a server that refuses this node's credential may only show up as the
/// connection closing right after (the first stream operation fails).
pub async fn connect(
    endpoint: &Endpoint,
    addr: SocketAddr,
    server_name: &str,
) -> Result<Connection, NetError> {
    let connecting = endpoint
        .connect(addr, server_name)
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

/// Completes the TLS handshake of an incoming connection (from [`Endpoint::accept`]).
///
/// A client without a valid cluster credential fails here, with the reason logged. Run it
/// in a task per connection so that a slow or hostile client does not hold up the others.
pub async fn accept(incoming: quinn::Incoming) -> Result<Connection, NetError> {
    let addr = incoming.remote_address();
    match incoming.await {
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
