//! Workers as threads of one process, exchanging through shared memory.

use super::{WorkerError, Workers};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// One of `count` workers in one process: [`Threads::team`] makes them, one per thread
/// (each is `Send`). A worker that is dropped (its thread returned or panicked) stops the
/// team: the others' next exchange fails with [`WorkerError::Stopped`].
#[derive(Debug)]
pub struct Threads {
    rank: usize,
    count: usize,
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    state: Mutex<Round>,
    changed: Condvar,
}

/// The exchange under way: what each worker gave, and the last complete round.
#[derive(Debug)]
struct Round {
    deposits: Vec<Option<Vec<u8>>>,
    /// Rounds completed.
    generation: u64,
    /// The last completed round's parts, in rank order.
    published: Arc<Vec<Vec<u8>>>,
    stopped: bool,
}

impl Threads {
    /// `count` workers that exchange with each other, in rank order.
    ///
    /// # Panics
    /// When `count` is 0.
    pub fn team(count: usize) -> Vec<Threads> {
        assert!(count > 0, "a team needs at least one worker");
        let shared = Arc::new(Shared {
            state: Mutex::new(Round {
                deposits: vec![None; count],
                generation: 0,
                published: Arc::new(Vec::new()),
                stopped: false,
            }),
            changed: Condvar::new(),
        });
        (0..count)
            .map(|rank| Threads {
                rank,
                count,
                shared: Arc::clone(&shared),
            })
            .collect()
    }

    fn lock(&self) -> MutexGuard<'_, Round> {
        // A worker that panicked while holding the lock leaves a consistent state (every
        // change under the lock is a single assignment), so its poison is ignored.
        self.shared
            .state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn stopped(&self) -> WorkerError {
        WorkerError::Stopped {
            rank: self.rank,
            count: self.count,
        }
    }
}

impl Workers for Threads {
    fn rank(&self) -> usize {
        self.rank
    }

    fn count(&self) -> usize {
        self.count
    }

    fn gather(&mut self, bytes: &[u8]) -> Result<Vec<Vec<u8>>, WorkerError> {
        let mut round = self.lock();
        if round.stopped {
            return Err(self.stopped());
        }
        let generation = round.generation;
        round.deposits[self.rank] = Some(bytes.to_vec());
        if round.deposits.iter().all(Option::is_some) {
            let parts = round.deposits.iter_mut().map(|d| d.take().unwrap());
            round.published = Arc::new(parts.collect());
            round.generation += 1;
            self.shared.changed.notify_all();
            return Ok(round.published.to_vec());
        }
        // The next round cannot complete before this worker has read this one (it needs
        // this worker's deposit), so `published` is this round's when the generation moves.
        loop {
            round = self
                .shared
                .changed
                .wait(round)
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            if round.generation != generation {
                return Ok(round.published.to_vec());
            }
            if round.stopped {
                return Err(self.stopped());
            }
        }
    }
}

impl Drop for Threads {
    fn drop(&mut self) {
        self.lock().stopped = true;
        self.shared.changed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_worker_gets_every_part_in_rank_order_round_after_round() {
        let handles: Vec<_> = Threads::team(3)
            .into_iter()
            .map(|mut w| {
                std::thread::spawn(move || {
                    let mut seen = Vec::new();
                    for round in 0..50u8 {
                        seen.push(w.gather(&[w.rank() as u8, round]).unwrap());
                        let mut v = [w.rank() as f32, 1.0];
                        w.sum_f32(&mut v).unwrap();
                        assert_eq!(v, [3.0, 3.0]);
                    }
                    seen
                })
            })
            .collect();
        for h in handles {
            for (round, parts) in h.join().unwrap().into_iter().enumerate() {
                let expected: Vec<Vec<u8>> = (0..3).map(|r| vec![r, round as u8]).collect();
                assert_eq!(parts, expected);
            }
        }
    }

    #[test]
    fn a_stopped_worker_stops_the_others() {
        let mut team = Threads::team(2);
        let mut survivor = team.pop().unwrap();
        let waiting = std::thread::spawn(move || survivor.gather(&[1]));
        drop(team); // worker 0 stops without exchanging
        let err = waiting.join().unwrap().unwrap_err();
        assert_eq!(err, WorkerError::Stopped { rank: 1, count: 2 });
    }
}
