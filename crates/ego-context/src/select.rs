//! The frame-selection rule: which frames of an episode the model sees.

use serde::Serialize;

/// Number of historical frames sampled from the pool before the recent window.
pub const HISTORY_LEN: usize = 10;
/// Number of recent frame–action pairs.
pub const RECENT_LEN: usize = 3;

/// Frame indices (0-based, ascending) shown to the model as history and as recent frames.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Selection {
    /// Indices shown at history resolution (240p), at most [`HISTORY_LEN`].
    pub history: Vec<usize>,
    /// Indices shown at recent resolution (480p), at most [`RECENT_LEN`]; the
    /// last one is the newest frame.
    pub recent: Vec<usize>,
}

/// Selects frames for an episode with `n` frames so far (indices `0..n`).
///
/// `recent` is the last `min(3, n)` frames. The `m` frames before them form
/// the history pool: all of them when `m ≤ 10`, else index
/// `floor(k·(m−1)/9 + 1/2)` for `k = 0..9`, computed in integers as
/// `(2k(m−1) + 9) / 18` so that no rounding of floats can move a frame.
///
/// ```
/// let s = ego_context::select_frames(14);
/// assert_eq!(s.history, [0, 1, 2, 3, 4, 6, 7, 8, 9, 10]);
/// assert_eq!(s.recent, [11, 12, 13]);
/// ```
pub fn select_frames(n: usize) -> Selection {
    let recent_len = n.min(RECENT_LEN);
    let m = n - recent_len;
    let history = if m <= HISTORY_LEN {
        (0..m).collect()
    } else {
        // In u128: `2k(m−1)` overflows usize for m past 2^60 (`sample-indices
        // --frames` takes any count); the quotient is below m, so it fits again.
        let span = (HISTORY_LEN - 1) as u128;
        let last = (m - 1) as u128;
        (0..HISTORY_LEN as u128)
            .map(|k| ((2 * k * last + span) / (2 * span)) as usize)
            .collect()
    };
    Selection {
        history,
        recent: (m..n).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sel(n: usize) -> (Vec<usize>, Vec<usize>) {
        let s = select_frames(n);
        (s.history, s.recent)
    }

    #[test]
    fn regression_the_largest_counts_select_in_order() {
        // 2k(m-1) overflowed: a panic in debug builds, unsorted indices in release.
        for n in [1 << 60, usize::MAX / 9, usize::MAX] {
            let (history, recent) = sel(n);
            let m = n - 3;
            assert_eq!((history[0], history[9]), (0, m - 1), "{n}");
            assert!(history.windows(2).all(|w| w[0] < w[1]), "{n}: {history:?}");
            assert_eq!(recent, [m, m + 1, m + 2]);
        }
    }

    #[test]
    fn selection_at_the_issue_sizes() {
        assert_eq!(sel(0), (vec![], vec![]));
        assert_eq!(sel(1), (vec![], vec![0]));
        assert_eq!(sel(2), (vec![], vec![0, 1]));
        assert_eq!(sel(3), (vec![], vec![0, 1, 2]));
        assert_eq!(sel(4), (vec![0], vec![1, 2, 3]));
        assert_eq!(sel(13), ((0..10).collect(), vec![10, 11, 12]));
        assert_eq!(
            sel(14),
            (vec![0, 1, 2, 3, 4, 6, 7, 8, 9, 10], vec![11, 12, 13])
        );
        assert_eq!(
            sel(100),
            (
                vec![0, 11, 21, 32, 43, 53, 64, 75, 85, 96],
                vec![97, 98, 99]
            )
        );
    }

    #[test]
    fn matches_the_float_formula_and_stays_sorted() {
        for n in 0..2000 {
            let s = select_frames(n);
            let m = n.saturating_sub(3);
            if m > 10 {
                for (k, &i) in s.history.iter().enumerate() {
                    let f = (k as f64 * (m - 1) as f64 / 9.0 + 0.5).floor() as usize;
                    assert_eq!(i, f, "n={n} k={k}");
                }
                assert_eq!(s.history.first(), Some(&0));
                assert_eq!(s.history.last(), Some(&(m - 1)));
            }
            assert!(s.history.windows(2).all(|w| w[0] < w[1]), "n={n}");
            assert!(s.history.iter().all(|&i| i < m));
            assert_eq!(s.recent.len(), n.min(3));
        }
    }
}
