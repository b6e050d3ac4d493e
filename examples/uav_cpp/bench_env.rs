//! `bench env`: environment steps per second with random valid actions, single thread.

use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::error::Error;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;
use symrl::env::Env;
use symrl::envs::uav_cpp::generator::{generate, GeneratorConfig};
use symrl::envs::uav_cpp::{CppConfig, CppEnv, CppObservation, MapRules, MapSet};

/// Arguments of `bench env`.
#[derive(clap::Args)]
pub struct Args {
    /// Seconds to run each measurement (more than 0, at most an hour).
    #[arg(long, default_value_t = 2.0, value_parser = seconds)]
    seconds: f64,
}

/// The longest measurement: four of them run one after the other.
const MAX_SECONDS: f64 = 3600.0;

/// Parses `--seconds`: a number of seconds in `(0, 3600]` (not NaN, not infinite, which
/// would never end).
fn seconds(text: &str) -> Result<f64, String> {
    let seconds: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if seconds > 0.0 && seconds <= MAX_SECONDS {
        Ok(seconds)
    } else {
        Err(format!(
            "{seconds} is not a number of seconds in (0, {MAX_SECONDS}]; each of the four \
             measurements runs that long"
        ))
    }
}

/// Steps per second on one map, with or without building the observation.
fn measure(side: usize, observe: bool, seconds: f64) -> f64 {
    let rules = MapRules::default();
    let map = generate(
        &format!("bench{side}"),
        &GeneratorConfig {
            side,
            ..GeneratorConfig::default()
        },
        7,
        &rules,
    )
    .expect("the default generator configuration is valid");
    let config = CppConfig::default();
    let maps = Arc::new(MapSet::new(&[map], &config).expect("a generated map fits its frame"));
    let mut env = CppEnv::new(config, maps).expect("the default config is valid");
    let mut rng = SmallRng::seed_from_u64(1);
    env.reset(&mut rng);
    let mut obs = CppObservation::empty();
    let (mut steps, mut checksum) = (0u64, 0.0f64);
    let start = Instant::now();
    loop {
        for _ in 0..10_000 {
            let action = env.random_valid_action(&mut rng);
            let t = env.step(action);
            checksum += t.reward;
            if observe {
                env.observe_into(&mut obs);
                checksum += obs.scalars[0] as f64;
            }
            if t.done() {
                env.reset(&mut rng);
            }
        }
        steps += 10_000;
        if start.elapsed().as_secs_f64() >= seconds {
            break;
        }
    }
    std::hint::black_box(checksum);
    steps as f64 / start.elapsed().as_secs_f64()
}

pub fn run(args: Args) -> Result<ExitCode, Box<dyn Error>> {
    let mut last = (0.0, 0.0);
    for side in [32, 50] {
        let plain = measure(side, false, args.seconds);
        let observed = measure(side, true, args.seconds);
        println!(
            "{side}x{side}: {plain:>12.0} steps/s, {observed:>12.0} steps/s with observations"
        );
        last = (plain, observed);
    }
    println!("env_steps_per_s: {:.0}", last.0);
    println!("env_obs_steps_per_s: {:.0}", last.1);
    Ok(ExitCode::SUCCESS)
}
