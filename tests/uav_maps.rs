//! Map loading: both formats round-trip, every kind of bad input is a clear error naming
//! the file and the problem (never a panic), the generator always yields valid maps, and
//! the shipped maps load.

mod uav_support;

use proptest::prelude::*;
use std::path::PathBuf;
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl::envs::uav_cpp::replay::{replay_file, ReplayError};
use symrl::envs::uav_cpp::{MapError, MapErrorKind, MapLayers, MapRules};
use symrl::grid::Pos;

const RULES: MapRules = MapRules {
    max_budget: 100,
    camera_half_length: 2,
};

fn png_bytes(
    width: u32,
    height: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(colour);
    encoder.set_depth(depth);
    encoder
        .write_header()
        .unwrap()
        .write_image_data(data)
        .unwrap();
    out
}

fn text_error(text: &str) -> MapError {
    MapLayers::from_text("test.txt", text, &RULES).unwrap_err()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("symrl-uav-maps-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn text_and_png_round_trip() {
    let text = "; comment\n.LN.\n.o#B\n.MX.\n";
    let map = MapLayers::from_text("m", text, &RULES).unwrap();
    assert!(map.landing().get(Pos::new(1, 0)) && map.nfz().get(Pos::new(2, 0)));
    assert!(
        map.obstacle().get(Pos::new(1, 1))
            && map.nfz().get(Pos::new(2, 1))
            && map.obstacle().get(Pos::new(2, 1))
    );
    assert!(map.landing().get(Pos::new(3, 1)) && map.obstacle().get(Pos::new(3, 1)));
    assert!(
        map.landing().get(Pos::new(2, 2))
            && map.nfz().get(Pos::new(2, 2))
            && map.obstacle().get(Pos::new(2, 2))
    );
    assert_eq!(map.to_text(), ".LN.\n.o#B\n.MX.\n");
    assert_eq!(
        MapLayers::from_png("m", &map.to_png(), &RULES).unwrap(),
        map
    );
    assert_eq!(
        MapLayers::from_text("m", &map.to_text(), &RULES).unwrap(),
        map
    );
}

#[test]
fn png_channels_count_when_non_zero_and_alpha_is_ignored() {
    // 2x1 RGBA: (R=1, alpha 0) is a no-fly cell, (B=242) a landing cell.
    let data = [1, 0, 0, 0, 0, 0, 242, 255];
    let bytes = png_bytes(2, 1, png::ColorType::Rgba, png::BitDepth::Eight, &data);
    let map = MapLayers::from_png("tiny", &bytes, &RULES).unwrap();
    assert!(map.nfz().get(Pos::new(0, 0)) && !map.landing().get(Pos::new(0, 0)));
    assert!(map.landing().get(Pos::new(1, 0)) && !map.nfz().get(Pos::new(1, 0)));
}

#[test]
fn bad_pngs_are_errors_naming_the_problem() {
    let corrupt =
        MapLayers::from_png("corrupt.png", b"\x89PNG\r\n\x1a\nnot really", &RULES).unwrap_err();
    assert!(matches!(corrupt.kind, MapErrorKind::Png(_)), "{corrupt}");
    assert!(
        corrupt.to_string().starts_with("corrupt.png: "),
        "{corrupt}"
    );

    let grey = png_bytes(
        2,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[0, 255, 0, 255],
    );
    let err = MapLayers::from_png("grey.png", &grey, &RULES).unwrap_err();
    assert!(
        matches!(err.kind, MapErrorKind::UnsupportedColour { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("RGB"), "{err}");

    let deep = png_bytes(
        1,
        1,
        png::ColorType::Rgb,
        png::BitDepth::Sixteen,
        &[0, 0, 0, 0, 255, 255],
    );
    let err = MapLayers::from_png("deep.png", &deep, &RULES).unwrap_err();
    assert!(
        matches!(
            err.kind,
            MapErrorKind::UnsupportedColour { bit_depth: 16, .. }
        ),
        "{err}"
    );

    // All red: no start cell.
    let red = png_bytes(
        2,
        2,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[255, 0, 0].repeat(4),
    );
    let err = MapLayers::from_png("red.png", &red, &RULES).unwrap_err();
    assert!(matches!(err.kind, MapErrorKind::NoStartCell), "{err}");
}

#[test]
fn bad_text_maps_are_errors_naming_line_and_column() {
    assert!(matches!(text_error("").kind, MapErrorKind::Empty));
    assert!(matches!(
        text_error("; only a comment\n\n").kind,
        MapErrorKind::Empty
    ));
    let err = text_error("L..\n..\n");
    assert!(
        matches!(
            err.kind,
            MapErrorKind::RaggedRow {
                line: 2,
                expected: 3,
                found: 2
            }
        ),
        "{err}"
    );
    let err = text_error("L..\n.?.\n");
    assert!(
        matches!(
            err.kind,
            MapErrorKind::UnknownCell {
                line: 2,
                column: 2,
                found: '?',
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("line 2, column 2"), "{err}");
    assert!(matches!(
        text_error("...\n.#.\n").kind,
        MapErrorKind::NoStartCell
    ));
    // A landing cell under an obstacle is no start cell either.
    assert!(matches!(
        text_error("B..\n...\n").kind,
        MapErrorKind::NoStartCell
    ));
    let too_large = ".".repeat(300) + "\n";
    assert!(matches!(
        text_error(&too_large).kind,
        MapErrorKind::TooLarge { .. }
    ));
}

#[test]
fn unsolvable_maps_name_the_offending_cells() {
    // The cell behind the building is 60+ steps from the landing zone and its own view
    // holds no reachable cell.
    let mut rows = vec!["L".to_owned() + &".".repeat(69)];
    rows.push(".".repeat(64) + "#####.");
    let err = MapLayers::from_text("far.txt", &rows.join("\n"), &RULES).unwrap_err();
    match &err.kind {
        MapErrorKind::Unsolvable { cells } => {
            assert!(cells.contains(&Pos::new(69, 1)), "{cells:?}");
            assert!(cells.iter().all(|p| p.x >= 50), "{cells:?}");
        }
        other => panic!("expected unsolvable, got {other:?}"),
    }
    let message = err.to_string();
    assert!(
        message.starts_with("far.txt: not solvable: ") && message.contains("(51, 0)"),
        "{message}"
    );
    // The same map with a bigger battery is fine.
    let rules = MapRules {
        max_budget: 200,
        ..RULES
    };
    MapLayers::from_text("far.txt", &rows.join("\n"), &rules).unwrap();
}

#[test]
fn files_name_themselves_in_errors() {
    let dir = temp_dir("files");
    let missing = MapLayers::load(dir.join("missing.png"), &RULES).unwrap_err();
    assert!(matches!(missing.kind, MapErrorKind::Io(_)));
    assert!(missing.to_string().contains("missing.png"), "{missing}");
    std::fs::write(dir.join("map.bmp"), b"BM").unwrap();
    let err = MapLayers::load(dir.join("map.bmp"), &RULES).unwrap_err();
    assert!(matches!(err.kind, MapErrorKind::UnknownFormat), "{err}");
    std::fs::write(dir.join("broken.png"), b"garbage").unwrap();
    let err = MapLayers::load(dir.join("broken.png"), &RULES).unwrap_err();
    assert!(err.to_string().contains("broken.png"), "{err}");
    std::fs::write(dir.join("ok.txt"), "L.\n..\n").unwrap();
    assert_eq!(MapLayers::find(&dir, "ok", &RULES).unwrap().name(), "ok");
    let err = MapLayers::find(&dir, "nope", &RULES).unwrap_err();
    assert!(err.to_string().contains("no map named \"nope\""), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_trace_naming_an_unknown_map_is_a_clear_error() {
    let dir = temp_dir("trace");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    let trace = dir.join("t.jsonl");
    let line = r#"{"map":"atlantis","width":2,"height":2,"gym_size":[4,4],"init":{"position":[0,0],"budget":50,"landed":true,"target":["00","00"]},"init_remaining":0,"actions":[],"total_steps":0,"task_solved":false,"final":{}}"#;
    std::fs::write(&trace, line).unwrap();
    let err = replay_file(&trace, &dir.join("maps")).unwrap_err();
    assert!(matches!(err, ReplayError::Map { line: 1, .. }), "{err}");
    assert!(err.to_string().contains("atlantis"), "{err}");
    std::fs::write(&trace, "{not json").unwrap();
    assert!(matches!(
        replay_file(&trace, &dir.join("maps")).unwrap_err(),
        ReplayError::Format { line: 1, .. }
    ));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn shipped_maps_load_in_several_sizes() {
    let maps = MapLayers::load_dir(uav_support::shipped_maps_dir(), &RULES).unwrap();
    let sides: Vec<usize> = maps.iter().map(|m| m.shape().cols).collect();
    assert!(sides.iter().any(|&s| s <= 16), "small maps: {sides:?}");
    assert!(
        sides.iter().any(|&s| (24..=40).contains(&s)),
        "medium maps: {sides:?}"
    );
    assert!(sides.iter().any(|&s| s >= 50), "large maps: {sides:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_the_parsers(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = MapLayers::from_png("fuzz.png", &bytes, &RULES);
        let _ = MapLayers::from_text("fuzz.txt", &String::from_utf8_lossy(&bytes), &RULES);
    }

    #[test]
    fn mutated_pngs_never_panic_the_decoder(flips in proptest::collection::vec((0usize..200, any::<u8>()), 1..8)) {
        let mut bytes = MapLayers::from_text("m", "L..\n.#.\n..N\n", &RULES).unwrap().to_png();
        for (i, b) in flips {
            let n = bytes.len();
            bytes[i % n] = b;
        }
        let _ = MapLayers::from_png("mutated.png", &bytes, &RULES);
    }

    #[test]
    fn text_made_of_map_characters_parses_or_errs(rows in proptest::collection::vec("[.LNo#BMX]{1,12}", 1..12)) {
        match MapLayers::from_text("t.txt", &rows.join("\n"), &RULES) {
            Ok(map) => prop_assert_eq!(map.shape().rows, rows.len()),
            Err(e) => prop_assert!(e.to_string().starts_with("t.txt: ")),
        }
    }

    #[test]
    fn the_generator_always_yields_valid_maps(
        side in 1usize..32,
        seed in any::<u64>(),
        buildings in 0.0f64..120.0,
        nfz in 0.0f64..60.0,
        landing in 0.0f64..10.0,
    ) {
        let config = GeneratorConfig { side, building_density: buildings, nfz_density: nfz, landing_density: landing, ..GeneratorConfig::default() };
        let map = generate("g", &config, seed, &RULES).unwrap();
        prop_assert_eq!(map.shape().cols, side);
        // Valid maps survive a round trip through validation.
        prop_assert!(MapLayers::from_text("g", &map.to_text(), &RULES).is_ok());
        prop_assert_eq!(generate("g", &config, seed, &RULES).unwrap(), map);
    }
}
