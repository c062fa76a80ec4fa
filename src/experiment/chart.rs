//! What the experiment's figures share on plotters: the embedded typeface and the text set in
//! it, the pens that tell the methods apart, the axes, and one drawing written as SVG and as
//! PNG.
//!
//! A figure is a [`Drawing`]: laid out once, then drawn by the same code on plotters' SVG
//! backend and on its bitmap backend, so both formats show the same picture. Text is DejaVu
//! Sans, embedded in the binary: the PNG needs no font on the machine, and the SVG names the
//! same face with a sans-serif fallback. The files are subsets of DejaVu Sans 2.37 (Latin,
//! Greek and a few symbols); `assets/fonts/README.md` says how they were made and
//! `assets/fonts/LICENSE-DejaVu.txt` is their licence.
//!
//! The text is a [`Text`] style of its own, not plotters' `ab_glyph` fonts: those drop each
//! glyph's left side bearing and round every pen position down, so the letters of a 13 px
//! label sit up to two pixels from their places ("orac le"). plotters' backends draw a `Text`
//! like their own styles — the SVG backend writes a `<text>` element, the bitmap backend asks
//! it for the glyphs' pixels, which it gets from `ab_glyph` at their true positions.

use crate::files::write_atomic;
use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont};
use anyhow::{anyhow, Result};
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::CoordTranslate;
use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, IntoDrawingArea};
use plotters::element::{
    DashedPathElement, DottedPathElement, Drawable, PathElement, PointCollection, Rectangle,
};
use plotters::prelude::{BitMapBackend, ChartBuilder, ChartContext, SVGBackend};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    Color, FontDesc, FontFamily, FontStyle, FontTransform, RGBColor, ShapeStyle, BLACK,
    TRANSPARENT, WHITE,
};
use plotters_backend::{
    BackendColor, BackendCoord, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};
use std::convert::Infallible;
use std::fmt::Display;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The SVG's `font-family`: the embedded face by name, any sans-serif face where it is missing.
const FAMILY: &str = "DejaVu Sans, sans-serif";

const REGULAR: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const BOLD: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold.ttf");

/// DejaVu Sans' x-height, in ems. plotters' SVG backend centres a text vertically by moving it
/// down half an x-height (`dy="0.5ex"`); the PNG's text is centred the same way.
const X_HEIGHT: f64 = 1120.0 / 2048.0;

/// plotters' SVG backend writes a text's size over 1.24 as its `font-size`.
const SVG_SIZE_PER_EM: f64 = 1.24;

/// The figures' text colour.
pub const TEXT_COLOUR: RGBColor = RGBColor(40, 40, 40);
const TICK_COLOUR: RGBColor = RGBColor(60, 60, 60);
const AXIS_COLOUR: RGBColor = RGBColor(90, 90, 90);
const GRID_COLOUR: RGBColor = RGBColor(228, 228, 228);
/// Size (em) of tick labels, pixels.
const TICK_PX: f64 = 12.0;
/// Size (em) of axis titles, pixels.
pub const AXIS_TITLE_PX: f64 = 13.0;
/// Length of a tick mark, pixels; its label starts twice as far from the axis.
const TICK_MARK: i32 = 4;

/// The two weights the figures use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weight {
    /// Ticks, legends, axis titles and captions.
    Regular,
    /// Titles.
    Bold,
}

/// The embedded faces, parsed.
#[derive(Debug, Clone)]
pub struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

impl Fonts {
    /// Parses the embedded faces (they are part of the binary, so this fails only on a broken
    /// build).
    pub fn embedded() -> Result<Self> {
        let parse = |bytes: &'static [u8], file: &str| {
            FontRef::try_from_slice(bytes)
                .map_err(|e| anyhow!("the embedded font {file} is damaged: {e}"))
        };
        Ok(Fonts {
            regular: parse(REGULAR, "DejaVuSans.ttf")?,
            bold: parse(BOLD, "DejaVuSans-Bold.ttf")?,
        })
    }

    fn face(&self, weight: Weight) -> &FontRef<'static> {
        match weight {
            Weight::Regular => &self.regular,
            Weight::Bold => &self.bold,
        }
    }

    /// Text of an em of `em` pixels, anchored at its left end and vertical middle.
    pub fn text(&self, em: f64, weight: Weight, colour: RGBColor) -> Text {
        Text {
            face: self.face(weight).clone(),
            weight,
            em,
            colour,
            anchor: HPos::Left,
            upwards: false,
        }
    }

    /// Width of `text` set at an em of `em` pixels.
    pub fn width(&self, text: &str, em: f64, weight: Weight) -> f64 {
        self.text(em, weight, BLACK).width(text)
    }
}

/// A text style in an embedded face: its size, colour and anchor, and the glyphs it sets.
#[derive(Clone)]
pub struct Text {
    face: FontRef<'static>,
    weight: Weight,
    /// The em, pixels.
    em: f64,
    colour: RGBColor,
    /// Where the anchor sits along the text (always at its vertical middle).
    anchor: HPos,
    /// Turned a quarter anticlockwise, reading upwards (a y-axis title).
    upwards: bool,
}

impl Text {
    /// The same text anchored at `anchor` along it.
    pub fn anchored(&self, anchor: HPos) -> Text {
        Text {
            anchor,
            ..self.clone()
        }
    }

    /// The same text reading upwards.
    pub fn upwards(&self) -> Text {
        Text {
            upwards: true,
            ..self.clone()
        }
    }

    /// ab_glyph's scale for the em: it scales ascent to descent, not the em.
    fn scale(&self) -> PxScale {
        let units_per_em = self.face.units_per_em().unwrap_or(2048.0);
        PxScale::from(self.em as f32 * self.face.height_unscaled() / units_per_em)
    }

    /// The glyphs of `text` and where each starts along the baseline, pixels (kerned; a
    /// character the subset lacks is set as `?`).
    fn glyphs(&self, text: &str) -> (Vec<(GlyphId, f32)>, f32) {
        let font = self.face.as_scaled(self.scale());
        let (mut x, mut previous, mut glyphs) = (0.0f32, None, Vec::new());
        for c in text.chars() {
            let id = match font.glyph_id(c) {
                GlyphId(0) => font.glyph_id('?'),
                id => id,
            };
            if let Some(previous) = previous {
                x += font.kern(previous, id);
            }
            glyphs.push((id, x));
            x += font.h_advance(id);
            previous = Some(id);
        }
        (glyphs, x)
    }

    /// Width of `text` in this style, pixels.
    pub fn width(&self, text: &str) -> f64 {
        f64::from(self.glyphs(text).1)
    }
}

impl BackendTextStyle for Text {
    type FontError = Infallible;

    fn color(&self) -> BackendColor {
        self.colour.to_backend_color()
    }

    /// The SVG backend divides this by 1.24 for the `font-size`: that gives the em.
    fn size(&self) -> f64 {
        self.em * SVG_SIZE_PER_EM
    }

    fn transform(&self) -> FontTransform {
        if self.upwards {
            FontTransform::Rotate270
        } else {
            FontTransform::None
        }
    }

    fn style(&self) -> FontStyle {
        match self.weight {
            Weight::Regular => FontStyle::Normal,
            Weight::Bold => FontStyle::Bold,
        }
    }

    fn anchor(&self) -> Pos {
        Pos::new(self.anchor, VPos::Center)
    }

    fn family(&self) -> FontFamily<'_> {
        FontFamily::Name(FAMILY)
    }

    /// From 0.8 em above the baseline to half an x-height less below it: the bitmap backend
    /// puts the box's middle at the anchor, which puts the baseline half an x-height under it,
    /// where the SVG's `dy="0.5ex"` puts it.
    fn layout_box(&self, text: &str) -> Result<((i32, i32), (i32, i32)), Infallible> {
        let above = (0.8 * self.em).round() as i32;
        let below = above - (X_HEIGHT * self.em).round() as i32;
        Ok(((0, -above), (self.width(text).ceil() as i32, below)))
    }

    /// The glyphs' coverage, baseline at `pos`, each glyph at its own (fractional) place.
    fn draw<E, F: FnMut(i32, i32, BackendColor) -> Result<(), E>>(
        &self,
        text: &str,
        (x0, y0): BackendCoord,
        mut draw: F,
    ) -> Result<Result<(), E>, Infallible> {
        let scale = self.scale();
        let ink = self.colour.to_backend_color();
        let mut pixels: Vec<(i32, i32, f32)> = Vec::new();
        for (id, x) in self.glyphs(text).0 {
            let glyph = id.with_scale_and_position(scale, ab_glyph::point(x, 0.0));
            if let Some(outline) = self.face.outline_glyph(glyph) {
                let bounds = outline.px_bounds();
                let (left, top) = (bounds.min.x as i32, bounds.min.y as i32);
                outline.draw(|gx, gy, coverage| {
                    pixels.push((left + gx as i32, top + gy as i32, coverage));
                });
            }
        }
        for (x, y, coverage) in pixels {
            let colour = BackendColor {
                alpha: ink.alpha * f64::from(coverage.min(1.0)),
                rgb: ink.rgb,
            };
            if let Err(e) = draw(x0 + x, y0 + y, colour) {
                return Ok(Err(e));
            }
        }
        Ok(Ok(()))
    }
}

/// One label: a text at a pixel of an area, drawn by the backend in a [`Text`] style.
struct Label<'a> {
    text: &'a str,
    at: BackendCoord,
    style: &'a Text,
}

impl<'a> PointCollection<'a, BackendCoord> for &'a Label<'_> {
    type Point = &'a BackendCoord;
    type IntoIter = std::iter::Once<&'a BackendCoord>;

    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<DB: DrawingBackend> Drawable<DB> for Label<'_> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut points: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        match points.next() {
            Some(at) => backend.draw_text(self.text, self.style, at),
            None => Ok(()),
        }
    }
}

/// `text` in `style` with its anchor at `at` (pixels of `area`).
pub fn label<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    at: (f64, f64),
    style: &Text,
) -> Result<()> {
    let at = (at.0.round() as i32, at.1.round() as i32);
    area.draw(&Label { text, at, style }).map_err(failed)
}

/// The vertical middle of a text of `em` pixels whose baseline is at `baseline`: layouts speak
/// of baselines, [`Text`] anchors at the middle (half an x-height above the baseline).
pub fn middle(baseline: f64, em: f64) -> f64 {
    baseline - 0.5 * X_HEIGHT * em
}

/// How a line's ink is laid along it, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// Unbroken.
    Solid,
    /// Dashes this long, this far apart.
    Dashed(u32, u32),
    /// Dashes this long, this far apart, a dot in the middle of each gap.
    DashDot(u32, u32),
    /// Dots this far apart (centre to centre).
    Dotted(u32),
}

impl Pattern {
    /// Pixels after which the pattern repeats, and the gap after its last ink (0 and 0 for a
    /// solid line).
    fn period(self) -> (u32, u32) {
        match self {
            Pattern::Solid => (0, 0),
            Pattern::Dashed(on, off) | Pattern::DashDot(on, off) => (on + off, off),
            Pattern::Dotted(every) => (every, every / 2),
        }
    }

    /// Length of a legend's line sample of at most `room` pixels: whole repeats of the pattern
    /// ending on ink, so that every sample shows its pattern cleanly.
    pub fn sample_length(self, room: u32) -> u32 {
        match self.period() {
            (0, _) => room,
            (period, gap) => ((room + gap) / period).max(1) * period - gap,
        }
    }
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pen {
    /// Its colour.
    pub colour: RGBColor,
    /// Its width, pixels.
    pub width: u32,
    /// Its pattern.
    pub pattern: Pattern,
}

/// A drawing failed: plotters' error, with the figure's context.
pub fn failed(error: impl Display) -> anyhow::Error {
    anyhow!("cannot draw the figure: {error}")
}

/// A polyline through `points` (in `area`'s coordinates) stroked with `pen`.
pub fn line<DB, CT>(area: &DrawingArea<DB, CT>, points: &[CT::From], pen: Pen) -> Result<()>
where
    DB: DrawingBackend,
    CT: CoordTranslate,
    CT::From: Clone,
{
    let style = ShapeStyle::from(pen.colour).stroke_width(pen.width);
    let path = || points.iter().cloned();
    // A dot is a square as wide as the line, so that it reads as part of it (both backends
    // fill a rectangle up to, not including, its second corner).
    let (side, fill) = (
        pen.width.max(1) as i32,
        ShapeStyle::from(pen.colour).filled(),
    );
    let square = move |(x, y): BackendCoord| {
        let corner = (x - side / 2, y - side / 2);
        Rectangle::new([corner, (corner.0 + side, corner.1 + side)], fill)
    };
    match pen.pattern {
        Pattern::Solid => area.draw(&PathElement::new(points.to_vec(), style)),
        Pattern::Dashed(on, off) => area.draw(&DashedPathElement::new(path(), on, off, style)),
        Pattern::DashDot(on, off) => area
            .draw(&DashedPathElement::new(path(), on, off, style))
            .and_then(|()| {
                area.draw(&DottedPathElement::new(
                    path(),
                    on + off / 2,
                    on + off,
                    square,
                ))
            }),
        Pattern::Dotted(every) => {
            area.draw(&DottedPathElement::new(path(), every / 2, every, square))
        }
    }
    .map_err(failed)
}

/// A plot of `x` against `y` on `area`, inset by (left, top, right, bottom) pixels for the tick
/// labels and the titles [`axes`] draws.
pub fn plot<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (left, top, right, bottom): (u32, u32, u32, u32),
    x: Range<f64>,
    y: Range<f64>,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    ChartBuilder::on(area)
        .margin_top(top)
        .margin_right(right)
        .x_label_area_size(bottom)
        .y_label_area_size(left)
        .build_cartesian_2d(x, y)
        .map_err(failed)
}

/// One row of a legend on `root`: a sample of `pen`'s line from `left`, then `text`, centred
/// on `y`.
pub fn legend_row<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (left, y): (f64, f64),
    pen: Pen,
    text: &str,
    style: &Text,
) -> Result<()> {
    let (start, y_px) = (left as i32, y.round() as i32);
    let end = start + pen.pattern.sample_length(30) as i32;
    line(root, &[(start, y_px), (end, y_px)], pen)?;
    label(root, text, (left + 36.0, y), style)
}

/// What [`axes`] draws besides the grid and the axis lines.
pub struct Axes<'a> {
    /// At most this many ticks on the x and the y axis.
    pub ticks: (usize, usize),
    /// Decimals of their labels.
    pub decimals: (usize, usize),
    /// The x-axis title and its gap below the tick labels (from the axis to its baseline, the
    /// gap, a tick label's and the title's size), pixels.
    pub x_title: (&'a str, f64),
    /// The y-axis title, reading upwards, and the x pixel of its middle, if any.
    pub y_title: Option<(&'a str, f64)>,
}

/// A plot's axes: grid lines at the y ticks, the left and bottom axes with their tick marks
/// (plotters' mesh, its own labels hidden), the tick labels and the titles in [`Text`] on
/// `root`.
pub fn axes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    fonts: &Fonts,
    axes: &Axes,
) -> Result<()> {
    let hidden = FontDesc::new(FontFamily::SansSerif, 1.0, FontStyle::Normal).color(&TRANSPARENT);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(axes.ticks.0)
        .y_labels(axes.ticks.1)
        .bold_line_style(GRID_COLOUR)
        .light_line_style(TRANSPARENT)
        .axis_style(AXIS_COLOUR)
        .set_all_tick_mark_size(TICK_MARK)
        .label_style(hidden)
        .draw()
        .map_err(failed)?;
    let (x_range, y_range) = (chart.x_range(), chart.y_range());
    let pixel = |x, y| {
        let (x, y) = chart.backend_coord(&(x, y));
        (f64::from(x), f64::from(y))
    };
    let ((left, bottom), (right, top)) = (
        pixel(x_range.start, y_range.start),
        pixel(x_range.end, y_range.end),
    );
    let tick = fonts.text(TICK_PX, Weight::Regular, TICK_COLOUR);
    let gap = f64::from(2 * TICK_MARK);
    let centred = tick.anchored(HPos::Center);
    for x in RangedCoordf64::from(x_range.clone()).key_points(axes.ticks.0) {
        let at = (pixel(x, y_range.start).0, bottom + gap + 0.5 * TICK_PX);
        label(root, &tick_label(x, axes.decimals.0), at, &centred)?;
    }
    let right_aligned = tick.anchored(HPos::Right);
    for y in RangedCoordf64::from(y_range.clone()).key_points(axes.ticks.1) {
        let at = (left - gap, pixel(x_range.start, y).1);
        label(root, &tick_label(y, axes.decimals.1), at, &right_aligned)?;
    }
    let title = fonts
        .text(AXIS_TITLE_PX, Weight::Regular, TEXT_COLOUR)
        .anchored(HPos::Center);
    let (x_title, x_gap) = axes.x_title;
    let baseline = bottom + x_gap + TICK_PX + AXIS_TITLE_PX;
    let at = ((left + right) / 2.0, middle(baseline, AXIS_TITLE_PX));
    label(root, x_title, at, &title)?;
    if let Some((y_title, x)) = axes.y_title {
        label(root, y_title, (x, (top + bottom) / 2.0), &title.upwards())?;
    }
    Ok(())
}

/// An axis range: `[low, high]` widened to whole steps of the ticks plotters draws for at
/// most `ticks` of them, and the decimals those ticks need.
pub fn axis_range(low: f64, high: f64, ticks: usize) -> (Range<f64>, usize) {
    let (low, high) = if high > low {
        (low, high)
    } else {
        (low - 0.5, low + 0.5)
    };
    let points = RangedCoordf64::from(low..high).key_points(ticks);
    let step = match points.as_slice() {
        [a, b, ..] => b - a,
        _ => high - low,
    };
    let (first, last) = ((low / step).floor(), (high / step).ceil());
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    (first * step..last * step, decimals)
}

/// A tick's label with `decimals` decimals, a true minus sign for negative values.
pub fn tick_label(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    match text.strip_prefix('-') {
        // −0.0 prints as "-0.0": no sign for zero.
        Some(digits) if digits.chars().any(|c| c.is_ascii_digit() && c != '0') => {
            format!("−{digits}")
        }
        Some(digits) => digits.to_string(),
        None => text,
    }
}

/// A figure that plotters can draw on any backend.
pub trait Drawing {
    /// Its size, pixels.
    fn size(&self) -> (u32, u32);

    /// Draws it on `root`, a white area of [`Drawing::size`].
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

fn draw_on<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, drawing: &impl Drawing) -> Result<()> {
    root.fill(&WHITE).map_err(failed)?;
    drawing.draw(&root)?;
    root.present().map_err(failed)
}

/// The drawing as an SVG document.
pub fn to_svg(drawing: &impl Drawing) -> Result<String> {
    let mut svg = String::new();
    draw_on(
        SVGBackend::with_string(&mut svg, drawing.size()).into_drawing_area(),
        drawing,
    )?;
    Ok(svg)
}

/// The drawing as PNG bytes.
pub fn to_png(drawing: &impl Drawing) -> Result<Vec<u8>> {
    let (width, height) = drawing.size();
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    draw_on(
        BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area(),
        drawing,
    )?;
    encode_png(&rgb, width, height).map_err(|e| anyhow!("cannot encode the PNG: {e}"))
}

/// RGB pixels as a PNG, compressed hard: the figures' flat colours shrink about fourfold
/// against a quick encoding. (plotters' own encoder would bring in the `image` crate.)
fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Best);
    encoder.set_filter(png::FilterType::NoFilter);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(bytes)
}

/// Writes `STEM.svg` and `STEM.png` into `dir`; returns their paths.
pub fn write(dir: &Path, stem: &str, drawing: &impl Drawing) -> Result<(PathBuf, PathBuf)> {
    let (svg_path, png_path) = (
        dir.join(format!("{stem}.svg")),
        dir.join(format!("{stem}.png")),
    );
    write_atomic(&svg_path, to_svg(drawing)?.as_bytes())?;
    write_atomic(&png_path, &to_png(drawing)?)?;
    Ok((svg_path, png_path))
}

/// A PNG's width, height and RGB pixels, for tests that look at a figure's pixels.
#[cfg(test)]
pub(super) fn decode_png(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("png header");
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels).expect("png pixels");
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    (frame.width as usize, frame.height as usize, pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A red line and a text, for the backends' tests.
    struct Sample {
        text: &'static str,
        fonts: Fonts,
    }

    impl Drawing for Sample {
        fn size(&self) -> (u32, u32) {
            (120, 40)
        }

        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
            let pen = Pen {
                colour: RGBColor(255, 0, 0),
                width: 4,
                pattern: Pattern::Solid,
            };
            line(root, &[(0, 5), (20, 5)], pen)?;
            let style = self.fonts.text(20.0, Weight::Regular, BLACK);
            label(root, self.text, (30.0, 24.0), &style)
        }
    }

    #[test]
    fn lines_and_text_land_in_both_formats() {
        let fonts = Fonts::embedded().expect("fonts");
        let sample = Sample {
            text: "Hi & <ok>",
            fonts,
        };
        let svg = to_svg(&sample).expect("svg");
        assert!(svg.contains("points=\"0,5 20,5 \""), "{svg}");
        assert!(svg.contains(">\nHi &amp; &lt;ok&gt;\n</text>"), "{svg}");
        assert!(
            svg.contains("font-family=\"DejaVu Sans, sans-serif\""),
            "{svg}"
        );
        let (width, height, pixels) = decode_png(&to_png(&sample).expect("png"));
        assert_eq!((width, height), (120, 40));
        let rgb = |x: usize, y: usize| {
            let i = 3 * (y * width + x);
            [pixels[i], pixels[i + 1], pixels[i + 2]]
        };
        assert_eq!(rgb(10, 5), [255, 0, 0]);
        assert_eq!(rgb(10, 30), [255, 255, 255]);
        // The text is the embedded face's anti-aliased outlines: black ink and grey edges.
        let text: Vec<[u8; 3]> = (30..120)
            .flat_map(|x| (5..40).map(move |y| (x, y)))
            .map(|(x, y)| rgb(x, y))
            .collect();
        let black = text.iter().filter(|p| p[0] < 40).count();
        let grey = text.iter().filter(|p| (40..220).contains(&p[0])).count();
        assert!(black > 30 && grey > 30, "{black} black, {grey} grey pixels");
        assert!(text.iter().all(|p| p[0] == p[1] && p[1] == p[2]));
    }

    /// One label, for the text's tests.
    struct One {
        text: &'static str,
        at: (f64, f64),
        style: Text,
    }

    impl Drawing for One {
        fn size(&self) -> (u32, u32) {
            (200, 200)
        }

        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
            label(root, self.text, self.at, &self.style)
        }
    }

    /// The first and last inked column and row of a drawing's PNG.
    fn ink(drawing: &impl Drawing) -> (usize, usize, usize, usize) {
        let (width, height, pixels) = decode_png(&to_png(drawing).expect("png"));
        let inked = |x: usize, y: usize| pixels[3 * (y * width + x)] < 128;
        let xs: Vec<usize> = (0..width)
            .filter(|&x| (0..height).any(|y| inked(x, y)))
            .collect();
        let ys: Vec<usize> = (0..height)
            .filter(|&y| (0..width).any(|x| inked(x, y)))
            .collect();
        (xs[0], xs[xs.len() - 1], ys[0], ys[ys.len() - 1])
    }

    #[test]
    fn text_sits_at_its_anchor_alike_in_png_and_svg() {
        let fonts = Fonts::embedded().expect("fonts");
        let style = fonts.text(20.0, Weight::Regular, BLACK);
        let width = style.width("HHH");
        let baseline = 100.0 + 0.5 * X_HEIGHT * 20.0;
        let right = One {
            text: "HHH",
            at: (150.0, 100.0),
            style: style.anchored(HPos::Right),
        };
        let (left, right_ink, _, bottom) = ink(&right);
        // An H's side bearings are 201 units, about 2 px at this size; the text's box is whole
        // pixels, and an edge pixel counts as ink from half coverage on.
        let bearing = 201.0 * 20.0 / 2048.0;
        assert!(
            (right_ink as f64 - (150.0 - bearing)).abs() < 2.5,
            "ends at {right_ink}"
        );
        assert!(
            (left as f64 - (150.0 - width + bearing)).abs() < 2.5,
            "starts at {left}"
        );
        assert!(
            (bottom as f64 + 1.0 - baseline).abs() < 1.5,
            "baseline at {bottom}"
        );
        let svg = to_svg(&right).expect("svg");
        for attribute in [
            "x=\"150\"",
            "y=\"100\"",
            "dy=\"0.5ex\"",
            "text-anchor=\"end\"",
            "font-size=\"20\"",
        ] {
            assert!(svg.contains(attribute), "{attribute} in {svg}");
        }
        // Turned upwards about its middle: the text now runs up through (100, 100), its
        // baseline to the right of the anchor.
        let up = One {
            text: "HHH",
            at: (100.0, 100.0),
            style: style.anchored(HPos::Center).upwards(),
        };
        let (left, right_ink, top, bottom) = ink(&up);
        assert!(
            right_ink as f64 + 1.0 - baseline < 1.5 && left > 80,
            "{left}..{right_ink}"
        );
        assert!(
            (top as f64 - (100.0 - width / 2.0 + bearing)).abs() < 2.5,
            "top {top}"
        );
        assert!(
            (bottom as f64 - (100.0 + width / 2.0 - bearing)).abs() < 2.5,
            "bottom {bottom}"
        );
        assert!(to_svg(&up).expect("svg").contains("rotate(270, 100, 100)"));
    }

    #[test]
    fn glyphs_keep_their_side_bearings() {
        // plotters' own ab_glyph text drops the bearings, so the gap between two `l`s
        // differs from the gap between two `o`s by the bearings' whole pixels; here the ink
        // of "lo" starts where an `l`'s bearing says.
        let fonts = Fonts::embedded().expect("fonts");
        let style = fonts.text(40.0, Weight::Regular, BLACK);
        let scale = 40.0 / 2048.0;
        let (left, ..) = ink(&One {
            text: "lo",
            at: (20.0, 100.0),
            style: style.clone(),
        });
        // DejaVu Sans' `l` has a left side bearing of 193 units.
        let bearing = 193.0 * scale;
        assert!(
            (left as f64 - (20.0 + bearing)).abs() <= 1.0,
            "ink at {left}"
        );
        assert!((style.width("lo") - (569.0 + 1253.0) * scale).abs() < 0.5);
    }

    #[test]
    fn the_embedded_faces_measure_the_text() {
        let fonts = Fonts::embedded().expect("fonts");
        let width = |t: &str, w| fonts.width(t, 20.0, w);
        // Proportional: an `i` is narrower than an `m`; bold is wider than regular.
        assert!(width("i", Weight::Regular) < 0.5 * width("m", Weight::Regular));
        assert!(width("gem", Weight::Bold) > width("gem", Weight::Regular));
        assert!(width("mm", Weight::Regular) > 1.9 * width("m", Weight::Regular));
        // The x-height the text is centred by is the face's: an `x` 100 px to the em.
        let x = fonts.text(100.0, Weight::Regular, BLACK);
        let glyph = x.face.glyph_id('x').with_scale(x.scale());
        let bounds = x.face.outline_glyph(glyph).expect("ink").px_bounds();
        assert!((f64::from(bounds.height()) - 100.0 * X_HEIGHT).abs() <= 1.0);
        for weight in [Weight::Regular, Weight::Bold] {
            for c in (' '..='~').chain(['−', '±', '×', 'λ', '…']) {
                assert_ne!(fonts.face(weight).glyph_id(c), GlyphId(0), "{c:?}");
            }
        }
    }

    #[test]
    fn ranges_end_on_ticks_and_labels_are_round() {
        let (range, decimals) = axis_range(-0.93, 0.41, 6);
        assert_eq!((range.start, range.end, decimals), (-1.0, 0.5, 1));
        let (range, decimals) = axis_range(0.0, 0.2, 5);
        assert_eq!((range.start, range.end, decimals), (0.0, 0.2, 2));
        let flat = axis_range(0.3, 0.3, 5).0;
        assert!(flat.start < 0.3 && flat.end > 0.3);
        assert_eq!(tick_label(-0.6000000000000001, 1), "−0.6");
        assert_eq!(tick_label(-0.0, 1), "0.0");
        assert_eq!(tick_label(0.4, 1), "0.4");
        assert_eq!(tick_label(0.05, 2), "0.05");
    }
}
