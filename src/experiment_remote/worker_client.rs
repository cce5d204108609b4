//! The worker's side of the protocol: discover a supervisor, ask for leases, send results.

use super::error::zenoh_err;
use super::wire::{self, ExperimentOffer, LeaseReply, LeaseRequest, ResultReply, ResultReport, WireMessage};
use super::{RemoteError, RemoteKeys};
use std::time::{Duration, Instant};
use zenoh::Session;

/// Where a worker looks for experiments on offer.
pub const DISCOVERY_KEY: &str = "explore/experiment/*/info";
/// How long a worker waits for the answer to one lease request (the supervisor answers within
/// [`super::LEASE_HOLD`]).
pub const LEASE_QUERY_TIMEOUT: Duration = Duration::from_secs(5);
/// How often discovery asks again.
const DISCOVERY_PERIOD: Duration = Duration::from_millis(300);

/// One query to `key` with `payload`; the first decodable reply, `None` when none came in time.
async fn ask<R: WireMessage>(
    session: &Session,
    key: &str,
    payload: Option<Vec<u8>>,
    timeout: Duration,
) -> Result<Option<R>, RemoteError> {
    let mut get = session.get(key).timeout(timeout);
    if let Some(p) = payload {
        get = get.payload(p);
    }
    let replies = get.await.map_err(zenoh_err("query", key))?;
    let mut last_error = None;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => match wire::decode::<R>(&sample.payload().to_bytes()) {
                Ok(r) => return Ok(Some(r)),
                Err(e) => last_error = Some(e.to_string()),
            },
            Err(e) => {
                last_error =
                    Some(format!("error reply: {}", String::from_utf8_lossy(&e.payload().to_bytes())))
            }
        }
    }
    match last_error {
        Some(message) => Err(RemoteError::Payload { key: key.to_string(), message }),
        None => Ok(None),
    }
}

/// Asks for experiments on offer until a supervisor answers (with an experiment whose SHA-256
/// starts with `sha256_prefix`, if given) or `patience` passed.
pub async fn discover(
    session: &Session,
    sha256_prefix: Option<&str>,
    patience: Duration,
) -> Result<ExperimentOffer, RemoteError> {
    let started = Instant::now();
    loop {
        let replies = session
            .get(DISCOVERY_KEY)
            .timeout(Duration::from_millis(1000))
            .await
            .map_err(zenoh_err("query", DISCOVERY_KEY))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            match wire::decode::<ExperimentOffer>(&sample.payload().to_bytes()) {
                Ok(offer) if sha256_prefix.is_none_or(|p| offer.sha256.starts_with(p)) => return Ok(offer),
                Ok(_) => {}
                Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e, "bad experiment offer"),
            }
        }
        if started.elapsed() >= patience {
            return Err(RemoteError::NoSupervisor {
                key: DISCOVERY_KEY.to_string(),
                waited_s: started.elapsed().as_secs_f64(),
            });
        }
        tokio::time::sleep(DISCOVERY_PERIOD).await;
    }
}

/// Asks for one trial; `None` when no supervisor answered within [`LEASE_QUERY_TIMEOUT`].
pub async fn request_lease(
    session: &Session,
    keys: &RemoteKeys,
    worker: &str,
) -> Result<Option<LeaseReply>, RemoteError> {
    let request = wire::encode(&LeaseRequest { worker: worker.to_string() });
    ask(session, &keys.lease(), Some(request), LEASE_QUERY_TIMEOUT).await
}

/// Sends one attempt's outcome; `None` when no supervisor answered within `timeout`.
pub async fn send_result(
    session: &Session,
    keys: &RemoteKeys,
    report: &ResultReport,
    timeout: Duration,
) -> Result<Option<ResultReply>, RemoteError> {
    ask(session, &keys.result(), Some(wire::encode(report)), timeout).await
}

/// Whether the supervisor's liveliness token is there.
pub async fn supervisor_alive(session: &Session, keys: &RemoteKeys) -> Result<bool, RemoteError> {
    let key = keys.supervisor_token();
    let replies = session
        .liveliness()
        .get(key.as_str())
        .timeout(Duration::from_millis(1000))
        .await
        .map_err(zenoh_err("liveliness query", &key))?;
    let mut alive = false;
    while let Ok(reply) = replies.recv_async().await {
        alive |= reply.result().is_ok();
    }
    Ok(alive)
}
