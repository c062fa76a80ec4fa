//! The vector environment: a batch is the same bit for bit for the same seeds and on any
//! number of threads, equal to the single environments stepped one by one, restarts an ended
//! episode on the next step (after truncation and after termination), and refuses bad calls
//! without moving anything.

use watchmove::env::{StartLayout, WatchMoveEnv};
use watchmove::task::builtin;
use watchmove::vector::{BatchStep, Seeds, VectorEnv, VectorError};
use watchmove::{Scenario, State};

fn scenario(name: &str) -> Scenario {
    builtin(name).expect("a built-in task").scenario
}

/// Random layouts, 6-step episodes: resets happen inside a short run.
fn random_env(scenario: &Scenario) -> WatchMoveEnv {
    WatchMoveEnv::new(scenario)
        .with_start(StartLayout::Random)
        .with_max_episode_steps(6)
}

/// A reproducible stream of batches of valid actions (a small LCG: no test dependency).
fn action_batches(num_envs: usize, size: usize, steps: usize) -> Vec<Vec<usize>> {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..steps)
        .map(|_| {
            (0..num_envs)
                .map(|_| {
                    x = x
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    (x >> 33) as usize % size
                })
                .collect()
        })
        .collect()
}

/// Every float as its bits, so that equality is bit for bit (and -0.0 differs from 0.0).
fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// The reset and every batch of a run, as bits.
fn trajectory(task: &str, num_envs: usize, threads: usize, seed: u64) -> Vec<Vec<u32>> {
    let scenario = scenario(task);
    let mut envs =
        VectorEnv::new(num_envs, Some(threads), |_| random_env(&scenario)).expect("valid");
    let size = envs.action_space_size();
    let mut out = vec![bits(&envs.reset(Seeds::From(seed)).expect("reset"))];
    for actions in action_batches(num_envs, size, 14) {
        let batch = envs.step(&actions).expect("valid actions");
        let mut step = bits(&batch.observations);
        step.extend(batch.rewards.iter().map(|r| r.to_bits() as u32));
        step.extend(
            batch
                .terminated
                .iter()
                .chain(&batch.truncated)
                .map(|&b| b as u32),
        );
        out.push(step);
    }
    out
}

#[test]
fn same_seeds_same_batches_on_any_number_of_threads() {
    let one = trajectory("task8", 7, 1, 5);
    assert_eq!(one, trajectory("task8", 7, 1, 5), "same seed, same run");
    assert_eq!(one, trajectory("task8", 7, 2, 5), "two threads");
    assert_eq!(
        one,
        trajectory("task8", 7, 3, 5),
        "three threads, uneven runs"
    );
    assert_ne!(
        one,
        trajectory("task8", 7, 1, 6),
        "another seed, another run"
    );
}

#[test]
fn a_batch_equals_the_single_environments_stepped_one_by_one() {
    let scenario = scenario("task6");
    let n = 5;
    let mut envs = VectorEnv::new(n, Some(2), |_| random_env(&scenario)).expect("valid");
    let mut singles: Vec<WatchMoveEnv> = (0..n).map(|_| random_env(&scenario)).collect();
    let observations = envs.reset(Seeds::From(20)).expect("reset");
    let size = envs.observation_size();
    for (i, single) in singles.iter_mut().enumerate() {
        let alone = single.reset(Some(20 + i as u64));
        assert_eq!(bits(&observations[i * size..(i + 1) * size]), bits(&alone));
    }
    // A single environment with the next-step autoreset done by hand.
    let mut ended = vec![false; n];
    let mut batch = BatchStep::default();
    for actions in action_batches(n, singles[0].action_space_size(), 20) {
        envs.step_into(&actions, &mut batch).expect("valid actions");
        for (i, single) in singles.iter_mut().enumerate() {
            let (observation, reward, terminated, truncated) = if ended[i] {
                (single.reset(None), 0.0, false, false)
            } else {
                let o = single.step(actions[i]).expect("valid action");
                (o.observation, o.reward, o.terminated, o.truncated)
            };
            ended[i] = terminated || truncated;
            assert_eq!(
                bits(&batch.observations[i * size..(i + 1) * size]),
                bits(&observation)
            );
            assert_eq!(batch.rewards[i].to_bits(), reward.to_bits());
            assert_eq!(
                (batch.terminated[i], batch.truncated[i]),
                (terminated, truncated)
            );
            assert_eq!(envs.envs()[i].state(), single.state());
        }
    }
    assert!(ended.iter().any(|&e| e) || batch.truncated.iter().any(|&t| t));
}

#[test]
fn truncation_resets_on_the_next_step_ignoring_the_action() {
    let scenario = scenario("task1");
    let mut envs = VectorEnv::new(2, Some(1), |_| {
        WatchMoveEnv::new(&scenario).with_max_episode_steps(3)
    })
    .expect("valid");
    let start = envs.reset(Seeds::From(0)).expect("reset");
    let up = [0, 0];
    let mut last = BatchStep::default();
    for step in 0..3 {
        last = envs.step(&up).expect("valid actions");
        assert_eq!(last.truncated, vec![step == 2; 2]);
        assert_eq!(last.terminated, vec![false; 2]);
    }
    assert_ne!(last.observations, start);
    let reset = envs.step(&up).expect("valid actions");
    assert_eq!(bits(&reset.observations), bits(&start));
    assert_eq!(reset.rewards, vec![0.0; 2]);
    assert_eq!(
        (reset.terminated, reset.truncated),
        (vec![false; 2], vec![false; 2])
    );
    assert!(envs.envs().iter().all(|e| e.elapsed_steps() == 0));
    let moved = envs.step(&up).expect("valid actions");
    assert_ne!(moved.observations, start);
    assert!(envs.envs().iter().all(|e| e.elapsed_steps() == 1));
}

#[test]
fn termination_resets_only_that_environment() {
    let scenario = scenario("task1");
    // Environment 0 ends its episode when object 0 is below y = 19.5; environment 1 never.
    let mut envs = VectorEnv::new(2, Some(2), |i| {
        let env = WatchMoveEnv::new(&scenario).with_max_episode_steps(usize::MAX);
        if i == 0 {
            env.with_reward(Box::new(|s: &State| s.poses[0].y))
                .with_termination(Box::new(|s: &State| s.poses[0].y < 19.5))
        } else {
            env
        }
    })
    .expect("valid");
    let start = envs.reset(Seeds::Continue).expect("reset");
    let size = envs.observation_size();
    let down = [1, 1];
    let mut steps = 0;
    let ended = loop {
        let batch = envs.step(&down).expect("valid actions");
        steps += 1;
        assert!(!batch.terminated[1] && !batch.truncated.iter().any(|&t| t));
        if batch.terminated[0] {
            break batch;
        }
        assert!(steps < 40, "object 0 never got below y = 19.5");
    };
    assert!(ended.rewards[0] < 19.5);
    let next = envs.step(&down).expect("valid actions");
    assert_eq!(bits(&next.observations[..size]), bits(&start[..size]));
    assert_eq!(next.rewards[0], 0.0);
    assert!(!next.terminated[0]);
    assert_eq!(envs.envs()[0].elapsed_steps(), 0);
    assert_eq!(envs.envs()[1].elapsed_steps(), steps + 1);
}

#[test]
fn seeds_from_each_and_continue() {
    let scenario = scenario("task7");
    let make = |_| random_env(&scenario);
    let mut a = VectorEnv::new(3, Some(1), make).expect("valid");
    let mut b = VectorEnv::new(3, Some(1), make).expect("valid");
    let from = a.reset(Seeds::From(9)).expect("reset");
    assert_eq!(from, b.reset(Seeds::Each(&[9, 10, 11])).expect("reset"));
    // Without seeds the streams continue, alike in both, and differ from a fresh seeding.
    let next = a.reset(Seeds::Continue).expect("reset");
    assert_eq!(next, b.reset(Seeds::Continue).expect("reset"));
    assert_ne!(next, from);
    assert_eq!(a.reset(Seeds::From(9)).expect("reset"), from);
}

#[test]
fn bad_calls_are_refused_and_change_nothing() {
    let three_objects = scenario("task1");
    let four_objects = scenario("task7");
    let make = |_| WatchMoveEnv::new(&three_objects);
    assert!(matches!(
        VectorEnv::new(0, None, make),
        Err(VectorError::NoEnvironments)
    ));
    assert!(matches!(
        VectorEnv::new(2, Some(0), make),
        Err(VectorError::NoThreads)
    ));
    let mixed = VectorEnv::new(3, None, |i| {
        WatchMoveEnv::new(if i == 2 {
            &four_objects
        } else {
            &three_objects
        })
    });
    assert!(matches!(
        mixed,
        Err(VectorError::MismatchedEnvironments { index: 2, .. })
    ));

    let mut envs = VectorEnv::new(3, Some(8), make).expect("valid");
    assert_eq!(
        (envs.num_envs(), envs.threads()),
        (3, 3),
        "threads ≤ num_envs"
    );
    assert!(matches!(
        envs.step(&[0, 0, 0]),
        Err(VectorError::NotStarted)
    ));
    assert!(matches!(
        envs.reset(Seeds::Each(&[1, 2])),
        Err(VectorError::SeedCount {
            given: 2,
            expected: 3
        })
    ));
    assert!(matches!(
        envs.reset(Seeds::From(u64::MAX - 1)),
        Err(VectorError::SeedOverflow { last: 2, .. })
    ));
    envs.reset(Seeds::From(0)).expect("reset");
    envs.step(&[0, 1, 2]).expect("valid actions");
    let before: Vec<State> = envs.envs().iter().map(WatchMoveEnv::state).collect();
    let error = envs.step(&[0, 1, 33]).expect_err("33 is out of range");
    assert_eq!(
        error.to_string(),
        "actions[2]: action 33 is out of range: the action space is 0..33"
    );
    assert!(matches!(
        envs.step(&[0, 1]),
        Err(VectorError::ActionCount {
            given: 2,
            expected: 3
        })
    ));
    let after: Vec<State> = envs.envs().iter().map(WatchMoveEnv::state).collect();
    assert_eq!(before, after);
    assert!(envs.envs().iter().all(|e| e.elapsed_steps() == 1));
}

#[test]
fn step_into_reuses_a_batch_of_any_size() {
    let scenario = scenario("task3");
    let make = |_| random_env(&scenario);
    let mut a = VectorEnv::new(4, Some(2), make).expect("valid");
    let mut b = VectorEnv::new(4, Some(2), make).expect("valid");
    a.reset(Seeds::From(1)).expect("reset");
    let mut observations = vec![f32::NAN; 3];
    b.reset_into(Seeds::From(1), &mut observations)
        .expect("reset");
    assert_eq!(observations.len(), 4 * b.observation_size());
    let mut batch = BatchStep::new(1, 1);
    for actions in action_batches(4, 33, 8) {
        b.step_into(&actions, &mut batch).expect("valid actions");
        assert_eq!(a.step(&actions).expect("valid actions"), batch);
    }
}

#[test]
fn a_vector_environment_can_move_between_threads() {
    fn send_and_sync<T: Send + Sync>() {}
    send_and_sync::<VectorEnv>();
}
