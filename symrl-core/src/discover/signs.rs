//! The signs of a candidate whose permutations are known, solved from the anchor's
//! responses.
//!
//! Every relation of [`responses`](super::responses) between a value and its image says
//! which signs it allows: both (the values are zero within the tolerance), one, or none
//! (the candidate is refused). A sign that is allowed alone fixes an entry's sign, or the
//! product of two entries' signs (the odd parts); the constraints are solved as parities
//! with a union-find. What is left free are whole components whose signs flip together.

use super::refine::Tolerance;
use super::responses::Responses;

/// The signs a relation allows for its unknown (or product of unknowns).
#[derive(Clone, Copy)]
struct Allowed {
    plus: bool,
    minus: bool,
}

fn allowed(image: f64, source: f64, tol: Tolerance) -> Allowed {
    Allowed {
        plus: tol.matches(image, source),
        minus: tol.matches(image, -source),
    }
}

/// Parities between unknowns (state signs `0..n`, box action signs `n..n+m`) and a
/// ground node (the sign `+1`).
struct Parities {
    parent: Vec<usize>,
    /// Parity (odd: the signs differ) to the parent.
    odd: Vec<bool>,
    consistent: bool,
}

impl Parities {
    fn new(unknowns: usize) -> Self {
        Parities {
            parent: (0..=unknowns).collect(),
            odd: vec![false; unknowns + 1],
            consistent: true,
        }
    }

    fn ground(&self) -> usize {
        self.parent.len() - 1
    }

    /// The root of `u` and the parity of `u` to it (compressing the path).
    fn find(&mut self, u: usize) -> (usize, bool) {
        let mut path = Vec::new();
        let mut v = u;
        while self.parent[v] != v {
            path.push(v);
            v = self.parent[v];
        }
        let mut parity = false;
        for &w in path.iter().rev() {
            parity ^= self.odd[w];
            self.odd[w] = parity;
            self.parent[w] = v;
        }
        (v, parity)
    }

    /// Requires the signs of `a` and `b` to differ (`odd`) or agree.
    fn relate(&mut self, a: usize, b: usize, odd: bool) {
        let (ra, pa) = self.find(a);
        let (rb, pb) = self.find(b);
        if ra == rb {
            if pa ^ pb != odd {
                self.consistent = false;
            }
            return;
        }
        // Keep the ground a root.
        let (child, root) = if rb == self.ground() {
            (ra, rb)
        } else {
            (rb, ra)
        };
        self.parent[child] = root;
        self.odd[child] = pa ^ pb ^ odd;
    }

    /// Applies a relation on the product of the signs of `unknowns` (one or two; none for
    /// a relation that allows only `+1`).
    fn require(&mut self, unknowns: &[usize], allowed: Allowed) {
        match (allowed.plus, allowed.minus) {
            (false, false) => self.consistent = false,
            (true, true) => {}
            (plus, _) => match *unknowns {
                [] => self.consistent &= plus,
                [u] => self.relate(u, self.ground(), !plus),
                [u, v] => self.relate(u, v, !plus),
                _ => unreachable!("relations involve at most two signs"),
            },
        }
    }
}

/// The signs of a candidate, up to the components left free.
pub(crate) struct Solution {
    roots: Vec<usize>,
    odd: Vec<bool>,
    ground: usize,
    free: Vec<usize>,
    state_len: usize,
}

impl Solution {
    /// The number of components whose sign is not fixed.
    pub fn free(&self) -> usize {
        self.free.len()
    }

    /// The state signs and the box action signs, with free component `c` flipped when bit
    /// `c` of `choice` is set.
    pub fn signs(&self, choice: u64) -> (Vec<f64>, Vec<f64>) {
        let sign = |u: usize| {
            let flipped = match self.free.iter().position(|&r| r == self.roots[u]) {
                Some(c) => self.odd[u] ^ (choice >> c & 1 == 1),
                None => self.odd[u],
            };
            if flipped {
                -1.0
            } else {
                1.0
            }
        };
        let all: Vec<f64> = (0..self.ground).map(sign).collect();
        let (state, action) = all.split_at(self.state_len);
        (state.to_vec(), action.to_vec())
    }
}

/// The signs that make the state permutation `state_map` (entry `i` to `state_map[i]`)
/// and the action permutation `action_map` consistent with the anchor's responses, or
/// `None` when no signs do. State values are compared with `state`, rewards with `reward`.
pub(crate) fn solve(
    r: &Responses,
    state_map: &[usize],
    action_map: &[usize],
    state: Tolerance,
    reward: Tolerance,
) -> Option<Solution> {
    let n = r.state_len();
    let box_entries = if r.discrete { 0 } else { r.action_len() };
    let mut p = Parities::new(n + box_entries);
    for (i, &pi) in state_map.iter().enumerate() {
        p.require(&[i], allowed(r.anchor[pi], r.anchor[i], state));
    }
    // The anchor action `α` and its image.
    let actions: Vec<(usize, usize)> = if r.discrete {
        action_map.iter().copied().enumerate().collect()
    } else {
        vec![(0, 0)]
    };
    for &(alpha, image) in &actions {
        let (change, moved) = (&r.base_change[alpha], &r.base_change[image]);
        for (i, &pi) in state_map.iter().enumerate() {
            p.require(&[i], allowed(moved[pi], change[i], state));
        }
        let same_reward = reward.matches(r.base_reward[image], r.base_reward[alpha]);
        let same_flags = r.base_flags[image] == r.base_flags[alpha];
        p.require(
            &[],
            Allowed {
                plus: same_reward && same_flags,
                minus: false,
            },
        );
    }
    for (u, responses) in r.sources.iter().enumerate() {
        // A state entry, or a box action entry (unknown `n + k`) moved by `ρ`.
        let (unknown, image) = if u < n {
            (u, state_map[u])
        } else {
            (u, n + action_map[u - n])
        };
        for &(alpha, moved_alpha) in &actions {
            let (x, y) = (&responses[alpha], &r.sources[image][moved_alpha]);
            for (i, &pi) in state_map.iter().enumerate() {
                p.require(&[i, unknown], allowed(y.odd[pi], x.odd[i], state));
                p.require(&[i], allowed(y.even[pi], x.even[i], state));
            }
            p.require(&[unknown], allowed(y.reward_odd, x.reward_odd, reward));
            p.require(&[], allowed(y.reward_even, x.reward_even, reward));
            p.require(
                &[unknown],
                Allowed {
                    plus: y.flags == x.flags,
                    minus: y.flags == [x.flags[1], x.flags[0]],
                },
            );
        }
        if !p.consistent {
            return None;
        }
    }
    if !p.consistent {
        return None;
    }
    let ground = p.ground();
    let found: Vec<(usize, bool)> = (0..ground).map(|u| p.find(u)).collect();
    let (ground_root, _) = p.find(ground);
    let mut free: Vec<usize> = found
        .iter()
        .map(|&(root, _)| root)
        .filter(|&root| root != ground_root)
        .collect();
    free.sort_unstable();
    free.dedup();
    Some(Solution {
        roots: found.iter().map(|&(root, _)| root).collect(),
        odd: found.iter().map(|&(_, odd)| odd).collect(),
        ground,
        free,
        state_len: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parities_solve_chains_and_find_contradictions() {
        let mut p = Parities::new(4);
        let g = p.ground();
        p.relate(0, 1, true);
        p.relate(1, 2, true);
        p.relate(2, g, true);
        assert!(p.consistent);
        // 2 is -1, so 1 is +1 and 0 is -1; 3 is free.
        assert!(p.find(0).1);
        assert!(!p.find(1).1);
        assert_eq!(p.find(0).0, p.find(g).0);
        assert_ne!(p.find(3).0, p.find(g).0);
        p.relate(0, 2, true);
        assert!(!p.consistent, "0 and 2 are both -1");
        let mut q = Parities::new(1);
        q.require(
            &[0],
            Allowed {
                plus: true,
                minus: true,
            },
        );
        assert!(q.consistent);
        q.require(
            &[],
            Allowed {
                plus: false,
                minus: true,
            },
        );
        assert!(!q.consistent, "a relation without unknowns must allow +1");
    }
}
