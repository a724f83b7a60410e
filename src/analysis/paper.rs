//! The paper's numbers, each stated once with where the paper gives it: C. Heussinger,
//! P. Chaudhuri and J.-L. Barrat, Soft Matter (2010). Sections as numbered there: 3.1
//! quasistatic simulations, 3.1.1 elastic properties, 3.1.2 yield properties, 3.2 dynamical
//! correlations. The analysis computes with them (phi_c, the collapse exponents) and
//! `cargo xtask paper` prints them beside jamflow's estimates.

/// How the paper states a number (its column in the report reads the same).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stated {
    /// A value, e.g. the exponent 1.1 of p ~ dphi^1.1.
    Is(f64),
    /// An approximate value, "≈ x".
    About(f64),
    /// A range of effective values, "lo–hi".
    Range(f64, f64),
    /// An upper bound, "< x".
    Below(f64),
}

impl Stated {
    /// The number to compute with: the value, or the middle of a range.
    pub const fn value(self) -> f64 {
        match self {
            Stated::Is(v) | Stated::About(v) | Stated::Below(v) => v,
            Stated::Range(lo, hi) => 0.5 * (lo + hi),
        }
    }
}

impl std::fmt::Display for Stated {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stated::Is(v) => write!(f, "{v}"),
            Stated::About(v) => write!(f, "≈ {v}"),
            Stated::Range(lo, hi) => write!(f, "{lo}–{hi}"),
            Stated::Below(v) => write!(f, "< {v}"),
        }
    }
}

/// One of the paper's numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperValue {
    /// Lookup key, e.g. `"phi_c"`.
    pub key: &'static str,
    /// The number, as the paper states it.
    pub stated: Stated,
    /// The quantity, in the report's notation (the exponent of a power law is its x or beta).
    pub what: &'static str,
    /// Words after the number in the report, e.g. "(fitted, not stated)"; empty if none.
    pub remark: &'static str,
    /// Where the paper states it: section, figure, footnote.
    pub citation: &'static str,
}

impl PaperValue {
    /// The number as the report shows it: the stated form and the remark.
    pub fn shown(&self) -> String {
        if self.remark.is_empty() {
            self.stated.to_string()
        } else {
            format!("{} {}", self.stated, self.remark)
        }
    }
}

/// Every number of the paper that jamflow computes with or compares against, in the order of
/// the report's table.
pub const PAPER: &[PaperValue] = &[
    PaperValue {
        key: "pressure_vs_dphi",
        stated: Stated::Is(1.1),
        what: "p ∝ δφ^x",
        remark: "",
        citation: "sec. 3.1, text on fig. 2: p ~ dphi^1.1",
    },
    PaperValue {
        key: "g_vs_p",
        stated: Stated::Is(0.5),
        what: "g_avg ∝ p^x",
        remark: "",
        citation: "sec. 3.1.1 and fig. 3 (top): g ~ p^1/2, also for g_avg",
    },
    PaperValue {
        key: "beta_g",
        stated: Stated::Is(0.25),
        what: "Δg = c p^β N^-1/2, β",
        remark: "",
        citation: "sec. 3.1.1 and fig. 3 (bottom): Delta g = p^0.25 / N^0.5",
    },
    PaperValue {
        key: "beta_z",
        stated: Stated::Is(-0.35),
        what: "Δz = c p^β N^-1/2, β",
        remark: "",
        citation: "sec. 3.1.1 and fig. 4 (bottom): Delta z = p^-0.35 / N^0.5",
    },
    PaperValue {
        key: "yield_vs_p",
        stated: Stated::Is(0.95),
        what: "σy ∝ p^x",
        remark: "",
        citation: "sec. 3.1.2, footnote on the stress drops: exponent 0.95 for the yield stress",
    },
    PaperValue {
        key: "mean_drop_vs_p",
        stated: Stated::Range(0.8, 0.9),
        what: "Δσ_avg ∝ p^x (per N)",
        remark: "",
        citation: "sec. 3.1.2, footnote on figs. 5 and 6: effective exponents from 0.8 to 0.9",
    },
    PaperValue {
        key: "yield_over_p",
        stated: Stated::About(0.1),
        what: "σy / p",
        remark: "",
        citation: "sec. 3.1, text on fig. 2: sigma/p ≈ 0.1",
    },
    PaperValue {
        key: "sigma_l_over_mean_drop",
        stated: Stated::About(5.0),
        what: "σL / Δσ_avg",
        remark: "",
        citation: "sec. 3.1.2 and fig. 5: fit Delta sigma^-1 exp(-Delta sigma / sigma_L), \
                   sigma_L ≈ 5 Delta sigma_avg",
    },
    PaperValue {
        key: "z0",
        stated: Stated::Below(4.0),
        what: "z0 (z = z0 + A p^1/2, rattlers counted)",
        remark: "(fitted, not stated)",
        citation: "sec. 3.1.1 and fig. 4 (top): z = z0 + A p^1/2; z0 is not given (isostatic \
                   z = 4 in 2D, rattlers counted lower it)",
    },
    PaperValue {
        key: "xi_over_l",
        stated: Stated::About(0.3),
        what: "ξ / L (χ4)",
        remark: "",
        citation: "sec. 3.2 and fig. 8: h/N independent of N, xi^2 ~ h, so xi ≈ 0.3 L",
    },
    PaperValue {
        key: "phi_c",
        stated: Stated::Is(0.8433),
        what: "φc",
        remark: "",
        citation: "sec. 3.1 and fig. 1: phi_c(L) at the most jamming events, extrapolated to \
                   L = infinity",
    },
];

/// The paper's value of `key`, if it has one.
pub fn lookup(key: &str) -> Option<&'static PaperValue> {
    PAPER.iter().find(|v| v.key == key)
}

/// The paper's value of `key`, for constants: a missing key stops the build.
pub const fn get(key: &str) -> &'static PaperValue {
    let mut i = 0;
    while i < PAPER.len() {
        if same(PAPER[i].key, key) {
            return &PAPER[i];
        }
        i += 1;
    }
    panic!("no such key in analysis::paper::PAPER")
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_every_entry_is_cited() {
        for (k, v) in PAPER.iter().enumerate() {
            assert!(
                PAPER[k + 1..].iter().all(|w| w.key != v.key),
                "{} twice",
                v.key
            );
            assert!(v.citation.starts_with("sec. 3."), "{}", v.key);
            assert_eq!(lookup(v.key), Some(v));
            assert_eq!(get(v.key), v);
        }
        assert_eq!(lookup("no such key"), None);
    }

    #[test]
    fn numbers_read_as_the_paper_states_them() {
        assert_eq!(get("phi_c").shown(), "0.8433");
        assert_eq!(get("phi_c").stated.value(), 0.8433);
        assert_eq!(get("beta_z").shown(), "-0.35");
        assert_eq!(get("mean_drop_vs_p").shown(), "0.8–0.9");
        assert!((get("mean_drop_vs_p").stated.value() - 0.85).abs() < 1e-15);
        assert_eq!(get("sigma_l_over_mean_drop").shown(), "≈ 5");
        assert_eq!(get("z0").shown(), "< 4 (fitted, not stated)");
    }
}
