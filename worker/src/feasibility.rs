//! Whether a design may be simulated, as Deb's rules need it: the total
//! violation orders infeasible designs; it is never turned into a made-up
//! cost. Each kind of arm checks its own constraints (`planar/constraints.rs`,
//! `chain/cost.rs`).

/// The outcome of the constraint check.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    /// Sum of the violations: bound excess as a fraction of the bound's
    /// width (per parameter), reach excess in m, joint-limit excess in rad.
    /// Zero exactly when the design is feasible.
    pub violation: f64,
    /// One line per broken constraint, for people.
    pub reasons: Vec<String>,
    /// Why the design cannot be simulated at all (a task point it does not
    /// reach), when it cannot: the first such reason.
    pub unreachable: Option<String>,
}

impl Feasibility {
    pub fn is_feasible(&self) -> bool {
        self.violation == 0.0 && self.reasons.is_empty()
    }
}

/// A value of a design as the user may have typed it: plain, or with an
/// exponent when plain would run to hundreds of digits (1e308, 5e-324).
#[derive(Debug, Clone, Copy)]
pub struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&robopt_protocol::planar::shown(self.0))
    }
}
