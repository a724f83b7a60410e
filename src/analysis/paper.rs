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
    /// Whether the statement is a decrease (the paper's trends all are): "< 0", or a range
    /// of negative values ("-0.15–-0.05"). An estimate that agrees with it and with 0 too has
    /// not resolved the trend.
    pub fn is_a_decrease(self) -> bool {
        match self {
            Stated::Is(_) | Stated::About(_) => false,
            Stated::Range(lo, hi) => lo < 0.0 && hi <= 0.0,
            Stated::Below(b) => b == 0.0,
        }
    }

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
        key: "flow_strain_vs_dphi",
        stated: Stated::Is(0.5),
        what: "σy / g ∝ δφ^x",
        remark: "",
        citation: "sec. 3.1.2, on Maloney and Lemaitre: the yield stress vanishes faster than \
                   the modulus, sigma_y / g ~ dphi^1/2",
    },
    PaperValue {
        key: "relative_drop_vs_p",
        stated: Stated::Range(-0.15, -0.05),
        what: "Δσ_avg / σy ∝ p^x",
        remark: "(0.8–0.9 against 0.95: enhanced at small p)",
        citation: "sec. 3.1.2, footnote: drops grow with exponents 0.8-0.9, the yield stress \
                   with 0.95, so dsigma_avg / sigma_y is slightly enhanced close to phi_c",
    },
    PaperValue {
        key: "relative_stress_std_vs_p",
        stated: Stated::Below(0.0),
        what: "√⟨(σ-⟨σ⟩)²⟩ / σy ∝ p^x",
        remark: "(the same trend)",
        citation: "sec. 3.1.2: the same trend in the total stress fluctuations \
                   <(sigma - <sigma>)^2>",
    },
    PaperValue {
        key: "drop_exponent",
        stated: Stated::Is(1.0),
        what: "P(Δσ) ∝ Δσ^-τ exp(-Δσ/σL), τ free (per N)",
        remark: "",
        citation: "sec. 3.1.2 and fig. 5: an intermediate power law P ~ dsigma^-1, the only \
                   scale the exponential cut-off",
    },
    PaperValue {
        key: "drop_over_branch_vs_p",
        stated: Stated::Is(0.5),
        what: "Δσ_avg / Δγ_avg ∝ p^x (a shear modulus, as g_avg)",
        remark: "",
        citation:
            "sec. 3.1.2, fig. 6 caption: the ratio dsigma_avg / dgamma_avg is consistent with the \
                   scaling of g in fig. 2",
    },
    PaperValue {
        key: "mean_drop_vs_n",
        stated: Stated::Range(-0.5, 0.0),
        what: "Δσ_avg ∝ N^x (per φ)",
        remark: "(weaker than N^-1/2, stronger at high p)",
        citation: "sec. 3.1.2, last paragraph: a weaker dependence than N^-1/2, with an \
                   effective exponent that increases with pressure; -1/2 the high-pressure limit",
    },
    PaperValue {
        key: "mean_branch_vs_n",
        stated: Stated::Below(0.0),
        what: "Δγ_avg ∝ N^x (per φ)",
        remark: "(decreases with N)",
        citation: "sec. 3.1.2, last paragraph: the scale of dsigma_avg and dgamma_avg \
                   decreases with system size",
    },
    PaperValue {
        key: "g_tail_vs_p",
        stated: Stated::Below(0.0),
        what: "std g / Δg ∝ p^x (tails beside the core)",
        remark: "(non-Gaussian tails near φc)",
        citation: "sec. 3.1.1, on fig. 3: a slight trend towards non-Gaussian tails close to \
                   phi_c; a well developed Gaussian core throughout",
    },
    PaperValue {
        key: "g_small_tail",
        stated: Stated::Below(1.0),
        what: "small-g tail without the states before events / with them",
        remark: "(reduced)",
        citation: "sec. 3.1.1, on fig. 3: suppressing states close to plastic events reduces \
                   the weight in the small-g tail",
    },
    PaperValue {
        key: "h_over_n",
        stated: Stated::About(0.09),
        what: "h / N at the χ4 peak",
        remark: "(N-independent; 0.3^2)",
        citation: "sec. 3.2 and fig. 8: h(gamma) = N h~(gamma / dgamma_avg), xi ≈ 0.3 L",
    },
    PaperValue {
        key: "q_at_a_star",
        stated: Stated::Range(0.2, 0.8),
        what: "⟨Q(γ, a*(γ))⟩ over the χ4 windows",
        remark: "(a* parallels the decay of ⟨Q⟩: mid-decay, our reading)",
        citation: "sec. 3.2 and fig. 7: for each gamma chi4 peaks at a*(gamma), which \
                   parallels the decay of the overlap function <Q>",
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

/// How an estimate compares with a stated number, at two standard errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Within two standard errors of the stated value (of a range; below a bound); an
    /// approximate value "≈ x" also allows 20% of x.
    Agrees,
    /// Outside by more than that.
    Disagrees,
    /// Outside, but the error is unknown or only a lower bound (unconverged blocking of a
    /// single run): agreement cannot be judged.
    Unsure,
    /// No estimate.
    Missing,
}

impl Stated {
    /// How far `value` lies outside what the paper states (its value, its range, below its
    /// bound; "≈ x" widened by 20% of x), in standard errors `stderr` (0 inside; infinite
    /// outside when the error is unknown or zero).
    pub fn deviation(self, value: f64, stderr: f64) -> f64 {
        let outside = match self {
            Stated::Is(v) => (value - v).abs(),
            Stated::About(v) => ((value - v).abs() - 0.2 * v.abs()).max(0.0),
            Stated::Range(lo, hi) => (lo - value).max(value - hi).max(0.0),
            Stated::Below(b) => (value - b).max(0.0),
        };
        if outside == 0.0 {
            0.0
        } else if stderr.is_finite() && stderr > 0.0 {
            outside / stderr
        } else {
            f64::INFINITY
        }
    }

    /// The verdict on `value` with standard error `stderr` (`converged` false: a lower bound).
    pub fn verdict(self, value: f64, stderr: f64, converged: bool) -> Verdict {
        if !value.is_finite() {
            return Verdict::Missing;
        }
        match (
            self.deviation(value, stderr) <= 2.0,
            converged && stderr.is_finite(),
        ) {
            (true, _) => Verdict::Agrees,
            (false, true) => Verdict::Disagrees,
            (false, false) => Verdict::Unsure,
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Agrees => "agrees",
            Verdict::Disagrees => "disagrees",
            Verdict::Unsure => "undecided (no error, or only a lower bound)",
            Verdict::Missing => "not measured",
        })
    }
}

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
        // two standard errors, and 20% of an approximate value
        assert_eq!(Stated::Is(1.1).verdict(1.0, 0.051, true), Verdict::Agrees);
        assert_eq!(Stated::Is(1.1).verdict(1.0, 0.04, true), Verdict::Disagrees);
        assert_eq!(Stated::Is(1.1).verdict(1.0, 0.04, false), Verdict::Unsure);
        assert_eq!(Stated::About(5.0).verdict(4.1, 0.0, true), Verdict::Agrees);
        assert_eq!(
            Stated::About(5.0).verdict(3.9, 0.0, true),
            Verdict::Disagrees
        );
        assert_eq!(
            Stated::Range(0.8, 0.9).verdict(0.95, 0.03, true),
            Verdict::Agrees
        );
        assert_eq!(
            Stated::Below(0.0).verdict(0.1, 0.01, true),
            Verdict::Disagrees
        );
        assert_eq!(
            Stated::Below(0.0).verdict(f64::NAN, 0.01, true),
            Verdict::Missing
        );
        assert_eq!(Stated::Is(1.1).deviation(1.0, 0.04), 2.500000000000002);
        assert_eq!(Stated::About(5.0).deviation(3.5, 0.25), 2.0);
        assert_eq!(Stated::Range(0.8, 0.9).deviation(0.85, 0.0), 0.0);
        assert!(Stated::Below(0.0).is_a_decrease() && Stated::Range(-0.15, -0.05).is_a_decrease());
        assert!(Stated::Range(-0.5, 0.0).is_a_decrease());
        assert!(!Stated::Range(0.8, 0.9).is_a_decrease() && !Stated::Below(4.0).is_a_decrease());
        assert!(!Stated::About(1.0).is_a_decrease() && !Stated::Is(-0.35).is_a_decrease());
        assert_eq!(Stated::Below(0.0).deviation(0.1, f64::NAN), f64::INFINITY);
        assert_eq!(get("beta_z").shown(), "-0.35");
        assert_eq!(get("mean_drop_vs_p").shown(), "0.8–0.9");
        assert!((get("mean_drop_vs_p").stated.value() - 0.85).abs() < 1e-15);
        assert_eq!(get("sigma_l_over_mean_drop").shown(), "≈ 5");
        assert_eq!(get("z0").shown(), "< 4 (fitted, not stated)");
    }
}
