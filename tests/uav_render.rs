//! Pictures of the UAV environment explain themselves: the title names map, seed, pilot and
//! rotation; the outcome, the legend of what the map shows and the battery plot's axes are
//! written on them, as searchable SVG text and as pixels in the PNG and GIF forms, which
//! share one layout.

mod uav_support;

use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::sync::Arc;
use symrl::envs::uav_cpp::render::{
    render_animation, render_episode, render_map, render_state, Caption, Image, Picture, Rgb,
};
use symrl::envs::uav_cpp::{
    CppConfig, CppState, GreedyHeuristic, HeuristicEpisode, MapLayers, MapRules, MapSet, Scenario,
    Scene,
};

/// The colours the module documents for the cells of `small10`.
const GRID_LINE: Rgb = [200, 200, 200];
const ZONES: [(&str, Rgb); 5] = [
    ("landing zone", [70, 110, 230]),
    ("no-fly zone", [230, 120, 120]),
    ("low obstacle", [40, 100, 40]),
    ("tall obstacle", [110, 100, 30]),
    ("covered target", [120, 200, 110]),
];

/// The start of a scenario on `small10` (padded to 16 cells) and the heuristic's episode.
fn small10(seed: u64) -> (CppState, HeuristicEpisode) {
    let config = Arc::new(CppConfig {
        min_size: 16,
        ..CppConfig::default()
    });
    let map = MapLayers::find(
        uav_support::shipped_maps_dir(),
        "small10",
        &MapRules::default(),
    )
    .unwrap();
    let maps = MapSet::new(std::slice::from_ref(&map), &config).unwrap();
    let scene = maps.scenes()[0].clone();
    let scenario = Scenario::random(&scene, &config, &mut SmallRng::seed_from_u64(seed));
    let episode = GreedyHeuristic::new(scene).run(config.clone(), &scenario);
    (CppState::new(config, &scenario), episode)
}

fn caption() -> Caption {
    Caption::new("small10", 4, "greedy heuristic", 1)
}

fn text(picture: &Picture) -> String {
    picture.texts().collect::<Vec<_>>().join("\n")
}

/// The rightmost column of the map: the last one with a grid line's colour.
fn map_right(image: &Image) -> u32 {
    (0..image.width())
        .filter(|&x| (0..image.height()).any(|y| image.pixel(x, y) == GRID_LINE))
        .max()
        .expect("a map")
}

/// The first row of the map.
fn map_top(image: &Image) -> u32 {
    (0..image.height())
        .find(|&y| (0..image.width()).any(|x| image.pixel(x, y) == GRID_LINE))
        .expect("a map")
}

#[test]
fn an_episode_names_its_map_pilot_outcome_and_every_kind_of_cell_it_shows() {
    let (start, episode) = small10(4);
    let picture = render_episode(&start, &episode.actions, &caption(), 8);
    let written = text(&picture);
    let outcome = format!(
        "{} steps, {}, coverage {:.2}",
        episode.steps(),
        if episode.solved {
            "solved"
        } else {
            "not solved"
        },
        episode.state.collection_ratio()
    );
    for expected in [
        "map small10, seed 4, greedy heuristic, rotation 90°",
        outcome.as_str(),
        "landing",
        "charge step",
        "path, early to late",
        "start",
        "drone",
        "battery",
        "steps",
    ]
    .into_iter()
    .chain(ZONES.iter().map(|z| z.0))
    {
        assert!(
            written.contains(expected),
            "{expected:?} missing from {written}"
        );
    }
    // The battery axis: its capacity and the episode's length.
    let lines: Vec<&str> = picture.texts().collect();
    assert!(lines.contains(&start.config().max_budget().to_string().as_str()));
    assert!(lines.contains(&episode.steps().to_string().as_str()));
    let svg = picture.to_svg();
    for line in &lines {
        assert!(
            svg.contains(&format!(">{line}</text>")),
            "{line:?} is not SVG text"
        );
    }
}

#[test]
fn the_png_carries_the_legend_beside_the_map() {
    let (start, episode) = small10(4);
    let image = render_episode(&start, &episode.actions, &caption(), 8).to_image();
    let right = map_right(&image);
    let beside = |colour: Rgb| {
        (right + 1..image.width())
            .flat_map(|x| (0..image.height()).map(move |y| (x, y)))
            .filter(|&(x, y)| image.pixel(x, y) == colour)
            .count()
    };
    for (label, colour) in ZONES {
        assert!(beside(colour) >= 100, "no swatch of {label} beside the map");
    }
    assert!(beside([0, 0, 0]) > 500, "no labels beside the map");
    assert!(map_top(&image) > 20, "no title above the map");
}

#[test]
fn a_state_shows_its_battery_and_a_legend_without_the_episode_parts() {
    let (start, _) = small10(4);
    let picture = render_state(&start, &caption(), 8);
    let written = text(&picture);
    let battery = format!("battery {}/{}", start.budget(), start.config().max_budget());
    assert!(written.contains(&battery), "{written}");
    assert!(
        written.contains("landed") && written.contains("no-fly zone"),
        "{written}"
    );
    assert!(!written.contains("path, early to late"), "{written}");
    assert!(picture.width() > map_right(&picture.to_image()) + 100);
}

#[test]
fn every_frame_shows_its_step_and_battery_and_the_last_looks_like_the_picture() {
    let (start, episode) = small10(4);
    let animation = render_animation(&start, &episode.actions, &caption(), 8);
    let frames: Vec<Picture> = animation.frames().collect();
    assert_eq!(animation.len(), frames.len());
    assert_eq!(frames.len(), episode.actions.len() + 1);
    let mut state = start.clone();
    let n = episode.actions.len();
    for (k, frame) in frames.iter().enumerate() {
        if k > 0 {
            state.step(episode.actions[k - 1]);
        }
        assert_eq!(
            (frame.width(), frame.height()),
            (frames[0].width(), frames[0].height())
        );
        let expected = format!(
            "step {k}/{n}, battery {}/{}",
            state.budget(),
            state.config().max_budget()
        );
        assert!(
            text(frame).contains(&expected),
            "frame {k}: {}",
            text(frame)
        );
    }

    // Below the header (one line more in the animation), the map and the battery plot of
    // the last frame are those of the episode's picture.
    let last = frames[n].to_image();
    let picture = render_episode(&start, &episode.actions, &caption(), 8).to_image();
    let (top, shift) = (map_top(&picture), map_top(&last) - map_top(&picture));
    assert!(shift > 0);
    let differing = (top..picture.height())
        .flat_map(|y| (0..=map_right(&picture)).map(move |x| (x, y)))
        .filter(|&(x, y)| picture.pixel(x, y) != last.pixel(x, y + shift))
        .count();
    assert_eq!(differing, 0);
    let first = frames[0].to_image();
    let changed = (top..picture.height())
        .flat_map(|y| (0..=map_right(&picture)).map(move |x| (x, y)))
        .filter(|&(x, y)| first.pixel(x, y + shift) != last.pixel(x, y + shift))
        .count();
    assert!(
        changed > 100,
        "coverage, path and battery change ({changed} pixels)"
    );
    let gif = animation.to_gif().unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
}

#[test]
fn a_map_preview_names_the_map_and_lists_exactly_the_cell_kinds_it_holds() {
    let rules = MapRules::default();
    let small10 = MapLayers::find(uav_support::shipped_maps_dir(), "small10", &rules).unwrap();
    let picture = render_map(&Scene::new(&small10, 10, &CppConfig::default()).unwrap(), 8);
    let written = text(&picture);
    for expected in ["map small10, 10x10 cells", "4 start cells", "free cell"]
        .into_iter()
        .chain(ZONES[..4].iter().map(|z| z.0))
    {
        assert!(
            written.contains(expected),
            "{expected:?} missing from {written}"
        );
    }
    for absent in ["target", "drone", "path", "battery"] {
        assert!(!written.contains(absent), "{absent:?} in {written}");
    }
    let image = picture.to_image();
    let right = map_right(&image);
    for (label, colour) in &ZONES[..4] {
        let beside = (right + 1..image.width())
            .flat_map(|x| (0..image.height()).map(move |y| (x, y)))
            .filter(|&(x, y)| image.pixel(x, y) == *colour)
            .count();
        assert!(beside >= 100, "no swatch of {label} beside the map");
    }
    assert!(map_top(&image) > 20, "no title above the map");

    // A map of free cells and one landing zone: the legend has those two kinds only.
    let open = MapLayers::from_text("open6", "LL....\n......\n", &rules).unwrap();
    let written = text(&render_map(
        &Scene::new(&open, 6, &CppConfig::default()).unwrap(),
        8,
    ));
    assert!(written.contains("map open6, 6x2 cells"), "{written}");
    assert!(written.contains("2 start cells"), "{written}");
    assert!(written.contains("landing zone") && written.contains("free cell"));
    for absent in ["no-fly zone", "obstacle"] {
        assert!(!written.contains(absent), "{absent:?} in {written}");
    }
}
