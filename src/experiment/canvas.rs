//! A display list of lines, areas, rectangles and text, written as SVG or painted to PNG.
//!
//! The figure is laid out once into a [`Canvas`]; both formats are rendered from that one
//! list, so they show the same picture. Text is measured and (in the PNG) drawn with the
//! embedded face of [`super::font`], so nothing comes from the machine's fonts; the SVG names
//! the same face with a sans-serif fallback.

use super::font::{Fonts, Weight, SVG_FAMILY};
use anyhow::{anyhow, Result};
use std::fmt::Write;
use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform,
};

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// Black.
    pub const BLACK: Rgb = Rgb(0, 0, 0);

    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pen {
    /// Its colour.
    pub colour: Rgb,
    /// Its width, pixels.
    pub width: f32,
    /// Dash and gap lengths in pixels, repeated; empty for a solid line.
    pub dash: &'static [f32],
}

/// Where a text's anchor point sits on its baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// At the text's left end.
    Start,
    /// At its middle.
    Middle,
    /// At its right end.
    End,
}

/// One text label.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// The text.
    pub text: String,
    /// The anchor point on the baseline, pixels.
    pub at: [f32; 2],
    /// Font size (em height), pixels.
    pub size: f32,
    /// Regular or bold.
    pub weight: Weight,
    /// Its colour.
    pub colour: Rgb,
    /// Where the anchor sits along the text.
    pub anchor: Anchor,
    /// Turned a quarter anticlockwise, reading upwards (a y-axis title).
    pub upwards: bool,
}

#[derive(Debug, Clone, PartialEq)]
enum Shape {
    Line {
        points: Vec<[f32; 2]>,
        pen: Pen,
    },
    Area {
        points: Vec<[f32; 2]>,
        colour: Rgb,
        opacity: f32,
    },
    Text(Label),
}

/// A white picture of `width × height` pixels and the shapes drawn on it, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    width: u32,
    height: u32,
    shapes: Vec<Shape>,
}

impl Canvas {
    /// An empty white canvas.
    pub fn new(width: u32, height: u32) -> Self {
        Canvas {
            width,
            height,
            shapes: Vec::new(),
        }
    }

    /// A polyline through `points` (fewer than two draw nothing).
    pub fn line(&mut self, points: Vec<[f32; 2]>, pen: Pen) {
        if points.len() >= 2 {
            self.shapes.push(Shape::Line { points, pen });
        }
    }

    /// A filled polygon, `opacity` in [0, 1].
    pub fn area(&mut self, points: Vec<[f32; 2]>, colour: Rgb, opacity: f32) {
        if points.len() >= 3 {
            self.shapes.push(Shape::Area {
                points,
                colour,
                opacity,
            });
        }
    }

    /// A text label.
    pub fn text(&mut self, label: Label) {
        if !label.text.trim().is_empty() {
            self.shapes.push(Shape::Text(label));
        }
    }

    /// The picture as an SVG document.
    pub fn to_svg(&self) -> String {
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
            w = self.width,
            h = self.height
        );
        for shape in &self.shapes {
            // Writing to a String cannot fail.
            let _ = match shape {
                Shape::Line { points, pen } => writeln!(
                    out,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{}/>",
                    svg_points(points),
                    pen.colour.hex(),
                    pen.width,
                    svg_dash(pen.dash)
                ),
                Shape::Area {
                    points,
                    colour,
                    opacity,
                } => writeln!(
                    out,
                    "<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"{opacity}\"/>",
                    svg_points(points),
                    colour.hex()
                ),
                Shape::Text(label) => writeln!(out, "{}", svg_text(label)),
            };
        }
        out.push_str("</svg>\n");
        out
    }

    /// The picture as PNG bytes, text drawn with `fonts`.
    pub fn to_png(&self, fonts: &Fonts) -> Result<Vec<u8>> {
        let mut pixmap =
            Pixmap::new(self.width, self.height).ok_or_else(|| anyhow!("an empty picture"))?;
        pixmap.fill(tiny_skia::Color::WHITE);
        for shape in &self.shapes {
            match shape {
                Shape::Line { points, pen } => {
                    if let Some(path) = path_through(points, false) {
                        let stroke = Stroke {
                            width: pen.width,
                            line_cap: LineCap::Butt,
                            line_join: LineJoin::Round,
                            dash: StrokeDash::new(pen.dash.to_vec(), 0.0),
                            ..Stroke::default()
                        };
                        let paint = paint(pen.colour, 1.0);
                        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
                    }
                }
                Shape::Area {
                    points,
                    colour,
                    opacity,
                } => {
                    if let Some(path) = path_through(points, true) {
                        let paint = paint(*colour, *opacity);
                        let (rule, identity) = (FillRule::Winding, Transform::identity());
                        pixmap.fill_path(&path, &paint, rule, identity, None);
                    }
                }
                Shape::Text(label) => {
                    if let Some(path) = fonts.outline(&label.text, label.size, label.weight) {
                        let width = fonts.width(&label.text, label.size, label.weight);
                        let shift = match label.anchor {
                            Anchor::Start => 0.0,
                            Anchor::Middle => -width / 2.0,
                            Anchor::End => -width,
                        };
                        let turn = if label.upwards { -90.0 } else { 0.0 };
                        let transform = Transform::from_translate(label.at[0], label.at[1])
                            .pre_rotate(turn)
                            .pre_translate(shift, 0.0);
                        let paint = paint(label.colour, 1.0);
                        pixmap.fill_path(&path, &paint, FillRule::Winding, transform, None);
                    }
                }
            }
        }
        encode_png(&pixmap).map_err(|e| anyhow!("cannot encode the PNG: {e}"))
    }
}

/// An opaque pixmap as an RGB PNG, compressed hard: the figure's flat colours and
/// anti-aliased edges shrink about fourfold against tiny-skia's quick RGBA encoding.
fn encode_png(pixmap: &Pixmap) -> Result<Vec<u8>, png::EncodingError> {
    // Opaque everywhere (the canvas starts white), so premultiplied RGBA is plain RGBA.
    let rgb: Vec<u8> = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, pixmap.width(), pixmap.height());
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Best);
    encoder.set_filter(png::FilterType::NoFilter);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()?;
    Ok(bytes)
}

fn paint(colour: Rgb, opacity: f32) -> Paint<'static> {
    let alpha = (opacity.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut paint = Paint::default();
    paint.set_color_rgba8(colour.0, colour.1, colour.2, alpha);
    paint.anti_alias = true;
    paint
}

fn path_through(points: &[[f32; 2]], closed: bool) -> Option<tiny_skia::Path> {
    let (first, rest) = points.split_first()?;
    let mut builder = PathBuilder::new();
    builder.move_to(first[0], first[1]);
    for p in rest {
        builder.line_to(p[0], p[1]);
    }
    if closed {
        builder.close();
    }
    builder.finish()
}

/// A coordinate as SVG text, to a hundredth of a pixel: the file stays small and the same
/// picture gives the same text. (Display prints the shortest form; `+ 0.0` turns −0 into 0.)
fn svg_number(value: f32) -> String {
    ((value * 100.0).round() / 100.0 + 0.0).to_string()
}

fn svg_points(points: &[[f32; 2]]) -> String {
    let pairs: Vec<String> = points
        .iter()
        .map(|p| format!("{},{}", svg_number(p[0]), svg_number(p[1])))
        .collect();
    pairs.join(" ")
}

fn svg_dash(dash: &[f32]) -> String {
    if dash.is_empty() {
        return String::new();
    }
    let lengths: Vec<String> = dash.iter().map(|d| svg_number(*d)).collect();
    format!(" stroke-dasharray=\"{}\"", lengths.join(" "))
}

fn svg_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn svg_text(label: &Label) -> String {
    let (x, y) = (svg_number(label.at[0]), svg_number(label.at[1]));
    let anchor = match label.anchor {
        Anchor::Start => "start",
        Anchor::Middle => "middle",
        Anchor::End => "end",
    };
    let weight = match label.weight {
        Weight::Regular => "",
        Weight::Bold => " font-weight=\"bold\"",
    };
    let turn = if label.upwards {
        format!(" transform=\"rotate(-90 {x} {y})\"")
    } else {
        String::new()
    };
    format!(
        "<text x=\"{x}\" y=\"{y}\" font-family=\"{SVG_FAMILY}\" font-size=\"{}\"{weight} \
         fill=\"{}\" text-anchor=\"{anchor}\"{turn}>{}</text>",
        svg_number(label.size),
        label.colour.hex(),
        svg_escape(&label.text)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label(text: &str, at: [f32; 2]) -> Label {
        Label {
            text: text.to_string(),
            at,
            size: 20.0,
            weight: Weight::Regular,
            colour: Rgb::BLACK,
            anchor: Anchor::Start,
            upwards: false,
        }
    }

    #[test]
    fn shapes_and_text_land_in_both_formats() {
        let mut canvas = Canvas::new(120, 40);
        let pen = Pen {
            colour: Rgb(255, 0, 0),
            width: 4.0,
            dash: &[],
        };
        canvas.line(vec![[0.0, 5.0], [20.0, 5.0]], pen);
        canvas.text(label("Hi & <ok>", [30.0, 30.0]));
        let svg = canvas.to_svg();
        assert!(svg.contains("<polyline points=\"0,5 20,5\""), "{svg}");
        assert!(svg.contains(">Hi &amp; &lt;ok&gt;</text>"), "{svg}");
        assert!(
            svg.contains("font-family=\"DejaVu Sans, sans-serif\""),
            "{svg}"
        );
        let numbers: Vec<String> = [50.8449, -0.001, 3.0, 0.125].map(svg_number).into();
        assert_eq!(numbers, ["50.84", "0", "3", "0.13"]);

        let fonts = Fonts::embedded().expect("fonts");
        let png = canvas.to_png(&fonts).expect("png");
        let pixmap = Pixmap::decode_png(&png).expect("decode");
        let rgb = |x, y| {
            let p = pixmap.pixel(x, y).expect("pixel");
            [p.red(), p.green(), p.blue()]
        };
        assert_eq!(rgb(10, 5), [255, 0, 0]);
        assert_eq!(rgb(10, 30), [255, 255, 255]);
        // The text is anti-aliased outlines, not a bitmap font: black ink and grey edges.
        let text: Vec<[u8; 3]> = (30..120)
            .flat_map(|x| (10..36).map(move |y| (x, y)))
            .map(|(x, y)| rgb(x, y))
            .collect();
        let black = text.iter().filter(|p| p[0] < 40).count();
        let grey = text.iter().filter(|p| (40..220).contains(&p[0])).count();
        assert!(black > 30 && grey > 30, "{black} black, {grey} grey pixels");
        assert!(text.iter().all(|p| p[0] == p[1] && p[1] == p[2]));
    }

    #[test]
    fn anchors_and_turns_place_text_alike_in_png_and_svg() {
        let fonts = Fonts::embedded().expect("fonts");
        let ink_columns = |label: Label| {
            let mut canvas = Canvas::new(200, 200);
            canvas.text(label);
            let pixmap = Pixmap::decode_png(&canvas.to_png(&fonts).expect("png")).expect("png");
            let inked = |x, y| pixmap.pixel(x, y).is_some_and(|p| p.red() < 128);
            let xs: Vec<u32> = (0..200)
                .filter(|&x| (0..200).any(|y| inked(x, y)))
                .collect();
            let ys: Vec<u32> = (0..200)
                .filter(|&y| (0..200).any(|x| inked(x, y)))
                .collect();
            (xs[0], xs[xs.len() - 1], ys[0], ys[ys.len() - 1])
        };
        let width = fonts.width("HHH", 20.0, Weight::Regular);
        let (left, right, _, bottom) = ink_columns(Label {
            anchor: Anchor::End,
            ..label("HHH", [150.0, 100.0])
        });
        assert!((right as f32 - 150.0).abs() < 4.0 && (left as f32 - (150.0 - width)).abs() < 4.0);
        assert!((bottom as f32 - 100.0).abs() < 1.5, "baseline at {bottom}");
        // Turned upwards about its anchor: the text now runs up from (100, 150).
        let (left, right, top, bottom) = ink_columns(Label {
            upwards: true,
            ..label("HHH", [100.0, 150.0])
        });
        assert!(right <= 100 && left > 80, "{left}..{right}");
        assert!((bottom as f32 - 150.0).abs() < 4.0 && (top as f32 - (150.0 - width)).abs() < 4.0);
        let mut canvas = Canvas::new(10, 10);
        canvas.text(Label {
            upwards: true,
            ..label("y", [5.0, 5.0])
        });
        assert!(canvas.to_svg().contains("transform=\"rotate(-90 5 5)\""));
    }
}
