//! The report of a replay, shared by the Gymnasium ([`super::gymnasium::replay`]) and the
//! uavSim replays: how many episodes and steps were replayed, and every value that
//! differs from the trace.

use std::fmt;

/// A recorded value that the environment does not reproduce.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// The line of the episode in the trace, from 1.
    pub line: usize,
    /// What names the episode besides its line (the map of a uavSim episode).
    pub episode: Option<String>,
    /// The step: for Gymnasium traces from 1 (0 after the reset); for uavSim traces from
    /// 0, `None` for the init or the final block.
    pub step: Option<usize>,
    /// The field, as the trace names it (`state[2]`, `reward`, `final.budget`).
    pub field: String,
    /// The recorded value.
    pub expected: String,
    /// The value the environment produced.
    pub found: String,
}

impl fmt::Display for Mismatch {
    /// `line L (map): step S: field F: expected E, got G`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}", self.line)?;
        if let Some(episode) = &self.episode {
            write!(f, " ({episode})")?;
        }
        match self.step {
            Some(step) => write!(f, ": step {step}")?,
            None => write!(f, ": episode")?,
        }
        write!(
            f,
            ": field {}: expected {}, got {}",
            self.field, self.expected, self.found
        )
    }
}

/// The result of a replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Report {
    /// Episodes replayed.
    pub episodes: usize,
    /// Steps replayed.
    pub steps: usize,
    /// The values that differ (the uavSim replay keeps the first of each episode).
    pub mismatches: Vec<Mismatch>,
}

impl Report {
    /// Adds the counts and mismatches of `other` (the replay of another file).
    pub fn absorb(&mut self, other: Report) {
        self.episodes += other.episodes;
        self.steps += other.steps;
        self.mismatches.extend(other.mismatches);
    }
}

impl fmt::Display for Report {
    /// `replay: N episodes, M steps, K mismatches`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "replay: {} episodes, {} steps, {} mismatches",
            self.episodes,
            self.steps,
            self.mismatches.len()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mismatch_names_its_line_episode_step_and_field() {
        let mut m = Mismatch {
            line: 3,
            episode: Some("manhattan32".into()),
            step: Some(7),
            field: "budget".into(),
            expected: "40".into(),
            found: "39".into(),
        };
        assert_eq!(
            m.to_string(),
            "line 3 (manhattan32): step 7: field budget: expected 40, got 39"
        );
        (m.episode, m.step) = (None, None);
        assert_eq!(
            m.to_string(),
            "line 3: episode: field budget: expected 40, got 39"
        );
        let mut total = Report::default();
        total.absorb(Report {
            episodes: 2,
            steps: 10,
            mismatches: vec![m],
        });
        assert_eq!(
            total.to_string(),
            "replay: 2 episodes, 10 steps, 1 mismatches"
        );
    }
}
