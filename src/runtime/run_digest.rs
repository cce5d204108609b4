//! [`RunDigest`]: one hash over everything a trial's SLAM, explorer and drive computed.
//!
//! `trajectory_sha256` covers the true pose alone; a replay does not recompute it, and two runs
//! can share a trajectory while their estimates or plans differ. The run digest covers, tick by
//! tick, the localization's pose estimate and map update, the explorer's status, goal and path,
//! and the drive's velocity command: each message's body in the wire codec's bincode layout
//! (`PROTOCOL.md`), so every runtime and a replay of a recording hash the same bytes.

use crate::codec::bincode_config;
use crate::message::{ExplorerStatus, Goal, MapUpdate, Path, PoseEstimate, Tick, VelocityCommand};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

/// Domain tag of the digest: a change to what it covers changes the tag.
const DIGEST_TAG: &[u8] = b"explore.run_digest.v1";

/// Feeds on a trial's messages in tick order and gives their digest.
///
/// The chain's messages (estimate, map update, explorer) come with their tick in order; the
/// drive's commands may come apart from them (in the Zenoh deployment they are a separate
/// subscription) and are hashed as a stream of their own, in tick order, whatever order they
/// arrive in. The first command of a tick counts; later copies are ignored.
#[derive(Clone)]
pub struct RunDigest {
    chain: Sha256,
    chain_ticks: u64,
    commands: Sha256,
    next_command_tick: Tick,
    early_commands: BTreeMap<Tick, VelocityCommand>,
    command_count: u64,
}

impl Default for RunDigest {
    fn default() -> Self {
        Self {
            chain: Sha256::new(),
            chain_ticks: 0,
            commands: Sha256::new(),
            next_command_tick: 0,
            early_commands: BTreeMap::new(),
            command_count: 0,
        }
    }
}

fn hash_body(hasher: &mut Sha256, message: &impl Serialize) {
    // Writing into a hasher cannot fail, and every message serialises (the codec encodes the
    // same values); an error would be a bug the digest's tests catch.
    let written = bincode::serde::encode_into_std_write(message, hasher, bincode_config());
    debug_assert!(written.is_ok(), "bincode into a hasher failed: {written:?}");
}

impl RunDigest {
    /// The chain's messages of one tick: the localization's outputs and the explorer's.
    pub fn add_tick(
        &mut self,
        estimate: &PoseEstimate,
        map_update: &MapUpdate,
        status: &ExplorerStatus,
        goal: Option<&Goal>,
        path: Option<&Path>,
    ) {
        let h = &mut self.chain;
        hash_body(h, &estimate.tick);
        hash_body(h, estimate);
        hash_body(h, map_update);
        // The layout of `codec::ExplorerTick { status, goal, path }`.
        hash_body(h, status);
        hash_body(h, &goal);
        hash_body(h, &path);
        self.chain_ticks += 1;
    }

    /// The drive's command of tick `command.tick`.
    pub fn add_command(&mut self, command: &VelocityCommand) {
        if command.tick < self.next_command_tick {
            return;
        }
        self.early_commands.entry(command.tick).or_insert(*command);
        while let Some(c) = self.early_commands.remove(&self.next_command_tick) {
            hash_body(&mut self.commands, &c);
            self.command_count += 1;
            self.next_command_tick += 1;
        }
    }

    /// Ticks of the chain hashed so far.
    pub fn ticks(&self) -> u64 {
        self.chain_ticks
    }

    /// The digest as lowercase hex: the tag, the counts, and the two streams' hashes. Commands
    /// that came ahead of a gap (a lost command) are left out, so a gap shows as a difference.
    pub fn hex(&self) -> String {
        let mut h = Sha256::new();
        h.update(DIGEST_TAG);
        h.update(self.chain_ticks.to_le_bytes());
        h.update(self.chain.clone().finalize());
        h.update(self.command_count.to_le_bytes());
        h.update(self.commands.clone().finalize());
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;
    use crate::message::ExplorerState;

    fn estimate(tick: Tick, x_m: f64) -> PoseEstimate {
        PoseEstimate { tick, pose_in_map: Pose2::new(x_m, 0.0, 0.0), registration_failures: 0 }
    }

    fn status(tick: Tick) -> ExplorerStatus {
        ExplorerStatus { tick, state: ExplorerState::Exploring, goal_revision: 0, frontier_cells: 0 }
    }

    fn command(tick: Tick, linear_m_s: f64) -> VelocityCommand {
        VelocityCommand { tick, linear_m_s, angular_rad_s: 0.0 }
    }

    fn digest(xs: &[f64], commands: &[VelocityCommand]) -> String {
        let mut d = RunDigest::default();
        for (tick, x) in xs.iter().enumerate() {
            d.add_tick(&estimate(tick as Tick, *x), &MapUpdate::default(), &status(tick as Tick), None, None);
        }
        for c in commands {
            d.add_command(c);
        }
        d.hex()
    }

    #[test]
    fn the_digest_sees_every_estimate_and_command() {
        let base = digest(&[0.0, 0.1], &[command(0, 0.3)]);
        assert_eq!(base.len(), 64);
        assert_eq!(base, digest(&[0.0, 0.1], &[command(0, 0.3)]));
        assert_ne!(base, digest(&[0.0, 0.1 + 1e-12], &[command(0, 0.3)]));
        assert_ne!(base, digest(&[0.0, 0.1], &[command(0, 0.3 + 1e-12)]));
        assert_ne!(base, digest(&[0.0, 0.1], &[]));
        assert_ne!(base, digest(&[0.0], &[command(0, 0.3)]));
    }

    #[test]
    fn commands_count_in_tick_order_once_each_whatever_order_they_arrive_in() {
        let in_order = digest(&[0.0], &[command(0, 0.1), command(1, 0.2), command(2, 0.3)]);
        let shuffled = digest(
            &[0.0],
            &[command(2, 0.3), command(0, 0.1), command(0, 9.0), command(1, 0.2), command(1, 9.0)],
        );
        assert_eq!(in_order, shuffled);
        // A lost command leaves the ones after it out: the digest differs.
        assert_ne!(in_order, digest(&[0.0], &[command(0, 0.1), command(2, 0.3)]));
    }

    #[test]
    fn the_explorer_fields_hash_as_the_wire_codec_lays_out_an_explorer_tick() {
        let tick = crate::codec::ExplorerTick { status: status(3), goal: None, path: None };
        let wire = bincode::serde::encode_to_vec(&tick, bincode_config()).unwrap();
        let mut fields = Vec::new();
        for part in [
            bincode::serde::encode_to_vec(tick.status, bincode_config()).unwrap(),
            bincode::serde::encode_to_vec(tick.goal, bincode_config()).unwrap(),
            bincode::serde::encode_to_vec(&tick.path, bincode_config()).unwrap(),
        ] {
            fields.extend(part);
        }
        assert_eq!(wire, fields);
    }
}
