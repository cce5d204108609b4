//! Tests of the node loop's subscriptions (`node_loop.rs` is at its size limit).

use super::node_loop::{Incoming, publisher, put, subscribe_into};
use super::{Channel, SessionOptions, open_session, zenoh_runtime};
use std::time::Duration;
use tokio::sync::mpsc;

/// A callback subscriber whose channel is full waits for room: every sample arrives, in order,
/// through a channel of one (a callback that dropped on a full channel would lose most of them).
#[test]
fn a_full_channel_holds_samples_back_instead_of_dropping_them() {
    let runtime = zenoh_runtime().expect("a runtime");
    runtime.block_on(async {
        // One session, no endpoints: Zenoh delivers its own puts to its own subscribers.
        let options = SessionOptions { mode: Some("peer".into()), ..SessionOptions::default() };
        let session = open_session(&options).await.expect("a session");
        let key = "explore-test/full-channel";
        let (tx, mut rx) = mpsc::channel(1);
        let subscriber = subscribe_into(&session, key, Channel::Scan, tx).await.expect("a subscriber");
        let publisher = publisher(&session, key).await.expect("a publisher");
        const SAMPLES: u8 = 40;
        // On another worker: a callback waiting for room may hold the publishing thread.
        let reader = tokio::spawn(async move {
            let mut got = Vec::new();
            while got.len() < usize::from(SAMPLES) {
                match tokio::time::timeout(Duration::from_secs(10), rx.recv()).await {
                    Ok(Some(Incoming::Sample { channel: Channel::Scan, bytes })) => got.push(bytes),
                    Ok(_) => panic!("not a sample of the channel"),
                    Err(_) => panic!("{} of {SAMPLES} samples within 10 s", got.len()),
                }
                // Slower than the publisher, so the channel is full most of the time.
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
            got
        });
        for i in 0..SAMPLES {
            put(&publisher, vec![i]).await.expect("a put");
        }
        let got = tokio::time::timeout(Duration::from_secs(20), reader)
            .await
            .expect("the reader ends")
            .expect("the reader does not panic");
        assert_eq!(got, (0..SAMPLES).map(|i| vec![i]).collect::<Vec<_>>());
        drop(subscriber);
        let _ = tokio::time::timeout(Duration::from_secs(2), session.close()).await;
    });
}
