//! The physics of Watch&Move: the original PyBox2D environment's step protocol, with rapier2d
//! solving the contacts.
//!
//! One step = [`SUBSTEPS`] sub-steps of [`DT`]. Before every sub-step the acting object's action
//! is applied again: a move is a linear impulse of [`MOVE_IMPULSE`] at the body origin (not the
//! centre of mass, which matters for the trapezoid) along a body-frame direction; a turn is a
//! torque of ±[`TURN_TORQUE`] for the sub-step. Every object is held to the ground by a drag of at
//! most [`DRAG_FORCE`] at its body origin and no torque (Box2D's friction joint). After the last
//! sub-step every velocity is zero again, so a step depends on the poses and the action only.
//!
//! How the pieces fit:
//! - The stepper keeps each object's pose and velocities itself, in f32 like the original. It
//!   applies the action and the drag, and moves an object no contact acts on exactly as Box2D
//!   does (rapier's own integration is linearised in the rotation).
//! - rapier solves the contacts. The drag (a friction joint in Box2D, solved together with the
//!   contacts) cannot be a rapier joint: rapier's joint motors clamp each axis separately while
//!   Box2D clamps the impulse vector, which is what the diagonal moves measure. So the drag of a
//!   body in contact is found by a short fixed-point iteration around rapier's solve (see
//!   `World::contact_substep`).
//! - A sub-step in which no contact can act (every body's reach during it stays clear of the
//!   walls and of the other bodies) does not call rapier at all: it runs the very code the
//!   contact path uses for bodies no contact acted on. Steps in open space, most of a
//!   look-ahead, therefore cost about a microsecond.
//! - The first sub-step of a step that needs rapier starts from a pristine copy of the rapier
//!   scene, built once and never stepped, so no contact cache, warm-start impulse, island or
//!   broad-phase history leaks from one step into the next. A step is therefore a pure function
//!   of (state, action), and [`World::step`] and [`Dynamics::next_state`] agree bit for bit.
//!
//! Contacts mimic Box2D's rest distances (the private constant `POLYGON_SKIN`); measured
//! parity with the original traces is in `tests/parity.rs`.

use crate::action::{Action, Move};
use crate::feasibility::collision_shape;
use crate::shape::{ObjectSpec, Shape, DENSITY};
use crate::state::{Pose, State};
use crate::world::WorldConfig;
use parry2d::query::distance;
use rapier2d::math::{Pose as RapierPose, Rotation, Vector};
use rapier2d::prelude::{
    BroadPhaseBvh, CCDSolver, ColliderBuilder, ColliderHandle, ColliderSet, ImpulseJointSet,
    IntegrationParameters, IslandManager, MassProperties, MultibodyJointSet, NarrowPhase,
    PhysicsPipeline, RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SharedShape, SoftBodySet,
    SpringCoefficients,
};
use std::fmt;

/// Sub-steps per environment step.
pub const SUBSTEPS: usize = 5;

/// Length of one sub-step in seconds.
pub const DT: f64 = 1.0 / 60.0;

/// Linear impulse (N·s) of a move, applied at the body origin before every sub-step.
pub const MOVE_IMPULSE: f64 = 7.5;

/// Torque (N·m) of a turn, applied for every sub-step (angular impulse `TURN_TORQUE · DT`).
pub const TURN_TORQUE: f64 = 300.0;

/// Maximum force (N) of the drag that holds every object to the ground.
pub const DRAG_FORCE: f64 = 100.0;

/// Per-axis share of the impulse for a diagonal move in the original code (0.707, not 1/√2).
const DIAGONAL_COMPONENT: f64 = 0.707;

/// Half thickness of the wall boxes, which lie outside the room's inner faces.
const WALL_HALF_THICKNESS: f32 = 1.0;

/// Contact skin of polygons and walls. Box2D gives every polygon a skin of 0.01 and its position
/// solver settles contacts 0.005 deep into the skins, so at rest a polygon keeps 0.015 from
/// another polygon or a wall and 0.005 from a circle, and a circle keeps 0.005 from a wall and
/// overlaps another circle by 0.005. rapier settles contacts at the skins, so polygons and walls
/// get 0.0075 each and circles are 0.0025 smaller (mass properties are those of the exact shapes).
const POLYGON_SKIN: f32 = 0.0075;

/// How much smaller a circle's collider is than the circle (see [`POLYGON_SKIN`]).
const CIRCLE_INSET: f32 = 0.0025;

/// Smallest distance (m) within which rapier creates speculative contacts. It must exceed the
/// farthest a body travels in one sub-step, or a fast body sinks into a wall before its contact
/// exists (Box2D's continuous collision prevents that), so the world raises it for light objects:
/// see [`prediction_distance`].
const PREDICTION_DISTANCE: f32 = 0.25;

/// Stiffness of rapier's contacts. Box2D's contacts are rigid; rapier's default (30 Hz, 60 Hz
/// against walls) lets a pushing body sink a few tenths of a millimetre (walls) to millimetres
/// (other bodies) deeper than Box2D's rest distance.
const CONTACT_FREQUENCY: f32 = 300.0;

/// rapier's solver sub-steps per sub-step. Fewer lose accuracy when a turning body strikes a wall.
const SOLVER_ITERATIONS: usize = 8;

/// At most this many rapier solves per sub-step while the drag of bodies in contact is re-aimed
/// (see `World::contact_substep`).
const DRAG_ATTEMPTS: usize = 3;

/// A re-aimed drag impulse closer than this fraction of the budget to the previous guess ends
/// the iteration.
const DRAG_TOLERANCE: f32 = 0.02;

/// Gap (m) beyond an object's reach that makes a step contact-free: more than the skins of two
/// polygons (0.015), with room for rounding.
const CLEARANCE: f32 = 0.03;

/// The rapier collections that together make up one simulated scene. Cloning it is how a step
/// that may touch starts from a clean slate.
#[derive(Clone)]
struct Scene {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd_solver: CCDSolver,
}

/// What the stepper knows about one object, fixed for the scenario.
#[derive(Clone)]
struct BodyModel {
    handle: RigidBodyHandle,
    collider: ColliderHandle,
    inv_mass: f32,
    /// Inverse of the inertia about the centre of mass.
    inv_inertia: f32,
    /// Centre of mass in the body frame (non-zero for the trapezoid).
    local_com: Vector,
    /// The exact shape in the body frame, for the contact-free test.
    shape: SharedShape,
    /// Radius of the smallest disc about the body origin that contains the shape.
    radius: f32,
    /// Distance from the origin to the centre of mass.
    lever: f32,
    /// How far the outline reaches from the origin when the body turns: zero for a circle about
    /// its centre, whose outline a turn does not move.
    turning_outline: f32,
}

impl BodyModel {
    fn com(&self, pose: &RapierPose) -> Vector {
        pose.transform_point(self.local_com)
    }

    /// An upper bound on how far any point of the body's outline travels during one sub-step
    /// that starts at these velocities.
    fn reach(&self, body: &Body) -> f32 {
        if body.is_at_rest() {
            return 0.0;
        }
        let speed = body.velocity.length();
        let spin = body.spin.abs();
        // The drag only slows a body whose centre of mass is its origin; otherwise its
        // coupling into the rotation may also speed parts of it up.
        let (drag_speed, drag_spin) = if self.lever > 0.0 {
            let max = max_drag();
            (
                max * (self.inv_mass + self.lever * self.lever * self.inv_inertia),
                max * self.lever * self.inv_inertia,
            )
        } else {
            (0.0, 0.0)
        };
        let spin = spin + drag_spin;
        DT as f32 * (speed + drag_speed + spin * (self.lever + self.turning_outline))
    }
}

/// One object's motion during a step.
#[derive(Debug, Clone, Copy)]
struct Body {
    pose: RapierPose,
    /// Velocity of the centre of mass.
    velocity: Vector,
    spin: f32,
    /// Unwrapped angle (the pose's rotation only knows it modulo 2π).
    angle: f64,
}

impl Body {
    const REST: Body = Body {
        pose: RapierPose::IDENTITY,
        velocity: Vector::ZERO,
        spin: 0.0,
        angle: 0.0,
    };

    fn is_at_rest(&self) -> bool {
        self.velocity == Vector::ZERO && self.spin == 0.0
    }

    /// Moves the body for one sub-step at its current velocities, as Box2D integrates: the
    /// centre of mass along the velocity, the rotation by `spin · dt` about it.
    fn integrate(&mut self, model: &BodyModel) {
        if self.is_at_rest() {
            return;
        }
        let dt = DT as f32;
        let com = model.com(&self.pose) + self.velocity * dt;
        let rotation = Rotation::new(self.spin * dt) * self.pose.rotation;
        self.pose = RapierPose::from_parts(com - rotation * model.local_com, rotation);
        self.angle += f64::from(self.spin) * DT;
    }
}

/// Box2D's friction joint between one body and the ground, anchored at the body origin, with
/// no torque, as set up for one sub-step: `r` is the anchor relative to the centre of mass at
/// the start of the sub-step (Box2D keeps the joint's geometry fixed during its velocity solve).
#[derive(Debug, Clone, Copy)]
struct DragJoint {
    r: Vector,
    inv_mass: f32,
    inv_inertia: f32,
    /// The joint's effective mass matrix K (symmetric): `[k11, k12, k22]`.
    k: [f32; 3],
}

impl DragJoint {
    const NONE: DragJoint = DragJoint {
        r: Vector::ZERO,
        inv_mass: 0.0,
        inv_inertia: 0.0,
        k: [0.0; 3],
    };

    fn new(model: &BodyModel, body: &Body) -> Self {
        let r = body.pose.translation - model.com(&body.pose);
        let (im, ii) = (model.inv_mass, model.inv_inertia);
        DragJoint {
            r,
            inv_mass: im,
            inv_inertia: ii,
            k: [im + ii * r.y * r.y, -ii * r.x * r.y, im + ii * r.x * r.x],
        }
    }

    /// The impulse at the anchor that would bring it to rest, for these body velocities.
    fn stopping_impulse(&self, v: Vector, w: f32) -> Vector {
        if v == Vector::ZERO && w == 0.0 {
            return Vector::ZERO;
        }
        let c = v + Vector::new(-w * self.r.y, w * self.r.x);
        let [k11, k12, k22] = self.k;
        let det = k11 * k22 - k12 * k12;
        -Vector::new((k22 * c.x - k12 * c.y) / det, (k11 * c.y - k12 * c.x) / det)
    }

    /// The body velocities after `impulse` at the anchor.
    fn apply(&self, v: Vector, w: f32, impulse: Vector) -> (Vector, f32) {
        if impulse == Vector::ZERO {
            return (v, w);
        }
        (
            v + impulse * self.inv_mass,
            w + self.inv_inertia * self.r.perp_dot(impulse),
        )
    }
}

/// What one object's contact sub-step remembers across rapier's solves.
#[derive(Debug, Clone, Copy)]
struct Attempt {
    joint: DragJoint,
    /// The drag impulse of the current guess.
    drag: Vector,
    /// Velocities handed to the solver (after the drag).
    velocity: Vector,
    spin: f32,
    /// Whether a contact acted on the body in the last solve.
    constrained: bool,
}

impl Attempt {
    const NONE: Attempt = Attempt {
        joint: DragJoint::NONE,
        drag: Vector::ZERO,
        velocity: Vector::ZERO,
        spin: 0.0,
        constrained: false,
    };
}

/// `v` shortened to at most `max`.
fn clamp_length(v: Vector, max: f32) -> Vector {
    let length = v.length();
    if length > max {
        v * (max / length)
    } else {
        v
    }
}

/// The drag budget of one sub-step (N·s).
fn max_drag() -> f32 {
    (DRAG_FORCE * DT) as f32
}

fn to_rapier_pose(pose: &Pose) -> RapierPose {
    // sin/cos in f64 keep large unwrapped angles accurate before narrowing.
    let (sin, cos) = pose.angle.sin_cos();
    RapierPose::from_parts(
        Vector::new(pose.x as f32, pose.y as f32),
        Rotation::from_cos_sin_unchecked(cos as f32, sin as f32).normalize(),
    )
}

/// The speculative-contact distance for these objects: [`PREDICTION_DISTANCE`], or a quarter more
/// than the lightest object's travel in the last sub-step of a move, whichever is larger.
fn prediction_distance(objects: &[ObjectSpec]) -> f32 {
    let fastest = objects
        .iter()
        .map(|object| {
            let mass = collision_shape(object).mass_properties(DENSITY as f32);
            // Drag ignored: an upper bound.
            (SUBSTEPS as f64 * MOVE_IMPULSE * DT) as f32 * mass.inv_mass
        })
        .fold(0.0, f32::max);
    PREDICTION_DISTANCE.max(1.25 * fastest)
}

/// The rapier collider of an object (see [`POLYGON_SKIN`]), with the mass properties of the
/// exact shape.
fn object_collider(object: &ObjectSpec, mass_properties: MassProperties) -> ColliderBuilder {
    let builder = match object.shape {
        Shape::Circle => ColliderBuilder::new(SharedShape::ball(object.size as f32 - CIRCLE_INSET)),
        _ => ColliderBuilder::new(collision_shape(object)).contact_skin(POLYGON_SKIN),
    };
    builder
        .mass_properties(mass_properties)
        .friction(0.0)
        .restitution(0.0)
}

/// The live world of one scenario: its objects, the walls, and the current state.
///
/// Build one per scenario and keep it: building creates the rapier scene. [`World::step`] is a
/// pure function of [`World::state`] and the action.
pub struct World {
    objects: Vec<ObjectSpec>,
    config: WorldConfig,
    models: Vec<BodyModel>,
    /// The rapier scene as built, never stepped; every step that may touch starts from a copy.
    pristine: Scene,
    /// The scene being stepped.
    scene: Scene,
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    state: State,
    /// Scratch: each object's motion during the current step.
    bodies: Vec<Body>,
    /// Scratch: each object's pose at the start of the current step.
    start_poses: Vec<RapierPose>,
    /// Scratch: each object's state across the solves of a contact sub-step.
    attempts: Vec<Attempt>,
    /// Send every sub-step through rapier, even where no contact can act (to check that the
    /// free path agrees with it).
    always_solve: bool,
}

impl fmt::Debug for World {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("World")
            .field("objects", &self.objects)
            .field("config", &self.config)
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

impl World {
    /// Builds the world for these objects in this room. Until [`World::set_state`] is called the
    /// objects rest on a row across the middle of the sampling bounds.
    pub fn new(objects: &[ObjectSpec], config: WorldConfig) -> World {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();

        let walls = bodies.insert(RigidBodyBuilder::fixed());
        let w = config.walls;
        let (x0, y0, x1, y1) = (
            w.x_min as f32,
            w.y_min as f32,
            w.x_max as f32,
            w.y_max as f32,
        );
        let t = WALL_HALF_THICKNESS;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (hx, hy) = ((x1 - x0) / 2.0 + 2.0 * t, (y1 - y0) / 2.0 + 2.0 * t);
        let wall_boxes = [
            (Vector::new(x0 - t, cy), t, hy),
            (Vector::new(x1 + t, cy), t, hy),
            (Vector::new(cx, y0 - t), hx, t),
            (Vector::new(cx, y1 + t), hx, t),
        ];
        for (centre, half_x, half_y) in wall_boxes {
            colliders.insert_with_parent(
                ColliderBuilder::cuboid(half_x, half_y)
                    .translation(centre)
                    .contact_skin(POLYGON_SKIN)
                    .friction(0.0)
                    .restitution(0.0),
                walls,
                &mut bodies,
            );
        }

        let mut models = Vec::with_capacity(objects.len());
        for object in objects {
            let shape = collision_shape(object);
            let mass_properties = shape.mass_properties(DENSITY as f32);
            let handle = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .allow_fast_rotation(true),
            );
            let collider = colliders.insert_with_parent(
                object_collider(object, mass_properties),
                handle,
                &mut bodies,
            );
            let radius = object.shape.bounding_radius(object.size) as f32;
            let lever = mass_properties.local_com.length();
            let turning_outline = if object.shape == Shape::Circle && lever == 0.0 {
                0.0
            } else {
                radius
            };
            models.push(BodyModel {
                handle,
                collider,
                inv_mass: mass_properties.inv_mass,
                inv_inertia: mass_properties.inv_principal_inertia,
                local_com: mass_properties.local_com,
                shape,
                radius,
                lever,
                turning_outline,
            });
        }

        let pristine = Scene {
            bodies,
            colliders,
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd_solver: CCDSolver::new(),
        };

        let defaults = IntegrationParameters::default();
        let params = IntegrationParameters {
            dt: DT as f32,
            num_solver_iterations: SOLVER_ITERATIONS,
            // Recycling keeps stale contact points while a pair moves little; exact contacts
            // are cheap for a handful of bodies.
            contact_recycling: false,
            normalized_prediction_distance: prediction_distance(objects),
            contact_softness: SpringCoefficients::new(
                CONTACT_FREQUENCY,
                defaults.contact_softness.damping_ratio,
            ),
            static_contact_softness: SpringCoefficients::new(
                CONTACT_FREQUENCY,
                defaults.static_contact_softness.damping_ratio,
            ),
            ..defaults
        };

        let b = config.bounds;
        let n = objects.len().max(1) as f64;
        let row = State::new(
            (0..objects.len())
                .map(|i| {
                    Pose::new(
                        b.x_min + (i as f64 + 0.5) * b.width() / n,
                        (b.y_min + b.y_max) / 2.0,
                        0.0,
                    )
                })
                .collect(),
        );

        World {
            objects: objects.to_vec(),
            config,
            models,
            scene: pristine.clone(),
            pristine,
            pipeline: PhysicsPipeline::new(),
            params,
            state: row,
            bodies: vec![Body::REST; objects.len()],
            start_poses: vec![RapierPose::IDENTITY; objects.len()],
            attempts: vec![Attempt::NONE; objects.len()],
            always_solve: false,
        }
    }

    /// The objects of the scenario, in index order.
    pub fn objects(&self) -> &[ObjectSpec] {
        &self.objects
    }

    /// The room.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Teleports every object to its pose in `state`, at rest. The world is not stepped.
    ///
    /// # Panics
    /// If `state` does not have one pose per object.
    pub fn set_state(&mut self, state: &State) {
        assert_eq!(
            state.len(),
            self.objects.len(),
            "a state of {} poses for {} objects",
            state.len(),
            self.objects.len()
        );
        self.state.clone_from(state);
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state.clone()
    }

    /// Borrows the current state.
    pub fn state_ref(&self) -> &State {
        &self.state
    }

    /// Plays one step of `action` and returns the new state.
    ///
    /// The state need not be feasible: overlapping objects are pushed apart as the contact
    /// solver sees fit. An object with a non-finite pose still has one afterwards.
    ///
    /// # Panics
    /// If the acting object does not exist.
    pub fn step(&mut self, action: Action) -> State {
        self.simulate(action, None);
        self.state.clone()
    }

    /// Plays one step of `action`, appending the state after each of its [`SUBSTEPS`] sub-steps
    /// to `substeps` (the last one is the returned new state).
    ///
    /// # Panics
    /// If the acting object does not exist.
    pub fn step_with_substeps(&mut self, action: Action, substeps: &mut Vec<State>) -> State {
        self.simulate(action, Some(substeps));
        self.state.clone()
    }

    /// Whether no contact can act during the coming sub-step: every body's reach (see
    /// [`BodyModel::reach`]) keeps [`CLEARANCE`] from the walls and from every other body's
    /// reach. rapier would then leave every body alone, and the sub-step does not need it.
    fn substep_is_contact_free(&self) -> bool {
        let walls = self.config.walls;
        let (x0, y0, x1, y1) = (
            walls.x_min as f32,
            walls.y_min as f32,
            walls.x_max as f32,
            walls.y_max as f32,
        );
        let reach = |i: usize| self.models[i].reach(&self.bodies[i]);
        for (i, (model, body)) in self.models.iter().zip(&self.bodies).enumerate() {
            let aabb = model.shape.compute_aabb(&body.pose);
            let gap = (aabb.mins.x - x0)
                .min(x1 - aabb.maxs.x)
                .min(aabb.mins.y - y0)
                .min(y1 - aabb.maxs.y);
            // A NaN gap (a non-finite pose) counts as touching.
            if gap.is_nan() || gap <= reach(i) + CLEARANCE {
                return false;
            }
        }
        for i in 0..self.models.len() {
            for j in i + 1..self.models.len() {
                let needed = reach(i) + reach(j) + CLEARANCE;
                let (a, b) = (&self.models[i], &self.models[j]);
                let (pa, pb) = (&self.bodies[i].pose, &self.bodies[j].pose);
                let centres = (pa.translation - pb.translation).length();
                if centres - a.radius - b.radius > needed {
                    continue;
                }
                let apart = distance(pa, &*a.shape, pb, &*b.shape)
                    .map(|d| d.distance > needed)
                    .unwrap_or(false);
                if !apart {
                    return false;
                }
            }
        }
        true
    }

    /// Runs one step from `self.state` and stores the result in `self.state`.
    fn simulate(&mut self, action: Action, mut record: Option<&mut Vec<State>>) {
        assert!(
            action.object < self.objects.len(),
            "object {} acts in a scenario of {} objects",
            action.object,
            self.objects.len()
        );
        for ((body, start), pose) in self
            .bodies
            .iter_mut()
            .zip(&mut self.start_poses)
            .zip(&self.state.poses)
        {
            *start = to_rapier_pose(pose);
            *body = Body {
                pose: *start,
                angle: pose.angle,
                ..Body::REST
            };
        }

        for attempt in &mut self.attempts {
            *attempt = Attempt::NONE;
        }
        // The rapier scene is only prepared once a sub-step needs it.
        let mut scene_ready = false;
        for _ in 0..SUBSTEPS {
            self.drive(action);
            if !self.always_solve && self.substep_is_contact_free() {
                self.free_substep();
            } else {
                if !scene_ready {
                    self.reset_scene();
                    scene_ready = true;
                }
                self.contact_substep();
            }
            if let Some(out) = record.as_deref_mut() {
                out.push(self.read_state());
            }
        }
        self.state = self.read_state();
    }

    /// Puts the rapier scene back as it was built, so that nothing of earlier steps remains.
    fn reset_scene(&mut self) {
        self.scene.clone_from(&self.pristine);
        // The pipeline only holds workspace buffers, but it also remembers whether it primed
        // the joint selection of the scene it stepped last; a new one makes no assumption.
        self.pipeline = PhysicsPipeline::new();
    }

    /// Applies the acting object's action for one sub-step (an impulse at the body origin, or a
    /// torque for the sub-step).
    fn drive(&mut self, action: Action) {
        let model = &self.models[action.object];
        let body = &mut self.bodies[action.object];
        match action.kind {
            Move::Stop => {}
            Move::TurnLeft | Move::TurnRight => {
                let angular = (action.kind.turn_sign() * TURN_TORQUE * DT) as f32;
                body.spin += angular * model.inv_inertia;
            }
            kind => {
                let [dx, dy] = kind.body_direction();
                let [dx, dy] = if dx != 0.0 && dy != 0.0 {
                    [
                        dx.signum() * DIAGONAL_COMPONENT,
                        dy.signum() * DIAGONAL_COMPONENT,
                    ]
                } else {
                    [dx, dy]
                };
                let local = Vector::new((dx * MOVE_IMPULSE) as f32, (dy * MOVE_IMPULSE) as f32);
                let impulse = body.pose.rotation * local;
                let lever = body.pose.translation - model.com(&body.pose);
                body.velocity += impulse * model.inv_mass;
                body.spin += model.inv_inertia * lever.perp_dot(impulse);
            }
        }
    }

    /// A sub-step in which nothing touches: each body's drag stops its anchor as far as the
    /// budget allows, then the body moves freely.
    fn free_substep(&mut self) {
        let max = max_drag();
        for attempt in &mut self.attempts {
            attempt.constrained = false;
        }
        for (model, body) in self.models.iter().zip(&mut self.bodies) {
            if body.is_at_rest() {
                continue;
            }
            let joint = DragJoint::new(model, body);
            let drag = clamp_length(joint.stopping_impulse(body.velocity, body.spin), max);
            (body.velocity, body.spin) = joint.apply(body.velocity, body.spin, drag);
            body.integrate(model);
        }
    }

    /// A sub-step that may touch, solved by rapier.
    ///
    /// Box2D solves the drag and the contacts in the same iterative velocity solver. Here rapier
    /// solves the contacts, and each body's drag impulse is found by a fixed-point iteration
    /// around it: guess the impulse (stop the anchor as far as the budget allows), let rapier
    /// solve the sub-step, and if a contact changed how a body moves, re-aim its drag against
    /// the motion rapier found and solve the sub-step again from the same start. A body pushed
    /// by another then brakes the pair as in Box2D, and a body sliding along a wall is braked
    /// along the wall, not partly into it. Bodies no contact acted on move as in
    /// [`World::free_substep`].
    fn contact_substep(&mut self) {
        let max = max_drag();
        for ((model, body), attempt) in self.models.iter().zip(&self.bodies).zip(&mut self.attempts)
        {
            attempt.joint = DragJoint::new(model, body);
            let stop = attempt.joint.stopping_impulse(body.velocity, body.spin);
            // A body that slid against a contact in the last sub-step most likely still does:
            // start from the drag it ended with (Box2D warm-starts its joints likewise).
            attempt.drag =
                if attempt.constrained && attempt.drag.length() >= max * (1.0 - DRAG_TOLERANCE) {
                    attempt.drag
                } else {
                    clamp_length(stop, max)
                };
        }

        for round in 0..DRAG_ATTEMPTS {
            for (body, attempt) in self.bodies.iter().zip(&mut self.attempts) {
                (attempt.velocity, attempt.spin) =
                    attempt.joint.apply(body.velocity, body.spin, attempt.drag);
            }
            if !self.solve() || round + 1 == DRAG_ATTEMPTS {
                break;
            }
            let mut converged = true;
            for (model, attempt) in self.models.iter().zip(&mut self.attempts) {
                if !attempt.constrained {
                    continue;
                }
                let rb = &self.scene.bodies[model.handle];
                let stop = attempt.joint.stopping_impulse(rb.linvel(), rb.angvel());
                let total = attempt.drag + stop;
                // Within the budget the drag stops the anchor; beyond it, it brakes with all it
                // has against the way the anchor still moves (Box2D's fixed point).
                let next = if total.length() <= max {
                    total
                } else if stop != Vector::ZERO {
                    stop * (max / stop.length())
                } else {
                    attempt.drag
                };
                converged &= (next - attempt.drag).length() <= DRAG_TOLERANCE * max;
                attempt.drag = next;
            }
            if converged {
                break;
            }
        }

        for ((model, body), attempt) in self.models.iter().zip(&mut self.bodies).zip(&self.attempts)
        {
            if attempt.constrained {
                let rb = &self.scene.bodies[model.handle];
                let turned = *rb.rotation() * body.pose.rotation.inverse();
                body.pose = *rb.position();
                body.velocity = rb.linvel();
                body.spin = rb.angvel();
                body.angle += f64::from(turned.angle());
            } else {
                body.velocity = attempt.velocity;
                body.spin = attempt.spin;
                body.integrate(model);
            }
        }
    }

    /// One rapier step of the scene from the bodies' poses with the attempts' velocities; marks
    /// the bodies a contact acted on and tells whether there was any.
    fn solve(&mut self) -> bool {
        for ((model, body), attempt) in self.models.iter().zip(&self.bodies).zip(&self.attempts) {
            let rb = &mut self.scene.bodies[model.handle];
            rb.set_position(body.pose, false);
            rb.set_linvel(attempt.velocity, false);
            rb.set_angvel(attempt.spin, false);
        }
        let scene = &mut self.scene;
        self.pipeline.step(
            Vector::ZERO,
            &self.params,
            &mut scene.islands,
            &mut scene.broad_phase,
            &mut scene.narrow_phase,
            &mut scene.bodies,
            &mut scene.colliders,
            &mut scene.impulse_joints,
            &mut scene.multibody_joints,
            &mut scene.soft_bodies,
            &mut scene.ccd_solver,
            &(),
            &(),
        );
        let mut any = false;
        for (model, attempt) in self.models.iter().zip(&mut self.attempts) {
            let rb = &scene.bodies[model.handle];
            let pushed = scene
                .narrow_phase
                .contact_pairs_with(model.collider)
                .any(|pair| pair.total_impulse_magnitude() > 0.0);
            attempt.constrained =
                pushed || rb.linvel() != attempt.velocity || rb.angvel() != attempt.spin;
            any |= attempt.constrained;
        }
        any
    }

    /// The state of the bodies. An object that has not moved keeps its pose exactly as given.
    fn read_state(&self) -> State {
        State::new(
            self.bodies
                .iter()
                .zip(&self.start_poses)
                .zip(&self.state.poses)
                .map(|((body, start), given)| {
                    if body.pose == *start {
                        *given
                    } else {
                        let t = body.pose.translation;
                        Pose::new(f64::from(t.x), f64::from(t.y), body.angle)
                    }
                })
                .collect(),
        )
    }
}

/// The one-step model: the next state from any state and action, without touching a live
/// [`World`]. It owns a private scratch world, so it needs `&mut self`; the result is exactly
/// (bit for bit) what [`World::step`] returns from the same state.
pub struct Dynamics {
    world: World,
}

impl fmt::Debug for Dynamics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Dynamics")
            .field("objects", &self.world.objects)
            .field("config", &self.world.config)
            .finish_non_exhaustive()
    }
}

impl Dynamics {
    /// The model of these objects in this room.
    pub fn new(objects: &[ObjectSpec], config: WorldConfig) -> Dynamics {
        Dynamics {
            world: World::new(objects, config),
        }
    }

    /// The objects of the scenario, in index order.
    pub fn objects(&self) -> &[ObjectSpec] {
        self.world.objects()
    }

    /// The state after one step of `action` from `state`.
    ///
    /// # Panics
    /// If `state` does not have one pose per object, or the acting object does not exist.
    pub fn next_state(&mut self, state: &State, action: Action) -> State {
        self.world.set_state(state);
        self.world.step(action)
    }

    /// Like [`Dynamics::next_state`], also appending the state after every sub-step to
    /// `substeps`.
    ///
    /// # Panics
    /// As [`Dynamics::next_state`].
    pub fn next_state_with_substeps(
        &mut self,
        state: &State,
        action: Action,
        substeps: &mut Vec<State>,
    ) -> State {
        self.world.set_state(state);
        self.world.step_with_substeps(action, substeps)
    }

    /// The successors of `state` under all 11 moves of each of `objects`, in order (object by
    /// object, moves in [`Move::ALL`] order).
    ///
    /// # Panics
    /// As [`Dynamics::next_state`].
    pub fn successors(&mut self, state: &State, objects: &[usize]) -> Vec<(Action, State)> {
        let mut out = Vec::with_capacity(objects.len() * Move::ALL.len());
        for &object in objects {
            for kind in Move::ALL {
                let action = Action::new(object, kind);
                out.push((action, self.next_state(state, action)));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feasibility::Feasibility;
    use crate::sampler;
    use crate::shape::Color;
    use crate::world::Rect;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn objects(shapes: &[Shape]) -> Vec<ObjectSpec> {
        shapes
            .iter()
            .zip(Color::ALL.iter().cycle())
            .map(|(&shape, &color)| ObjectSpec::new(shape, color))
            .collect()
    }

    fn single(shape: Shape, pose: Pose, kind: Move) -> Pose {
        let mut dynamics = Dynamics::new(&objects(&[shape]), WorldConfig::DEFAULT);
        dynamics
            .next_state(&State::new(vec![pose]), Action::new(0, kind))
            .poses[0]
    }

    /// Every number of the two states, bit for bit.
    fn assert_identical(a: &State, b: &State, context: &str) {
        let bits = |s: &State| -> Vec<u64> {
            s.poses
                .iter()
                .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.angle.to_bits()])
                .collect()
        };
        assert_eq!(bits(a), bits(b), "{context}: {a:?} vs {b:?}");
    }

    /// Random feasible states whose objects crowd each other and the walls, so that many
    /// steps touch something.
    fn crowded_states(shapes: &[Shape], count: usize, seed: u64) -> Vec<State> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Centres allowed up to 0.9 from the walls, inside a small room.
        let config = WorldConfig {
            walls: Rect::new(6.0, 2.0, 13.0, 9.0),
            bounds: Rect::new(6.9, 2.9, 12.1, 8.1),
        };
        let feasibility = Feasibility::new(&objects(shapes), config);
        let mut states = Vec::new();
        while states.len() < count {
            let template = State::new(
                (0..shapes.len())
                    .map(|_| Pose::new(0.0, 0.0, rng.gen_range(-3.5..3.5)))
                    .collect(),
            );
            if let Some(state) = sampler::uniform(&feasibility, &template, &mut rng) {
                states.push(state);
            }
        }
        states
    }

    fn small_room() -> WorldConfig {
        WorldConfig {
            walls: Rect::new(6.0, 2.0, 13.0, 9.0),
            bounds: Rect::new(6.9, 2.9, 12.1, 8.1),
        }
    }

    const MIXED: [Shape; 4] = [
        Shape::Trapezoid,
        Shape::Circle,
        Shape::Rectangle,
        Shape::Triangle,
    ];

    #[test]
    fn free_motion_has_the_closed_form() {
        let centre = Pose::new(16.0, 12.0, 0.0);
        for shape in [
            Shape::Circle,
            Shape::Square,
            Shape::Triangle,
            Shape::Rectangle,
        ] {
            let object = ObjectSpec::new(shape, Color::Blue);
            let mass = collision_shape(&object).mass_properties(DENSITY as f32);
            let (m, inertia) = (
                f64::from(mass.mass()),
                1.0 / f64::from(mass.inv_principal_inertia),
            );
            // Σ_k k·(J − F·dt)/m·dt over the 5 sub-steps, and Σ_k k·T·dt/I·dt.
            let displacement = 15.0 * DT * (MOVE_IMPULSE - DRAG_FORCE * DT) / m;
            let rotation = 15.0 * DT * TURN_TORQUE * DT / inertia;
            assert!((displacement - 1.458333 / m).abs() < 1e-6);
            let up = single(shape, centre, Move::Up);
            assert!(
                ((up.y - 12.0) / displacement - 1.0).abs() < 1e-4,
                "{shape}: {up:?}"
            );
            assert_eq!((up.x, up.angle), (16.0, 0.0), "{shape} moves straight");
            let turn = single(shape, centre, Move::TurnRight);
            assert!(
                (-turn.angle / rotation - 1.0).abs() < 1e-5,
                "{shape}: {turn:?}"
            );
            assert!((turn.x, turn.y) == (16.0, 12.0), "{shape} turns in place");
        }
    }

    #[test]
    fn trapezoid_pushed_sideways_turns_about_its_low_centre_of_mass() {
        let right = single(Shape::Trapezoid, Pose::new(16.0, 12.0, 0.0), Move::Right);
        assert!(
            right.x > 16.29 && right.y < 12.0 && right.angle < -0.08,
            "{right:?}"
        );
        let left = single(Shape::Trapezoid, Pose::new(16.0, 12.0, 0.0), Move::Left);
        assert!(
            (left.angle + right.angle).abs() < 1e-6,
            "{left:?} mirrors {right:?}"
        );
    }

    #[test]
    fn diagonals_push_0_707_of_the_impulse_on_each_axis() {
        let pose = single(Shape::Circle, Pose::new(16.0, 12.0, 0.0), Move::UpRight);
        // The drag takes 100·dt off the impulse vector's length, 0.707× of it on each axis.
        let per_axis = 0.707 * MOVE_IMPULSE - DRAG_FORCE * DT * std::f64::consts::FRAC_1_SQRT_2;
        let expected = 15.0 * DT * per_axis / (std::f64::consts::PI * 0.64 * DENSITY);
        assert!(((pose.x - 16.0) / expected - 1.0).abs() < 1e-4, "{pose:?}");
        assert!((pose.x - 16.0 - (pose.y - 12.0)).abs() < 1e-5, "{pose:?}");
    }

    #[test]
    fn stop_and_set_state_leave_everything_where_it_is() {
        let shapes = objects(&MIXED);
        let start = State::new(vec![
            Pose::new(10.0, 10.0, 0.3),
            Pose::new(14.0, 10.0, -7.0),
            Pose::new(10.0, 15.0, 1.0e-3),
            Pose::new(20.0, 15.0, 12.5),
        ]);
        let mut world = World::new(&shapes, WorldConfig::DEFAULT);
        world.set_state(&start);
        assert_identical(&world.state(), &start, "set_state");
        assert_identical(&world.step(Action::new(2, Move::Stop)), &start, "stop");
        // Objects other than the actor keep their exact poses while it moves freely.
        let after = world.step(Action::new(1, Move::UpLeft));
        for i in [0, 2, 3] {
            assert_eq!(after.poses[i], start.poses[i]);
        }
        assert_ne!(after.poses[1], start.poses[1]);
    }

    #[test]
    fn angles_are_unwrapped() {
        let shapes = objects(&[Shape::Rectangle]);
        let mut world = World::new(&shapes, WorldConfig::DEFAULT);
        world.set_state(&State::new(vec![Pose::new(16.0, 12.0, 3.0)]));
        for _ in 0..10 {
            world.step(Action::new(0, Move::TurnLeft));
        }
        let angle = world.state().poses[0].angle;
        assert!((angle - (3.0 + 10.0 * 1.831)).abs() < 0.01, "{angle}");
        for _ in 0..20 {
            world.step(Action::new(0, Move::TurnRight));
        }
        let angle = world.state().poses[0].angle;
        assert!((angle - (3.0 - 10.0 * 1.831)).abs() < 0.01, "{angle}");
    }

    #[test]
    fn substeps_are_recorded() {
        let shapes = objects(&[Shape::Square, Shape::Circle]);
        let mut world = World::new(&shapes, WorldConfig::DEFAULT);
        // Close to the right wall: the last sub-steps touch it.
        world.set_state(&State::new(vec![
            Pose::new(24.9, 12.0, 0.0),
            Pose::new(10.0, 12.0, 0.0),
        ]));
        let mut substeps = Vec::new();
        let end = world.step_with_substeps(Action::new(0, Move::Right), &mut substeps);
        assert_eq!(substeps.len(), SUBSTEPS);
        assert_identical(&substeps[SUBSTEPS - 1], &end, "last sub-step");
        let xs: Vec<f64> = substeps.iter().map(|s| s.poses[0].x).collect();
        assert!(xs.windows(2).all(|w| w[0] <= w[1] + 1e-6), "{xs:?}");
        // Box2D's rest distance from a wall: 0.8 + 0.015 of polygon skins.
        assert!((end.poses[0].x - (26.0 - 0.815)).abs() < 2e-3, "{end:?}");
    }

    #[test]
    fn walls_hold_every_shape() {
        for shape in Shape::ALL {
            let shapes = objects(&[shape]);
            let feasibility_radius = shape.bounding_radius(0.8);
            let mut world = World::new(&shapes, WorldConfig::DEFAULT);
            world.set_state(&State::new(vec![Pose::new(16.0, 12.0, 0.4)]));
            for k in 0..60 {
                let kind = [Move::Right, Move::TurnLeft, Move::UpRight][k % 3];
                let pose = world.step(Action::new(0, kind)).poses[0];
                assert!(pose.is_finite_pose(), "{shape}: {pose:?}");
                // The outline never crosses a wall by more than a few millimetres.
                let shape_poly = collision_shape(&shapes[0]);
                let aabb = shape_poly.compute_aabb(&to_rapier_pose(&pose));
                assert!(
                    aabb.maxs.x < 26.003 && aabb.maxs.y < 22.003,
                    "{shape}: {pose:?}"
                );
                assert!(
                    pose.x < 26.0 - 0.79 || feasibility_radius > 0.8,
                    "{shape}: {pose:?}"
                );
            }
        }
    }

    trait FinitePose {
        fn is_finite_pose(&self) -> bool;
    }
    impl FinitePose for Pose {
        fn is_finite_pose(&self) -> bool {
            self.x.is_finite() && self.y.is_finite() && self.angle.is_finite()
        }
    }

    #[test]
    fn a_circle_pushing_a_circle_moves_both_as_box2d_does() {
        // Box2D: 0.7416 for the pusher and 0.6365 for the pushed one after 5 steps.
        let shapes = objects(&[Shape::Circle, Shape::Circle]);
        let mut world = World::new(&shapes, WorldConfig::DEFAULT);
        world.set_state(&State::new(vec![
            Pose::new(12.0, 12.0, 0.0),
            Pose::new(13.7, 12.0, 0.0),
        ]));
        for _ in 0..5 {
            world.step(Action::new(0, Move::Right));
        }
        let end = world.state();
        let (pusher, pushed) = (end.poses[0].x - 12.0, end.poses[1].x - 13.7);
        assert!((pusher / 0.7416 - 1.0).abs() < 0.03, "{pusher}");
        assert!((pushed / 0.6365 - 1.0).abs() < 0.03, "{pushed}");
        // They stay in contact at Box2D's circle-circle rest distance 1.595.
        assert!(
            (end.poses[1].x - end.poses[0].x - 1.595).abs() < 1e-3,
            "{end:?}"
        );
    }

    #[test]
    fn the_free_path_agrees_with_rapier_bit_for_bit() {
        let shapes = objects(&MIXED);
        let mut free = World::new(&shapes, WorldConfig::DEFAULT);
        let mut solved = World::new(&shapes, WorldConfig::DEFAULT);
        solved.always_solve = true;
        let feasibility = Feasibility::new(&shapes, WorldConfig::DEFAULT);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut compared = 0;
        while compared < 60 {
            let template = State::new(
                (0..shapes.len())
                    .map(|_| Pose::new(0.0, 0.0, rng.gen_range(-3.5..3.5)))
                    .collect(),
            );
            let Some(state) = sampler::uniform(&feasibility, &template, &mut rng) else {
                continue;
            };
            let action = Action::new(
                rng.gen_range(0..shapes.len()),
                Move::ALL[rng.gen_range(0..11)],
            );
            free.set_state(&state);
            let mut sub_free = Vec::new();
            free.step_with_substeps(action, &mut sub_free);
            // Only steps the free path took from start to end.
            let mut probe = World::new(&shapes, WorldConfig::DEFAULT);
            probe.set_state(&state);
            if !steps_free(&mut probe, action) {
                continue;
            }
            solved.set_state(&state);
            let mut sub_solved = Vec::new();
            solved.step_with_substeps(action, &mut sub_solved);
            for (a, b) in sub_free.iter().zip(&sub_solved) {
                assert_identical(a, b, &format!("{action:?} from {state:?}"));
            }
            compared += 1;
        }
    }

    /// Whether every sub-step of the step passes the contact-free test.
    fn steps_free(world: &mut World, action: Action) -> bool {
        for ((body, start), pose) in world
            .bodies
            .iter_mut()
            .zip(&mut world.start_poses)
            .zip(&world.state.poses)
        {
            *start = to_rapier_pose(pose);
            *body = Body {
                pose: *start,
                angle: pose.angle,
                ..Body::REST
            };
        }
        for _ in 0..SUBSTEPS {
            world.drive(action);
            if !world.substep_is_contact_free() {
                return false;
            }
            world.free_substep();
        }
        true
    }

    #[test]
    fn contacts_are_exercised_by_the_crowded_states() {
        let shapes = objects(&MIXED);
        let mut world = World::new(&shapes, small_room());
        let mut touching = 0;
        for (k, state) in crowded_states(&MIXED, 40, 3).iter().enumerate() {
            world.set_state(state);
            if !steps_free(&mut world, Action::new(k % 4, Move::ALL[k % 11])) {
                touching += 1;
            }
        }
        assert!(touching >= 20, "only {touching} of 40 steps may touch");
    }

    #[test]
    fn a_step_is_a_pure_function_of_state_and_action() {
        let shapes = objects(&MIXED);
        let states = crowded_states(&MIXED, 30, 11);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut world = World::new(&shapes, small_room());
        let mut fresh_each_time_baseline = Dynamics::new(&shapes, small_room());
        let mut busy = Dynamics::new(&shapes, small_room());
        world.set_state(&states[0]);
        for state in &states {
            // A long history of random steps, many of them in contact.
            for _ in 0..8 {
                let action = Action::new(rng.gen_range(0..4), Move::ALL[rng.gen_range(0..11)]);
                world.step(action);
                busy.next_state(&states[rng.gen_range(0..states.len())], action);
            }
            let here = world.state();
            let action = Action::new(rng.gen_range(0..4), Move::ALL[rng.gen_range(0..11)]);
            let mut fresh = Dynamics::new(&shapes, small_room());
            let expected = fresh.next_state(&here, action);
            assert_identical(&world.step(action), &expected, "world after a history");
            assert_identical(&busy.next_state(&here, action), &expected, "busy dynamics");
            let again = fresh_each_time_baseline.next_state(&here, action);
            assert_identical(&again, &expected, "dynamics reused");
            // And the world can be teleported anywhere and agree again.
            world.set_state(state);
            let from_state = fresh.next_state(state, action);
            assert_identical(&world.step(action), &from_state, "world after set_state");
        }
    }

    #[test]
    fn successors_list_every_move_of_the_listed_objects() {
        let shapes = objects(&MIXED);
        let state = crowded_states(&MIXED, 1, 2).remove(0);
        let mut dynamics = Dynamics::new(&shapes, small_room());
        let successors = dynamics.successors(&state, &[3, 1]);
        assert_eq!(successors.len(), 22);
        let mut world = World::new(&shapes, small_room());
        for (k, (action, next)) in successors.iter().enumerate() {
            assert_eq!(action.object, if k < 11 { 3 } else { 1 });
            assert_eq!(action.kind, Move::ALL[k % 11]);
            world.set_state(&state);
            assert_identical(&world.step(*action), next, &format!("{action:?}"));
        }
    }

    #[test]
    fn crowded_steps_stay_sane() {
        let shapes = objects(&MIXED);
        let outlines: Vec<SharedShape> = shapes.iter().map(collision_shape).collect();
        let walls = small_room().walls;
        let overshoot = |state: &State| {
            state
                .poses
                .iter()
                .zip(&outlines)
                .map(|(pose, outline)| {
                    let aabb = outline.compute_aabb(&to_rapier_pose(pose));
                    (walls.x_min as f32 - aabb.mins.x)
                        .max(aabb.maxs.x - walls.x_max as f32)
                        .max(walls.y_min as f32 - aabb.mins.y)
                        .max(aabb.maxs.y - walls.y_max as f32)
                })
                .fold(f32::MIN, f32::max)
        };
        let mut dynamics = Dynamics::new(&shapes, small_room());
        let mut checked = 0;
        for (k, state) in crowded_states(&MIXED, 400, 17).iter().enumerate() {
            // The sampler bounds centres only; keep the states whose outlines are in the room.
            if overshoot(state) >= 0.0 {
                continue;
            }
            checked += 1;
            let action = Action::new(k % 4, Move::ALL[(k * 7) % 11]);
            let next = dynamics.next_state(state, action);
            assert!(next.is_finite(), "{action:?} from {state:?}");
            // Nothing is thrown far: the fastest object covers 0.57 m in a free step.
            assert!(next.displacement_from(state) < 2.0, "{action:?}: {next:?}");
            assert!(
                overshoot(&next) < 0.01,
                "{action:?} from {state:?}: {next:?}"
            );
            for i in 0..shapes.len() {
                for j in i + 1..shapes.len() {
                    let (a, b) = (
                        to_rapier_pose(&next.poses[i]),
                        to_rapier_pose(&next.poses[j]),
                    );
                    let depth = parry2d::query::contact(&a, &*outlines[i], &b, &*outlines[j], 0.0)
                        .ok()
                        .flatten()
                        .map_or(0.0, |c| -c.dist);
                    // A corner turned hard into a wedged body may sink in a few centimetres
                    // (rapier's contacts are linearised over a sub-step); the next step
                    // separates them.
                    assert!(
                        depth < 0.1,
                        "{action:?} from {state:?}: {i} and {j} {depth}"
                    );
                }
            }
        }
        assert!(checked > 50, "only {checked} states checked");
    }
}
