//! State points and signac job ids.
//!
//! signac (2.x, `signac/job.py::calc_id`) names a job directory by
//! `md5(json.dumps(statepoint, sort_keys=True).encode()).hexdigest()`: Python's default
//! separators `", "` and `": "`, `ensure_ascii=True`, keys sorted, floats as Python's
//! `repr`. [`canonical_json`] writes exactly that text, so a workspace made here opens in
//! signac (which re-hashes every `signac_statepoint.json` and rejects a mismatch).

use crate::error::{Error, Result};
use serde_json::Value;
use std::fmt::Write as _;

/// The canonical JSON text of `v` as Python's `json.dumps(v, sort_keys=True)` writes it.
/// Non-finite floats are an error (JSON has none; Python would write `NaN`).
pub fn canonical_json(v: &Value) -> Result<String> {
    let mut s = String::new();
    write_value(&mut s, v)?;
    Ok(s)
}

/// signac's job id of the state point `v`: the md5 of [`canonical_json`], 32 hex digits.
pub fn job_id(v: &Value) -> Result<String> {
    use md5::Digest;
    let digest = md5::Md5::digest(canonical_json(v)?.as_bytes());
    let mut hex = String::with_capacity(32);
    for b in digest.iter() {
        let _ = write!(hex, "{b:02x}");
    }
    Ok(hex)
}

/// True for a string that looks like a signac job id (32 lowercase hex digits).
pub fn is_job_id(s: &str) -> bool {
    s.len() == 32
        && s.bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

fn write_value(s: &mut String, v: &Value) -> Result<()> {
    match v {
        Value::Null => s.push_str("null"),
        Value::Bool(b) => s.push_str(if *b { "true" } else { "false" }),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                let _ = write!(s, "{i}");
            } else if let Some(u) = n.as_u64() {
                let _ = write!(s, "{u}");
            } else {
                let x = n.as_f64().unwrap_or(f64::NAN);
                s.push_str(&python_float_repr(x)?);
            }
        }
        Value::String(t) => write_string(s, t),
        Value::Array(a) => {
            s.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    s.push_str(", ");
                }
                write_value(s, x)?;
            }
            s.push(']');
        }
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            // Python sorts str keys by code point, which is UTF-8 byte order
            keys.sort();
            s.push('{');
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    s.push_str(", ");
                }
                write_string(s, k);
                s.push_str(": ");
                write_value(s, &m[*k])?;
            }
            s.push('}');
        }
    }
    Ok(())
}

fn write_string(s: &mut String, t: &str) {
    s.push('"');
    for c in t.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            '\n' => s.push_str("\\n"),
            '\r' => s.push_str("\\r"),
            '\t' => s.push_str("\\t"),
            '\u{8}' => s.push_str("\\b"),
            '\u{c}' => s.push_str("\\f"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    let _ = write!(s, "\\u{u:04x}");
                }
            }
            c => s.push(c),
        }
    }
    s.push('"');
}

/// Python's `repr(float)`: the shortest digits that read back to the same bits, ties
/// between two shortest candidates broken to the even last digit (as Python's dtoa does;
/// Rust's formatting rounds them up), fixed notation for 1e-4 <= |x| < 1e16 with at least
/// one decimal (`1.0`), else `d.ddde[+-]XX`.
pub fn python_float_repr(x: f64) -> Result<String> {
    if !x.is_finite() {
        return Err(Error::invalid(
            "state point",
            x,
            "JSON has no NaN or infinity",
        ));
    }
    let sign = if x.is_sign_negative() { "-" } else { "" };
    if x == 0.0 {
        return Ok(format!("{sign}0.0"));
    }
    let (digits, exp) = shortest_digits(x.abs());
    if !(-4..16).contains(&exp) {
        let (head, tail) = digits.split_at(1);
        let dot = if tail.is_empty() { "" } else { "." };
        let es = if exp < 0 { '-' } else { '+' };
        return Ok(format!("{sign}{head}{dot}{tail}e{es}{:02}", exp.abs()));
    }
    let n = digits.len() as i32;
    let body = if exp >= 0 {
        let int_len = (exp + 1) as usize;
        if n <= exp + 1 {
            format!("{digits}{}.0", "0".repeat(int_len - digits.len()))
        } else {
            format!("{}.{}", &digits[..int_len], &digits[int_len..])
        }
    } else {
        format!("0.{}{digits}", "0".repeat((-exp - 1) as usize))
    };
    Ok(format!("{sign}{body}"))
}

/// The shortest round-trip digits of `x > 0` and the decimal exponent of the first.
fn shortest_digits(x: f64) -> (String, i32) {
    let split = |t: &str| -> (String, i32) {
        let (m, e) = t.split_once('e').expect("{:e} has an exponent");
        (m.replace('.', ""), e.parse().expect("an integer exponent"))
    };
    let (d, e) = split(&format!("{x:e}"));
    // a tie: x lies exactly halfway between two shortest candidates (its exact expansion
    // is those digits and a 5); Python takes the even one
    let n = d.len();
    let (exact, ee) = split(&format!("{x:.800e}"));
    if ee == e && exact.as_bytes()[n] == b'5' && exact[n + 1..].bytes().all(|b| b == b'0') {
        let lower = exact[..n].to_string();
        let upper = increment(&lower);
        for c in [lower, upper] {
            let even = (c.as_bytes()[c.len() - 1] - b'0').is_multiple_of(2);
            let back = format!("{}.{}e{e}", &c[..1], &c[1..]).parse::<f64>();
            if even && c.len() == n && back == Ok(x) {
                return (c.trim_end_matches('0').to_string().max("0".into()), e);
            }
        }
    }
    (d, e)
}

/// The decimal digit string `d` plus one in its last place (same length unless it carries
/// out, which the caller rejects).
fn increment(d: &str) -> String {
    let mut b = d.as_bytes().to_vec();
    for i in (0..b.len()).rev() {
        if b[i] == b'9' {
            b[i] = b'0';
        } else {
            b[i] += 1;
            return String::from_utf8(b).expect("ascii digits");
        }
    }
    format!("1{}", String::from_utf8(b).expect("ascii digits"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// Ids computed by signac 2.4.1 itself (`project.open_job(sp).init().id`, pip-installed
    /// in a scratch venv); the third exercises every formatting rule.
    #[test]
    fn ids_match_signac() {
        let cases = [
            (
                json!({"protocol": "aqs", "n": 64, "phi": 0.86, "seed": 1}),
                "6e99b0eeecdf7557ca3cda240713883b",
            ),
            (
                json!({"protocol": "md", "n": 64, "phi": 0.9, "seed": 2, "strain_rate": 1e-05}),
                "5b54ac54e84a3c85cb9626bbbeca7ec1",
            ),
            (
                json!({"x": 1e-5, "y": 1e16, "z": 123.0, "w": 0.0001, "u": [1, 2.5],
                       "s": "\u{e9}\"", "t": true, "v": null, "big": 12345678901234567890u64,
                       "neg": -0.0, "a": 1e-300, "b": 9999999999999998.0, "c": 1e22,
                       "nest": {"b": 1, "a": 2}}),
                "d5b7f3f5d0c337f2c7bd49bc163dac79",
            ),
            (json!({"a": 0}), "9bfd29df07674bc4aa960cf661b5acd2"), // signac's docs
        ];
        for (sp, id) in cases {
            assert_eq!(job_id(&sp).unwrap(), id, "{}", canonical_json(&sp).unwrap());
        }
    }

    #[test]
    fn text_is_pythons() {
        let sp = json!({"x": 1e-5, "y": 1e16, "z": 123.0, "w": 0.0001, "u": [1, 2.5],
                        "s": "\u{e9}\"", "t": true, "v": null, "neg": -0.0, "c": 1e22});
        assert_eq!(
            canonical_json(&sp).unwrap(),
            r#"{"c": 1e+22, "neg": -0.0, "s": "\u00e9\"", "t": true, "u": [1, 2.5], "v": null, "w": 0.0001, "x": 1e-05, "y": 1e+16, "z": 123.0}"#
        );
        assert!(python_float_repr(f64::NAN).is_err());
    }

    #[test]
    fn float_repr_boundaries() {
        for (x, t) in [
            (0.0001, "0.0001"),
            (0.00009999, "9.999e-05"),
            (9999999999999998.0, "9999999999999998.0"),
            (1e16, "1e+16"),
            (0.0, "0.0"),
            (5e-5, "5e-05"),
            (1.5e-300, "1.5e-300"),
            (0.1 + 0.2, "0.30000000000000004"),
            (-2.5e100, "-2.5e+100"),
            // exact ties x = ...25 / ...125 between two shortest candidates: Python's even one
            (1754851680156310.0 + 0.25, "1754851680156310.2"),
            (88616157324344.0 + 0.125, "88616157324344.12"),
            (-110867822865415.0 - 0.625, "-110867822865415.62"),
            (123.0, "123.0"),
            (1e15, "1000000000000000.0"),
        ] {
            assert_eq!(python_float_repr(x).unwrap(), t);
        }
    }
}
