//! A plotters drawing backend onto an RGB pixel buffer, encoded to PNG by tiny-skia.
//!
//! Plotters' own bitmap backend needs a font engine (system fonts or a TTF file) to draw any
//! text; this one draws text with font8x8's public-domain 8 × 8 bitmap glyphs, scaled to the
//! requested size in whole pixels, so that the figure needs nothing from the machine. Shapes go
//! through plotters' default rasterisers via [`DrawingBackend::draw_pixel`].

use font8x8::{UnicodeFonts, BASIC_FONTS, GREEK_FONTS, LATIN_FONTS};
use plotters::prelude::DrawingBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind, FontTransform,
};
use std::fmt;

/// Side of a glyph cell, in font pixels.
const GLYPH: i32 = 8;

/// The canvas cannot fail to draw; this error type only satisfies the trait.
#[derive(Debug)]
pub struct CanvasError;

impl fmt::Display for CanvasError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("canvas error")
    }
}

impl std::error::Error for CanvasError {}

/// An RGB canvas, white to start with.
pub struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A white canvas of `width × height` pixels.
    pub fn new(width: u32, height: u32) -> Self {
        Canvas {
            width,
            height,
            rgb: vec![255; width as usize * height as usize * 3],
        }
    }

    /// The picture as PNG bytes.
    pub fn to_png(&self) -> anyhow::Result<Vec<u8>> {
        let size = tiny_skia::IntSize::from_wh(self.width, self.height)
            .ok_or_else(|| anyhow::anyhow!("an empty picture"))?;
        let rgba: Vec<u8> = self
            .rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        let pixmap = tiny_skia::Pixmap::from_vec(rgba, size)
            .ok_or_else(|| anyhow::anyhow!("the picture does not fit its size"))?;
        pixmap
            .encode_png()
            .map_err(|e| anyhow::anyhow!("cannot encode the PNG: {e}"))
    }

    /// The RGB value of pixel `(x, y)` (for tests).
    #[cfg(test)]
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// The glyph rows of `c` (bit 0 = leftmost column); `?` for a character the font lacks.
fn glyph(c: char) -> [u8; 8] {
    BASIC_FONTS
        .get(c)
        .or_else(|| LATIN_FONTS.get(c))
        .or_else(|| GREEK_FONTS.get(c))
        .or_else(|| BASIC_FONTS.get('?'))
        .unwrap_or([0; 8])
}

/// Screen pixels per font pixel for a font of `size` px.
fn scale_of(size: f64) -> i32 {
    ((size / f64::from(GLYPH)).round() as i32).max(1)
}

impl DrawingBackend for &mut Canvas {
    type ErrorType = CanvasError;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<CanvasError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<CanvasError>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<CanvasError>> {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 {
            return Ok(());
        }
        let alpha = color.alpha.clamp(0.0, 1.0);
        let i = (y as usize * self.width as usize + x as usize) * 3;
        let (r, g, b) = color.rgb;
        for (channel, value) in self.rgb[i..i + 3].iter_mut().zip([r, g, b]) {
            let blended = f64::from(value) * alpha + f64::from(*channel) * (1.0 - alpha);
            *channel = blended.round() as u8;
        }
        Ok(())
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<CanvasError>> {
        let scale = scale_of(style.size());
        let chars = text.chars().count() as i32;
        Ok(((chars * GLYPH * scale) as u32, (GLYPH * scale) as u32))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        (x0, y0): BackendCoord,
    ) -> Result<(), DrawingErrorKind<CanvasError>> {
        let color = style.color();
        let scale = scale_of(style.size());
        let width = text.chars().count() as i32 * GLYPH * scale;
        let height = GLYPH * scale;
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Center => -width / 2,
            HPos::Right => -width,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let transform = style.transform();
        for (index, c) in text.chars().enumerate() {
            let left = index as i32 * GLYPH * scale;
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..GLYPH {
                    if bits >> col & 1 == 0 {
                        continue;
                    }
                    for sy in 0..scale {
                        for sx in 0..scale {
                            let x = left + col * scale + sx + dx;
                            let y = row as i32 * scale + sy + dy;
                            let (x, y) = match transform {
                                FontTransform::None => (x, y),
                                _ => transform.transform(x, y),
                            };
                            self.draw_pixel((x0 + x, y0 + y), color)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn shapes_and_text_land_on_the_canvas_and_encode_to_png() {
        let mut canvas = Canvas::new(64, 32);
        {
            let root = (&mut canvas).into_drawing_area();
            root.draw(&Rectangle::new([(0, 0), (10, 10)], RED.filled()))
                .expect("rectangle");
            root.draw(&Text::new("Hi", (20, 4), ("sans-serif", 16).into_font()))
                .expect("text");
        }
        assert_eq!(canvas.pixel(5, 5), [255, 0, 0]);
        assert_eq!(canvas.pixel(60, 30), [255, 255, 255]);
        // Some ink of the text, and none outside its 2 × 16 px cells.
        let ink = (20..52)
            .flat_map(|x| (4..20).map(move |y| (x, y)))
            .filter(|&(x, y)| canvas.pixel(x, y) == [0, 0, 0])
            .count();
        assert!(ink > 20, "{ink} dark pixels");
        assert_eq!(canvas.pixel(55, 10), [255, 255, 255]);
        let png = canvas.to_png().expect("png");
        assert_eq!(&png[1..4], b"PNG");
    }
}
