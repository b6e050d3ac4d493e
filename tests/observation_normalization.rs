//! Observation normalisation: the running statistics against a direct computation over the
//! group orbits, the normalisation commuting with the group (and failing to without the
//! symmetrised statistics), the derive's `#[input(normalize)]` fields, the evaluation
//! wrapper, and the errors.

mod common;

use proptest::prelude::*;
use symrl::env::Env;
use symrl::group::{Mirror, Sym};
use symrl::model::Observation;
use symrl::ppo::{NormalizeError, NormalizedEnv, ObservationNormalizer};
use symrl::prelude::*;
use symrl_envs::pendulum::{Pendulum, PendulumObs};

/// An observation with normalised values of several kinds, permuted by `S_3`, and fields
/// that are features but not normalised.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Mixed {
    #[input(normalize)]
    speed: f32,
    #[act(permute)]
    #[input(normalize)]
    legs: [f64; 3],
    count: u32,
    #[input(skip)]
    label: u8,
}

/// An observation with nothing to normalise.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Plain {
    count: u32,
}

fn values<O: Observation>(obs: &O) -> Vec<f64> {
    let mut out = Vec::new();
    obs.clone().map_normalized(&mut |x| {
        out.push(x);
        x
    });
    out
}

fn pendulum(cos: f32, sin: f32, theta_dot: f32) -> PendulumObs {
    PendulumObs {
        cos,
        sin,
        theta_dot,
    }
}

#[test]
fn the_derive_visits_the_normalized_fields_in_order_and_nothing_else() {
    let mut obs = Mixed {
        speed: 0.1,
        legs: [1.0, 2.0, 3.0],
        count: 7,
        label: 9,
    };
    assert_eq!(values(&obs), vec![f64::from(0.1f32), 1.0, 2.0, 3.0]);
    obs.map_normalized(&mut |x| -x);
    assert_eq!(
        obs,
        Mixed {
            speed: -0.1,
            legs: [-1.0, -2.0, -3.0],
            count: 7,
            label: 9,
        }
    );
    assert!(values(&Plain { count: 3 }).is_empty());
}

#[test]
fn the_statistics_are_those_of_the_orbits_and_the_values_are_centred_scaled_and_clipped() {
    let seen = [
        pendulum(0.5, 0.8, 2.0),
        pendulum(-0.2, 0.1, -7.5),
        pendulum(0.9, -0.4, 0.25),
    ];
    let mut n = ObservationNormalizer::new(&seen[0]).unwrap();
    for o in &seen {
        n.update::<Mirror, _>(o).unwrap();
    }
    // Every observation and its mirror image: [cos, sin, theta_dot] and [cos, -sin, -theta_dot].
    let orbit: Vec<[f64; 3]> = seen
        .iter()
        .flat_map(|o| {
            let v = [f64::from(o.cos), f64::from(o.sin), f64::from(o.theta_dot)];
            [v, [v[0], -v[1], -v[2]]]
        })
        .collect();
    for (i, stat) in n.stats().iter().enumerate() {
        let count = orbit.len() as f64;
        let mean = orbit.iter().map(|v| v[i]).sum::<f64>() / count;
        let var = orbit.iter().map(|v| (v[i] - mean).powi(2)).sum::<f64>() / count;
        // Gymnasium's statistics start from a count of 1e-4 with mean 0 and variance 1.
        let (c0, total) = (1e-4, count + 1e-4);
        let expected_mean = mean * count / total;
        let expected_var = (c0 + var * count + mean * mean * c0 * count / total) / total;
        assert!((stat.mean - expected_mean).abs() < 1e-12, "{i}: {stat:?}");
        assert!((stat.var - expected_var).abs() < 1e-12, "{i}: {stat:?}");
        assert!((stat.count - total).abs() < 1e-12, "{i}: {stat:?}");
    }
    // The mirror-odd values have mean zero.
    assert!(n.stats()[1].mean.abs() < 1e-12 && n.stats()[2].mean.abs() < 1e-12);
    let mut obs = pendulum(0.3, -0.6, 1000.0);
    n.normalize(&mut obs).unwrap();
    let s = &n.stats()[0];
    let expected = ((f64::from(0.3f32) - s.mean) / (s.var + 1e-8).sqrt()) as f32;
    assert_eq!(obs.cos, expected);
    assert_eq!(obs.theta_dot, ObservationNormalizer::CLIP as f32);
}

#[test]
fn a_step_updates_with_every_observation_then_normalizes_them_alike() {
    let batch = [pendulum(1.0, 0.0, 3.0), pendulum(0.0, 1.0, -2.0)];
    let mut n = ObservationNormalizer::new(&batch[0]).unwrap();
    let mut reference = n.clone();
    let mut seen = batch;
    n.observe::<Mirror, _>(&mut seen).unwrap();
    for o in &batch {
        reference.update::<Mirror, _>(o).unwrap();
    }
    assert_eq!(n, reference);
    for (raw, seen) in batch.iter().zip(&seen) {
        let mut expected = *raw;
        reference.normalize(&mut expected).unwrap();
        assert_eq!(*seen, expected);
    }
}

#[test]
fn observations_without_normalized_values_and_of_another_length_are_errors() {
    assert_eq!(
        ObservationNormalizer::new(&Plain { count: 1 }),
        Err(NormalizeError::NothingToNormalize)
    );
    let message = NormalizeError::NothingToNormalize.to_string();
    assert!(message.contains("#[input(normalize)]"), "{message}");

    /// Normalised values of a run-time length.
    #[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
    struct Varying {
        #[input(normalize)]
        values: Vec<f32>,
    }
    let mut n = ObservationNormalizer::new(&Varying {
        values: vec![1.0, 2.0],
    })
    .unwrap();
    let longer = Varying {
        values: vec![1.0, 2.0, 3.0],
    };
    assert_eq!(
        n.update::<Sym<1>, _>(&longer),
        Err(NormalizeError::Length {
            expected: 2,
            found: 3
        })
    );
    let mut copy = longer.clone();
    assert!(n.normalize(&mut copy).is_err());
    assert_eq!(copy, longer, "a refused observation is left as it was");
}

#[test]
fn the_evaluation_wrapper_normalizes_with_fixed_statistics() {
    let mut env = Pendulum::new();
    env.reset(&mut <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(4));
    let mut n = ObservationNormalizer::new(&env.observe()).unwrap();
    for k in 0..5 {
        n.update::<Mirror, _>(&pendulum(0.1 * k as f32, 0.5, k as f32))
            .unwrap();
    }
    let wrapped = NormalizedEnv::new(env.clone(), n.clone()).unwrap();
    let mut expected = env.observe();
    n.normalize(&mut expected).unwrap();
    assert_eq!(wrapped.observe(), expected);
    assert_eq!(
        wrapped.observe(),
        expected,
        "observing does not move the statistics"
    );
    assert_eq!(wrapped.inner().observe(), env.observe());
    assert!(NormalizedEnv::new(
        env,
        ObservationNormalizer::new(&Mixed {
            speed: 0.0,
            legs: [0.0; 3],
            count: 0,
            label: 0,
        })
        .unwrap()
    )
    .is_err());
}

/// How close `normalize(g·o)` and `g·normalize(o)` are: the symmetrised statistics are
/// exact up to the rounding of the running sums (a few ulps of the values).
const TOLERANCE: f64 = 1e-9;

fn mixed(speed: f32, legs: [f64; 3]) -> Mixed {
    Mixed {
        speed,
        legs,
        count: 2,
        label: 0,
    }
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= TOLERANCE * (1.0 + x.abs()))
}

proptest! {
    #![proptest_config(common::config("observation_normalization", 128))]

    /// With statistics symmetrised over the mirror, normalising commutes with it; the same
    /// skewed data without the symmetrisation breaks that.
    #[test]
    fn normalizing_commutes_with_the_mirror(
        data in proptest::collection::vec((-1.0f32..1.0, 0.0f32..1.0, 0.5f32..8.0), 2..30),
        probe in (-1.0f32..1.0, -1.0f32..1.0, -8.0f32..8.0),
    ) {
        // Two fixed observations spread the angular velocities seen over [0.5, 8].
        let seen: Vec<PendulumObs> = [(0.0, 0.0, 0.5), (0.0, 1.0, 8.0)]
            .iter()
            .chain(&data)
            .map(|&(c, s, w)| pendulum(c, s, w))
            .collect();
        let mut symmetric = ObservationNormalizer::new(&seen[0]).unwrap();
        let mut plain = symmetric.clone();
        for o in &seen {
            symmetric.update::<Mirror, _>(o).unwrap();
            plain.update::<Sym<1>, _>(o).unwrap();
        }
        let image = |n: &ObservationNormalizer, g: Mirror, probe: PendulumObs| {
            let (mut turned_first, mut normalized_first) = (probe.act(g), probe);
            n.normalize(&mut turned_first).unwrap();
            n.normalize(&mut normalized_first).unwrap();
            (values(&turned_first), values(&normalized_first.act(g)))
        };
        for &g in Mirror::elements() {
            let (a, b) = image(&symmetric, g, pendulum(probe.0, probe.1, probe.2));
            prop_assert!(close(&a, &b), "{:?}: {:?} vs {:?}", g, a, b);
        }
        // Every theta_dot seen is positive: its plain mean is not zero, so the mirror image
        // of the normalised value is not the normalised mirror image (they differ by
        // 2 mean / std, and neither is clipped).
        let (a, b) = image(&plain, Mirror::Reflect, pendulum(0.0, 0.0, 0.5));
        prop_assert!(!close(&a, &b), "{:?} vs {:?}", a, b);
    }

    /// The same for `S_3` permuting three values.
    #[test]
    fn normalizing_commutes_with_permutations(
        data in proptest::collection::vec((-3.0f32..3.0, proptest::array::uniform3(-5.0f64..5.0)), 1..20),
        probe in (-3.0f32..3.0, proptest::array::uniform3(-5.0f64..5.0)),
    ) {
        let seen: Vec<Mixed> = data.iter().map(|&(s, l)| mixed(s, l)).collect();
        let mut n = ObservationNormalizer::new(&seen[0]).unwrap();
        for o in &seen {
            n.update::<Sym<3>, _>(o).unwrap();
        }
        let probe = mixed(probe.0, probe.1);
        for &g in Sym::<3>::elements() {
            let (mut turned_first, mut normalized_first) = (probe.act(g), probe.clone());
            n.normalize(&mut turned_first).unwrap();
            n.normalize(&mut normalized_first).unwrap();
            let (a, b) = (values(&turned_first), values(&normalized_first.act(g)));
            prop_assert!(close(&a, &b), "{:?}: {:?} vs {:?}", g, a, b);
        }
    }
}
