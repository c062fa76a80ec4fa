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

mod error;
mod font;
mod layout;
mod raster;
mod scene;
mod svg;

pub use error::RenderError;
pub use layout::Viewport;
pub use scene::{EdgeMark, Frame, Scene};

use crate::shape::ObjectSpec;
use crate::state::State;
use crate::world::WorldConfig;

// Here rather than in `scene`: an edge's colour is the layout's.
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
