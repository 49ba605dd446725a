//! Frames over real QUIC connections: bulk exchange, and malformed input closing only the
//! offending connection.

mod net_common;

use grainflow_runtime::net::{self, peer_close, CloseCode, FrameKind};
use net_common::{assert_still_serving, bounded, cluster, good_client, spawn_echo_server};
use net_common::{Event, Rng};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn thousand_frames_of_random_sizes_both_ways() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);
        let (conn, stream) = good_client(&ca, &client_cred, server.addr, 1).await;
        assert_eq!(server.next_event().await, Event::Accepted(1));

        let kinds = [FrameKind::Halo, FrameKind::Control, FrameKind::Snapshot];
        let mut rng = Rng(42);
        let frames: Vec<(FrameKind, Vec<u8>)> = (0..1000)
            .map(|i| {
                let size = match rng.next_u64() % 10 {
                    0 => 0,
                    1 => (rng.next_u64() % (1 << 20)) as usize, // up to 1 MiB
                    _ => (rng.next_u64() % 20_000) as usize,
                };
                (kinds[i % kinds.len()], rng.bytes(size))
            })
            .collect();
        let total: usize = frames.iter().map(|(_, p)| p.len()).sum();
        assert!(
            total > 20 << 20,
            "only {total} bytes: windows not exercised"
        );

        // Send and receive concurrently: the echo exceeds every flow-control window.
        let (mut writer, mut reader) = stream.into_split();
        let to_send = frames.clone();
        let sender = tokio::spawn(async move {
            for (kind, payload) in &to_send {
                writer.send(*kind, payload).await.expect("send");
            }
            writer.finish().expect("finish");
        });
        for (i, (kind, payload)) in frames.iter().enumerate() {
            let frame = reader.recv().await.expect("recv").expect("a frame");
            assert_eq!(frame.kind, *kind, "frame {i}");
            assert!(frame.payload == *payload, "frame {i}: payload differs");
        }
        assert_eq!(reader.recv().await.expect("clean end"), None);
        sender.await.expect("sender task");
        assert_eq!(server.next_event().await, Event::Ended(Ok(1000)));
        // Loopback carries large datagrams: path-MTU discovery must have climbed past what
        // GSO batches allow between hosts, up to what the endpoints accept (a step's halo
        // in a couple of packets).
        assert_eq!(net::PathKind::of(server.addr), net::PathKind::Loopback);
        let mtu = net::link_stats(&conn).mtu;
        assert!(
            mtu > net::NETWORK_UDP_PAYLOAD && mtu <= net::MAX_UDP_PAYLOAD,
            "packet size {mtu} after 20 MB on loopback"
        );
        net::close_with(&conn, CloseCode::Done, "test over");
    })
    .await;
}

/// Opens a raw stream on a TLS-authenticated connection, writes `bytes` (then finishes the
/// stream if `finish`), and returns how the server closed the connection.
async fn send_raw(
    server: &net_common::Server,
    ca: &net::ClusterCa,
    cred: &net::NodeCredential,
    bytes: &[u8],
    finish: bool,
) -> (CloseCode, String) {
    let ep = net::client(cred, ca.certificate()).unwrap();
    let conn = net::connect(&ep, server.addr, "localhost").await.unwrap();
    let (mut send, _recv) = conn.open_bi().await.unwrap();
    send.write_all(bytes).await.unwrap();
    if finish {
        send.finish().unwrap();
    }
    let closed = conn.closed().await;
    peer_close(&closed).unwrap_or_else(|| panic!("not closed by the server: {closed}"))
}

async fn assert_malformed_closes_only_that_connection(bytes: &[u8], finish: bool, expect: &str) {
    let (ca, server_cred, client_cred) = cluster();
    let mut server = spawn_echo_server(&ca, &server_cred);
    let (code, reason) = send_raw(&server, &ca, &client_cred, bytes, finish).await;
    assert_eq!(code, CloseCode::Malformed, "{reason}");
    assert!(
        reason.contains(expect),
        "close reason {reason:?} lacks {expect:?}"
    );
    match server.next_event().await {
        Event::Handshake(msg) => assert!(msg.contains(expect), "{msg}"),
        other => panic!("unexpected server event {other:?}"),
    }
    assert_still_serving(&mut server, &ca, &client_cred, 2).await;
}

#[tokio::test]
async fn garbage_bytes_close_that_connection() {
    bounded(async {
        let mut garbage = vec![6, 0, 0, 0, 0xee];
        garbage.extend(Rng(7).bytes(200));
        assert_malformed_closes_only_that_connection(&garbage, false, "unknown frame kind 0xee")
            .await;
    })
    .await;
}

#[tokio::test]
async fn garbage_hello_payload_closes_that_connection() {
    bounded(async {
        let mut frame = Vec::new();
        net::encode_frame(FrameKind::Hello, &[0xff; 40], &mut frame).unwrap();
        assert_malformed_closes_only_that_connection(&frame, false, "malformed handshake message")
            .await;
    })
    .await;
}

#[tokio::test]
async fn truncated_frame_closes_that_connection() {
    bounded(async {
        let mut frame = Vec::new();
        net::encode_frame(FrameKind::Hello, &[1; 100], &mut frame).unwrap();
        frame.truncate(30);
        assert_malformed_closes_only_that_connection(&frame, true, "stream ended inside a frame")
            .await;
    })
    .await;
}

#[tokio::test]
async fn oversized_length_prefix_closes_that_connection() {
    bounded(async {
        let prefix = u32::MAX.to_le_bytes();
        assert_malformed_closes_only_that_connection(&prefix, false, "exceeds the limit").await;
    })
    .await;
}

#[tokio::test]
async fn oversized_frame_after_the_handshake_closes_that_connection() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);
        let (conn, stream) = good_client(&ca, &client_cred, server.addr, 1).await;
        assert_eq!(server.next_event().await, Event::Accepted(1));
        // Past the 256 MiB default limit: the header alone must be refused.
        let (mut writer, _reader) = stream.into_split();
        let header = [0xff, 0xff, 0xff, 0x7f, FrameKind::Halo as u8];
        writer.stream().write_all(&header).await.unwrap();
        let closed = conn.closed().await;
        let (code, reason) = peer_close(&closed).expect("closed by the server");
        assert_eq!(code, CloseCode::Malformed);
        assert!(reason.contains("exceeds the limit"), "{reason}");
        match server.next_event().await {
            Event::Ended(Err(msg)) => assert!(msg.contains("exceeds the limit"), "{msg}"),
            other => panic!("unexpected server event {other:?}"),
        }
        assert_still_serving(&mut server, &ca, &client_cred, 2).await;
    })
    .await;
}
