//! Colour refinement of a graph whose vertices and edges carry real-valued labels.
//!
//! The labels are first sorted into classes: two values that agree within a [`Tolerance`]
//! always share a class (single linkage, so a chain of close values shares one too). From
//! then on everything is exact: a vertex's colour is its class labels, and each round splits
//! the colours by the multiset of (edge class, neighbour colour) pairs along out- and
//! in-edges, as colour refinement for graph isomorphism does. A bijection of the vertices
//! that maps every label to one within the tolerance maps the refined colouring onto itself.

use std::collections::HashMap;

/// When two values agree: `|x - y| <= absolute + relative * min(|x|, |y|)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Tolerance {
    /// The part that does not scale with the values.
    pub absolute: f64,
    /// The part relative to the smaller magnitude.
    pub relative: f64,
}

impl Tolerance {
    /// Whether `x` and `y` agree.
    pub fn matches(&self, x: f64, y: f64) -> bool {
        (x - y).abs() <= self.absolute + self.relative * x.abs().min(y.abs())
    }
}

/// The classes of `values` (zero included as a value of its own): sorted, a value joins
/// its predecessor's class when the two agree. Returns each value's class and the class of
/// zero; classes are numbered in increasing order of value.
pub(crate) fn classes(values: &[f64], tol: Tolerance) -> (Vec<u32>, u32) {
    let mut order: Vec<usize> = (0..=values.len()).collect();
    let value = |i: usize| if i == values.len() { 0.0 } else { values[i] };
    order.sort_by(|&a, &b| value(a).total_cmp(&value(b)));
    let mut class = vec![0u32; values.len() + 1];
    let mut current = 0u32;
    for w in 0..order.len() {
        if w > 0 && !tol.matches(value(order[w - 1]), value(order[w])) {
            current += 1;
        }
        class[order[w]] = current;
    }
    let zero = class[values.len()];
    class.pop();
    (class, zero)
}

/// A label of a vertex or an edge: its kind (values of different kinds are never compared)
/// and its value.
pub(crate) type Label = (usize, f64);

/// Collects labelled vertices and edges before their labels are sorted into classes.
pub(crate) struct GraphBuilder {
    kinds: Vec<Tolerance>,
    vertex_kind: Vec<u32>,
    vertex_labels: Vec<Vec<Label>>,
    edges: Vec<(usize, usize, Vec<Label>)>,
}

impl GraphBuilder {
    /// A graph with vertices of the given kinds (a vertex maps only to vertices of its
    /// kind) and labels of `kinds.len()` kinds, each compared with its tolerance.
    pub fn new(vertex_kind: Vec<u32>, kinds: Vec<Tolerance>) -> Self {
        let n = vertex_kind.len();
        GraphBuilder {
            kinds,
            vertex_kind,
            vertex_labels: vec![Vec::new(); n],
            edges: Vec::new(),
        }
    }

    /// Labels vertex `v`.
    pub fn label(&mut self, v: usize, label: Label) {
        self.vertex_labels[v].push(label);
    }

    /// An edge from `source` to `target` with its labels; dropped when they are all zero.
    pub fn edge(&mut self, source: usize, target: usize, labels: Vec<Label>) {
        self.edges.push((source, target, labels));
    }

    /// The graph, its labels sorted into classes.
    pub fn build(self) -> Graph {
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); self.kinds.len()];
        let vertex_labels = self.vertex_labels.iter().flatten();
        let edge_labels = self.edges.iter().flat_map(|(_, _, labels)| labels);
        for &(kind, x) in vertex_labels.chain(edge_labels) {
            values[kind].push(x);
        }
        let classified: Vec<(Vec<u32>, u32)> = values
            .iter()
            .zip(&self.kinds)
            .map(|(v, &tol)| classes(v, tol))
            .collect();
        let mut next = vec![0usize; self.kinds.len()];
        let mut class_of = |kind: usize| {
            let c = classified[kind].0[next[kind]];
            next[kind] += 1;
            (c, c == classified[kind].1)
        };
        let vertex_keys: Vec<(u32, Vec<(usize, u32)>)> = self
            .vertex_labels
            .iter()
            .zip(&self.vertex_kind)
            .map(|(labels, &kind)| {
                let classes = labels.iter().map(|&(k, _)| (k, class_of(k).0)).collect();
                (kind, classes)
            })
            .collect();
        let mut edge_keys = Vec::new();
        for (source, target, labels) in &self.edges {
            let key: Vec<(usize, u32)> = labels
                .iter()
                .filter_map(|&(k, _)| {
                    let (c, zero) = class_of(k);
                    (!zero).then_some((k, c))
                })
                .collect();
            if !key.is_empty() {
                edge_keys.push((*source, *target, key));
            }
        }
        let initial = ranks(&vertex_keys);
        let edge_colours = ranks(&edge_keys.iter().map(|(_, _, k)| k).collect::<Vec<_>>());
        let n = self.vertex_kind.len();
        let mut out = vec![Vec::new(); n];
        let mut inc = vec![Vec::new(); n];
        for ((source, target, _), colour) in edge_keys.iter().zip(edge_colours) {
            out[*source].push((*target, colour));
            inc[*target].push((*source, colour));
        }
        Graph { initial, out, inc }
    }
}

/// Each key's rank among the distinct keys, in sorted order.
fn ranks<K: Ord + Clone>(keys: &[K]) -> Vec<u32> {
    let mut sorted: Vec<K> = keys.to_vec();
    sorted.sort();
    sorted.dedup();
    keys.iter()
        .map(|k| sorted.binary_search(k).expect("a key of the list") as u32)
        .collect()
}

/// A graph with coloured vertices and edges.
#[derive(Clone, Debug)]
pub(crate) struct Graph {
    initial: Vec<u32>,
    out: Vec<Vec<(usize, u32)>>,
    inc: Vec<Vec<(usize, u32)>>,
}

impl Graph {
    /// The number of vertices.
    pub fn len(&self) -> usize {
        self.initial.len()
    }

    /// The colours before refinement.
    pub fn initial(&self) -> &[u32] {
        &self.initial
    }

    /// Whether `map` (vertex `v` to `map[v]`) keeps every vertex colour and every edge
    /// with its colour.
    pub fn is_automorphism(&self, map: &[usize]) -> bool {
        let keeps_vertices = (0..self.len()).all(|v| self.initial[v] == self.initial[map[v]]);
        keeps_vertices
            && (0..self.len()).all(|v| {
                let mut image: Vec<(usize, u32)> =
                    self.out[v].iter().map(|&(t, c)| (map[t], c)).collect();
                let mut there = self.out[map[v]].clone();
                image.sort_unstable();
                there.sort_unstable();
                image == there
            })
    }

    /// Refines the colourings of `sides` together (one signature gives one colour on
    /// every side) until no colour splits. Returns `false`, leaving the sides partly
    /// refined, as soon as two sides have different numbers of vertices of some colour:
    /// then no colour-preserving bijection maps one onto the other.
    pub fn refine(&self, sides: &mut [Vec<u32>]) -> bool {
        if !same_histograms(sides) {
            return false;
        }
        let mut count = distinct(&sides[0]);
        loop {
            let signatures: Vec<Vec<Signature>> = sides
                .iter()
                .map(|colours| {
                    (0..self.len())
                        .map(|v| self.signature(colours, v))
                        .collect()
                })
                .collect();
            let mut all: Vec<&Signature> = signatures.iter().flatten().collect();
            all.sort();
            all.dedup();
            let index: HashMap<&Signature, u32> = all
                .iter()
                .enumerate()
                .map(|(i, s)| (*s, i as u32))
                .collect();
            for (colours, sigs) in sides.iter_mut().zip(&signatures) {
                for (c, s) in colours.iter_mut().zip(sigs) {
                    *c = index[s];
                }
            }
            if !same_histograms(sides) {
                return false;
            }
            let now = distinct(&sides[0]);
            if now == count {
                return true;
            }
            count = now;
        }
    }

    fn signature(&self, colours: &[u32], v: usize) -> Signature {
        let mut out: Vec<(u32, u32)> = self.out[v].iter().map(|&(t, c)| (c, colours[t])).collect();
        let mut inc: Vec<(u32, u32)> = self.inc[v].iter().map(|&(s, c)| (c, colours[s])).collect();
        out.sort_unstable();
        inc.sort_unstable();
        (colours[v], out, inc)
    }
}

/// A vertex's colour and the sorted (edge colour, neighbour colour) pairs of its out- and
/// in-edges.
type Signature = (u32, Vec<(u32, u32)>, Vec<(u32, u32)>);

fn distinct(colours: &[u32]) -> usize {
    let mut c = colours.to_vec();
    c.sort_unstable();
    c.dedup();
    c.len()
}

fn same_histograms(sides: &[Vec<u32>]) -> bool {
    let histogram = |colours: &Vec<u32>| {
        let mut c = colours.clone();
        c.sort_unstable();
        c
    };
    let first = histogram(&sides[0]);
    sides[1..].iter().all(|s| histogram(s) == first)
}

/// `colours` with vertex `v` given a colour of its own (one more than the largest), the
/// same on every side that individualizes its vertex of that cell.
pub(crate) fn individualize(colours: &[u32], v: usize) -> Vec<u32> {
    let mut c = colours.to_vec();
    c[v] = colours.iter().max().map_or(0, |m| m + 1);
    c
}

/// The smallest colour held by more than one vertex, if any.
pub(crate) fn first_open_cell(colours: &[u32]) -> Option<u32> {
    let mut c = colours.to_vec();
    c.sort_unstable();
    c.windows(2).find(|w| w[0] == w[1]).map(|w| w[0])
}

/// The vertices of colour `cell`, in increasing order.
pub(crate) fn cell(colours: &[u32], cell: u32) -> Vec<usize> {
    (0..colours.len()).filter(|&v| colours[v] == cell).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIGHT: Tolerance = Tolerance {
        absolute: 1e-9,
        relative: 0.0,
    };

    #[test]
    fn close_values_share_a_class_and_zero_has_its_own() {
        let (c, zero) = classes(&[1.0, 1.0 + 1e-12, 2.0, 1e-12, -3.0], TIGHT);
        assert_eq!(c[0], c[1]);
        assert_ne!(c[0], c[2]);
        assert_eq!(c[3], zero);
        assert!(c[4] < zero && zero < c[0] && c[0] < c[2]);
        // A chain of close values is one class (single linkage), however long.
        let chain: Vec<f64> = (1..=10).map(|i| i as f64 * 0.9e-9).collect();
        let (c, zero) = classes(&chain, TIGHT);
        assert!(c.iter().all(|&x| x == zero));
        let relative = Tolerance {
            absolute: 0.0,
            relative: 0.05,
        };
        let (c, _) = classes(&[1.0, 1.04, 1.2], relative);
        assert_eq!(c[0], c[1]);
        assert_ne!(c[1], c[2]);
    }

    /// A directed cycle 0 -> 1 -> 2 -> 0 and a vertex 3 with an edge to 0.
    fn cycle_with_tail() -> Graph {
        let mut b = GraphBuilder::new(vec![0; 4], vec![TIGHT]);
        for (s, t) in [(0, 1), (1, 2), (2, 0), (3, 0)] {
            b.edge(s, t, vec![(0, 1.0)]);
        }
        b.build()
    }

    #[test]
    fn refinement_separates_what_the_edges_tell_apart() {
        let g = cycle_with_tail();
        let mut sides = vec![g.initial().to_vec()];
        assert!(g.refine(&mut sides));
        let c = &sides[0];
        // 3 has no in-edge, 0 has two, 2 points at 0, 1 is pointed at by 0.
        assert_eq!(distinct(c), 4);
        assert!(g.is_automorphism(&[0, 1, 2, 3]));
        assert!(!g.is_automorphism(&[1, 2, 0, 3]));
    }

    #[test]
    fn refinement_of_two_sides_fails_when_they_cannot_correspond() {
        // A 4-cycle of one edge colour: every vertex alike; individualizing a vertex on
        // each side gives matching colourings.
        let mut b = GraphBuilder::new(vec![0; 4], vec![TIGHT]);
        for (s, t) in [(0, 1), (1, 2), (2, 3), (3, 0)] {
            b.edge(s, t, vec![(0, 2.0)]);
        }
        let g = b.build();
        let mut root = vec![g.initial().to_vec()];
        assert!(g.refine(&mut root));
        assert_eq!(first_open_cell(&root[0]), Some(0));
        let mut pair = vec![individualize(&root[0], 0), individualize(&root[0], 2)];
        assert!(g.refine(&mut pair));
        assert_eq!(distinct(&pair[0]), 4);
        assert!(first_open_cell(&pair[0]).is_none());
        // The rotation by two maps 0 to 2, and the colourings say so.
        let map: Vec<usize> = (0..4)
            .map(|v| (0..4).find(|&u| pair[1][u] == pair[0][v]).unwrap())
            .collect();
        assert_eq!(map, [2, 3, 0, 1]);
        assert!(g.is_automorphism(&map));
        // With the tail graph, vertex 3 (no in-edge) cannot correspond to vertex 0.
        let g = cycle_with_tail();
        let mut pair = vec![individualize(g.initial(), 3), individualize(g.initial(), 0)];
        assert!(!g.refine(&mut pair));
    }

    #[test]
    fn edges_whose_labels_are_all_zero_are_dropped_and_kinds_differ() {
        let mut b = GraphBuilder::new(vec![0, 0, 1], vec![TIGHT, TIGHT]);
        b.edge(0, 1, vec![(0, 0.0), (1, 1e-12)]);
        b.label(0, (1, 5.0));
        b.label(1, (1, 5.0));
        b.label(2, (1, 5.0));
        let g = b.build();
        assert!(g.out.iter().all(Vec::is_empty));
        // Vertices 0 and 1 are alike; 2 is of another kind.
        assert_eq!(g.initial()[0], g.initial()[1]);
        assert_ne!(g.initial()[0], g.initial()[2]);
        assert_eq!(cell(g.initial(), g.initial()[0]), [0, 1]);
    }
}
