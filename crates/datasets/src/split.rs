//! The seeded train / validation / test split.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::spec::SplitFractions;

/// Sample indices of each part, each list sorted.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    /// The training samples.
    pub train: Vec<usize>,
    /// The validation samples.
    pub val: Vec<usize>,
    /// The test samples.
    pub test: Vec<usize>,
}

/// The RNG stream of the split, apart from every sample's own stream.
const SPLIT_STREAM: u64 = u64::MAX;

impl Split {
    /// Shuffles `0..count` with `seed` and cuts it the way the authors' two calls to
    /// scikit-learn's `train_test_split` do: `ceil((val + test) * count)` held out, of which
    /// `ceil(held_out * test / (val + test))` are the test part (1000 -> 700/200/100).
    pub fn new(count: usize, fractions: SplitFractions, seed: u64) -> Self {
        let mut order: Vec<usize> = (0..count).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(SPLIT_STREAM);
        order.shuffle(&mut rng);
        let ceil = |x: f64| (x - 1e-9).ceil().max(0.0) as usize;
        let rest = fractions.val + fractions.test;
        let held = ceil(rest * count as f64).min(count);
        let test = if rest > 0.0 {
            ceil(held as f64 * fractions.test / rest).min(held)
        } else {
            0
        };
        let mut parts = [
            order[..count - held].to_vec(),
            order[count - held..count - test].to_vec(),
            order[count - test..].to_vec(),
        ];
        for p in &mut parts {
            p.sort_unstable();
        }
        let [train, val, test] = parts;
        Split { train, val, test }
    }

    /// Checks that the parts are a partition of `0..count`.
    pub fn check(&self, count: usize) -> Result<(), String> {
        let mut seen = vec![false; count];
        for (name, part) in [
            ("train", &self.train),
            ("val", &self.val),
            ("test", &self.test),
        ] {
            for &i in part {
                if i >= count {
                    return Err(format!(
                        "split '{name}' has index {i}, but there are {count} samples"
                    ));
                }
                if std::mem::replace(&mut seen[i], true) {
                    return Err(format!("sample {i} is in more than one split part"));
                }
            }
        }
        match seen.iter().position(|s| !s) {
            Some(i) => Err(format!("sample {i} is in no split part")),
            None => Ok(()),
        }
    }

    /// The indices of a part by name (`train`, `val` or `test`).
    pub fn part(&self, name: &str) -> Option<&[usize]> {
        match name {
            "train" => Some(&self.train),
            "val" | "validation" => Some(&self.val),
            "test" => Some(&self.test),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_the_authors() {
        let f = SplitFractions::default();
        for (n, sizes) in [
            (1000, [700, 200, 100]),
            (100, [70, 20, 10]),
            (150, [105, 30, 15]),
            (9000, [6300, 1800, 900]),
            (60, [42, 12, 6]),
            (1, [0, 0, 1]),
        ] {
            let s = Split::new(n, f, 5);
            assert_eq!([s.train.len(), s.val.len(), s.test.len()], sizes, "n = {n}");
            s.check(n).unwrap();
        }
    }

    #[test]
    fn seeded_and_checked() {
        let f = SplitFractions::default();
        assert_eq!(Split::new(50, f, 1), Split::new(50, f, 1));
        assert_ne!(Split::new(50, f, 1), Split::new(50, f, 2));
        let mut s = Split::new(10, f, 1);
        s.test.push(s.train[0]);
        assert!(s.check(10).unwrap_err().contains("more than one"));
    }
}
