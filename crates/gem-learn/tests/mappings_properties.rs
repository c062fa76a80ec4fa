//! Properties of the equivalence mappings Φ and of the edge-feature layout.

use gem_learn::graph::{Graph, Mappings};
use gem_learn::mappings::{
    edge_features, edge_features_len, mapped_edge_features, transform_pair, MappingConfig,
    MappingDraw, ScaleSampling, SCALE_CHOICES,
};
use gem_learn::nn::EDGE_FEATURES;
use gem_learn::scoring::admitted_mappings;
use proptest::prelude::*;
use proptest::sample::select;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use watchmove::{Color, ObjectSpec, Pose, Relation, RelationKind, Shape, State, OBS_PER_OBJECT};

const NONE: Mappings = Mappings::NONE;
const ROTATION: Mappings = Mappings {
    rotation: true,
    scale: false,
};
const SCALE: Mappings = Mappings {
    rotation: false,
    scale: true,
};
const BOTH: Mappings = Mappings {
    rotation: true,
    scale: true,
};

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn close(a: [f64; 2], b: [f64; 2], tolerance: f64) -> bool {
    norm(sub(a, b)) <= tolerance
}

fn point() -> impl Strategy<Value = [f64; 2]> {
    [-30.0..30.0f64, -30.0..30.0f64]
}

fn draw() -> impl Strategy<Value = MappingDraw> {
    let scale = prop_oneof![select(SCALE_CHOICES.to_vec()), 0.05..15.0f64];
    (-PI..PI, scale, [-10.0..10.0f64, -10.0..10.0f64]).prop_map(|(angle, scale, shift)| {
        MappingDraw {
            angle,
            scale,
            shift,
        }
    })
}

/// A pair whose centres are not (nearly) coincident, so that its direction is defined.
fn separated_pair() -> impl Strategy<Value = ([f64; 2], [f64; 2])> {
    (point(), point()).prop_filter("centres apart", |(m, p)| norm(sub(*m, *p)) > 1e-3)
}

proptest! {
    #[test]
    fn rotation_keeps_the_pair_distance_and_turns_by_theta(
        (mover, partner) in separated_pair(), draw in draw(),
    ) {
        let config = MappingConfig::default();
        let (moved, shifted) = transform_pair(mover, partner, ROTATION, &draw, &config);
        let (before, after) = (sub(mover, partner), sub(moved, shifted));
        prop_assert!((norm(after) - norm(before)).abs() < 1e-9);
        let turned = (before[0] * after[1] - before[1] * after[0])
            .atan2(before[0] * after[0] + before[1] * after[1]);
        let wrapped = (turned - draw.angle + 3.0 * PI).rem_euclid(2.0 * PI) - PI;
        prop_assert!(wrapped.abs() < 1e-6, "turned {turned}, θ {}", draw.angle);
        prop_assert!(close(shifted, [partner[0] + draw.shift[0], partner[1] + draw.shift[1]], 1e-12));
    }

    #[test]
    fn scale_keeps_the_direction_and_respects_the_clamp(
        (mover, partner) in separated_pair(), draw in draw(),
    ) {
        let config = MappingConfig::default();
        let (moved, shifted) = transform_pair(mover, partner, SCALE, &draw, &config);
        let (before, after) = (sub(mover, partner), sub(moved, shifted));
        let expected = (norm(before) * draw.scale).clamp(1.6, 20.0);
        prop_assert!((norm(after) - expected).abs() < 1e-9);
        let unit = |v: [f64; 2]| [v[0] / norm(v), v[1] / norm(v)];
        prop_assert!(close(unit(after), unit(before), 1e-9));
    }

    #[test]
    fn rotation_then_scale_compose(
        (mover, partner) in separated_pair(), draw in draw(),
    ) {
        let config = MappingConfig::default();
        let (moved, shifted) = transform_pair(mover, partner, BOTH, &draw, &config);
        let (rotated, _) = transform_pair(mover, partner, ROTATION, &draw, &config);
        let offset = sub(moved, shifted);
        let rotated_offset = sub(rotated, shifted);
        let length = (norm(sub(mover, partner)) * draw.scale).clamp(1.6, 20.0);
        let expected = rotated_offset.map(|v| v * length / norm(rotated_offset));
        prop_assert!(close(offset, expected, 1e-9));
    }

    #[test]
    fn the_shift_keeps_relative_vectors(
        mover in point(), partner in point(), draw in draw(),
    ) {
        let config = MappingConfig::default();
        let (moved, shifted) = transform_pair(mover, partner, NONE, &draw, &config);
        prop_assert!(close(sub(moved, shifted), sub(mover, partner), 1e-9));
        prop_assert!(close(sub(moved, mover), draw.shift, 1e-9));
        prop_assert!(close(sub(shifted, partner), draw.shift, 1e-9));
    }
}

/// A state of `n` objects with distinct angles, so that a feature row names its objects.
fn scenario() -> impl Strategy<Value = (State, Vec<ObjectSpec>, Graph, u64)> {
    (2usize..=5).prop_flat_map(|n| {
        let num_pairs = n * (n - 1) / 2;
        (
            prop::collection::vec((0.0..40.0f64, 0.0..30.0f64, 0.0..0.5f64), n),
            prop::collection::vec((0..5usize, 0..5usize), n),
            1u32..(1 << num_pairs),
            prop::collection::vec(0..4u8, num_pairs),
            any::<u64>(),
        )
            .prop_map(move |(poses, looks, edge_mask, flags, seed)| {
                let state = State::new(
                    poses
                        .iter()
                        .enumerate()
                        .map(|(k, &(x, y, turn))| Pose::new(x, y, k as f64 + turn))
                        .collect(),
                );
                let objects = looks
                    .iter()
                    .map(|&(shape, color)| ObjectSpec::new(Shape::ALL[shape], Color::ALL[color]))
                    .collect();
                let mut graph = Graph::full(n);
                let all_pairs = graph.edges().collect::<Vec<_>>();
                for (k, &(i, j)) in all_pairs.iter().enumerate() {
                    if edge_mask & (1 << k) == 0 {
                        graph.remove_edge(i, j);
                    } else {
                        let bits = flags[k];
                        graph.set_mappings(
                            i,
                            j,
                            Mappings {
                                rotation: bits & 1 != 0,
                                scale: bits & 2 != 0,
                            },
                        );
                    }
                }
                (state, objects, graph, seed)
            })
    })
}

proptest! {
    #[test]
    fn mapped_features_follow_the_pair_order_and_move_only_positions(
        (state, objects, graph, seed) in scenario(),
    ) {
        let config = MappingConfig::default();
        let mut out = vec![f32::NAN; edge_features_len(&graph)];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        mapped_edge_features(&state, &objects, &graph, &config, &mut rng, &mut out);
        let draw = MappingDraw::sample(&config, &mut ChaCha8Rng::seed_from_u64(seed));

        let observation = state.observation(&objects);
        let row = |k: usize| &observation[k * OBS_PER_OBJECT..][..OBS_PER_OBJECT];
        let position = |k: usize| [f64::from(row(k)[0]), f64::from(row(k)[1])];
        let pairs: Vec<_> = graph.ordered_pairs().collect();
        prop_assert_eq!(out.len(), pairs.len() * EDGE_FEATURES);
        for (features, &(a, b)) in out.chunks_exact(EDGE_FEATURES).zip(&pairs) {
            // Angles, colours and shapes are copied unchanged, and name the pair (a, b).
            prop_assert_eq!(&features[2..OBS_PER_OBJECT], &row(a)[2..]);
            prop_assert_eq!(&features[OBS_PER_OBJECT + 2..], &row(b)[2..]);
            let mappings = graph.mappings(a, b).unwrap();
            let (mover, partner) = transform_pair(position(a), position(b), mappings, &draw, &config);
            let got_mover = [f64::from(features[0]), f64::from(features[1])];
            let got_partner = [f64::from(features[13]), f64::from(features[14])];
            prop_assert!(close(got_mover, mover, 1e-4), "{got_mover:?} vs {mover:?}");
            prop_assert!(close(got_partner, partner, 1e-4));
            if mappings.is_empty() {
                // Untouched except for the shift, in both positions.
                prop_assert!(close(sub(got_mover, position(a)), draw.shift, 1e-4));
                prop_assert!(close(sub(got_partner, position(b)), draw.shift, 1e-4));
            }
        }
    }

    #[test]
    fn plain_features_are_the_observation_rows_of_each_pair(
        (state, objects, graph, _seed) in scenario(),
    ) {
        let states = [state.clone(), State::new(state.poses.iter().rev().copied().collect())];
        let mut out = vec![f32::NAN; 2 * edge_features_len(&graph)];
        edge_features(&states, &objects, &graph, &mut out);
        let mut expected = Vec::new();
        for s in &states {
            let observation = s.observation(&objects);
            for (a, b) in graph.ordered_pairs() {
                expected.extend_from_slice(&observation[a * OBS_PER_OBJECT..][..OBS_PER_OBJECT]);
                expected.extend_from_slice(&observation[b * OBS_PER_OBJECT..][..OBS_PER_OBJECT]);
            }
        }
        prop_assert_eq!(out, expected);
    }
}

fn three_objects() -> (State, Vec<ObjectSpec>) {
    let state = State::new(vec![
        Pose::new(3.0, 0.0, 0.1),
        Pose::new(0.0, 0.0, 0.2),
        Pose::new(10.0, 10.0, 0.3),
    ]);
    let objects = vec![
        ObjectSpec::new(Shape::Circle, Color::Blue),
        ObjectSpec::new(Shape::Square, Color::Green),
        ObjectSpec::new(Shape::Trapezoid, Color::Red),
    ];
    (state, objects)
}

#[test]
fn worked_examples_of_rotation_and_scale() {
    let config = MappingConfig::default();
    let quarter_turn = MappingDraw {
        angle: PI / 2.0,
        ..MappingDraw::IDENTITY
    };
    let (moved, partner) = transform_pair([3.0, 0.0], [0.0, 0.0], ROTATION, &quarter_turn, &config);
    assert!(close(moved, [0.0, 3.0], 1e-12) && partner == [0.0, 0.0]);

    for (scale, length) in [(10.0, 20.0), (0.1, 1.6), (2.0, 6.0), (1.0, 3.0)] {
        let draw = MappingDraw {
            scale,
            shift: [1.0, -2.0],
            ..MappingDraw::IDENTITY
        };
        let (moved, partner) = transform_pair([3.0, 0.0], [0.0, 0.0], SCALE, &draw, &config);
        assert_eq!(partner, [1.0, -2.0]);
        assert!(
            close(moved, [length + 1.0, -2.0], 1e-12),
            "ρ {scale}: {moved:?}"
        );
    }
    let (moved, _) = transform_pair(
        [5.0, 5.0],
        [5.0, 5.0],
        SCALE,
        &MappingDraw::IDENTITY,
        &config,
    );
    assert_eq!(
        moved,
        [5.0, 5.0],
        "a zero offset has no direction to scale along"
    );
}

#[test]
fn draws_cover_the_documented_ranges() {
    let config = MappingConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut per_scale = [0usize; SCALE_CHOICES.len()];
    let n = 7000;
    for _ in 0..n {
        let draw = MappingDraw::sample(&config, &mut rng);
        assert!((-PI..PI).contains(&draw.angle));
        assert!(draw.shift.iter().all(|d| (-10.0..10.0).contains(d)));
        let k = SCALE_CHOICES.iter().position(|&s| s == draw.scale).unwrap();
        per_scale[k] += 1;
    }
    for count in per_scale {
        assert!((800..1200).contains(&count), "{per_scale:?}");
    }

    let paper = MappingConfig {
        scale_sampling: ScaleSampling::Uniform {
            low: 0.1,
            high: 10.0,
        },
        ..config
    };
    for _ in 0..1000 {
        let scale = MappingDraw::sample(&paper, &mut rng).scale;
        assert!((0.1..10.0).contains(&scale));
    }
}

#[test]
fn turning_the_shift_off_zeroes_it_without_shifting_the_stream() {
    let on = MappingConfig::default();
    let off = MappingConfig {
        global_shift: false,
        ..on
    };
    let (mut rng_on, mut rng_off) = (ChaCha8Rng::seed_from_u64(4), ChaCha8Rng::seed_from_u64(4));
    let (with_shift, without) = (
        MappingDraw::sample(&on, &mut rng_on),
        MappingDraw::sample(&off, &mut rng_off),
    );
    assert_eq!(without.shift, [0.0, 0.0]);
    assert_ne!(with_shift.shift, [0.0, 0.0]);
    assert_eq!(
        (with_shift.angle, with_shift.scale),
        (without.angle, without.scale)
    );
    assert_eq!(rng_on.gen::<u64>(), rng_off.gen::<u64>());

    // Without flags and without the shift, Φ is the identity.
    let (state, objects) = three_objects();
    let graph = Graph::full(3);
    let mut mapped = vec![0.0; edge_features_len(&graph)];
    let mut plain = mapped.clone();
    mapped_edge_features(&state, &objects, &graph, &off, &mut rng_off, &mut mapped);
    edge_features(std::slice::from_ref(&state), &objects, &graph, &mut plain);
    assert_eq!(mapped, plain);
}

#[test]
fn the_shift_is_shared_by_every_pair_of_a_state() {
    let (state, objects) = three_objects();
    let graph = Graph::full(3);
    let mut plain = vec![0.0; edge_features_len(&graph)];
    let mut mapped = plain.clone();
    edge_features(std::slice::from_ref(&state), &objects, &graph, &mut plain);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    mapped_edge_features(
        &state,
        &objects,
        &graph,
        &MappingConfig::default(),
        &mut rng,
        &mut mapped,
    );
    let mut offsets = Vec::new();
    for (p, m) in plain
        .chunks_exact(EDGE_FEATURES)
        .zip(mapped.chunks_exact(EDGE_FEATURES))
    {
        for x in [0, OBS_PER_OBJECT] {
            offsets.push([m[x] - p[x], m[x + 1] - p[x + 1]]);
        }
    }
    assert_eq!(offsets.len(), 12);
    assert_ne!(offsets[0], [0.0, 0.0]);
    for offset in &offsets {
        let same =
            (offset[0] - offsets[0][0]).abs() < 1e-5 && (offset[1] - offsets[0][1]).abs() < 1e-5;
        assert!(same, "{offsets:?}");
    }
}

#[test]
#[should_panic(expected = "edge feature buffer size")]
fn a_wrong_buffer_size_is_refused() {
    let (state, objects) = three_objects();
    let mut out = vec![0.0; EDGE_FEATURES];
    edge_features(&[state], &objects, &Graph::full(3), &mut out);
}

/// A relation kind with an offset of the subject from the reference at which it holds: the
/// direction and length drawn inside the region of that kind, so that no draw is wasted.
fn satisfied_relation() -> impl Strategy<Value = (RelationKind, [f64; 2])> {
    let kinds = select(vec![
        RelationKind::RightOf,
        RelationKind::LeftOf,
        RelationKind::Above,
        RelationKind::Below,
        RelationKind::Close,
        RelationKind::Distance(4.5),
        RelationKind::Distance(5.5),
        RelationKind::FartherThan(5.0),
        RelationKind::Diagonal,
    ]);
    (kinds, 0.0..1.0f64, 0.0..1.0f64).prop_map(|(kind, u, v)| {
        let within = |centre: f64| centre + 0.3 * (2.0 * u - 1.0);
        let (direction, length) = match kind {
            RelationKind::RightOf => (within(0.0), 0.1 + 15.0 * v),
            RelationKind::LeftOf => (within(PI), 0.1 + 15.0 * v),
            RelationKind::Above => (within(PI / 2.0), 0.1 + 15.0 * v),
            RelationKind::Below => (within(-PI / 2.0), 0.1 + 15.0 * v),
            RelationKind::Close => (2.0 * PI * u, 0.01 + 2.48 * v),
            RelationKind::Distance(x) => (2.0 * PI * u, x - 0.49 + 0.98 * v),
            RelationKind::FartherThan(x) => (2.0 * PI * u, x + 0.01 + 10.0 * v),
            RelationKind::Diagonal => (0.01 + (PI / 2.0 - 0.02) * u, 0.1 + 15.0 * v),
        };
        (kind, [length * direction.cos(), length * direction.sin()])
    })
}

/// Whether `kind` holds with object 0 at `a` and object 1 at `b`.
fn holds(kind: RelationKind, a: [f64; 2], b: [f64; 2]) -> bool {
    let state = State::new(vec![Pose::new(a[0], a[1], 0.0), Pose::new(b[0], b[1], 0.0)]);
    Relation::new(kind, 0, 1).holds(&state)
}

proptest! {
    // The true hypothesis gives each goal edge these flags, so they must never break a goal:
    // a satisfying pair stays satisfying under every draw, mapped from either end.
    #[test]
    fn the_admitted_mappings_keep_a_relation_that_holds(
        (kind, offset) in satisfied_relation(),
        anchor in point(),
        draw in draw(),
    ) {
        let (a, b) = ([anchor[0] + offset[0], anchor[1] + offset[1]], anchor);
        prop_assert!(holds(kind, a, b), "the strategy drew a pair where {kind:?} fails");
        let admitted = admitted_mappings(kind);
        prop_assert!(!admitted.is_empty());
        let config = MappingConfig::default();
        let (moved_a, shifted_b) = transform_pair(a, b, admitted, &draw, &config);
        prop_assert!(holds(kind, moved_a, shifted_b), "{kind:?} broken moving the subject");
        let (moved_b, shifted_a) = transform_pair(b, a, admitted, &draw, &config);
        prop_assert!(holds(kind, shifted_a, moved_b), "{kind:?} broken moving the reference");
    }
}

#[test]
fn the_mappings_left_out_can_break_their_relation() {
    let config = MappingConfig::default();
    let quarter_turn = MappingDraw {
        angle: PI / 2.0,
        ..MappingDraw::IDENTITY
    };
    let tenfold = MappingDraw {
        scale: 10.0,
        ..MappingDraw::IDENTITY
    };
    // Rotation turns "right of" into "above"; scaling pulls a close pair 20 apart.
    let (a, b) = ([2.0, 0.0], [0.0, 0.0]);
    assert!(holds(RelationKind::RightOf, a, b) && holds(RelationKind::Close, a, b));
    let (turned, anchor) = transform_pair(a, b, ROTATION, &quarter_turn, &config);
    assert!(!holds(RelationKind::RightOf, turned, anchor));
    let (stretched, anchor) = transform_pair(a, b, SCALE, &tenfold, &config);
    assert!(!holds(RelationKind::Close, stretched, anchor));
    assert_eq!(admitted_mappings(RelationKind::RightOf), SCALE);
    assert_eq!(admitted_mappings(RelationKind::Close), ROTATION);
}
