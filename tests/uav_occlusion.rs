//! How far each occlusion model is from rotation symmetry, on every shipped map and every
//! reference map: the symmetric model exactly, the reference model within the figures
//! the issue quotes (1.1% of the non-obstacle cells of manhattan32, 2.3% of open44's).

mod uav_support;

use symrl::envs::uav_cpp::layers::{asymmetry, ViewWindow};
use symrl::envs::uav_cpp::{MapLayers, MapRules, Occlusion};
use symrl::group::D4;

/// Prints and returns the percentage of free cells whose view changes under a quarter turn.
fn report(maps: &[MapLayers]) -> Vec<(String, f64)> {
    let window = ViewWindow::new(2);
    maps.iter()
        .map(|m| {
            let quarter = asymmetry(m.obstacle(), window, Occlusion::Reference, D4::rotation(1));
            // Commuting with the generators (quarter turn, mirror) is commuting with D4.
            for g in [D4::rotation(1), D4::FLIP_X] {
                let sym = asymmetry(m.obstacle(), window, Occlusion::Symmetric, g);
                assert_eq!(sym.differing, 0, "{}: symmetric occlusion under {g:?}", m.name());
            }
            eprintln!(
                "reference occlusion, {}: {:.2}% of non-obstacle cells ({} of {}) see a different view after a quarter turn",
                m.name(),
                quarter.percent(),
                quarter.differing,
                quarter.cells
            );
            (m.name().to_owned(), quarter.percent())
        })
        .collect()
}

#[test]
fn shipped_maps_asymmetry_is_reported_and_symmetric_model_is_exact() {
    let maps = MapLayers::load_dir(uav_support::shipped_maps_dir(), &MapRules::default()).unwrap();
    assert!(maps.len() >= 6);
    let figures = report(&maps);
    assert_eq!(figures.len(), maps.len());
    assert!(figures.iter().all(|(_, p)| p.is_finite()));
}

#[test]
fn reference_maps_asymmetry_matches_the_quoted_figures() {
    let reference = uav_support::reference();
    let maps = MapLayers::load_dir(reference.maps(), &MapRules::default()).unwrap();
    let figures = report(&maps);
    let of = |name: &str| figures.iter().find(|(n, _)| n == name).unwrap().1;
    assert!(
        (of("manhattan32") - 1.1).abs() < 0.05,
        "manhattan32: {}%",
        of("manhattan32")
    );
    assert!(
        (of("open44") - 2.3).abs() < 0.05,
        "open44: {}%",
        of("open44")
    );
}
