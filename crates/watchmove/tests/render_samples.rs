//! Writes sample pictures for eyeballing the renderer. Ignored by default; run with
//! `WATCHMOVE_RENDER_SAMPLES=/some/dir cargo test -p watchmove --test render_samples -- --ignored`.

use watchmove::render::{render_gif, render_png, render_svg, Animation, EdgeMark, Frame, Scene};
use watchmove::{Color, ObjectSpec, Pose, Shape, State, WorldConfig};

#[test]
#[ignore = "writes files for a person to look at"]
fn write_samples() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::var_os("WATCHMOVE_RENDER_SAMPLES")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("watchmove-render"));
    std::fs::create_dir_all(&dir)?;
    let world = WorldConfig::DEFAULT;

    let objects = [
        ObjectSpec::new(Shape::Square, Color::Purple),
        ObjectSpec::new(Shape::Circle, Color::Orange),
        ObjectSpec::new(Shape::Rectangle, Color::Red),
    ];
    let state = State::new(vec![
        Pose::new(14.0, 16.0, 0.0),
        Pose::new(8.0, 4.0, 0.0),
        Pose::new(18.0, 8.0, 0.4),
    ]);
    let edges = vec![
        EdgeMark::new(0, 2, true, false),
        EdgeMark::new(1, 2, false, true),
        EdgeMark::new(0, 1, true, true),
    ];
    let scene = Scene::new(&objects, &world, &state)
        .with_edges(edges)
        .with_frame(Frame::Accepted)
        .with_caption("task5 query 3: accept");
    std::fs::write(dir.join("task5_query.png"), render_png(&scene, 600)?)?;
    std::fs::write(dir.join("task5_query.svg"), render_svg(&scene, 600)?)?;
    let png = render_png(&scene, 600)?;
    std::fs::write(
        dir.join("zoom_square.png"),
        zoom(&png, [200, 130, 200, 130], 3)?,
    )?;
    std::fs::write(
        dir.join("zoom_rect.png"),
        zoom(&png, [300, 350, 160, 100], 3)?,
    )?;
    std::fs::write(
        dir.join("zoom_caption.png"),
        zoom(&png, [150, 570, 300, 56], 3)?,
    )?;

    let goal = State::new(vec![
        Pose::new(9.0, 16.0, 0.3),
        Pose::new(8.0, 4.0, 0.0),
        Pose::new(9.6, 4.1, -0.2),
    ]);
    let moved = Scene::new(&objects, &world, &goal)
        .with_ghost(&state)
        .with_frame(Frame::Rejected)
        .with_caption("initial layout -> goal (task 5)");
    std::fs::write(dir.join("task5_ghost.png"), render_png(&moved, 600)?)?;

    let shapes = [
        ObjectSpec::new(Shape::Trapezoid, Color::Blue),
        ObjectSpec::new(Shape::Triangle, Color::Green),
        ObjectSpec::new(Shape::Trapezoid, Color::Orange),
        ObjectSpec::new(Shape::Triangle, Color::Red),
        ObjectSpec::new(Shape::Circle, Color::Purple),
    ];
    let poses = State::new(vec![
        Pose::new(10.0, 16.0, 0.0),
        Pose::new(16.0, 16.0, 0.0),
        Pose::new(10.0, 8.0, std::f64::consts::FRAC_PI_2),
        Pose::new(16.0, 8.0, -std::f64::consts::FRAC_PI_4),
        Pose::new(25.1, 21.1, 1.0),
    ]);
    let orientation = Scene::new(&shapes, &world, &poses)
        .with_frame(Frame::Pending)
        .with_caption("angle 0: trapezoid, triangle; left pi/2, right -pi/4");
    std::fs::write(dir.join("orientation.png"), render_png(&orientation, 600)?)?;
    let font_test = Scene::new(&shapes, &world, &poses).with_caption(
        "ABCDEFGHIJKLMNOPQRSTUVWXYZ abcdefghijklmnopqrstuvwxyz 0123456789 .,:;-+()[]=/_?!%<>'*#",
    );
    let png = render_png(&font_test, 1200)?;
    std::fs::write(dir.join("font.png"), &png)?;
    std::fs::write(
        dir.join("zoom_font_1.png"),
        zoom(&png, [70, 1176, 380, 30], 3)?,
    )?;
    std::fs::write(
        dir.join("zoom_font_2.png"),
        zoom(&png, [440, 1176, 380, 30], 3)?,
    )?;
    std::fs::write(
        dir.join("zoom_font_3.png"),
        zoom(&png, [800, 1176, 340, 30], 3)?,
    )?;

    let steps: Vec<State> = (0..=12)
        .map(|k| {
            let t = f64::from(k) / 12.0;
            State::new(vec![
                Pose::new(14.0 - 5.0 * t, 16.0, 0.0),
                Pose::new(8.0, 4.0, 0.0),
                Pose::new(18.0 - 8.4 * t, 8.0 - 3.9 * t, 0.4 * (1.0 - t)),
            ])
        })
        .collect();
    let png = render_png(&orientation, 600)?;
    std::fs::write(
        dir.join("zoom_orientation.png"),
        zoom(&png, [150, 120, 320, 360], 2)?,
    )?;
    std::fs::write(
        dir.join("zoom_corner.png"),
        zoom(&png, [480, 0, 120, 100], 4)?,
    )?;
    let gif = render_gif(&Animation::new(&objects, &world, &steps), 400)?;
    std::fs::write(dir.join("task5_demo_last_frame.png"), last_gif_frame(&gif)?)?;
    std::fs::write(dir.join("task5_demo.gif"), gif)?;
    let demo: Vec<State> = (0..35).map(|k| steps[k % steps.len()].clone()).collect();
    let started = std::time::Instant::now();
    let png = render_png(&scene, 600)?;
    let png_time = started.elapsed();
    let started = std::time::Instant::now();
    let svg = render_svg(&scene, 600)?;
    let svg_time = started.elapsed();
    let started = std::time::Instant::now();
    let gif = render_gif(&Animation::new(&objects, &world, &demo), 400)?;
    let gif_time = started.elapsed();
    println!(
        "png 600 px: {png_time:?} ({} B); svg: {svg_time:?} ({} B); gif 35 frames 400 px: {gif_time:?} ({} B)",
        png.len(),
        svg.len(),
        gif.len()
    );
    println!("samples written to {}", dir.display());
    Ok(())
}

/// A crop `[x, y, w, h]` of a PNG, enlarged `factor` times with nearest-neighbour sampling so
/// single pixels can be inspected.
fn zoom(
    png: &[u8],
    [x, y, w, h]: [u32; 4],
    factor: u32,
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let picture = tiny_skia::Pixmap::decode_png(png)?;
    let crop = picture
        .clone_rect(tiny_skia::IntRect::from_xywh(x as i32, y as i32, w, h).ok_or("bad crop")?)
        .ok_or("crop outside the picture")?;
    let mut big = tiny_skia::Pixmap::new(w * factor, h * factor).ok_or("bad zoom size")?;
    let paint = tiny_skia::PixmapPaint {
        quality: tiny_skia::FilterQuality::Nearest,
        ..tiny_skia::PixmapPaint::default()
    };
    let scale = factor as f32;
    big.draw_pixmap(
        0,
        0,
        crop.as_ref(),
        &paint,
        tiny_skia::Transform::from_scale(scale, scale),
        None,
    );
    Ok(big.encode_png()?)
}

/// The last frame of a GIF, composited over the earlier ones, as PNG (to check the palette).
fn last_gif_frame(bytes: &[u8]) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(bytes)?;
    let (width, height) = (usize::from(decoder.width()), usize::from(decoder.height()));
    let mut canvas = vec![255u8; width * height * 4];
    while let Some(frame) = decoder.read_next_frame()? {
        let (left, top) = (usize::from(frame.left), usize::from(frame.top));
        for (i, pixel) in frame.buffer.chunks_exact(4).enumerate() {
            if pixel[3] == 0 {
                continue;
            }
            let (x, y) = (
                left + i % usize::from(frame.width),
                top + i / usize::from(frame.width),
            );
            canvas[(y * width + x) * 4..][..4].copy_from_slice(pixel);
        }
    }
    let size = tiny_skia::IntSize::from_wh(width as u32, height as u32).ok_or("empty gif")?;
    let pixmap = tiny_skia::Pixmap::from_vec(canvas, size).ok_or("bad gif canvas")?;
    Ok(pixmap.encode_png()?)
}
