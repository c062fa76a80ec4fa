//! The figure's typeface: DejaVu Sans, regular and bold, embedded in the binary.
//!
//! The PNG is drawn with these outlines and the SVG's layout is measured with them, so the
//! figure needs no font on the machine and both formats place every label alike. The files are
//! subsets of DejaVu Sans 2.37 (Latin, Greek and a few symbols); `assets/fonts/README.md` says
//! how they were made and `assets/fonts/LICENSE-DejaVu.txt` is their licence.

use anyhow::{anyhow, Result};
use ttf_parser::{Face, GlyphId, OutlineBuilder};

/// The SVG's `font-family`: the embedded face by name, any sans-serif face where it is missing.
pub const SVG_FAMILY: &str = "DejaVu Sans, sans-serif";

const REGULAR: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const BOLD: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold.ttf");

/// The two weights the figure uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weight {
    /// Ticks, legends, axis titles and captions.
    Regular,
    /// Column and panel titles.
    Bold,
}

/// The embedded faces, parsed.
pub struct Fonts {
    regular: Face<'static>,
    bold: Face<'static>,
}

impl Fonts {
    /// Parses the embedded faces (they are part of the binary, so this fails only on a broken
    /// build).
    pub fn embedded() -> Result<Self> {
        let parse = |bytes: &'static [u8], name: &str| {
            Face::parse(bytes, 0).map_err(|e| anyhow!("the embedded font {name} is damaged: {e}"))
        };
        Ok(Fonts {
            regular: parse(REGULAR, "DejaVuSans.ttf")?,
            bold: parse(BOLD, "DejaVuSans-Bold.ttf")?,
        })
    }

    fn face(&self, weight: Weight) -> &Face<'static> {
        match weight {
            Weight::Regular => &self.regular,
            Weight::Bold => &self.bold,
        }
    }

    /// The glyphs of `text`: a character the subset lacks is drawn as `?`.
    fn glyphs<'a>(&'a self, text: &'a str, weight: Weight) -> impl Iterator<Item = GlyphId> + 'a {
        let face = self.face(weight);
        text.chars().map(move |c| {
            face.glyph_index(c)
                .or_else(|| face.glyph_index('?'))
                .unwrap_or(GlyphId(0))
        })
    }

    /// Pixels per font unit at `size` px (the em square is `size` px tall, as in CSS).
    fn scale(&self, size: f32, weight: Weight) -> f32 {
        size / f32::from(self.face(weight).units_per_em().max(1))
    }

    /// Width of `text` set at `size` px: the sum of its glyphs' advances (no kerning, which the
    /// subset does not carry).
    pub fn width(&self, text: &str, size: f32, weight: Weight) -> f32 {
        let face = self.face(weight);
        let units: u32 = self
            .glyphs(text, weight)
            .map(|g| u32::from(face.glyph_hor_advance(g).unwrap_or(0)))
            .sum();
        units as f32 * self.scale(size, weight)
    }

    /// The outline of `text` set at `size` px with its baseline's left end at the origin, in
    /// pixels with y pointing down; `None` for text without ink (spaces only).
    pub fn outline(&self, text: &str, size: f32, weight: Weight) -> Option<tiny_skia::Path> {
        let face = self.face(weight);
        let mut pen = Pen {
            path: tiny_skia::PathBuilder::new(),
            scale: self.scale(size, weight),
            left: 0.0,
        };
        for glyph in self.glyphs(text, weight) {
            face.outline_glyph(glyph, &mut pen);
            pen.left += f32::from(face.glyph_hor_advance(glyph).unwrap_or(0)) * pen.scale;
        }
        pen.path.finish()
    }
}

/// Turns glyph outlines (font units, y up) into one tiny-skia path (pixels, y down).
struct Pen {
    path: tiny_skia::PathBuilder,
    scale: f32,
    /// Where the current glyph starts, in pixels.
    left: f32,
}

impl Pen {
    fn at(&self, x: f32, y: f32) -> (f32, f32) {
        (self.left + x * self.scale, -y * self.scale)
    }
}

impl OutlineBuilder for Pen {
    fn move_to(&mut self, x: f32, y: f32) {
        let (x, y) = self.at(x, y);
        self.path.move_to(x, y);
    }

    fn line_to(&mut self, x: f32, y: f32) {
        let (x, y) = self.at(x, y);
        self.path.line_to(x, y);
    }

    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let ((x1, y1), (x, y)) = (self.at(x1, y1), self.at(x, y));
        self.path.quad_to(x1, y1, x, y);
    }

    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let ((x1, y1), (x2, y2), (x, y)) = (self.at(x1, y1), self.at(x2, y2), self.at(x, y));
        self.path.cubic_to(x1, y1, x2, y2, x, y);
    }

    fn close(&mut self) {
        self.path.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_faces_cover_the_figures_text() {
        let fonts = Fonts::embedded().expect("fonts");
        for weight in [Weight::Regular, Weight::Bold] {
            for c in (' '..='~').chain(['−', '±', '×', 'λ', '…']) {
                assert!(fonts.face(weight).glyph_index(c).is_some(), "{c:?}");
            }
        }
        // Proportional: an `i` is narrower than an `m`; bold is wider than regular.
        let width = |t: &str, w| fonts.width(t, 20.0, w);
        assert!(width("i", Weight::Regular) < 0.5 * width("m", Weight::Regular));
        assert!(width("gem", Weight::Bold) > width("gem", Weight::Regular));
        assert_eq!(
            width("ab", Weight::Regular),
            width("a", Weight::Regular) + width("b", Weight::Regular)
        );
        let outline = fonts.outline("Ag", 20.0, Weight::Regular).expect("ink");
        let bounds = outline.bounds();
        // Cap height above the baseline, the g's descender below it.
        assert!(bounds.top() < -12.0 && bounds.bottom() > 2.0, "{bounds:?}");
        assert!(fonts.outline("  ", 20.0, Weight::Regular).is_none());
    }
}
