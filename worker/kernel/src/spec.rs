//! The description of a serial arm (docs/model.md §7 "Chain", "Link bodies"): per
//! link its standard Denavit–Hartenberg parameters, mass, body and viscous
//! friction; the chain's gravity and tool point. A parameter is named by key
//! and link (`a1 … a7, d1 …, alpha1 …, theta1 …, m1 …`) so that a design
//! vector or a tolerance corner can be applied to it.

use std::f64::consts::PI;
use std::fmt;

/// Joints a chain may have.
pub const MAX_JOINTS: usize = 7;

/// The rigid body of one link, fixed in the link's frame i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    /// A uniform solid cylinder joining the origins of frames i−1 and i;
    /// `radius` in m, 0 = a thin rod (the default).
    Cylinder { radius: f64 },
    /// A given centre of mass `com` (m, frame i) and inertia
    /// `[ixx, iyy, izz, ixy, ixz, iyz]` (kg·m², about the centre of mass,
    /// frame-i axes, tensor entries as in URDF) at the mass `inertia_mass`
    /// (kg); a link of mass m has the inertia `inertia · m / inertia_mass`.
    Explicit {
        com: [f64; 3],
        inertia: [f64; 6],
        inertia_mass: f64,
    },
}

impl Default for Body {
    fn default() -> Self {
        Body::Cylinder { radius: 0.0 }
    }
}

/// One link i and the joint i that moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Link length a_i, m.
    pub a: f64,
    /// Link offset d_i, m.
    pub d: f64,
    /// Link twist α_i, rad.
    pub alpha: f64,
    /// Joint zero offset θ_i, rad: the joint turns by q_i + θ_i.
    pub theta: f64,
    /// Mass m_i, kg (no default).
    pub m: f64,
    /// Default: a thin rod.
    pub body: Body,
    /// Viscous friction B_i, N·m·s/rad; default 0.
    pub friction: f64,
    /// [min, max] of q_i itself (not q_i + θ_i) at the start and destination
    /// configurations, rad; default [−π, π].
    pub joint_limits: [f64; 2],
    /// The PD controller's gains on joint i (docs/model.md §8): Kp in
    /// N·m/rad and Kd in N·m·s/rad; default 0 (used only by a plan whose
    /// controller is PD).
    pub kp: f64,
    pub kd: f64,
    /// |u_i| is clamped to this, N·m; default +∞ (no limit).
    pub torque_limit: f64,
}

impl Link {
    /// A thin rod without friction, joint limits ±π.
    pub fn new(a: f64, d: f64, alpha: f64, theta: f64, m: f64) -> Link {
        Link {
            a,
            d,
            alpha,
            theta,
            m,
            body: Body::default(),
            friction: 0.0,
            joint_limits: [-PI, PI],
            kp: 0.0,
            kd: 0.0,
            torque_limit: f64::INFINITY,
        }
    }

    /// PD gains Kp (N·m/rad) and Kd (N·m·s/rad).
    pub fn with_gains(mut self, kp: f64, kd: f64) -> Link {
        self.kp = kp;
        self.kd = kd;
        self
    }

    /// |u| ≤ `limit`, N·m (+∞: none).
    pub fn with_torque_limit(mut self, limit: f64) -> Link {
        self.torque_limit = limit;
        self
    }

    pub fn with_radius(mut self, radius: f64) -> Link {
        self.body = Body::Cylinder { radius };
        self
    }

    pub fn with_body(mut self, body: Body) -> Link {
        self.body = body;
        self
    }

    pub fn with_friction(mut self, friction: f64) -> Link {
        self.friction = friction;
        self
    }

    pub fn with_joint_limits(mut self, joint_limits: [f64; 2]) -> Link {
        self.joint_limits = joint_limits;
        self
    }

    /// The value of one of its parameters.
    pub fn get(&self, key: ParameterKey) -> f64 {
        match key {
            ParameterKey::A => self.a,
            ParameterKey::D => self.d,
            ParameterKey::Alpha => self.alpha,
            ParameterKey::Theta => self.theta,
            ParameterKey::M => self.m,
            ParameterKey::Kp => self.kp,
            ParameterKey::Kd => self.kd,
        }
    }

    fn slot(&mut self, key: ParameterKey) -> &mut f64 {
        match key {
            ParameterKey::A => &mut self.a,
            ParameterKey::D => &mut self.d,
            ParameterKey::Alpha => &mut self.alpha,
            ParameterKey::Theta => &mut self.theta,
            ParameterKey::M => &mut self.m,
            ParameterKey::Kp => &mut self.kp,
            ParameterKey::Kd => &mut self.kd,
        }
    }
}

/// A serial arm of 1 to 7 revolute joints. Copy, and allocation-free, so a
/// tolerance corner is a modified copy of its nominal chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    links: [Link; MAX_JOINTS],
    joints: usize,
    /// Gravity in frame 0, m/s²; default [0, 0, −9.81].
    pub gravity: [f64; 3],
    /// The end-effector point in frame n, m; default [0, 0, 0].
    pub tool: [f64; 3],
}

impl Chain {
    /// A chain of `links` (1 to 7), gravity [0, 0, −9.81], tool at the
    /// origin of frame n. Checked by [`Chain::validate`].
    pub fn new(links: &[Link]) -> Result<Chain, ChainError> {
        if links.is_empty() || links.len() > MAX_JOINTS {
            return Err(ChainError::JointCount(links.len()));
        }
        let mut all = [links[0]; MAX_JOINTS];
        all[..links.len()].copy_from_slice(links);
        let chain = Chain {
            links: all,
            joints: links.len(),
            gravity: [0.0, 0.0, -9.81],
            tool: [0.0; 3],
        };
        chain.validate()?;
        Ok(chain)
    }

    pub fn with_gravity(mut self, gravity: [f64; 3]) -> Chain {
        self.gravity = gravity;
        self
    }

    pub fn with_tool(mut self, tool: [f64; 3]) -> Chain {
        self.tool = tool;
        self
    }

    /// n.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Links 1 … n.
    pub fn links(&self) -> &[Link] {
        &self.links[..self.joints]
    }

    /// Links 1 … n, to change (re-check with [`Chain::validate`]).
    pub fn links_mut(&mut self) -> &mut [Link] {
        &mut self.links[..self.joints]
    }

    /// The value of a named parameter.
    pub fn get(&self, parameter: Parameter) -> Result<f64, ChainError> {
        self.check_link(parameter)?;
        Ok(self.links[parameter.link - 1].get(parameter.key))
    }

    /// Sets a named parameter (a design variable or a tolerance corner).
    /// The value is not checked here: a corner with m ≤ 0 is the caller's
    /// to declare infeasible ([`Chain::validate`] says so).
    pub fn set(&mut self, parameter: Parameter, value: f64) -> Result<(), ChainError> {
        self.check_link(parameter)?;
        *self.links[parameter.link - 1].slot(parameter.key) = value;
        Ok(())
    }

    /// A copy with one parameter set.
    pub fn with(mut self, parameter: Parameter, value: f64) -> Result<Chain, ChainError> {
        self.set(parameter, value)?;
        Ok(self)
    }

    /// `Ok` when `values` has one entry per joint.
    pub fn check_length(&self, what: &'static str, values: &[f64]) -> Result<(), ChainError> {
        if values.len() == self.joints {
            Ok(())
        } else {
            Err(ChainError::WrongLength {
                what,
                got: values.len(),
                joints: self.joints,
            })
        }
    }

    /// The largest amount (rad) by which `q` leaves the joint limits, and
    /// the joint (1-based); None when every joint is within its limits.
    pub fn joint_limit_violation(&self, q: &[f64]) -> Result<Option<(usize, f64)>, ChainError> {
        self.check_length("a configuration", q)?;
        let mut worst: Option<(usize, f64)> = None;
        for (i, (link, &qi)) in self.links().iter().zip(q).enumerate() {
            let [low, high] = link.joint_limits;
            let excess = if qi.is_nan() {
                f64::INFINITY
            } else {
                (low - qi).max(qi - high)
            };
            if excess > 0.0 && worst.is_none_or(|(_, w)| excess > w) {
                worst = Some((i + 1, excess));
            }
        }
        Ok(worst)
    }

    fn check_link(&self, parameter: Parameter) -> Result<(), ChainError> {
        if parameter.link == 0 || parameter.link > self.joints {
            return Err(ChainError::NoSuchLink {
                parameter,
                joints: self.joints,
            });
        }
        Ok(())
    }

    /// Every number finite; masses, inertia masses and the
    /// principal moments positive; radii and friction not negative;
    /// joint limits ordered.
    pub fn validate(&self) -> Result<(), ChainError> {
        let bad = |link: usize, field: &'static str, value: f64, rule: &'static str| ChainError::Link {
            link,
            field,
            value,
            rule,
        };
        for (i, link) in self.links().iter().enumerate() {
            let number = i + 1;
            for (field, value) in [
                ("a", link.a),
                ("d", link.d),
                ("alpha", link.alpha),
                ("theta", link.theta),
                ("m", link.m),
                ("friction", link.friction),
                ("kp", link.kp),
                ("kd", link.kd),
            ] {
                if !value.is_finite() {
                    return Err(bad(number, field, value, "must be a finite number"));
                }
            }
            if link.m <= 0.0 {
                return Err(bad(number, "m", link.m, "a link mass must be positive (kg)"));
            }
            if link.friction < 0.0 {
                return Err(bad(
                    number,
                    "friction",
                    link.friction,
                    "viscous friction cannot be negative (N·m·s/rad)",
                ));
            }
            for (field, gain) in [("kp", link.kp), ("kd", link.kd)] {
                if gain < 0.0 {
                    return Err(bad(number, field, gain, "a controller gain cannot be negative"));
                }
            }
            // NaN is refused too.
            if link.torque_limit.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return Err(bad(
                    number,
                    "torque_limit",
                    link.torque_limit,
                    "a torque limit must be positive (N·m; +∞ for none)",
                ));
            }
            let [low, high] = link.joint_limits;
            if low.is_nan() || high.is_nan() || low > high {
                return Err(bad(number, "joint_limits", low, "needs min <= max (rad)"));
            }
            match link.body {
                Body::Cylinder { radius } => {
                    if !(radius >= 0.0 && radius.is_finite()) {
                        return Err(bad(number, "radius", radius, "must be a finite length >= 0 (m)"));
                    }
                }
                Body::Explicit {
                    com,
                    inertia,
                    inertia_mass,
                } => {
                    if !(inertia_mass > 0.0 && inertia_mass.is_finite()) {
                        return Err(bad(
                            number,
                            "inertia_mass",
                            inertia_mass,
                            "must be a positive mass (kg)",
                        ));
                    }
                    if let Some(&x) = com.iter().chain(&inertia).find(|x| !x.is_finite()) {
                        return Err(bad(number, "com/inertia", x, "must be finite numbers"));
                    }
                    if let Some(&x) = inertia[..3].iter().find(|x| **x < 0.0) {
                        return Err(bad(number, "inertia", x, "ixx, iyy, izz cannot be negative (kg·m²)"));
                    }
                }
            }
        }
        for (name, vector) in [("gravity", self.gravity), ("tool", self.tool)] {
            if let Some(&x) = vector.iter().find(|x| !x.is_finite()) {
                return Err(ChainError::NotFinite { field: name, value: x });
            }
        }
        Ok(())
    }
}

/// Which parameter of a link and its joint, in key-major order: the body's
/// (docs/model.md §7), then the controller's gains (§8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParameterKey {
    A,
    D,
    Alpha,
    Theta,
    M,
    Kp,
    Kd,
}

impl ParameterKey {
    /// Key-major order: all a, then d, alpha, theta, m.
    pub const ALL: [ParameterKey; 5] = [
        ParameterKey::A,
        ParameterKey::D,
        ParameterKey::Alpha,
        ParameterKey::Theta,
        ParameterKey::M,
    ];

    /// The controller's gains, after the body's keys.
    pub const GAINS: [ParameterKey; 2] = [ParameterKey::Kp, ParameterKey::Kd];

    pub fn name(self) -> &'static str {
        match self {
            ParameterKey::A => "a",
            ParameterKey::D => "d",
            ParameterKey::Alpha => "alpha",
            ParameterKey::Theta => "theta",
            ParameterKey::M => "m",
            ParameterKey::Kp => "kp",
            ParameterKey::Kd => "kd",
        }
    }

    /// m for lengths, rad for angles, kg for the mass; the gains' units.
    pub fn unit(self) -> &'static str {
        match self {
            ParameterKey::A | ParameterKey::D => "m",
            ParameterKey::Alpha | ParameterKey::Theta => "rad",
            ParameterKey::M => "kg",
            ParameterKey::Kp => "N·m/rad",
            ParameterKey::Kd => "N·m·s/rad",
        }
    }
}

/// One parameter of one link, e.g. `alpha3`. Ordered key-major (all a, then
/// d, alpha, theta, m; within a key by link), the order of design vectors and
/// noise factors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Parameter {
    pub key: ParameterKey,
    /// The link's number, 1 … n.
    pub link: usize,
}

impl Parameter {
    pub fn new(key: ParameterKey, link: usize) -> Parameter {
        Parameter { key, link }
    }

    /// `a1`, `alpha3`, `m7`, …
    pub fn parse(name: &str) -> Result<Parameter, ChainError> {
        let unknown = || ChainError::UnknownParameter(name.to_string());
        let digits = name.find(|c: char| c.is_ascii_digit()).ok_or_else(unknown)?;
        let (key, number) = name.split_at(digits);
        let key = ParameterKey::ALL
            .into_iter()
            .chain(ParameterKey::GAINS)
            .find(|k| k.name() == key)
            .ok_or_else(unknown)?;
        let link: usize = number.parse().map_err(|_| unknown())?;
        if link == 0 || link > MAX_JOINTS || number.starts_with('0') {
            return Err(unknown());
        }
        Ok(Parameter { key, link })
    }

    /// Every parameter of an n-joint chain, key-major.
    pub fn all(joints: usize) -> impl Iterator<Item = Parameter> {
        ParameterKey::ALL
            .into_iter()
            .flat_map(move |key| (1..=joints).map(move |link| Parameter { key, link }))
    }
}

impl fmt::Display for Parameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}", self.key.name(), self.link)
    }
}

/// A chain that cannot be built or a parameter it does not have.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    #[error("a chain has 1 to {MAX_JOINTS} links, not {0}")]
    JointCount(usize),
    #[error("link {link}: {field} = {value}: {rule}")]
    Link {
        link: usize,
        field: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error("{field} has the value {value}: it must be finite")]
    NotFinite { field: &'static str, value: f64 },
    #[error("{parameter}: the chain has {joints} links")]
    NoSuchLink { parameter: Parameter, joints: usize },
    #[error("{0:?} is not a parameter name (a1 … a7, d1 …, alpha1 …, theta1 …, m1 …, kp1 …, kd1 …)")]
    UnknownParameter(String),
    #[error("{what} has {got} values; the chain has {joints} joints")]
    WrongLength {
        what: &'static str,
        got: usize,
        joints: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_links() -> Chain {
        Chain::new(&[
            Link::new(0.3, 0.1, 0.5, 0.0, 2.0),
            Link::new(0.2, 0.0, 0.0, 0.1, 1.0),
            Link::new(0.1, 0.0, 0.0, 0.0, 0.5),
        ])
        .unwrap()
    }

    #[test]
    fn parameter_names_round_trip_in_key_major_order() {
        let names: Vec<String> = Parameter::all(2).map(|p| p.to_string()).collect();
        assert_eq!(
            names,
            ["a1", "a2", "d1", "d2", "alpha1", "alpha2", "theta1", "theta2", "m1", "m2"]
        );
        for name in &names {
            assert_eq!(&Parameter::parse(name).unwrap().to_string(), name);
        }
        let mut sorted: Vec<Parameter> = names.iter().map(|n| Parameter::parse(n).unwrap()).collect();
        sorted.reverse();
        sorted.sort();
        assert_eq!(sorted.iter().map(|p| p.to_string()).collect::<Vec<_>>(), names);
        for bad in ["b1", "a0", "a8", "a", "alpha01", "m1x", "1a"] {
            assert!(Parameter::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn setting_a_parameter_changes_that_link_only() {
        let chain = three_links();
        let changed = chain.with(Parameter::parse("alpha1").unwrap(), 0.7).unwrap();
        assert_eq!(changed.links()[0].alpha, 0.7);
        assert_eq!(changed.links()[1], chain.links()[1]);
        assert_eq!(changed.get(Parameter::parse("alpha1").unwrap()).unwrap(), 0.7);
        assert!(chain.with(Parameter::parse("m4").unwrap(), 1.0).is_err());
    }

    #[test]
    fn invalid_chains_are_refused_naming_the_field() {
        assert_eq!(Chain::new(&[]), Err(ChainError::JointCount(0)));
        assert!(Chain::new(&[Link::new(0.1, 0.0, 0.0, 0.0, 1.0); 8]).is_err());
        let e = Chain::new(&[Link::new(0.1, 0.0, 0.0, 0.0, -2.0)]).unwrap_err();
        assert!(e.to_string().contains("link 1: m = -2"), "{e}");
        let e = Chain::new(&[Link::new(0.1, 0.0, 0.0, 0.0, 1.0).with_radius(-0.1)]).unwrap_err();
        assert!(e.to_string().contains("radius"), "{e}");
        let e = Chain::new(&[Link::new(f64::NAN, 0.0, 0.0, 0.0, 1.0)]).unwrap_err();
        assert!(e.to_string().contains("a = NaN"), "{e}");
    }
}
