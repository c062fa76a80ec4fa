//! The renderer's public contract: decodable PNG/SVG/GIF output, objects where their poses say,
//! and errors (not panics) for bad input.

use tiny_skia::Pixmap;
use watchmove::render::{
    render_gif, render_png, render_svg, Animation, EdgeMark, Frame, RenderError, Scene, Viewport,
};
use watchmove::{Color, ObjectSpec, Pose, Shape, State, WorldConfig};

const WORLD: WorldConfig = WorldConfig::DEFAULT;

/// Task 5's train layout: square/purple, circle/orange, rectangle/red (rotated).
fn task5() -> (Vec<ObjectSpec>, State) {
    let objects = vec![
        ObjectSpec::new(Shape::Square, Color::Purple),
        ObjectSpec::new(Shape::Circle, Color::Orange),
        ObjectSpec::new(Shape::Rectangle, Color::Red),
    ];
    let state = State::new(vec![
        Pose::new(14.0, 16.0, 0.0),
        Pose::new(8.0, 4.0, 0.0),
        Pose::new(18.0, 8.0, 0.4),
    ]);
    (objects, state)
}

fn rgb_at(picture: &Pixmap, [x, y]: [f64; 2]) -> [u8; 3] {
    let pixel = picture
        .pixel(x.floor() as u32, y.floor() as u32)
        .expect("pixel inside the picture")
        .demultiply();
    [pixel.red(), pixel.green(), pixel.blue()]
}

#[test]
fn png_decodes_with_the_viewport_size_and_objects_at_their_poses() {
    let objects: Vec<ObjectSpec> = Shape::ALL
        .iter()
        .zip(Color::ALL)
        .map(|(&shape, color)| ObjectSpec::new(shape, color))
        .collect();
    let state = State::new(vec![
        Pose::new(9.0, 19.0, 0.0),
        Pose::new(16.0, 12.0, 1.3),
        Pose::new(23.0, 5.0, -0.7),
        Pose::new(10.0, 6.0, 3.0),
        Pose::new(22.0, 18.0, 0.4),
    ]);
    let scene = Scene::new(&objects, &WORLD, &state).with_caption("five shapes");
    let png = render_png(&scene, 480).expect("render");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let picture = Pixmap::decode_png(&png).expect("decode");
    let view = Viewport::new(&WORLD, 480, true).expect("viewport");
    assert_eq!(
        (picture.width(), picture.height()),
        (view.width(), view.height())
    );
    assert_eq!(picture.width(), 480);
    for (object, pose) in objects.iter().zip(&state.poses) {
        let centre = view.to_pixel(pose.x, pose.y);
        assert_eq!(
            rgb_at(&picture, centre),
            object.color.rgb(),
            "{object:?} at {pose:?}"
        );
    }
    // y points up: the object at y = 19 is drawn above the one at y = 5.
    assert!(view.to_pixel(9.0, 19.0)[1] < view.to_pixel(23.0, 5.0)[1]);
    // The walls are dark just outside the floor and the floor is light just inside.
    let wall = rgb_at(&picture, view.to_pixel(16.0, 22.2));
    let floor = rgb_at(&picture, view.to_pixel(16.5, 21.5));
    assert!(wall.iter().all(|&c| c < 100), "wall {wall:?}");
    assert!(floor.iter().all(|&c| c > 200), "floor {floor:?}");
}

#[test]
fn rotation_is_counter_clockwise_with_y_up() {
    // A rectangle 1.6 × 0.8 turned by +π/2 stands upright: 0.7 m above the centre is inside it,
    // 0.7 m to the right is not.
    let objects = [ObjectSpec::new(Shape::Rectangle, Color::Blue)];
    let state = State::new(vec![Pose::new(16.0, 12.0, std::f64::consts::FRAC_PI_2)]);
    let scene = Scene::new(&objects, &WORLD, &state).with_grid(false);
    let picture = Pixmap::decode_png(&render_png(&scene, 400).expect("render")).expect("decode");
    let view = Viewport::new(&WORLD, 400, false).expect("viewport");
    let blue = Color::Blue.rgb();
    assert_eq!(rgb_at(&picture, view.to_pixel(16.0, 11.3)), blue);
    assert_ne!(rgb_at(&picture, view.to_pixel(16.7, 12.0)), blue);
    // A triangle at angle 0 has its apex up: 0.9 m above the centre (beside the heading mark)
    // is inside, 0.9 m below is not; turned by π it is the other way round.
    let objects = [ObjectSpec::new(Shape::Triangle, Color::Green)];
    let view = Viewport::new(&WORLD, 800, false).expect("viewport");
    let green = Color::Green.rgb();
    for (angle, inside_dy) in [(0.0, 0.9), (std::f64::consts::PI, -0.9)] {
        let state = State::new(vec![Pose::new(16.0, 12.0, angle)]);
        let scene = Scene::new(&objects, &WORLD, &state).with_grid(false);
        let picture =
            Pixmap::decode_png(&render_png(&scene, 800).expect("render")).expect("decode");
        assert_eq!(
            rgb_at(&picture, view.to_pixel(16.15, 12.0 + inside_dy)),
            green
        );
        assert_ne!(
            rgb_at(&picture, view.to_pixel(16.15, 12.0 - inside_dy)),
            green
        );
    }
    // A trapezoid at angle 0 has its wide side down.
    let objects = [ObjectSpec::new(Shape::Trapezoid, Color::Orange)];
    let state = State::new(vec![Pose::new(16.0, 12.0, 0.0)]);
    let scene = Scene::new(&objects, &WORLD, &state).with_grid(false);
    let picture = Pixmap::decode_png(&render_png(&scene, 800).expect("render")).expect("decode");
    let orange = Color::Orange.rgb();
    for dx in [-1.0, 1.0] {
        assert_eq!(rgb_at(&picture, view.to_pixel(16.0 + dx, 11.35)), orange);
        assert_ne!(rgb_at(&picture, view.to_pixel(16.0 + dx, 12.65)), orange);
    }
}

#[test]
fn frame_colours_the_picture_border() {
    let (objects, state) = task5();
    let border = |frame: Option<Frame>| {
        let mut scene = Scene::new(&objects, &WORLD, &state);
        scene.frame = frame;
        let picture =
            Pixmap::decode_png(&render_png(&scene, 300).expect("render")).expect("decode");
        rgb_at(&picture, [1.0, 1.0])
    };
    let accepted = border(Some(Frame::Accepted));
    let rejected = border(Some(Frame::Rejected));
    assert!(
        accepted[1] > accepted[0] && accepted[1] > accepted[2],
        "green {accepted:?}"
    );
    assert!(
        rejected[0] > rejected[1] && rejected[0] > rejected[2],
        "red {rejected:?}"
    );
    assert_eq!(border(None), [255, 255, 255]);
}

#[test]
fn svg_has_one_shape_per_object_and_the_edge_colours() {
    let (objects, state) = task5();
    let edges = vec![
        EdgeMark::new(0, 2, true, false),
        EdgeMark::new(1, 2, false, true),
        EdgeMark::new(0, 1, true, true),
        EdgeMark::new(2, 0, false, false),
    ];
    let scene = Scene::new(&objects, &WORLD, &state)
        .with_edges(edges.clone())
        .with_frame(Frame::Accepted)
        .with_caption("task5 query 3: accept <&>");
    let svg = render_svg(&scene, 600).expect("render");
    assert!(svg.starts_with("<?xml") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("width=\"600\""));
    assert_eq!(svg.matches("class=\"object\"").count(), objects.len());
    assert_eq!(
        svg.matches("<polygon class=\"object\"").count(),
        2,
        "square and rectangle"
    );
    assert_eq!(svg.matches("<circle class=\"object\"").count(), 1, "circle");
    for (i, _) in objects.iter().enumerate() {
        let label = format!("data-object=\"{i}\"");
        assert!(
            svg.contains(&format!("<text class=\"label\" {label}")),
            "id {i} label"
        );
    }
    let colours: Vec<String> = edges
        .iter()
        .map(|e| {
            let [r, g, b] = e.rgb();
            format!("#{r:02x}{g:02x}{b:02x}")
        })
        .collect();
    for colour in &colours {
        assert!(
            svg.contains(&format!("stroke=\"{colour}\"")),
            "edge colour {colour}"
        );
    }
    let distinct: std::collections::HashSet<&String> = colours.iter().collect();
    assert_eq!(distinct.len(), 4, "none, rotation, scale and both differ");
    assert!(svg.contains(">task5 query 3: accept &lt;&amp;&gt;</text>"));
    assert!(svg.contains("class=\"frame\""));
}

#[test]
fn edge_colours_follow_the_legend() {
    let dominant = |e: EdgeMark| {
        let [r, g, b] = e.rgb();
        (r, g, b)
    };
    let (r, g, b) = dominant(EdgeMark::new(0, 1, false, false));
    assert!(r < 60 && g < 60 && b < 60, "black");
    let (r, g, b) = dominant(EdgeMark::new(0, 1, true, false));
    assert!(r > 150 && g < 80 && b < 80, "red");
    let (r, g, b) = dominant(EdgeMark::new(0, 1, false, true));
    assert!(b > 150 && r < 80 && g < 150, "blue");
    let (r, g, b) = dominant(EdgeMark::new(0, 1, true, true));
    assert!(r > 100 && b > 100 && g < 80, "purple");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let (objects, state) = task5();
    let mut nan = state.clone();
    nan.poses[1].y = f64::NAN;
    let scene = Scene::new(&objects, &WORLD, &nan);
    let expected = RenderError::NonFinitePose {
        which: "state",
        object: 1,
    };
    assert_eq!(render_png(&scene, 300), Err(expected.clone()));
    assert_eq!(render_svg(&scene, 300), Err(expected));

    let mut infinite = state.clone();
    infinite.poses[0].angle = f64::INFINITY;
    let ghosted = Scene::new(&objects, &WORLD, &state).with_ghost(&infinite);
    assert!(matches!(
        render_png(&ghosted, 300),
        Err(RenderError::NonFinitePose {
            which: "ghost state",
            object: 0
        })
    ));

    let short = State::new(state.poses[..2].to_vec());
    let scene = Scene::new(&objects, &WORLD, &short);
    assert!(matches!(
        render_png(&scene, 300),
        Err(RenderError::CountMismatch { .. })
    ));

    for edge in [
        EdgeMark::new(0, 3, false, false),
        EdgeMark::new(1, 1, true, true),
    ] {
        let scene = Scene::new(&objects, &WORLD, &state).with_edges(vec![edge]);
        assert!(matches!(
            render_svg(&scene, 300),
            Err(RenderError::BadEdge { .. })
        ));
    }
    let scene = Scene::new(&objects, &WORLD, &state);
    assert_eq!(render_png(&scene, 0), Err(RenderError::BadSize(0)));
    assert_eq!(
        render_png(&scene, 1_000_000),
        Err(RenderError::BadSize(1_000_000))
    );

    let mut tiny = objects.clone();
    tiny[2].size = 0.0;
    let scene = Scene::new(&tiny, &WORLD, &state);
    assert!(matches!(
        render_png(&scene, 300),
        Err(RenderError::BadObjectSize { object: 2, .. })
    ));

    let animation = Animation::new(&objects, &WORLD, &[]);
    assert_eq!(render_gif(&animation, 300), Err(RenderError::NoFrames));
    let frames = [state.clone(), nan];
    let animation = Animation::new(&objects, &WORLD, &frames);
    assert!(matches!(
        render_gif(&animation, 300),
        Err(RenderError::InFrame { index: 1, .. })
    ));
}

#[test]
fn unusual_but_valid_scenes_render() {
    let (objects, state) = task5();
    // Far outside the room, touching the walls, no objects at all, a huge caption.
    let far = State::new(vec![
        Pose::new(1e12, -1e12, 1e9),
        Pose::new(6.8, 2.8, 0.0),
        Pose::new(25.2, 21.6, 0.0),
    ]);
    let long_caption = "x".repeat(500);
    let scene = Scene::new(&objects, &WORLD, &far).with_caption(long_caption.as_str());
    assert!(Pixmap::decode_png(&render_png(&scene, 200).expect("render")).is_ok());
    assert!(render_svg(&scene, 200).expect("render").contains(".."));
    let empty = State::default();
    let scene = Scene::new(&[], &WORLD, &empty).with_caption("");
    assert!(render_png(&scene, 64).is_ok());
    // A ghost identical to the state draws no arrows.
    let scene = Scene::new(&objects, &WORLD, &state).with_ghost(&state);
    let svg = render_svg(&scene, 300).expect("render");
    assert_eq!(svg.matches("class=\"ghost\"").count(), 3);
    assert_eq!(svg.matches("class=\"move\"").count(), 0);
}

#[test]
fn ghosts_get_an_arrow_to_the_current_pose() {
    let (objects, state) = task5();
    let mut goal = state.clone();
    goal.poses[2] = Pose::new(9.0, 4.0, 0.0);
    let scene = Scene::new(&objects, &WORLD, &goal).with_ghost(&state);
    let svg = render_svg(&scene, 300).expect("render");
    assert_eq!(svg.matches("class=\"ghost\"").count(), 3);
    // One shaft and one head, for the one object that moved.
    assert_eq!(svg.matches("class=\"move\" data-object=\"2\"").count(), 2);
    assert_eq!(svg.matches("class=\"move\"").count(), 2);
}

#[test]
fn gif_has_one_frame_per_state_and_loops() {
    let (objects, start) = task5();
    let states: Vec<State> = (0..6)
        .map(|k| {
            let mut s = start.clone();
            s.poses[2].x -= 0.3 * f64::from(k);
            s
        })
        .collect();
    let mut animation = Animation::new(&objects, &WORLD, &states);
    animation.delay_cs = 7;
    animation.hold_last_cs = 120;
    let bytes = render_gif(&animation, 240).expect("render");
    assert_eq!(&bytes[..6], b"GIF89a");
    let mut decoder = gif::DecodeOptions::new()
        .read_info(bytes.as_slice())
        .expect("gif header");
    let view = Viewport::new(&WORLD, 240, true).expect("viewport");
    assert_eq!(
        (u32::from(decoder.width()), u32::from(decoder.height())),
        (view.width(), view.height())
    );
    let palette_len = decoder.global_palette().map_or(0, <[u8]>::len) / 3;
    assert!(
        palette_len <= 256 && palette_len > 10,
        "palette {palette_len}"
    );
    let mut delays = Vec::new();
    let mut areas = Vec::new();
    while let Some(frame) = decoder.read_next_frame().expect("frame") {
        delays.push(frame.delay);
        areas.push(u32::from(frame.width) * u32::from(frame.height));
    }
    assert_eq!(delays.len(), states.len());
    assert_eq!(delays, vec![7, 7, 7, 7, 7, 120]);
    assert_eq!(decoder.repeat(), gif::Repeat::Infinite);
    // Later frames store only what changed: the moving rectangle, its arrow and the counter.
    let full = view.width() * view.height();
    assert_eq!(areas[0], full);
    assert!(areas[1..].iter().all(|&a| a < full / 2), "{areas:?}");
}
