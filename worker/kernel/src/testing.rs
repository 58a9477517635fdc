//! What the tests share (the lib's unit tests, and the integration tests
//! through `#[path]`).

use rand::RngExt;
use robopt_kernel::{Chain, Link};

/// A random chain of cylinders (never singular) with a tool offset.
pub fn random_chain(rng: &mut impl rand::Rng, n: usize) -> Chain {
    let links: Vec<Link> = (0..n)
        .map(|_| {
            Link::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.3..0.3),
                rng.random_range(-3.0..3.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.5..4.0),
            )
            .with_radius(rng.random_range(0.01..0.05))
        })
        .collect();
    Chain::new(&links).unwrap().with_tool([
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
    ])
}
