//! What one still picture shows: the objects at their poses and the optional extras (edges,
//! a ghost of an earlier state, a verdict's frame, a caption, the grid).

use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;

/// An edge of a goal graph drawn between the centres of objects `a` and `b`, coloured by the
/// equivalence mapping it carries: black none, red rotation, blue scale, purple both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EdgeMark {
    /// One end (object index).
    pub a: usize,
    /// The other end (object index).
    pub b: usize,
    /// The edge is invariant to rotation.
    pub rotation: bool,
    /// The edge is invariant to scale.
    pub scale: bool,
}

/// A coloured frame around the whole picture, marking a query's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Frame {
    /// Green: the oracle accepted the state.
    Accepted,
    /// Red: the oracle rejected the state.
    Rejected,
    /// Amber: the state awaits an answer.
    Pending,
}

/// Everything one still picture shows.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// The objects, in id order.
    pub objects: &'a [ObjectSpec],
    /// The room.
    pub world: &'a WorldConfig,
    /// The poses to draw (one per object).
    pub state: &'a State,
    /// Graph edges drawn between object centres; may be empty.
    pub edges: Vec<EdgeMark>,
    /// An earlier state drawn as faint dashed outlines, with an arrow from each to the object's
    /// current pose (e.g. initial layout → goal).
    pub ghost: Option<&'a State>,
    /// A verdict frame around the picture.
    pub frame: Option<Frame>,
    /// A one-line caption under the room. Covered: a–z, A–Z, 0–9 and `.,:;-+()[]{}=/_?!%<>'*#`;
    /// other characters are drawn as `?` in PNG and GIF. Too long a line is shrunk, then cut.
    pub caption: Option<String>,
    /// Faint grid lines every 2 m.
    pub grid: bool,
}

impl<'a> Scene<'a> {
    /// A plain picture of `state`: room, bounds, grid and objects, no extras.
    pub fn new(objects: &'a [ObjectSpec], world: &'a WorldConfig, state: &'a State) -> Self {
        Scene {
            objects,
            world,
            state,
            edges: Vec::new(),
            ghost: None,
            frame: None,
            caption: None,
            grid: true,
        }
    }

    /// The same scene with these graph edges.
    pub fn with_edges(mut self, edges: Vec<EdgeMark>) -> Self {
        self.edges = edges;
        self
    }

    /// The same scene with ghost outlines of `earlier`.
    pub fn with_ghost(mut self, earlier: &'a State) -> Self {
        self.ghost = Some(earlier);
        self
    }

    /// The same scene with a verdict frame.
    pub fn with_frame(mut self, frame: Frame) -> Self {
        self.frame = Some(frame);
        self
    }

    /// The same scene with a caption line.
    pub fn with_caption(mut self, caption: impl Into<String>) -> Self {
        self.caption = Some(caption.into());
        self
    }

    /// The same scene with or without grid lines.
    pub fn with_grid(mut self, grid: bool) -> Self {
        self.grid = grid;
        self
    }
}
