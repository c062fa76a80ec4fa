//! Edge features: the network's input, one row `[x_i ‖ x_j]` per ordered pair of objects.

use serde::{Deserialize, Serialize};
use watchmove::OBS_PER_OBJECT;

use super::float::Float;

/// Numbers per edge row: the observation vectors of the two objects of an ordered pair.
pub const EDGE_FEATURES: usize = 2 * OBS_PER_OBJECT;

/// Columns of an edge row holding the first object's centre (x, y).
pub const FIRST_POSITION: [usize; 2] = [0, 1];
/// Columns of an edge row holding the second object's centre (x, y).
pub const SECOND_POSITION: [usize; 2] = [OBS_PER_OBJECT, OBS_PER_OBJECT + 1];
/// Columns of an edge row holding the two objects' orientations.
pub const ORIENTATIONS: [usize; 2] = [2, OBS_PER_OBJECT + 2];

/// What the network's first layer reads of an edge row.
///
/// The row itself is always `[x_i ‖ x_j]`; the choice is a constraint on the first layer's
/// weights and, for [`EdgeInput::BoundedOffset`], a cap the network applies to the row's
/// centre offset before its first layer, so batches, mappings and kernels are the same for
/// both. `#[default]` here is what a file that does not say means (files written before the
/// setting existed); [`super::EdgeMlpConfig::default`] is the bounded offset. Other inputs
/// (the offset with orientations, the offset uncapped) were measured and deleted
/// (docs/results.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeInput {
    /// Everything as it is: both centres and both orientations (the paper's network; ReQueST's
    /// classifiers keep it).
    #[default]
    Absolute,
    /// Of the two centres only their offset p_i − p_j, its length capped at [`OFFSET_BOUND`],
    /// with the colours and shapes; no orientation. The weights on p_j are tied to minus those
    /// on p_i (a reward is invariant to moving every object by the same vector) and those on
    /// the orientations held at zero (no goal relation reads one, and labels carry only the
    /// demonstration's angles); beyond the cap a pair reads by direction only, so a ReLU
    /// network cannot climb past its labels (docs/results.md).
    #[serde(rename = "bounded")]
    BoundedOffset,
}

/// The length at which [`EdgeInput::BoundedOffset`] caps the offset of two centres, in metres:
/// above every distance a goal relation reads (at most 6 m) and the query search's radius (6),
/// below the 12–19 m where an unbounded network was seen to climb.
pub const OFFSET_BOUND: f64 = 10.0;

impl EdgeInput {
    /// Every choice.
    pub const ALL: [EdgeInput; 2] = [EdgeInput::Absolute, EdgeInput::BoundedOffset];

    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EdgeInput::Absolute => "absolute",
            EdgeInput::BoundedOffset => "bounded",
        }
    }

    /// Every name, for messages: `absolute, bounded`.
    pub fn names() -> String {
        EdgeInput::ALL.map(EdgeInput::name).join(", ")
    }

    /// The choice named `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        EdgeInput::ALL
            .into_iter()
            .find(|input| input.name() == name)
    }

    /// Whether the weights on the second centre are tied to minus those on the first, and
    /// those on the orientations held at zero.
    pub fn reads_offset(self) -> bool {
        self == EdgeInput::BoundedOffset
    }

    /// The length the offset of two centres is capped at, if any.
    pub fn offset_bound(self) -> Option<f64> {
        self.reads_offset().then_some(OFFSET_BOUND)
    }
}

/// A batch of edge features for several states, each state contributing the same number of
/// ordered pairs.
///
/// The network's natural input is edges rather than states, because training transforms every
/// ordered pair on its own (the equivalence mappings), so the rows of one "state" need not form
/// one consistent arrangement. `features` is row-major with [`EDGE_FEATURES`] numbers per row;
/// the `pairs_per_state` rows of a state are consecutive and states follow one another.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EdgeBatch<T> {
    /// Edge rows, `[x_i ‖ x_j]` each, states consecutive.
    pub features: Vec<T>,
    /// Ordered pairs (rows) per state; the reward of a state is the mean over its rows.
    pub pairs_per_state: usize,
}

impl<T: Float> EdgeBatch<T> {
    /// An empty batch whose states will have `pairs_per_state` ordered pairs each.
    pub fn new(pairs_per_state: usize) -> Self {
        Self::with_capacity(pairs_per_state, 0)
    }

    /// An empty batch with room for `states` states without reallocating.
    pub fn with_capacity(pairs_per_state: usize, states: usize) -> Self {
        assert!(
            pairs_per_state > 0,
            "a state needs at least one ordered pair"
        );
        EdgeBatch {
            features: Vec::with_capacity(states * pairs_per_state * EDGE_FEATURES),
            pairs_per_state,
        }
    }

    /// The edge features of whole states: `observations` holds the states one after another,
    /// each `num_objects × 13` (see [`watchmove::State::observation`]), and every state
    /// contributes the rows of `pairs`, in that order.
    pub fn from_states(observations: &[T], num_objects: usize, pairs: &[(usize, usize)]) -> Self {
        let state_len = num_objects * OBS_PER_OBJECT;
        assert!(
            state_len > 0 && observations.len().is_multiple_of(state_len),
            "observations must hold whole states of {num_objects} objects"
        );
        let mut batch = Self::with_capacity(pairs.len(), observations.len() / state_len);
        for state in observations.chunks_exact(state_len) {
            batch.push_state(state, pairs);
        }
        batch
    }

    /// Empties the batch, keeping its allocation, for states of `pairs_per_state` pairs.
    pub fn reset(&mut self, pairs_per_state: usize) {
        assert!(
            pairs_per_state > 0,
            "a state needs at least one ordered pair"
        );
        self.features.clear();
        self.pairs_per_state = pairs_per_state;
    }

    /// Appends the row `[x_i ‖ x_j]` of one ordered pair.
    pub fn push_pair(&mut self, x_i: &[T], x_j: &[T]) {
        assert_eq!(x_i.len(), OBS_PER_OBJECT, "object feature vector length");
        assert_eq!(x_j.len(), OBS_PER_OBJECT, "object feature vector length");
        self.features.extend_from_slice(x_i);
        self.features.extend_from_slice(x_j);
    }

    /// Appends the rows of one state given as its `N × 13` observation; `pairs.len()` must equal
    /// `pairs_per_state`.
    pub fn push_state(&mut self, observation: &[T], pairs: &[(usize, usize)]) {
        assert_eq!(pairs.len(), self.pairs_per_state, "pairs per state");
        assert_eq!(observation.len() % OBS_PER_OBJECT, 0, "observation length");
        for &(i, j) in pairs {
            let x_i = &observation[i * OBS_PER_OBJECT..(i + 1) * OBS_PER_OBJECT];
            let x_j = &observation[j * OBS_PER_OBJECT..(j + 1) * OBS_PER_OBJECT];
            self.push_pair(x_i, x_j);
        }
    }

    /// Number of edge rows.
    pub fn num_edges(&self) -> usize {
        self.features.len() / EDGE_FEATURES
    }

    /// Number of states (complete groups of `pairs_per_state` rows).
    pub fn num_states(&self) -> usize {
        self.num_edges() / self.pairs_per_state.max(1)
    }

    /// The row of edge `index`.
    pub fn edge(&self, index: usize) -> &[T] {
        &self.features[index * EDGE_FEATURES..(index + 1) * EDGE_FEATURES]
    }

    /// Mutable access to the row of edge `index`, e.g. for a mapping applied in place.
    pub fn edge_mut(&mut self, index: usize) -> &mut [T] {
        &mut self.features[index * EDGE_FEATURES..(index + 1) * EDGE_FEATURES]
    }

    /// Panics with a clear message unless the batch holds whole rows and whole states.
    pub(crate) fn assert_well_formed(&self) {
        assert!(self.pairs_per_state > 0, "pairs_per_state must be positive");
        assert_eq!(
            self.features.len() % EDGE_FEATURES,
            0,
            "edge features must hold whole rows of {EDGE_FEATURES}"
        );
        assert_eq!(
            self.num_edges() % self.pairs_per_state,
            0,
            "edge rows must form whole states of {} pairs",
            self.pairs_per_state
        );
    }
}

/// Writes `rows` (edge rows) to `bounded` with each row's offset of the two centres capped at
/// length `bound`: the first centre moves toward the second, the rest of the row is kept.
pub(crate) fn bound_offsets<T: Float>(rows: &[T], bound: T, bounded: &mut Vec<T>) {
    bounded.clear();
    bounded.extend_from_slice(rows);
    for row in bounded.chunks_exact_mut(EDGE_FEATURES) {
        let offset = centre_offset(row);
        let length = (offset[0] * offset[0] + offset[1] * offset[1]).sqrt();
        if length > bound {
            let shrink = bound / length;
            for (axis, (first, second)) in
                FIRST_POSITION.into_iter().zip(SECOND_POSITION).enumerate()
            {
                row[first] = row[second] + offset[axis] * shrink;
            }
        }
    }
}

/// Turns `d_rows`, the gradient with respect to the rows [`bound_offsets`] made of `rows`, into
/// the gradient with respect to `rows` (in place). Where an offset o of length n was capped at
/// `bound`, the capped offset b(o) = (bound/n)·o has the symmetric Jacobian
/// (bound/n)(I − u uᵀ), u = o/n; the first centre reads b(o) + p_j, so the second centre gets
/// its own gradient plus what does not flow through b.
pub(crate) fn bound_offsets_grad<T: Float>(rows: &[T], bound: T, d_rows: &mut [T]) {
    for (row, d_row) in rows
        .chunks_exact(EDGE_FEATURES)
        .zip(d_rows.chunks_exact_mut(EDGE_FEATURES))
    {
        let offset = centre_offset(row);
        let length = (offset[0] * offset[0] + offset[1] * offset[1]).sqrt();
        if length <= bound {
            continue;
        }
        let shrink = bound / length;
        let unit = [offset[0] / length, offset[1] / length];
        let d_bounded = FIRST_POSITION.map(|column| d_row[column]);
        let along = unit[0] * d_bounded[0] + unit[1] * d_bounded[1];
        for (axis, (first, second)) in FIRST_POSITION.into_iter().zip(SECOND_POSITION).enumerate() {
            let d_first = shrink * (d_bounded[axis] - unit[axis] * along);
            d_row[first] = d_first;
            d_row[second] += d_bounded[axis] - d_first;
        }
    }
}

/// p_i − p_j of an edge row.
fn centre_offset<T: Float>(row: &[T]) -> [T; 2] {
    [
        row[FIRST_POSITION[0]] - row[SECOND_POSITION[0]],
        row[FIRST_POSITION[1]] - row[SECOND_POSITION[1]],
    ]
}
