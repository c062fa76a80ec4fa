//! The pictures the page shows, rendered by the binary: the demonstration (first and last
//! state as SVG, the animation as GIF), each query state, and at the end the learned goal in
//! every test layout and the inferred graph.

use anyhow::Result;
use gem_driver::edge_marks;
use gem_learn::graph::Graph;
use watchmove::render::{render_gif, render_svg, Animation, EdgeMark, Frame, Scene};
use watchmove::{Demonstration, Scenario, State};

/// Width of the query picture: it is the page's main content and is drawn large.
const QUERY_PX: u32 = 720;
/// Width of the smaller pictures (demonstration, results).
const SMALL_PX: u32 = 420;

/// The demonstration's pictures, rendered once at start-up.
pub struct DemoPictures {
    /// The initial state.
    pub first_svg: String,
    /// The final state, with the initial one as ghosts.
    pub last_svg: String,
    /// The whole demonstration, looping.
    pub gif: Vec<u8>,
}

impl DemoPictures {
    /// Renders `demo` of `scenario`.
    pub fn new(scenario: &Scenario, demo: &Demonstration) -> Result<Self> {
        let (objects, world) = (&scenario.objects, &scenario.world);
        let first = demo
            .states
            .first()
            .expect("a demonstration has at least one state");
        let first_svg = render_svg(
            &Scene::new(objects, world, first).with_caption("demonstration: start"),
            SMALL_PX,
        )?;
        let last_svg = render_svg(
            &Scene::new(objects, world, demo.last())
                .with_ghost(first)
                .with_caption("demonstration: end"),
            SMALL_PX,
        )?;
        let mut animation = Animation::new(objects, world, &demo.states);
        animation.caption = Some("demonstration".to_string());
        let gif = render_gif(&animation, SMALL_PX)?;
        Ok(DemoPictures {
            first_svg,
            last_svg,
            gif,
        })
    }
}

/// A query state, large, with no edges: the page must not hint at what the learner believes.
/// `verdict` frames an answered query (green accept, red reject); a waiting one is amber.
pub fn query_svg(scenario: &Scenario, state: &State, verdict: Option<Frame>) -> Result<String> {
    let scene = Scene::new(&scenario.objects, &scenario.world, state)
        .with_frame(verdict.unwrap_or(Frame::Pending));
    Ok(render_svg(&scene, QUERY_PX)?)
}

/// The learner's goal state in a test layout, with the layout as ghosts and the graph's edges.
pub fn goal_svg(
    scenario: &Scenario,
    layout: &State,
    goal_state: &State,
    graph: Option<&Graph>,
    caption: String,
) -> Result<String> {
    let mut scene = Scene::new(&scenario.objects, &scenario.world, goal_state)
        .with_ghost(layout)
        .with_caption(caption);
    if let Some(graph) = graph {
        scene = scene.with_edges(edge_marks(graph));
    }
    Ok(render_svg(&scene, SMALL_PX)?)
}

/// The inferred graph drawn on the demonstration's final state, edges coloured by mapping.
pub fn graph_svg(scenario: &Scenario, demo: &Demonstration, graph: &Graph) -> Result<String> {
    let scene = Scene::new(&scenario.objects, &scenario.world, demo.last())
        .with_edges(edge_marks(graph))
        .with_caption(format!("inferred graph {graph}"));
    Ok(render_svg(&scene, SMALL_PX)?)
}

/// The edge colours of the pictures, `[name, "#rrggbb"]`, for the page's legend.
pub fn legend() -> Vec<(&'static str, String)> {
    [
        ("no mapping", false, false),
        ("rotation", true, false),
        ("scale", false, true),
        ("rotation and scale", true, true),
    ]
    .into_iter()
    .map(|(name, rotation, scale)| {
        let [r, g, b] = EdgeMark::new(0, 1, rotation, scale).rgb();
        (name, format!("#{r:02x}{g:02x}{b:02x}"))
    })
    .collect()
}
