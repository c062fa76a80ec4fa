//! Named random streams derived from one run seed.

use gem_learn::seed::Seeds;
use rand::{Rng, RngCore};
use rand_chacha::ChaCha8Rng;

fn first_numbers(mut rng: ChaCha8Rng) -> Vec<u64> {
    (0..8).map(|_| rng.next_u64()).collect()
}

#[test]
fn the_same_seed_and_name_give_the_same_numbers() {
    assert_eq!(
        first_numbers(Seeds::new(7).stream("mairl")),
        first_numbers(Seeds::new(7).stream("mairl"))
    );
    assert_eq!(
        first_numbers(Seeds::new(7).substream("query", 3)),
        first_numbers(Seeds::new(7).substream("query", 3))
    );
    assert_eq!(Seeds::new(7).run_seed(), 7);
}

#[test]
fn names_seeds_and_indices_give_different_streams() {
    let seeds = Seeds::new(7);
    let streams = [
        first_numbers(seeds.stream("mairl")),
        first_numbers(seeds.stream("proposals")),
        first_numbers(seeds.stream("mairL")),
        first_numbers(seeds.stream("")),
        first_numbers(Seeds::new(8).stream("mairl")),
        first_numbers(seeds.substream("mairl", 0)),
        first_numbers(seeds.substream("mairl", 1)),
        first_numbers(seeds.substream("proposals", 0)),
        first_numbers(Seeds::new(8).substream("mairl", 0)),
    ];
    for (a, first) in streams.iter().enumerate() {
        for second in &streams[a + 1..] {
            assert_ne!(first, second);
        }
    }
}

#[test]
fn drawing_from_one_stream_does_not_move_another() {
    let seeds = Seeds::new(42);
    let alone = first_numbers(seeds.stream("mappings"));
    let mut busy = seeds.stream("mairl");
    for _ in 0..10_000 {
        busy.gen::<f64>();
    }
    let mappings = seeds.stream("mappings");
    assert_eq!(first_numbers(mappings), alone);
}

#[test]
fn substreams_do_not_depend_on_the_order_they_are_made_in() {
    let seeds = Seeds::new(1);
    let forwards: Vec<_> = (0..4)
        .map(|k| first_numbers(seeds.substream("candidates", k)))
        .collect();
    let mut backwards: Vec<_> = (0..4)
        .rev()
        .map(|k| first_numbers(seeds.substream("candidates", k)))
        .collect();
    backwards.reverse();
    assert_eq!(forwards, backwards);
}

#[test]
fn the_derivation_is_pinned() {
    // Changing the derivation changes every run of the project: this pins it.
    assert_eq!(Seeds::new(0).stream("mairl").next_u64(), PINNED_STREAM);
    assert_eq!(
        Seeds::new(0).substream("mairl", 5).next_u64(),
        PINNED_SUBSTREAM
    );
}

const PINNED_STREAM: u64 = 17_985_639_294_197_430_395;
const PINNED_SUBSTREAM: u64 = 11_765_099_534_621_499_630;
