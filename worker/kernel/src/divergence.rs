//! When a simulation has no error worth the name (docs/model.md §7: a
//! diverged simulation is handled the same whatever ran it).

/// A joint that turned farther than this from its start, rad (16 turns).
pub const DIVERGED_TURN_RAD: f64 = 100.0;
/// A joint rate beyond this, rad/s (about 95 000 rpm).
pub const DIVERGED_RATE_RAD_S: f64 = 1.0e4;

/// Whether a run diverged — explicit Euler went unstable (dt too large for
/// the arm's inertia and friction) or the arm spun away: its final state is
/// not finite, a joint turned more than [`DIVERGED_TURN_RAD`] from its
/// start, or a joint rate exceeds [`DIVERGED_RATE_RAD_S`]. Such a run has no
/// error worth the name; the cost counts it as +∞, so its design is
/// infeasible, the same wherever it was costed.
pub fn diverged(start_q: &[f64], final_q: &[f64], final_qd: &[f64]) -> bool {
    let turned = start_q
        .iter()
        .zip(final_q)
        .any(|(s, q)| !q.is_finite() || (q - s).abs() > DIVERGED_TURN_RAD);
    turned || final_qd.iter().any(|r| !r.is_finite() || r.abs() > DIVERGED_RATE_RAD_S)
}
