//! The environment against uavSim's recorded data: every trace and heuristic run replays
//! with zero mismatches, and the static layers of every map match.

mod uav_support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use symrl::envs::replay::Report;
use symrl::envs::uav_cpp::layers::{landing_distances, reference_view_masks, ViewWindow};
use symrl::envs::uav_cpp::replay::replay_file;
use symrl::envs::uav_cpp::{MapLayers, MapRules};
use symrl::grid::Pos;

fn jsonl_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_trace_and_heuristic_run_replays_exactly() {
    let reference = uav_support::reference();
    let mut files = jsonl_files(&reference.join("traces"));
    files.extend(jsonl_files(&reference.join("heuristic")));
    files.push(reference.join("edge_cases.jsonl"));
    let mut total = Report::default();
    for file in &files {
        let summary = replay_file(file, reference.maps()).unwrap_or_else(|e| panic!("{e}"));
        total.absorb(summary);
    }
    let shown: Vec<String> = total
        .mismatches
        .iter()
        .take(10)
        .map(|m| m.to_string())
        .collect();
    assert!(total.mismatches.is_empty(), "{total}\n{}", shown.join("\n"));
    // 10 maps x 6 traced episodes, 200 heuristic scenarios, 20 edge cases.
    assert_eq!(total.episodes, 280, "{total}");
    assert!(total.steps > 100_000, "{total}");
}

fn rows(layer: &symrl::envs::uav_cpp::BitGrid) -> Vec<String> {
    let shape = layer.shape();
    (0..shape.rows as i32)
        .map(|y| {
            (0..shape.cols as i32)
                .map(|x| if layer.get(Pos::new(x, y)) { '1' } else { '0' })
                .collect()
        })
        .collect()
}

fn as_rows(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_str().unwrap().to_owned())
        .collect()
}

fn as_grid(v: &Value) -> Vec<i64> {
    v.as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_i64().unwrap()))
        .collect()
}

#[test]
fn static_layers_view_masks_and_solvability_match() {
    let reference = uav_support::reference();
    let files = std::fs::read_dir(reference.join("static")).unwrap();
    let mut checked = 0;
    for file in files.map(|e| e.unwrap().path()) {
        let data: Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let name = data["map"].as_str().unwrap();
        // Loading validates: every reference map is solvable with budget 100.
        assert!(data["is_solvable"].as_bool().unwrap());
        let rules = MapRules {
            max_budget: data["is_solvable_max_budget"].as_u64().unwrap() as u32,
            camera_half_length: data["camera_half_length"].as_u64().unwrap() as u32,
        };
        let map = MapLayers::load(reference.maps().join(format!("{name}.png")), &rules)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            map.shape().cols as u64,
            data["width"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(
            map.shape().rows as u64,
            data["height"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(rows(map.nfz()), as_rows(&data["nfz"]), "{name}: nfz");
        assert_eq!(
            rows(map.obstacle()),
            as_rows(&data["obstacle"]),
            "{name}: obstacle"
        );
        assert_eq!(
            rows(map.landing()),
            as_rows(&data["landing"]),
            "{name}: landing"
        );
        assert_eq!(
            map.start_cells().count() as u64,
            data["start_candidates"].as_u64().unwrap(),
            "{name}"
        );

        let landing: Vec<i64> = landing_distances(map.landing(), map.nfz())
            .into_iter()
            .map(i64::from)
            .collect();
        assert_eq!(landing, as_grid(&data["landing_distance"]), "{name}: L map");

        let window = ViewWindow::new(rules.camera_half_length);
        let views = reference_view_masks(map.obstacle(), window);
        let masks: Vec<i64> = views.iter().map(|&m| m as i64).collect();
        assert_eq!(masks, as_grid(&data["view_masks"]), "{name}: view masks");
        for sample in data["visibility_samples"].as_array().unwrap() {
            let p = sample["pos"].as_array().unwrap();
            let pos = Pos::new(p[0].as_i64().unwrap() as i32, p[1].as_i64().unwrap() as i32);
            let mask = views[map.shape().index_of(pos).unwrap()];
            assert_eq!(
                mask,
                sample["view_mask"].as_u64().unwrap(),
                "{name}: sample at {pos:?}"
            );
            let mut visible: Vec<(i32, i32)> =
                window.cells(pos, mask).map(|c| (c.x, c.y)).collect();
            visible.sort();
            let expected: Vec<(i32, i32)> = sample["visible"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| (c[0].as_i64().unwrap() as i32, c[1].as_i64().unwrap() as i32))
                .collect();
            assert_eq!(visible, expected, "{name}: visible from {pos:?}");
        }
        checked += 1;
    }
    assert_eq!(checked, 23);
}
