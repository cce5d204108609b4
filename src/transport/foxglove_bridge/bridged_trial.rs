//! One trial as the bridge follows it: its view and channels, its map replica, its latest
//! poses; and the keys and queries the bridge reads it by.

use crate::codec::{self, WireMessage};
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::{MapUpdate, Tick};
use crate::recording::{FoxgloveView, ViewTopic};
use crate::trial_keys::TrialKeys;
use foxglove::RawChannel;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use super::QUERY_TIMEOUT;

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
    pub(super) fn view_ref(&self) -> &FoxgloveView {
        self.view.as_ref().expect("a bridged trial's samples are handled once its view is made")
    }
}

/// The one answer of a query on `key`, decoded; none when nobody answered in time.
pub(super) async fn query<M: WireMessage>(session: &zenoh::Session, key: &str) -> Result<Option<M>, String> {
    let replies =
        session.get(key).timeout(QUERY_TIMEOUT).await.map_err(|e| format!("querying {key}: {e}"))?;
    let mut answer = None;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            match codec::decode::<M>(&sample.payload().to_bytes(), None) {
                Ok((_, m)) => answer = Some(m),
                Err(e) => return Err(format!("{key}: {e}")),
            }
        }
    }
    Ok(answer)
}
