//! Turns a [`Scene`] into a backend-neutral display list in pixel coordinates. Both the raster
//! backend (PNG, GIF) and the SVG backend only translate these items, so the two always agree.

use super::error::RenderError;
use super::font::{self, CAP_ROWS, CELL_ROWS};
use super::scene::{EdgeMark, Frame, Scene};
use crate::shape::{ObjectSpec, Shape};
use crate::state::{Pose, State};
use crate::world::{Rect, WorldConfig};

/// An sRGB colour.
pub(crate) type Rgb = [u8; 3];

/// Paper around the room and behind the caption.
pub(crate) const BACKGROUND: Rgb = [255, 255, 255];
/// The room's floor.
pub(crate) const FLOOR: Rgb = [244, 241, 233];
const WALL: Rgb = [58, 58, 66];
const GRID: Rgb = [225, 220, 206];
const BOUNDS: Rgb = [140, 140, 140];
const TEXT: Rgb = [28, 28, 32];
const BADGE: Rgb = [255, 255, 255];
const MOVE_ARROW: Rgb = [105, 105, 115];
const HALO: Rgb = [255, 255, 255];

/// Thickness of the drawn walls, in metres (the walls rect gives their inner faces).
const WALL_THICKNESS_M: f64 = 0.5;
/// Spacing of the optional grid lines, in metres.
const GRID_STEP_M: f64 = 2.0;
/// Smallest and largest accepted picture width.
pub(crate) const SIZE_RANGE_PX: std::ops::RangeInclusive<u32> = 64..=4096;
/// Coordinates are clamped to this many pixels either side of the picture, so that a pose far
/// outside the room still gives finite, rasterisable numbers.
const COORD_LIMIT_PX: f64 = 1.0e5;

/// A colour with opacity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ink {
    pub rgb: Rgb,
    pub alpha: f32,
}

impl Ink {
    const fn solid(rgb: Rgb) -> Ink {
        Ink { rgb, alpha: 1.0 }
    }
    const fn faint(rgb: Rgb, alpha: f32) -> Ink {
        Ink { rgb, alpha }
    }
}

/// How a line is drawn.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Pen {
    pub ink: Ink,
    pub width: f32,
    /// Dash and gap lengths in pixels.
    pub dash: Option<[f32; 2]>,
    /// Round caps and joins (otherwise butt caps and miter joins).
    pub round: bool,
}

/// What is drawn, in pixels (y down).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Geometry {
    Rect {
        x: f32,
        y: f32,
        w: f32,
        h: f32,
    },
    /// A closed polygon.
    Polygon(Vec<[f32; 2]>),
    /// An open polyline.
    Polyline(Vec<[f32; 2]>),
    Circle {
        cx: f32,
        cy: f32,
        r: f32,
    },
    /// A line of bitmap-font text; (x, y) is the top-left of the first glyph cell and `unit` the
    /// size of one font pixel. The ink is the item's fill.
    Text {
        x: f32,
        y: f32,
        unit: f32,
        text: String,
    },
}

/// What an item depicts; the SVG backend writes it as the element's class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Role {
    Wall,
    Floor,
    Grid,
    Bounds,
    Ghost(usize),
    Move(usize),
    Object(usize),
    Heading(usize),
    Edge,
    Label(usize),
    Frame,
    Caption,
}

impl Role {
    /// The SVG class name.
    pub fn class(self) -> &'static str {
        match self {
            Role::Wall => "wall",
            Role::Floor => "floor",
            Role::Grid => "grid",
            Role::Bounds => "bounds",
            Role::Ghost(_) => "ghost",
            Role::Move(_) => "move",
            Role::Object(_) => "object",
            Role::Heading(_) => "heading",
            Role::Edge => "edge",
            Role::Label(_) => "label",
            Role::Frame => "frame",
            Role::Caption => "caption",
        }
    }

    /// The object an item belongs to, if any.
    pub fn object(self) -> Option<usize> {
        match self {
            Role::Ghost(i)
            | Role::Move(i)
            | Role::Object(i)
            | Role::Heading(i)
            | Role::Label(i) => Some(i),
            _ => None,
        }
    }
}

/// One drawing instruction: fill first, then stroke.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Item {
    pub role: Role,
    pub geometry: Geometry,
    pub fill: Option<Ink>,
    pub stroke: Option<Pen>,
}

/// A whole picture: its size, its paper colour and the items in painting order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DisplayList {
    pub width: u32,
    pub height: u32,
    pub background: Rgb,
    pub items: Vec<Item>,
}

impl DisplayList {
    /// Every distinct colour the items use, opaque as painted over the floor where translucent,
    /// plus the raw colours (used to build the GIF palette).
    pub fn colours(&self) -> Vec<Rgb> {
        let mut out = vec![self.background, FLOOR];
        let inks = self
            .items
            .iter()
            .flat_map(|item| [item.fill, item.stroke.as_ref().map(|pen| pen.ink)]);
        for ink in inks.flatten() {
            for rgb in [ink.rgb, blend(FLOOR, ink.rgb, ink.alpha)] {
                if !out.contains(&rgb) {
                    out.push(rgb);
                }
            }
        }
        out
    }
}

/// `from` moved towards `to` by `t` ∈ [0, 1].
pub(crate) fn blend(from: Rgb, to: Rgb, t: f32) -> Rgb {
    let mix = |a: u8, b: u8| (f32::from(a) + (f32::from(b) - f32::from(a)) * t).round() as u8;
    [
        mix(from[0], to[0]),
        mix(from[1], to[1]),
        mix(from[2], to[2]),
    ]
}

/// The outline colour of an object: its fill, darkened.
fn outline_of(rgb: Rgb) -> Rgb {
    blend(rgb, [0, 0, 0], 0.45)
}

/// The colour of a mapping edge: black none, red rotation, blue scale, purple both.
pub(crate) fn edge_rgb(edge: &EdgeMark) -> Rgb {
    match (edge.rotation, edge.scale) {
        (false, false) => [25, 25, 25],
        (true, false) => [220, 30, 30],
        (false, true) => [30, 90, 230],
        (true, true) => [145, 40, 185],
    }
}

fn frame_rgb(frame: Frame) -> Rgb {
    match frame {
        Frame::Accepted => [40, 160, 70],
        Frame::Rejected => [210, 45, 45],
        Frame::Pending => [235, 165, 25],
    }
}

/// Where the room lands in the picture: the mapping from world metres (y up) to pixels (y down)
/// and the size of the picture. The same for every picture of a world at a given width, with or
/// without a frame, so that query pictures line up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewport {
    /// The world rectangle shown (the walls and their thickness).
    view: Rect,
    /// Pixels per metre.
    scale: f64,
    /// Width of the band around the picture that holds the optional frame, plus a gap.
    margin: f64,
    frame_width: f64,
    /// Top of the caption strip, if the picture has one.
    caption_top: Option<f64>,
    /// Size of one font pixel of the caption.
    caption_unit: u32,
    /// Size of one font pixel of the id labels, which follow the objects' size on screen.
    label_unit: u32,
    width: u32,
    height: u32,
}

impl Viewport {
    /// The viewport of a picture of `world`, `size_px` wide, with a caption strip under the room
    /// when `with_caption`. The height follows the room's aspect ratio.
    pub fn new(
        world: &WorldConfig,
        size_px: u32,
        with_caption: bool,
    ) -> Result<Viewport, RenderError> {
        if !SIZE_RANGE_PX.contains(&size_px) {
            return Err(RenderError::BadSize(size_px));
        }
        if !world.walls.is_valid() || !world.bounds.is_valid() {
            return Err(RenderError::BadWorld);
        }
        let size = f64::from(size_px);
        let frame_width = (size * 0.012).round().max(3.0);
        let margin = frame_width + (size * 0.008).round().max(2.0);
        let view = Rect::new(
            world.walls.x_min - WALL_THICKNESS_M,
            world.walls.y_min - WALL_THICKNESS_M,
            world.walls.x_max + WALL_THICKNESS_M,
            world.walls.y_max + WALL_THICKNESS_M,
        );
        let scale = (size - 2.0 * margin) / view.width();
        let room_height = view.height() * scale;
        // Very tall rooms would give absurd pictures; the width bound keeps memory in check.
        if !(room_height.is_finite() && room_height <= 4.0 * f64::from(*SIZE_RANGE_PX.end())) {
            return Err(RenderError::BadWorld);
        }
        let caption_unit = (size / 250.0).round().max(1.0) as u32;
        let label_unit = (scale * 0.07).round().max(1.0) as u32;
        let caption_height = f64::from((CELL_ROWS + 4) * caption_unit);
        let caption_top = with_caption.then_some(margin + room_height);
        let height = 2.0 * margin + room_height + if with_caption { caption_height } else { 0.0 };
        Ok(Viewport {
            view,
            scale,
            margin,
            frame_width,
            caption_top,
            caption_unit,
            label_unit,
            width: size_px,
            height: height.ceil() as u32,
        })
    }

    /// Picture width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Picture height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pixels per metre.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The pixel position (x right, y down) of the world point (x, y).
    pub fn to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        let px = self.margin + (x - self.view.x_min) * self.scale;
        let py = self.margin + (self.view.y_max - y) * self.scale;
        [
            px.clamp(-COORD_LIMIT_PX, COORD_LIMIT_PX),
            py.clamp(-COORD_LIMIT_PX, COORD_LIMIT_PX),
        ]
    }

    fn point(&self, p: [f64; 2]) -> [f32; 2] {
        let [x, y] = self.to_pixel(p[0], p[1]);
        [x as f32, y as f32]
    }

    fn rect(&self, r: &Rect) -> Geometry {
        let [x0, y0] = self.point([r.x_min, r.y_max]);
        let [x1, y1] = self.point([r.x_max, r.y_min]);
        Geometry::Rect {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
        }
    }
}

/// A shape placed in the world: its outline in world coordinates.
enum Body {
    Polygon(Vec<[f64; 2]>),
    Circle { centre: [f64; 2], radius: f64 },
}

fn rotate(v: [f64; 2], angle: f64) -> [f64; 2] {
    let (sin, cos) = angle.sin_cos();
    [v[0] * cos - v[1] * sin, v[0] * sin + v[1] * cos]
}

fn place(object: &ObjectSpec, pose: &Pose) -> Body {
    match object.shape.vertices(object.size) {
        None => Body::Circle {
            centre: pose.position(),
            radius: object.size,
        },
        Some(vertices) => Body::Polygon(
            vertices
                .into_iter()
                .map(|v| {
                    let [dx, dy] = rotate(v, pose.angle);
                    [pose.x + dx, pose.y + dy]
                })
                .collect(),
        ),
    }
}

/// Distance from the body origin to the shape's boundary along `direction` (a unit vector in the
/// body frame). The shapes are convex and contain their origin, so the ray leaves through
/// exactly one edge.
fn reach(shape: Shape, size: f64, direction: [f64; 2]) -> f64 {
    let Some(vertices) = shape.vertices(size) else {
        return size;
    };
    let [dx, dy] = direction;
    let mut best = f64::INFINITY;
    for (i, a) in vertices.iter().enumerate() {
        let b = vertices[(i + 1) % vertices.len()];
        let [ex, ey] = [b[0] - a[0], b[1] - a[1]];
        // Solve t·d = a + s·e for t ≥ 0, s ∈ [0, 1].
        let det = ex * dy - ey * dx;
        if det.abs() < 1e-12 {
            continue;
        }
        let t = (ex * a[1] - ey * a[0]) / det;
        let s = (dx * a[1] - dy * a[0]) / det;
        if t >= 0.0 && (-1e-9..=1.0 + 1e-9).contains(&s) {
            best = best.min(t);
        }
    }
    if best.is_finite() {
        best
    } else {
        shape.bounding_radius(size)
    }
}

/// `reach` for a direction given in the world frame.
fn reach_world(object: &ObjectSpec, angle: f64, direction: [f64; 2]) -> f64 {
    reach(object.shape, object.size, rotate(direction, -angle))
}

fn check_state(
    objects: &[ObjectSpec],
    state: &State,
    which: &'static str,
) -> Result<(), RenderError> {
    if state.len() != objects.len() {
        return Err(RenderError::CountMismatch {
            which,
            poses: state.len(),
            objects: objects.len(),
        });
    }
    match state
        .poses
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.angle.is_finite()))
    {
        Some(object) => Err(RenderError::NonFinitePose { which, object }),
        None => Ok(()),
    }
}

fn check_scene(scene: &Scene) -> Result<(), RenderError> {
    if let Some((object, spec)) = scene
        .objects
        .iter()
        .enumerate()
        .find(|(_, o)| !(o.size.is_finite() && o.size > 0.0))
    {
        return Err(RenderError::BadObjectSize {
            object,
            size: spec.size,
        });
    }
    check_state(scene.objects, scene.state, "state")?;
    if let Some(ghost) = scene.ghost {
        check_state(scene.objects, ghost, "ghost state")?;
    }
    let n = scene.objects.len();
    if let Some(edge) = scene
        .edges
        .iter()
        .find(|e| e.a >= n || e.b >= n || e.a == e.b)
    {
        return Err(RenderError::BadEdge {
            a: edge.a,
            b: edge.b,
            objects: n,
        });
    }
    Ok(())
}

/// Collects items in painting order.
struct Painter<'v> {
    view: &'v Viewport,
    items: Vec<Item>,
}

impl Painter<'_> {
    fn push(&mut self, role: Role, geometry: Geometry, fill: Option<Ink>, stroke: Option<Pen>) {
        self.items.push(Item {
            role,
            geometry,
            fill,
            stroke,
        });
    }

    fn body(&mut self, role: Role, body: &Body, fill: Option<Ink>, stroke: Option<Pen>) {
        let geometry = match body {
            Body::Polygon(points) => {
                Geometry::Polygon(points.iter().map(|&p| self.view.point(p)).collect())
            }
            Body::Circle { centre, radius } => {
                let [cx, cy] = self.view.point(*centre);
                Geometry::Circle {
                    cx,
                    cy,
                    r: (radius * self.view.scale) as f32,
                }
            }
        };
        self.push(role, geometry, fill, stroke);
    }

    fn line(&mut self, role: Role, from: [f64; 2], to: [f64; 2], pen: Pen) {
        let points = vec![self.view.point(from), self.view.point(to)];
        self.push(role, Geometry::Polyline(points), None, Some(pen));
    }

    /// Line widths scale with the picture but never drop below a legible minimum.
    fn px(&self, metres: f64, min_px: f64) -> f32 {
        (metres * self.view.scale).max(min_px) as f32
    }
}

/// Fits `text` into `max_width_px`: shrinks the font down to one pixel per font pixel, then cuts
/// the text and ends it with "..".
fn fit_text(text: &str, unit: u32, max_width_px: f64) -> (String, u32) {
    let chars: Vec<char> = text.chars().filter(|c| !c.is_control()).collect();
    let fits = |n: usize, u: u32| f64::from(font::line_width(n) * u) <= max_width_px;
    if let Some(u) = (1..=unit).rev().find(|&u| fits(chars.len(), u)) {
        return (chars.into_iter().collect(), u);
    }
    let keep = (0..chars.len())
        .rev()
        .find(|&n| fits(n + 2, 1))
        .unwrap_or(0);
    let mut cut: String = chars[..keep].iter().collect();
    cut.push_str("..");
    (cut, 1)
}

/// The display list of `scene` at `size_px` wide.
pub(crate) fn lay_out(scene: &Scene, size_px: u32) -> Result<DisplayList, RenderError> {
    check_scene(scene)?;
    let view = Viewport::new(scene.world, size_px, scene.caption.is_some())?;
    let mut painter = Painter {
        view: &view,
        items: Vec::new(),
    };
    room(&mut painter, scene.world, scene.grid);
    if let Some(ghost) = scene.ghost {
        ghosts(&mut painter, scene.objects, ghost, scene.state);
    }
    bodies(&mut painter, scene.objects, scene.state);
    edges(&mut painter, scene.state, &scene.edges);
    labels(&mut painter, scene.objects, scene.world, scene.state);
    if let Some(frame) = scene.frame {
        let inset = (view.frame_width / 2.0) as f32;
        painter.push(
            Role::Frame,
            Geometry::Rect {
                x: inset,
                y: inset,
                w: view.width as f32 - 2.0 * inset,
                h: view.height as f32 - 2.0 * inset,
            },
            None,
            Some(Pen {
                ink: Ink::solid(frame_rgb(frame)),
                width: view.frame_width as f32,
                dash: None,
                round: false,
            }),
        );
    }
    if let (Some(caption), Some(top)) = (&scene.caption, view.caption_top) {
        let available = f64::from(view.width) - 2.0 * view.margin;
        let (text, unit) = fit_text(caption, view.caption_unit, available);
        let width = f64::from(font::line_width(text.chars().count()) * unit);
        painter.push(
            Role::Caption,
            Geometry::Text {
                x: ((f64::from(view.width) - width) / 2.0).round() as f32,
                // A shrunk caption sits in the middle of the strip kept for the full size.
                y: (top
                    + f64::from(
                        2 * view.caption_unit + (CELL_ROWS * (view.caption_unit - unit)) / 2,
                    ))
                .round() as f32,
                unit: unit as f32,
                text,
            },
            Some(Ink::solid(TEXT)),
            None,
        );
    }
    Ok(DisplayList {
        width: view.width,
        height: view.height,
        background: BACKGROUND,
        items: painter.items,
    })
}

fn room(painter: &mut Painter, world: &WorldConfig, grid: bool) {
    let view = painter.view;
    painter.push(
        Role::Wall,
        view.rect(&view.view),
        Some(Ink::solid(WALL)),
        None,
    );
    painter.push(
        Role::Floor,
        view.rect(&world.walls),
        Some(Ink::solid(FLOOR)),
        None,
    );
    let walls = world.walls;
    if grid {
        let pen = Pen {
            ink: Ink::solid(GRID),
            width: painter.px(0.04, 1.0),
            dash: None,
            round: false,
        };
        let first = |lo: f64| (lo / GRID_STEP_M).floor() * GRID_STEP_M + GRID_STEP_M;
        let mut x = first(walls.x_min);
        while x < walls.x_max - 1e-9 {
            painter.line(Role::Grid, [x, walls.y_min], [x, walls.y_max], pen.clone());
            x += GRID_STEP_M;
        }
        let mut y = first(walls.y_min);
        while y < walls.y_max - 1e-9 {
            painter.line(Role::Grid, [walls.x_min, y], [walls.x_max, y], pen.clone());
            y += GRID_STEP_M;
        }
    }
    let dash = painter.px(0.25, 4.0);
    painter.push(
        Role::Bounds,
        view.rect(&world.bounds),
        None,
        Some(Pen {
            ink: Ink::solid(BOUNDS),
            width: painter.px(0.04, 1.0),
            dash: Some([dash, dash * 0.7]),
            round: false,
        }),
    );
}

fn ghosts(painter: &mut Painter, objects: &[ObjectSpec], ghost: &State, state: &State) {
    let dash = painter.px(0.18, 3.0);
    for (i, (object, pose)) in objects.iter().zip(&ghost.poses).enumerate() {
        let pen = Pen {
            ink: Ink::faint(outline_of(object.color.rgb()), 0.7),
            width: painter.px(0.05, 1.0),
            dash: Some([dash, dash * 0.8]),
            round: true,
        };
        let fill = Ink::faint(object.color.rgb(), 0.18);
        painter.body(Role::Ghost(i), &place(object, pose), Some(fill), Some(pen));
    }
    // An arrow from each ghost to where the object is now, between the two outlines so that
    // neither body hides it.
    for (i, ((object, from), to)) in objects
        .iter()
        .zip(&ghost.poses)
        .zip(&state.poses)
        .enumerate()
    {
        let distance = from.distance(to);
        if distance < 1e-6 {
            continue;
        }
        let dir = [(to.x - from.x) / distance, (to.y - from.y) / distance];
        let gap = 0.12;
        let start = reach_world(object, from.angle, dir) + gap;
        let end = distance - reach_world(object, to.angle, [-dir[0], -dir[1]]) - gap;
        let head = 0.35;
        if end - start < head * 1.5 {
            continue;
        }
        let at = |t: f64| [from.x + dir[0] * t, from.y + dir[1] * t];
        let ink = Ink::faint(MOVE_ARROW, 0.9);
        let pen = Pen {
            ink,
            width: painter.px(0.05, 1.2),
            dash: None,
            round: true,
        };
        painter.line(Role::Move(i), at(start), at(end - head * 0.5), pen);
        let tip = at(end);
        let base = at(end - head);
        let side = [-dir[1] * head * 0.45, dir[0] * head * 0.45];
        let head_points = [
            tip,
            [base[0] + side[0], base[1] + side[1]],
            [base[0] - side[0], base[1] - side[1]],
        ];
        let points = head_points.iter().map(|&p| painter.view.point(p)).collect();
        painter.push(Role::Move(i), Geometry::Polygon(points), Some(ink), None);
    }
}

fn bodies(painter: &mut Painter, objects: &[ObjectSpec], state: &State) {
    for (i, (object, pose)) in objects.iter().zip(&state.poses).enumerate() {
        let rgb = object.color.rgb();
        let outline = Pen {
            ink: Ink::solid(outline_of(rgb)),
            width: painter.px(0.07, 1.0),
            dash: None,
            round: true,
        };
        painter.body(
            Role::Object(i),
            &place(object, pose),
            Some(Ink::solid(rgb)),
            Some(outline),
        );
        // The heading mark runs along the body's +y ("up", the direction of the `up` action)
        // and stops short of the centre so the centre keeps the object's colour.
        let up = rotate([0.0, 1.0], pose.angle);
        let length = reach(object.shape, object.size, [0.0, 1.0]);
        let at = |t: f64| [pose.x + up[0] * t * length, pose.y + up[1] * t * length];
        let pen = Pen {
            ink: Ink::solid(outline_of(rgb)),
            width: painter.px(0.09, 1.5),
            dash: None,
            round: true,
        };
        painter.line(Role::Heading(i), at(0.35), at(0.8), pen);
    }
}

fn edges(painter: &mut Painter, state: &State, edges: &[EdgeMark]) {
    let width = painter.px(0.1, 2.0);
    for edge in edges {
        let from = state.poses[edge.a].position();
        let to = state.poses[edge.b].position();
        // A pale halo keeps the edge readable where it crosses an object of the same colour.
        let halo = Pen {
            ink: Ink::faint(HALO, 0.85),
            width: width + 2.0 * painter.px(0.04, 1.0),
            dash: None,
            round: true,
        };
        painter.line(Role::Edge, from, to, halo);
        let pen = Pen {
            ink: Ink::solid(edge_rgb(edge)),
            width,
            dash: None,
            round: true,
        };
        painter.line(Role::Edge, from, to, pen);
    }
}

/// The four places tried for an id badge, best first: the diagonals, upper right first.
const BADGE_DIRECTIONS: [[f64; 2]; 4] = [[1.0, 1.0], [-1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]];

fn labels(painter: &mut Painter, objects: &[ObjectSpec], world: &WorldConfig, state: &State) {
    let view = painter.view;
    let unit = f64::from(view.label_unit);
    let obstacles: Vec<([f64; 2], f64)> = objects
        .iter()
        .zip(&state.poses)
        .map(|(o, p)| {
            let [x, y] = view.to_pixel(p.x, p.y);
            ([x, y], o.shape.bounding_radius(o.size) * view.scale)
        })
        .collect();
    let [floor_x0, floor_y0] = view.to_pixel(world.walls.x_min, world.walls.y_max);
    let [floor_x1, floor_y1] = view.to_pixel(world.walls.x_max, world.walls.y_min);
    let mut placed: Vec<([f64; 2], f64)> = Vec::new();
    for (i, (object, pose)) in objects.iter().zip(&state.poses).enumerate() {
        let text = i.to_string();
        let text_w = f64::from(font::line_width(text.len())) * unit;
        let text_h = f64::from(CAP_ROWS) * unit;
        let radius = text_w.max(text_h) / 2.0 + 1.5 * unit;
        let candidate = |d: [f64; 2]| {
            let d = [d[0] / 2f64.sqrt(), d[1] / 2f64.sqrt()];
            let t = reach_world(object, pose.angle, d);
            let [x, y] = view.to_pixel(pose.x + d[0] * t, pose.y + d[1] * t);
            // Half out of the body, so the badge reads as a tag attached to it.
            [x + d[0] * radius * 0.35, y - d[1] * radius * 0.35]
        };
        let penalty = |c: [f64; 2]| {
            let outside = c[0] - radius < floor_x0
                || c[0] + radius > floor_x1
                || c[1] - radius < floor_y0
                || c[1] + radius > floor_y1;
            let hits = |others: &[([f64; 2], f64)], skip: Option<usize>| {
                others
                    .iter()
                    .enumerate()
                    .filter(|(j, (p, r))| {
                        Some(*j) != skip && (c[0] - p[0]).hypot(c[1] - p[1]) < r + radius
                    })
                    .count()
            };
            100 * usize::from(outside) + 10 * hits(&obstacles, Some(i)) + 20 * hits(&placed, None)
        };
        let centre = BADGE_DIRECTIONS
            .iter()
            .map(|&d| candidate(d))
            .min_by_key(|&c| penalty(c))
            .unwrap_or_else(|| candidate(BADGE_DIRECTIONS[0]));
        placed.push((centre, radius));
        painter.push(
            Role::Label(i),
            Geometry::Circle {
                cx: centre[0] as f32,
                cy: centre[1] as f32,
                r: radius as f32,
            },
            Some(Ink::solid(BADGE)),
            Some(Pen {
                ink: Ink::solid(outline_of(object.color.rgb())),
                width: unit.max(1.0) as f32,
                dash: None,
                round: true,
            }),
        );
        painter.push(
            Role::Label(i),
            Geometry::Text {
                x: (centre[0] - text_w / 2.0).round() as f32,
                y: (centre[1] - text_h / 2.0).round() as f32,
                unit: unit as f32,
                text,
            },
            Some(Ink::solid(TEXT)),
            None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_matches_the_shapes() {
        let r = 0.8;
        assert!((reach(Shape::Circle, r, [0.0, 1.0]) - 0.8).abs() < 1e-12);
        assert!((reach(Shape::Square, r, [1.0, 0.0]) - 0.8).abs() < 1e-12);
        assert!((reach(Shape::Triangle, r, [0.0, 1.0]) - 1.6).abs() < 1e-12);
        assert!((reach(Shape::Triangle, r, [0.0, -1.0]) - 0.8).abs() < 1e-12);
        assert!((reach(Shape::Rectangle, r, [0.0, 1.0]) - 0.4).abs() < 1e-12);
        let d = std::f64::consts::FRAC_1_SQRT_2;
        assert!((reach(Shape::Square, r, [d, d]) - 0.8 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn viewport_puts_y_up_and_the_room_inside_the_picture() {
        let view = Viewport::new(&WorldConfig::DEFAULT, 600, false).expect("viewport");
        assert_eq!((view.width(), view.height()), (600, 600));
        let [left, top] = view.to_pixel(6.0, 22.0);
        let [right, bottom] = view.to_pixel(26.0, 2.0);
        assert!(0.0 < left && left < right && right < 600.0);
        assert!(
            0.0 < top && top < bottom && bottom < 600.0,
            "y must point up"
        );
        let with_caption = Viewport::new(&WorldConfig::DEFAULT, 600, true).expect("viewport");
        assert!(with_caption.height() > 600);
        assert_eq!(with_caption.to_pixel(16.0, 12.0), view.to_pixel(16.0, 12.0));
    }

    #[test]
    fn viewport_rejects_bad_sizes_and_worlds() {
        let world = WorldConfig::DEFAULT;
        assert!(matches!(
            Viewport::new(&world, 10, false),
            Err(RenderError::BadSize(10))
        ));
        assert!(Viewport::new(&world, 100_000, false).is_err());
        let flat = WorldConfig {
            walls: Rect::new(0.0, 0.0, 10.0, 0.0),
            bounds: Rect::new(1.0, 1.0, 2.0, 2.0),
        };
        assert!(matches!(
            Viewport::new(&flat, 300, false),
            Err(RenderError::BadWorld)
        ));
    }

    #[test]
    fn id_badges_stay_on_the_floor_next_to_walls_and_in_corners() {
        use crate::shape::Color;
        let objects = [
            ObjectSpec::new(Shape::Circle, Color::Blue),
            ObjectSpec::new(Shape::Square, Color::Red),
            ObjectSpec::new(Shape::Triangle, Color::Green),
            ObjectSpec::new(Shape::Rectangle, Color::Orange),
        ];
        let state = State::new(vec![
            Pose::new(25.1, 21.1, 0.0),
            Pose::new(6.9, 2.9, 0.0),
            Pose::new(25.1, 2.9, 0.0),
            Pose::new(6.9, 21.5, 0.0),
        ]);
        let world = WorldConfig::DEFAULT;
        let scene = Scene::new(&objects, &world, &state);
        let list = lay_out(&scene, 400).expect("layout");
        let view = Viewport::new(&world, 400, false).expect("viewport");
        let [x0, y0] = view.to_pixel(6.0, 22.0);
        let [x1, y1] = view.to_pixel(26.0, 2.0);
        let badges: Vec<_> = list
            .items
            .iter()
            .filter_map(|item| match (item.role, &item.geometry) {
                (Role::Label(i), Geometry::Circle { cx, cy, r }) => Some((i, *cx, *cy, *r)),
                _ => None,
            })
            .collect();
        assert_eq!(badges.len(), objects.len());
        for (i, cx, cy, r) in badges {
            let (cx, cy, r) = (f64::from(cx), f64::from(cy), f64::from(r));
            assert!(
                cx - r >= x0 && cx + r <= x1 && cy - r >= y0 && cy + r <= y1,
                "badge {i} at ({cx}, {cy}) leaves the floor"
            );
            let [ox, oy] = view.to_pixel(state.poses[i].x, state.poses[i].y);
            assert!(
                (cx - ox).hypot(cy - oy) < 2.0 * view.scale(),
                "badge {i} far from its object"
            );
        }
    }

    #[test]
    fn long_captions_shrink_then_get_cut() {
        let (text, unit) = fit_text("short", 3, 1000.0);
        assert_eq!((text.as_str(), unit), ("short", 3));
        let (text, unit) = fit_text("abcdefghij", 3, 100.0);
        assert_eq!((text.as_str(), unit), ("abcdefghij", 1));
        let (text, unit) = fit_text(&"x".repeat(100), 2, 60.0);
        assert_eq!(unit, 1);
        assert!(text.ends_with("..") && f64::from(font::line_width(text.len())) <= 60.0);
    }
}
