//! Handshake refusals are logged on both sides. Alone in its file (its own test process):
//! tracing caches per-callsite interest process-wide, so log capture with a thread-local
//! subscriber is only reliable when no other test logs concurrently.

mod net_common;

use grainflow_runtime::net::handshake::hex;
use grainflow_runtime::net::{HandshakeError, Hello, Role};
use net_common::refused;
use net_common::SCENE;
use net_common::{assert_still_serving, bounded, cluster, spawn_echo_server, Event, LogCapture};

#[tokio::test]
async fn scene_hash_mismatch_is_refused_naming_both_hashes() {
    let logs = LogCapture::default();
    let _guard = logs.install();
    bounded(async {
        let (ca, server_cred, client_cred) = cluster();
        let mut server = spawn_echo_server(&ca, &server_cred);
        let theirs = [0xd1; 32];
        let err = refused(
            &server,
            &ca,
            &client_cred,
            Hello::new(theirs, 7, Role::Worker),
        )
        .await;
        let (ours, theirs) = (hex(&SCENE), hex(&theirs));
        assert!(matches!(err, HandshakeError::Refused { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(
            msg.contains(&ours) && msg.contains(&theirs) && msg.contains("node 7"),
            "{msg}"
        );
        match server.next_event().await {
            Event::Handshake(msg) => {
                assert!(msg.contains(&ours) && msg.contains(&theirs), "{msg}")
            }
            other => panic!("unexpected server event {other:?}"),
        }

        // Both sides logged the refusal as an error naming both hashes.
        let text = logs.contents();
        let logged = |needle: &str| {
            text.lines().any(|line| {
                line.contains("ERROR")
                    && line.contains(needle)
                    && line.contains(&ours)
                    && line.contains(&theirs)
            })
        };
        assert!(
            logged("refusing node 7"),
            "server did not log the refusal:\n{text}"
        );
        assert!(
            logged("refused by the server"),
            "client did not log the refusal:\n{text}"
        );

        assert_still_serving(&mut server, &ca, &client_cred, 1).await;
        let text = logs.contents();
        assert!(text.contains("accepted node 1 (Worker)"), "{text}");
    })
    .await;
}
