//! What the sampler's brute-force tests share: every partition of a small
//! archive, and log sum exp.

/// Every partition of n items as restricted-growth labels (labels 0, 1,
/// ... in order of first appearance, as the sampler reports them).
pub fn partitions(n: usize) -> Vec<Vec<usize>> {
    let mut out = vec![vec![0]];
    for _ in 1..n {
        out = out
            .into_iter()
            .flat_map(|p| {
                let next = p.iter().max().unwrap() + 1;
                (0..=next).map(move |l| {
                    let mut q = p.clone();
                    q.push(l);
                    q
                })
            })
            .collect();
    }
    out
}

/// log sum_i exp(v_i).
pub fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}
