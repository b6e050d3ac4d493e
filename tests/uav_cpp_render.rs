//! `uav_cpp render` as a user runs it: `render heuristic` and `render agent` write SVG
//! pictures whose text holds the title, the outcome and the legend's labels, and PNG and
//! GIF outputs with the same layout (a legend beside the map, a title above it).
//!
//! The program is the example binary that `cargo test` builds beside the test binaries
//! (`target/<profile>/examples/uav_cpp`; see `cli_support`).

use std::path::{Path, PathBuf};

mod cli_support;

/// The example binary beside this test binary.
fn program() -> PathBuf {
    cli_support::program("uav_cpp")
}

/// Runs the program, asserts success and returns its standard output.
fn succeeded(bin: &Path, args: &[&str]) -> String {
    cli_support::succeeded(&cli_support::run(bin, args))
}

/// The path of `name` in the scratch directory `dir`, as an argument.
fn path_in(dir: &Path, name: &str) -> String {
    dir.join(name).to_str().unwrap().to_owned()
}

/// The path of the shipped map `file`.
fn shipped(file: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(file)
        .to_str()
        .unwrap()
        .to_owned()
}

fn small10() -> String {
    shipped("small10.txt")
}

/// The texts of an SVG's `<text>` elements.
fn svg_texts(path: &str) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap();
    assert!(svg.starts_with("<svg"), "{path} is not SVG");
    svg.split("<text")
        .skip(1)
        .map(|t| t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].to_owned())
        .collect()
}

/// The labels a picture of `small10` must carry: every kind of cell it has, its title and
/// the battery axis.
fn assert_explained(texts: &[String], title: &str) {
    let all = texts.join("\n");
    for label in [
        title,
        "steps, ",
        "coverage",
        "landing",
        "charge step",
        "target",
        "covered",
        "obstacle",
        "landing zone",
        "no-fly zone",
        "battery",
        "steps",
    ] {
        assert!(all.contains(label), "{label:?} missing from {all}");
    }
}

/// Width, height and RGB pixels of a PNG file.
fn read_png(path: &str) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    pixels.truncate(info.buffer_size());
    (info.width, info.height, pixels)
}

/// Pixels of `colour` right of the map (the columns after the last grid line's) and the
/// first row of the map.
fn legend_pixels(path: &str, colour: [u8; 3]) -> (usize, u32) {
    let (w, h, pixels) = read_png(path);
    let at = |x: u32, y: u32| {
        let i = ((y * w + x) * 3) as usize;
        [pixels[i], pixels[i + 1], pixels[i + 2]]
    };
    let grid = |x: u32, y: u32| at(x, y) == [200, 200, 200];
    let right = (0..w)
        .filter(|&x| (0..h).any(|y| grid(x, y)))
        .max()
        .unwrap();
    let top = (0..h).find(|&y| (0..w).any(|x| grid(x, y))).unwrap();
    let beside = (right + 1..w)
        .flat_map(|x| (0..h).map(move |y| (x, y)))
        .filter(|&(x, y)| at(x, y) == colour)
        .count();
    (beside, top)
}

#[test]
fn render_heuristic_writes_explained_svg_png_and_gif() {
    let bin = program();
    let dir = cli_support::scratch("render-heuristic");
    let map = small10();
    let render = |out: &str| {
        succeeded(
            &bin,
            &[
                "render",
                "heuristic",
                "--map",
                &map,
                "--seed",
                "3",
                "--out",
                out,
            ],
        )
    };
    let svg = path_in(&dir, "h.svg");
    let said = render(&svg);
    let texts = svg_texts(&svg);
    assert_explained(&texts, "map small10, seed 3, greedy heuristic, rotation 0°");
    // The outcome on the picture is the one the program prints.
    let steps = said
        .split(" steps")
        .next()
        .unwrap()
        .rsplit(' ')
        .next()
        .unwrap();
    assert!(
        texts
            .iter()
            .any(|t| t.starts_with(&format!("{steps} steps, solved"))),
        "{said} / {texts:?}"
    );

    let png = path_in(&dir, "h.png");
    render(&png);
    let (beside, top) = legend_pixels(&png, [230, 120, 120]);
    assert!(beside >= 100, "no no-fly zone swatch beside the map");
    assert!(
        legend_pixels(&png, [0, 0, 0]).0 > 500,
        "no labels beside the map"
    );
    assert!(top > 20, "no title above the map");

    let gif = path_in(&dir, "h.gif");
    render(&gif);
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    let (w, h, _) = read_png(&png);
    let gif_width = u32::from(u16::from_le_bytes([bytes[6], bytes[7]]));
    let gif_height = u32::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    assert_eq!(gif_width, w, "the GIF's frames are laid out as the PNG");
    assert!(gif_height > h, "a line more for the step and the battery");
}

#[test]
fn render_agent_writes_an_explained_svg_of_a_rotated_scenario() {
    let bin = program();
    let dir = cli_support::scratch("render-agent");
    let config = path_in(&dir, "tiny.json");
    std::fs::write(
        &config,
        r#"{"ppo": {"num_envs": 2, "rollout_steps": 64, "batch_size": 32, "epochs": 1,
                    "total_steps": 128},
            "net": {"kernels": 2, "blocks": 1, "hidden_size": 8, "hidden_layers": 1}}"#,
    )
    .unwrap();
    let run = path_in(&dir, "run");
    succeeded(
        &bin,
        &["train", "--config", &config, "--out", &run, "--quiet"],
    );
    let svg = path_in(&dir, "ep.svg");
    succeeded(
        &bin,
        &[
            "render", "agent", "--run", &run, "--seed", "2", "--rotate", "3", "--out", &svg,
        ],
    );
    assert_explained(
        &svg_texts(&svg),
        "map small10, seed 2, agent ens-reg, rotation 270°",
    );
}

#[test]
fn maps_preview_writes_an_explained_picture_per_map() {
    let bin = program();
    let dir = cli_support::scratch("render-preview");
    let out = path_in(&dir, "previews");
    let (map, city) = (small10(), shipped("city32.png"));
    let preview = |extra: &[&str]| {
        let mut args = vec!["maps", "preview", &map, &city, "--out", &out];
        args.extend_from_slice(extra);
        succeeded(&bin, &args)
    };
    let said = preview(&["--format", "svg"]);
    assert!(said.contains("small10.svg (10x10)"), "{said}");
    let all = svg_texts(&format!("{out}/small10.svg")).join("\n");
    for label in [
        "map small10, 10x10 cells",
        "4 start cells",
        "free cell",
        "landing zone",
        "no-fly zone",
        "low obstacle",
        "tall obstacle",
    ] {
        assert!(all.contains(label), "{label:?} missing from {all}");
    }
    for absent in ["target", "drone", "battery"] {
        assert!(!all.contains(absent), "{absent:?} in {all}");
    }
    let city_texts = svg_texts(&format!("{out}/city32.svg")).join("\n");
    assert!(
        city_texts.contains("map city32, 32x32 cells"),
        "{city_texts}"
    );

    preview(&[]);
    let png = format!("{out}/small10.png");
    let (beside, top) = legend_pixels(&png, [230, 120, 120]);
    assert!(beside >= 100, "no no-fly zone swatch beside the map");
    assert!(top > 20, "no title above the map");
    assert!(std::path::Path::new(&format!("{out}/city32.png")).is_file());

    // Two files of one map name would overwrite each other's preview: refused.
    let twice = cli_support::run(&bin, &["maps", "preview", &map, &map, "--out", &out]);
    assert!(!twice.status.success());
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(err.contains("both map small10"), "{err}");
}
