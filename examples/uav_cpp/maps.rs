//! `maps`: generate, check and preview maps.

use crate::render::{cell_pixels, check_image_size, check_picture_memory};
use std::collections::HashMap;
use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl::envs::uav_cpp::map::MAX_MAP_SIDE;
use symrl::envs::uav_cpp::render::{render_map, DEFAULT_CELL_PIXELS};
use symrl::envs::uav_cpp::{CppConfig, MapLayers, MapRules, Scene};

/// Map tools.
#[derive(clap::Subcommand)]
pub enum Maps {
    /// Draw a map with the procedural generator and write it as `.png` or `.txt`.
    Generate(GenerateArgs),
    /// Load and validate maps, reporting each one's size and start cells.
    Check {
        /// Map files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Draw each map as a picture titled with its name and size, with a legend of its cell
    /// kinds: `<out>/<map name>.png` (or `.svg`).
    Preview(PreviewArgs),
}

/// Arguments of `maps preview`.
#[derive(clap::Args)]
pub struct PreviewArgs {
    /// Map files (`.png` or `.txt`).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Directory of the pictures (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Format of the pictures.
    #[arg(long, value_enum, default_value_t = PictureFormat::Png)]
    format: PictureFormat,
    /// Pixels per cell.
    #[arg(long, default_value_t = DEFAULT_CELL_PIXELS, value_parser = cell_pixels())]
    cell_pixels: u32,
}

/// The format of `maps preview`'s pictures.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PictureFormat {
    Png,
    Svg,
}

impl PictureFormat {
    fn extension(self) -> &'static str {
        match self {
            PictureFormat::Png => "png",
            PictureFormat::Svg => "svg",
        }
    }
}

/// Arguments of `maps generate`.
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Map side in cells (1 to 256).
    #[arg(long, default_value_t = 32, value_parser = side())]
    side: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Buildings per 1000 cells.
    #[arg(long)]
    buildings: Option<f64>,
    /// No-fly zones per 1000 cells.
    #[arg(long)]
    nfz: Option<f64>,
    /// Landing zones per 1000 cells.
    #[arg(long)]
    landing: Option<f64>,
    /// Output file (`.png` or `.txt`).
    #[arg(long)]
    out: PathBuf,
}

/// `--side`: 1 to [`MAX_MAP_SIDE`].
fn side() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..=MAX_MAP_SIDE as u64)
}

pub fn run(maps: Maps) -> Result<ExitCode, Box<dyn Error>> {
    let rules = MapRules::default();
    match maps {
        Maps::Generate(args) => {
            let defaults = GeneratorConfig::default();
            let config = GeneratorConfig {
                side: args.side,
                building_density: args.buildings.unwrap_or(defaults.building_density),
                nfz_density: args.nfz.unwrap_or(defaults.nfz_density),
                landing_density: args.landing.unwrap_or(defaults.landing_density),
                ..defaults
            };
            let extension = args.out.extension().and_then(|e| e.to_str());
            if !matches!(extension, Some("png" | "txt")) {
                return Err(format!(
                    "--out {}: a map file ends in .png or .txt (the formats `maps check` and \
                     training read)",
                    args.out.display()
                )
                .into());
            }
            let name = args
                .out
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let map = generate(&name, &config, args.seed, &rules)?;
            let bytes = match extension {
                Some("txt") => map.to_text().into_bytes(),
                _ => map.to_png(),
            };
            std::fs::write(&args.out, bytes)
                .map_err(|e| format!("writing {}: {e}", args.out.display()))?;
            println!("wrote {} ({}x{})", args.out.display(), args.side, args.side);
        }
        Maps::Check { files } => {
            for file in files {
                let map = MapLayers::load(&file, &rules)?;
                let shape = map.shape();
                println!(
                    "{}: {}x{}, {} start cells",
                    file.display(),
                    shape.cols,
                    shape.rows,
                    map.start_cells().count()
                );
            }
        }
        Maps::Preview(args) => preview(args, &rules)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// `maps preview`: every map loaded (and checked) before any picture is written, so that a
/// bad file or two maps of one name write nothing.
fn preview(args: PreviewArgs, rules: &MapRules) -> Result<(), Box<dyn Error>> {
    let mut named: HashMap<String, &PathBuf> = HashMap::new();
    let mut scenes = Vec::with_capacity(args.files.len());
    for file in &args.files {
        let map = MapLayers::load(file, rules)?;
        if let Some(other) = named.insert(map.name().to_owned(), file) {
            return Err(format!(
                "{} and {} are both map {}: their previews would be one file",
                other.display(),
                file.display(),
                map.name()
            )
            .into());
        }
        let shape = map.shape();
        let side = shape.rows.max(shape.cols);
        check_image_size(side, args.cell_pixels)?;
        scenes.push(Scene::new(&map, side, &CppConfig::default())?);
    }
    symrl::io::run_dir::check_writable(&args.out, "--out")?;
    for scene in &scenes {
        let path = args
            .out
            .join(format!("{}.{}", scene.name(), args.format.extension()));
        let picture = render_map(scene, args.cell_pixels);
        if args.format == PictureFormat::Png {
            check_picture_memory(&picture, args.cell_pixels)?;
        }
        picture
            .save(&path)
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
        let (_, shape) = scene.region();
        println!("wrote {} ({}x{})", path.display(), shape.cols, shape.rows);
    }
    Ok(())
}
