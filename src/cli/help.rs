//! Help text built from the spec structs' `Default` impls, so `--help` shows the defaults the
//! run really uses (one source for help, specs and docs), with each option's unit and range.

use clap::ValueEnum;

/// A default as `--help` shows it: floats to 6 significant digits, shortest form.
pub trait Shown {
    /// The text.
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        jamflow::io::fmt_human(*self)
    }
}

impl Shown for u64 {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for usize {
    fn shown(&self) -> String {
        self.to_string()
    }
}

/// One option's help: what it is, its unit, its valid range and its default.
pub fn opt(what: &str, unit: &str, range: &str, default: impl Shown) -> String {
    format!(
        "{what} [unit: {unit}] [range: {range}] [default: {}]",
        default.shown()
    )
}

/// One option whose default clap shows itself (`default_value_t`): what, unit and range.
pub fn ranged(what: &str, unit: &str, range: &str) -> String {
    format!("{what} [unit: {unit}] [range: {range}]")
}

/// A flag or option without a numeric default (a path, a switch): what it is, and what
/// happens when it is not given.
pub fn unset(what: &str, otherwise: &str) -> String {
    format!("{what} [default: {otherwise}]")
}

/// The command-line name of an enum value (`cg`, not `Cg`).
pub fn name<E: ValueEnum>(e: &E) -> String {
    e.to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default()
}

/// A subcommand's examples section (as ripgrep and cargo print them), after the options.
pub fn examples(lines: &[(&str, &str)]) -> String {
    let w = lines.iter().map(|(c, _)| c.len()).max().unwrap_or(0);
    let mut s = String::from("Examples:\n");
    for (cmd, what) in lines {
        s.push_str(&format!("  {cmd:<w$}  # {what}\n"));
    }
    s.trim_end().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opt_shows_unit_range_and_default() {
        assert_eq!(
            opt("Strain step", "strain", "(0, 1e-2]", 5e-5),
            "Strain step [unit: strain] [range: (0, 1e-2]] [default: 5e-5]"
        );
    }

    #[test]
    fn examples_align_their_comments() {
        let s = examples(&[("jamflow a", "one"), ("jamflow abc", "two")]);
        assert_eq!(s, "Examples:\n  jamflow a    # one\n  jamflow abc  # two");
    }
}
