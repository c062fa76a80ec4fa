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
//! - A step in which no contact is possible (the acting object's reach is clear of everything,
//!   and nothing else touches) never calls rapier: that is the fast path for look-ahead, and it
//!   is the very code the contact path uses for bodies no contact acted on.
//! - A step that may touch starts from a pristine copy of the rapier scene, built once and never
//!   stepped, so no contact cache, warm-start impulse, island or broad-phase history leaks from
//!   one step into the next. A step is therefore a pure function of (state, action), and
//!   [`World::step`] and [`Dynamics::next_state`] agree bit for bit.
//!
//! Contacts mimic Box2D's rest distances (see [`POLYGON_SKIN`]); measured parity with the
//! original traces is in `tests/parity.rs`.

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

/// Distance (m) within which rapier creates speculative contacts. It must exceed the farthest a
/// body travels in one sub-step (a rectangle's last sub-step covers 0.19 m), or a fast body sinks
/// into a wall before its contact exists, which Box2D's continuous collision prevents.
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
const DRAG_TOLERANCE: f32 = 1e-3;

/// Gap (m) beyond an object's reach that makes a step contact-free: more than the skins of two
/// polygons (0.015), with room for rounding.
const CLEARANCE: f32 = 0.03;

/// Debug counter.
pub static SOLVES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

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
    /// How far any point of the body can travel in one step of a move.
    move_reach: f32,
    /// How far any point of the body's outline can travel in one step of a turn.
    turn_reach: f32,
}

impl BodyModel {
    fn com(&self, pose: &RapierPose) -> Vector {
        pose.transform_point(self.local_com)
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
        -Vector::new(
            (k22 * c.x - k12 * c.y) / det,
            (k11 * c.y - k12 * c.x) / det,
        )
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

/// Upper bounds on how far a body's points travel in one step (drag ignored, which only slows
/// a body whose centre of mass is its origin), for a move and for a turn.
fn reaches(object: &ObjectSpec, mass: &MassProperties, radius: f32) -> (f32, f32) {
    let (im, ii) = (mass.inv_mass, mass.inv_principal_inertia);
    let r = mass.local_com.length();
    let push = MOVE_IMPULSE as f32;
    let twist = (TURN_TORQUE * DT) as f32;
    // An off-centre origin couples the drag into the rotation, so count it as extra push.
    let drag = if r > 0.0 { max_drag() } else { 0.0 };
    // Per sub-step increments of the origin's speed and of the spin, for a move and a turn.
    let move_speed = push * im + drag * im + (push + drag) * r * r * ii;
    let move_spin = (push + drag) * r * ii;
    let turn_speed = twist * ii * r + drag * (im + r * r * ii);
    let turn_spin = twist * ii + drag * r * ii;
    // The k-th sub-step runs at k increments: 1 + 2 + … + 5 = 15 sub-steps' worth in all.
    let time = (SUBSTEPS * (SUBSTEPS + 1) / 2) as f32 * DT as f32;
    // A circle turning about its centre keeps its outline.
    let outline = if object.shape == Shape::Circle && r == 0.0 {
        0.0
    } else {
        radius
    };
    (
        time * (move_speed + outline * move_spin),
        time * (turn_speed + outline * turn_spin),
    )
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
            let (move_reach, turn_reach) = reaches(object, &mass_properties, radius);
            models.push(BodyModel {
                handle,
                collider,
                inv_mass: mass_properties.inv_mass,
                inv_inertia: mass_properties.inv_principal_inertia,
                local_com: mass_properties.local_com,
                shape,
                radius,
                move_reach,
                turn_reach,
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
            normalized_prediction_distance: PREDICTION_DISTANCE,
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

    /// Whether no contact can happen during a step of `action` from the current state: the
    /// acting object's reach keeps [`CLEARANCE`] from every wall and object, and every other
    /// object keeps it from everything.
    pub fn is_contact_free(&self, action: Action) -> bool {
        let walls = self.config.walls;
        let (x0, y0, x1, y1) = (
            walls.x_min as f32,
            walls.y_min as f32,
            walls.x_max as f32,
            walls.y_max as f32,
        );
        let reach = |i: usize| {
            if i != action.object {
                0.0
            } else {
                match action.kind {
                    Move::Stop => 0.0,
                    Move::TurnLeft | Move::TurnRight => self.models[i].turn_reach,
                    _ => self.models[i].move_reach,
                }
            }
        };
        let isometries: Vec<RapierPose> = self.state.poses.iter().map(to_rapier_pose).collect();
        for (i, (model, iso)) in self.models.iter().zip(&isometries).enumerate() {
            let aabb = model.shape.compute_aabb(iso);
            let gap = (aabb.mins.x - x0)
                .min(x1 - aabb.maxs.x)
                .min(aabb.mins.y - y0)
                .min(y1 - aabb.maxs.y);
            if !(gap > reach(i) + CLEARANCE) {
                return false;
            }
        }
        for i in 0..self.models.len() {
            for j in i + 1..self.models.len() {
                let needed = reach(i) + reach(j) + CLEARANCE;
                let (a, b) = (&self.models[i], &self.models[j]);
                let centres = (isometries[i].translation - isometries[j].translation).length();
                if centres - a.radius - b.radius > needed {
                    continue;
                }
                let apart = distance(&isometries[i], &*a.shape, &isometries[j], &*b.shape)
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
        let contact_free = self.is_contact_free(action);
        if !contact_free {
            self.reset_scene();
        }
        for _ in 0..SUBSTEPS {
            self.drive(action);
            if contact_free {
                self.free_substep();
            } else {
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
                let scale = if dx != 0.0 && dy != 0.0 {
                    MOVE_IMPULSE * DIAGONAL_COMPONENT / std::f64::consts::FRAC_1_SQRT_2
                } else {
                    MOVE_IMPULSE
                };
                let local = Vector::new((dx * scale) as f32, (dy * scale) as f32);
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
        for ((model, body), attempt) in self
            .models
            .iter()
            .zip(&self.bodies)
            .zip(&mut self.attempts)
        {
            attempt.joint = DragJoint::new(model, body);
            let stop = attempt.joint.stopping_impulse(body.velocity, body.spin);
            // A body that slid against a contact in the last sub-step most likely still does:
            // start from the drag it ended with (Box2D warm-starts its joints likewise).
            attempt.drag = if attempt.constrained && attempt.drag.length() >= max * (1.0 - DRAG_TOLERANCE) && std::env::var("WM_NOWARM").is_err() {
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

        for ((model, body), attempt) in self
            .models
            .iter()
            .zip(&mut self.bodies)
            .zip(&self.attempts)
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
        SOLVES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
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

    /// Whether a step of `action` from `state` is certain to touch nothing (it then skips the
    /// contact solver).
    ///
    /// # Panics
    /// As [`Dynamics::next_state`].
    pub fn is_contact_free(&mut self, state: &State, action: Action) -> bool {
        self.world.set_state(state);
        self.world.is_contact_free(action)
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
