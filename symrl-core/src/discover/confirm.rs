//! Confirming a candidate with the dynamics: from every probe state `s` and probe action
//! `a`, the step from `(P s, Q a)` against `P` of the step from `(s, a)`; and the
//! observation table that the observations of the probes imply.

use super::driver::{Answer, Driver};
use super::dynamics::{Action, Dynamics};
use super::probes::Probes;
use super::{apply, ActionTable, DiscoverError, Discrepancy, Part};
use crate::tables::signed_from_gather;
use crate::SignedPermutation;

/// How far two values are apart, as `check_symmetry` measures it: `|a - b| / (1 + max(|a|,
/// |b|))` (values agree within `tolerance` when this is at most `tolerance`).
pub(crate) fn distance(a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    (a - b).abs() / (1.0 + a.abs().max(b.abs()))
}

/// What the dynamics say of a candidate.
pub(crate) struct Verdict {
    /// The largest distance of any value from its expected image (infinite when the
    /// candidate failed outright: no observation table, or values that are not finite).
    pub error: f64,
    /// Where the largest distance shows.
    pub worst: Option<Discrepancy>,
    /// The largest difference of a next-state entry from its expected image, relative to
    /// the largest change of that entry in a step: small for a table that moves what the
    /// steps change, large for one whose error hides in a small step (a position negated
    /// without its velocity).
    pub change_error: f64,
    /// How many steps ended (terminated or truncated) on one side only.
    pub flag_mismatches: usize,
    /// The first of them.
    pub first_flag_mismatch: Option<Discrepancy>,
    /// The observation table (gather form read into a signed permutation), when one fits
    /// within `near`.
    pub observation: Option<SignedPermutation>,
}

impl Verdict {
    fn rejected() -> Self {
        Verdict {
            error: f64::INFINITY,
            worst: None,
            change_error: f64::INFINITY,
            flag_mismatches: 0,
            first_flag_mismatch: None,
            observation: None,
        }
    }
}

/// The largest distance seen so far, and where.
struct Worst {
    error: f64,
    at: Option<Discrepancy>,
}

impl Worst {
    fn see(&mut self, error: f64, at: impl FnOnce() -> Discrepancy) {
        if error > self.error {
            self.error = error;
            self.at = Some(at());
        }
    }
}

/// Confirms `(state, action)` on `probes`. Stops early, with the distance reached, once
/// a distance reaches `near`.
///
/// # Errors
/// When the environment fails.
pub(crate) fn confirm<D: Dynamics>(
    driver: &mut Driver<'_, D>,
    probes: &Probes,
    state: &SignedPermutation,
    action: &ActionTable,
    tolerance: f64,
    near: f64,
) -> Result<Verdict, DiscoverError<D::Error>> {
    let mut worst = Worst {
        error: 0.0,
        at: None,
    };
    let mut flags = (0usize, None::<Discrepancy>);
    // Per state entry: the largest difference from the expected image, the largest change.
    let n = probes.states.first().map_or(0, Vec::len);
    let (mut difference, mut change) = (vec![0.0f64; n], vec![0.0f64; n]);
    let mut base_rows: Vec<&[f64]> = Vec::new();
    let mut image_rows: Vec<Vec<f64>> = Vec::new();
    // Each observation row's state and action, for locating the observation's error.
    let mut row_origin: Vec<(usize, Option<usize>)> = Vec::new();
    let moved_actions: Vec<Action> = probes.actions.iter().map(|a| action.apply(a)).collect();
    for (k, s) in probes.states.iter().enumerate() {
        let moved = apply(state, s);
        let Some(observation) = driver.try_observe_at(&moved)? else {
            return Ok(Verdict::rejected());
        };
        base_rows.push(&probes.observations[k]);
        image_rows.push(observation);
        row_origin.push((k, None));
        for (a, moved_action) in moved_actions.iter().enumerate() {
            let step = match driver.answer(&moved, moved_action)? {
                Answer::Finite(step) => step,
                Answer::NotFinite(_) => return Ok(Verdict::rejected()),
            };
            let base = &probes.steps[k][a];
            let expected = apply(state, &base.state);
            let at =
                |part: Part, entry: usize, moved: f64, expected: f64, error: f64| Discrepancy {
                    part,
                    entry,
                    state: s.clone(),
                    action: Some(probes.actions[a].clone()),
                    moved,
                    expected,
                    error,
                };
            for (i, (&x, &y)) in step.state.iter().zip(&expected).enumerate() {
                let e = distance(x, y);
                worst.see(e, || at(Part::State, i, x, y, e));
                difference[i] = difference[i].max((x - y).abs());
                change[i] = change[i].max((y - moved[i]).abs());
            }
            let e = distance(step.reward, base.reward);
            worst.see(e, || at(Part::Reward, 0, step.reward, base.reward, e));
            for (part, got, want) in [
                (Part::Terminated, step.terminated, base.terminated),
                (Part::Truncated, step.truncated, base.truncated),
            ] {
                if got != want {
                    flags.0 += 1;
                    let value = |b: bool| f64::from(u8::from(b));
                    flags
                        .1
                        .get_or_insert_with(|| at(part, 0, value(got), value(want), 1.0));
                }
            }
            base_rows.push(&base.observation);
            image_rows.push(step.observation);
            row_origin.push((k, Some(a)));
        }
        if worst.error >= near {
            return Ok(Verdict {
                error: worst.error,
                worst: worst.at,
                change_error: f64::INFINITY,
                flag_mismatches: flags.0,
                first_flag_mismatch: flags.1,
                observation: None,
            });
        }
    }
    let image: Vec<&[f64]> = image_rows.iter().map(Vec::as_slice).collect();
    let Some(table) = observation_table(&base_rows, &image, tolerance, near) else {
        return Ok(Verdict::rejected());
    };
    for (i, (&j, &sign)) in table.indices.iter().zip(&table.signs).enumerate() {
        let (e, r) = column_distance(&image, i, &base_rows, j, sign, f64::INFINITY);
        worst.see(e, || {
            let (k, a) = row_origin[r];
            Discrepancy {
                part: Part::Observation,
                entry: i,
                state: probes.states[k].clone(),
                action: a.map(|a| probes.actions[a].clone()),
                moved: image[r][i],
                expected: sign * base_rows[r][j],
                error: e,
            }
        });
    }
    let signs: Vec<f32> = table.signs.iter().map(|&s| s as f32).collect();
    let observation =
        signed_from_gather(&table.indices, &signs).expect("a matching is a permutation");
    let change_error = difference
        .iter()
        .zip(&change)
        .fold(0.0f64, |m, (d, c)| m.max(d / (c + tolerance)));
    Ok(Verdict {
        error: worst.error,
        worst: worst.at,
        change_error,
        flag_mismatches: flags.0,
        first_flag_mismatch: flags.1,
        observation: Some(observation),
    })
}

/// An observation table in gather form: image entry `i` is `signs[i]` times base entry
/// `indices[i]`.
struct Gather {
    indices: Vec<usize>,
    signs: Vec<f64>,
}

/// The largest distance between image column `i` and `sign` times base column `j` over
/// the rows, and its row; stops once it exceeds `limit`.
fn column_distance(
    image: &[&[f64]],
    i: usize,
    base: &[&[f64]],
    j: usize,
    sign: f64,
    limit: f64,
) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for (r, (x, y)) in image.iter().zip(base).enumerate() {
        let d = distance(x[i], sign * y[j]);
        if d > worst.0 {
            worst = (d, r);
            if d > limit {
                break;
            }
        }
    }
    worst
}

/// The signed permutation of the observation entries that maps the base rows onto the
/// image rows: within `tolerance` if one fits, else within `near`, else none.
///
/// Entries whose columns agree (duplicates, or entries that are zero in every row) are
/// matched in order, an entry to itself with sign `+1` where it can, so that the tables
/// of several symmetries compose as the symmetries do.
fn observation_table(
    base: &[&[f64]],
    image: &[&[f64]],
    tolerance: f64,
    near: f64,
) -> Option<Gather> {
    let p = base.first().map_or(0, |row| row.len());
    let peak = |rows: &[&[f64]], i: usize| rows.iter().fold(0.0f64, |m, r| m.max(r[i].abs()));
    let base_peak: Vec<f64> = (0..p).map(|j| peak(base, j)).collect();
    let image_peak: Vec<f64> = (0..p).map(|i| peak(image, i)).collect();
    // Candidate partners of every image entry, with their distances, within `near`.
    let limit = near.max(tolerance);
    let candidates: Vec<Vec<(usize, f64, f64)>> = (0..p)
        .map(|i| {
            let mut c = Vec::new();
            for (j, &peak) in base_peak.iter().enumerate() {
                // Columns that agree within `limit` have peaks that do.
                if distance(image_peak[i], peak) > limit {
                    continue;
                }
                for sign in [1.0, -1.0] {
                    let (d, _) = column_distance(image, i, base, j, sign, limit);
                    if d <= limit {
                        c.push((j, sign, d));
                    }
                }
            }
            c
        })
        .collect();
    [tolerance, limit]
        .into_iter()
        .find_map(|threshold| matching(&candidates, threshold))
}

/// A perfect matching of image entries to base entries among the candidates within
/// `threshold`: first each entry takes its first free candidate, then the entries left
/// over search for augmenting paths.
///
/// Where the probes leave a choice (entries that are zero in the probes but one), an entry
/// prefers itself (sign `+1` first), then a partner that takes it back with the same sign
/// (an exchange, what a reflection does), then the others, each in order of index.
fn matching(candidates: &[Vec<(usize, f64, f64)>], threshold: f64) -> Option<Gather> {
    let p = candidates.len();
    let within_threshold = |i: usize, j: usize, s: f64| {
        candidates[i]
            .iter()
            .any(|&(k, t, d)| k == j && t == s && d <= threshold)
    };
    let within: Vec<Vec<(usize, f64)>> = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut c: Vec<(usize, f64)> = c
                .iter()
                .filter(|&&(_, _, d)| d <= threshold)
                .map(|&(j, s, _)| (j, s))
                .collect();
            let rank = |&(j, s): &(usize, f64)| match (j == i, s > 0.0) {
                (true, true) => 0,
                (true, false) => 1,
                _ if within_threshold(j, i, s) => 2,
                _ => 3,
            };
            c.sort_by_key(|candidate| (rank(candidate), candidate.0));
            c
        })
        .collect();
    let mut owner: Vec<Option<usize>> = vec![None; p];
    let mut chosen: Vec<Option<(usize, f64)>> = vec![None; p];
    for i in 0..p {
        if let Some(&(j, s)) = within[i].iter().find(|&&(j, _)| owner[j].is_none()) {
            owner[j] = Some(i);
            chosen[i] = Some((j, s));
        }
    }
    for i in 0..p {
        if chosen[i].is_none() {
            let mut seen = vec![false; p];
            if !augment(i, &within, &mut owner, &mut chosen, &mut seen) {
                return None;
            }
        }
    }
    let (indices, signs) = chosen.into_iter().map(|c| c.expect("matched")).unzip();
    Some(Gather { indices, signs })
}

/// Kuhn's augmenting path from image entry `i`.
fn augment(
    i: usize,
    within: &[Vec<(usize, f64)>],
    owner: &mut [Option<usize>],
    chosen: &mut [Option<(usize, f64)>],
    seen: &mut [bool],
) -> bool {
    for &(j, s) in &within[i] {
        if seen[j] {
            continue;
        }
        seen[j] = true;
        let free = match owner[j] {
            None => true,
            Some(other) => augment(other, within, owner, chosen, seen),
        };
        if free {
            owner[j] = Some(i);
            chosen[i] = Some((j, s));
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_relative_to_one_plus_the_larger_magnitude() {
        assert_eq!(distance(1.0, 1.0), 0.0);
        assert!((distance(3.0, 1.0) - 0.5).abs() < 1e-15);
        assert!((distance(0.0, 1e-3) - 1e-3 / (1.0 + 1e-3)).abs() < 1e-18);
        assert_eq!(distance(f64::INFINITY, f64::INFINITY), 0.0);
    }

    #[test]
    fn the_observation_table_reads_the_signed_permutation_off_the_columns() {
        // Image = (-b1, b0, 0, 0): a swap with one sign, two entries zero everywhere.
        let base = [[1.0, 2.0, 0.0, 0.0], [3.0, -5.0, 0.0, 0.0]];
        let image = [[-2.0, 1.0, 0.0, 0.0], [5.0, 3.0, 0.0, 0.0]];
        let b: Vec<&[f64]> = base.iter().map(|r| r.as_slice()).collect();
        let i: Vec<&[f64]> = image.iter().map(|r| r.as_slice()).collect();
        let t = observation_table(&b, &i, 1e-9, 0.05).unwrap();
        assert_eq!(t.indices, [1, 0, 2, 3]);
        assert_eq!(t.signs, [-1.0, 1.0, 1.0, 1.0]);
        // A column 1% off is matched only within `near`.
        let off = [[-2.02, 1.0, 0.0, 0.0], [5.05, 3.0, 0.0, 0.0]];
        let o: Vec<&[f64]> = off.iter().map(|r| r.as_slice()).collect();
        assert!(matching(&[vec![(1, -1.0, 0.01)]], 1e-9).is_none());
        let t = observation_table(&b, &o, 1e-9, 0.05).unwrap();
        assert_eq!(t.indices, [1, 0, 2, 3]);
        assert!(observation_table(&b, &o, 1e-9, 1e-3).is_none());
    }

    #[test]
    fn where_the_probes_leave_a_choice_an_entry_prefers_itself_then_an_exchange() {
        // Image entry 0 may read base 1 or 2, entry 2 base 0 or 3; 1 and 3 read each other.
        // The first free partner in order would make the cycle 0 <- 1 <- 3 <- 2 <- 0 (a
        // table of order 4 for what may be a reflection); the exchange 0 <-> 2, which the
        // probes allow too, is preferred.
        let c = vec![
            vec![(1, 1.0, 0.0), (2, 1.0, 0.0)],
            vec![(3, 1.0, 0.0)],
            vec![(0, 1.0, 0.0), (3, 1.0, 0.0)],
            vec![(1, 1.0, 0.0)],
        ];
        let t = matching(&c, 0.0).unwrap();
        assert_eq!(t.indices, [2, 3, 0, 1]);
        // An entry that can stay stays, with sign +1 before -1.
        let stay = vec![
            vec![(1, 1.0, 0.0), (0, -1.0, 0.0), (0, 1.0, 0.0)],
            vec![(1, 1.0, 0.0)],
        ];
        let t = matching(&stay, 0.0).unwrap();
        assert_eq!((t.indices, t.signs), (vec![0, 1], vec![1.0, 1.0]));
    }

    #[test]
    fn matching_prefers_free_partners_in_order_then_augments() {
        // Entry 0 can take 0 or 1, entry 1 only 0: the augmenting path moves 0 to 1.
        let c = vec![vec![(0, 1.0, 0.0), (1, 1.0, 0.0)], vec![(0, 1.0, 0.0)]];
        let t = matching(&c, 0.0).unwrap();
        assert_eq!(t.indices, [1, 0]);
        // Identical candidates are matched in order.
        let same = vec![vec![(0, 1.0, 0.0), (1, 1.0, 0.0)]; 2];
        assert_eq!(matching(&same, 0.0).unwrap().indices, [0, 1]);
        assert!(matching(&[vec![(0, 1.0, 0.0)], vec![(0, 1.0, 0.0)]], 0.0).is_none());
    }
}
