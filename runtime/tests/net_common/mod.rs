//! Shared fixtures for the `net_*` tests: a cluster CA with credentials, an echo server that
//! reports what happened to every connection, and a log capture.
#![allow(dead_code)] // Each test file uses a different part of this module.

use std::future::Future;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use grainflow_runtime::net::{
    self, close_with, endpoint, CloseCode, ClusterCa, FramedStream, HandshakeError, Hello,
    NodeCredential, Role,
};
use tokio::sync::mpsc;

/// Scene hash of the fixtures' run.
pub const SCENE: [u8; 32] = [0x5c; 32];

/// Bound on every test's duration.
pub const TEST_TIMEOUT: Duration = Duration::from_secs(60);

/// Runs `fut`, failing the test if it takes longer than [`TEST_TIMEOUT`].
pub async fn bounded<T>(fut: impl Future<Output = T>) -> T {
    tokio::time::timeout(TEST_TIMEOUT, fut)
        .await
        .expect("test timed out")
}

/// `127.0.0.1:0`.
pub fn loopback() -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
}

/// A worker's hello for the fixtures' scene.
pub fn hello(node_id: u32) -> Hello {
    Hello::new(SCENE, node_id, Role::Worker)
}

/// What the server did with one connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// TLS failed; the error message.
    Tls(String),
    /// The handshake failed; the error message.
    Handshake(String),
    /// The handshake succeeded with this node.
    Accepted(u32),
    /// The echo session ended: frames echoed, or the error that ended it.
    Ended(Result<usize, String>),
}

/// A running echo server.
pub struct Server {
    /// Where it listens.
    pub addr: SocketAddr,
    /// One or more events per connection, in order.
    pub events: mpsc::UnboundedReceiver<Event>,
    /// Its endpoint (dropping it does not stop the server task).
    pub endpoint: net::NodeEndpoint,
}

impl Server {
    /// The next event, failing the test if none comes within 20 s.
    pub async fn next_event(&mut self) -> Event {
        tokio::time::timeout(Duration::from_secs(20), self.events.recv())
            .await
            .expect("no server event within 20 s")
            .expect("server stopped")
    }
}

/// Starts a server (node 0) that handshakes every connection and echoes every frame of its
/// control stream back until the client finishes the stream.
pub fn spawn_echo_server(ca: &ClusterCa, cred: &NodeCredential) -> Server {
    let endpoint = net::bind_server(loopback(), cred, ca.certificate()).expect("bind");
    let addr = endpoint.local_addr().expect("local addr");
    let (tx, events) = mpsc::unbounded_channel();
    let ep = endpoint.clone();
    tokio::spawn(async move {
        while let Some(incoming) = ep.accept().await {
            let tx = tx.clone();
            tokio::spawn(async move {
                let conn = match endpoint::accept(incoming).await {
                    Ok(conn) => conn,
                    Err(err) => return drop(tx.send(Event::Tls(err.to_string()))),
                };
                let stream = match net::server_handshake(&conn, &hello(0)).await {
                    Ok((stream, client)) => {
                        let _ = tx.send(Event::Accepted(client.node_id));
                        stream
                    }
                    Err(err) => return drop(tx.send(Event::Handshake(err.to_string()))),
                };
                let ended = echo(stream).await;
                if let Err(err) = &ended {
                    close_with(&conn, err.close_code(), &err.to_string());
                }
                let _ = tx.send(Event::Ended(ended.map_err(|e| e.to_string())));
                // Keep the connection until the client has read everything and closes.
                let _ = tokio::time::timeout(Duration::from_secs(10), conn.closed()).await;
            });
        }
    });
    Server {
        addr,
        events,
        endpoint,
    }
}

async fn echo(stream: FramedStream) -> Result<usize, net::NetError> {
    let (mut writer, mut reader) = stream.into_split();
    let mut count = 0;
    while let Some(frame) = reader.recv().await? {
        writer.send(frame.kind, &frame.payload).await?;
        count += 1;
    }
    writer.finish()?;
    Ok(count)
}

/// A client endpoint for `cred`, connected and handshaken with the server as `node_id`.
pub async fn good_client(
    ca: &ClusterCa,
    cred: &NodeCredential,
    addr: SocketAddr,
    node_id: u32,
) -> (quinn::Connection, FramedStream) {
    let ep = net::client(cred, ca.certificate()).expect("client endpoint");
    let conn = net::connect(&ep, addr, "localhost").await.expect("connect");
    let (stream, server) = net::client_handshake(&conn, &hello(node_id))
        .await
        .expect("handshake");
    assert_eq!(server.node_id, 0);
    (conn, stream)
}

/// Checks that the server still works: a fresh good client handshakes, gets one frame
/// echoed, and the server reports it.
pub async fn assert_still_serving(
    server: &mut Server,
    ca: &ClusterCa,
    cred: &NodeCredential,
    node_id: u32,
) {
    let (conn, mut stream) = good_client(ca, cred, server.addr, node_id).await;
    assert_eq!(server.next_event().await, Event::Accepted(node_id));
    stream
        .send(net::FrameKind::Control, b"still there?")
        .await
        .expect("send");
    let frame = stream.recv().await.expect("recv").expect("a frame");
    assert_eq!(&frame.payload[..], b"still there?");
    stream.finish().expect("finish");
    assert_eq!(stream.recv().await.expect("clean end"), None);
    assert_eq!(server.next_event().await, Event::Ended(Ok(1)));
    close_with(&conn, CloseCode::Done, "test over");
}

/// Connects with `hello`, which the server must refuse, and returns the handshake's error.
pub async fn refused(
    server: &Server,
    ca: &ClusterCa,
    cred: &NodeCredential,
    hello: Hello,
) -> HandshakeError {
    let ep = net::client(cred, ca.certificate()).unwrap();
    let conn = net::connect(&ep, server.addr, "localhost").await.unwrap();
    net::client_handshake(&conn, &hello)
        .await
        .expect_err("mismatched hello accepted")
}

/// A CA with credentials for the server ("node-0") and one client ("node-1").
pub fn cluster() -> (ClusterCa, NodeCredential, NodeCredential) {
    let ca = ClusterCa::ephemeral().expect("ca");
    let server = ca.issue_ephemeral("node-0").expect("server credential");
    let client = ca.issue_ephemeral("node-1").expect("client credential");
    (ca, server, client)
}

/// A deterministic pseudo-random generator (splitmix64) for test data.
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// `n` random bytes.
    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next_u64() as u8).collect()
    }
}

/// A tracing subscriber writing into a shared buffer, to assert on log lines.
#[derive(Clone, Default)]
pub struct LogCapture(Arc<Mutex<Vec<u8>>>);

impl LogCapture {
    /// Everything logged so far.
    pub fn contents(&self) -> String {
        String::from_utf8_lossy(&self.0.lock().expect("log lock")).into_owned()
    }

    /// Installs the capture for the current thread (use a current-thread runtime).
    pub fn install(&self) -> tracing::subscriber::DefaultGuard {
        let subscriber = tracing_subscriber::fmt()
            .with_writer(self.clone())
            .with_ansi(false)
            .with_max_level(tracing::Level::INFO)
            .finish();
        tracing::subscriber::set_default(subscriber)
    }
}

impl std::io::Write for LogCapture {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().expect("log lock").extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogCapture {
    type Writer = LogCapture;

    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}
