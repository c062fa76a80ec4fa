//! The order in which participants meet the methods: a Williams design, so that across a
//! complete round of participants every method comes at every position equally often and
//! follows every other method equally often (a person learns the task in their first session;
//! the order must not hand that advantage to one method).
//!
//! For `m` methods a round is `m` participants when `m` is even and `2m` when it is odd (the
//! rows and their mirror images). Participant `i` takes row `i mod round`: with a number of
//! participants that is a multiple of the round, the design is balanced exactly.

/// The rows of the design for `m` methods: each a permutation of `0..m`.
pub fn williams(m: usize) -> Vec<Vec<usize>> {
    if m == 0 {
        return Vec::new();
    }
    // The first row interleaves from both ends: 0, 1, m−1, 2, m−2, …; row r adds r (mod m).
    let first: Vec<usize> = (0..m)
        .map(|j| {
            if j == 0 {
                0
            } else if j % 2 == 1 {
                j.div_ceil(2)
            } else {
                m - j / 2
            }
        })
        .collect();
    let mut rows: Vec<Vec<usize>> = (0..m)
        .map(|r| first.iter().map(|&k| (k + r) % m).collect())
        .collect();
    if m % 2 == 1 {
        let mirrored: Vec<Vec<usize>> = rows
            .iter()
            .map(|row| row.iter().rev().copied().collect())
            .collect();
        rows.extend(mirrored);
    }
    rows
}

/// The order of participant `i` (from 0) among `m` methods.
pub fn order_of(i: usize, m: usize) -> Vec<usize> {
    let rows = williams(m);
    rows[i % rows.len()].clone()
}

/// Participants in one complete round of the design for `m` methods.
pub fn round(m: usize) -> usize {
    williams(m).len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_at_every_position_and_after_every_other_equally_often() {
        for m in 1..=6 {
            let rows = williams(m);
            assert_eq!(rows.len(), if m % 2 == 0 { m } else { 2 * m }, "m = {m}");
            let per_position = rows.len() / m;
            for position in 0..m {
                for method in 0..m {
                    let count = rows.iter().filter(|r| r[position] == method).count();
                    assert_eq!(count, per_position, "m = {m}: {rows:?}");
                }
            }
            if m < 2 {
                continue;
            }
            // Each ordered pair (a directly before b) comes equally often.
            let mut pairs = std::collections::BTreeMap::new();
            for row in &rows {
                let mut sorted = row.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..m).collect::<Vec<_>>(), "a permutation");
                for w in row.windows(2) {
                    *pairs.entry((w[0], w[1])).or_insert(0) += 1;
                }
            }
            assert_eq!(pairs.len(), m * (m - 1), "m = {m}");
            let counts: Vec<_> = pairs.values().collect();
            assert!(counts.iter().all(|c| c == &counts[0]), "m = {m}: {pairs:?}");
        }
        assert_eq!(order_of(0, 2), [0, 1]);
        assert_eq!(order_of(1, 2), [1, 0]);
        assert_eq!(order_of(2, 2), [0, 1]);
    }
}
