//! The simulated people of `--oracle SPEC`: their rates on many states, the boundary model's
//! monotonicity in the margin, myopia, determinism, and the spec's grammar.

use gem_learn::oracle::{Answer, OracleSpec, Semantics, SimulatedOracle, DEFAULT_BOUNDARY_BETA};
use gem_learn::seed::Seeds;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use watchmove::{sampler, Goal, Pose, Relation, RelationKind, State};

fn task(name: &str) -> (watchmove::Scenario, Goal) {
    watchmove::task::builtin(name)
        .expect("built-in task")
        .into_parts()
}

/// The goal of the task and `count` random feasible layouts of it.
fn states(name: &str, count: usize) -> (Goal, Vec<State>) {
    let (scenario, goal) = task(name);
    let feasibility = scenario.feasibility();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states = (0..count)
        .filter_map(|_| sampler::uniform(&feasibility, &scenario.train, &mut rng))
        .collect();
    (goal, states)
}

fn spec(text: &str) -> OracleSpec {
    text.parse().expect("a valid spec")
}

#[test]
fn mistakes_flip_the_exact_verdict_at_their_rate() {
    let (goal, states) = states("task1", 4000);
    let exact = SimulatedOracle::new(goal.clone());
    let noisy = SimulatedOracle::with_spec(goal, spec("mistakes:0.1"), Seeds::new(3));
    let flipped = states
        .iter()
        .enumerate()
        .filter(|(i, s)| {
            let truth = exact.answer_state(*i, s);
            noisy.answer_state(*i, s) != truth
        })
        .count();
    let rate = flipped as f64 / states.len() as f64;
    // Binomial(4000, 0.1): standard error 0.0047; four of them either side.
    assert!((rate - 0.1).abs() < 0.019, "flip rate {rate}");
}

#[test]
fn skips_come_at_their_rate_and_never_otherwise() {
    let (goal, states) = states("task5", 4000);
    let skipping = SimulatedOracle::with_spec(goal.clone(), spec("skips:0.2"), Seeds::new(1));
    let exact = SimulatedOracle::new(goal);
    let mut skips = 0;
    for (i, s) in states.iter().enumerate() {
        match skipping.answer_state(i, s) {
            Answer::Skip => skips += 1,
            answer => assert_eq!(answer, exact.answer_state(i, s), "only skips are wrong"),
        }
    }
    let rate = f64::from(skips) / states.len() as f64;
    assert!((rate - 0.2).abs() < 0.025, "skip rate {rate}");
}

#[test]
fn the_boundary_model_accepts_more_the_deeper_inside() {
    // right_of(0, 1) on hand-made states: object 0 at 3 m, swept through the cone's edge.
    let goal = Goal::new(vec![Relation::new(RelationKind::RightOf, 0, 1)]);
    let at = |degrees: f64| {
        let r = degrees.to_radians();
        State::new(vec![
            Pose::new(16.0 + 3.0 * r.cos(), 12.0 + 3.0 * r.sin(), 0.0),
            Pose::new(16.0, 12.0, 0.0),
        ])
    };
    let unsure = SimulatedOracle::with_spec(goal.clone(), spec("boundary:4"), Seeds::new(2));
    let draws = 2000;
    let mut previous = 1.1;
    for degrees in [0.0, 10.0, 16.0, 18.0, 20.0, 26.0, 40.0] {
        let state = at(degrees);
        let accepted = (0..draws)
            .filter(|&i| unsure.answer_state(i, &state) == Answer::Accept)
            .count() as f64
            / draws as f64;
        let margin = goal.margin(&state);
        let expected = 1.0 / (1.0 + (-4.0 * margin).exp());
        assert!(
            (accepted - expected).abs() < 0.04,
            "{degrees}°: accepted {accepted}, logistic {expected}"
        );
        assert!(
            accepted <= previous + 0.02,
            "monotone in the margin at {degrees}°"
        );
        previous = accepted;
    }
    assert_eq!(spec("boundary").boundary, Some(DEFAULT_BOUNDARY_BETA));
}

#[test]
fn a_myopic_person_ignores_the_other_relations() {
    let (goal, states) = states("task5", 600);
    let myopic = SimulatedOracle::with_spec(goal.clone(), spec("myopic:1"), Seeds::new(7));
    let judged = myopic.judged_relations().to_vec();
    assert_eq!(judged.len(), 1);
    let only = Goal::new(judged.clone());
    let mut disagreements_with_the_goal = 0;
    for (i, s) in states.iter().enumerate() {
        let answer = myopic.answer_state(i, s);
        assert_eq!(
            answer == Answer::Accept,
            only.holds(s),
            "judges its one relation"
        );
        if (answer == Answer::Accept) != goal.holds(s) {
            disagreements_with_the_goal += 1;
        }
    }
    assert!(
        disagreements_with_the_goal > 0,
        "the other relations are ignored"
    );
    // The same K for the whole session, from the seed alone.
    let again = SimulatedOracle::with_spec(goal.clone(), spec("myopic:1"), Seeds::new(7));
    assert_eq!(again.judged_relations(), judged.as_slice());
    let all = SimulatedOracle::with_spec(goal.clone(), spec("myopic:9"), Seeds::new(7));
    assert_eq!(all.judged_relations().len(), goal.relations().len());
}

#[test]
fn a_noisy_person_is_deterministic_per_seed_and_query() {
    let (goal, states) = states("task1", 200);
    let person = spec("boundary:4,mistakes:0.05,skips:0.1");
    let a = SimulatedOracle::with_spec(goal.clone(), person, Seeds::new(11));
    let b = SimulatedOracle::with_spec(goal.clone(), person, Seeds::new(11));
    let other = SimulatedOracle::with_spec(goal, person, Seeds::new(12));
    let answers = |o: &SimulatedOracle| -> Vec<Answer> {
        states
            .iter()
            .enumerate()
            .map(|(i, s)| o.answer_state(i, s))
            .collect()
    };
    assert_eq!(answers(&a), answers(&b));
    assert_ne!(answers(&a), answers(&other));
}

#[test]
fn specs_parse_print_and_refuse_bad_forms() {
    for (text, canonical) in [
        ("exact", "exact"),
        ("lenient", "lenient"),
        ("mistakes:0.1", "mistakes:0.1"),
        ("skips:0.2", "skips:0.2"),
        ("boundary:4", "boundary:4"),
        ("myopic:2", "myopic:2"),
        ("mistakes:0.05,boundary:4", "boundary:4,mistakes:0.05"),
        (" boundary : 2 , skips:0.1 ", "boundary:2,skips:0.1"),
    ] {
        let parsed = spec(text);
        assert_eq!(parsed.to_string(), canonical, "{text}");
        assert_eq!(spec(canonical), parsed, "{canonical} round-trips");
    }
    assert!(spec("exact").is_exact() && !spec("exact").is_noisy());
    assert_eq!(spec("lenient").semantics, Semantics::Lenient);
    assert_eq!(
        spec("boundary:4,mistakes:0.05").slug(),
        "boundary-4_mistakes-0.05"
    );
    for bad in [
        "mistakes:1.5",
        "mistakes:1",
        "mistakes:-0.1",
        "mistakes",
        "boundary:-1",
        "boundary:0",
        "boundary:x",
        "myopic:0",
        "myopic",
        "nonsense",
        "exact,mistakes:0.1",
        "mistakes:0.1,mistakes:0.2",
        "lenient,boundary:4",
        "",
    ] {
        let err = bad.parse::<OracleSpec>().expect_err(bad);
        assert!(err.contains("allowed: exact, lenient"), "{bad}: {err}");
    }
}
