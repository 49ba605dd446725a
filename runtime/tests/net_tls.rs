//! Mutual TLS with the cluster CA: who may connect, and the CA and credential files.

mod net_common;

use std::sync::Arc;

use grainflow_runtime::net::{self, tls, ClusterCa, NodeCredential, TlsError};
use net_common::{assert_still_serving, bounded, cluster, hello, spawn_echo_server, Event};

#[tokio::test]
async fn credential_from_another_ca_is_refused_and_server_keeps_serving() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);

        // A node admitted by another cluster's CA, which trusts our CA's server certificate.
        let other = ClusterCa::ephemeral().unwrap();
        let intruder = other.issue_ephemeral("node-9").unwrap();
        let ep = net::client(&intruder, ca.certificate()).unwrap();
        let outcome = async {
            let conn = net::connect(&ep, server.addr, "localhost").await?;
            net::client_handshake(&conn, &hello(9)).await?;
            Ok::<_, Box<dyn std::error::Error>>(())
        }
        .await;
        assert!(outcome.is_err(), "intruder completed a handshake");
        match server.next_event().await {
            Event::Tls(msg) => assert!(msg.contains("certificate"), "{msg}"),
            other => panic!("server did not refuse at TLS: {other:?}"),
        }

        assert_still_serving(&mut server, &ca, &client_cred, 1).await;
    })
    .await;
}

#[tokio::test]
async fn server_from_another_ca_is_refused_by_the_client() {
    bounded(async {
        let (ca, _, client_cred) = cluster();
        let other = ClusterCa::ephemeral().unwrap();
        let impostor = other.issue_ephemeral("node-0").unwrap();
        // The impostor server trusts our CA, so only the client's check can refuse it.
        let mut server = spawn_echo_server(&ca, &impostor);
        let ep = net::client(&client_cred, ca.certificate()).unwrap();
        let err = net::connect(&ep, server.addr, "localhost")
            .await
            .expect_err("client accepted a server of another CA");
        assert!(err.to_string().contains("certificate"), "{err}");
        assert!(matches!(server.next_event().await, Event::Tls(_)));
    })
    .await;
}

#[tokio::test]
async fn client_without_certificate_is_refused() {
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);

        let mut crypto = rustls::ClientConfig::builder_with_provider(tls::provider())
            .with_protocol_versions(&[&rustls::version::TLS13])
            .unwrap()
            .with_root_certificates(ca.certificate().root_store().unwrap())
            .with_no_client_auth();
        crypto.alpn_protocols = vec![tls::ALPN.to_vec()];
        let quic = quinn::crypto::rustls::QuicClientConfig::try_from(crypto).unwrap();
        let ep = quinn::Endpoint::client(net_common::loopback()).unwrap();
        let config = quinn::ClientConfig::new(Arc::new(quic));
        let outcome = async {
            let conn = ep.connect_with(config, server.addr, "localhost")?.await?;
            net::client_handshake(&conn, &hello(5)).await?;
            Ok::<_, Box<dyn std::error::Error>>(())
        }
        .await;
        assert!(outcome.is_err(), "anonymous client completed a handshake");
        match server.next_event().await {
            Event::Tls(msg) => assert!(msg.contains("certificate"), "{msg}"),
            other => panic!("server did not refuse at TLS: {other:?}"),
        }

        assert_still_serving(&mut server, &ca, &client_cred, 1).await;
    })
    .await;
}

#[tokio::test]
async fn ca_and_credentials_round_trip_through_files() {
    bounded(async {
        let dir = tempfile::tempdir().unwrap();
        let ca_dir = dir.path().join("ca");
        let created = ClusterCa::create(&ca_dir).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(ca_dir.join("ca.key"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "ca.key mode {mode:o}");
        }
        assert!(matches!(
            ClusterCa::create(&ca_dir),
            Err(TlsError::Exists { .. })
        ));

        // Issue with the CA as loaded from disk: its certificates chain to the original.
        let loaded = ClusterCa::load(&ca_dir).unwrap();
        assert_eq!(loaded.certificate().der(), created.certificate().der());
        let node_dir = dir.path().join("nodes");
        loaded.issue(&node_dir, "node-0").unwrap();
        loaded.issue(&node_dir, "node-1").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let key = node_dir.join("node-1.key");
            let mode = std::fs::metadata(key).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600, "node key mode {mode:o}");
        }
        let server_cred = NodeCredential::load(&node_dir, "node-0").unwrap();
        let client_cred = NodeCredential::load(&node_dir, "node-1").unwrap();
        let ca = ClusterCa::load(&ca_dir).unwrap();
        let mut server = spawn_echo_server(&ca, &server_cred);
        assert_still_serving(&mut server, &ca, &client_cred, 1).await;
    })
    .await;
}

#[test]
fn file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = ClusterCa::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("ca.pem"), "{err}");

    std::fs::write(dir.path().join("node-3.pem"), "not a certificate").unwrap();
    let err = NodeCredential::load(dir.path(), "node-3")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("node-3.pem") && err.contains("certificate"),
        "{err}"
    );

    let ca = ClusterCa::ephemeral().unwrap();
    ca.issue(dir.path(), "node-4").unwrap();
    std::fs::write(dir.path().join("node-4.key"), "-----BEGIN NOTHING-----\n").unwrap();
    let err = NodeCredential::load(dir.path(), "node-4")
        .unwrap_err()
        .to_string();
    assert!(err.contains("node-4.key"), "{err}");

    let err = ca.issue(dir.path(), "../escape").unwrap_err();
    assert!(matches!(err, TlsError::InvalidName { .. }), "{err}");
}
