//! Graph hypotheses: edges, pair order, remembered flags, bookkeeping traits, logs.

use gem_learn::graph::{edge, Graph, GraphError, MappingKind, Mappings};
use std::collections::{BTreeSet, HashSet};

const ROTATION: Mappings = Mappings {
    rotation: true,
    scale: false,
};

#[test]
fn full_graph_has_every_pair_once_in_sorted_order() {
    let graph = Graph::full(4);
    assert_eq!(
        graph.edges().collect::<Vec<_>>(),
        [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    );
    assert!(graph.is_full());
    assert_eq!(graph.missing_edges().count(), 0);
    assert_eq!(graph.mapping_count(), 0);
}

#[test]
fn ordered_pairs_list_each_edge_forwards_then_backwards() {
    let graph = Graph::from_edges(3, [(2, 1), (0, 1)]).unwrap();
    assert_eq!(
        graph.ordered_pairs().collect::<Vec<_>>(),
        [(0, 1), (1, 0), (1, 2), (2, 1)]
    );
    assert_eq!(graph.num_ordered_pairs(), 4);
}

#[test]
fn from_edges_normalises_and_rejects_bad_edges() {
    let graph = Graph::from_edges(4, [(3, 1), (1, 3), (0, 2)]).unwrap();
    assert_eq!(graph.edges().collect::<Vec<_>>(), [(0, 2), (1, 3)]);
    assert!(graph.contains(3, 1) && graph.contains(1, 3) && !graph.contains(0, 1));
    assert!(!graph.contains(2, 2));
    assert_eq!(
        graph.missing_edges().collect::<Vec<_>>(),
        [(0, 1), (0, 3), (1, 2), (2, 3)]
    );
    assert_eq!(Graph::from_edges(3, [(1, 1)]), Err(GraphError::SelfLoop(1)));
    assert_eq!(
        Graph::from_edges(3, [(0, 3)]),
        Err(GraphError::ObjectOutOfRange(0, 3, 3))
    );
    assert_eq!(edge(5, 2), (2, 5));
}

#[test]
fn flags_of_a_removed_edge_come_back_when_it_is_re_added() {
    let mut graph = Graph::full(3);
    graph.toggle_mapping(1, 0, MappingKind::Rotation);
    graph.toggle_mapping(0, 1, MappingKind::Scale);
    assert_eq!(graph.mapping_count(), 2);

    assert!(graph.remove_edge(0, 1));
    assert_eq!(graph.mappings(0, 1), None);
    assert_eq!(graph.mapping_count(), 0);
    assert!(!graph.remove_edge(0, 1));

    assert!(graph.add_edge(1, 0));
    assert_eq!(
        graph.mappings(0, 1),
        Some(Mappings {
            rotation: true,
            scale: true
        })
    );
    assert!(!graph.add_edge(0, 1));
}

#[test]
fn toggling_twice_restores_the_flags() {
    let mut graph = Graph::full(3);
    graph.toggle_mapping(0, 2, MappingKind::Scale);
    assert_eq!(graph.mappings(0, 2).map(Mappings::count), Some(1));
    graph.toggle_mapping(2, 0, MappingKind::Scale);
    assert_eq!(graph, Graph::full(3));
}

#[test]
#[should_panic(expected = "not an edge")]
fn flags_cannot_be_set_on_a_missing_edge() {
    let mut graph = Graph::from_edges(3, [(0, 1)]).unwrap();
    graph.set_mappings(1, 2, ROTATION);
}

#[test]
fn equality_hash_and_order_ignore_remembered_flags() {
    let mut remembering = Graph::full(3);
    remembering.set_mappings(0, 1, ROTATION);
    remembering.remove_edge(0, 1);
    let plain = Graph::from_edges(3, [(0, 2), (1, 2)]).unwrap();
    assert_eq!(remembering, plain);
    assert_eq!(remembering.cmp(&plain), std::cmp::Ordering::Equal);
    let set: HashSet<Graph> = [remembering.clone(), plain.clone()].into_iter().collect();
    assert_eq!(set.len(), 1);

    let mut flagged = plain.clone();
    flagged.set_mappings(0, 2, ROTATION);
    assert_ne!(flagged, plain);
    let ordered: BTreeSet<Graph> = [flagged.clone(), plain.clone(), Graph::full(3)]
        .into_iter()
        .collect();
    assert_eq!(ordered.len(), 3);
    assert_ne!(Graph::full(3), Graph::full(4));
}

#[test]
fn display_lists_edges_with_short_flag_names() {
    let mut graph = Graph::from_edges(3, [(1, 2), (0, 1)]).unwrap();
    graph.set_mappings(0, 1, ROTATION);
    assert_eq!(graph.to_string(), "{0-1 rot, 1-2}");
    graph.toggle_mapping(1, 2, MappingKind::Scale);
    graph.toggle_mapping(1, 2, MappingKind::Rotation);
    assert_eq!(graph.to_string(), "{0-1 rot, 1-2 rot+scale}");
    assert_eq!(Graph::empty(2).to_string(), "{}");
}

#[test]
fn mappings_helpers_count_and_name_flags() {
    let both = Mappings::NONE
        .with(MappingKind::Scale, true)
        .toggled(MappingKind::Rotation);
    assert_eq!(both.count(), 2);
    assert_eq!(both.names(), ["rotation", "scale"]);
    assert!(Mappings::NONE.is_empty());
    assert_eq!("scale".parse::<MappingKind>(), Ok(MappingKind::Scale));
    assert!("shear".parse::<MappingKind>().is_err());
}

#[test]
fn serde_writes_the_run_log_form_and_round_trips() {
    let mut graph = Graph::full(3);
    graph.set_mappings(0, 1, ROTATION);
    graph.set_mappings(0, 2, Mappings::NONE.toggled(MappingKind::Scale));
    graph.remove_edge(0, 2);

    let json = serde_json::to_value(&graph).unwrap();
    assert_eq!(
        json,
        serde_json::json!({
            "objects": 3,
            "edges": [[0, 1], [1, 2]],
            "mappings": {"0-1": ["rotation"]},
            "remembered": {"0-2": ["scale"]},
        })
    );
    let mut back: Graph = serde_json::from_value(json).unwrap();
    assert_eq!(back, graph);
    back.add_edge(0, 2);
    assert_eq!(
        back.mappings(0, 2),
        Some(Mappings::NONE.toggled(MappingKind::Scale))
    );

    let plain = serde_json::to_string(&Graph::full(2)).unwrap();
    assert_eq!(plain, r#"{"objects":2,"edges":[[0,1]],"mappings":{}}"#);
}

#[test]
fn serde_rejects_inconsistent_logs() {
    let parse = |text: &str| serde_json::from_str::<Graph>(text).unwrap_err().to_string();
    assert!(
        parse(r#"{"objects":3,"edges":[[0,1]],"mappings":{"1-2":["rotation"]}}"#)
            .contains("not an edge")
    );
    assert!(
        parse(r#"{"objects":3,"edges":[[0,1]],"mappings":{"0-1":["shear"]}}"#).contains("shear")
    );
    assert!(
        parse(r#"{"objects":3,"edges":[[0,1]],"mappings":{"01":["scale"]}}"#)
            .contains("bad edge key")
    );
    assert!(parse(r#"{"objects":2,"edges":[[0,2]]}"#).contains("outside"));
}
