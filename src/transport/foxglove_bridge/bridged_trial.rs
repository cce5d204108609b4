//! One trial as the bridge follows it: its view and channels, its map replica, its latest
//! poses; and the keys and queries the bridge reads it by.

use crate::codec::{self, Verify, WireMessage};
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::{Decision, MapUpdate, Tick};
use crate::recording::{FoxgloveView, ViewTopic};
use crate::trial_keys::TrialKeys;
use foxglove::RawChannel;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use super::QUERY_TIMEOUT;

/// Decisions kept while the map's geometry is not known yet (the first snapshot on its way).
const PENDING_DECISIONS_MAX: usize = 16;

/// `explore/<trial>/<robot>/<suffix>` split, the suffix possibly with slashes.
pub(super) fn split_key(key: &str) -> Option<(&str, &str, &str)> {
    let mut parts = key.splitn(4, '/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some("explore"), Some(trial), Some(robot), Some(suffix)) => Some((trial, robot, suffix)),
        _ => None,
    }
}

/// One bridged trial.
pub(super) struct Bridged {
    pub(super) keys: TrialKeys,
    pub(super) run_id: Option<u64>,
    pub(super) view: Option<FoxgloveView>,
    pub(super) channels: BTreeMap<ViewTopic, Arc<RawChannel>>,
    pub(super) grid: Option<ReflectionGrid>,
    /// The last map update the grid holds (none: a snapshot of an empty map).
    pub(super) applied_through: Option<Tick>,
    pub(super) snapshot_pending: bool,
    /// A lost update or a rebase left the map behind: updates are ignored until a snapshot.
    pub(super) stale: bool,
    /// When the last snapshot was asked for.
    pub(super) last_snapshot_query: Option<std::time::Instant>,
    pub(super) pending_updates: VecDeque<MapUpdate>,
    pub(super) truth: Option<Pose2>,
    pub(super) estimate: Pose2,
    /// Decisions that came before the map's geometry (the first snapshot).
    pending_decisions: VecDeque<Decision>,
}

impl Bridged {
    pub(super) fn new(keys: TrialKeys) -> Self {
        Self {
            keys,
            run_id: None,
            view: None,
            channels: BTreeMap::new(),
            grid: None,
            applied_through: None,
            snapshot_pending: false,
            stale: false,
            last_snapshot_query: None,
            pending_updates: VecDeque::new(),
            truth: None,
            estimate: Pose2::default(),
            pending_decisions: VecDeque::new(),
        }
    }

    pub(super) fn close(&mut self) {
        for channel in self.channels.values() {
            channel.close();
        }
        self.channels.clear();
    }
}

impl Bridged {
    /// A decision's messages, for the topics a client subscribed to: the decision, the frontier
    /// and, at most every map period, the segments. The last two need the map's geometry: until
    /// the first snapshot they wait (the last [`PENDING_DECISIONS_MAX`]).
    pub(super) fn decision_messages(&mut self, d: Decision) -> Vec<(ViewTopic, Tick, Vec<u8>)> {
        let mut out = Vec::new();
        if self.watched(ViewTopic::Decision)
            && let Some(Ok(bytes)) = self.view.as_ref().map(|v| v.decision(d.tick, &d))
        {
            out.push((ViewTopic::Decision, d.tick, bytes));
        }
        if self.grid.is_none() {
            if self.pending_decisions.len() >= PENDING_DECISIONS_MAX {
                self.pending_decisions.pop_front();
            }
            self.pending_decisions.push_back(d);
            return out;
        }
        self.draw_decision(&d, &mut out);
        out
    }

    /// The frontiers and segments of the decisions that waited for the map's geometry.
    pub(super) fn pending_decision_messages(&mut self) -> Vec<(ViewTopic, Tick, Vec<u8>)> {
        let mut out = Vec::new();
        for d in std::mem::take(&mut self.pending_decisions) {
            self.draw_decision(&d, &mut out);
        }
        out
    }

    fn watched(&self, topic: ViewTopic) -> bool {
        self.channels.get(&topic).is_some_and(|c| c.has_sinks())
    }

    fn draw_decision(&mut self, d: &Decision, out: &mut Vec<(ViewTopic, Tick, Vec<u8>)>) {
        let (frontiers, segments) = (self.watched(ViewTopic::Frontiers), self.watched(ViewTopic::Segments));
        let (Some(view), Some(geometry)) = (self.view.as_mut(), self.grid.as_ref().map(|g| *g.geometry()))
        else {
            return;
        };
        if frontiers && let Ok(bytes) = view.frontiers(d.tick, d, &geometry) {
            out.push((ViewTopic::Frontiers, d.tick, bytes));
        }
        if let Some(s) = d.segments.as_ref().filter(|_| segments)
            && view.segments_due(d.tick)
            && let Ok(bytes) = view.segments(d.tick, s, &geometry)
        {
            out.push((ViewTopic::Segments, d.tick, bytes));
        }
    }

    pub(super) fn view_ref(&self) -> &FoxgloveView {
        self.view.as_ref().expect("a bridged trial's samples are handled once its view is made")
    }
}

/// Why a query of a trial's key gave nothing the bridge can use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum QueryError {
    /// Zenoh refused the query (its error carries no type to keep).
    #[error("querying {key}: {message}")]
    Query { key: String, message: String },
    #[error("{key}: {source}")]
    Decode { key: String, source: codec::CodecError },
    #[error("no answer on {key}")]
    NoAnswer { key: String },
}

/// The one answer of a query on `key`, decoded; none when nobody answered in time.
pub(super) async fn query<M: WireMessage>(
    session: &zenoh::Session,
    key: &str,
) -> Result<Option<M>, QueryError> {
    let replies = session
        .get(key)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(|e| QueryError::Query { key: key.to_string(), message: e.to_string() })?;
    let mut answer = None;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            match codec::decode::<M>(&sample.payload().to_bytes(), None, Verify::Unchecked) {
                Ok((_, m)) => answer = Some(m),
                Err(source) => return Err(QueryError::Decode { key: key.to_string(), source }),
            }
        }
    }
    Ok(answer)
}
