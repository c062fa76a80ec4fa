//! Catch queries: states whose answer the task's goal decides, mixed among a session's queries
//! at the study's rate to check that a person judges with care. This is the experimenter's
//! side, like the report: it reads the goal, and neither a catch query nor its answer ever
//! reaches the learner.
//!
//! The pool of a session: the end of its demonstration (the goal holds: accept), its start
//! and each of the task's test layouts in which the goal clearly fails (not even its lenient
//! variant holds: reject). The test layouts are the same for every participant, so the
//! report can measure agreement across people on them.
//!
//! Where they stand is a [`Schedule`], drawn from the session's seed: the same session shows
//! its catch queries at the same places after a restart.

use gem_learn::oracle::Answer;
use rand::seq::index::sample;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use watchmove::{Demonstration, Goal, Scenario, State};

/// The random stream of a session's schedule, apart from every stream of its learner's.
const SCHEDULE_STREAM: u64 = 0x6361_7463_6865_7321;

/// A state of the pool and the answer the task's goal gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct CatchItem {
    /// Which state it is, as the report names it: `demonstration end`, `test layout 2`, ….
    pub name: String,
    /// The state.
    pub state: State,
    /// What the goal says: accept or reject.
    pub expected: Answer,
}

/// The catch states of a session with demonstration `demo`, judged by `goal`.
pub fn pool(scenario: &Scenario, goal: &Goal, demo: &Demonstration) -> Vec<CatchItem> {
    let mut items = Vec::new();
    let end = demo.last();
    if goal.holds(end) && goal.holds_lenient(end) {
        items.push(CatchItem {
            name: "demonstration end".into(),
            state: end.clone(),
            expected: Answer::Accept,
        });
    }
    let clearly_not = |state: &State| !goal.holds(state) && !goal.holds_lenient(state);
    if let Some(start) = demo.states.first().filter(|s| clearly_not(s)) {
        items.push(CatchItem {
            name: "demonstration start".into(),
            state: start.clone(),
            expected: Answer::Reject,
        });
    }
    for (i, layout) in scenario.tests.iter().enumerate() {
        if clearly_not(layout) {
            items.push(CatchItem {
                name: format!("test layout {i}"),
                state: layout.clone(),
                expected: Answer::Reject,
            });
        }
    }
    items
}

/// What stands at a place among a session's queries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// The learner's query of this iteration (from 0).
    Query(usize),
    /// A catch query showing this pool item, asked once `before` answers are in effect.
    Catch {
        /// The pool item.
        item: usize,
        /// The learner's iteration it comes before.
        before: usize,
    },
}

/// Where a session's catch queries stand: places among everything the session shows (its
/// queries and its catch queries, counted from 0), never first or last.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schedule {
    /// The places of the catch queries, ascending, each with its pool item.
    catches: Vec<(usize, usize)>,
    /// The learner's queries.
    queries: usize,
}

impl Schedule {
    /// The schedule of a session of `queries` queries with seed `seed`: `rate` of what it
    /// shows are catch queries (rounded; none with an empty pool or a single query), their
    /// items taken from a pool of `pool` in a shuffled order, each once before any again.
    pub fn new(seed: u64, queries: usize, rate: f64, pool: usize) -> Schedule {
        let wanted = if pool == 0 || queries < 2 || !(rate > 0.0 && rate < 1.0) {
            0
        } else {
            (queries as f64 * rate / (1.0 - rate)).round() as usize
        };
        let count = wanted.min(queries - 1);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SCHEDULE_STREAM);
        let total = queries + count;
        // Places 1 ..= total - 2: never before the first query nor after the last.
        let mut places: Vec<usize> = if count == 0 {
            Vec::new()
        } else {
            sample(&mut rng, total - 2, count)
                .into_iter()
                .map(|p| p + 1)
                .collect()
        };
        places.sort_unstable();
        let mut order: Vec<usize> = Vec::new();
        let items = places
            .iter()
            .map(|&place| {
                if order.is_empty() {
                    order = (0..pool).collect();
                    order.shuffle(&mut rng);
                }
                (place, order.pop().expect("a refilled order"))
            })
            .collect();
        Schedule {
            catches: items,
            queries,
        }
    }

    /// Everything the session shows: its queries and its catch queries.
    pub fn total(&self) -> usize {
        self.queries + self.catches.len()
    }

    /// What stands at `place`, if anything.
    pub fn at(&self, place: usize) -> Option<Slot> {
        if place >= self.total() {
            return None;
        }
        let before = self.catches.iter().take_while(|(p, _)| *p < place).count();
        match self.catches.get(before) {
            Some(&(p, item)) if p == place => Some(Slot::Catch {
                item,
                before: place - before,
            }),
            _ => Some(Slot::Query(place - before)),
        }
    }

    /// The place of the learner's query of `iteration`.
    pub fn place_of_query(&self, iteration: usize) -> usize {
        let mut place = iteration;
        for &(p, _) in &self.catches {
            if p <= place {
                place += 1;
            }
        }
        place
    }

    /// The catch queries asked once `answers` answers are in effect: (place, item), in order.
    pub fn catches_before(&self, answers: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.catches
            .iter()
            .enumerate()
            .filter(move |(k, (p, _))| p - k == answers)
            .map(|(_, &c)| c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_the_share_of_catch_queries_among_all_shown() {
        let schedule = Schedule::new(7, 27, 0.1, 5);
        assert_eq!(schedule.catches.len(), 3);
        assert_eq!(schedule.total(), 30);
        assert_eq!(Schedule::new(7, 30, 0.0, 5).catches.len(), 0);
        assert_eq!(Schedule::new(7, 30, 0.5, 0).catches.len(), 0, "no pool");
        assert_eq!(Schedule::new(7, 1, 0.5, 3).catches.len(), 0, "one query");
        assert_eq!(
            Schedule::new(7, 3, 0.9, 3).catches.len(),
            2,
            "at most one fewer"
        );
    }

    #[test]
    fn places_number_everything_shown_once_and_never_first_or_last() {
        for seed in 0..20 {
            let schedule = Schedule::new(seed, 12, 0.3, 4);
            let slots: Vec<Slot> = (0..schedule.total())
                .map(|p| schedule.at(p).expect("a slot"))
                .collect();
            assert_eq!(slots[0], Slot::Query(0));
            assert_eq!(*slots.last().expect("last"), Slot::Query(11));
            let queries: Vec<usize> = slots
                .iter()
                .filter_map(|s| match s {
                    Slot::Query(i) => Some(*i),
                    Slot::Catch { .. } => None,
                })
                .collect();
            assert_eq!(queries, (0..12).collect::<Vec<_>>());
            for (place, slot) in slots.iter().enumerate() {
                match *slot {
                    Slot::Query(i) => assert_eq!(schedule.place_of_query(i), place),
                    Slot::Catch { item, before } => {
                        assert!(item < 4);
                        assert!(schedule.catches_before(before).any(|c| c == (place, item)));
                        // The next query shown is the one it comes before.
                        let next = slots[place + 1..]
                            .iter()
                            .find_map(|s| match s {
                                Slot::Query(i) => Some(*i),
                                Slot::Catch { .. } => None,
                            })
                            .expect("a query after");
                        assert_eq!(next, before);
                    }
                }
            }
            assert_eq!(schedule.at(schedule.total()), None);
            assert_eq!(
                schedule,
                Schedule::new(seed, 12, 0.3, 4),
                "the seed decides"
            );
        }
    }

    #[test]
    fn every_item_comes_once_before_any_comes_again() {
        let schedule = Schedule::new(3, 40, 0.2, 4);
        let items: Vec<usize> = schedule.catches.iter().map(|(_, i)| *i).collect();
        assert_eq!(items.len(), 10);
        for round in items.chunks(4).filter(|c| c.len() == 4) {
            let mut sorted = round.to_vec();
            sorted.sort_unstable();
            assert_eq!(sorted, [0, 1, 2, 3]);
        }
    }
}
