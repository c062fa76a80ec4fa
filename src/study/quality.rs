//! How much a study's answers can be trusted: agreement across participants on the states
//! several of them judged, each participant's error rate on the catch queries, and the answers
//! given too fast to have been read. Pure functions over what the database holds; the status
//! and the report show them.
//!
//! **Agreement** is measured on *units*, states judged by two participants or more (the catch
//! queries' test layouts are the same for everyone, so the same state comes back across
//! participants): a unit is a state's JSON, a rater a participant, a rating their accept or
//! reject (a skip is no rating; a participant who judged a state twice counts with their first
//! answer only). Three numbers, each `None` where it is undefined:
//!
//! - **percent agreement** `p_a`: per unit with `r ≥ 2` ratings, the share of its ordered pairs
//!   of ratings that agree, `Σ_k r_k (r_k − 1) / (r (r − 1))`, averaged over those units;
//! - **Gwet's AC1** (Gwet 2008; *Handbook of Inter-Rater Reliability*, 4th ed., 2014):
//!   `(p_a − p_e) / (1 − p_e)` with `p_e = Σ_k π_k (1 − π_k) / (q − 1)`, `q` the scale's
//!   categories (2: accept, reject) and `π_k` the share of category `k` in a unit's ratings,
//!   averaged over every unit rated at all (a unit of one rating counts in `π`, as Gwet's
//!   formula for missing ratings has it, not in `p_a`). Stable when nearly every answer is the
//!   same, where kappa-like coefficients collapse;
//! - **Krippendorff's alpha**, nominal: `1 − D_o / D_e` from the coincidences of the pairable
//!   ratings (those in units of two or more), `α = 1 − (n − 1) Σ_u [(r_u² − Σ_k r_uk²) /
//!   (r_u − 1)] / (n² − Σ_k n_k²)`; undefined when every pairable rating is the same category
//!   (no disagreement is expected).
//!
//! The functions are checked against published worked examples: Gwet's `irrCAC` package
//! (its `cac.raw4raters` and `distrib.6raters` data and 3 × 3 table) and Krippendorff's
//! binary example in "Computing Krippendorff's alpha-reliability" (2011).
//!
//! **Error rate** on the catch queries: wrong answers over accepts and rejects (skips are
//! neither right nor wrong), with a 95 % Wilson score interval. **Decision**: `review` once two
//! catch queries or more were answered wrong — Prolific's rule: a submission may be rejected
//! only on two failed attention checks, and for nothing else — else `approve`. Fast answers are
//! flagged, never a reason to reject.

use super::db::CatchAnswer;
use super::tally::answer_seconds;
use gem_learn::oracle::Answer;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// The normal quantile of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Wrong catch answers from which a participant's submission is to be reviewed.
pub const REVIEW_AT_WRONG: usize = 2;

/// Agreement across raters on the units two or more of them rated.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Agreement {
    /// Units rated by two raters or more.
    pub units: usize,
    /// Raters with a rating in one of those units.
    pub raters: usize,
    /// Ratings in those units (Krippendorff's pairable values).
    pub pairable: usize,
    /// The mean share of agreeing pairs per unit.
    pub percent_agreement: Option<f64>,
    /// Gwet's AC1.
    pub ac1: Option<f64>,
    /// Krippendorff's alpha, nominal.
    pub alpha: Option<f64>,
}

/// Agreement of `ratings`, each `(unit, rater, category)`, on a scale of `categories`
/// categories (more, if the ratings use more). A rater's second rating of a unit is ignored.
pub fn agreement<U: Ord, R: Ord, C: Ord>(
    ratings: impl IntoIterator<Item = (U, R, C)>,
    categories: usize,
) -> Agreement {
    let mut units: BTreeMap<U, BTreeMap<R, C>> = BTreeMap::new();
    for (unit, rater, category) in ratings {
        units
            .entry(unit)
            .or_default()
            .entry(rater)
            .or_insert(category);
    }
    // Per unit, how many ratings of each category.
    let counts: Vec<BTreeMap<&C, usize>> = units
        .values()
        .map(|by_rater| {
            let mut counts = BTreeMap::new();
            for category in by_rater.values() {
                *counts.entry(category).or_insert(0) += 1;
            }
            counts
        })
        .collect();
    let seen: BTreeSet<&C> = counts.iter().flat_map(|c| c.keys().copied()).collect();
    let q = categories.max(seen.len());
    let pairable: Vec<&BTreeMap<&C, usize>> = counts
        .iter()
        .filter(|c| c.values().sum::<usize>() >= 2)
        .collect();
    let raters: BTreeSet<&R> = units
        .values()
        .filter(|by_rater| by_rater.len() >= 2)
        .flat_map(|by_rater| by_rater.keys())
        .collect();
    let mut out = Agreement {
        units: pairable.len(),
        raters: raters.len(),
        pairable: pairable.iter().map(|c| c.values().sum::<usize>()).sum(),
        ..Agreement::default()
    };
    if pairable.is_empty() {
        return out;
    }
    let p_a = pairable
        .iter()
        .map(|c| {
            let r = c.values().sum::<usize>() as f64;
            let agreeing: f64 = c.values().map(|&k| (k * (k - 1)) as f64).sum();
            agreeing / (r * (r - 1.0))
        })
        .sum::<f64>()
        / pairable.len() as f64;
    out.percent_agreement = Some(p_a);
    if q >= 2 {
        let n = counts.len() as f64;
        let p_e = seen
            .iter()
            .map(|category| {
                let pi = counts
                    .iter()
                    .map(|c| {
                        let r = c.values().sum::<usize>() as f64;
                        c.get(category).copied().unwrap_or(0) as f64 / r
                    })
                    .sum::<f64>()
                    / n;
                pi * (1.0 - pi)
            })
            .sum::<f64>()
            / (q - 1) as f64;
        if 1.0 - p_e > f64::EPSILON {
            out.ac1 = Some((p_a - p_e) / (1.0 - p_e));
        }
    }
    let n = out.pairable as f64;
    let observed: f64 = pairable
        .iter()
        .map(|c| {
            let r = c.values().sum::<usize>() as f64;
            let same: f64 = c.values().map(|&k| (k * k) as f64).sum();
            (r * r - same) / (r - 1.0)
        })
        .sum();
    let mut totals: BTreeMap<&C, usize> = BTreeMap::new();
    for c in &pairable {
        for (category, k) in c.iter() {
            *totals.entry(category).or_insert(0) += k;
        }
    }
    let expected = n * n - totals.values().map(|&k| (k * k) as f64).sum::<f64>();
    if expected > 0.0 {
        out.alpha = Some(1.0 - (n - 1.0) * observed / expected);
    }
    out
}

/// Agreement across participants on the catch queries: units are identical states, raters
/// the participants (`(participant, answer)` pairs; skips are no rating).
pub fn catch_agreement<'a, R: Ord>(
    answers: impl IntoIterator<Item = (R, &'a CatchAnswer)>,
) -> Agreement {
    let ratings = answers.into_iter().filter_map(|(rater, catch)| {
        let category = match catch.answer {
            Answer::Accept => true,
            Answer::Reject => false,
            Answer::Skip => return None,
        };
        Some((catch.state.to_string(), rater, category))
    });
    agreement(ratings, 2)
}

/// A proportion with its 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Proportion {
    /// How many.
    pub count: usize,
    /// Of how many.
    pub of: usize,
    /// `count / of`.
    pub rate: f64,
    /// The interval's lower end.
    pub low: f64,
    /// Its upper end.
    pub high: f64,
}

/// `count` of `of` with its 95 % Wilson score interval; `None` of none.
pub fn wilson(count: usize, of: usize) -> Option<Proportion> {
    if of == 0 {
        return None;
    }
    let count = count.min(of);
    let n = of as f64;
    let p = count as f64 / n;
    let z2 = Z_95 * Z_95;
    let scale = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / scale;
    let half = Z_95 / scale * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(Proportion {
        count,
        of,
        rate: p,
        low: (centre - half).clamp(0.0, 1.0),
        high: (centre + half).clamp(0.0, 1.0),
    })
}

/// A participant's catch answers, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CatchScore {
    /// Accepts and rejects.
    pub answered: usize,
    /// Skips.
    pub skipped: usize,
    /// Of the accepts and rejects, those the task's goal contradicts.
    pub wrong: usize,
}

impl CatchScore {
    /// Counts `answers`.
    pub fn of<'a>(answers: impl IntoIterator<Item = &'a CatchAnswer>) -> CatchScore {
        let mut score = CatchScore::default();
        for catch in answers {
            if catch.answer == Answer::Skip {
                score.skipped += 1;
            } else {
                score.answered += 1;
                score.wrong += usize::from(catch.answer != catch.expected);
            }
        }
        score
    }

    /// Every catch answer, skips included.
    pub fn total(&self) -> usize {
        self.answered + self.skipped
    }

    /// Accepts and rejects the goal agrees with.
    pub fn right(&self) -> usize {
        self.answered - self.wrong.min(self.answered)
    }

    /// Wrong of answered, with its interval; `None` before any accept or reject.
    pub fn error_rate(&self) -> Option<Proportion> {
        wilson(self.wrong, self.answered)
    }

    /// What to do with the participant's submission: none to decide on when they did not
    /// submit one (`submitted` false: they declined, or are not done); otherwise review after
    /// two failed checks, else approve.
    pub fn decision(&self, submitted: bool) -> Decision {
        if !submitted {
            Decision::NoSubmission
        } else if self.wrong >= REVIEW_AT_WRONG {
            Decision::Review
        } else {
            Decision::Approve
        }
    }
}

/// What to do with a participant's submission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Decision {
    /// Approve it (and pay).
    Approve,
    /// Look at it before deciding: two catch queries or more failed.
    Review,
    /// Nothing to decide: they declined (ask them to return the study) or are not done.
    NoSubmission,
}

impl Decision {
    /// `approve` or `review`.
    pub fn name(self) -> &'static str {
        match self {
            Decision::Approve => "approve",
            Decision::Review => "review",
            Decision::NoSubmission => "none",
        }
    }
}

/// Whether an answer given at `answered_at` to a query shown at `shown_at` came sooner than
/// `min_s` seconds (never with `min_s` ≤ 0, nor when a time cannot be read).
pub fn is_fast(shown_at: &str, answered_at: &str, min_s: f64) -> bool {
    min_s > 0.0 && answer_seconds(shown_at, answered_at).is_some_and(|s| s < min_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(value: Option<f64>, expected: f64, tolerance: f64) {
        let value = value.expect("a value");
        assert!(
            (value - expected).abs() <= tolerance,
            "{value} is not {expected} ± {tolerance}"
        );
    }

    /// Rows of a raters' table (`None`: not rated) as `(unit, rater, category)`.
    fn table(rows: &[&[Option<u8>]]) -> Vec<(usize, usize, u8)> {
        rows.iter()
            .enumerate()
            .flat_map(|(unit, row)| {
                row.iter()
                    .enumerate()
                    .filter_map(move |(rater, c)| c.map(|c| (unit, rater, c)))
            })
            .collect()
    }

    /// Two raters' 2 × 2 (or q × q) table: `counts[a][b]` units rated `a` by one, `b` by the other.
    fn two_raters(counts: &[&[usize]]) -> Vec<(usize, usize, usize)> {
        let mut ratings = Vec::new();
        let mut unit = 0;
        for (a, row) in counts.iter().enumerate() {
            for (b, &n) in row.iter().enumerate() {
                for _ in 0..n {
                    ratings.push((unit, 0, a));
                    ratings.push((unit, 1, b));
                    unit += 1;
                }
            }
        }
        ratings
    }

    #[test]
    fn gwets_raw_example_with_missing_ratings() {
        // irrCAC's `cac.raw4raters`: pa 0.8181818, pe 0.1903212, AC1 0.77544, alpha 0.74342.
        let n = None;
        let s = Some;
        let rows: [&[Option<u8>]; 12] = [
            &[s(1), s(1), n, s(1)],
            &[s(2), s(2), s(3), s(2)],
            &[s(3), s(3), s(3), s(3)],
            &[s(3), s(3), s(3), s(3)],
            &[s(2), s(2), s(2), s(2)],
            &[s(1), s(2), s(3), s(4)],
            &[s(4), s(4), s(4), s(4)],
            &[s(1), s(1), s(2), s(1)],
            &[s(2), s(2), s(2), s(2)],
            &[n, s(5), s(5), s(5)],
            &[n, n, s(1), s(1)],
            &[n, n, s(3), n],
        ];
        let a = agreement(table(&rows), 5);
        assert_eq!((a.units, a.raters, a.pairable), (11, 4, 40));
        close(a.percent_agreement, 0.818_181_8, 1e-7);
        close(a.ac1, 0.77544, 1e-5);
        close(a.alpha, 0.74342, 1e-5);
    }

    #[test]
    fn gwets_six_raters_example() {
        // irrCAC's `distrib.6raters` (raters per subject and category): AC1 0.4448007,
        // pa 0.5511111, alpha 0.4204384.
        let distribution: [[usize; 5]; 15] = [
            [0, 0, 0, 6, 0],
            [0, 3, 0, 0, 3],
            [0, 1, 4, 0, 1],
            [0, 0, 0, 0, 6],
            [0, 3, 0, 3, 0],
            [2, 0, 4, 0, 0],
            [0, 0, 4, 0, 2],
            [2, 0, 3, 1, 0],
            [2, 0, 0, 4, 0],
            [0, 0, 0, 0, 6],
            [1, 0, 0, 5, 0],
            [1, 1, 0, 4, 0],
            [0, 3, 3, 0, 0],
            [1, 0, 0, 5, 0],
            [0, 2, 0, 3, 1],
        ];
        let mut ratings = Vec::new();
        for (unit, row) in distribution.iter().enumerate() {
            let mut rater = 0;
            for (category, &k) in row.iter().enumerate() {
                for _ in 0..k {
                    ratings.push((unit, rater, category));
                    rater += 1;
                }
            }
        }
        let a = agreement(ratings, 5);
        assert_eq!((a.units, a.raters, a.pairable), (15, 6, 90));
        close(a.percent_agreement, 0.551_111_1, 1e-7);
        close(a.ac1, 0.444_800_7, 1e-7);
        close(a.alpha, 0.420_438_4, 1e-7);
    }

    #[test]
    fn gwets_two_rater_table() {
        // irrCAC's `cont3x3abstractors`: AC1 0.8493305, alpha 0.7972585, pa 0.89.
        let a = agreement(two_raters(&[&[13, 0, 0], &[0, 20, 7], &[0, 4, 56]]), 3);
        assert_eq!((a.units, a.raters, a.pairable), (100, 2, 200));
        close(a.percent_agreement, 0.89, 1e-12);
        close(a.ac1, 0.849_330_5, 1e-7);
        close(a.alpha, 0.797_258_5, 1e-7);
    }

    #[test]
    fn krippendorffs_binary_example() {
        // Krippendorff (2011), two observers, ten units: alpha = 0.095.
        let a_: [u8; 10] = [0, 1, 0, 0, 0, 0, 0, 0, 1, 0];
        let b_: [u8; 10] = [1, 1, 1, 0, 0, 1, 0, 0, 0, 0];
        let ratings = (0..10).flat_map(|u| [(u, 'a', a_[u]), (u, 'b', b_[u])]);
        let a = agreement(ratings, 2);
        // 1 − (20 − 1) · 4 / (14 · 6) = 8 / 84.
        close(a.alpha, 8.0 / 84.0, 1e-12);
        close(a.percent_agreement, 0.6, 1e-12);
        // π(1) = 6/20, p_e = 2 · 0.3 · 0.7 = 0.42: (0.6 − 0.42) / 0.58.
        close(a.ac1, 0.18 / 0.58, 1e-12);
    }

    #[test]
    fn a_skewed_binary_table_by_hand() {
        // Both accept 80, one only 10 and the other only 5, both reject 5: p_a = 0.85;
        // π(accept) = 175/200, p_e = 2 · 0.875 · 0.125 = 0.21875, AC1 = 0.63125 / 0.78125;
        // alpha = 1 − 199 · 15 / (175 · 25) (the paradox: high agreement, low alpha).
        let a = agreement(two_raters(&[&[80, 10], &[5, 5]]), 2);
        close(a.percent_agreement, 0.85, 1e-12);
        close(a.ac1, 0.63125 / 0.78125, 1e-12);
        close(a.alpha, 1.0 - 199.0 * 15.0 / (175.0 * 25.0), 1e-12);
    }

    #[test]
    fn all_agree_is_one_and_alpha_undefined_without_variation() {
        let same = (0..4).flat_map(|u| (0..3).map(move |r| (u, r, "accept")));
        let a = agreement(same, 2);
        assert_eq!((a.units, a.raters, a.pairable), (4, 3, 12));
        assert_eq!(a.percent_agreement, Some(1.0));
        assert_eq!(a.ac1, Some(1.0));
        assert_eq!(a.alpha, None, "no disagreement is expected: alpha is 0/0");
        // Both categories used, every unit unanimous: alpha = 1 as well.
        let split = (0..4).flat_map(|u| (0..3).map(move |r| (u, r, u % 2 == 0)));
        let a = agreement(split, 2);
        assert_eq!(a.alpha, Some(1.0));
        assert_eq!(a.ac1, Some(1.0));
    }

    #[test]
    fn units_of_one_rating_are_not_pairable_and_repeats_count_once() {
        let none = agreement(Vec::<(u8, u8, u8)>::new(), 2);
        assert_eq!(none, Agreement::default());
        let lonely = agreement([(0, 'a', 1), (1, 'b', 0)], 2);
        assert_eq!((lonely.units, lonely.raters, lonely.pairable), (0, 0, 0));
        assert_eq!(
            (lonely.percent_agreement, lonely.ac1, lonely.alpha),
            (None, None, None)
        );
        // Rater a's second rating of unit 0 is ignored: a and b agree.
        let repeated = agreement([(0, 'a', 1), (0, 'a', 0), (0, 'b', 1)], 2);
        assert_eq!(
            (repeated.units, repeated.raters, repeated.pairable),
            (1, 2, 2)
        );
        assert_eq!(repeated.percent_agreement, Some(1.0));
    }

    #[test]
    fn wilson_intervals_by_hand() {
        assert_eq!(wilson(0, 0), None);
        let none = wilson(0, 10).expect("an interval");
        assert_eq!(
            (none.count, none.of, none.rate, none.low),
            (0, 10, 0.0, 0.0)
        );
        // z² / (n + z²) = 3.8415 / 13.8415.
        assert!((none.high - 0.277_53).abs() < 1e-5, "{none:?}");
        let half = wilson(5, 10).expect("an interval");
        assert!((half.low - 0.236_6).abs() < 1e-4, "{half:?}");
        assert!((half.high - 0.763_4).abs() < 1e-4, "{half:?}");
        let all = wilson(3, 3).expect("an interval");
        assert_eq!(all.high, 1.0);
        assert!((all.low - 0.438_5).abs() < 1e-4, "{all:?}");
    }

    fn catch(expected: Answer, answer: Answer, shown: &str, at: &str) -> CatchAnswer {
        CatchAnswer {
            session: 1,
            slot: 3,
            item: "test layout 0".into(),
            state: serde_json::json!([[0, 1]]),
            expected,
            answer,
            shown_at: shown.into(),
            answered_at: at.into(),
        }
    }

    #[test]
    fn catch_scores_exclude_skips_and_review_from_two_wrong() {
        let t0 = "2026-01-01T00:00:00.000Z";
        let t1 = "2026-01-01T00:00:00.400Z";
        let t5 = "2026-01-01T00:00:05.000Z";
        let answers = [
            catch(Answer::Reject, Answer::Reject, t0, t5),
            catch(Answer::Reject, Answer::Accept, t0, t1),
            catch(Answer::Accept, Answer::Skip, t0, t5),
        ];
        let score = CatchScore::of(&answers);
        assert_eq!(
            score,
            CatchScore {
                answered: 2,
                skipped: 1,
                wrong: 1
            }
        );
        assert_eq!((score.total(), score.right()), (3, 1));
        assert_eq!(score.error_rate().map(|r| r.rate), Some(0.5));
        assert_eq!(score.decision(true), Decision::Approve, "one failed check");
        let two = CatchScore::of(&[
            catch(Answer::Reject, Answer::Accept, t0, t5),
            catch(Answer::Accept, Answer::Reject, t0, t5),
        ]);
        assert_eq!(two.decision(true), Decision::Review);
        assert_eq!(two.decision(true).name(), "review");
        assert_eq!(
            two.decision(false),
            Decision::NoSubmission,
            "nothing submitted"
        );
        assert_eq!(CatchScore::default().error_rate(), None);
        assert_eq!(CatchScore::default().decision(true), Decision::Approve);
        assert!(is_fast(t0, t1, 1.0));
        assert!(!is_fast(t0, t5, 1.0));
        assert!(!is_fast(t0, t1, 0.0), "no threshold: nothing is fast");
        assert!(!is_fast("garbled", t1, 1.0));
    }

    #[test]
    fn catch_agreement_pairs_participants_on_identical_states() {
        let t = "2026-01-01T00:00:00.000Z";
        let mut other = catch(Answer::Reject, Answer::Accept, t, t);
        other.state = serde_json::json!([[5, 5]]);
        let same_reject = catch(Answer::Reject, Answer::Reject, t, t);
        let same_accept = catch(Answer::Reject, Answer::Accept, t, t);
        let skipped = catch(Answer::Reject, Answer::Skip, t, t);
        let a = catch_agreement([
            ("p01", &same_reject),
            ("p02", &same_reject),
            ("p03", &same_accept),
            ("p04", &skipped),
            ("p01", &other),
        ]);
        assert_eq!((a.units, a.raters, a.pairable), (1, 3, 3));
        close(a.percent_agreement, 1.0 / 3.0, 1e-12);
    }
}
