//! The anchor's responses split into the parts a symmetry maps predictably, and the
//! labelled graph the search refines.
//!
//! Let `(P, Q)` be a symmetry that fixes the anchor `s0` and its actions: `P` sends state
//! entry `i` to `π(i)` with sign `σ_i`, `Q` sends discrete action `α` to `ρ(α)` (or box
//! entry `k` to `ρ(k)` with sign `τ_k`). Raising entry `j` of the anchor by `δ` then
//! corresponds to moving entry `π(j)` by `σ_j δ`, so the responses
//! `D±_j = f(s0 ± δ e_j, α) - f(s0, α)` obey
//!
//! - odd part `(D+ - D-)/2`: `odd_{π j, ρ α}[π i] = σ_i σ_j odd_{j, α}[i]`;
//! - even part `(D+ + D-)/2`: `even_{π j, ρ α}[π i] = σ_i even_{j, α}[i]`;
//!
//! and the rewards' odd part picks up `σ_j`, their even part nothing. The magnitudes are
//! therefore labels that every such symmetry keeps: of edges `j -> i` (averaged over the
//! discrete actions, which `ρ` only reorders) and of vertices. The signs are solved for
//! once a candidate's permutations are known ([`signs`](super::signs)).

use super::probes::Anchor;
use super::refine::{Graph, GraphBuilder, Label, Tolerance};

/// The parts of the responses to one perturbed entry, for one anchor action.
pub(crate) struct Response {
    /// The odd part of the next state's change.
    pub odd: Vec<f64>,
    /// The even part of the next state's change.
    pub even: Vec<f64>,
    /// The odd part of the reward's change.
    pub reward_odd: f64,
    /// The even part of the reward's change.
    pub reward_even: f64,
    /// Termination and truncation after raising, then after lowering the entry.
    pub flags: [(bool, bool); 2],
}

/// The anchor's data in the form the symmetries act on.
pub(crate) struct Responses {
    /// The anchor state.
    pub anchor: Vec<f64>,
    /// `sources[u][α]`: the response to perturbing state entry `u` (`u < n`) or box action
    /// entry `u - n`, with anchor action `α`.
    pub sources: Vec<Vec<Response>>,
    /// The change of the state in a step from the anchor, per anchor action.
    pub base_change: Vec<Vec<f64>>,
    /// The reward of a step from the anchor, per anchor action.
    pub base_reward: Vec<f64>,
    /// Termination and truncation of a step from the anchor, per anchor action.
    pub base_flags: Vec<(bool, bool)>,
    /// Whether the actions are discrete (then the action vertices are the anchor actions;
    /// else they are the box entries, sources `n..`).
    pub discrete: bool,
}

impl Responses {
    /// Splits the anchor's steps into odd and even parts.
    pub fn of(anchor: &Anchor) -> Self {
        let part = |up: &super::Step, down: &super::Step, base: &super::Step| {
            let change = |s: &super::Step| -> Vec<f64> {
                s.state
                    .iter()
                    .zip(&base.state)
                    .map(|(a, b)| a - b)
                    .collect()
            };
            let (u, d) = (change(up), change(down));
            let (ru, rd) = (up.reward - base.reward, down.reward - base.reward);
            Response {
                odd: u.iter().zip(&d).map(|(a, b)| (a - b) / 2.0).collect(),
                even: u.iter().zip(&d).map(|(a, b)| (a + b) / 2.0).collect(),
                reward_odd: (ru - rd) / 2.0,
                reward_even: (ru + rd) / 2.0,
                flags: [
                    (up.terminated, up.truncated),
                    (down.terminated, down.truncated),
                ],
            }
        };
        let mut sources: Vec<Vec<Response>> = anchor
            .state_responses
            .iter()
            .map(|[up, down]| {
                up.iter()
                    .zip(down)
                    .zip(&anchor.base)
                    .map(|((u, d), b)| part(u, d, b))
                    .collect()
            })
            .collect();
        for [up, down] in &anchor.action_responses {
            sources.push(vec![part(up, down, &anchor.base[0])]);
        }
        Responses {
            sources,
            base_change: anchor
                .base
                .iter()
                .map(|s| {
                    s.state
                        .iter()
                        .zip(&anchor.state)
                        .map(|(a, b)| a - b)
                        .collect()
                })
                .collect(),
            base_reward: anchor.base.iter().map(|s| s.reward).collect(),
            base_flags: anchor
                .base
                .iter()
                .map(|s| (s.terminated, s.truncated))
                .collect(),
            discrete: anchor.action_responses.is_empty(),
            anchor: anchor.state.clone(),
        }
    }

    /// The number of state entries.
    pub fn state_len(&self) -> usize {
        self.anchor.len()
    }

    /// The number of action vertices: discrete actions or box entries.
    pub fn action_len(&self) -> usize {
        if self.discrete {
            self.base_reward.len()
        } else {
            self.sources.len() - self.state_len()
        }
    }

    /// The labelled graph on state entries (vertices `0..n`) and action vertices
    /// (`n..`), state values compared with `state`, rewards with `reward`.
    pub fn graph(&self, state: Tolerance, reward: Tolerance) -> Graph {
        let exact = Tolerance {
            absolute: 0.5,
            relative: 0.0,
        };
        // The kinds of labels, each compared with its tolerance.
        const ANCHOR: usize = 0;
        const ODD: usize = 1;
        const EVEN: usize = 2;
        const ODD_RMS: usize = 3;
        const EVEN_RMS: usize = 4;
        const DIAGONAL: usize = 5;
        const REWARD_ODD: usize = 6;
        const REWARD_EVEN: usize = 7;
        const REWARD_ODD_RMS: usize = 8;
        const REWARD_EVEN_RMS: usize = 9;
        const FLAGS: usize = 10;
        const BASE_CHANGE: usize = 11;
        const BASE_REWARD: usize = 12;
        let kinds = vec![
            state, state, state, state, state, state, reward, reward, reward, reward, exact, state,
            reward,
        ];
        let n = self.state_len();
        let m = self.action_len();
        let vertex_kind = (0..n + m).map(|v| u32::from(v >= n)).collect();
        let mut b = GraphBuilder::new(vertex_kind, kinds);
        for i in 0..n {
            b.label(i, (ANCHOR, self.anchor[i].abs()));
        }
        for (u, responses) in self.sources.iter().enumerate() {
            let count = responses.len() as f64;
            let mean = |f: &dyn Fn(&Response) -> f64| responses.iter().map(f).sum::<f64>() / count;
            let rms = |f: &dyn Fn(&Response) -> f64| mean(&|r: &Response| f(r) * f(r)).sqrt();
            for i in 0..n {
                let mut labels: Vec<Label> = vec![
                    (ODD, mean(&|r| r.odd[i]).abs()),
                    (EVEN, mean(&|r| r.even[i]).abs()),
                ];
                if self.discrete {
                    labels.push((ODD_RMS, rms(&|r| r.odd[i])));
                    labels.push((EVEN_RMS, rms(&|r| r.even[i])));
                }
                b.edge(u, i, labels);
            }
            if u < n {
                b.label(u, (DIAGONAL, mean(&|r| r.odd[u])));
            }
            b.label(u, (REWARD_ODD, mean(&|r| r.reward_odd).abs()));
            b.label(u, (REWARD_EVEN, mean(&|r| r.reward_even)));
            if self.discrete {
                b.label(u, (REWARD_ODD_RMS, rms(&|r| r.reward_odd)));
                b.label(u, (REWARD_EVEN_RMS, rms(&|r| r.reward_even)));
            }
            // How often raising and lowering end the episode (either one, both).
            let either = |r: &Response, which: fn((bool, bool)) -> bool| {
                u8::from(which(r.flags[0])) + u8::from(which(r.flags[1]))
            };
            for which in [|f: (bool, bool)| f.0, |f: (bool, bool)| f.1] {
                for level in 1..=2u8 {
                    let count = responses
                        .iter()
                        .filter(|r| either(r, which) >= level)
                        .count();
                    b.label(u, (FLAGS, count as f64));
                }
            }
        }
        if !self.discrete {
            for (i, d) in self.base_change[0].iter().enumerate() {
                b.label(i, (BASE_CHANGE, d.abs()));
            }
        } else {
            for (alpha, change) in self.base_change.iter().enumerate() {
                let v = n + alpha;
                for (i, d) in change.iter().enumerate() {
                    b.edge(v, i, vec![(BASE_CHANGE, d.abs())]);
                }
                b.label(v, (BASE_REWARD, self.base_reward[alpha]));
                let (t, c) = self.base_flags[alpha];
                b.label(v, (FLAGS, f64::from(u8::from(t) + 2 * u8::from(c))));
            }
        }
        b.build()
    }
}
