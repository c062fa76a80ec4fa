//! A task's goal: the conjunction of relations that only the simulated oracle and the scorer
//! read. Nothing a learner receives (a [`crate::Scenario`]) contains one.

use crate::relation::Relation;
use crate::state::State;
use serde::Serialize;

/// The true goal of a task. Its relations are not reachable from a [`crate::Scenario`]; code
/// that learns is handed an oracle built from a `Goal`, never the `Goal` itself.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    relations: Vec<Relation>,
}

/// The verdict on one relation of a goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RelationVerdict {
    /// The relation's name (`right_of`, …).
    pub relation: &'static str,
    /// Subject object.
    pub a: usize,
    /// Reference object.
    pub b: usize,
    /// Parameter of `distance` / `farther_than`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Whether it holds (strict).
    pub holds: bool,
}

/// The verdict on a whole goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether every relation holds (strict): the oracle's answer.
    pub satisfied: bool,
    /// Relation by relation.
    pub relations: Vec<RelationVerdict>,
    /// Whether every relation holds in the lenient variant (reported, never the score).
    pub lenient_satisfied: bool,
}

impl Goal {
    /// A goal from its relations (the conjunction of all of them).
    pub fn new(relations: Vec<Relation>) -> Self {
        Goal { relations }
    }

    /// Whether every relation holds (strict).
    pub fn holds(&self, state: &State) -> bool {
        self.relations.iter().all(|r| r.holds(state))
    }

    /// Whether every relation holds in the lenient variant.
    pub fn holds_lenient(&self, state: &State) -> bool {
        self.relations.iter().all(|r| r.holds_lenient(state))
    }

    /// Relation-by-relation verdict.
    pub fn verdict(&self, state: &State) -> Verdict {
        let relations = self
            .relations
            .iter()
            .map(|r| RelationVerdict {
                relation: r.kind.name(),
                a: r.a,
                b: r.b,
                value: r.kind.value(),
                holds: r.holds(state),
            })
            .collect();
        Verdict {
            satisfied: self.holds(state),
            relations,
            lenient_satisfied: self.holds_lenient(state),
        }
    }

    /// The goal's relations (for the oracle, the scorer and `gem show --goal`).
    pub fn relations(&self) -> &[Relation] {
        &self.relations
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
        let mut objects: Vec<usize> = self.relations.iter().flat_map(|r| [r.a, r.b]).collect();
        objects.sort_unstable();
        objects.dedup();
        objects
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::relation::RelationKind;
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
        s.poses[2].x = 12.0; // too far from object 1
        let v = goal.verdict(&s);
        assert!(!v.satisfied);
        assert_eq!(
            v.relations.iter().map(|r| r.holds).collect::<Vec<_>>(),
            [true, true, false]
        );
        assert_eq!(goal.edges(), vec![(0, 2), (1, 2)]);
        assert_eq!(goal.objects(), vec![0, 1, 2]);
    }
}
