//! A recorded trial's goal decisions ([`Decision`]), read back and tabulated: `explore explain`.

use super::mcap_recorder::{RAW_MESSAGE_ENCODING, RECORDED_RUN_ID};
use super::replay::{ReplayError, read_trial};
use crate::codec;
use crate::message::Decision;
use crate::strategy::StrategyKind;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The recording `path` names: the file itself, or in a directory its `trial.mcap` (an
/// experiment's trial directory) or its only `.mcap` file.
pub fn find_recording(path: &Path) -> Result<PathBuf, ReplayError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let trial = path.join("trial.mcap");
    if trial.is_file() {
        return Ok(trial);
    }
    let io = |source| ReplayError::Io { path: path.to_path_buf(), source };
    let mut found: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap") && p.is_file())
        .collect();
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(ReplayError::NoRecordingIn { path: path.to_path_buf(), found: n }),
    }
}

/// A recorded trial's decisions.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionLog {
    pub trial: String,
    pub robot: String,
    pub strategy: StrategyKind,
    pub dt_s: f64,
    /// In tick order.
    pub decisions: Vec<Decision>,
}

/// Every decision of the recording at `path`.
pub fn read_decisions(path: &Path) -> Result<DecisionLog, ReplayError> {
    let bytes = std::fs::read(path).map_err(|source| ReplayError::Io { path: path.to_path_buf(), source })?;
    let trial = read_trial(path, &bytes)?;
    let not_mcap = |source| ReplayError::NotMcap { path: path.to_path_buf(), source };
    let mut decisions = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(not_mcap)? {
        let m = message.map_err(not_mcap)?;
        if m.channel.message_encoding != RAW_MESSAGE_ENCODING || !m.channel.topic.ends_with("/decision") {
            continue;
        }
        let (_, d) = codec::decode::<Decision>(&m.data, Some(RECORDED_RUN_ID), codec::Verify::Unchecked)
            .map_err(|source| ReplayError::BadMessage {
                path: path.to_path_buf(),
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                source,
            })?;
        decisions.push(d);
    }
    Ok(DecisionLog {
        trial: trial.keys.trial.clone(),
        robot: trial.keys.robot.clone(),
        strategy: trial.config.strategy,
        dt_s: trial.config.dt_s,
        decisions,
    })
}

fn or_dash(v: Option<String>) -> String {
    v.unwrap_or_else(|| "-".into())
}

/// The decisions as a text table, one row per decision: when (tick and sim time at `dt_s`), why
/// a goal was needed and why this one, the frontier's size, the goal and its path cost, the
/// runner-up's cost, and for `dt` the goal's gain and utility and how many candidates were
/// scored.
pub fn decision_table(decisions: &[Decision], dt_s: f64) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>7} {:>8} {:<9} {:<18} {:>8} {:>6} {:>17} {:>8} {:>9} {:>8} {:>9} {:>7} {:>7}",
        "tick",
        "time_s",
        "trigger",
        "choice",
        "frontier",
        "unobs",
        "goal_in_map",
        "cost_m",
        "next_m",
        "gain",
        "utility",
        "scored",
        "in_seg"
    );
    for d in decisions {
        let chosen = d.chosen.as_ref();
        let next = d.candidates.iter().find(|c| Some(c.cell) != chosen.map(|g| g.cell));
        let _ = writeln!(
            out,
            "{:>7} {:>8.1} {:<9} {:<18} {:>8} {:>6} {:>17} {:>8} {:>9} {:>8} {:>9} {:>7} {:>7}",
            d.tick,
            d.tick as f64 * dt_s,
            d.trigger.as_str(),
            d.choice.map_or("no_frontier", |c| c.as_str()),
            d.frontier_cells,
            d.unobservable_cells,
            or_dash(chosen.map(|g| format!("({:.2}, {:.2})", g.point_in_map.x_m, g.point_in_map.y_m))),
            or_dash(chosen.map(|g| format!("{:.2}", g.path_cost_m))),
            or_dash(next.map(|c| format!("{:.2}", c.path_cost_m))),
            or_dash(chosen.and_then(|g| g.gain_nats).map(|v| format!("{v:.1}"))),
            or_dash(chosen.and_then(|g| g.utility).map(|v| format!("{v:.3}"))),
            or_dash(d.dt.map(|t| format!("{}/{}", t.scored, t.candidates))),
            or_dash(
                chosen.and_then(|g| g.in_robot_segment).map(|v| if v { "yes" } else { "no" }.to_string())
            ),
        );
    }
    out
}
