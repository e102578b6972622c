//! Sampling one token from a row of logits: greedy at temperature 0,
//! otherwise temperature, top-k, top-p (the order of transformers' logits
//! warpers), then a draw from the caller's seeded RNG.

use ego_rng::Rng;

use crate::engine::GenerateOptions;

/// The `n` highest logits with their token ids, highest first (ties by the lower id).
pub(crate) fn top_n(row: &[f32], n: usize) -> Vec<(u32, f32)> {
    highest(row, n)
        .into_iter()
        .map(|i| (i as u32, row[i]))
        .collect()
}

/// The ids of the `n` highest logits, highest first, ties by the lower id. A selection
/// and then a sort of the `n` alone: a sort of all 151,936 ids took 5 to 10 ms per call.
fn highest(row: &[f32], n: usize) -> Vec<usize> {
    let order = |a: &usize, b: &usize| row[*b].total_cmp(&row[*a]).then(a.cmp(b));
    if n == 0 {
        return Vec::new();
    }
    let mut idx: Vec<usize> = (0..row.len()).collect();
    if n < idx.len() {
        idx.select_nth_unstable_by(n - 1, order);
        idx.truncate(n);
    }
    idx.sort_unstable_by(order);
    idx
}

/// Greedy at temperature 0; otherwise temperature, then top-k, then top-p (the order of
/// transformers' logits warpers), then a draw.
pub(crate) fn sample(row: &[f32], o: &GenerateOptions, rng: &mut Rng) -> u32 {
    let argmax = || {
        row.iter()
            .enumerate()
            .fold((0usize, f32::NEG_INFINITY), |best, (i, &v)| {
                if v > best.1 { (i, v) } else { best }
            })
            .0 as u32
    };
    if o.temperature == 0.0 {
        return argmax();
    }
    let idx = highest(row, if o.top_k > 0 { o.top_k } else { row.len() });
    if idx.is_empty() {
        return argmax();
    }
    let max = f64::from(row[idx[0]]);
    let mut probs: Vec<f64> = idx
        .iter()
        .map(|&i| ((f64::from(row[i]) - max) / o.temperature).exp())
        .collect();
    let total: f64 = probs.iter().sum();
    for p in &mut probs {
        *p /= total;
    }
    if o.top_p < 1.0 {
        let mut acc = 0.0;
        let mut keep = probs.len();
        for (j, p) in probs.iter().enumerate() {
            acc += p;
            if acc >= o.top_p {
                keep = j + 1;
                break;
            }
        }
        probs.truncate(keep);
        let total: f64 = probs.iter().sum();
        for p in &mut probs {
            *p /= total;
        }
    }
    let u = rng.unit();
    let mut acc = 0.0;
    for (j, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return idx[j] as u32;
        }
    }
    idx[probs.len() - 1] as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_highest_logits_are_those_of_a_full_sort() {
        let mut rng = Rng::new(11);
        // values on a coarse grid: many ties, which go to the lower id
        let row: Vec<f32> = (0..5000)
            .map(|_| (rng.range(-4.0, 4.0) * 4.0).round() as f32)
            .collect();
        let mut sorted: Vec<u32> = (0..row.len() as u32).collect();
        sorted.sort_by(|&a, &b| row[b as usize].total_cmp(&row[a as usize]).then(a.cmp(&b)));
        for n in [0, 1, 5, 64, 4999, 5000, 6000] {
            let want: Vec<(u32, f32)> = sorted
                .iter()
                .take(n)
                .map(|&i| (i, row[i as usize]))
                .collect();
            assert_eq!(top_n(&row, n), want, "n = {n}");
        }
    }

    #[test]
    fn sampling_is_seeded_and_greedy_at_zero() {
        let row = [0.1f32, 2.0, 1.9, -1.0];
        let greedy = GenerateOptions {
            temperature: 0.0,
            ..GenerateOptions::default()
        };
        assert_eq!(sample(&row, &greedy, &mut Rng::new(1)), 1);
        let warm = GenerateOptions {
            temperature: 1.0,
            ..GenerateOptions::default()
        };
        let a: Vec<u32> = {
            let mut r = Rng::new(7);
            (0..32).map(|_| sample(&row, &warm, &mut r)).collect()
        };
        let b: Vec<u32> = {
            let mut r = Rng::new(7);
            (0..32).map(|_| sample(&row, &warm, &mut r)).collect()
        };
        assert_eq!(a, b);
        assert!(a.contains(&2));
        let k1 = GenerateOptions {
            temperature: 1.0,
            top_k: 1,
            ..GenerateOptions::default()
        };
        assert!((0..16).all(|_| sample(&row, &k1, &mut Rng::new(3)) == 1));
        let p = GenerateOptions {
            temperature: 1.0,
            top_p: 0.4,
            ..GenerateOptions::default()
        };
        let mut r = Rng::new(5);
        assert!((0..32).all(|_| sample(&row, &p, &mut r) == 1));
    }
}
