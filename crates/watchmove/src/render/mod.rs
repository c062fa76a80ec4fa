//! Top-down pictures of Watch&Move states: PNG and SVG stills, raw RGB pixels (for a Gymnasium
//! `render()`), and animated GIFs of demonstrations.
//!
//! Plain data in, bytes out: this module never touches files (the binary writes them). One
//! layout pass computes every shape, line and text position in pixels; the raster backend (PNG,
//! GIF) and the SVG backend only translate it, so the formats look the same.
//!
//! A picture shows the room's walls as a thick dark border around a light floor, the sampling
//! bounds as a faint dashed rectangle, optional grid lines every 2 m, and each object in its
//! colour at its pose (y up), with a darker outline, a heading mark towards its body +y ("up")
//! and its id on a small badge. Optional extras: edges between object centres coloured by
//! mapping, ghost outlines of an earlier state with arrows to the current poses, a coloured frame
//! for a query's verdict, and a one-line caption.

mod font;
mod layout;
mod raster;
mod svg;

pub use layout::Viewport;

use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;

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

impl EdgeMark {
    /// An edge between `a` and `b` with the given mappings.
    pub fn new(a: usize, b: usize, rotation: bool, scale: bool) -> Self {
        EdgeMark {
            a,
            b,
            rotation,
            scale,
        }
    }

    /// The sRGB colour the edge is drawn in, for legends drawn elsewhere.
    pub fn rgb(&self) -> [u8; 3] {
        layout::edge_rgb(self)
    }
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

/// An animation of a sequence of states (typically a demonstration), one frame per state.
#[derive(Debug, Clone)]
pub struct Animation<'a> {
    /// The objects, in id order.
    pub objects: &'a [ObjectSpec],
    /// The room.
    pub world: &'a WorldConfig,
    /// The frames' states, in order; at least one.
    pub states: &'a [State],
    /// A caption shown on every frame.
    pub caption: Option<String>,
    /// Add "step k/N" to the caption (k counts from 0, the initial state).
    pub step_counter: bool,
    /// Show the first state as ghost outlines in every later frame.
    pub ghost_start: bool,
    /// Faint grid lines every 2 m.
    pub grid: bool,
    /// Time each frame is shown, in hundredths of a second.
    pub delay_cs: u16,
    /// Time the last frame is shown before the loop restarts, in hundredths of a second (at
    /// least `delay_cs`).
    pub hold_last_cs: u16,
}

impl<'a> Animation<'a> {
    /// An animation of `states` at 8 cs per frame, holding the last frame for 1.5 s, with a step
    /// counter and the start shown as ghosts.
    pub fn new(objects: &'a [ObjectSpec], world: &'a WorldConfig, states: &'a [State]) -> Self {
        Animation {
            objects,
            world,
            states,
            caption: None,
            step_counter: true,
            ghost_start: true,
            grid: true,
            delay_cs: 8,
            hold_last_cs: 150,
        }
    }

    /// The scene of frame `index` (its caption included).
    fn scene(&self, index: usize) -> Scene<'a> {
        let counter = self
            .step_counter
            .then(|| format!("step {index}/{}", self.states.len().saturating_sub(1)));
        let caption = match (&self.caption, counter) {
            (Some(text), Some(counter)) => Some(format!("{text}  {counter}")),
            (text, counter) => text.clone().or(counter),
        };
        let mut scene =
            Scene::new(self.objects, self.world, &self.states[index]).with_grid(self.grid);
        scene.caption = caption;
        if self.ghost_start && index > 0 {
            scene.ghost = self.states.first();
        }
        scene
    }
}

/// A PNG picture of `scene`, `size_px` wide (the height follows the room, plus the caption).
pub fn render_png(scene: &Scene, size_px: u32) -> Result<Vec<u8>, RenderError> {
    let list = layout::lay_out(scene, size_px)?;
    raster::encode_png(&raster::rasterize(&list)?)
}

/// An uncompressed RGB picture: `height` rows of `width` pixels, three bytes each, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 3` bytes, row-major, red-green-blue.
    pub pixels: Vec<u8>,
}

/// The picture [`render_png`] encodes, as raw RGB pixels (no encoding, no alpha: the picture
/// is opaque), for callers that want an array rather than a file.
pub fn render_rgb(scene: &Scene, size_px: u32) -> Result<RgbImage, RenderError> {
    let pixmap = raster::rasterize(&layout::lay_out(scene, size_px)?)?;
    Ok(RgbImage {
        width: pixmap.width(),
        height: pixmap.height(),
        pixels: raster::rgb_bytes(&pixmap),
    })
}

/// A standalone SVG document of `scene`, laid out exactly like [`render_png`]; ids and the
/// caption are real `<text>`, and every element has a class (`object`, `edge`, `ghost`, …).
pub fn render_svg(scene: &Scene, size_px: u32) -> Result<String, RenderError> {
    Ok(svg::write(&layout::lay_out(scene, size_px)?))
}

/// A looping animated GIF of `animation`, `size_px` wide, with a small fixed palette; frames
/// after the first only store the pixels that changed.
pub fn render_gif(animation: &Animation, size_px: u32) -> Result<Vec<u8>, RenderError> {
    if animation.states.is_empty() {
        return Err(RenderError::NoFrames);
    }
    let lists = (0..animation.states.len())
        .map(|index| {
            layout::lay_out(&animation.scene(index), size_px).map_err(|e| RenderError::InFrame {
                index,
                source: Box::new(e),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    raster::encode_gif(&lists, animation.delay_cs, animation.hold_last_cs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Color, Shape};
    use crate::state::Pose;

    #[test]
    fn rgb_pixels_are_the_png_picture() {
        let objects = [
            ObjectSpec::new(Shape::Square, Color::Purple),
            ObjectSpec::new(Shape::Trapezoid, Color::Green),
        ];
        let state = State::new(vec![Pose::new(10.0, 16.0, 0.3), Pose::new(18.0, 8.0, -1.0)]);
        let scene = Scene::new(&objects, &WorldConfig::DEFAULT, &state);
        let rgb = render_rgb(&scene, 320).expect("render");
        let png = tiny_skia::Pixmap::decode_png(&render_png(&scene, 320).expect("render"))
            .expect("decode");
        assert_eq!((rgb.width, rgb.height), (png.width(), png.height()));
        assert_eq!(rgb.pixels.len(), (rgb.width * rgb.height * 3) as usize);
        let decoded: Vec<u8> = png
            .pixels()
            .iter()
            .flat_map(|p| {
                assert_eq!(p.alpha(), 255, "the picture is opaque");
                [p.red(), p.green(), p.blue()]
            })
            .collect();
        assert_eq!(rgb.pixels, decoded);
        assert_eq!(render_rgb(&scene, 10), Err(RenderError::BadSize(10)));
    }
}
