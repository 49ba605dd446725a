//! Flow control: a receiver that stops reading holds the sender back.

mod net_common;

use std::time::Duration;

use grainflow_runtime::net::endpoint::{self, DEFAULT_STREAM_RECEIVE_WINDOW};
use grainflow_runtime::net::{self, FrameKind};
use net_common::{bounded, cluster, good_client, hello, loopback};
use tokio::sync::oneshot;

#[tokio::test]
async fn a_stalled_reader_makes_send_wait() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let ep = net::bind_server(loopback(), &server_cred, ca.certificate()).unwrap();
        let addr = ep.local_addr().unwrap();
        let (release, released) = oneshot::channel::<()>();
        let server = tokio::spawn(async move {
            let incoming = ep.accept().await.expect("an incoming connection");
            let conn = endpoint::accept(incoming).await.expect("tls");
            let (stream, _) = net::server_handshake(&conn, &hello(0))
                .await
                .expect("handshake");
            // Read nothing until released.
            let _ = released.await;
            let (_writer, mut reader) = stream.into_split();
            let (mut frames, mut bytes) = (0usize, 0usize);
            while let Some(frame) = reader.recv().await.expect("recv") {
                frames += 1;
                bytes += frame.payload.len();
            }
            (frames, bytes)
        });

        let (_conn, stream) = good_client(&ca, &client_cred, addr, 1).await;
        let (mut writer, _reader) = stream.into_split();
        let payload = vec![0xab_u8; 64 << 10];
        let frame_bytes = payload.len() + 5;
        let window = DEFAULT_STREAM_RECEIVE_WINDOW as usize;
        let mut release = Some(release);
        let mut sent = 0usize;
        let mut frames = 0usize;
        while release.is_some() {
            let send = writer.send(FrameKind::Halo, &payload);
            tokio::pin!(send);
            match tokio::time::timeout(Duration::from_millis(500), &mut send).await {
                Ok(done) => {
                    done.expect("send");
                    sent += frame_bytes;
                    frames += 1;
                    assert!(
                        sent <= window + 2 * frame_bytes,
                        "send kept completing: {sent} bytes against a {window}-byte window"
                    );
                }
                Err(_) => {
                    // Held back, and stays so while the reader is stalled.
                    assert!(sent > 0, "the very first send blocked");
                    let still = tokio::time::timeout(Duration::from_millis(300), &mut send).await;
                    assert!(still.is_err(), "send completed with the reader stalled");
                    release.take().map(|tx| tx.send(()));
                    tokio::time::timeout(Duration::from_secs(10), &mut send)
                        .await
                        .expect("send did not resume once the reader read")
                        .expect("send");
                    sent += frame_bytes;
                    frames += 1;
                }
            }
        }
        assert!(sent >= window / 2, "blocked after only {sent} bytes");
        writer.finish().expect("finish");
        let (got_frames, got_bytes) = server.await.expect("server task");
        assert_eq!(got_frames, frames);
        assert_eq!(got_bytes, frames * payload.len());
    })
    .await;
}
