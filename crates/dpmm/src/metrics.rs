//! Agreement between a clustering and the true environments: the adjusted
//! Rand index (Hubert and Arabie), the misclassified count in the paper's
//! sense (episodes in a cluster of another environment's majority) and the
//! stricter unmatched count (episodes outside the best one-to-one matching
//! of clusters to environments).
//!
//! Why the paper's sense is the headline: Sec. VI-A reports "only one miss
//! classified episode" for arc while saying that "data from the same
//! environment can spread in multiple clusters" and, of Fig. 15a, that
//! env 3's data "split into two clusters": a split environment in pure
//! clusters is not misclassified there. Splitting is what the adjusted Rand
//! index measures; the two together say whether environments were mixed and
//! whether they were split.

/// The contingency table of two labelings.
fn contingency(a: &[usize], b: &[usize]) -> Vec<Vec<u64>> {
    let (ra, rb) = (
        a.iter().max().map_or(0, |m| m + 1),
        b.iter().max().map_or(0, |m| m + 1),
    );
    let mut t = vec![vec![0u64; rb]; ra];
    for (&x, &y) in a.iter().zip(b) {
        t[x][y] += 1;
    }
    t
}

fn pairs(n: u64) -> f64 {
    (n * n.saturating_sub(1)) as f64 / 2.0
}

/// The adjusted Rand index of `truth` and `found` (1 for identical
/// partitions, about 0 for independent ones).
pub fn adjusted_rand_index(truth: &[usize], found: &[usize]) -> f64 {
    let t = contingency(truth, found);
    let n = truth.len() as u64;
    let index: f64 = t.iter().flatten().map(|&c| pairs(c)).sum();
    let rows: f64 = t.iter().map(|r| pairs(r.iter().sum())).sum();
    let cols: f64 = (0..t.first().map_or(0, Vec::len))
        .map(|j| pairs(t.iter().map(|r| r[j]).sum()))
        .sum();
    let expected = rows * cols / pairs(n).max(1.0);
    let max = 0.5 * (rows + cols);
    if (max - expected).abs() < f64::EPSILON {
        return 1.0;
    }
    (index - expected) / (max - expected)
}

/// Episodes not in the best one-to-one matching of found clusters to true
/// environments (a split environment's smaller parts count): exact, by
/// dynamic programming over the subsets of environments (any number of
/// clusters; up to 20 environments, beyond which the largest cells are
/// matched greedily).
pub fn unmatched(truth: &[usize], found: &[usize]) -> usize {
    let t = contingency(found, truth);
    let envs = t.first().map_or(0, Vec::len);
    let matched = if envs <= 20 {
        let size = 1usize << envs;
        let mut best = vec![0u64; size];
        for row in &t {
            let mut next = best.clone();
            for (mask, &b) in best.iter().enumerate() {
                for (j, &c) in row.iter().enumerate() {
                    if mask & (1 << j) == 0 {
                        let m = mask | (1 << j);
                        next[m] = next[m].max(b + c);
                    }
                }
            }
            best = next;
        }
        best.into_iter().max().unwrap_or(0)
    } else {
        let mut cells: Vec<(u64, usize, usize)> = t
            .iter()
            .enumerate()
            .flat_map(|(i, r)| r.iter().enumerate().map(move |(j, &c)| (c, i, j)))
            .collect();
        cells.sort_unstable_by(|a, b| b.cmp(a));
        let (mut ri, mut cj) = (vec![false; t.len()], vec![false; envs]);
        let mut m = 0;
        for (c, i, j) in cells {
            if !ri[i] && !cj[j] {
                ri[i] = true;
                cj[j] = true;
                m += c;
            }
        }
        m
    };
    truth.len() - matched as usize
}

/// Misclassified episodes in the paper's sense (Sec. VI-A): those whose
/// cluster's majority environment is not their own, however finely the
/// clustering splits environments (a split environment in pure clusters
/// counts 0 here, not in [`unmatched`]). In a cluster with no single
/// majority, the episodes of all but one of its largest environments count.
pub fn misclassified(truth: &[usize], found: &[usize]) -> usize {
    contingency(found, truth)
        .iter()
        .map(|row| row.iter().sum::<u64>() - row.iter().copied().max().unwrap_or(0))
        .sum::<u64>() as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_partitions_score_one_whatever_the_labels() {
        let a = [0, 0, 1, 1, 2, 2];
        let b = [2, 2, 0, 0, 1, 1];
        assert!((adjusted_rand_index(&a, &b) - 1.0).abs() < 1e-12);
        assert_eq!(misclassified(&a, &b), 0);
        assert_eq!(unmatched(&a, &b), 0);
    }

    #[test]
    fn one_misplaced_episode_counts_once() {
        let truth = [0, 0, 0, 1, 1, 1];
        let found = [0, 0, 1, 1, 1, 1];
        assert_eq!(unmatched(&truth, &found), 1);
        assert_eq!(misclassified(&truth, &found), 1);
        let ari = adjusted_rand_index(&truth, &found);
        assert!(ari > 0.0 && ari < 1.0, "{ari}");
        // A split environment: the smaller part is unmatched, but no
        // cluster mixes environments, so none is misclassified.
        assert_eq!(unmatched(&[0, 0, 0, 0], &[0, 0, 0, 1]), 1);
        assert_eq!(misclassified(&[0, 0, 0, 0], &[0, 0, 0, 1]), 0);
        // Table I's arc clustering: env 3 split 3 + 2, one env-4 episode
        // with env 3's three.
        let truth = [0, 0, 0, 0, 0, 1, 1, 1, 1];
        let found = [0, 0, 0, 1, 1, 0, 2, 2, 2];
        assert_eq!(misclassified(&truth, &found), 1);
        assert_eq!(unmatched(&truth, &found), 3);
        // Every episode alone mixes nothing: the ARI says it splits.
        let alone: Vec<usize> = (0..9).collect();
        assert_eq!(misclassified(&truth, &alone), 0);
        assert!(adjusted_rand_index(&truth, &alone) < 0.01);
        // Greedy matching would take the 5 and lose the 4s: exact takes 8.
        let truth = [0, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0];
        let found = [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1];
        assert_eq!(unmatched(&truth, &found), 13 - 8);
        // Many clusters.
        let truth: Vec<usize> = (0..40).map(|i| i % 2).collect();
        let found: Vec<usize> = (0..40).collect();
        assert_eq!(unmatched(&truth, &found), 38);
        assert_eq!(misclassified(&truth, &found), 0);
    }
}
