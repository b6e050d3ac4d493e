//! The readable account of a [`Discovery`]: each generator and near miss described by
//! what it does to named entries.

use super::dynamics::{Number, Vector};
use super::{ActionTable, Discovery, Discrepancy, NearMiss, Part, Tables};
use crate::SignedPermutation;
use std::fmt::Write;
use std::ops::Range;

/// The names of the entries, for [`Discovery::report`]. Entries without a name are called
/// by their index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Names {
    /// One name per state entry (for MuJoCo: the joint of each `qpos` and `qvel` entry).
    pub state: Vec<String>,
    /// Parts of the state described on their own line, as `(title, entries)` (for
    /// MuJoCo: `qpos` and `qvel`); two parts on which a table does the same are described
    /// together.
    pub state_parts: Vec<(String, Range<usize>)>,
    /// One name per observation entry.
    pub observation: Vec<String>,
    /// One name per action (discrete) or action entry (box).
    pub action: Vec<String>,
}

impl Names {
    fn of(names: &[String], i: usize, what: &str) -> String {
        names
            .get(i)
            .filter(|n| !n.is_empty())
            .cloned()
            .unwrap_or_else(|| format!("{what} {i}"))
    }
}

/// What a signed permutation does to the named entries `range` (it maps `range` onto
/// itself): negated entries, exchanged pairs and longer cycles; `unchanged` when it moves
/// nothing.
fn describe(p: &SignedPermutation, range: Range<usize>, name: &dyn Fn(usize) -> String) -> String {
    let mut negated = Vec::new();
    let mut cycles = Vec::new();
    let mut seen = vec![false; p.len()];
    for start in range {
        if seen[start] {
            continue;
        }
        let mut cycle = vec![start];
        seen[start] = true;
        let mut i = p.perm().apply(start);
        while i != start {
            seen[i] = true;
            cycle.push(i);
            i = p.perm().apply(i);
        }
        let sign = |i: usize| p.signs()[i] < 0.0;
        match cycle.as_slice() {
            [i] if sign(*i) => negated.push(name(*i)),
            [_] => {}
            [a, b] if sign(*a) == sign(*b) => cycles.push(format!(
                "{} <-> {}{}",
                name(*a),
                name(*b),
                if sign(*a) { ", negated" } else { "" }
            )),
            _ => {
                // Entry i goes to the next with its sign: a -> -b means b becomes -a.
                let mut s = name(cycle[0]);
                for w in cycle.windows(2).chain(std::iter::once(
                    [cycle[cycle.len() - 1], cycle[0]].as_slice(),
                )) {
                    let minus = if sign(w[0]) { "-" } else { "" };
                    write!(s, " -> {minus}{}", name(w[1])).expect("a String");
                }
                cycles.push(s);
            }
        }
    }
    let mut parts = Vec::new();
    if !negated.is_empty() {
        parts.push(format!("negates {}", negated.join(", ")));
    }
    parts.extend(cycles);
    if parts.is_empty() {
        "unchanged".into()
    } else {
        parts.join("; ")
    }
}

/// Whether `p` maps `range` onto itself.
fn keeps(p: &SignedPermutation, range: &Range<usize>) -> bool {
    range.clone().all(|i| range.contains(&p.perm().apply(i)))
}

impl Names {
    /// The lines that describe `tables`, indented by `indent`.
    fn tables(&self, tables: &Tables, indent: &str) -> String {
        let mut out = String::new();
        let state_name = |i: usize| Names::of(&self.state, i, "state");
        let n = tables.state.len();
        let parts: Vec<(String, Range<usize>)> = if !self.state_parts.is_empty()
            && self
                .state_parts
                .iter()
                .all(|(_, r)| keeps(&tables.state, r))
        {
            self.state_parts.clone()
        } else {
            vec![("state".into(), 0..n)]
        };
        let mut lines: Vec<(Vec<String>, String)> = Vec::new();
        for (title, range) in parts {
            let text = describe(&tables.state, range, &state_name);
            match lines.iter_mut().find(|(_, t)| *t == text) {
                Some((titles, _)) => titles.push(title),
                None => lines.push((vec![title], text)),
            }
        }
        for (titles, text) in lines {
            writeln!(out, "{indent}{}: {text}", titles.join(" and ")).expect("a String");
        }
        let obs_name = |i: usize| Names::of(&self.observation, i, "entry");
        let p = tables.observation.len();
        writeln!(
            out,
            "{indent}observation: {}",
            describe(&tables.observation, 0..p, &obs_name)
        )
        .expect("a String");
        let action_name = |i: usize| Names::of(&self.action, i, "action");
        let action = match &tables.action {
            ActionTable::Discrete(perm) => {
                let signed = SignedPermutation::new(perm.clone(), vec![1.0; perm.len()]);
                describe(&signed, 0..perm.len(), &action_name)
            }
            ActionTable::Continuous(table) => describe(table, 0..table.len(), &action_name),
        };
        writeln!(out, "{indent}action: {action}").expect("a String");
        out
    }

    /// Where a discrepancy shows, in one sentence.
    fn discrepancy(&self, d: &Discrepancy) -> String {
        let what = match d.part {
            Part::State => format!(
                "next state entry {}",
                Names::of(&self.state, d.entry, "state")
            ),
            Part::Observation => format!(
                "observation entry {}",
                Names::of(&self.observation, d.entry, "entry")
            ),
            Part::Reward => "the reward".into(),
            Part::Terminated => "the termination".into(),
            Part::Truncated => "the truncation".into(),
        };
        let action = match &d.action {
            Some(a) => format!(", action {a}"),
            None => " (its observation)".into(),
        };
        format!(
            "{what}: {} from the moved state and action, {} expected; from state {}{action}",
            Number(d.moved),
            Number(d.expected),
            Vector(&d.state),
        )
    }

    fn near_miss(&self, k: usize, m: &NearMiss) -> String {
        let mut out = format!(
            "  near miss {} (max error {}; {} of a step's change):\n",
            k + 1,
            Number(m.max_error),
            Number(m.change_error)
        );
        out.push_str(&self.tables(&m.tables, "    "));
        if let Some(w) = &m.worst {
            writeln!(out, "    worst: {}", self.discrepancy(w)).expect("a String");
        }
        if let Some(f) = &m.first_flag_mismatch {
            writeln!(
                out,
                "    {} of the steps end on one side only, first {}",
                m.flag_mismatches,
                self.discrepancy(f)
            )
            .expect("a String");
        }
        out
    }
}

impl Discovery {
    /// A readable account: the probes, the group's order, each generator and near miss
    /// with what it does to the named entries, and what the result does not prove.
    pub fn report(&self, names: &Names) -> String {
        let mut out = String::new();
        writeln!(
            out,
            "Probed {} states with {} actions each ({} steps, {} candidates confirmed, {:.1} s); \
             tolerance {}, near {}.",
            self.probe_states,
            self.probe_actions,
            self.steps,
            self.confirmed,
            self.elapsed.as_secs_f64(),
            Number(self.tolerance),
            Number(self.near_limit),
        )
        .expect("a String");
        let k = self.generators.len();
        let group = match self.group() {
            Ok(closure) if closure.group().order() == 1 => "only the identity commutes.".into(),
            Ok(closure) => format!(
                "a group of order {}, generated by {k} symmetr{}:",
                closure.group().order(),
                if k == 1 { "y" } else { "ies" }
            ),
            Err(e) => format!("{k} symmetries that do not close into a group ({e}):"),
        };
        writeln!(out, "Exact: {group}").expect("a String");
        for (k, g) in self.generators.iter().enumerate() {
            writeln!(
                out,
                "  generator {} (max error {}):",
                k + 1,
                Number(g.max_error)
            )
            .expect("a String");
            out.push_str(&names.tables(&g.tables, "    "));
        }
        if self.near.is_empty() {
            writeln!(out, "Near misses: none.").expect("a String");
        } else {
            writeln!(out, "Near misses (never part of the exact group):").expect("a String");
            for (k, m) in self.near.iter().enumerate() {
                out.push_str(&names.near_miss(k, m));
            }
        }
        if !self.unexcited.is_empty() {
            let entries: Vec<String> = self
                .unexcited
                .iter()
                .map(|&i| Names::of(&names.observation, i, "entry"))
                .collect();
            writeln!(
                out,
                "Observation entries the same in every probe (mapped to themselves): {}.",
                entries.join(", ")
            )
            .expect("a String");
        }
        if !self.complete {
            writeln!(
                out,
                "The search stopped early (time or budget): the group may be larger."
            )
            .expect("a String");
        }
        out.push_str(
            "This is evidence on the probed states and actions, not a proof: confirm the tables \
             on the states that matter with check_symmetry.\n",
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::signed_from_gather;

    #[test]
    fn descriptions_name_negations_swaps_and_cycles() {
        let names: Vec<String> = ["a", "b", "c", "d", "e", "f"].map(String::from).to_vec();
        let name = |i: usize| names[i].clone();
        // a negated, b <-> c negated, d -> e -> f -> d, with f's image negated.
        let p =
            signed_from_gather(&[0, 2, 1, 5, 3, 4], &[-1.0, -1.0, -1.0, -1.0, 1.0, 1.0]).unwrap();
        assert_eq!(
            describe(&p, 0..6, &name),
            "negates a; b <-> c, negated; d -> e -> f -> -d"
        );
        let identity = SignedPermutation::identity(3);
        assert_eq!(describe(&identity, 0..3, &name), "unchanged");
        let swap = signed_from_gather(&[1, 0], &[1.0, 1.0]).unwrap();
        assert_eq!(describe(&swap, 0..2, &name), "a <-> b");
    }

    #[test]
    fn parts_that_move_alike_are_described_together() {
        let names = Names {
            state: ["slider", "hinge", "slider", "hinge"]
                .map(String::from)
                .to_vec(),
            state_parts: vec![("qpos".into(), 0..2), ("qvel".into(), 2..4)],
            observation: Vec::new(),
            action: vec!["motor".into()],
        };
        let tables = Tables {
            state: signed_from_gather(&[0, 1, 2, 3], &[-1.0; 4]).unwrap(),
            observation: signed_from_gather(&[1, 0], &[1.0, 1.0]).unwrap(),
            action: ActionTable::Continuous(signed_from_gather(&[0], &[-1.0]).unwrap()),
        };
        assert_eq!(
            names.tables(&tables, ""),
            "qpos and qvel: negates slider, hinge\nobservation: entry 0 <-> entry 1\n\
             action: negates motor\n"
        );
    }
}
