//! The SVG backend: writes a display list as a standalone SVG document.

use super::font::{ADVANCE, CAP_ROWS};
use super::layout::{DisplayList, Geometry, Ink, Item, Pen, Rgb};
use std::fmt::Write;

/// A monospace stack whose advance (0.6 em) matches the bitmap font's 6-pixel advance at a
/// 10-pixel em, so SVG text covers the same box as the raster text.
const FONT_FAMILY: &str = "DejaVu Sans Mono, Menlo, Consolas, monospace";
const EM_PER_FONT_PIXEL: f32 = 10.0;

fn hex(rgb: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", rgb[0], rgb[1], rgb[2])
}

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

/// Numbers with two decimals and no trailing zeros keep the document small and diffable.
fn num(v: f32) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

fn points(points: &[[f32; 2]]) -> String {
    points
        .iter()
        .map(|p| format!("{},{}", num(p[0]), num(p[1])))
        .collect::<Vec<_>>()
        .join(" ")
}

fn fill_attributes(fill: Option<Ink>) -> String {
    match fill {
        None => " fill=\"none\"".to_string(),
        Some(ink) if ink.alpha >= 1.0 => format!(" fill=\"{}\"", hex(ink.rgb)),
        Some(ink) => format!(
            " fill=\"{}\" fill-opacity=\"{}\"",
            hex(ink.rgb),
            num(ink.alpha)
        ),
    }
}

fn stroke_attributes(pen: Option<&Pen>) -> String {
    let Some(pen) = pen else {
        return String::new();
    };
    let mut out = format!(
        " stroke=\"{}\" stroke-width=\"{}\"",
        hex(pen.ink.rgb),
        num(pen.width)
    );
    if pen.ink.alpha < 1.0 {
        let _ = write!(out, " stroke-opacity=\"{}\"", num(pen.ink.alpha));
    }
    if let Some([on, off]) = pen.dash {
        let _ = write!(out, " stroke-dasharray=\"{} {}\"", num(on), num(off));
    }
    if pen.round {
        out.push_str(" stroke-linecap=\"round\" stroke-linejoin=\"round\"");
    }
    out
}

fn element(out: &mut String, item: &Item) {
    // The class names what an element depicts; data-object ties it to an object id, so that
    // scripts (and tests) can find an object's pieces.
    let class = match item.role.object() {
        Some(object) => format!("{}\" data-object=\"{object}", item.role.class()),
        None => item.role.class().to_string(),
    };
    let paint = format!(
        "{}{}",
        fill_attributes(item.fill),
        stroke_attributes(item.stroke.as_ref())
    );
    let _ = match &item.geometry {
        Geometry::Rect { x, y, w, h } => writeln!(
            out,
            "<rect class=\"{class}\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"{paint}/>",
            num(*x),
            num(*y),
            num(*w),
            num(*h)
        ),
        Geometry::Polygon(p) => {
            writeln!(
                out,
                "<polygon class=\"{class}\" points=\"{}\"{paint}/>",
                points(p)
            )
        }
        Geometry::Polyline(p) => {
            writeln!(
                out,
                "<polyline class=\"{class}\" points=\"{}\"{paint}/>",
                points(p)
            )
        }
        Geometry::Circle { cx, cy, r } => writeln!(
            out,
            "<circle class=\"{class}\" cx=\"{}\" cy=\"{}\" r=\"{}\"{paint}/>",
            num(*cx),
            num(*cy),
            num(*r)
        ),
        Geometry::Text { x, y, unit, text } => {
            let length = text.chars().count() as f32 * ADVANCE as f32 * unit;
            writeln!(
                out,
                "<text class=\"{class}\" x=\"{}\" y=\"{}\" font-family=\"{FONT_FAMILY}\" \
                 font-size=\"{}\" textLength=\"{}\" lengthAdjust=\"spacingAndGlyphs\" \
                 xml:space=\"preserve\"{paint}>{}</text>",
                // A monospace glyph sits in the middle of its advance, while the bitmap glyph
                // leaves its blank column on the right: shift by half a column to line them up.
                num(x - 0.5 * unit),
                num(y + CAP_ROWS as f32 * unit),
                num(EM_PER_FONT_PIXEL * unit),
                num(length),
                escape(text)
            )
        }
    };
}

/// The SVG document of `list`.
pub(crate) fn write(list: &DisplayList) -> String {
    let mut out = String::new();
    let (w, h) = (list.width, list.height);
    let _ = writeln!(out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         viewBox=\"0 0 {w} {h}\">"
    );
    let _ = writeln!(
        out,
        "<rect class=\"background\" width=\"{w}\" height=\"{h}\" fill=\"{}\"/>",
        hex(list.background)
    );
    for item in &list.items {
        element(&mut out, item);
    }
    out.push_str("</svg>\n");
    out
}
