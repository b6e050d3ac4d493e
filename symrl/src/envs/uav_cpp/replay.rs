//! Replays traces recorded from uavSim and checks every recorded field.
//!
//! Two line formats (JSON lines, one episode per line) are understood:
//! - *step traces* (`traces/*.jsonl`, `edge_cases.jsonl`): `init`, then `steps` with the
//!   mask before and the state after every action, and a `final` block;
//! - *heuristic runs* (`heuristic/*.jsonl`): `init`, the `actions` of uavSim's greedy
//!   heuristic and a `final` block. Our [`GreedyHeuristic`] must choose every action.
//!
//! Each episode replays from its recorded init with the reference configuration
//! ([`CppConfig::default`]) in a frame of the recorded `gym_size`, and stops at its first
//! mismatch.

use super::action::CppAction;
use super::bitgrid::BitGrid;
use super::config::CppConfig;
use super::env::MapSet;
use super::heuristic::GreedyHeuristic;
use super::map::{MapError, MapLayers, MapRules, MAX_MAP_SIDE};
use super::state::{CppState, Scenario};
use crate::envs::replay::{Mismatch, Report};
use crate::grid::Pos;
use crate::DiscreteAction;
use serde_json::{json, Map, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a trace file cannot be replayed at all.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The trace file cannot be read.
    #[error("{}: cannot read the trace: {err}", .0.display(), err = .1)]
    Io(PathBuf, #[source] std::io::Error),
    /// The file holds no episode.
    #[error("{}: no episodes (a trace holds one JSON object per line)", .0.display())]
    NoEpisodes(PathBuf),
    /// A line is not valid JSON, lacks a field, or holds a value out of range.
    #[error("{}:{line}: {message}", file.display())]
    Format {
        /// The trace file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong, naming the field.
        message: String,
    },
    /// The map an episode names cannot be loaded (or does not exist).
    #[error("{}:{line}: the episode's map cannot be loaded: {error}", file.display())]
    Map {
        /// The trace file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// The map's error.
        #[source]
        error: MapError,
    },
}

/// Where the maps of a trace are looked up by default: `maps/` in the trace's folder if it
/// exists, else `maps/` beside the trace's folder (`traces/x.jsonl` -> `maps/`).
pub fn default_maps_dir(trace: &Path) -> PathBuf {
    let folder = trace.parent().unwrap_or(Path::new("."));
    let own = folder.join("maps");
    if own.is_dir() {
        return own;
    }
    folder.parent().unwrap_or(Path::new(".")).join("maps")
}

/// Replays every episode of a trace file, with maps looked up by name in `maps_dir`
/// (`name.png` or `name.txt`).
///
/// # Errors
/// When the file cannot be read or holds no episode, a line is malformed (a field missing
/// or out of range), or an episode names a map that cannot be loaded.
pub fn replay_file(trace: &Path, maps_dir: &Path) -> Result<Report, ReplayError> {
    let text = std::fs::read_to_string(trace).map_err(|e| ReplayError::Io(trace.to_owned(), e))?;
    replay_text(&text, trace, maps_dir)
}

/// Replays the episodes of a trace held in memory; `trace` names it in errors (see
/// [`replay_file`]).
///
/// # Errors
/// As [`replay_file`].
pub fn replay_text(text: &str, trace: &Path, maps_dir: &Path) -> Result<Report, ReplayError> {
    let mut maps = MapCache::new(maps_dir);
    let mut summary = Report::default();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let line_no = i + 1;
        let format_error = |message: String| ReplayError::Format {
            file: trace.to_owned(),
            line: line_no,
            message,
        };
        let value = crate::io::json::parse(line).map_err(|e| format_error(e.to_string()))?;
        let episode = Episode::parse(&value).map_err(format_error)?;
        let map = maps.get(&episode.map).map_err(|error| ReplayError::Map {
            file: trace.to_owned(),
            line: line_no,
            error,
        })?;
        let result = episode.replay(map).map_err(format_error)?;
        summary.episodes += 1;
        summary.steps += result.steps;
        if let Some(mut m) = result.mismatch {
            m.line = line_no;
            m.episode = Some(episode.map.clone());
            summary.mismatches.push(m);
        }
    }
    if summary.episodes == 0 {
        return Err(ReplayError::NoEpisodes(trace.to_owned()));
    }
    Ok(summary)
}

/// Maps loaded by name, once each.
struct MapCache {
    dir: PathBuf,
    maps: HashMap<String, MapLayers>,
}

impl MapCache {
    fn new(dir: &Path) -> Self {
        MapCache {
            dir: dir.to_owned(),
            maps: HashMap::new(),
        }
    }

    fn get(&mut self, name: &str) -> Result<&MapLayers, MapError> {
        if !self.maps.contains_key(name) {
            let map = MapLayers::find(&self.dir, name, &MapRules::default())?;
            self.maps.insert(name.to_owned(), map);
        }
        Ok(&self.maps[name])
    }
}

/// One parsed trace line.
struct Episode<'a> {
    value: &'a Value,
    map: String,
    shape: (usize, usize),
    side: usize,
    position: Pos,
    budget: u32,
    target_rows: Vec<&'a str>,
}

/// What replaying one episode gave.
struct EpisodeResult {
    steps: usize,
    mismatch: Option<Mismatch>,
}

/// The value at `path` (keys joined by dots, as `init.position`) below `v`.
fn field<'a>(v: &'a Value, path: &str) -> Result<&'a Value, String> {
    path.split('.')
        .try_fold(v, |v, key| v.get(key))
        .ok_or_else(|| format!("missing field {path:?}"))
}

fn uint(v: &Value, path: &str) -> Result<u64, String> {
    let value = field(v, path)?;
    value
        .as_u64()
        .or_else(|| {
            // Integers written as floats (`70.0`), as Python's JSON writer may.
            let x = value.as_f64()?;
            (x.fract() == 0.0 && (0.0..u64::MAX as f64).contains(&x)).then_some(x as u64)
        })
        .ok_or_else(|| format!("field {path:?} is not a non-negative integer"))
}

fn pos(v: &Value, path: &str) -> Result<Pos, String> {
    let bad = || format!("field {path:?} is not [x, y] with integer coordinates");
    let xy = field(v, path)?
        .as_array()
        .filter(|a| a.len() == 2)
        .ok_or_else(bad)?;
    let c = |i: usize| {
        xy[i]
            .as_i64()
            .and_then(|c| i32::try_from(c).ok())
            .ok_or_else(bad)
    };
    Ok(Pos::new(c(0)?, c(1)?))
}

impl<'a> Episode<'a> {
    fn parse(value: &'a Value) -> Result<Self, String> {
        let map = field(value, "map")?
            .as_str()
            .ok_or("field \"map\" is not a string")?
            .to_owned();
        let side = field(value, "gym_size")?
            .as_array()
            .filter(|a| a.len() == 2 && a[0] == a[1])
            .and_then(|a| a[0].as_u64())
            .filter(|n| (1..=MAX_MAP_SIDE as u64).contains(n))
            .ok_or_else(|| {
                format!("field \"gym_size\" is not [n, n] with n in 1..={MAX_MAP_SIDE}")
            })? as usize;
        let target_rows = field(value, "init.target")?
            .as_array()
            .ok_or("field \"init.target\" is not a list of rows")?
            .iter()
            .map(|r| {
                r.as_str()
                    .ok_or("field \"init.target\" is not a list of row strings")
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Episode {
            value,
            map,
            shape: (
                uint(value, "width")? as usize,
                uint(value, "height")? as usize,
            ),
            side,
            position: pos(value, "init.position")?,
            budget: uint(value, "init.budget")?
                .try_into()
                .map_err(|_| "field \"init.budget\" is out of range".to_owned())?,
            target_rows,
        })
    }

    fn replay(&self, map: &MapLayers) -> Result<EpisodeResult, String> {
        let mut check = Checker::default();
        let (w, h) = self.shape;
        check.eq(None, "width", json!(w), json!(map.shape().cols));
        check.eq(None, "height", json!(h), json!(map.shape().rows));
        if map.shape().rows > self.side || map.shape().cols > self.side {
            return Err(format!(
                "map {} does not fit the gym of side {}",
                self.map, self.side
            ));
        }
        if let Some(m) = check.first {
            return Ok(EpisodeResult {
                steps: 0,
                mismatch: Some(m),
            });
        }
        let config = Arc::new(CppConfig::default());
        let Pos { x, y } = self.position;
        if !map.shape().contains(self.position) {
            return Err(format!(
                "field \"init.position\" [{x}, {y}] lies outside the {}x{} map {}",
                map.shape().cols,
                map.shape().rows,
                self.map
            ));
        }
        if self.budget > config.max_budget() {
            return Err(format!(
                "field \"init.budget\" {} exceeds the battery capacity {}",
                self.budget,
                config.max_budget()
            ));
        }
        let set = MapSet::with_side(std::slice::from_ref(map), self.side, &config)
            .map_err(|e| format!("field \"gym_size\": {e}"))?;
        let scene = set.scenes()[0].clone();
        if !scene.start_cells().contains(&self.position) {
            return Err(format!(
                "field \"init.position\" [{x}, {y}] is not a start cell (landing, no obstacle) \
                 of map {}",
                self.map
            ));
        }
        let target = target_from_rows(&self.target_rows, scene.frame())?;
        let scenario = Scenario {
            scene: scene.clone(),
            position: self.position,
            budget: self.budget,
            target,
        };
        let mut state = CppState::new(config, &scenario);
        check.eq(
            None,
            "init_remaining",
            field(self.value, "init_remaining")?.clone(),
            json!(state.remaining_count()),
        );
        let mut heuristic = GreedyHeuristic::new(scene);
        let steps = if let Some(steps) = self.value.get("steps") {
            let steps = steps.as_array().ok_or("field \"steps\" is not a list")?;
            let by_heuristic =
                self.value.get("policy").and_then(Value::as_str) == Some("greedy_heuristic");
            check.eq(
                None,
                "num_steps",
                field(self.value, "num_steps")?.clone(),
                json!(steps.len()),
            );
            replay_steps(
                &mut state,
                steps,
                by_heuristic.then_some(&mut heuristic),
                &mut check,
            )?
        } else {
            let actions = field(self.value, "actions")?
                .as_array()
                .ok_or("field \"actions\" is not a list")?;
            let n = replay_heuristic(&mut state, actions, &mut heuristic, &mut check)?;
            check.eq(
                None,
                "total_steps",
                field(self.value, "total_steps")?.clone(),
                json!(state.steps()),
            );
            check.eq(
                None,
                "task_solved",
                field(self.value, "task_solved")?.clone(),
                json!(state.task_solved()),
            );
            n
        };
        if let Some(capped) = self.value.get("capped") {
            let done = state.terminated() || state.truncated();
            check.eq(None, "capped", capped.clone(), json!(!done));
        }
        check_final(&state, field(self.value, "final")?, &mut check)?;
        Ok(EpisodeResult {
            steps,
            mismatch: check.first,
        })
    }
}

/// Rows of `'0'`/`'1'` (row y, column x) placed in the frame.
fn target_from_rows(rows: &[&str], frame: crate::grid::GridShape) -> Result<BitGrid, String> {
    let mut target = BitGrid::new(frame);
    for (y, row) in rows.iter().enumerate() {
        for (x, ch) in row.chars().enumerate() {
            let p = Pos::new(x as i32, y as i32);
            match ch {
                '0' => {}
                '1' if frame.contains(p) => target.set(p, true),
                _ => {
                    return Err(format!(
                        "field \"init.target\" has {ch:?} at (x, y) = ({x}, {y}), outside the \
                         {frame} frame or not '0'/'1'"
                    ))
                }
            }
        }
    }
    Ok(target)
}

/// Collects the first mismatch.
#[derive(Default)]
struct Checker {
    first: Option<Mismatch>,
}

impl Checker {
    fn eq(&mut self, step: Option<usize>, field: &str, expected: Value, got: Value) {
        if self.first.is_none() && !same(&expected, &got) {
            self.first = Some(Mismatch {
                line: 0,
                episode: None,
                step,
                field: field.to_owned(),
                expected: expected.to_string(),
                found: got.to_string(),
            });
        }
    }

    fn failed(&self) -> bool {
        self.first.is_some()
    }
}

/// JSON equality with numbers compared by value (`70` equals `70.0`; floats exactly).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x.as_f64() == y.as_f64(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => a == b,
    }
}

fn xy(p: Pos) -> Value {
    json!([p.x, p.y])
}

fn mask_json(bits: u8) -> Value {
    json!((0..CppAction::count())
        .map(|i| (bits >> i) & 1)
        .collect::<Vec<_>>())
}

/// Our record of one step, keyed like the trace's.
fn step_record(state: &mut CppState, action: CppAction) -> Map<String, Value> {
    let mask = state.mask_bits();
    let post_terminal = state.crashed();
    let before = state.remaining().clone();
    let out = state.step(action);
    let mut covered = before;
    covered.and_not_assign(state.remaining());
    let new_covered: Vec<Value> = covered.ones_x_major().map(xy).collect();
    let mut record = Map::new();
    record.insert("mask".into(), mask_json(mask));
    record.insert("action".into(), json!(action.index()));
    record.insert("reward".into(), json!(out.reward));
    record.insert("pos".into(), xy(state.position()));
    record.insert("budget".into(), json!(state.budget()));
    record.insert("landed".into(), json!(state.landed()));
    record.insert("remaining".into(), json!(state.remaining_count()));
    record.insert("new_covered".into(), Value::Array(new_covered));
    record.insert("terminated".into(), json!(out.terminated));
    record.insert("truncated".into(), json!(out.truncated));
    record.insert("crashed".into(), json!(state.crashed()));
    record.insert("task_solved".into(), json!(state.task_solved()));
    record.insert("post_terminal".into(), json!(post_terminal));
    record
}

fn action_of(v: &Value, what: &str) -> Result<CppAction, String> {
    v.as_u64()
        .and_then(|i| CppAction::from_index(i as usize))
        .ok_or_else(|| format!("{what} is not an action index 0..6"))
}

/// The fields every recorded step holds (`post_terminal` is optional).
const STEP_FIELDS: [&str; 12] = [
    "mask",
    "action",
    "reward",
    "pos",
    "budget",
    "landed",
    "remaining",
    "new_covered",
    "terminated",
    "truncated",
    "crashed",
    "task_solved",
];

fn replay_steps(
    state: &mut CppState,
    steps: &[Value],
    mut heuristic: Option<&mut GreedyHeuristic>,
    check: &mut Checker,
) -> Result<usize, String> {
    for (i, recorded) in steps.iter().enumerate() {
        let recorded = recorded
            .as_object()
            .ok_or_else(|| format!("steps[{i}] is not an object"))?;
        if let Some(missing) = STEP_FIELDS.iter().find(|k| !recorded.contains_key(**k)) {
            return Err(format!(
                "steps[{i}] lacks field {missing:?} (a step records {})",
                STEP_FIELDS.join(", ")
            ));
        }
        let action = action_of(&recorded["action"], &format!("steps[{i}].action"))?;
        if let Some(h) = heuristic.as_deref_mut() {
            let chosen = h.action(state);
            check.eq(
                Some(i),
                "action (heuristic)",
                json!(action.index()),
                json!(chosen.index()),
            );
        }
        let ours = step_record(state, action);
        for (key, expected) in recorded {
            let got = ours
                .get(key)
                .cloned()
                .unwrap_or(Value::String("<not produced>".into()));
            check.eq(Some(i), key, expected.clone(), got);
        }
        if !recorded.contains_key("post_terminal") {
            check.eq(
                Some(i),
                "post_terminal",
                json!(false),
                ours["post_terminal"].clone(),
            );
        }
        if check.failed() {
            return Ok(i + 1);
        }
    }
    Ok(steps.len())
}

fn replay_heuristic(
    state: &mut CppState,
    actions: &[Value],
    heuristic: &mut GreedyHeuristic,
    check: &mut Checker,
) -> Result<usize, String> {
    for (i, recorded) in actions.iter().enumerate() {
        let recorded = action_of(recorded, &format!("actions[{i}]"))?;
        if state.terminated() || state.truncated() {
            check.eq(Some(i), "episode over", json!(false), json!(true));
            return Ok(i);
        }
        let chosen = heuristic.action(state);
        check.eq(
            Some(i),
            "action",
            json!(recorded.index()),
            json!(chosen.index()),
        );
        if check.failed() {
            return Ok(i);
        }
        state.step(chosen);
    }
    let done = state.terminated() || state.truncated();
    check.eq(
        Some(actions.len()),
        "episode over",
        json!(true),
        json!(done),
    );
    Ok(actions.len())
}

fn check_final(state: &CppState, recorded: &Value, check: &mut Checker) -> Result<(), String> {
    let recorded = recorded
        .as_object()
        .ok_or("field \"final\" is not an object")?;
    let mut ours = Map::new();
    ours.insert("total_steps".into(), json!(state.steps()));
    ours.insert("episodic_reward".into(), json!(state.episodic_reward()));
    ours.insert("position".into(), xy(state.position()));
    ours.insert("budget".into(), json!(state.budget()));
    ours.insert("landed".into(), json!(state.landed()));
    ours.insert("remaining".into(), json!(state.remaining_count()));
    ours.insert("terminated".into(), json!(state.terminated()));
    ours.insert("truncated".into(), json!(state.truncated()));
    ours.insert("crashed".into(), json!(state.crashed()));
    ours.insert("task_solved".into(), json!(state.task_solved()));
    ours.insert("collection_ratio".into(), json!(state.collection_ratio()));
    ours.insert("boundary_counter".into(), json!(state.boundary_counter()));
    ours.insert("charging_steps".into(), json!(state.charging_steps()));
    if state.task_solved() {
        ours.insert("completion_steps".into(), json!(state.steps()));
        ours.insert("completion_battery".into(), json!(state.budget()));
    }
    for (key, expected) in recorded {
        let got = ours
            .get(key)
            .cloned()
            .unwrap_or(Value::String("<not produced>".into()));
        check.eq(None, &format!("final.{key}"), expected.clone(), got);
    }
    for key in ours.keys().filter(|k| !recorded.contains_key(*k)) {
        check.eq(
            None,
            &format!("final.{key}"),
            Value::String("<not recorded>".into()),
            ours[key].clone(),
        );
    }
    Ok(())
}
