//! The tolerance corners of a nominal chain that an orthogonal array picks
//! (docs/model.md §7 "Design variables and noise factors").

use super::array::{OrthogonalArray, TooManyFactors};
use super::spec::{Chain, ChainError, Parameter};

/// A parameter with a non-zero ±3σ half-width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseFactor {
    pub parameter: Parameter,
    /// t, in the parameter's unit.
    pub tolerance: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CornerError {
    #[error(transparent)]
    Chain(#[from] ChainError),
    #[error(transparent)]
    TooMany(#[from] TooManyFactors),
    #[error(
        "noise factors must be distinct and in key-major order (all a, then d, alpha, theta, m): {0} is out of place"
    )]
    Order(Parameter),
}

/// The chain of run `run` of `array` (made for `factors`): each factor at
/// `nominal − t` (level 1) or `nominal + t` (level 2).
pub fn run_chain(
    nominal: &Chain,
    factors: &[NoiseFactor],
    array: &OrthogonalArray,
    run: usize,
) -> Result<Chain, ChainError> {
    let mut chain = *nominal;
    for (f, factor) in factors.iter().enumerate() {
        let value = nominal.get(factor.parameter)?;
        let corner = match array.factor_level(run, f) {
            1 => value - factor.tolerance,
            _ => value + factor.tolerance,
        };
        chain.set(factor.parameter, corner)?;
    }
    Ok(chain)
}

/// The array for `factors` (key-major, as the model (docs/model.md) orders them) and the
/// chain of every run: level 1 sets a factor to `nominal − t`, level 2 to
/// `nominal + t`. Masses are not checked here (a corner with m ≤ 0 is
/// infeasible: [`Chain::validate`]).
pub fn run_chains(nominal: &Chain, factors: &[NoiseFactor]) -> Result<(OrthogonalArray, Vec<Chain>), CornerError> {
    for pair in factors.windows(2) {
        if pair[0].parameter >= pair[1].parameter {
            return Err(CornerError::Order(pair[1].parameter));
        }
    }
    let array = OrthogonalArray::for_factors(factors.len())?;
    let runs = (0..array.runs())
        .map(|run| run_chain(nominal, factors, &array, run))
        .collect::<Result<Vec<Chain>, ChainError>>()?;
    Ok((array, runs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::spec::{Link, ParameterKey};
    use robopt_protocol::Design;

    #[test]
    fn the_planar_corners_are_the_l8_corner_designs() {
        let design = Design::new(0.4, 0.3, 2.0, 3.0);
        let tolerance = [1e-4, 2e-4, 1e-3, 2e-3];
        let chain = Chain::new(&[
            Link::new(design.l1, 0.0, 0.0, 0.0, design.m1),
            Link::new(design.l2, 0.0, 0.0, 0.0, design.m2),
        ])
        .unwrap();
        let factors: Vec<NoiseFactor> = [
            (ParameterKey::A, 1),
            (ParameterKey::A, 2),
            (ParameterKey::M, 1),
            (ParameterKey::M, 2),
        ]
        .into_iter()
        .zip(tolerance)
        .map(|((key, link), tolerance)| NoiseFactor {
            parameter: Parameter::new(key, link),
            tolerance,
        })
        .collect();
        let (array, runs) = run_chains(&chain, &factors).unwrap();
        assert_eq!(array.name(), "L8");
        for (run, want) in runs
            .iter()
            .zip(crate::planar::corners::corner_designs(design, tolerance))
        {
            let l = run.links();
            assert_eq!(Design::new(l[0].a, l[1].a, l[0].m, l[1].m), want);
        }
    }

    #[test]
    fn factors_out_of_key_major_order_are_refused() {
        let chain = Chain::new(&[Link::new(0.4, 0.1, 0.0, 0.0, 1.0)]).unwrap();
        let factor = |key, tolerance| NoiseFactor {
            parameter: Parameter::new(key, 1),
            tolerance,
        };
        let e = run_chains(&chain, &[factor(ParameterKey::M, 1e-3), factor(ParameterKey::A, 1e-4)]).unwrap_err();
        assert_eq!(e, CornerError::Order(Parameter::new(ParameterKey::A, 1)));
        let (array, runs) = run_chains(&chain, &[]).unwrap();
        assert_eq!((array.runs(), runs), (1, vec![chain]));
    }
}
