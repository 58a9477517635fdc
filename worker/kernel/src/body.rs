//! The rigid body of a link in its own frame i (docs/model.md §7 "Link bodies").

use crate::spec::{Body, Link};
use crate::trig::sincos;

/// Mass, centre of mass and inertia about it of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia {
    /// kg.
    pub mass: f64,
    /// Centre of mass in frame i, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, frame-i axes, kg·m² (symmetric).
    pub inertia: [[f64; 3]; 3],
}

/// A cylinder of radius ρ from `r = (−a, −d sin α, −d cos α)` to 0 in frame i:
/// centre of mass r/2, `L = sqrt(a² + d²)`, `u = r/L`,
/// `I = m (3ρ² + L²)/12 · (I − u uᵀ) + m ρ²/2 · u uᵀ`; for L = 0 a disc about
/// z_i, `m ρ²/4 · (I + e_z e_zᵀ)`. An explicit body keeps its centre of mass
/// and has `inertia · m / inertia_mass`.
pub fn link_inertia(link: &Link) -> LinkInertia {
    let m = link.m;
    match link.body {
        Body::Cylinder { radius } => {
            let (sin_alpha, cos_alpha) = sincos(link.alpha);
            let r = [-link.a, -link.d * sin_alpha, -link.d * cos_alpha];
            let length = (link.a * link.a + link.d * link.d).sqrt();
            let rho2 = radius * radius;
            let mut inertia = [[0.0; 3]; 3];
            if length == 0.0 {
                let across = m * rho2 / 4.0;
                inertia[0][0] = across;
                inertia[1][1] = across;
                inertia[2][2] = 2.0 * across;
            } else {
                let u = r.map(|x| x / length);
                let across = m * (3.0 * rho2 + length * length) / 12.0;
                let along = m * rho2 / 2.0;
                for (i, row) in inertia.iter_mut().enumerate() {
                    for (j, entry) in row.iter_mut().enumerate() {
                        let identity = if i == j { 1.0 } else { 0.0 };
                        let uu = u[i] * u[j];
                        *entry = across * (identity - uu) + along * uu;
                    }
                }
            }
            LinkInertia {
                mass: m,
                com: r.map(|x| 0.5 * x),
                inertia,
            }
        }
        Body::Explicit {
            com,
            inertia: [ixx, iyy, izz, ixy, ixz, iyz],
            inertia_mass,
        } => {
            let scale = m / inertia_mass;
            LinkInertia {
                mass: m,
                com,
                inertia: [
                    [ixx * scale, ixy * scale, ixz * scale],
                    [ixy * scale, iyy * scale, iyz * scale],
                    [ixz * scale, iyz * scale, izz * scale],
                ],
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thin_rod_along_x_has_the_planar_models_inertia() {
        // docs/model.md §2: centre of mass at l/2, m l²/12 about it (across the rod).
        let body = link_inertia(&Link::new(0.4, 0.0, 0.0, 0.0, 2.0));
        assert_eq!(body.com, [-0.2, -0.0, -0.0]);
        let want = 2.0 * 0.4 * 0.4 / 12.0;
        assert!((body.inertia[1][1] - want).abs() < 1e-16 && (body.inertia[2][2] - want).abs() < 1e-16);
        assert_eq!(body.inertia[0][0], 0.0);
    }

    #[test]
    fn a_cylinder_along_d_has_its_axial_moment_about_z() {
        let (m, rho, d) = (3.0, 0.05, 0.3);
        let body = link_inertia(&Link::new(0.0, d, 0.0, 0.0, m).with_radius(rho));
        assert!((body.inertia[2][2] - m * rho * rho / 2.0).abs() < 1e-16);
        let across = m * (3.0 * rho * rho + d * d) / 12.0;
        assert!((body.inertia[0][0] - across).abs() < 1e-16);
        assert!((body.com[2] + d / 2.0).abs() < 1e-16);
    }

    #[test]
    fn a_link_of_no_length_is_a_disc_about_z() {
        let body = link_inertia(&Link::new(0.0, 0.0, 1.0, 0.0, 2.0).with_radius(0.1));
        assert!((body.inertia[0][0] - 2.0 * 0.01 / 4.0).abs() < 1e-17);
        assert!((body.inertia[1][1] - 2.0 * 0.01 / 4.0).abs() < 1e-17);
        assert!((body.inertia[2][2] - 2.0 * 0.01 / 2.0).abs() < 1e-17);
        assert_eq!(body.inertia[0][1], 0.0);
        assert!(body.com.iter().all(|c| *c == 0.0));
    }

    #[test]
    fn an_explicit_inertia_scales_with_the_mass_and_keeps_its_centre() {
        let link = Link::new(0.3, 0.0, 0.0, 0.0, 3.0).with_body(Body::Explicit {
            com: [0.1, 0.2, 0.3],
            inertia: [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
            inertia_mass: 1.5,
        });
        let body = link_inertia(&link);
        assert_eq!(body.com, [0.1, 0.2, 0.3]);
        assert_eq!(body.inertia[1][1], 4.0);
        assert_eq!(body.inertia[2][0], 0.4);
        assert_eq!(body.inertia[1][2], 0.6);
    }
}
