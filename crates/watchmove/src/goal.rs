//! A task's goal: the conjunction of relations that only the simulated oracle and the scorer
//! read. Nothing a learner receives (a [`crate::Scenario`]) contains one.
//!
//! Look-alikes: objects of the same shape, colour and size cannot be told apart by a person, so
//! "the red ball left of the box" is met by whichever red ball is there. A goal built with
//! [`Goal::with_look_alikes`] therefore holds in a state when *some relabelling among
//! look-alikes* satisfies every relation: object i of the relations may be played by any
//! object that looks like it, each object playing one part. Without look-alikes (every
//! built-in task) the only relabelling is the identity and a goal means exactly its relations.
//! Everything that judges a state — the simulated oracle, the scorer, the oracle line, the web
//! app — asks the `Goal`, so all of them read look-alikes the same way.

use crate::relation::Relation;
use crate::shape::ObjectSpec;
use crate::state::State;
use serde::Serialize;

/// The true goal of a task. Its relations are not reachable from a [`crate::Scenario`]; code
/// that learns is handed an oracle built from a `Goal`, never the `Goal` itself.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    relations: Vec<Relation>,
    /// Classes of two or more objects that look alike, each sorted, in order of their first
    /// member.
    look_alikes: Vec<Vec<usize>>,
    /// The relabellings a state may satisfy the relations under, the identity first; empty
    /// when the identity is the only one (no look-alike appears in a relation).
    relabellings: Vec<Vec<usize>>,
}

/// The verdict on one relation of a goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RelationVerdict {
    /// The relation's name (`right_of`, …).
    pub relation: &'static str,
    /// Subject object, as the goal names it.
    pub a: usize,
    /// Reference object, as the goal names it.
    pub b: usize,
    /// Parameter of `distance` / `farther_than`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Whether it holds (strict), under the verdict's relabelling.
    pub holds: bool,
}

/// The verdict on a whole goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether every relation holds (strict) under some relabelling: the oracle's answer.
    pub satisfied: bool,
    /// Relation by relation, under the relabelling that satisfies the most of them.
    pub relations: Vec<RelationVerdict>,
    /// That relabelling when it is not the identity: `relabelling[i]` is the object that plays
    /// the goal's object i. Only tasks with look-alikes have one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relabelling: Option<Vec<usize>>,
    /// Whether every relation holds in the lenient variant under some relabelling (reported,
    /// never the score).
    pub lenient_satisfied: bool,
}

impl Goal {
    /// A goal from its relations (the conjunction of all of them), with no look-alikes: it
    /// holds exactly when every relation does.
    pub fn new(relations: Vec<Relation>) -> Self {
        Goal {
            relations,
            look_alikes: Vec::new(),
            relabellings: Vec::new(),
        }
    }

    /// The same relations, read with the look-alikes among `objects` (the task's objects in
    /// index order): objects of equal shape, colour and size are interchangeable (see the
    /// module documentation). The loader builds every goal this way.
    ///
    /// # Panics
    /// If a relation names an object beyond `objects`.
    pub fn with_look_alikes(self, objects: &[ObjectSpec]) -> Self {
        let mut look_alikes: Vec<Vec<usize>> = Vec::new();
        for (i, object) in objects.iter().enumerate() {
            if look_alikes.iter().flatten().any(|&k| k == i) {
                continue;
            }
            let class: Vec<usize> = (i..objects.len())
                .filter(|&k| objects[k] == *object)
                .collect();
            if class.len() > 1 {
                look_alikes.push(class);
            }
        }
        let relabellings =
            relabellings(objects.len(), &look_alikes, &goal_objects(&self.relations));
        Goal {
            relations: self.relations,
            look_alikes,
            relabellings,
        }
    }

    /// A goal of only `relations` (some of this goal's: a person who looks at part of it), read
    /// with this goal's look-alikes.
    pub fn with_relations(&self, relations: Vec<Relation>) -> Goal {
        let relabellings = match self.relabellings.first() {
            Some(identity) => {
                relabellings(identity.len(), &self.look_alikes, &goal_objects(&relations))
            }
            None => Vec::new(),
        };
        Goal {
            relations,
            look_alikes: self.look_alikes.clone(),
            relabellings,
        }
    }

    /// Whether every relation holds (strict) under some relabelling among look-alikes.
    pub fn holds(&self, state: &State) -> bool {
        self.any_relabelling(|r| r.holds(state))
    }

    /// Whether every relation holds in the lenient variant under some relabelling.
    pub fn holds_lenient(&self, state: &State) -> bool {
        self.any_relabelling(|r| r.holds_lenient(state))
    }

    /// How deep `state` lies inside the goal: the largest, over relabellings, of the smallest
    /// [`Relation::margin`] of the relations. Above zero the goal holds; when every centre
    /// then moves by less than half of it, the goal still holds.
    pub fn margin(&self, state: &State) -> f64 {
        let under = |relabelling: Option<&[usize]>| {
            self.relations
                .iter()
                .map(|r| match relabelling {
                    Some(p) => r.relabelled(p).margin(state),
                    None => r.margin(state),
                })
                .fold(f64::INFINITY, f64::min)
        };
        if self.relabellings.is_empty() {
            return under(None);
        }
        self.relabellings
            .iter()
            .map(|p| under(Some(p)))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Relation-by-relation verdict, under the relabelling that satisfies the most relations
    /// (the first such in the order the relabellings are tried, the identity first).
    pub fn verdict(&self, state: &State) -> Verdict {
        let judge = |relabelling: Option<&[usize]>| -> Vec<bool> {
            self.relations
                .iter()
                .map(|r| match relabelling {
                    Some(p) => r.relabelled(p).holds(state),
                    None => r.holds(state),
                })
                .collect()
        };
        let mut best = (judge(None), None);
        for p in self.relabellings.iter().skip(1) {
            let holds = judge(Some(p));
            let count = |v: &[bool]| v.iter().filter(|&&h| h).count();
            if count(&holds) > count(&best.0) {
                best = (holds, Some(p.clone()));
            }
        }
        let relations = self
            .relations
            .iter()
            .zip(&best.0)
            .map(|(r, &holds)| RelationVerdict {
                relation: r.kind.name(),
                a: r.a,
                b: r.b,
                value: r.kind.value(),
                holds,
            })
            .collect();
        Verdict {
            satisfied: best.0.iter().all(|&h| h),
            relations,
            relabelling: best.1,
            lenient_satisfied: self.holds_lenient(state),
        }
    }

    /// The goal's relations as written (for the oracle, the scorer and `gem show --goal`).
    pub fn relations(&self) -> &[Relation] {
        &self.relations
    }

    /// The classes of look-alike objects (two or more each), sorted.
    pub fn look_alikes(&self) -> &[Vec<usize>] {
        &self.look_alikes
    }

    /// The relations' failures under the verdict's relabelling, as `right_of(0, 1)`,
    /// comma-separated; `None` when the goal holds.
    pub fn failing(&self, state: &State) -> Option<String> {
        let verdict = self.verdict(state);
        if verdict.satisfied {
            return None;
        }
        let failing: Vec<String> = self
            .relations
            .iter()
            .zip(&verdict.relations)
            .filter(|(_, v)| !v.holds)
            .map(|(r, _)| r.to_string())
            .collect();
        Some(failing.join(", "))
    }

    /// The true goal graph: the undirected object pairs the relations constrain, sorted, each
    /// once, as `(min, max)`.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let mut edges: Vec<(usize, usize)> = self
            .relations
            .iter()
            .map(|r| (r.a.min(r.b), r.a.max(r.b)))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        edges
    }

    /// Objects that appear in some relation.
    pub fn objects(&self) -> Vec<usize> {
        goal_objects(&self.relations)
    }

    /// The objects that may take part in satisfying the goal: those of [`Goal::objects`] and
    /// their look-alikes, sorted. Without look-alikes, the same as [`Goal::objects`].
    pub fn involved_objects(&self) -> Vec<usize> {
        let mut objects = self.objects();
        for class in &self.look_alikes {
            if class.iter().any(|k| objects.contains(k)) {
                objects.extend(class);
            }
        }
        objects.sort_unstable();
        objects.dedup();
        objects
    }

    fn any_relabelling(&self, holds: impl Fn(&Relation) -> bool) -> bool {
        if self.relabellings.is_empty() {
            return self.relations.iter().all(holds);
        }
        self.relabellings
            .iter()
            .any(|p| self.relations.iter().all(|r| holds(&r.relabelled(p))))
    }
}

fn goal_objects(relations: &[Relation]) -> Vec<usize> {
    let mut objects: Vec<usize> = relations.iter().flat_map(|r| [r.a, r.b]).collect();
    objects.sort_unstable();
    objects.dedup();
    objects
}

/// Every relabelling of `num_objects` objects that differs from the identity only in which
/// look-alike plays a goal object, the identity first; empty when the identity is the only
/// one. Objects outside the goal fill the rest of their class in order, so each relabelling
/// is a permutation and no two give the goal's objects the same parts.
fn relabellings(
    num_objects: usize,
    look_alikes: &[Vec<usize>],
    in_goal: &[usize],
) -> Vec<Vec<usize>> {
    let identity: Vec<usize> = (0..num_objects).collect();
    let mut all = vec![identity];
    for class in look_alikes {
        let parts: Vec<usize> = class
            .iter()
            .copied()
            .filter(|k| in_goal.contains(k))
            .collect();
        if parts.is_empty() {
            continue;
        }
        let choices = injections(parts.len(), class);
        let mut next = Vec::with_capacity(all.len() * choices.len());
        for base in &all {
            for players in &choices {
                let mut p = base.clone();
                let mut rest = class.iter().filter(|k| !players.contains(k));
                for (slot, &member) in class.iter().enumerate() {
                    p[member] = match parts.iter().position(|&g| g == member) {
                        Some(j) => players[j],
                        None => *rest.next().unwrap_or(&class[slot]),
                    };
                }
                next.push(p);
            }
        }
        all = next;
    }
    if all.len() == 1 {
        return Vec::new();
    }
    // The identity first (it is among them: every part may be played by itself).
    if let Some(k) = all
        .iter()
        .position(|p| p.iter().enumerate().all(|(i, &o)| i == o))
    {
        let identity = all.remove(k);
        all.insert(0, identity);
    }
    all
}

/// The ordered choices of `k` distinct members of `class`, the members' own order first.
fn injections(k: usize, class: &[usize]) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut current = Vec::with_capacity(k);
    fn extend(k: usize, class: &[usize], current: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if current.len() == k {
            out.push(current.clone());
            return;
        }
        for &m in class {
            if !current.contains(&m) {
                current.push(m);
                extend(k, class, current, out);
                current.pop();
            }
        }
    }
    extend(k, class, &mut current, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::relation::RelationKind;
    use crate::shape::{Color, Shape};
    use crate::state::Pose;

    #[test]
    fn conjunction_and_verdict() {
        // Task 5's goal on a hand-made state that satisfies it, then breaks one relation.
        let goal = Goal::new(vec![
            Relation::new(RelationKind::RightOf, 2, 1),
            Relation::new(RelationKind::Above, 0, 2),
            Relation::new(RelationKind::Close, 1, 2),
        ]);
        let mut s = State::new(vec![
            Pose::new(10.0, 16.0, 0.0),
            Pose::new(8.0, 4.0, 0.0),
            Pose::new(10.0, 4.2, 0.0),
        ]);
        assert!(goal.holds(&s));
        let v = goal.verdict(&s);
        assert!(v.satisfied && v.lenient_satisfied && v.relations.iter().all(|r| r.holds));
        assert_eq!(v.relabelling, None);
        s.poses[2].x = 12.0; // too far from object 1
        let v = goal.verdict(&s);
        assert!(!v.satisfied);
        assert_eq!(
            v.relations.iter().map(|r| r.holds).collect::<Vec<_>>(),
            [true, true, false]
        );
        assert_eq!(goal.failing(&s).as_deref(), Some("close(1, 2)"));
        assert_eq!(goal.edges(), vec![(0, 2), (1, 2)]);
        assert_eq!(goal.objects(), vec![0, 1, 2]);
        assert!(goal.margin(&s) < 0.0);
    }

    #[test]
    fn distinct_objects_have_no_look_alikes() {
        let objects = [
            ObjectSpec::new(Shape::Circle, Color::Red),
            ObjectSpec::new(Shape::Circle, Color::Green),
            ObjectSpec::new(Shape::Square, Color::Red),
        ];
        let plain = Goal::new(vec![Relation::new(RelationKind::RightOf, 0, 1)]);
        let read = plain.clone().with_look_alikes(&objects);
        assert!(read.look_alikes().is_empty());
        assert_eq!(read.relabellings.len(), 0);
        assert_eq!(read.involved_objects(), vec![0, 1]);
    }

    #[test]
    fn relabellings_are_permutations_identity_first() {
        let objects = [ObjectSpec::new(Shape::Circle, Color::Red); 4];
        // The goal names 0 and 1; 2 and 3 look alike too: 4 · 3 ways to cast the two parts.
        let goal =
            Goal::new(vec![Relation::new(RelationKind::Close, 0, 1)]).with_look_alikes(&objects);
        assert_eq!(goal.look_alikes(), [vec![0, 1, 2, 3]]);
        assert_eq!(goal.relabellings.len(), 12);
        assert_eq!(goal.relabellings[0], vec![0, 1, 2, 3]);
        for p in &goal.relabellings {
            let mut sorted = p.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, vec![0, 1, 2, 3], "{p:?}");
        }
        assert_eq!(goal.involved_objects(), vec![0, 1, 2, 3]);
        // A goal naming only the second of two look-alikes: still the identity first, and the
        // verdict finds the swap.
        let objects = [
            ObjectSpec::new(Shape::Square, Color::Purple),
            ObjectSpec::new(Shape::Circle, Color::Blue),
            ObjectSpec::new(Shape::Square, Color::Purple),
        ];
        let goal =
            Goal::new(vec![Relation::new(RelationKind::Diagonal, 2, 1)]).with_look_alikes(&objects);
        assert_eq!(goal.relabellings, vec![vec![0, 1, 2], vec![2, 1, 0]]);
        let s = State::new(vec![
            Pose::new(18.0, 14.0, 0.0),
            Pose::new(16.0, 12.0, 0.0),
            Pose::new(14.0, 10.0, 0.0),
        ]);
        let v = goal.verdict(&s);
        assert!(goal.holds(&s) && v.satisfied && v.relations[0].holds);
        assert_eq!(v.relabelling, Some(vec![2, 1, 0]));
        assert_eq!(goal.failing(&s), None);
    }
}
