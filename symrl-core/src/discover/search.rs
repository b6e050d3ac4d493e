//! Generators of a group of vertex maps, found by individualization and refinement.
//!
//! The group is that of the bijections of a coloured [`Graph`]'s vertices that keep its
//! colours and pass a leaf test (for the search: the dynamics confirm them). The search
//! goes down one path of individualized base points `b_0, b_1, ...` to a discrete colouring
//! (the identity), then climbs back: at level `l` it looks, for every vertex `w` of `b_l`'s
//! cell that the generators found so far do not already map `b_l` to, for one map that
//! fixes `b_0 .. b_{l-1}` and sends `b_l` to `w`: a depth-first walk of the colourings
//! that individualize corresponding vertices on both sides, each leaf a candidate. The maps
//! found at every level together generate the group (as in a stabilizer chain); the leaf
//! test decides what the group is, the colours only prune the walk.

use super::refine::{cell, first_open_cell, individualize, Graph};

/// Decides the candidates the search reaches.
pub(crate) trait LeafTest {
    /// What a confirmed candidate carries (its signs, its tables).
    type Found;
    /// Why the search stops.
    type Error;

    /// The confirmed candidates with vertex map `map`. At the identity (`identity`), every
    /// confirmed one that is needed to generate those with the identity map; elsewhere the
    /// first confirmed one.
    ///
    /// # Errors
    /// When the test fails (the environment failed).
    fn test(&mut self, map: &[usize], identity: bool) -> Result<Vec<Self::Found>, Self::Error>;

    /// Whether the search must stop (time or budget spent).
    fn exhausted(&self) -> bool;
}

/// A generator: its vertex map and what the test found.
pub(crate) struct Generator<F> {
    /// Vertex `v` maps to `map[v]`.
    pub map: Vec<usize>,
    /// What the test confirmed.
    pub found: F,
}

/// What a search returns.
pub(crate) struct Generators<F> {
    /// The generators found, the given ones first.
    pub generators: Vec<Generator<F>>,
    /// Whether every branch was searched (`false`: the test ran out of time or budget).
    pub complete: bool,
}

/// Searches the group of `graph` under `test`, starting from generators already known
/// (whose orbits need no search), refining at most `budget` pairs of colourings.
///
/// # Errors
/// The first error of the test.
pub(crate) fn search<T: LeafTest>(
    graph: &Graph,
    test: &mut T,
    known: Vec<Generator<T::Found>>,
    budget: usize,
) -> Result<Generators<T::Found>, T::Error> {
    let mut walk = Walk {
        graph,
        test,
        left: budget,
    };
    let mut gens = known;
    let mut root = vec![graph.initial().to_vec()];
    graph.refine(&mut root);
    let mut levels: Vec<(Vec<u32>, usize)> = Vec::new();
    let mut colours = root.pop().expect("one side");
    while let Some(open) = first_open_cell(&colours) {
        let v = cell(&colours, open)[0];
        let mut next = vec![individualize(&colours, v)];
        graph.refine(&mut next);
        levels.push((colours, v));
        colours = next.pop().expect("one side");
    }
    let identity: Vec<usize> = (0..graph.len()).collect();
    if walk.test.exhausted() {
        return Ok(Generators {
            generators: gens,
            complete: false,
        });
    }
    for found in walk.test.test(&identity, true)? {
        gens.push(Generator {
            map: identity.clone(),
            found,
        });
    }
    for (colours, v) in levels.iter().rev() {
        for w in cell(colours, colours[*v]) {
            if w == *v || Orbits::of(graph.len(), &gens).same(*v, w) {
                continue;
            }
            if walk.spent() {
                return Ok(Generators {
                    generators: gens,
                    complete: false,
                });
            }
            if let Some(g) = walk.pair(colours, *v, colours, w)? {
                gens.push(g);
            }
        }
    }
    Ok(Generators {
        generators: gens,
        complete: !walk.spent(),
    })
}

/// The depth-first walk of pairs of colourings, with what is left of its budget.
struct Walk<'g, 't, T: LeafTest> {
    graph: &'g Graph,
    test: &'t mut T,
    left: usize,
}

impl<T: LeafTest> Walk<'_, '_, T> {
    /// Whether the test or the budget is spent.
    fn spent(&self) -> bool {
        self.left == 0 || self.test.exhausted()
    }

    /// The first confirmed map from `source` with `x` individualized to `target` with `y`
    /// individualized.
    fn pair(
        &mut self,
        source: &[u32],
        x: usize,
        target: &[u32],
        y: usize,
    ) -> Result<Option<Generator<T::Found>>, T::Error> {
        self.left = self.left.saturating_sub(1);
        let mut pair = vec![individualize(source, x), individualize(target, y)];
        if !self.graph.refine(&mut pair) {
            return Ok(None);
        }
        let [s, t] = <[Vec<u32>; 2]>::try_from(pair).expect("two sides");
        self.find(s, t)
    }

    /// The first confirmed map that takes the colouring `source` to `target` (refined, of
    /// equal histograms), walking the pairs of individualized vertices depth first.
    fn find(
        &mut self,
        source: Vec<u32>,
        target: Vec<u32>,
    ) -> Result<Option<Generator<T::Found>>, T::Error> {
        let n = self.graph.len();
        let Some(open) = first_open_cell(&source) else {
            let map: Vec<usize> = (0..n)
                .map(|v| {
                    (0..n)
                        .find(|&u| target[u] == source[v])
                        .expect("equal histograms")
                })
                .collect();
            if !self.graph.is_automorphism(&map) {
                return Ok(None);
            }
            return Ok(self
                .test
                .test(&map, false)?
                .into_iter()
                .next()
                .map(|found| Generator { map, found }));
        };
        let x = cell(&source, open)[0];
        for y in cell(&target, open) {
            if self.spent() {
                return Ok(None);
            }
            if let Some(g) = self.pair(&source, x, &target, y)? {
                return Ok(Some(g));
            }
        }
        Ok(None)
    }
}

/// The orbits of the vertices under a set of maps (union-find).
pub(crate) struct Orbits {
    parent: Vec<usize>,
}

impl Orbits {
    /// The orbits of `0..n` under the maps of `gens`.
    pub fn of<F>(n: usize, gens: &[Generator<F>]) -> Self {
        let mut orbits = Orbits {
            parent: (0..n).collect(),
        };
        for g in gens {
            for (v, &w) in g.map.iter().enumerate() {
                orbits.union(v, w);
            }
        }
        orbits
    }

    fn root(&mut self, mut v: usize) -> usize {
        while self.parent[v] != v {
            self.parent[v] = self.parent[self.parent[v]];
            v = self.parent[v];
        }
        v
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }

    /// Whether `a` and `b` lie in one orbit.
    pub fn same(&mut self, a: usize, b: usize) -> bool {
        self.root(a) == self.root(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discover::refine::{GraphBuilder, Tolerance};

    const TIGHT: Tolerance = Tolerance {
        absolute: 1e-9,
        relative: 0.0,
    };

    /// Accepts the graph automorphisms that `accept` allows, counting leaves.
    struct Accept<F: Fn(&[usize]) -> bool> {
        accept: F,
        leaves: usize,
        budget: usize,
    }

    impl<F: Fn(&[usize]) -> bool> LeafTest for Accept<F> {
        type Found = ();
        type Error = ();

        fn test(&mut self, map: &[usize], identity: bool) -> Result<Vec<()>, ()> {
            self.leaves += 1;
            Ok(if !identity && (self.accept)(map) {
                vec![()]
            } else {
                Vec::new()
            })
        }

        fn exhausted(&self) -> bool {
            self.leaves >= self.budget
        }
    }

    /// An undirected cycle of `n` vertices (edges both ways, one colour).
    fn cycle(n: usize) -> Graph {
        let mut b = GraphBuilder::new(vec![0; n], vec![TIGHT]);
        for v in 0..n {
            b.edge(v, (v + 1) % n, vec![(0, 1.0)]);
            b.edge((v + 1) % n, v, vec![(0, 1.0)]);
        }
        b.build()
    }

    /// The size of the orbit of the neighbours `(0, 1)` under the maps: for a group of maps
    /// of a cycle, its order (such a map is fixed by where it sends two neighbours).
    fn pair_orbit<F>(gens: &[Generator<F>]) -> usize {
        let mut reached = std::collections::HashSet::new();
        let mut frontier = vec![(0usize, 1usize)];
        reached.insert((0, 1));
        while let Some((a, b)) = frontier.pop() {
            for g in gens {
                let next = (g.map[a], g.map[b]);
                if reached.insert(next) {
                    frontier.push(next);
                }
            }
        }
        reached.len()
    }

    #[test]
    fn the_automorphisms_of_a_hexagon_are_generated() {
        let g = cycle(6);
        let mut test = Accept {
            accept: |_: &[usize]| true,
            leaves: 0,
            budget: 1000,
        };
        let found = search(&g, &mut test, Vec::new(), 1000).unwrap();
        assert!(found.complete);
        assert!(found.generators.iter().all(|g2| g.is_automorphism(&g2.map)));
        // D6 has 12 elements: a map of the hexagon is fixed by the images of 0 and 1.
        assert_eq!(pair_orbit(&found.generators), 12);
        // Few leaves: one search per orbit representative, not one per element.
        assert!(test.leaves <= 4, "{} leaves", test.leaves);
    }

    #[test]
    fn the_leaf_test_decides_the_group() {
        // Only the rotations pass: C6, six elements, all moving 0 somewhere else.
        let rotation = |map: &[usize]| (map[1] + 6 - map[0]) % 6 == 1;
        let g = cycle(6);
        let mut test = Accept {
            accept: rotation,
            leaves: 0,
            budget: 1000,
        };
        let found = search(&g, &mut test, Vec::new(), 1000).unwrap();
        assert!(found.complete);
        assert!(found.generators.iter().all(|g| rotation(&g.map)));
        assert_eq!(pair_orbit(&found.generators), 6);
        // Nothing passes: no generator, the search still completes.
        let mut none = Accept {
            accept: |_: &[usize]| false,
            leaves: 0,
            budget: 1000,
        };
        let found = search(&g, &mut none, Vec::new(), 1000).unwrap();
        assert!(found.complete && found.generators.is_empty());
    }

    #[test]
    fn a_search_out_of_budget_says_it_is_incomplete() {
        let g = cycle(6);
        let mut test = Accept {
            accept: |_: &[usize]| false,
            leaves: 0,
            budget: 2,
        };
        let found = search(&g, &mut test, Vec::new(), 1000).unwrap();
        assert!(!found.complete);
        assert_eq!(test.leaves, 2);
    }

    #[test]
    fn a_search_out_of_refinements_says_it_is_incomplete() {
        let g = cycle(6);
        let mut test = Accept {
            accept: |_: &[usize]| true,
            leaves: 0,
            budget: 1000,
        };
        let found = search(&g, &mut test, Vec::new(), 1).unwrap();
        assert!(!found.complete);
        assert!(found.generators.len() <= 1);
    }

    #[test]
    fn orbits_join_what_the_maps_connect() {
        let gens = vec![Generator {
            map: vec![1, 0, 2, 4, 3],
            found: (),
        }];
        let mut orbits = Orbits::of(5, &gens);
        assert!(orbits.same(0, 1) && orbits.same(3, 4));
        assert!(!orbits.same(1, 2) && !orbits.same(2, 3));
    }
}
