//! The planar hand: a fixed palm pointing down (gravity along −y), two opposing fingers of a
//! proximal and a distal link on passive revolute joints with torsion springs and damping,
//! high-friction pads on the distal links, one tendon per finger from the actuator spool over
//! pulleys at both joints.
//!
//! Frame: origin at the palm centre between the proximal joints, x to the right, y up. Finger 1
//! (left, x < 0) flexes counter-clockwise, finger 2 (right) clockwise; a joint's flexion angle
//! `q` is positive towards the other finger.
//!
//! The tendon of finger i: with the spool angle θ (0 at the open position, tendon just taut),
//! stretch `e = r_s·θ − r₁·(q₁ − q₁⁰) − r₂·(q₂ − q₂⁰) − slack`, tension `T = max(0, k·e + c·ė)`
//! for `e > 0` (unilateral, stiff, damped), joint torques `τ₁ = r₁·T`, `τ₂ = r₂·T` (applied as
//! equal and opposite torques on the two bodies of each joint), and the spool load `r_s·T`.
//! Each finger is a rapier multibody (reduced coordinates: the links cannot come apart) rooted
//! at a fixed base on the palm. Joint springs (rest angle = open stop − preload) are applied as
//! explicit torques each step, like the tendon; the viscous damping and the Coulomb friction are
//! rapier's implicit multibody damping and dry joint friction; the joint limits are the finger's
//! stops. (`finger_joints = "impulse"`: constraint joints, explicit damping, and the friction as
//! a joint motor with velocity 0 and its torque capped at the friction torque.)
//! The object's shape reaches the actuators only through contacts, the links and the tendons.

use rapier2d::prelude::*;

use crate::actuator::Actuator;
use crate::config::{FingerJoints, SimConfig};
use crate::objects::{is_convex, ObjectSpec};

/// One finger's bodies and colliders.
#[derive(Debug, Clone)]
pub struct Finger {
    pub proximal: RigidBodyHandle,
    pub distal: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
    /// +1 for finger 1 (left), −1 for finger 2 (right).
    pub side: f64,
}

/// Kinematic state of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerState {
    /// Flexion angles (rad) of the proximal and distal joints.
    pub q: [f64; 2],
    /// Their rates, rad/s.
    pub qd: [f64; 2],
    /// Fingertip position (m).
    pub tip: [f64; 2],
}

/// The grasped object's body.
#[derive(Debug, Clone)]
pub struct ObjectBody {
    pub body: RigidBodyHandle,
    pub collider: ColliderHandle,
}

/// Builds the collision shape of an object: one convex hull per convex part, a convex
/// decomposition of each concave part, all in one compound.
pub fn object_shape(spec: &ObjectSpec) -> SharedShape {
    let mut pieces: Vec<(Pose, SharedShape)> = Vec::new();
    for part in &spec.parts {
        let pts: Vec<Vector> = part
            .iter()
            .map(|v| Vector::new(v[0] as f32, v[1] as f32))
            .collect();
        if is_convex(part) {
            if let Some(s) = SharedShape::convex_hull(&pts) {
                pieces.push((Pose::IDENTITY, s));
            }
        } else {
            let n = pts.len() as u32;
            let idx: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
            let dec = SharedShape::convex_decomposition(&pts, &idx);
            match dec.as_compound() {
                Some(c) => pieces.extend(c.shapes().iter().cloned()),
                None => pieces.push((Pose::IDENTITY, dec)),
            }
        }
    }
    if pieces.len() == 1 {
        pieces.pop().unwrap().1
    } else {
        SharedShape::compound(pieces)
    }
}

/// The simulated hand (and optionally an object).
pub struct Hand {
    pub cfg: SimConfig,
    pub world: PhysicsWorld,
    pub palm: RigidBodyHandle,
    pub fingers: [Finger; 2],
    pub actuators: [Actuator; 2],
    pub object: Option<ObjectBody>,
    /// Tendon tension of each finger at the last step, N.
    /// Finger-side tendon tension (N) of each finger.
    pub tension: [f64; 2],
    /// Spool-side tendon tension (N): what the actuator pulls against. It differs from the
    /// finger side by the routing friction (`tendon.routing_friction`).
    pub spool_tension: [f64; 2],
    /// Tendon length (m) passed through the routing towards the finger, per finger: the state
    /// of the routing friction (spool side `r_s·θ − slip`, finger side `slip − path`).
    slip: [f64; 2],
    /// The multibody links of the four finger joints (finger 1 proximal, distal, finger 2 …),
    /// whose friction follows the tendon's tension; `None` for impulse joints. Links, not degree
    /// of freedom indices: rapier renumbers a multibody's degrees of freedom when its fixed root
    /// drops its own at the first step.
    joint_links: Option<[MultibodyLinkId; 4]>,
    /// Simulated time, s.
    pub time: f64,
    q_open: [f64; 2],
}

fn v(x: f64, y: f64) -> Vector {
    Vector::new(x as f32, y as f32)
}

fn build_finger(
    world: &mut PhysicsWorld,
    cfg: &SimConfig,
    palm: RigidBodyHandle,
    side: f64,
) -> Finger {
    let h = &cfg.hand;
    let f = &cfg.finger;
    let w = f.link_width;
    let border = (0.3 * w).min(0.002);
    let x0 = -side * h.base_separation / 2.0;
    let a1 = side * f.rest_angle_proximal;
    let a2 = side * (f.rest_angle_proximal + f.rest_angle_distal);
    let prox = world.insert_body(
        RigidBodyBuilder::dynamic()
            .translation(v(x0, 0.0))
            .rotation(a1 as f32)
            .can_sleep(false),
    );
    let c1 = world.insert_collider(
        ColliderBuilder::round_cuboid(
            (w / 2.0 - border) as f32,
            (f.proximal_length / 2.0 - border) as f32,
            border as f32,
        )
        .translation(v(0.0, -f.proximal_length / 2.0))
        .mass(f.proximal_mass as f32)
        .friction(f.link_friction as f32)
        // the proximal link never touches the palm it hangs from
        .collision_groups(InteractionGroups::all().with_filter(Group::ALL.difference(PALM_GROUP))),
        Some(prox),
    );
    let j2 = [
        x0 + f.proximal_length * a1.sin(),
        -f.proximal_length * a1.cos(),
    ];
    let dist = world.insert_body(
        RigidBodyBuilder::dynamic()
            .translation(v(j2[0], j2[1]))
            .rotation(a2 as f32)
            .can_sleep(false),
    );
    let c2 = world.insert_collider(
        ColliderBuilder::round_cuboid(
            (w / 2.0 - border) as f32,
            (f.distal_length / 2.0 - border) as f32,
            border as f32,
        )
        .translation(v(0.0, -f.distal_length / 2.0))
        .mass(f.distal_mass as f32)
        .friction(f.link_friction as f32),
        Some(dist),
    );
    let pad_len = 0.8 * f.distal_length;
    let pr = f.pad_thickness * 0.25;
    let c3 = world.insert_collider(
        ColliderBuilder::round_cuboid(
            (f.pad_thickness / 2.0 - pr) as f32,
            (pad_len / 2.0 - pr) as f32,
            pr as f32,
        )
        .translation(v(
            side * (w / 2.0 + f.pad_thickness / 2.0 - 0.0005),
            -f.distal_length * 0.55,
        ))
        .density(0.0)
        .friction(f.pad_friction as f32)
        .friction_combine_rule(CoefficientCombineRule::Max),
        Some(dist),
    );
    let limits = |lo: f64, hi: f64| -> [f32; 2] {
        if side > 0.0 {
            [lo as f32, hi as f32]
        } else {
            [-hi as f32, -lo as f32]
        }
    };
    // The joints' Coulomb friction (pins and tendon routing), for impulse joints: a velocity
    // motor towards 0, solved implicitly, whose torque is capped at the friction torque
    // (multibody joints have rapier's own dry joint friction, set in `Hand::new`). The springs
    // and, for impulse joints, the viscous damping are applied explicitly in [`Hand::step`].
    let joint = |a1: Vector, lo: f64, hi: f64| {
        let j = RevoluteJointBuilder::new()
            .local_anchor1(a1)
            .local_anchor2(v(0.0, 0.0))
            .contacts_enabled(false)
            .limits(limits(lo, hi));
        if f.joint_friction > 0.0 && cfg.sim.finger_joints == FingerJoints::Impulse {
            j.motor_model(MotorModel::ForceBased)
                .motor_velocity(0.0, FRICTION_GAIN)
                .motor_max_force(f.joint_friction as f32)
        } else {
            j
        }
    };
    let proximal_joint = joint(v(x0, 0.0), f.rest_angle_proximal, f.max_angle_proximal);
    let distal_joint = joint(
        v(0.0, -f.proximal_length),
        f.rest_angle_distal,
        f.max_angle_distal,
    );
    match cfg.sim.finger_joints {
        // Each finger is its own multibody, rooted at a fixed base where the palm holds it
        // (one multibody for the whole hand cost ≈ 10 % more: its mass matrix couples both
        // fingers' degrees of freedom in every contact constraint).
        FingerJoints::Multibody => {
            let base = world.insert_body(RigidBodyBuilder::fixed());
            world
                .insert_multibody_joint(base, prox, proximal_joint)
                .expect("a finger chain is a tree");
            world
                .insert_multibody_joint(prox, dist, distal_joint)
                .expect("a finger chain is a tree");
        }
        FingerJoints::Impulse => {
            world.insert_impulse_joint(palm, prox, proximal_joint);
            world.insert_impulse_joint(prox, dist, distal_joint);
        }
    }
    Finger {
        proximal: prox,
        distal: dist,
        colliders: vec![c1, c2, c3],
        side,
    }
}

/// Damping gain (N·m·s/rad) of the friction motor: large, so that below the friction torque the
/// joint sticks; the cap makes it Coulomb friction.
const FRICTION_GAIN: f32 = 1.0e3;

/// The palm's collision group: the proximal links do not collide with it.
const PALM_GROUP: Group = Group::GROUP_1;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl Hand {
    /// A hand with open fingers (at their open stops), the actuators at 0, and no object.
    pub fn new(cfg: &SimConfig) -> Hand {
        let cfg = cfg.clone();
        let mut world = PhysicsWorld::new();
        world.gravity = v(0.0, -cfg.sim.gravity);
        {
            let ip = &mut world.integration_parameters;
            ip.dt = cfg.sim.dt as f32;
            ip.length_unit = cfg.sim.length_unit as f32;
            ip.num_solver_iterations = cfg.sim.solver_iterations.max(1);
            ip.num_internal_pgs_iterations = cfg.sim.pgs_iterations.max(1);
            ip.contact_softness.natural_frequency = cfg.sim.contact_frequency as f32;
            ip.static_contact_softness.natural_frequency = 2.0 * cfg.sim.contact_frequency as f32;
            ip.friction_in_bias_pass = cfg.sim.friction_in_bias_pass;
            ip.warmstart_joints = cfg.sim.warmstart_joints;
        }
        let h = &cfg.hand;
        let (palm, _) = world.insert(
            RigidBodyBuilder::fixed(),
            ColliderBuilder::cuboid((h.palm_width / 2.0) as f32, (h.palm_thickness / 2.0) as f32)
                .translation(v(0.0, h.palm_thickness / 2.0 + 0.004))
                .friction(cfg.finger.link_friction as f32)
                .collision_groups(InteractionGroups::all().with_memberships(PALM_GROUP)),
        );
        let f1 = build_finger(&mut world, &cfg, palm, 1.0);
        let f2 = build_finger(&mut world, &cfg, palm, -1.0);
        // The finger joints' links in their multibodies (finger 1 proximal, distal,
        // finger 2 …), for multibody joints: their viscous damping (implicit; it replaces
        // rapier's default of 0.1 N·m·s/rad, 100× the finger's) and dry friction (MuJoCo's
        // `frictionloss`), set here and, where it follows the tension, every step.
        let joint_links = (cfg.sim.finger_joints == FingerJoints::Multibody).then(|| {
            [f1.proximal, f1.distal, f2.proximal, f2.distal].map(|b| {
                let mbj = &mut world.multibody_joints;
                let link = *mbj.rigid_body_link(b).expect("a finger link");
                let mb = mbj
                    .get_multibody_mut(link.multibody)
                    .expect("its multibody");
                let dof = mb.link(link.id).expect("its link").assembly_id();
                mb.damping_mut()[dof] = cfg.finger.joint_damping as f32;
                mb.frictions_mut()[dof] = cfg.finger.joint_friction as f32;
                link
            })
        });
        let actuators = [Actuator::new(&cfg.actuator), Actuator::new(&cfg.actuator)];
        Hand {
            joint_links,
            q_open: [cfg.finger.rest_angle_proximal, cfg.finger.rest_angle_distal],
            cfg,
            world,
            palm,
            fingers: [f1, f2],
            actuators,
            object: None,
            tension: [0.0; 2],
            spool_tension: [0.0; 2],
            slip: [0.0; 2],
            time: 0.0,
        }
    }

    /// Joint angles, rates and fingertip of finger `i` (0 or 1).
    pub fn finger_state(&self, i: usize) -> FingerState {
        let f = &self.fingers[i];
        let p = &self.world.bodies[f.proximal];
        let d = &self.world.bodies[f.distal];
        let (ap, ad) = (p.rotation().angle() as f64, d.rotation().angle() as f64);
        let s = f.side;
        let q = [s * wrap(ap), s * wrap(ad - ap)];
        let (wp, wd) = (p.angvel() as f64, d.angvel() as f64);
        let qd = [s * wp, s * (wd - wp)];
        let o = d.translation();
        let l = self.cfg.finger.distal_length;
        let tip = [o.x as f64 + l * ad.sin(), o.y as f64 - l * ad.cos()];
        FingerState { q, qd, tip }
    }

    /// Tendon stretch (m) and its rate of finger `i` for the current state.
    pub fn tendon_stretch(&self, i: usize) -> (f64, f64) {
        self.stretch_of(i, &self.finger_state(i))
    }

    fn stretch_of(&self, i: usize, st: &FingerState) -> (f64, f64) {
        let t = &self.cfg.tendon;
        let a = &self.actuators[i];
        let e = t.spool_radius * a.theta
            - t.pulley_radius_proximal * (st.q[0] - self.q_open[0])
            - t.pulley_radius_distal * (st.q[1] - self.q_open[1])
            - t.slack;
        let ed = t.spool_radius * a.omega
            - t.pulley_radius_proximal * st.qd[0]
            - t.pulley_radius_distal * st.qd[1];
        (e, ed)
    }

    /// Finger-side and spool-side tension of finger `i`'s tendon (N), updating the routing's
    /// slip. Without routing friction both are `k·e + c·ė` of the whole tendon's stretch `e`.
    /// With it, the tendon is two halves of stiffness 2k joined at the routing: the slip moves
    /// (quasi-statically, to the tension ratio's limit) only when the spool-side tension leaves
    /// `[T_f·e^−μφ, T_f·e^μφ]`, so a spool that winds back a little unloads the actuator while
    /// the finger still presses; with `tendon.routing_creep_rate` the slip also relaxes towards
    /// equal tension of both halves at that rate, so the finger follows some time later.
    fn tendon_tensions(&mut self, i: usize, st: &FingerState, k: f64, c: f64) -> (f64, f64) {
        let (e, ed) = self.stretch_of(i, st);
        let mu = self.cfg.tendon.routing_friction;
        if mu <= 0.0 {
            let t = if e > 0.0 {
                (k * e + c * ed).max(0.0)
            } else {
                0.0
            };
            return (t, t);
        }
        let spool = self.cfg.tendon.spool_radius * self.actuators[i].theta;
        // finger-side path length: spool − e
        let path = spool - e;
        let ratio = mu.exp();
        let s = &mut self.slip[i];
        let (es, ef) = (spool - *s, *s - path);
        let (ts, tf) = (2.0 * k * es.max(0.0), 2.0 * k * ef.max(0.0));
        if ts > tf * ratio {
            // slips towards the finger until T_s = e^μφ·T_f
            *s = (spool + ratio * path) / (1.0 + ratio);
        } else if ts * ratio < tf {
            // slips towards the spool until T_f = e^μφ·T_s
            *s = (ratio * spool + path) / (1.0 + ratio);
        }
        let creep = self.cfg.tendon.routing_creep_rate;
        if creep > 0.0 {
            // within the band the tendon creeps towards equal stretch of both halves
            let balanced = 0.5 * (spool + path);
            *s += (balanced - *s) * (1.0 - (-self.cfg.sim.dt * creep).exp());
        }
        let (es, ef) = (spool - *s, *s - path);
        // damping on the whole stretch rate, shared by both halves
        let tf = if ef > 0.0 {
            (2.0 * k * ef + c * ed).max(0.0)
        } else {
            0.0
        };
        let ts = if es > 0.0 {
            (2.0 * k * es + c * ed).max(0.0)
        } else {
            0.0
        };
        (tf, ts)
    }

    /// One physics step: tendon tensions from the spools and joints, joint torques, actuator
    /// dynamics against the spool load, then the rigid-body step.
    pub fn step(&mut self) {
        let dt = self.cfg.sim.dt;
        let (k, c) = (self.cfg.tendon.stiffness, self.cfg.tendon.damping);
        let f = &self.cfg.finger;
        let (r1, r2, rs) = (
            self.cfg.tendon.pulley_radius_proximal,
            self.cfg.tendon.pulley_radius_distal,
            self.cfg.tendon.spool_radius,
        );
        // Multibody joints carry the viscous damping themselves (set in `Hand::new`).
        let cj = match self.cfg.sim.finger_joints {
            FingerJoints::Multibody => 0.0,
            FingerJoints::Impulse => f.joint_damping,
        };
        let (k1, k2) = (f.spring_stiffness_proximal, f.spring_stiffness_distal);
        // Spring rest angles: open stop − preload.
        let rest = [
            f.rest_angle_proximal - f.spring_preload,
            f.rest_angle_distal - f.spring_preload,
        ];
        for i in 0..2 {
            let st = self.finger_state(i);
            let (tension, spool_tension) = self.tendon_tensions(i, &st, k, c);
            self.tension[i] = tension;
            self.spool_tension[i] = spool_tension;
            // Flexion torques at the two joints: tendon, spring, viscous damping.
            let j1 = r1 * tension - k1 * (st.q[0] - rest[0]) - cj * st.qd[0];
            let j2 = r2 * tension - k2 * (st.q[1] - rest[1]) - cj * st.qd[1];
            let fi = &self.fingers[i];
            let s = fi.side;
            // Each joint torque acts equal and opposite on its two bodies (the palm is fixed).
            let (tp, td) = (s * (j1 - j2), s * j2);
            let (hp, hd) = (fi.proximal, fi.distal);
            let bp = &mut self.world.bodies[hp];
            bp.reset_torques(false);
            bp.add_torque(tp as f32, true);
            let bd = &mut self.world.bodies[hd];
            bd.reset_torques(false);
            bd.add_torque(td as f32, true);
            self.actuators[i].step(dt, rs * spool_tension);
        }
        self.set_joint_friction();
        self.world.step();
        self.time += dt;
    }

    /// The joints' dry friction for this step: constant plus a part that follows each finger's
    /// tendon tension (`finger.joint_friction_per_tension`; nothing to do when that is 0).
    fn set_joint_friction(&mut self) {
        let f = &self.cfg.finger;
        let (Some(links), true) = (self.joint_links, f.joint_friction_per_tension > 0.0) else {
            return;
        };
        for (j, link) in links.into_iter().enumerate() {
            let friction = f.joint_friction + f.joint_friction_per_tension * self.tension[j / 2];
            let mb = self
                .world
                .multibody_joints
                .get_multibody_mut(link.multibody)
                .expect("its multibody");
            let dof = mb.link(link.id).expect("its link").assembly_id();
            mb.frictions_mut()[dof] = friction as f32;
        }
    }

    /// Runs `n` physics steps.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Places an object at pose (x, y, yaw), held in place (kinematic, as the reset string of
    /// the real set-up holds it between the fingers) until [`Hand::release_object`].
    pub fn insert_object(&mut self, shape: SharedShape, pose: [f64; 3]) {
        let g = &self.cfg.grasp;
        let body = self.world.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .translation(v(pose[0], pose[1]))
                .rotation(pose[2] as f32)
                .can_sleep(false),
        );
        let collider = self.world.insert_collider(
            ColliderBuilder::new(shape)
                .density(g.object_areal_density as f32)
                .friction(g.object_friction as f32),
            Some(body),
        );
        self.object = Some(ObjectBody { body, collider });
    }

    /// Lets the object go: it becomes a free dynamic body under gravity.
    pub fn release_object(&mut self) {
        if let Some(o) = &self.object {
            let b = &mut self.world.bodies[o.body];
            b.set_body_type(RigidBodyType::Dynamic, true);
        }
    }

    /// Object pose (x, y, yaw), if there is an object.
    pub fn object_pose(&self) -> Option<[f64; 3]> {
        self.object.as_ref().map(|o| {
            let b = &self.world.bodies[o.body];
            let t = b.translation();
            [t.x as f64, t.y as f64, b.rotation().angle() as f64]
        })
    }

    /// Whether the object touches finger `i` (any of its links or its pad).
    pub fn object_touches(&self, i: usize) -> bool {
        let Some(o) = &self.object else { return false };
        self.fingers[i].colliders.iter().any(|&c| {
            self.world
                .narrow_phase
                .contact_pair(o.collider, c)
                .is_some_and(|p| p.has_any_active_contact())
        })
    }

    /// Contact force (N) between the object and finger `i` over the last step: the magnitude
    /// of the total contact impulse on its links divided by the step.
    pub fn contact_force(&self, i: usize) -> f64 {
        let Some(o) = &self.object else { return 0.0 };
        let impulse: f64 = self.fingers[i]
            .colliders
            .iter()
            .filter_map(|&c| self.world.narrow_phase.contact_pair(o.collider, c))
            .map(|p| p.total_impulse_magnitude() as f64)
            .sum();
        impulse / self.cfg.sim.dt
    }

    /// Lowest fingertip y (m).
    pub fn lowest_tip(&self) -> f64 {
        self.finger_state(0).tip[1].min(self.finger_state(1).tip[1])
    }
}
