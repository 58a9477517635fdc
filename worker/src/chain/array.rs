//! Two-level orthogonal arrays chosen from the number of noise factors
//! (docs/model.md §7 "Orthogonal array chosen from the factor count").

/// The two-level array `L_{2^p}(2^{2^p − 1})` with factors on its
/// odd-weight columns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OrthogonalArray {
    p: u32,
    columns: Vec<usize>,
}

/// More factors than any array here holds (2³¹).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0} noise factors: at most 2^31 fit a two-level array here")]
pub struct TooManyFactors(pub usize);

impl OrthogonalArray {
    /// For k factors: the smallest p with `2^(p−1) ≥ k` (k = 0: p = 0, one
    /// run); factor f takes the f-th column j (in increasing order) whose
    /// popcount is odd, so no main effect is aliased with a two-factor
    /// interaction.
    pub fn for_factors(k: usize) -> Result<OrthogonalArray, TooManyFactors> {
        if k > 1 << 31 {
            return Err(TooManyFactors(k));
        }
        let mut p = 0;
        if k > 0 {
            p = 1;
            while (1usize << (p - 1)) < k {
                p += 1;
            }
        }
        let columns = (1..1usize << p).filter(|j| j.count_ones() % 2 == 1).take(k).collect();
        Ok(OrthogonalArray { p, columns })
    }

    /// `2^p`.
    pub fn runs(&self) -> usize {
        1 << self.p
    }

    /// "L8", "L16", …; "L1" for no factors.
    pub fn name(&self) -> String {
        format!("L{}", self.runs())
    }

    /// The (1-based) column of each factor.
    pub fn factor_columns(&self) -> &[usize] {
        &self.columns
    }

    pub fn factors(&self) -> usize {
        self.columns.len()
    }

    /// Level (1 or 2) of run r in column j:
    /// `1 + parity(popcount(j AND bitrev_p(r)))`.
    pub fn level(&self, run: usize, column: usize) -> u8 {
        1 + ((column & bit_reverse(run, self.p)).count_ones() % 2) as u8
    }

    /// The level of factor f in run r.
    pub fn factor_level(&self, run: usize, factor: usize) -> u8 {
        self.level(run, self.columns[factor])
    }

    /// Run × factor levels.
    pub fn levels(&self) -> Vec<Vec<u8>> {
        (0..self.runs())
            .map(|r| (0..self.factors()).map(|f| self.factor_level(r, f)).collect())
            .collect()
    }
}

/// The p low bits of r in reverse order.
fn bit_reverse(r: usize, p: u32) -> usize {
    if p == 0 {
        0
    } else {
        r.reverse_bits() >> (usize::BITS - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planar::corners::{FACTOR_COLUMNS, L8};

    #[test]
    fn the_array_size_follows_the_factor_count() {
        let sizes: Vec<(usize, usize)> = [0, 1, 2, 3, 4, 5, 8, 9, 16, 17, 32, 33]
            .into_iter()
            .map(|k| (k, OrthogonalArray::for_factors(k).unwrap().runs()))
            .collect();
        assert_eq!(
            sizes,
            [
                (0, 1),
                (1, 2),
                (2, 4),
                (3, 8),
                (4, 8),
                (5, 16),
                (8, 16),
                (9, 32),
                (16, 32),
                (17, 64),
                (32, 64),
                (33, 128)
            ]
        );
        assert_eq!(OrthogonalArray::for_factors(6).unwrap().name(), "L16");
        assert_eq!(
            OrthogonalArray::for_factors(0).unwrap().levels(),
            vec![Vec::<u8>::new()]
        );
    }

    #[test]
    fn l8_is_the_studys_array_and_its_factor_columns() {
        let array = OrthogonalArray::for_factors(4).unwrap();
        assert_eq!(array.factor_columns(), FACTOR_COLUMNS);
        for (r, row) in L8.iter().enumerate() {
            for (j, level) in row.iter().enumerate() {
                assert_eq!(array.level(r, j + 1), *level, "run {r} column {}", j + 1);
            }
        }
    }

    #[test]
    fn factor_columns_are_balanced_orthogonal_and_no_interaction_of_two_others() {
        for k in 1..=40 {
            let array = OrthogonalArray::for_factors(k).unwrap();
            let runs = array.runs();
            let column = |f: usize| (0..runs).map(|r| array.factor_level(r, f)).collect::<Vec<u8>>();
            let columns: Vec<Vec<u8>> = (0..k).map(column).collect();
            for (a, ca) in columns.iter().enumerate() {
                assert_eq!(
                    ca.iter().filter(|&&x| x == 1).count(),
                    runs / 2,
                    "k {k}: factor {a} balanced"
                );
                for (b, cb) in columns.iter().enumerate().skip(a + 1) {
                    if runs >= 4 {
                        for (la, lb) in [(1, 1), (1, 2), (2, 1), (2, 2)] {
                            let count = (0..runs).filter(|&r| ca[r] == la && cb[r] == lb).count();
                            assert_eq!(count, runs / 4, "k {k}: factors {a}, {b} at {la}{lb}");
                        }
                    }
                    // Their interaction (the XOR of the two) is no factor's column.
                    let interaction: Vec<u8> = (0..runs).map(|r| if ca[r] == cb[r] { 1 } else { 2 }).collect();
                    for (c, cc) in columns.iter().enumerate() {
                        assert_ne!(&interaction, cc, "k {k}: factor {c} = interaction of {a} and {b}");
                    }
                }
            }
        }
    }
}
