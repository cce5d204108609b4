//! The supervisor's serving tasks: its Zenoh session's queryables (experiment info, leases,
//! results) and the watch of the workers' liveliness tokens, each feeding the lease book.

use super::error::zenoh_err;
use super::lease_book::Shared;
use super::wire::{self, ExperimentOffer, LeaseReply, LeaseRequest, ResultReply, ResultReport};
use super::{RemoteError, RemoteKeys};
use crate::transport::{SessionOptions, open_session_listening};
use std::sync::Arc;
use tokio::task::{JoinHandle, JoinSet};
use tokio_util::sync::CancellationToken;
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};

/// Lease requests held at once; past it, requests are answered "wait" at once.
const MAX_HELD_REQUESTS: usize = 1024;

/// Opens the session, declares the queryables, the workers' liveliness subscriber and the
/// supervisor's token, and spawns one task per input, each ending when `stop` fires. Returns the
/// session, its listen endpoints as bound (a port 0 picked) and the tasks.
pub(super) async fn serve(
    options: &SessionOptions,
    keys: &RemoteKeys,
    offer: ExperimentOffer,
    shared: &Arc<Shared>,
    stop: &CancellationToken,
) -> Result<(Session, Vec<String>, Vec<JoinHandle<()>>), RemoteError> {
    let (session, listening) = open_session_listening(options).await?;
    let queryable = |key: String| {
        let session = &session;
        async move { session.declare_queryable(key.clone()).await.map_err(zenoh_err("declare a queryable", &key)) }
    };
    let info = queryable(keys.info()).await?;
    let lease = queryable(keys.lease()).await?;
    let result = queryable(keys.result()).await?;
    let tokens_key = keys.all_worker_tokens();
    let tokens = session
        .liveliness()
        .declare_subscriber(tokens_key.clone())
        .history(true)
        .await
        .map_err(zenoh_err("declare a liveliness subscriber", &tokens_key))?;
    let token_key = keys.supervisor_token();
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(zenoh_err("declare a liveliness token", &token_key))?;
    let offer_bytes = wire::encode(&offer);
    let tasks = vec![
        tokio::spawn(serve_info(info, offer_bytes, stop.clone())),
        tokio::spawn(serve_leases(lease, shared.clone(), stop.clone())),
        tokio::spawn(serve_results(result, shared.clone(), stop.clone())),
        tokio::spawn(watch_workers(tokens, keys.clone(), shared.clone(), stop.clone(), token)),
    ];
    Ok((session, listening, tasks))
}

async fn reply(query: &Query, bytes: Vec<u8>) {
    if let Err(e) = query.reply(query.key_expr().clone(), bytes).await {
        tracing::warn!(key = %query.key_expr(), error = %e, "reply failed");
    }
}

fn decode_query<T: wire::WireMessage>(query: &Query) -> Result<T, crate::codec::CodecError> {
    let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
    wire::decode::<T>(&bytes)
}

async fn serve_info(q: Queryable<FifoChannelHandler<Query>>, offer: Vec<u8>, stop: CancellationToken) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                reply(&query, offer.clone()).await;
            }
        }
    }
}

async fn serve_leases(q: Queryable<FifoChannelHandler<Query>>, shared: Arc<Shared>, stop: CancellationToken) {
    let mut held = JoinSet::new();
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            Some(_) = held.join_next(), if !held.is_empty() => {}
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                let request = match decode_query::<LeaseRequest>(&query) {
                    Ok(r) => r,
                    Err(e) => {
                        tracing::warn!(error = %e, "bad lease request");
                        let _ = query.reply_err(e.to_string().into_bytes()).await;
                        continue;
                    }
                };
                if held.len() >= MAX_HELD_REQUESTS {
                    reply(&query, wire::encode(&LeaseReply::Wait { retry_after_ms: 500 })).await;
                    continue;
                }
                let shared = shared.clone();
                held.spawn(async move {
                    let answer = shared.want(request.worker).await;
                    reply(&query, wire::encode(&answer)).await;
                });
            }
        }
    }
    held.shutdown().await;
}

async fn serve_results(
    q: Queryable<FifoChannelHandler<Query>>,
    shared: Arc<Shared>,
    stop: CancellationToken,
) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                let answer = match decode_query::<ResultReport>(&query) {
                    Ok(report) => {
                        let (answer, reported) = shared.deliver(report);
                        // Storing the trial's files is blocking I/O: off the runtime's workers.
                        if let Some(reported) = reported {
                            tokio::task::block_in_place(|| reported.record());
                        }
                        answer
                    }
                    Err(e) => {
                        shared.lock().stats.results_rejected += 1;
                        tracing::warn!(error = %e, "rejected a result report that does not decode");
                        ResultReply::Rejected { reason: e.to_string() }
                    }
                };
                reply(&query, wire::encode(&answer)).await;
            }
        }
    }
}

/// Follows the workers' liveliness tokens; holds the supervisor's own token until `stop`.
async fn watch_workers(
    sub: Subscriber<FifoChannelHandler<Sample>>,
    keys: RemoteKeys,
    shared: Arc<Shared>,
    stop: CancellationToken,
    token: zenoh::liveliness::LivelinessToken,
) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = sub.recv_async() => {
                let Ok(sample) = r else { break };
                let Some(worker) = keys.worker_of(sample.key_expr().as_str()) else { continue };
                let alive = sample.kind() == SampleKind::Put;
                tracing::info!(%worker, alive, "remote worker");
                shared.token(worker, alive);
            }
        }
    }
    drop(token);
}
