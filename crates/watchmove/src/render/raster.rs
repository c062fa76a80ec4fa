//! The raster backend: paints a display list with tiny-skia, and encodes PNG and GIF.

use super::error::RenderError;
use super::font;
use super::layout::{blend, DisplayList, Geometry, Ink, Item, Pen, Rgb, BACKGROUND, FLOOR};
use std::collections::HashMap;
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash,
    Transform,
};

fn paint(ink: Ink) -> Paint<'static> {
    let mut paint = Paint::default();
    let alpha = (ink.alpha.clamp(0.0, 1.0) * 255.0).round() as u8;
    paint.set_color(Color::from_rgba8(ink.rgb[0], ink.rgb[1], ink.rgb[2], alpha));
    paint.anti_alias = true;
    paint
}

fn stroke(pen: &Pen) -> Stroke {
    Stroke {
        width: pen.width,
        line_cap: if pen.round {
            LineCap::Round
        } else {
            LineCap::Butt
        },
        line_join: if pen.round {
            LineJoin::Round
        } else {
            LineJoin::Miter
        },
        dash: pen
            .dash
            .and_then(|[on, off]| StrokeDash::new(vec![on, off], 0.0)),
        ..Stroke::default()
    }
}

fn path_of(geometry: &Geometry) -> Option<tiny_skia::Path> {
    let mut builder = PathBuilder::new();
    match geometry {
        Geometry::Rect { x, y, w, h } => builder.push_rect(Rect::from_xywh(*x, *y, *w, *h)?),
        Geometry::Polygon(points) | Geometry::Polyline(points) => {
            let (first, rest) = points.split_first()?;
            builder.move_to(first[0], first[1]);
            for p in rest {
                builder.line_to(p[0], p[1]);
            }
            if matches!(geometry, Geometry::Polygon(_)) {
                builder.close();
            }
        }
        Geometry::Circle { cx, cy, r } => builder.push_circle(*cx, *cy, *r),
        Geometry::Text { x, y, unit, text } => {
            for (col, row) in font::ink_cells(text) {
                let cell =
                    Rect::from_xywh(x + col as f32 * unit, y + row as f32 * unit, *unit, *unit)?;
                builder.push_rect(cell);
            }
        }
    }
    // Degenerate input (an empty caption, a zero-length line) gives no path: nothing to draw.
    builder.finish()
}

fn draw(pixmap: &mut Pixmap, item: &Item) {
    let Some(path) = path_of(&item.geometry) else {
        return;
    };
    if let Some(fill) = item.fill {
        pixmap.fill_path(
            &path,
            &paint(fill),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    if let Some(pen) = &item.stroke {
        pixmap.stroke_path(
            &path,
            &paint(pen.ink),
            &stroke(pen),
            Transform::identity(),
            None,
        );
    }
}

/// Paints `list` into a new pixmap.
pub(crate) fn rasterize(list: &DisplayList) -> Result<Pixmap, RenderError> {
    let mut pixmap =
        Pixmap::new(list.width, list.height).ok_or(RenderError::BadSize(list.width))?;
    let [r, g, b] = list.background;
    pixmap.fill(Color::from_rgba8(r, g, b, 255));
    for item in &list.items {
        draw(&mut pixmap, item);
    }
    Ok(pixmap)
}

/// The pixmap's pixels as RGB bytes, row by row (colours un-premultiplied, alpha dropped).
pub(crate) fn rgb_bytes(pixmap: &Pixmap) -> Vec<u8> {
    let mut out = Vec::with_capacity(pixmap.pixels().len() * 3);
    for pixel in pixmap.pixels() {
        let c = pixel.demultiply();
        out.extend_from_slice(&[c.red(), c.green(), c.blue()]);
    }
    out
}

/// PNG bytes of a pixmap.
pub(crate) fn encode_png(pixmap: &Pixmap) -> Result<Vec<u8>, RenderError> {
    pixmap.encode_png().map_err(|e| RenderError::Encoding {
        format: "PNG",
        message: e.to_string(),
    })
}

/// Largest palette size a GIF allows, one entry of which is kept for "unchanged" pixels.
const GIF_PALETTE_MAX: usize = 256;

/// The GIF palette: every colour the pictures use, plus a few mixes of each with the paper and the
/// floor so anti-aliased edges keep their smoothness. Pixels are mapped to the nearest entry.
fn gif_palette(lists: &[DisplayList]) -> Vec<Rgb> {
    let mut base: Vec<Rgb> = Vec::new();
    for colour in lists.iter().flat_map(DisplayList::colours) {
        if !base.contains(&colour) {
            base.push(colour);
        }
    }
    let mut palette = base.clone();
    for t in [1.0 / 3.0, 2.0 / 3.0] {
        for paper in [BACKGROUND, FLOOR] {
            for &colour in &base {
                let mix = blend(paper, colour, t);
                if !palette.contains(&mix) {
                    palette.push(mix);
                }
            }
        }
    }
    palette.truncate(GIF_PALETTE_MAX - 1);
    palette
}

/// Maps colours to their nearest palette entry, remembering the answers (pictures hold few
/// distinct colours, and long runs of the same one).
struct Quantizer<'p> {
    palette: &'p [Rgb],
    memo: HashMap<Rgb, u8>,
}

impl Quantizer<'_> {
    fn index(&mut self, rgb: Rgb) -> u8 {
        let palette = self.palette;
        *self.memo.entry(rgb).or_insert_with(|| {
            let distance = |p: &Rgb| -> i32 {
                (0..3)
                    .map(|k| (i32::from(p[k]) - i32::from(rgb[k])).pow(2))
                    .sum()
            };
            (0..palette.len())
                .min_by_key(|&i| distance(&palette[i]))
                .unwrap_or(0) as u8
        })
    }

    fn indices(&mut self, pixmap: &Pixmap) -> Vec<u8> {
        let mut last: Option<(tiny_skia::PremultipliedColorU8, u8)> = None;
        pixmap
            .pixels()
            .iter()
            .map(|&p| match last {
                Some((colour, index)) if colour == p => index,
                _ => {
                    let c = p.demultiply();
                    let index = self.index([c.red(), c.green(), c.blue()]);
                    last = Some((p, index));
                    index
                }
            })
            .collect()
    }
}

/// The smallest rectangle `(left, top, width, height)` holding every pixel that differs.
fn changed_region(
    before: &[u8],
    after: &[u8],
    width: usize,
) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (i, _) in before
        .iter()
        .zip(after)
        .enumerate()
        .filter(|(_, (a, b))| a != b)
    {
        let (x, y) = (i % width, i / width);
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    (x0 != usize::MAX).then(|| (x0, y0, x1 - x0 + 1, y1 - y0 + 1))
}

fn gif_error(e: impl std::fmt::Display) -> RenderError {
    RenderError::Encoding {
        format: "GIF",
        message: e.to_string(),
    }
}

/// A looping GIF of the pictures in `lists` (all the same size).
pub(crate) fn encode_gif(
    lists: &[DisplayList],
    delay_cs: u16,
    hold_last_cs: u16,
) -> Result<Vec<u8>, RenderError> {
    let first = lists.first().ok_or(RenderError::NoFrames)?;
    let (width, height) = (first.width as usize, first.height as usize);
    let gif_width = u16::try_from(first.width).map_err(gif_error)?;
    let gif_height = u16::try_from(first.height).map_err(gif_error)?;
    let palette = gif_palette(lists);
    let unchanged = palette.len() as u8;
    let mut palette_bytes: Vec<u8> = palette.iter().flatten().copied().collect();
    // The "unchanged" entry is never painted with; any colour will do.
    palette_bytes.extend_from_slice(&[255, 0, 255]);

    let mut quantizer = Quantizer {
        palette: &palette,
        memo: HashMap::new(),
    };
    let mut out = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut out, gif_width, gif_height, &palette_bytes)
            .map_err(gif_error)?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(gif_error)?;
        let mut previous: Option<Vec<u8>> = None;
        for (k, list) in lists.iter().enumerate() {
            let indices = quantizer.indices(&rasterize(list)?);
            let region = match &previous {
                None => Some((0, 0, width, height)),
                Some(before) => changed_region(before, &indices, width),
            };
            // A frame identical to the last still needs its own (tiny) frame to keep its delay.
            let (left, top, w, h) = region.unwrap_or((0, 0, 1, 1));
            let mut buffer = Vec::with_capacity(w * h);
            for y in top..top + h {
                let row = &indices[y * width + left..y * width + left + w];
                match &previous {
                    None => buffer.extend_from_slice(row),
                    Some(before) => {
                        let old = &before[y * width + left..y * width + left + w];
                        buffer.extend(row.iter().zip(old).map(|(&new, &old)| {
                            if new == old {
                                unchanged
                            } else {
                                new
                            }
                        }));
                    }
                }
            }
            let last = k + 1 == lists.len();
            let frame = gif::Frame {
                left: left as u16,
                top: top as u16,
                width: w as u16,
                height: h as u16,
                delay: if last {
                    hold_last_cs.max(delay_cs)
                } else {
                    delay_cs
                },
                dispose: gif::DisposalMethod::Keep,
                transparent: previous.is_some().then_some(unchanged),
                buffer: buffer.into(),
                ..gif::Frame::default()
            };
            encoder.write_frame(&frame).map_err(gif_error)?;
            previous = Some(indices);
        }
    }
    Ok(out)
}
