//! Decisions as data: every plan of the explorer is recorded as a `Decision` with what the
//! strategy weighed, and `explore explain` prints them.

use crate::common::{explore, scratch_dir};
use crate::recording::short_cave;
use explore::message::{DECISION_CANDIDATES_MAX, Decision, GoalReason};
use explore::recording::{read_decisions, run_recorded_trial};
use explore::runtime::TrialResult;
use explore::strategy::StrategyKind;
use std::path::PathBuf;

fn recorded(strategy: StrategyKind) -> (PathBuf, TrialResult, Vec<Decision>) {
    let (mut config, setup) = short_cave();
    config.strategy = strategy;
    config.explorer.strategy.kind = strategy;
    let dir = scratch_dir("decisions", strategy.as_str());
    let path = dir.join("trial.mcap");
    let (result, written) = run_recorded_trial(&config, &setup, &path, "decide", |_| {}).expect("created");
    written.expect("recorded");
    let log = read_decisions(&path).expect("decisions read back");
    assert_eq!(log.strategy, strategy);
    (dir, result, log.decisions)
}

/// Every goal of the trial is the chosen candidate of the decision of its tick, and the
/// candidates are ordered and bounded.
fn check_against_goals(result: &TrialResult, decisions: &[Decision]) {
    assert!(decisions.windows(2).all(|w| w[0].tick < w[1].tick), "one decision per tick at most");
    assert_eq!(decisions.iter().filter(|d| d.chosen.is_some()).count(), result.goals.len());
    for goal in &result.goals {
        let d = decisions.iter().find(|d| d.tick == goal.tick).expect("a decision for every goal");
        let chosen = d.chosen.expect("a chosen goal");
        assert_eq!(chosen.cell, goal.goal_cell, "tick {}", goal.tick);
        assert_eq!(chosen.point_in_map, goal.goal_in_map, "tick {}", goal.tick);
        assert_eq!(d.choice, Some(goal.reason), "tick {}", goal.tick);
        assert!(d.candidates.len() <= DECISION_CANDIDATES_MAX);
        assert!(d.candidates.len() as u32 <= d.frontier_cells);
        assert!(
            d.candidates.iter().any(|c| c.cell == chosen.cell),
            "tick {}: the goal is a candidate",
            goal.tick
        );
    }
    check_frontier_runs(decisions);
}

/// The frontier a decision carries is its `frontier_cells` cells, as disjoint row runs in
/// ascending order, and every candidate lies on it; the unobservable discs only grow.
fn check_frontier_runs(decisions: &[Decision]) {
    let mut centres = 0;
    for d in decisions {
        let cells: u64 = d.frontier.iter().map(|r| u64::from(r.cells)).sum();
        assert_eq!(cells, u64::from(d.frontier_cells), "tick {}", d.tick);
        let keys: Vec<(i32, i32, i32)> =
            d.frontier.iter().map(|r| (r.first.y, r.first.x, r.first.x + r.cells as i32)).collect();
        assert!(
            keys.windows(2).all(|w| (w[0].0, w[0].2) < (w[1].0, w[1].1) || w[0].0 < w[1].0),
            "tick {}: runs ascend and do not touch within a row",
            d.tick
        );
        assert!(keys.iter().all(|k| k.2 > k.1), "tick {}: no empty run", d.tick);
        let on_frontier = |c: &explore::grid::CellIndex| {
            d.frontier
                .iter()
                .any(|r| r.first.y == c.y && (r.first.x..r.first.x + r.cells as i32).contains(&c.x))
        };
        // (dt's candidates are poses near the frontier, not its cells.)
        let on = d.dt.is_some() || d.candidates.iter().all(|c| on_frontier(&c.cell));
        assert!(on, "tick {}: candidates on the frontier", d.tick);
        assert!(d.unobservable_centres.len() >= centres, "tick {}", d.tick);
        assert!(d.unobservable_radius_m > 0.0);
        centres = d.unobservable_centres.len();
    }
}

#[test]
fn closest_decisions_list_the_nearest_frontier_cells_with_the_goal_first() {
    let (dir, result, decisions) = recorded(StrategyKind::ClosestRr);
    check_against_goals(&result, &decisions);
    assert!(decisions.iter().any(|d| d.trigger == GoalReason::Recheck), "closest-rr re-checks");
    for d in decisions.iter().filter(|d| d.chosen.is_some()) {
        let costs: Vec<f64> = d.candidates.iter().map(|c| c.path_cost_m).collect();
        assert!(costs.windows(2).all(|w| w[0] <= w[1]), "tick {}: {costs:?}", d.tick);
        assert_eq!(d.chosen.map(|c| c.cell), d.candidates.first().map(|c| c.cell), "tick {}", d.tick);
        assert!(d.candidates.iter().all(|c| c.gain_nats.is_none() && c.in_robot_segment.is_none()));
        assert!(d.dt.is_none());
    }
    let (ok, stdout, stderr) = explore(&["explain", dir.to_str().expect("utf-8")]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains(&format!("{} decisions", decisions.len())), "{stdout}");
    assert_eq!(stdout.lines().count(), decisions.len() + 2, "a title, a header, a row per decision");
    assert!(stdout.contains("recheck"), "{stdout}");
    let (ok, json, _) = explore(&["explain", dir.join("trial.mcap").to_str().expect("utf-8"), "--json"]);
    assert!(ok);
    let first: serde_json::Value = serde_json::from_str(json.lines().next().expect("a line")).expect("JSON");
    assert_eq!(first["trigger"], "NewGoal");
    assert!(first["candidates"].as_array().is_some_and(|c| !c.is_empty()), "{first}");
}

#[test]
fn decision_theoretic_decisions_carry_gain_utility_and_lambda() {
    let (_, result, decisions) = recorded(StrategyKind::DecisionTheoretic);
    check_against_goals(&result, &decisions);
    let mut with_gain = 0;
    for d in decisions.iter().filter(|d| d.chosen.is_some()) {
        let terms = d.dt.expect("dt terms");
        assert!(terms.scored <= terms.candidates && terms.candidates <= terms.attempts, "{terms:?}");
        if terms.fell_back_to_closest {
            continue;
        }
        with_gain += 1;
        let utilities: Vec<f64> = d.candidates.iter().map(|c| c.utility.expect("a utility")).collect();
        assert!(utilities.windows(2).all(|w| w[0] >= w[1]), "tick {}: {utilities:?}", d.tick);
        let chosen = d.chosen.expect("chosen");
        let (gain, utility) = (chosen.gain_nats.expect("gain"), chosen.utility.expect("utility"));
        let expected = gain * (-terms.lambda_per_m * chosen.path_cost_m).exp();
        assert!(
            (utility - expected).abs() <= 1e-9 * expected.abs(),
            "u = I·exp(−λL): {utility} vs {expected}"
        );
        assert!(gain > 0.0 && utility == utilities[0], "tick {}: the goal has the best utility", d.tick);
    }
    assert!(with_gain > 0, "some decisions by utility");
}

#[test]
fn segmented_decisions_say_which_candidates_share_the_robot_s_segment() {
    let (dir, result, decisions) = recorded(StrategyKind::ClosestRrSeg);
    check_against_goals(&result, &decisions);
    let geometry = *result.final_map.geometry();
    let mut segmented = 0;
    for d in decisions.iter().filter(|d| d.chosen.is_some()) {
        // The segmentation it chose on: it fills its box inside the map, the robot's cell has
        // the robot's label, and the candidates marked in its segment have that label.
        if let Some(s) = &d.segments {
            segmented += 1;
            let labels = s.labels(geometry.len() as u64).expect("labels fill their box");
            let label_at = |c: explore::grid::CellIndex| {
                let (x, y) = (c.x - s.corner.x, c.y - s.corner.y);
                let inside = x >= 0 && y >= 0 && (x as u32) < s.width_cells && (y as u32) < s.height_cells;
                if inside { labels[y as usize * s.width_cells as usize + x as usize] } else { 0 }
            };
            assert!(s.corner.x >= 0 && s.corner.x as u32 + s.width_cells <= geometry.width);
            assert!(s.corner.y >= 0 && s.corner.y as u32 + s.height_cells <= geometry.height);
            assert!(labels.iter().all(|&l| l <= s.segment_count), "tick {}", d.tick);
            let robot = geometry.cell_of(d.robot_in_map.position());
            assert_eq!(label_at(robot), s.robot_label, "tick {}: the robot's segment", d.tick);
            for c in &d.candidates {
                if s.robot_label != 0 {
                    assert_eq!(
                        c.in_robot_segment,
                        Some(label_at(c.cell) == s.robot_label),
                        "tick {}",
                        d.tick
                    );
                }
            }
        }
    }
    assert!(segmented > 0, "closest-rr-seg's decisions carry their segmentation");
    // The recording draws them at most every map period, and the frontier at every decision.
    let bytes = std::fs::read(dir.join("trial.mcap")).expect("recording");
    let mut per_topic = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("MCAP") {
        let m = m.expect("message");
        if m.channel.topic.ends_with("/segments") {
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
            let columns = v["column_count"].as_u64().expect("columns");
            let data = v["data"].as_str().expect("base64").len() as u64;
            assert!(columns > 0 && data > 0 && v["fields"][3]["type"] == 1, "{}", m.channel.topic);
        }
        *per_topic.entry(m.channel.topic.clone()).or_insert(0u64) += 1;
    }
    let view = "/explore/decide/robot1";
    let drawn = per_topic.get(&format!("{view}/segments")).copied().unwrap_or(0);
    assert!(drawn >= 1 && drawn <= result.summary.ticks / 50 + 1, "{drawn} segment grids");
    assert_eq!(per_topic.get(&format!("{view}/frontiers")), Some(&(decisions.len() as u64)));
    for d in decisions.iter().filter(|d| d.chosen.is_some()) {
        let marks: Vec<Option<bool>> = d.candidates.iter().map(|c| c.in_robot_segment).collect();
        let known = marks.iter().all(Option::is_some);
        assert!(known || marks.iter().all(Option::is_none), "tick {}: {marks:?}", d.tick);
        // The robot's segment first.
        assert!(marks.windows(2).all(|w| w[0] >= w[1]), "tick {}: {marks:?}", d.tick);
        if d.choice == Some(GoalReason::SegmentPreference) {
            let chosen = d.chosen.expect("chosen");
            assert_eq!(chosen.in_robot_segment, Some(true));
            let closer_outside = d
                .candidates
                .iter()
                .any(|c| c.in_robot_segment == Some(false) && c.path_cost_m <= chosen.path_cost_m);
            assert!(closer_outside, "tick {}: preferred over a closer frontier outside", d.tick);
        }
    }
}
