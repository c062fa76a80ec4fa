//! The proposal distribution: every rule of phase 2, step 1.

use gem_learn::graph::{Edge, Graph, MappingKind, Mappings};
use gem_learn::proposal::{
    default_q_type, propose, Proposal, ProposalConfig, ProposalScope, Proposed,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Checks that a proposal is a legal change of `current` and that `graph` is its result.
fn assert_legal(current: &Graph, proposed: &Proposed) {
    let (i, j) = proposed.change.edge();
    match proposed.change {
        Proposal::ToggleMapping { kind, .. } => {
            let before = current.mappings(i, j).expect("toggled edge exists");
            assert_eq!(proposed.graph.mappings(i, j), Some(before.toggled(kind)));
            assert_eq!(
                proposed.graph.edges().collect::<Vec<_>>(),
                current.edges().collect::<Vec<_>>()
            );
        }
        Proposal::RemoveEdge(_) => {
            assert!(current.contains(i, j) && !proposed.graph.contains(i, j));
            assert_eq!(proposed.graph.num_edges() + 1, current.num_edges());
        }
        Proposal::AddEdge(_) => {
            assert!(!current.contains(i, j) && proposed.graph.contains(i, j));
            assert_eq!(proposed.graph.num_edges(), current.num_edges() + 1);
        }
    }
    assert_eq!(proposed.graph, proposed.change.apply(current));
}

/// Accepts every proposal for `steps` steps, checking each one.
fn walk(num_objects: usize, scope: ProposalScope, steps: usize, seed: u64) -> Vec<Proposed> {
    let config = ProposalConfig::for_objects(num_objects).with_scope(scope);
    let mut rng = rng(seed);
    let mut current = Graph::full(num_objects);
    let mut history = Vec::with_capacity(steps);
    for _ in 0..steps {
        let proposed = propose(&current, &config, &mut rng).expect("a change is possible");
        assert_legal(&current, &proposed);
        assert!(proposed.graph.num_edges() >= 1, "empty graph proposed");
        current = proposed.graph.clone();
        history.push(proposed);
    }
    history
}

#[test]
fn q_type_defaults_follow_the_object_count() {
    assert_eq!(default_q_type(3), 0.2);
    assert_eq!(default_q_type(4), 0.5);
    assert_eq!(default_q_type(6), 0.5);
    let config = ProposalConfig::for_objects(3);
    assert_eq!((config.q_remove, config.scope), (0.5, ProposalScope::All));
}

#[test]
fn random_walks_never_propose_an_empty_graph() {
    for num_objects in [2, 3, 4, 5] {
        for scope in [ProposalScope::All, ProposalScope::MappingsOnly] {
            walk(num_objects, scope, 1500, num_objects as u64);
        }
    }
    for num_objects in [3, 4, 5] {
        walk(num_objects, ProposalScope::GraphOnly, 1500, 7);
    }
}

#[test]
fn a_re_added_edge_gets_the_flags_it_had_when_removed() {
    let mut flags_at_removal: BTreeMap<Edge, Mappings> = BTreeMap::new();
    let mut previous = Graph::full(4);
    let mut re_adds_with_flags = 0;
    for proposed in walk(4, ProposalScope::All, 3000, 11) {
        let (i, j) = proposed.change.edge();
        match proposed.change {
            Proposal::RemoveEdge(e) => {
                flags_at_removal.insert(e, previous.mappings(i, j).unwrap());
            }
            Proposal::AddEdge(e) => {
                let remembered = flags_at_removal.get(&e).copied().unwrap_or_default();
                assert_eq!(proposed.graph.mappings(i, j), Some(remembered));
                re_adds_with_flags += usize::from(!remembered.is_empty());
            }
            Proposal::ToggleMapping { .. } => {}
        }
        previous = proposed.graph;
    }
    assert!(
        re_adds_with_flags > 20,
        "the walk must exercise flagged re-adds"
    );
}

/// Fraction of mapping toggles among `n` proposals made from `graph`.
fn toggle_fraction(graph: &Graph, config: &ProposalConfig, n: usize, seed: u64) -> f64 {
    let mut rng = rng(seed);
    let toggles = (0..n)
        .filter(|_| {
            let proposed = propose(graph, config, &mut rng).unwrap();
            matches!(proposed.change, Proposal::ToggleMapping { .. })
        })
        .count();
    toggles as f64 / n as f64
}

#[test]
fn mapping_toggles_happen_with_probability_q_type() {
    // 20 000 draws: the standard error is at most 0.0035, the bounds are ~5 of them.
    let three = toggle_fraction(&Graph::full(3), &ProposalConfig::for_objects(3), 20_000, 1);
    assert!((three - 0.2).abs() < 0.02, "3 objects: {three}");
    let four = toggle_fraction(&Graph::full(4), &ProposalConfig::for_objects(4), 20_000, 2);
    assert!((four - 0.5).abs() < 0.02, "4 objects: {four}");
    let sparse = Graph::from_edges(5, [(0, 1), (2, 3), (3, 4)]).unwrap();
    let five = toggle_fraction(&sparse, &ProposalConfig::for_objects(5), 20_000, 3);
    assert!((five - 0.5).abs() < 0.02, "5 objects: {five}");
}

#[test]
fn graph_changes_remove_with_probability_q_remove_and_pick_uniformly() {
    let graph = Graph::from_edges(4, [(0, 1), (1, 2), (2, 3)]).unwrap();
    let config = ProposalConfig::for_objects(4).with_scope(ProposalScope::GraphOnly);
    let mut rng = rng(5);
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let n = 24_000;
    for _ in 0..n {
        let change = propose(&graph, &config, &mut rng).unwrap().change;
        *counts.entry(change.to_string()).or_default() += 1;
    }
    let removals: usize = counts
        .iter()
        .filter(|(name, _)| name.starts_with("remove"))
        .map(|(_, c)| c)
        .sum();
    assert!(
        (removals as f64 / n as f64 - 0.5).abs() < 0.02,
        "{counts:?}"
    );
    // 3 current and 3 missing edges: each change has probability 1/6.
    assert_eq!(counts.len(), 6, "{counts:?}");
    for (change, &count) in &counts {
        let share = count as f64 / n as f64;
        assert!((share - 1.0 / 6.0).abs() < 0.015, "{change}: {share}");
    }
}

#[test]
fn toggles_pick_edges_and_kinds_uniformly() {
    let graph = Graph::full(3);
    let config = ProposalConfig::for_objects(3).with_scope(ProposalScope::MappingsOnly);
    let mut rng = rng(6);
    let mut counts: BTreeMap<(Edge, MappingKind), usize> = BTreeMap::new();
    let n = 12_000;
    for _ in 0..n {
        match propose(&graph, &config, &mut rng).unwrap().change {
            Proposal::ToggleMapping { edge, kind } => *counts.entry((edge, kind)).or_default() += 1,
            other => panic!("mappings-only proposed {other}"),
        }
    }
    assert_eq!(counts.len(), 6);
    for (&key, &count) in &counts {
        let share = count as f64 / n as f64;
        assert!((share - 1.0 / 6.0).abs() < 0.02, "{key:?}: {share}");
    }
}

#[test]
fn the_last_edge_is_never_removed() {
    let single = Graph::from_edges(3, [(0, 2)]).unwrap();
    let config = ProposalConfig::for_objects(3).with_scope(ProposalScope::GraphOnly);
    let mut rng = rng(8);
    for _ in 0..500 {
        let change = propose(&single, &config, &mut rng).unwrap().change;
        assert!(matches!(change, Proposal::AddEdge(_)), "{change}");
    }
}

#[test]
fn a_full_graph_only_loses_edges() {
    let config = ProposalConfig::for_objects(4).with_scope(ProposalScope::GraphOnly);
    let mut rng = rng(9);
    for _ in 0..500 {
        let change = propose(&Graph::full(4), &config, &mut rng).unwrap().change;
        assert!(matches!(change, Proposal::RemoveEdge(_)), "{change}");
    }
}

#[test]
fn two_objects_with_one_edge_fall_back_to_a_toggle() {
    let graph = Graph::full(2);
    let mut rng = rng(10);
    for _ in 0..200 {
        let change = propose(&graph, &ProposalConfig::for_objects(2), &mut rng)
            .unwrap()
            .change;
        assert!(matches!(
            change,
            Proposal::ToggleMapping { edge: (0, 1), .. }
        ));
    }
    let graph_only = ProposalConfig::for_objects(2).with_scope(ProposalScope::GraphOnly);
    assert_eq!(propose(&graph, &graph_only, &mut rng), None);
}

#[test]
fn a_graph_without_edges_can_only_gain_one() {
    let empty = Graph::empty(3);
    let mut rng = rng(12);
    for _ in 0..200 {
        let change = propose(&empty, &ProposalConfig::for_objects(3), &mut rng)
            .unwrap()
            .change;
        assert!(matches!(change, Proposal::AddEdge(_)), "{change}");
    }
    let mappings_only = ProposalConfig::for_objects(3).with_scope(ProposalScope::MappingsOnly);
    assert_eq!(propose(&empty, &mappings_only, &mut rng), None);
}

#[test]
fn graph_only_never_sets_a_flag() {
    for proposed in walk(4, ProposalScope::GraphOnly, 2000, 13) {
        assert!(!matches!(proposed.change, Proposal::ToggleMapping { .. }));
        assert_eq!(proposed.graph.mapping_count(), 0);
    }
}

#[test]
fn mappings_only_keeps_the_graph_full() {
    let history = walk(4, ProposalScope::MappingsOnly, 2000, 14);
    assert!(history.iter().all(|p| p.graph.is_full()));
    assert!(history.iter().any(|p| p.graph.mapping_count() > 3));
}

#[test]
fn the_same_rng_proposes_the_same_changes() {
    let changes = |seed| {
        walk(5, ProposalScope::All, 300, seed)
            .into_iter()
            .map(|p| p.change)
            .collect::<Vec<_>>()
    };
    assert_eq!(changes(21), changes(21));
    assert_ne!(changes(21), changes(22));
}

#[test]
fn proposals_display_and_serialise_for_run_logs() {
    let toggle = Proposal::ToggleMapping {
        edge: (0, 2),
        kind: MappingKind::Rotation,
    };
    assert_eq!(toggle.to_string(), "toggle rotation on 0-2");
    assert_eq!(Proposal::RemoveEdge((1, 2)).to_string(), "remove 1-2");
    assert_eq!(Proposal::AddEdge((0, 1)).to_string(), "add 0-1");
    assert_eq!(
        serde_json::to_value(toggle).unwrap(),
        serde_json::json!({"toggle_mapping": {"edge": [0, 2], "kind": "rotation"}})
    );
    assert_eq!(
        serde_json::to_value(Proposal::AddEdge((0, 1))).unwrap(),
        serde_json::json!({"add_edge": [0, 1]})
    );
}
