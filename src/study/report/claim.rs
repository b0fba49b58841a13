//! One row of the report's claim table and its verdict.

use serde::Serialize;

/// holds / does not hold / not comparable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The testbed's figure agrees with the claim.
    Holds,
    /// It does not.
    DoesNotHold,
    /// The testbed cannot measure what the claim is about.
    NotComparable,
}

impl Verdict {
    pub(super) fn of(ok: bool) -> Self {
        if ok {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        }
    }

    /// As written in the table.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotComparable => "not comparable",
        }
    }
}

/// One row of the claim table.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// Where in the paper.
    pub source: &'static str,
    /// The claim, in short.
    pub claim: &'static str,
    /// The paper's figure.
    pub paper: String,
    /// The testbed's.
    pub testbed: String,
    /// Verdict.
    pub verdict: Verdict,
    /// One line of why.
    pub why: String,
}
