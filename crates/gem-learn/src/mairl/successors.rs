//! The candidate successors of a state, how the policy scores them, and the transposition cache
//! that lets repeated states skip the one-step model.
//!
//! Two facts make this fast without changing any result:
//! - every generator episode starts at the same state, and `stop` (and moves of different
//!   objects taken in either order) lead to bit-identical states, so the first levels of the
//!   episode tree repeat exactly: their successor sets are kept, keyed by the exact bits of the
//!   state;
//! - the reward network is a mean of one MLP over ordered pairs, and a move of one object
//!   changes only the rows of the pairs that contain it, so the `K × P` rows of a successor set
//!   hold many duplicates (all pairs without the moving object, and the whole `stop` successor).
//!   Each node scores its distinct rows only and averages per successor, in pair order, exactly
//!   as [`EdgeMlp::score_states`] would.

use std::cell::RefCell;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::rc::Rc;
use std::time::{Duration, Instant};

use watchmove::state::write_observation;
use watchmove::{Dynamics, ObjectSpec, State, OBS_PER_OBJECT};

use crate::nn::{EdgeMlp, Workspace, EDGE_FEATURES};

/// The exact bits of a state's poses: equal keys mean bit-identical states.
pub(crate) type StateKey = Box<[u64]>;

/// A hash map keyed by pose bits, with a hasher much cheaper than the default SipHash (the
/// keys are our own states, so there is no adversary to resist).
pub(crate) type BitsMap<K, V> = HashMap<K, V, BuildHasherDefault<BitsHasher>>;

/// Multiply–rotate hashing of 64-bit words, finished with a xor-shift–multiply so that the low
/// bits (hashbrown's bucket index) depend on every input bit: pose bits of round coordinates
/// end in long runs of zeros.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct BitsHasher(u64);

impl Hasher for BitsHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (self.0.rotate_left(23) ^ value).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    fn write_usize(&mut self, value: usize) {
        self.write_u64(value as u64);
    }

    fn finish(&self) -> u64 {
        let mut z = self.0 ^ (self.0 >> 31);
        z = z.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z ^ (z >> 29)
    }
}

/// The key of `state`.
pub(crate) fn state_key(state: &State) -> StateKey {
    state
        .poses
        .iter()
        .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.angle.to_bits()])
        .collect()
}

/// One distinct edge row of a successor set: the ordered pair `(a, b)` read from successor
/// `source`.
#[derive(Debug, Clone, Copy)]
struct UniqueEdge {
    source: u16,
    a: u8,
    b: u8,
}

/// What the policy's network last computed for a node, tagged with the version of the network.
#[derive(Debug, Default)]
struct ScoreMemo {
    version: Option<u64>,
    /// `h(s')` per successor.
    values: Vec<f32>,
    /// `logsumexp_k β·h(s'_k)`.
    log_normaliser: f64,
}

/// A state and its candidate successors under every move of every active object (in the order
/// of [`Dynamics::successors`]), with the plan for scoring them.
#[derive(Debug)]
pub(crate) struct Node {
    pub(crate) state: State,
    pub(crate) successors: Vec<State>,
    unique_edges: Vec<UniqueEdge>,
    /// `K × P` indices into `unique_edges`: the rows of successor `k`, in pair order.
    rows_of_successor: Vec<u16>,
    memo: RefCell<ScoreMemo>,
}

impl Node {
    /// The node of `state`, stepping the one-step model for every candidate action.
    pub(crate) fn build(
        state: State,
        dynamics: &mut Dynamics,
        active: &[usize],
        pairs: &[(usize, usize)],
    ) -> Node {
        let successors: Vec<State> = dynamics
            .successors(&state, active)
            .into_iter()
            .map(|(_, next)| next)
            .collect();
        Self::with_successors(state, successors, pairs)
    }

    fn with_successors(state: State, successors: Vec<State>, pairs: &[(usize, usize)]) -> Node {
        let rows = successors.len() * pairs.len();
        let mut seen: BitsMap<(usize, usize, [u64; 6]), u16> =
            BitsMap::with_capacity_and_hasher(rows, Default::default());
        let mut unique_edges = Vec::new();
        let mut rows_of_successor = Vec::with_capacity(rows);
        for (k, next) in successors.iter().enumerate() {
            for &(a, b) in pairs {
                let (pa, pb) = (&next.poses[a], &next.poses[b]);
                let bits = [pa.x, pa.y, pa.angle, pb.x, pb.y, pb.angle].map(f64::to_bits);
                let index = *seen.entry((a, b, bits)).or_insert_with(|| {
                    unique_edges.push(UniqueEdge {
                        source: u16::try_from(k).expect("fewer than 65 536 successors"),
                        a: u8::try_from(a).expect("fewer than 256 objects"),
                        b: u8::try_from(b).expect("fewer than 256 objects"),
                    });
                    u16::try_from(unique_edges.len() - 1).expect("fewer than 65 536 rows")
                });
                rows_of_successor.push(index);
            }
        }
        Node {
            state,
            successors,
            unique_edges,
            rows_of_successor,
            memo: RefCell::new(ScoreMemo::default()),
        }
    }

    /// Number of candidate successors.
    pub(crate) fn len(&self) -> usize {
        self.successors.len()
    }

    /// Edge rows this node evaluates per scoring (after removing duplicates).
    #[cfg(test)]
    pub(crate) fn unique_edge_count(&self) -> usize {
        self.unique_edges.len()
    }
}

/// Scores nodes with the policy's network `h`, remembering the result per node until the
/// network's version changes. Owns its scratch buffers.
#[derive(Debug)]
pub(crate) struct PolicyScorer {
    objects: Vec<ObjectSpec>,
    pairs_per_state: usize,
    beta: f64,
    version: u64,
    ws: Workspace<f32>,
    observations: Vec<f32>,
    rows: Vec<f32>,
    edge_values: Vec<f32>,
    /// Distinct edge rows evaluated so far.
    pub(crate) edges_scored: u64,
    /// Nodes scored (memo misses).
    pub(crate) nodes_scored: u64,
    /// Wall time spent scoring.
    pub(crate) time: Duration,
}

impl PolicyScorer {
    pub(crate) fn new(objects: &[ObjectSpec], pairs_per_state: usize, beta: f64) -> Self {
        PolicyScorer {
            objects: objects.to_vec(),
            pairs_per_state,
            beta,
            version: 0,
            ws: Workspace::new(),
            observations: Vec::new(),
            rows: Vec::new(),
            edge_values: Vec::new(),
            edges_scored: 0,
            nodes_scored: 0,
            time: Duration::ZERO,
        }
    }

    /// Declares that the policy's network changed: every memo is stale from now on.
    pub(crate) fn set_version(&mut self, version: u64) {
        self.version = version;
    }

    /// `β·h(s'_k) − logsumexp_j β·h(s'_j)`: the policy's log-probability of successor `k`.
    pub(crate) fn log_prob(&mut self, h: &EdgeMlp<f32>, node: &Node, k: usize) -> f64 {
        self.ensure_scored(h, node);
        let memo = node.memo.borrow();
        self.beta * f64::from(memo.values[k]) - memo.log_normaliser
    }

    /// Calls `f` with `h(s')` of every successor and `logsumexp β·h(s')`.
    pub(crate) fn with_values<R>(
        &mut self,
        h: &EdgeMlp<f32>,
        node: &Node,
        f: impl FnOnce(&[f32], f64) -> R,
    ) -> R {
        self.ensure_scored(h, node);
        let memo = node.memo.borrow();
        f(&memo.values, memo.log_normaliser)
    }

    fn ensure_scored(&mut self, h: &EdgeMlp<f32>, node: &Node) {
        if node.memo.borrow().version == Some(self.version) {
            return;
        }
        let start = Instant::now();
        let n = self.objects.len();
        let state_len = n * OBS_PER_OBJECT;
        self.observations.resize(node.len() * state_len, 0.0);
        for (next, out) in node
            .successors
            .iter()
            .zip(self.observations.chunks_exact_mut(state_len))
        {
            write_observation(next, &self.objects, out);
        }
        self.rows.clear();
        for edge in &node.unique_edges {
            let observation = &self.observations[usize::from(edge.source) * state_len..];
            let row = |object: u8| {
                let start = usize::from(object) * OBS_PER_OBJECT;
                &observation[start..start + OBS_PER_OBJECT]
            };
            self.rows.extend_from_slice(row(edge.a));
            self.rows.extend_from_slice(row(edge.b));
        }
        let edges = node.unique_edges.len();
        self.edge_values.resize(edges, 0.0);
        // An edge row is the observation of a two-object state scored on its pair (0, 1).
        h.score_states(
            &self.rows,
            2,
            &[(0, 1)],
            &mut self.ws,
            &mut self.edge_values,
        );
        debug_assert_eq!(self.rows.len(), edges * EDGE_FEATURES);

        let mut memo = node.memo.borrow_mut();
        memo.values.clear();
        let count = self.pairs_per_state as f32;
        for rows in node.rows_of_successor.chunks_exact(self.pairs_per_state) {
            // Summed in pair order from zero, then divided: the same rounding as a whole-state
            // forward pass.
            let mut sum = 0.0f32;
            for &row in rows {
                sum += self.edge_values[usize::from(row)];
            }
            memo.values.push(sum / count);
        }
        memo.log_normaliser = log_sum_exp(memo.values.iter().map(|&v| self.beta * f64::from(v)));
        memo.version = Some(self.version);
        drop(memo);
        self.edges_scored += edges as u64;
        self.nodes_scored += 1;
        self.time += start.elapsed();
    }
}

/// `log Σ exp(x)`, stable for large `x`; `−∞` for no terms.
pub(crate) fn log_sum_exp(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + values.map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// Nodes of recently visited states, bounded in number: a two-generation approximation of
/// least-recently-used. A lookup promotes a node of the old generation into the current one;
/// when the current generation is full the old one is dropped. What the cache keeps changes
/// the speed only, never a result: a node is a pure function of its state.
#[derive(Debug)]
pub(crate) struct SuccessorCache {
    capacity: usize,
    current: BitsMap<StateKey, Rc<Node>>,
    previous: BitsMap<StateKey, Rc<Node>>,
    active: Vec<usize>,
    pairs: Vec<(usize, usize)>,
    /// Lookups answered from the cache.
    pub(crate) hits: u64,
    /// Nodes built (one-step model called for every candidate action).
    pub(crate) misses: u64,
    /// Wall time spent building nodes (mostly the one-step model).
    pub(crate) build_time: Duration,
}

impl SuccessorCache {
    /// A cache holding at most about `capacity` nodes (0 disables it).
    pub(crate) fn new(capacity: usize, active: &[usize], pairs: &[(usize, usize)]) -> Self {
        SuccessorCache {
            capacity,
            current: BitsMap::default(),
            previous: BitsMap::default(),
            active: active.to_vec(),
            pairs: pairs.to_vec(),
            hits: 0,
            misses: 0,
            build_time: Duration::ZERO,
        }
    }

    /// The node of `state`, built with `dynamics` unless cached.
    pub(crate) fn node(&mut self, state: &State, dynamics: &mut Dynamics) -> Rc<Node> {
        let key = state_key(state);
        if let Some(node) = self.current.get(&key) {
            self.hits += 1;
            return Rc::clone(node);
        }
        let node = match self.previous.remove(&key) {
            Some(node) => {
                self.hits += 1;
                node
            }
            None => {
                self.misses += 1;
                self.build(state.clone(), dynamics)
            }
        };
        if self.capacity > 0 {
            if self.current.len() >= self.capacity.div_ceil(2) {
                self.previous = std::mem::take(&mut self.current);
            }
            self.current.insert(key, Rc::clone(&node));
        }
        node
    }

    /// A node built now and not cached (the expert's states).
    pub(crate) fn build(&mut self, state: State, dynamics: &mut Dynamics) -> Rc<Node> {
        let start = Instant::now();
        let node = Rc::new(Node::build(state, dynamics, &self.active, &self.pairs));
        self.build_time += start.elapsed();
        node
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Graph;
    use rand::SeedableRng;
    use watchmove::{Color, Pose, Shape};

    fn objects() -> Vec<ObjectSpec> {
        [
            (Shape::Circle, Color::Orange),
            (Shape::Square, Color::Green),
            (Shape::Rectangle, Color::Red),
        ]
        .into_iter()
        .map(|(shape, color)| ObjectSpec::new(shape, color))
        .collect()
    }

    fn state(x0: f64) -> State {
        State::new(vec![
            Pose::new(x0, 3.0, 0.1),
            Pose::new(10.0, 12.0, 0.0),
            Pose::new(20.0, 5.0, -0.4),
        ])
    }

    #[test]
    fn deduplicated_scoring_equals_whole_state_scoring_bit_for_bit() {
        let objects = objects();
        let pairs: Vec<_> = Graph::full(3).ordered_pairs().collect();
        // Successors that share objects with each other, as moves of one object do.
        let successors: Vec<State> = [4.0, 4.5, 4.0, 7.25, 4.0]
            .into_iter()
            .enumerate()
            .map(|(k, x0)| {
                let mut s = state(x0);
                if k == 3 {
                    s.poses[2].angle = 1.0;
                }
                s
            })
            .collect();
        let node = Node::with_successors(state(4.0), successors.clone(), &pairs);
        // Distinct rows: state(4.0) has 6; 4.5 and 7.25 change the 4 pairs with object 0, the
        // angle change of object 2 in the 4th successor also changes the pair (1, 2) and (2, 1).
        assert_eq!(node.unique_edge_count(), 6 + 4 + 6);

        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let h = EdgeMlp::<f32>::new(Default::default(), &mut rng).expect("valid network");
        let mut scorer = PolicyScorer::new(&objects, pairs.len(), 0.3);
        let observations: Vec<f32> = successors
            .iter()
            .flat_map(|s| s.observation(&objects))
            .collect();
        let mut expected = vec![0.0; successors.len()];
        h.score_states(
            &observations,
            3,
            &pairs,
            &mut Workspace::new(),
            &mut expected,
        );
        let (values, lse) = scorer.with_values(&h, &node, |v, lse| (v.to_vec(), lse));
        assert_eq!(
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        let direct = log_sum_exp(expected.iter().map(|&v| 0.3 * f64::from(v)));
        assert_eq!(lse, direct);
        // log π sums to one over the successors.
        let total: f64 = (0..node.len())
            .map(|k| scorer.log_prob(&h, &node, k).exp())
            .sum();
        assert!((total - 1.0).abs() < 1e-12);
        assert_eq!(scorer.nodes_scored, 1, "scored once per network version");
        scorer.set_version(1);
        scorer.log_prob(&h, &node, 0);
        assert_eq!(scorer.nodes_scored, 2, "a new version scores again");
    }

    #[test]
    fn log_sum_exp_is_stable_and_exact_on_small_cases() {
        assert_eq!(log_sum_exp([0.0f64].into_iter()), 0.0);
        assert!((log_sum_exp([0.0, 0.0].into_iter()) - 2f64.ln()).abs() < 1e-15);
        assert!((log_sum_exp([1000.0, 1000.0].into_iter()) - (1000.0 + 2f64.ln())).abs() < 1e-9);
        assert_eq!(log_sum_exp(std::iter::empty()), f64::NEG_INFINITY);
    }
}
