//! The launcher's queries of the nodes' reports (`explore/<trial>/<robot>/stats/*`): the final
//! reports when a trial ends, and which node answers nothing when the chain stalls.

use super::node_loop::declare_err;
use super::{NodeId, NodeList, TransportError, TrialKeys};
use crate::codec::{NodeReport, TrialAuth};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};
use zenoh::Session;
use zenoh::query::{ConsolidationMode, QueryTarget};

/// How long one query waits for the nodes' replies.
const QUERY_TIMEOUT: Duration = Duration::from_millis(1000);

/// One query on `selector`: every reply that decodes as a report sealed with the trial's key
/// (others are logged and left out).
async fn query_reports(
    session: &Session,
    selector: &str,
    auth: &TrialAuth,
) -> Result<Vec<NodeReport>, TransportError> {
    let replies = session
        .get(selector.to_string())
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(declare_err("query", selector))?;
    let mut reports = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(sample) = reply.result() else { continue };
        match auth.decode::<NodeReport>(&sample.payload().to_bytes()) {
            Ok((_, r)) => reports.push(r),
            Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e, "bad node report"),
        }
    }
    Ok(reports)
}

/// The first node, in chain order, that does not answer a stats query within a second, with the
/// output the chain waits for from it; `None` if every node answers (or the query cannot be
/// made). A stalled chain is blamed on the node that answers nothing (stopped, or hung in its
/// step) rather than on the first output missing at the launcher: with direct links between the
/// nodes, a node stopped halfway through a publication may have reached the launcher and not the
/// next node, which then waits in vain.
pub(super) async fn unresponsive_node(
    session: &Session,
    keys: &TrialKeys,
    auth: &TrialAuth,
) -> Option<(&'static str, &'static str)> {
    let answered: BTreeSet<NodeId> = query_reports(session, &keys.all_stats(), auth)
        .await
        .ok()?
        .iter()
        .filter_map(|r| NodeId::from_name(&r.node))
        .collect();
    [
        (NodeId::Drive, "truth"),
        (NodeId::Sensor, "scan"),
        (NodeId::Slam, "pose"),
        (NodeId::Explorer, "explorer"),
    ]
    .into_iter()
    .find(|(node, _)| !answered.contains(node))
    .map(|(node, output)| (node.as_str(), output))
}

/// Asks every node for its final report until all four answered or `timeout` passed.
pub(super) async fn collect_reports(
    session: &Session,
    keys: &TrialKeys,
    auth: &TrialAuth,
    timeout: Duration,
) -> Result<BTreeMap<NodeId, NodeReport>, TransportError> {
    let t0 = Instant::now();
    let selector = keys.final_stats_selector();
    let mut reports = BTreeMap::new();
    while reports.len() < NodeId::ALL.len() {
        if t0.elapsed() > timeout {
            let missing = NodeList(NodeId::ALL.into_iter().filter(|n| !reports.contains_key(n)).collect());
            return Err(TransportError::NoReport { missing, waited_s: t0.elapsed().as_secs_f64() });
        }
        for r in query_reports(session, &selector, auth).await? {
            if let Some(node) = NodeId::from_name(&r.node) {
                reports.insert(node, r);
            }
        }
    }
    Ok(reports)
}
