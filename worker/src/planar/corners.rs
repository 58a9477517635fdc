//! The Taguchi L8(2⁷) orthogonal array and the tolerance corners it picks
//! (docs/model.md §2).

use robopt_protocol::Design;

/// L8(2⁷), levels 1/2, rows in the study's order, columns 1…7.
pub const L8: [[u8; 7]; 8] = [
    [1, 1, 1, 1, 1, 1, 1],
    [1, 1, 1, 2, 2, 2, 2],
    [1, 2, 2, 1, 1, 2, 2],
    [1, 2, 2, 2, 2, 1, 1],
    [2, 1, 2, 1, 2, 1, 2],
    [2, 1, 2, 2, 1, 2, 1],
    [2, 2, 1, 1, 2, 2, 1],
    [2, 2, 1, 2, 1, 1, 2],
];

/// The (1-based) columns that l1, l2, m1, m2 take: their main effects are
/// free of two-factor interactions.
pub const FACTOR_COLUMNS: [usize; 4] = [1, 2, 4, 7];

/// Number of corners in the robust cost.
pub const CORNERS: usize = L8.len();

/// The 8 corner designs of `nominal` in L8 row order: level 1 sets a
/// parameter to `nominal − tol`, level 2 to `nominal + tol`.
pub fn corner_designs(nominal: Design, tolerance: [f64; 4]) -> [Design; CORNERS] {
    let centre = nominal.to_array();
    std::array::from_fn(|row| {
        Design::from_array(std::array::from_fn(|p| match L8[row][FACTOR_COLUMNS[p] - 1] {
            1 => centre[p] - tolerance[p],
            _ => centre[p] + tolerance[p],
        }))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn l8_columns_are_pairwise_balanced() {
        for a in 0..7 {
            assert_eq!(L8.iter().filter(|row| row[a] == 1).count(), 4, "column {}", a + 1);
            for b in a + 1..7 {
                for (la, lb) in [(1, 1), (1, 2), (2, 1), (2, 2)] {
                    let n = L8.iter().filter(|row| row[a] == la && row[b] == lb).count();
                    assert_eq!(n, 2, "columns {} and {} at levels {la},{lb}", a + 1, b + 1);
                }
            }
        }
    }

    #[test]
    fn factor_columns_are_not_interactions_of_each_other() {
        // In L8 the interaction of columns a and b is the column whose levels
        // are the XOR of theirs; none of 1, 2, 4, 7 may be the interaction of
        // two others.
        let column = |c: usize| L8.map(|row| row[c - 1]);
        for &a in &FACTOR_COLUMNS {
            for &b in &FACTOR_COLUMNS {
                if a < b {
                    let xor = L8.map(|row| if row[a - 1] == row[b - 1] { 1 } else { 2 });
                    for &c in &FACTOR_COLUMNS {
                        assert_ne!(column(c), xor, "column {c} = interaction of {a} and {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn corners_are_nominal_plus_or_minus_tolerance() {
        let corners = corner_designs(Design::new(0.4, 0.3, 2.0, 3.0), [1e-4, 2e-4, 1e-3, 2e-3]);
        assert_eq!(corners[0], Design::new(0.4 - 1e-4, 0.3 - 2e-4, 2.0 - 1e-3, 3.0 - 2e-3));
        assert_eq!(corners[7], Design::new(0.4 + 1e-4, 0.3 + 2e-4, 2.0 + 1e-3, 3.0 + 2e-3));
        assert_eq!(corners[1], Design::new(0.4 - 1e-4, 0.3 - 2e-4, 2.0 + 1e-3, 3.0 + 2e-3));
    }
}
