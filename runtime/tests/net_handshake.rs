//! The versioned handshake over real connections: refusals name both sides and are logged
//! on both sides, and the server keeps serving.

mod net_common;

use grainflow_runtime::net::handshake::PROTOCOL_VERSION;
use grainflow_runtime::net::{self, HandshakeError, Hello, Role};
use net_common::refused;
use net_common::SCENE;
use net_common::{assert_still_serving, bounded, cluster, spawn_echo_server, Event};

#[tokio::test]
async fn wrong_protocol_version_is_refused_and_server_keeps_serving() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);
        let hello = Hello {
            protocol_version: PROTOCOL_VERSION + 98,
            ..Hello::new(SCENE, 3, Role::Worker)
        };
        let err = refused(&server, &ca, &client_cred, hello).await;
        let msg = err.to_string();
        let (theirs, ours) = (
            format!("version {}", PROTOCOL_VERSION + 98),
            format!("version {PROTOCOL_VERSION}"),
        );
        assert!(matches!(err, HandshakeError::Refused { .. }), "{err:?}");
        assert!(
            msg.contains(&theirs) && msg.contains(&ours) && msg.contains("node 3"),
            "{msg}"
        );
        match server.next_event().await {
            Event::Handshake(msg) => assert!(msg.contains(&theirs), "{msg}"),
            other => panic!("unexpected server event {other:?}"),
        }
        assert_still_serving(&mut server, &ca, &client_cred, 4).await;
    })
    .await;
}

#[tokio::test]
async fn handshake_reports_the_peers() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);
        let ep = net::client(&client_cred, ca.certificate()).unwrap();
        let conn = net::connect(&ep, server.addr, "localhost").await.unwrap();
        let me = Hello::new(SCENE, 11, Role::Coordinator);
        let (_stream, peer) = net::client_handshake(&conn, &me).await.unwrap();
        assert_eq!(peer, net_common::hello(0));
        assert_eq!(server.next_event().await, Event::Accepted(11));
    })
    .await;
}
