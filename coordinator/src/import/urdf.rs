//! A serial chain of a URDF robot in standard DH parameters (docs/model.md
//! §7), with the same joint coordinates as the URDF: q = 0 is the URDF's
//! zero and each joint turns in the URDF's direction.
//!
//! From the root link to the tip link, at q = 0 and in the root's frame:
//! each movable joint on the path is an axis (a point and the URDF's
//! direction, which becomes z_{i−1}); fixed joints on the path fold into
//! the next joint's placement; every body that moves with joint i (its
//! child link, links fixed to it, and subtrees hanging off the path, locked
//! at q = 0) is merged into DH link i. The DH frames follow from the axes
//! (`frames_of`): x_i along the common normal from axis i to axis i+1, its
//! origin where that normal meets axis i+1. Choices where DH leaves one:
//! - frame 0: at the point of axis 1 nearest the root's origin, x_0 the
//!   root's x (or y, if x is along the axis) made ⟂ z_0, so that an arm whose
//!   first axis is the root's z has no base rotation and its shoulder height
//!   in d_1; the base pose is where frame 0 sits in the root;
//! - parallel axes (within [`PARALLEL_RAD`]): the normal through the
//!   previous frame's origin (d_i = 0), the small angle kept in α_i;
//! - intersecting axes (within [`INTERSECT_M`]): a_i = 0, x_i = z_{i−1} × z_i;
//! - the same axis twice: x_i = x_{i−1}, a_i = 0;
//! - frame n: z_n = z_{n−1} (α_n = 0) and its origin at the tip link's
//!   origin, x_n along the perpendicular from axis n to it (x_{n−1} where
//!   the tip is on the axis): a_n and d_n carry the last link's reach and
//!   the tool point is 0.

use std::collections::HashMap;

use nalgebra::{Matrix3, Rotation3, Vector3};
use urdf_rs::{JointType, Robot};

/// Axes closer to parallel than this (the sine of their angle) are taken as
/// parallel: a URDF's rounded π/2 otherwise puts their common normal far
/// away.
pub const PARALLEL_RAD: f64 = 1e-6;
/// Axes closer than this are taken as intersecting, m.
pub const INTERSECT_M: f64 = 1e-9;

/// Why a URDF gives no chain.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    #[error("not a URDF robot: {0}")]
    NotUrdf(String),
    #[error("no link named {name:?} (the links are {links})")]
    NoSuchLink { name: String, links: String },
    #[error("the URDF has {0} root links ({1}); name one with --root")]
    Roots(usize, String),
    #[error("the tip {tip:?} is not below the root {root:?}")]
    NotBelow { tip: String, root: String },
    #[error("joint {joint:?} on the chain is {kind}: robopt's arms have revolute joints only")]
    NotRevolute { joint: String, kind: &'static str },
    #[error("no movable joint between {root:?} and {tip:?}")]
    NoJoint { root: String, tip: String },
    #[error("{joints} movable joints between the root and the tip; a chain has at most 7")]
    TooMany { joints: usize },
    #[error("joint {joint:?}: the body it moves (link {link:?} and what is fixed to it) has no <inertial> mass")]
    NoMass { joint: String, link: String },
    #[error("joint {joint:?}: its axis ({axis:?}) has no length")]
    NoAxis { joint: String, axis: [f64; 3] },
    #[error("link {link:?}: {what}")]
    Bad { link: String, what: String },
}

/// A pose (rotation and origin) in the root's frame.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub rotation: Matrix3<f64>,
    pub origin: Vector3<f64>,
}

impl Frame {
    fn identity() -> Frame {
        Frame {
            rotation: Matrix3::identity(),
            origin: Vector3::zeros(),
        }
    }

    /// `self · (R(rpy), xyz)`.
    fn then(&self, xyz: [f64; 3], rpy: [f64; 3]) -> Frame {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner();
        Frame {
            rotation: self.rotation * r,
            origin: self.origin + self.rotation * Vector3::from(xyz),
        }
    }

    /// A point of the root in this frame.
    pub fn point_in(&self, p: Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * (p - self.origin)
    }
}

/// A rigid body in the root's frame: mass, centre of mass, and inertia
/// about the centre of mass.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl Body {
    fn none() -> Body {
        Body {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The two as one: `m = m1 + m2`, `c = (m1 c1 + m2 c2)/m`,
    /// `I = Σ I_k + m_k (|r_k|² 1 − r_k r_kᵀ)` with `r_k = c_k − c`.
    fn merge(&self, other: &Body) -> Body {
        let mass = self.mass + other.mass;
        if mass == 0.0 {
            return Body::none();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Body| {
            let r = b.com - com;
            (Matrix3::identity() * r.dot(&r) - r * r.transpose()) * b.mass
        };
        Body {
            mass,
            com,
            inertia: self.inertia + other.inertia + shift(self) + shift(other),
        }
    }
}

/// One DH link of the imported chain.
#[derive(Debug, Clone)]
pub struct ImportedLink {
    /// The URDF joint that moves it.
    pub joint: String,
    /// The URDF links merged into it (its joint's child first).
    pub links: Vec<String>,
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
    pub theta: f64,
    pub mass: f64,
    /// In DH frame i, m.
    pub com: [f64; 3],
    /// About the centre of mass, frame-i axes: [ixx, iyy, izz, ixy, ixz, iyz].
    pub inertia: [f64; 6],
    pub joint_limits: Option<[f64; 2]>,
    /// `<dynamics damping>`, N·m·s/rad.
    pub friction: f64,
}

/// The imported chain.
#[derive(Debug, Clone)]
pub struct Imported {
    pub robot: String,
    pub root: String,
    pub tip: String,
    pub links: Vec<ImportedLink>,
    /// Frame 0 in the root's frame: `xyz` and roll, pitch, yaw.
    pub base_xyz: [f64; 3],
    pub base_rpy: [f64; 3],
    /// The tip link's origin in frame n, m.
    pub tool: [f64; 3],
    /// Joints whose axes were taken as parallel or intersecting, with the
    /// angle (rad) or distance (m) they were off by, for the file's notes.
    pub snapped: Vec<String>,
    /// Movable joints off the chain, locked at 0 and merged.
    pub locked: Vec<String>,
    /// The largest distance between the DH model's tool point and the URDF's
    /// tip link origin over the configurations checked, m.
    pub check_m: f64,
}

/// The tree of a URDF: each link's joint to its parent.
struct Tree<'a> {
    robot: &'a Robot,
    parent_joint: HashMap<&'a str, usize>,
    children: HashMap<&'a str, Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a Robot) -> Tree<'a> {
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (i, joint) in robot.joints.iter().enumerate() {
            parent_joint.insert(joint.child.link.as_str(), i);
            children.entry(joint.parent.link.as_str()).or_default().push(i);
        }
        Tree {
            robot,
            parent_joint,
            children,
        }
    }

    fn has_link(&self, name: &str) -> bool {
        self.robot.links.iter().any(|l| l.name == name)
    }

    fn link_names(&self) -> String {
        let names: Vec<&str> = self.robot.links.iter().map(|l| l.name.as_str()).collect();
        names.join(", ")
    }

    fn body(&self, name: &str) -> Result<Body, UrdfError> {
        let Some(link) = self.robot.links.iter().find(|l| l.name == name) else {
            return Ok(Body::none());
        };
        let inertial = &link.inertial;
        let i = &inertial.inertia;
        let local = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        let mass = inertial.mass.value;
        if !(mass >= 0.0 && mass.is_finite()) || local.iter().any(|x| !x.is_finite()) {
            return Err(UrdfError::Bad {
                link: name.to_string(),
                what: format!("<inertial> mass {mass} and inertia must be finite, the mass ≥ 0"),
            });
        }
        let origin = Frame::identity().then(*inertial.origin.xyz, *inertial.origin.rpy);
        Ok(Body {
            mass,
            com: origin.origin,
            inertia: origin.rotation * local * origin.rotation.transpose(),
        })
    }
}

/// A body given in a link's frame, in the root's.
fn in_root(body: &Body, link: &Frame) -> Body {
    Body {
        mass: body.mass,
        com: link.origin + link.rotation * body.com,
        inertia: link.rotation * body.inertia * link.rotation.transpose(),
    }
}

/// Rotation about unit `axis` by `q`.
fn turn(axis: Vector3<f64>, q: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), q).into_inner()
}

/// The chain from `root` (None: the URDF's root) to `tip`.
pub fn import(text: &str, root: Option<&str>, tip: &str) -> Result<Imported, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::NotUrdf(e.to_string()))?;
    let tree = Tree::new(&robot);
    let root = match root {
        Some(root) => root.to_string(),
        None => {
            let roots: Vec<&str> = robot
                .links
                .iter()
                .map(|l| l.name.as_str())
                .filter(|name| !tree.parent_joint.contains_key(name))
                .collect();
            if roots.len() != 1 {
                return Err(UrdfError::Roots(roots.len(), roots.join(", ")));
            }
            roots[0].to_string()
        }
    };
    for name in [root.as_str(), tip] {
        if !tree.has_link(name) {
            return Err(UrdfError::NoSuchLink {
                name: name.to_string(),
                links: tree.link_names(),
            });
        }
    }
    // The joints from the root to the tip.
    let mut path = Vec::new();
    let mut at = tip;
    while at != root {
        let Some(&j) = tree.parent_joint.get(at) else {
            return Err(UrdfError::NotBelow {
                tip: tip.to_string(),
                root: root.clone(),
            });
        };
        path.push(j);
        at = robot.joints[j].parent.link.as_str();
    }
    path.reverse();
    for &j in &path {
        let joint = &robot.joints[j];
        let kind = match joint.joint_type {
            JointType::Revolute | JointType::Continuous | JointType::Fixed => continue,
            JointType::Prismatic => "prismatic",
            JointType::Floating => "floating",
            JointType::Planar => "planar",
            JointType::Spherical => "spherical",
        };
        return Err(UrdfError::NotRevolute {
            joint: joint.name.clone(),
            kind,
        });
    }
    let movable: Vec<usize> = path
        .iter()
        .copied()
        .filter(|&j| robot.joints[j].joint_type != JointType::Fixed)
        .collect();
    if movable.is_empty() {
        return Err(UrdfError::NoJoint {
            root: root.clone(),
            tip: tip.to_string(),
        });
    }
    if movable.len() > 7 {
        return Err(UrdfError::TooMany { joints: movable.len() });
    }
    let on_path: Vec<&str> = path.iter().map(|&j| robot.joints[j].child.link.as_str()).collect();

    // Every link's frame in the root's at q = 0, and which path joint moves
    // it (None: fixed to the root).
    let mut frames: HashMap<&str, Frame> = HashMap::new();
    let mut mover: HashMap<&str, Option<usize>> = HashMap::new();
    let mut locked = Vec::new();
    frames.insert(root.as_str(), Frame::identity());
    mover.insert(root.as_str(), None);
    let mut queue = vec![root.as_str()];
    while let Some(link) = queue.pop() {
        for &j in tree.children.get(link).map(Vec::as_slice).unwrap_or(&[]) {
            let joint = &robot.joints[j];
            let child = joint.child.link.as_str();
            let frame = frames[link].then(*joint.origin.xyz, *joint.origin.rpy);
            let moved_by = match movable.iter().position(|&m| m == j) {
                Some(k) => Some(k),
                None => {
                    if joint.joint_type != JointType::Fixed && !on_path.contains(&child) {
                        locked.push(joint.name.clone());
                    }
                    mover[link]
                }
            };
            frames.insert(child, frame);
            mover.insert(child, moved_by);
            queue.push(child);
        }
    }

    // The axes at q = 0: joint k's child frame origin and its direction.
    let mut axes = Vec::new();
    for &j in &movable {
        let joint = &robot.joints[j];
        let frame = frames[joint.child.link.as_str()];
        let axis = Vector3::from(*joint.axis.xyz);
        if axis.norm().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(UrdfError::NoAxis {
                joint: joint.name.clone(),
                axis: *joint.axis.xyz,
            });
        }
        axes.push((frame.origin, (frame.rotation * axis).normalize()));
    }
    let tip_frame = frames[tip];
    let names: Vec<String> = movable.iter().map(|&j| robot.joints[j].name.clone()).collect();
    let (dh, dh_frames, snapped) = frames_of(&axes, tip_frame.origin, &names);

    // The bodies, merged per moving joint, in the root's frame.
    let mut bodies = vec![(Body::none(), Vec::new()); movable.len()];
    let mut names: Vec<&&str> = frames.keys().collect();
    names.sort();
    for name in names {
        if let Some(Some(k)) = mover.get(*name) {
            let body = in_root(&tree.body(name)?, &frames[*name]);
            bodies[*k].0 = bodies[*k].0.merge(&body);
            bodies[*k].1.push(name.to_string());
        }
    }
    let mut links = Vec::new();
    for (k, &j) in movable.iter().enumerate() {
        let joint = &robot.joints[j];
        let (body, mut merged) = bodies[k].clone();
        // The joint's child first, then the rest by name.
        let child = joint.child.link.clone();
        merged.retain(|n| *n != child);
        merged.insert(0, child.clone());
        if body.mass.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(UrdfError::NoMass {
                joint: joint.name.clone(),
                link: child,
            });
        }
        let frame = &dh_frames[k + 1];
        let com = frame.point_in(body.com);
        let inertia = frame.rotation.transpose() * body.inertia * frame.rotation;
        let (a, d, alpha, theta) = dh[k];
        links.push(ImportedLink {
            joint: joint.name.clone(),
            links: merged,
            a,
            d,
            alpha,
            theta,
            mass: body.mass,
            com: [com.x, com.y, com.z],
            inertia: [
                inertia[(0, 0)],
                inertia[(1, 1)],
                inertia[(2, 2)],
                inertia[(0, 1)],
                inertia[(0, 2)],
                inertia[(1, 2)],
            ],
            joint_limits: (joint.joint_type == JointType::Revolute).then_some([joint.limit.lower, joint.limit.upper]),
            friction: joint.dynamics.as_ref().map_or(0.0, |d| d.damping),
        });
    }
    let base = &dh_frames[0];
    let tool = dh_frames[movable.len()].point_in(tip_frame.origin);
    let rpy = Rotation3::from_matrix_unchecked(base.rotation).euler_angles();

    // The DH model against the URDF's own kinematics at configurations
    // across the joints' range.
    let mut check_m: f64 = 0.0;
    for q in sample_configurations(&links) {
        let urdf = urdf_tip(&robot, &path, &movable, &q);
        let dh_tip = dh_tip(base, &links, tool, &q);
        check_m = check_m.max((urdf - dh_tip).norm());
    }
    Ok(Imported {
        robot: robot.name.clone(),
        root,
        tip: tip.to_string(),
        links,
        base_xyz: [base.origin.x, base.origin.y, base.origin.z],
        base_rpy: [rpy.0, rpy.1, rpy.2],
        tool: [tool.x, tool.y, tool.z],
        snapped,
        locked,
        check_m,
    })
}

/// Configurations spread over the joints' limits (within ±π), the same
/// every time: 64 of them, each joint at another of 64 levels.
pub fn sample_configurations(links: &[ImportedLink]) -> Vec<Vec<f64>> {
    (0..64)
        .map(|sample| {
            links
                .iter()
                .enumerate()
                .map(|(k, link)| {
                    let x = ((sample * 7 + k * 13) % 64) as f64 / 63.0;
                    let [lo, hi] = link
                        .joint_limits
                        .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
                    let (lo, hi) = (lo.max(-std::f64::consts::PI), hi.min(std::f64::consts::PI));
                    lo + (hi - lo) * x
                })
                .collect()
        })
        .collect()
}

/// The tip link's origin in the root at joint angles `q` (movable joints
/// in path order), by the URDF's own chain of origins and axis rotations.
fn urdf_tip(robot: &Robot, path: &[usize], movable: &[usize], q: &[f64]) -> Vector3<f64> {
    let mut frame = Frame::identity();
    for &j in path {
        let joint = &robot.joints[j];
        frame = frame.then(*joint.origin.xyz, *joint.origin.rpy);
        if let Some(k) = movable.iter().position(|&m| m == j) {
            let axis = Vector3::from(*joint.axis.xyz).normalize();
            frame.rotation *= turn(axis, q[k]);
        }
    }
    frame.origin
}

/// The tool point in the root by the DH model:
/// `base · Π Rz(q_i + θ_i) Tz(d_i) Tx(a_i) Rx(α_i) · tool`.
fn dh_tip(base: &Frame, links: &[ImportedLink], tool: Vector3<f64>, q: &[f64]) -> Vector3<f64> {
    let mut frame = *base;
    for (link, &qi) in links.iter().zip(q) {
        let z = turn(Vector3::z(), qi + link.theta);
        frame.rotation *= z;
        frame.origin += frame.rotation * Vector3::new(link.a, 0.0, link.d);
        frame.rotation *= turn(Vector3::x(), link.alpha);
    }
    frame.origin + frame.rotation * tool
}

/// The DH parameters `(a, d, α, θ)` of links 1 … n and frames 0 … n (in the
/// root, at q = 0) of the joint axes `(point, direction)`, with the notes
/// on snapped axes.
#[allow(clippy::type_complexity)]
fn frames_of(
    axes: &[(Vector3<f64>, Vector3<f64>)],
    tip: Vector3<f64>,
    names: &[String],
) -> (Vec<(f64, f64, f64, f64)>, Vec<Frame>, Vec<String>) {
    let n = axes.len();
    let mut snapped = Vec::new();
    // x_i and o_i of frames 1 … n−1 from the axes i and i+1; z_i = axis i+1.
    let mut origins = vec![Vector3::zeros(); n + 1];
    let mut xs = vec![Vector3::zeros(); n + 1];
    let mut zs = vec![Vector3::zeros(); n + 1];
    let mut feet = vec![Vector3::zeros(); n + 1];
    zs[0] = axes[0].1;
    for i in 1..n {
        zs[i] = axes[i].1;
    }
    // Frame 0's x: along the normal of axes 1 and 2 (or any direction ⟂ z_0
    // for one joint); its origin: the foot of that normal on axis 1.
    let normal = |i: usize, from: Vector3<f64>, previous_x: Vector3<f64>, snapped: &mut Vec<String>| {
        // The common normal of axes i and i+1 (0-based i: axis i is
        // z_{i}, through axes[i].0; axis i+1 through axes[i+1].0).
        let (p, u) = axes[i];
        let (q, v) = axes[i + 1];
        let c = u.cross(&v);
        let s = c.norm();
        if s < PARALLEL_RAD {
            if s > 0.0 {
                snapped.push(format!(
                    "{} and {}: axes parallel within {s:.1e} rad, taken as parallel (the angle is kept in alpha)",
                    names[i],
                    names[i + 1]
                ));
            }
            // Through `from` (on axis i), perpendicular to axis i.
            let w = q - from;
            let w = w - u * w.dot(&u);
            if w.norm() < INTERSECT_M {
                return (from, from, previous_x);
            }
            let x = w.normalize();
            return (from, from + w, x);
        }
        let w0 = p - q;
        let (b, d, e) = (u.dot(&v), u.dot(&w0), v.dot(&w0));
        let denom = 1.0 - b * b;
        let t = (b * e - d) / denom;
        let r = (e - b * d) / denom;
        let (f, g) = (p + u * t, q + v * r);
        let distance = (g - f).norm();
        if distance < INTERSECT_M {
            if distance > 0.0 {
                snapped.push(format!(
                    "{} and {}: axes {distance:.1e} m apart, taken as intersecting",
                    names[i],
                    names[i + 1]
                ));
            }
            return (f, f, c / s);
        }
        (f, g, (g - f) / distance)
    };
    let (p0, u0) = axes[0];
    origins[0] = p0 - u0 * p0.dot(&u0);
    xs[0] = any_perpendicular(zs[0]);
    for i in 1..n {
        let (f, o, x) = normal(i - 1, origins[i - 1], xs[i - 1], &mut snapped);
        feet[i] = f;
        origins[i] = o;
        // x_i exactly ⟂ z_{i−1}; z_i the next axis made ⟂ x_i (exact but
        // for a snapped pair).
        let x = (x - zs[i - 1] * x.dot(&zs[i - 1])).normalize();
        xs[i] = x;
        let z = zs[i] - x * zs[i].dot(&x);
        zs[i] = z.normalize();
    }
    // Frame n: z_n = z_{n−1}, its origin at the tip.
    let z = zs[n - 1];
    let foot = origins[n - 1] + z * (tip - origins[n - 1]).dot(&z);
    let reach = tip - foot;
    zs[n] = z;
    feet[n] = foot;
    if reach.norm() < INTERSECT_M {
        xs[n] = xs[n - 1];
        origins[n] = foot;
    } else {
        xs[n] = reach.normalize();
        origins[n] = tip;
    }
    let frame = |i: usize| Frame {
        rotation: Matrix3::from_columns(&[xs[i], zs[i].cross(&xs[i]), zs[i]]),
        origin: origins[i],
    };
    let frames: Vec<Frame> = (0..=n).map(frame).collect();
    let mut dh = Vec::new();
    for i in 1..=n {
        let (z0, x0, x1, z1) = (zs[i - 1], xs[i - 1], xs[i], zs[i]);
        let d = (feet[i] - origins[i - 1]).dot(&z0);
        let a = (origins[i] - feet[i]).dot(&x1);
        let theta = (x0.cross(&x1).dot(&z0)).atan2(x0.dot(&x1));
        let alpha = (z0.cross(&z1).dot(&x1)).atan2(z0.dot(&z1));
        dh.push((a, d, alpha, theta));
    }
    (dh, frames, snapped)
}

/// A unit vector ⟂ z: x or y of the root made ⟂ z.
fn any_perpendicular(z: Vector3<f64>) -> Vector3<f64> {
    let pick = if z.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    (pick - z * pick.dot(&z)).normalize()
}
