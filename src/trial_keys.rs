//! The key expressions of a trial, `explore/<trial>/<robot>/...`: what the Zenoh deployment
//! publishes on, and the channel names a recording uses for the same messages.

use crate::config::TrialConfig;
use crate::key_segment::key_segment_from;
use std::path::Path;

/// The robot name of a trial that names none: the third segment of its keys.
pub const DEFAULT_ROBOT: &str = "robot1";
/// The four nodes of a robot (as processes: `explore-<name>`); by name in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeId {
    Sensor,
    Drive,
    Slam,
    Explorer,
}

impl NodeId {
    pub const ALL: [NodeId; 4] = [NodeId::Sensor, NodeId::Drive, NodeId::Slam, NodeId::Explorer];

    /// The name in its keys, liveliness token, binary and node report.
    pub fn as_str(self) -> &'static str {
        match self {
            NodeId::Sensor => "sensor",
            NodeId::Drive => "drive",
            NodeId::Slam => "slam",
            NodeId::Explorer => "explorer",
        }
    }

    /// The node of that name, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|n| n.as_str() == name)
    }

    /// Its key in `summary.json`'s `timing_ms`: the slam node times the localization step.
    pub fn timing_label(self) -> &'static str {
        match self {
            NodeId::Slam => "localization",
            other => other.as_str(),
        }
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
/// The selector parameter that marks the launcher's query for the final node reports (see
/// [`TrialKeys::final_stats_selector`]).
pub const FINAL_REPORT_PARAMETER: &str = "final";

/// The keys of one trial, all under `explore/<trial>/<robot>/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialKeys {
    pub trial: String,
    pub robot: String,
    prefix: String,
}

/// A published channel and its key suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// `truth`: TruePose, drive → sensor, slam, launcher.
    Truth,
    /// `odom`: Odometry, drive → slam.
    Odometry,
    /// `scan`: Scan, sensor → slam.
    Scan,
    /// `pose`: PoseEstimate, slam → explorer, drive, launcher.
    Pose,
    /// `map/update`: MapUpdate, slam → explorer, launcher, monitors.
    MapUpdate,
    /// `explorer`: ExplorerTick (status, goal, path of one tick), explorer → drive, launcher.
    Explorer,
    /// `goal`: Goal, explorer → monitors (also inside `explorer`).
    Goal,
    /// `cmd`: VelocityCommand, drive → monitors.
    Cmd,
    /// `decision`: Decision (what the strategy weighed), explorer → monitors, on every plan.
    Decision,
    /// `status`: TrialStatus, launcher → nodes, monitors.
    Status,
    /// `status/json`: the status as JSON.
    StatusJson,
    /// `start`: StartSignal, launcher → drive.
    Start,
}

impl Channel {
    pub const CHAIN: [Channel; 8] = [
        Channel::Truth,
        Channel::Odometry,
        Channel::Scan,
        Channel::Pose,
        Channel::MapUpdate,
        Channel::Explorer,
        Channel::Goal,
        Channel::Cmd,
    ];

    pub fn suffix(self) -> &'static str {
        match self {
            Channel::Truth => "truth",
            Channel::Odometry => "odom",
            Channel::Scan => "scan",
            Channel::Pose => "pose",
            Channel::MapUpdate => "map/update",
            Channel::Explorer => "explorer",
            Channel::Goal => "goal",
            Channel::Cmd => "cmd",
            Channel::Decision => "decision",
            Channel::Status => "status",
            Channel::StatusJson => "status/json",
            Channel::Start => "start",
        }
    }
}

/// A name (`what`: trial, robot, ...) that cannot be one segment of a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} \"{segment}\" must be non-empty and use only letters, digits, '-', '_' and '.'")]
pub struct InvalidKeySegment {
    pub what: String,
    pub segment: String,
}

/// Checks that `s` can be one segment of a key expression: non-empty, ASCII letters, digits,
/// `-`, `_` and `.` only.
pub fn validate_key_segment(what: &str, s: &str) -> Result<(), InvalidKeySegment> {
    if !crate::key_segment::is_key_segment(s) {
        return Err(InvalidKeySegment { what: what.to_string(), segment: s.to_string() });
    }
    Ok(())
}

impl TrialKeys {
    pub fn new(trial: &str, robot: &str) -> Result<Self, InvalidKeySegment> {
        validate_key_segment("trial", trial)?;
        validate_key_segment("robot", robot)?;
        Ok(Self { trial: trial.into(), robot: robot.into(), prefix: format!("explore/{trial}/{robot}") })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn channel(&self, channel: Channel) -> String {
        format!("{}/{}", self.prefix, channel.suffix())
    }

    /// Queryable of the launcher: the [`crate::codec::TrialSpec`].
    pub fn config(&self) -> String {
        format!("{}/config", self.prefix)
    }

    /// Queryable of the map owner (the slam node): the [`crate::codec::MapSnapshot`].
    pub fn map(&self) -> String {
        format!("{}/map", self.prefix)
    }

    /// Queryable of each node: its [`crate::codec::NodeReport`].
    /// (The selector parameter of [`Self::final_stats_selector`] is [`FINAL_REPORT_PARAMETER`].)
    pub fn stats(&self, node: &str) -> String {
        format!("{}/stats/{node}", self.prefix)
    }

    pub fn all_stats(&self) -> String {
        format!("{}/stats/*", self.prefix)
    }

    /// The launcher's query for the final reports: [`Self::all_stats`] with the parameter
    /// [`FINAL_REPORT_PARAMETER`]. A node exits after the trial's end only once it has answered
    /// a query with that parameter, so a monitor's plain query on `stats/*` (mid-trial or after
    /// the end) never makes a node leave before the launcher has its report.
    pub fn final_stats_selector(&self) -> String {
        format!("{}/stats/*?{FINAL_REPORT_PARAMETER}", self.prefix)
    }

    /// Liveliness token of a node (`launcher` for the launcher).
    pub fn node_token(&self, node: &str) -> String {
        format!("{}/node/{node}", self.prefix)
    }

    pub fn all_node_tokens(&self) -> String {
        format!("{}/node/*", self.prefix)
    }

    /// The node name of a liveliness token key of this trial.
    pub fn token_node<'a>(&self, key: &'a str) -> Option<&'a str> {
        key.strip_prefix(self.prefix.as_str())?.strip_prefix("/node/")
    }
}

/// The default trial id of a configuration: `<world file stem>-<strategy>-seed<seed>`.
pub fn default_trial_id(config: &TrialConfig) -> String {
    let stem =
        Path::new(&config.world).file_stem().map_or("world".into(), |s| s.to_string_lossy().into_owned());
    key_segment_from(&format!("{stem}-{}-seed{}", config.strategy, config.seed))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_ids_by_name_in_keys_json_and_timings() {
        for node in NodeId::ALL {
            assert_eq!(NodeId::from_name(node.as_str()), Some(node));
            assert_eq!(serde_json::to_value(node).unwrap(), node.as_str());
        }
        assert_eq!(NodeId::ALL.map(NodeId::as_str), ["sensor", "drive", "slam", "explorer"]);
        assert_eq!(NodeId::from_name("launcher"), None);
        // summary.json's timing keys, as before the enum.
        assert_eq!(NodeId::ALL.map(NodeId::timing_label), ["sensor", "drive", "localization", "explorer"]);
    }

    #[test]
    fn keys_live_under_one_prefix_per_trial() {
        let k = TrialKeys::new("cave-1", "r1").unwrap();
        assert_eq!(k.channel(Channel::MapUpdate), "explore/cave-1/r1/map/update");
        assert_eq!(k.token_node("explore/cave-1/r1/node/slam"), Some("slam"));
        assert_eq!(k.token_node("explore/cave-2/r1/node/slam"), None);
        assert!(TrialKeys::new("a/b", "r").is_err());
        assert!(TrialKeys::new("*", "r").is_err());
        let e = TrialKeys::new("t", "").unwrap_err();
        assert_eq!(e, InvalidKeySegment { what: "robot".into(), segment: String::new() });
        assert_eq!(
            e.to_string(),
            "robot \"\" must be non-empty and use only letters, digits, '-', '_' and '.'"
        );
    }
}
