//! Why a picture could not be made.

/// Why a picture could not be made. Bad input is reported, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The requested width is outside the supported range.
    #[error("picture width {0} px is outside the supported 64..=4096 px")]
    BadSize(u32),
    /// The walls or sampling bounds are not proper rectangles (or give an absurd aspect ratio).
    #[error("the room's walls or sampling bounds are not a proper rectangle")]
    BadWorld,
    /// A state does not have one pose per object.
    #[error("the {which} has {poses} poses but the scene has {objects} objects")]
    CountMismatch {
        /// Which state: "state" or "ghost state".
        which: &'static str,
        /// Poses in that state.
        poses: usize,
        /// Objects in the scene.
        objects: usize,
    },
    /// A pose contains NaN or an infinity.
    #[error("the {which} has a non-finite pose for object {object}")]
    NonFinitePose {
        /// Which state: "state" or "ghost state".
        which: &'static str,
        /// The object whose pose is not finite.
        object: usize,
    },
    /// An object's size is not a positive finite number.
    #[error("object {object} has size {size}; it must be positive and finite")]
    BadObjectSize {
        /// The object.
        object: usize,
        /// Its size.
        size: f64,
    },
    /// An edge names an object that does not exist, or joins an object to itself.
    #[error("edge ({a}, {b}) is not between two distinct objects of the {objects}")]
    BadEdge {
        /// First end.
        a: usize,
        /// Second end.
        b: usize,
        /// Number of objects in the scene.
        objects: usize,
    },
    /// One frame of an animation could not be drawn.
    #[error("animation frame {index}: {source}")]
    InFrame {
        /// The frame (state index).
        index: usize,
        /// What was wrong with it.
        source: Box<RenderError>,
    },
    /// An animation was asked for with no states.
    #[error("an animation needs at least one state")]
    NoFrames,
    /// The image encoder failed.
    #[error("{format} encoding failed: {message}")]
    Encoding {
        /// "PNG" or "GIF".
        format: &'static str,
        /// The encoder's message.
        message: String,
    },
}
